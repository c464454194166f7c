"""What a global sensitivity analysis is asked to do: :class:`SensitivitySettings`, from a study
file's ``[analysis.sensitivity]`` table, from ``fomc.sensitivity(...)``'s keywords or from
``fomc sensitivity``'s options, each checked here (a mistake names its field: the dotted path
``analysis.sensitivity.n`` in a file, the keyword ``n`` from Python, the option ``--n`` on the
command line).

::

    [analysis.sensitivity]
    n = 256                      # Sobol' base sample, a power of 2: n (d + 2) runs per controller
    metrics = ["converged", "periodicity_time"]     # default: METRICS_DEFAULT
    quantities = ["theta3", "alpha"]   # default: every quantity the study draws from a law
    controllers = ["adaptive"]         # default: every controller of the study
    morris = 10                  # Morris trajectories (d + 1 runs each; 0: no screening)
    levels = 4                   # Morris grid levels
    resamples = 1000             # bootstrap resamples of each interval
    confidence = 0.95            # the intervals' level
    seed = 7                     # default: the study's seed

This module imports nothing of :mod:`fomc.study.config`, which calls :func:`check_analysis` on a
study file's ``[analysis]`` table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from fomc.errors import FomcInputError

#: The metrics a sensitivity analysis may take, by their names in trajectories.parquet
#: (:mod:`fomc.metrics`), each with how it enters the analysis (see
#: :mod:`fomc.study.sensitivity`: censored values, the log scale).
METRICS = {
    "converged": "success: 1 where the run converged, 0 where not (a run that stopped: 0)",
    "steady_state_error": "log10 of the RMS tracking error over the steady window (floored at "
                          "1e-16); a run that stopped enters at the largest value of the runs "
                          "that finished",
    "steady_state_error_max": "log10 of the maximum tracking error over the steady window (as "
                              "steady_state_error)",
    "convergence_time": "seconds after switch-on; a run that never converged enters at t_end - "
                        "t_on, the horizon (censored; t_on the design's earliest switch-on)",
    "periodicity_time": "seconds after switch-on until the motion is T-periodic; never: t_end - "
                        "t_on (censored, as convergence_time)",
    "control_rms": "log10 of the control effort, the RMS of u after switch-on; a run that "
                   "stopped enters at the largest value of the runs that finished",
    "control_peak": "log10 of the maximum of |u| after switch-on (as control_rms)",
}  # fmt: skip
METRICS_DEFAULT = ("converged", "steady_state_error", "convergence_time", "periodicity_time",
                   "control_rms")  # fmt: skip
#: The keys of ``[analysis]`` and of ``[analysis.sensitivity]``.
ANALYSES = ("sensitivity",)
#: Sobol' base samples: a power of 2 (the sequence's balance) of at least MIN_N (below, the
#: bootstrap intervals of d >= 3 quantities are wider than the indices' range) and at most MAX_N.
MIN_N = 64
MAX_N = 2**20
MAX_MORRIS = 10_000
MAX_RESAMPLES = 100_000
MAX_LEVELS = 16


@dataclass(frozen=True)
class SensitivitySettings:
    """See the module docstring; None: the study's (quantities, controllers, seed)."""

    n: int = 256
    metrics: tuple[str, ...] = METRICS_DEFAULT
    quantities: tuple[str, ...] | None = None
    controllers: tuple[str, ...] | None = None
    morris: int = 10
    levels: int = 4
    resamples: int = 1000
    confidence: float = 0.95
    seed: int | None = None

    def resolved(self) -> dict[str, Any]:
        return {item.name: (list(v) if isinstance(v := getattr(self, item.name), tuple) else v)
                for item in fields(self)}  # fmt: skip


KEYS = tuple(item.name for item in fields(SensitivitySettings))


