"""One trajectory of a study, rebuilt from its results store as a ``fomc simulate`` run.

The store's manifest holds the study as it was run; the trajectory's scenario is sampled again
from (seed, cell, index) (from its row of the design file, for a study with one), which gives
exactly the values in its row, so the replay is the run the table summarises, with the full time
series and the figures of ``fomc simulate``. It is the cell's
:class:`~fomc.model.setup.LoopSetup` with nothing rounded (the steady window in steps, the cell's
step and switch-on), so its metrics are the row's; where the study samples the order, the
switch-on or a controller setting, the setup has the trajectory's own.
"""

from dataclasses import replace
from pathlib import Path

from fomc.errors import FomcInputError
from fomc.model.disturbance import Disturbance
from fomc.model.setup import LoopSetup, resolve_setup
from fomc.study.config import study_from_mapping
from fomc.study.sampling import sample
from fomc.study.store import MANIFEST, StoreError, read_manifest


def replay_config(store: Path, *, cell: int, trajectory: int, controller: str) -> LoopSetup:
    """The setup of one trajectory and controller of the store at ``store``, as the study ran
    it (a missing or corrupted manifest is a one-line StoreError, and so is a design file that
    changed since the run); ``fomc simulate --from`` runs it (:func:`fomc.apps.simulate.simulate`
    takes it as it is). A cell, trajectory or controller the store does not hold is an error
    naming the argument (``cell``, ...)."""
    from fomc.model.plants import get_plant

    manifest = read_manifest(store)
    if not isinstance(manifest.get("source"), dict):
        raise StoreError(Path(store) / MANIFEST, "holds no study source to replay",
                         "a store written by fomc run")  # fmt: skip
    study = study_from_mapping(manifest["source"])
    if not 0 <= cell < len(study.cells):
        raise FomcInputError("cell", cell, f"0 .. {len(study.cells) - 1}")
    if not 0 <= trajectory < study.trajectories:
        raise FomcInputError("trajectory", trajectory, f"0 .. {study.trajectories - 1}")
    chosen = study.cells[cell]
    if controller not in chosen.controllers:
        raise FomcInputError("controller", controller, ", ".join(chosen.controllers))
    _same_design(manifest, study, cell, store)
    scenario = sample(study.seed, chosen, [trajectory])
    plant = get_plant(chosen.system)
    settings = chosen.controllers[controller]
    changes = {name: float(values[0]) for name, values in scenario.settings.get(
        controller, {}).items()}  # fmt: skip
    t_on = chosen.control_on
    if scenario.control_on is not None:
        t_on = float(scenario.control_on[0])
        changes["t_on"] = t_on
    if changes:
        settings = replace(settings, **changes)
    return resolve_setup(
        plant,
        scenario=chosen.scenario,
        alpha=chosen.alpha if scenario.alpha is None else float(scenario.alpha[0]),
        period=chosen.period,
        constants=chosen.constants,
        theta=tuple(scenario.theta[0]),
        nominal_theta=plant.theta,  # the study's model: the nominal plant (its UPO, its gains)
        initial_state=tuple(scenario.initial_state[0]),
        disturbance=Disturbance.from_row(scenario.disturbance[0]),
        dt=chosen.dt,
        t_end=chosen.t_end,
        t_on=t_on,
        controllers=(settings,),
        tolerance=chosen.tolerance,
        steady_steps=chosen.steady_steps,
        orbit_rule=chosen.orbit_rule,
        harmonics=chosen.harmonics,
        memory=study.memory,
    )


def _same_design(manifest: dict, study, cell: int, store) -> None:
    """A design file read again must be the one the store was run with (its digest)."""
    now = study.cells[cell].uncertainty.resolved()["design"]
    if isinstance(now, str):
        return
    try:
        then = manifest["resolved"]["cells"][cell]["uncertainty"]["design"]
    except (KeyError, IndexError, TypeError):
        then = None
    if not isinstance(then, dict) or then.get("sha256") != now.get("sha256"):
        raise StoreError(Path(store) / MANIFEST, f"was run with another design file than "
                         f"{study.cells[cell].uncertainty.design.source} holds now",
                         "the design file the study ran with (its content changed)")  # fmt: skip
