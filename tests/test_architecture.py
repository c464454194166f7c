"""The import direction is a test: the contracts of ``[tool.importlinter]`` in pyproject.toml (the
layers of fomc, no cycles in any package) hold for fomc as it is, and a module that breaks one
(an upward import, lazy or not; a cycle; a module with no place in the layers) is caught."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter", reason="a test extra: pip install -e '.[test]'")

ROOT = Path(__file__).parents[1]
CONFIG = ROOT / "pyproject.toml"

# import-linter's own entry point, in a process of its own: it finds the package named
# root_package on PYTHONPATH, so a copy of fomc can be linted in place of this one
_LINT = (
    "import sys; from importlinter.cli import lint_imports; "
    "sys.exit(lint_imports(config_filename=sys.argv[1], no_cache=True, no_logo=True))"
)


def _lint(package_parent: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with this repository's contracts, over the fomc found in
    ``package_parent``."""
    environment = {**os.environ, "PYTHONPATH": str(package_parent)}
    return subprocess.run([sys.executable, "-c", _LINT, str(CONFIG)], capture_output=True,
                          text=True, env=environment, cwd=package_parent, timeout=300)  # fmt: skip


def test_fomc_keeps_its_import_contracts():
    ran = _lint(ROOT)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    assert "0 broken" in ran.stdout


def _copy_of_fomc(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "fomc", tmp_path / "fomc",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    return tmp_path / "fomc"


# each a defect planted in a copy of fomc, and what the report must name
DEFECTS = {
    "a lazy upward import": (
        {"engine/_planted.py": "def main():\n    from fomc.cli import main\n\n    return main\n"},
        "fomc.engine._planted -> fomc.cli",
    ),
    "a sibling in the same layer": (
        {"apps/_planted.py": "from fomc.study import store\n"},
        "fomc.apps._planted -> fomc.study.store",
    ),
    "a cycle inside a package": (
        {"study/_planted_a.py": "def f():\n    from fomc.study import _planted_b\n",
         "study/_planted_b.py": "def g():\n    from fomc.study import _planted_a\n"},
        "No cycles are allowed in fomc.study",
    ),
    "a new top-level module with no layer": (
        {"_planted.py": "X = 1\n"},
        "fomc._planted",
    ),
}


@pytest.mark.parametrize("defect", list(DEFECTS))
def test_a_broken_contract_is_caught(tmp_path, defect):
    files, named = DEFECTS[defect]
    package = _copy_of_fomc(tmp_path)
    for relative, text in files.items():
        (package / relative).write_text(text)
    ran = _lint(tmp_path)
    assert ran.returncode != 0, ran.stdout + ran.stderr
    assert named in ran.stdout, ran.stdout

