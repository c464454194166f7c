"""The public Python surface of ``fomc``: every advertised name resolves to the object of the module
that defines it, and importing the package starts nothing heavy."""

import importlib
import subprocess
import sys

import pytest

import fomc


def test_every_public_name_resolves_to_its_defining_module():
    for name in fomc.__all__:
        value = getattr(fomc, name)
        module = importlib.import_module(fomc._WHERE[name])
        assert value is getattr(module, name), name


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        fomc.nope  # noqa: B018


def test_importing_fomc_imports_neither_taichi_nor_pandas():
    code = "import sys, fomc; print('taichi' in sys.modules, 'pandas' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
