"""What to watch of a run, kept apart from what to solve (as diffrax keeps ``SaveAt`` apart).

An :class:`Observer` is called on every accepted state of every trajectory (step 0 included,
after its aux signals are recorded) as
``observe(t, y, traj, step, params, past, observed, settings)`` and updates the trajectory's row
``observed[traj, 0 .. n_observed - 1]``: running sums, last times, peaks, whatever needs no stored
time series. ``params`` and ``past`` are the problem's (read-only here), ``settings[traj, j]`` the
observer's own per-trajectory numbers (``n_settings`` of them: a tolerance, a reference orbit),
so the problem, its parameter rows and its compiled right-hand side are the same whether a run
is observed or not. The row starts from ``initial`` and is returned as ``Solution.observed``,
named by ``names``.

An observer may tabulate ``n_tabulated`` signals of t alone that repeat with the problem's
period (a reference orbit), as a problem may (:mod:`fomc.engine.problem`, item 6):
``tabulate(t, traj, params, settings) -> ti.Vector(n_tabulated)``, evaluated by the engine once per
trajectory on the grid steps of one period into the channels of ``past`` that follow the
problem's own (``problem.n_channels + problem.n_tabulated + j``), read back with
:func:`~fomc.engine.problem.periodic_value`.

Observers compare by identity (``eq=False``): the engine compiles one kernel per (problem,
observer, memory) and reuses it.
"""

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, eq=False)
class Observer:
    """``observe`` (a ``ti.func``), the ``initial`` value and ``names`` of each observed number,
    ``n_settings``: the width of the observer's own parameter rows, and optionally the signals it
    tabulates (``n_tabulated``, ``tabulate``)."""

    name: str
    observe: Callable
    initial: tuple[float, ...]
    names: tuple[str, ...]
    n_settings: int
    n_tabulated: int = 0
    tabulate: Callable | None = None

    def __post_init__(self) -> None:
        if len(self.names) != len(self.initial) or not self.initial:
            raise ValueError(f"{self.name}: one name per observed value, at least one")
        if self.n_settings < 0:
            raise ValueError(f"{self.name}: n_settings must be >= 0")
        if (self.n_tabulated > 0) != (self.tabulate is not None):
            raise ValueError(f"{self.name}: n_tabulated > 0 needs a tabulate function, and back")

    @property
    def n_observed(self) -> int:
        return len(self.initial)
