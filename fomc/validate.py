"""The bounds every input of fomc is checked against, and the checks themselves.

One place for the limits a study file, ``fomc simulate``, ``fomc chaos``, ``fomc example`` and the
library share (each argued where it is defined), and for the checks that turn any value a user can
write into a float, a vector or a flag or a :class:`~fomc.errors.FomcInputError` naming the field
and its allowed range (never another exception). Limits of the study file itself (its size,
nesting, cells) are :mod:`fomc.study.config`'s.
"""

import math
import re
from typing import Any

import numpy as np

from fomc.errors import FomcInputError

#: Trajectories of a study (or of ``fomc example``'s batch).
MAX_TRAJECTORIES = 10_000_000

#: Steps of dt per trajectory: 400 times the paper's horizon. The compressed memory's weight fit
#: checks every step of the horizon: ~1 s per 1e6 steps, measured (2 minutes at 1e8).
MAX_STEPS = 10_000_000
#: Steps of dt with full memory: each step sums the whole past, so a trajectory of N steps costs
#: N^2 / 2 history terms per state (5e11 at 1e6 steps, against 5e7 for the compressed memory's
#: ~50 terms a step); past this, only compressed memory is accepted.
MAX_FULL_MEMORY_STEPS = 1_000_000


def check_steps(field: str, given: object, steps: int, dt: float, *, full_memory: bool) -> None:
    """Refuse a horizon of more than :data:`MAX_STEPS` steps of ``dt`` (more than
    :data:`MAX_FULL_MEMORY_STEPS` with full memory), naming ``field`` (the option or dotted path
    that set the horizon). ``steps``: :func:`fomc.grid.step_count` of the horizon."""
    if steps > MAX_STEPS:
        raise FomcInputError(field, given, f"at most {MAX_STEPS:.0e} steps of dt = {dt:.6g} s "
                             f"(t_end <= {MAX_STEPS * dt:.6g} s)")  # fmt: skip
    if full_memory and steps > MAX_FULL_MEMORY_STEPS:
        raise FomcInputError(
            field, given, f"at most {MAX_FULL_MEMORY_STEPS:.0e} steps of dt = {dt:.6g} s with full "
            f"memory (t_end <= {MAX_FULL_MEMORY_STEPS * dt:.6g} s; its cost grows as the square of "
            "the steps), or compressed memory",
        )  # fmt: skip


#: Steps per UPO period (T / dt): the orbit search keeps every step of 16 periods of open loop.
MAX_STEPS_PER_PERIOD = 100_000
#: The lowest order: as alpha -> 0 the Caputo derivative tends to x - x(0), no longer a dynamics;
#: the compressed memory's fit fails below about 0.003 at tolerance 1e-13 (measured).
MIN_ALPHA = 0.01
#: Rows of the decimated time series (time points x series trajectories x controllers x cells).
MAX_SERIES_ROWS = 10_000_000
#: The engine's state bound (:func:`fomc.model.loop.run_loop`'s ``state_bound``): a state beyond
#: it stops a trajectory as OUT_OF_BOUNDS. Initial states, disturbance levels and tolerances are
#: bounded by it: a larger value stops every trajectory at its first step.
MAX_STATE = 1e6
#: Forcing angular frequencies [rad/s]: three orders of magnitude either side of the paper's (1
#: and 25 rad/s); beyond them the period follows to below a millisecond or above an hour.
FORCING_RANGE = (1e-3, 1e3)
#: A UPO period holds at most this many forcing periods: the orbit search starts the stability
#: check at every forcing phase in T (one start per forcing period), per orbit found.
MAX_FORCING_PERIODS = 100
#: The longest time [s] any setting may name before the step-count rules apply: about 30 years.
MAX_SECONDS = 1e9
#: What one chunk's full memory may take: every past right-hand side of every state (8 bytes).
MAX_CHUNK_BYTES = 16 * 2**30
#: The largest gain, rate or bound a controller setting may have. Physically: the explicit PECE
#: step is stable for a stiffness of about 1 / h^a (h^a ~ 0.005 at the default step), so a gain of
#: 1e6 already makes a trajectory diverge in its first steps; beyond it only overflow is new.
MAX_SETTING = 1e6


def check_vector(
    field: str,
    value: Any,
    size: int,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    high: float = MAX_SETTING,
) -> tuple[float, ...]:
    """``value`` as a tuple of ``size`` finite floats with |entry| <= ``high``; names ``field`` in
    the error otherwise (never raises anything else, whatever ``value`` is)."""
    array = None
    if value is not None and not isinstance(value, (bool, str, bytes, dict)):
        try:
            array = np.atleast_1d(np.asarray(value, dtype=np.float64))
        except (TypeError, ValueError, OverflowError):
            array = None
    if array is not None and any(isinstance(v, bool) for v in np.ravel(np.asarray(value, object))):
        array = None  # true/false are not gains
    if array is None or array.ndim != 1 or array.shape[0] != size or not np.all(np.isfinite(array)):
        raise FomcInputError(field, value, f"{size} finite numbers")
    if np.any(np.abs(array) > high):
        raise FomcInputError(field, value, f"{size} numbers of magnitude <= {high:g}")
    if positive and np.any(array <= 0):
        raise FomcInputError(field, value, "every entry > 0")
    if nonnegative and np.any(array < 0):
        raise FomcInputError(field, value, "every entry >= 0")
    return tuple(float(v) for v in array)


def check_number(
    field: str,
    value: Any,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    allowed: str | None = None,
) -> float:
    """``value`` as a float in [low, high] (or (low, high] with ``low_open``); booleans, strings
    and integers too large for a float are refused, the error saying ``allowed`` (default: the
    range)."""
    number = math.nan
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:
            number = math.nan
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        bracket = "(" if low_open else "["
        raise FomcInputError(field, value, allowed or f"a number in {bracket}{low:g}, {high:g}]")
    return number


def check_flag(field: str, value: Any) -> bool:
    """``value`` as a bool: only true or false (a string such as "no" is not false)."""
    if not isinstance(value, (bool, np.bool_)):
        raise FomcInputError(field, value, "true or false")
    return bool(value)


#: The target rules of the orbit search: the orbit the shadowing test picks, the largest or the
#: smallest unstable orbit, or orbit K of the search's list.
RULES = ("shadowed", "largest", "smallest", "index:K")
#: The largest K of "index:K": a search keeps at most ``starts`` (24 by default) distinct orbits.
MAX_ORBIT_INDEX = 999
_INDEX_RULE = re.compile(r"index:([0-9]{1,3})")


def parse_orbit_rule(rule: object, field: str = "plant.orbit_rule") -> tuple[str, int | None]:
    """``rule`` as (kind, K): ("shadowed" | "largest" | "smallest", None) or ("index", K).

    The one parser of target rules (a study file's ``plant.orbit_rule``, ``fomc upo --rule``);
    anything else is a :class:`FomcInputError` naming ``field`` and the allowed forms. Whether
    orbit K exists is known only after the search (:func:`find_orbits` says so, naming ``field``).
    """
    if isinstance(rule, str):
        if rule in RULES[:3]:
            return rule, None
        match = _INDEX_RULE.fullmatch(rule)
        if match:
            return "index", int(match.group(1))
    raise FomcInputError(
        field, rule, f"shadowed, largest, smallest or index:K with K = 0 .. {MAX_ORBIT_INDEX}"
    )
