"""fomc: Monte Carlo robustness studies of controllers for fractional-order (Caputo) systems.

The public Python surface, one name per stage of the data path (each imported on first use, so
that ``import fomc`` stays cheap and starts no Taichi):

- the engine: :func:`solve`, :class:`FractionalProblem`, :class:`Observer`;
- the model: :func:`get_plant`, :func:`plant_names`, :func:`controller_class`,
  :func:`controller_names`, :class:`Disturbance`, :func:`run_loop`;
- orbits: :func:`find_orbits`;
- one scenario: :func:`simulate`, :class:`SimulationConfig`;
- studies: :func:`load_study`, :class:`Study` (``Study.from_dict``, ``study.with_values``),
  :func:`run` -> :class:`Results` (``.table``, ``.summary``, ``.report(path)``),
  :func:`load_results`, :func:`evaluate` (a design matrix of your own, one row per scenario, in
  the batched engine), :func:`sensitivity` -> :class:`Sensitivity` (Sobol' and Morris indices
  of the uncertain quantities, per controller and metric); :func:`study_from_mapping` and
  :func:`run_study` (the store's runner underneath);
- beyond sampling: :func:`falsify` (the worst case in the uncertainty box, by CMA-ES) and
  :func:`rare` (a small failure probability, by subset simulation; :func:`crude_monte_carlo`
  the cross-check);
- errors: :class:`FomcInputError` (every user error names its field and the allowed range).

fomc prints nothing: its messages and progress go to the ``fomc`` logger (INFO), silent until
logging is configured (``logging.basicConfig(level=logging.INFO)``).
"""

import logging as _logging
import os as _os
from importlib import import_module as _import_module

# Taichi prints a banner on import; fomc's command line keeps stdout for its own output.
_os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

__version__ = "0.1.0"

# a library's logger: nothing shown, not even by logging's last resort, until the user says so
_logging.getLogger(__name__).addHandler(_logging.NullHandler())

#: Public name -> the module that defines it.
_WHERE = {
    "solve": "fomc.engine.pece",
    "FractionalProblem": "fomc.engine.problem",
    "Observer": "fomc.engine.observer",
    "get_plant": "fomc.model.plants",
    "plant_names": "fomc.model.plants",
    "controller_class": "fomc.model.controllers",
    "controller_names": "fomc.model.controllers",
    "Disturbance": "fomc.model.disturbance",
    "run_loop": "fomc.model.loop",
    "find_orbits": "fomc.orbits.search",
    "simulate": "fomc.apps.simulate",
    "SimulationConfig": "fomc.apps.simulate",
    "load_study": "fomc.study.config",
    "Study": "fomc.study.config",
    "study_from_mapping": "fomc.study.config",
    "run": "fomc.api",
    "Results": "fomc.api",
    "load_results": "fomc.api",
    "run_study": "fomc.study.run",
    "evaluate": "fomc.study.evaluate",
    "falsify": "fomc.search.falsify",
    "rare": "fomc.search.rare",
    "crude_monte_carlo": "fomc.search.rare",
    "sensitivity": "fomc.api",
    "Sensitivity": "fomc.study.sensitivity",
    "FomcInputError": "fomc.errors",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    """``fomc.NAME``: import the module defining NAME, once (then cached here)."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'fomc' has no attribute {name!r}")
    value = getattr(_import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
