"""One trajectory of a study, rebuilt from its results store as a ``fomc simulate`` run.

The store's manifest holds the study as it was run; the trajectory's scenario is sampled again
from (seed, cell, index), which gives exactly the values in its row, so the replay is the run
the table summarises, with the full time series and the figures of ``fomc simulate``.
"""

from pathlib import Path

from fomc.apps.simulate import SimulationConfig
from fomc.errors import FomcInputError
from fomc.model.disturbance import Disturbance
from fomc.study.config import study_from_mapping
from fomc.study.sampling import sample
from fomc.study.store import MANIFEST, StoreError, read_manifest


def replay_config(store: Path, *, cell: int, trajectory: int, controller: str) -> SimulationConfig:
    """The ``fomc simulate`` run of one trajectory of the store at ``store`` (a missing or
    corrupted manifest is a one-line StoreError)."""
    manifest = read_manifest(store)
    if not isinstance(manifest.get("source"), dict):
        raise StoreError(Path(store) / MANIFEST, "holds no study source to replay",
                         "a store written by fomc run")  # fmt: skip
    study = study_from_mapping(manifest["source"])
    if not 0 <= cell < len(study.cells):
        raise FomcInputError("--cell", cell, f"0 .. {len(study.cells) - 1}")
    if not 0 <= trajectory < study.trajectories:
        raise FomcInputError("--trajectory", trajectory, f"0 .. {study.trajectories - 1}")
    chosen = study.cells[cell]
    if controller not in chosen.controllers:
        raise FomcInputError("--controller", controller, ", ".join(chosen.controllers))
    scenario = sample(study.seed, chosen, [trajectory])
    return SimulationConfig(
        system=chosen.system,
        scenario=chosen.scenario,
        controllers=(chosen.controllers[controller],),
        alpha=chosen.alpha,
        period=chosen.period,
        constants=chosen.constants,
        theta=tuple(scenario.theta[0]),
        initial_state=tuple(scenario.initial_state[0]),
        disturbance=Disturbance.from_row(scenario.disturbance[0]),
        dt=chosen.dt,
        t_end=chosen.t_end,
        tolerance=chosen.tolerance,
        steady_periods=max(1, round(chosen.steady_steps / chosen.delay_steps)),
        orbit_rule=chosen.orbit_rule,
        harmonics=chosen.harmonics,
        save_every=1,
        memory=study.memory,
    )
