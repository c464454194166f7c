"""Hashes of the code a result depends on: a plant's equations, a controller's law.

A study's digest (:attr:`fomc.study.config.Study.digest`) and the orbit cache key
(:func:`fomc.orbits.search.find_orbits`) include them, so that editing a plant's equations or a
controller's law is a different study and a cache miss, not a silent reuse of old results.

The hash is of the source files of the modules that define the plant's functions (``known``,
``regressor``, ``gain``, ``admissible``: the module holding the plant's data too) or the
controller class and its bases up to :class:`fomc.model.controllers.base.Controller`. It reads files
only: no Taichi kernel is compiled.
"""

from __future__ import annotations

import hashlib
import inspect
import sys


def module_digest(module_name: str) -> str:
    """sha256 (hex, 16 digits) of the source file of the imported module ``module_name`` (of its
    name when it has no readable source, e.g. a module built in a test at run time). Read each
    time (a few kB): an edited file is a new digest within the same process too."""
    module = sys.modules.get(module_name)
    path = getattr(module, "__file__", None)
    try:
        with open(path, "rb") as handle:  # type: ignore[arg-type]
            content = handle.read()
    except (OSError, TypeError):
        content = f"<no source: {module_name}>".encode()
    return hashlib.sha256(content).hexdigest()[:16]


def _digest_of_modules(names) -> str:
    text = "\n".join(f"{name} {module_digest(name)}" for name in sorted(set(names)))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plant_modules(plant) -> list[str]:
    """The modules that define ``plant``'s Taichi functions (for the registered plants: one)."""
    names = []
    for function in (plant.known, plant.regressor, plant.gain, plant.admissible):
        module = inspect.getmodule(function) if function is not None else None
        if module is not None:
            names.append(module.__name__)
    return sorted(set(names))


def plant_code_digest(plant) -> str:
    """A hash of the source of the plant's modules (:func:`plant_modules`)."""
    return _digest_of_modules(plant_modules(plant))


def controller_modules(controller_class) -> list[str]:
    """The modules of ``controller_class`` and of its bases (the base class holds shared
    behaviour such as the switch-on gate's settings)."""
    from fomc.model.controllers.base import Controller

    return sorted(
        {
            base.__module__
            for base in inspect.getmro(controller_class)
            if isinstance(base, type) and issubclass(base, Controller)
        }
    )


def controller_code_digest(controller_class) -> str:
    """A hash of the source of the controller's modules (:func:`controller_modules`)."""
    return _digest_of_modules(controller_modules(controller_class))