def _integer(value, field: str, low: int, high: int, extra: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise FomcInputError(field, value, f"an integer in [{low}, {high}]{extra}")
    return value


def _names(value, field: str, allowed: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value or len(value) > 1000 or \
            not all(isinstance(v, str) for v in value):  # fmt: skip
        raise FomcInputError(field, value, f"a non-empty list of names among {allowed}")
    if len(set(value)) != len(value):
        raise FomcInputError(field, value, "each name once")
    return tuple(value)


def parse(data: Any, prefix: str = "", base: SensitivitySettings | None = None
          ) -> SensitivitySettings:  # fmt: skip
    """``base`` (default: the defaults) with the settings of ``data`` (a mapping of
    :data:`KEYS`; None values are left out), each checked: a mistake is a FomcInputError naming
    ``prefix + key``."""
    base = base or SensitivitySettings()
    where = prefix.rstrip(".") or "settings"
    if not isinstance(data, dict):
        raise FomcInputError(where, data, f"a table of {', '.join(KEYS)}")
    changes: dict[str, Any] = {}
    for key, value in data.items():
        field = f"{prefix}{key}"
        if key not in KEYS:
            raise FomcInputError(field, value, f"a key among {', '.join(KEYS)}")
        if value is None:
            continue
        if key == "n":
            _integer(value, field, MIN_N, MAX_N, " and a power of 2 (the Sobol' sequence's "
                     "balance holds for powers of 2)")  # fmt: skip
            if value & (value - 1):
                raise FomcInputError(field, value, f"a power of 2 in [{MIN_N}, {MAX_N}] (the "
                                     "Sobol' sequence's balance holds for powers of 2)")
        elif key == "metrics":
            value = _names(value, field, ", ".join(METRICS))
            unknown = [m for m in value if m not in METRICS]
            if unknown:
                raise FomcInputError(field, unknown[0], f"a metric among {', '.join(METRICS)}")
        elif key in ("quantities", "controllers"):
            value = _names(value, field, "the study's" if key == "controllers" else
                           "the quantities the study draws from a law")  # fmt: skip
        elif key == "morris":
            _integer(value, field, 0, MAX_MORRIS, " (Morris trajectories; 0: no screening)")
        elif key == "levels":
            _integer(value, field, 2, MAX_LEVELS)
            if value % 2:
                raise FomcInputError(field, value, f"an even number of levels in [2, "
                                     f"{MAX_LEVELS}] (Morris's balanced steps)")  # fmt: skip
        elif key == "resamples":
            _integer(value, field, 100, MAX_RESAMPLES, " (bootstrap resamples)")
        elif key == "confidence":
            number = value if isinstance(value, (int, float)) and not isinstance(value, bool) \
                else None  # fmt: skip
            if number is None or not math.isfinite(number) or not 0.5 <= number < 1:
                raise FomcInputError(field, value, "a level in [0.5, 1), e.g. 0.95")
            value = float(value)
        elif key == "seed":
            _integer(value, field, 0, 2**63 - 1)
        changes[key] = value
    return replace(base, **changes)


def check_names(settings: SensitivitySettings, drawn: list[str], controllers: list[str],
                prefix: str = "", require_drawn: bool = True) -> None:  # fmt: skip
    """Whether the quantities and controllers named exist in the study (``drawn``: the
    quantities it draws from a law, in order) and, with ``require_drawn``, whether it draws
    any; a FomcInputError naming the field otherwise."""
    if not drawn and (require_drawn or settings.quantities):
        raise FomcInputError(f"{prefix}quantities" if settings.quantities else "uncertainty",
                             "no quantity drawn from a law", "at least one uncertain quantity "
                             "(a law in [uncertainty.quantities]): a study whose scenarios are "
                             "all the same has no sensitivity")  # fmt: skip
    for key, names, allowed in (("quantities", settings.quantities, drawn),
                                ("controllers", settings.controllers, controllers)):  # fmt: skip
        for name in names or ():
            if name not in allowed:
                raise FomcInputError(f"{prefix}{key}", name, f"a name among "
                                     f"{', '.join(allowed)}" + (" (the quantities the study "
                                     "draws from a law)" if key == "quantities" else ""))


def check_analysis(data: Any, cells) -> list[FomcInputError]:
    """A study file's ``[analysis]`` table checked against its resolved ``cells``: the mistakes
    (none, or the first of each analysis)."""
    prefix = "analysis."
    if not isinstance(data, dict):
        return [FomcInputError("analysis", data, "a table of analyses: [analysis.sensitivity]")]
    errors = []
    for key, value in data.items():
        if key not in ANALYSES:
            errors.append(FomcInputError(f"{prefix}{key}", value,
                                         f"a key among {', '.join(ANALYSES)}"))  # fmt: skip
            continue
        try:
            settings = parse(value, f"{prefix}{key}.")
            cell = cells[0]
            drawn = [q.name for q, _ in cell.uncertainty.drawn]
            # a study without laws still runs (fomc run); fomc sensitivity refuses it
            check_names(settings, drawn, list(cell.controllers), f"{prefix}{key}.",
                        require_drawn=False)  # fmt: skip
        except FomcInputError as error:
            errors.append(error)
    return errors
