"""The batched Caputo PECE engine: problem -> solve -> Solution.

Public face: :func:`solve`, :class:`FractionalProblem`, :class:`Observer`, :func:`past_value`,
:class:`Solution`, :class:`Status`, :func:`memory_strategy`, and :func:`solve_reference` (the
NumPy cross-check).

The names are imported on first use (PEP 562 ``__getattr__``), not with the package: a plant
module imports ``fomc.engine.runtime`` and with it this package, and ``fomc validate`` (which runs
no kernel) would otherwise import the PECE solver and, through :class:`Solution`, pandas (about a
third of its start-up, measured with ``python -X importtime``).
"""

from importlib import import_module

#: Public name -> the submodule that defines it.
_WHERE = {
    "FractionalProblem": "problem",
    "MemoryStrategy": "memory",
    "Observer": "observer",
    "Solution": "solution",
    "Status": "status",
    "ensure_runtime": "runtime",
    "is_finite": "problem",
    "memory_strategy": "memory",
    "past_value": "problem",
    "solve": "pece",
    "solve_reference": "reference",
    "validate_grid": "pece",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    """``fomc.engine.NAME``: import the submodule defining NAME, once (then cached here)."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
