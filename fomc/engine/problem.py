"""The problem object: a commensurate Caputo system the engine can march, written once in Taichi.

A problem is data plus small Taichi functions. The engine integrates

    D^a y(t) = F(t, y(t); p, past),    y(0) = y0,    0 < a <= 1,    Caputo, lower terminal 0,

for B trajectories at once, each with its own initial state ``y0`` (row of a ``(B, n_state)`` array)
and parameter row ``p`` (row of a ``(B, n_params)`` array).

To define a problem (one module, then an entry in :mod:`fomc.model.problems`):

1. Say ``n_state`` and ``n_params`` and name the components (``state_names``, ``param_names``).
2. Write ``rhs`` as a ``@ti.func`` with the signature
   ``rhs(t, y, traj, step, params: ti.template(), past: ti.template()) -> ti.Vector(n_state)``:
   ``t = step * dt`` is the time (float), ``y`` the state (``ti.Vector`` of ``n_state`` f64),
   ``traj`` the trajectory's row (int), ``params[traj, j]`` its parameters, and ``past`` the
   trajectory's own history on the grid, read with :func:`past_value`.
3. If ``rhs`` reads delayed values, set ``max_delay`` (time units) to the longest delay it reads;
   the engine keeps that much history (a ring buffer) and nothing more.
4. Optionally record ``n_aux`` auxiliary signals per grid point (a control input u, say, whose
   delayed value u(t - T) a controller needs): ``aux(t, y, traj, step, params, past) ->
   ti.Vector(n_aux)`` is evaluated on each accepted state and stored in ``past`` as channels
   ``n_state .. n_state + n_aux - 1`` (and saved beside the states, named by ``aux_names``).
   Where the right side and the aux signals share their work (a closed loop's control law feeds
   both), give also ``rhs_aux(t, y, traj, step, params, past) -> (f, signals)``, equal to
   ``(rhs(...), aux(...))`` bit for bit: the engine then evaluates that work once per accepted
   state instead of twice. It is called after the state at ``step`` is stored and before its
   signals are, so it must not read the signals of the current step (a delay of at least one
   step, as every delayed read has). At step 0 the engine calls it twice: for the signals at 0,
   then, once they fill the prehistory, for f_0 (whose delayed reads see that prehistory).
5. Optionally give ``state_check(t, y, traj, params) -> i32``: 0 when the state is admissible,
   else a code >= 16 (see :class:`fomc.engine.status.Status`); the trajectory then stops with it.
6. Optionally tabulate ``n_tabulated`` signals of t alone that repeat with the ring's period
   (``max_delay``, a whole number of steps P = ``ceil(max_delay / dt - 1e-9)``), such as a target
   orbit: ``tabulate(t, traj, params) -> ti.Vector(n_tabulated)``. The engine evaluates it once
   per trajectory, on the grid steps 0 .. P of one period, into channels ``n_channels .. +
   n_tabulated - 1`` of ``past``; ``rhs`` and ``aux`` read signal j at grid ``step`` as
   :func:`periodic_value` ``(past, traj, n_channels + j, step, P)`` instead of evaluating it at
   every step (a table lookup for, say, a 32-harmonic series). P comes from the problem's own
   parameters (the closed loop's ``delay_steps``), not from the shape of ``past``, which the NumPy
   implementation (:mod:`fomc.engine.reference`) lays out differently.

What to watch of a run (running metrics, without a stored time series) is not part of the
problem: it is an :class:`~fomc.engine.observer.Observer` given to ``solve``.

A Taichi trap met while writing the engine: a vector ``f`` bound before the time loop and rebound
inside a nested ``if`` (then handed to a ``ti.func`` whose parameter was also named ``f``) kept its
old value, silently; other rebindings (``y = y_new``) behave. The rule was not isolated, so give
values computed in a nested block names of their own.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

import taichi as ti

from fomc.engine import runtime  # noqa: F401  (configures Taichi before any ti.func is made)


@ti.func
def past_value(past: ti.template(), traj: ti.i32, channel: ti.i32, step: ti.i32) -> ti.f64:
    """Value of ``channel`` (state component, or ``n_state + j`` for aux signal j) at grid ``step``.

    Steps before 0 return the value at step 0 (constant prehistory). The engine guarantees the
    steps ``current - window .. current`` are held, where ``window >= max_delay / dt``.
    """
    window = past.shape[2] - 1
    slot = window  # the last slot keeps the value at step 0 for the prehistory
    if step >= 0:
        slot = step % window
    return past[traj, channel, slot]


@ti.func
def periodic_value(past: ti.template(), traj, channel, step, period_steps):
    """A tabulated signal (item 6 of the module docstring) at grid ``step``: slot ``step mod P``
    of its channel, ``period_steps`` = P."""
    return past[traj, channel, step % period_steps]


@ti.func
def is_finite(x: ti.f64) -> ti.i32:
    """1 when ``x`` is finite. Tests the exponent bits, which fast-math cannot optimise away."""
    bits = ti.bit_cast(x, ti.u64)
    return ti.i32(((bits >> 52) & ti.u64(0x7FF)) != ti.u64(0x7FF))


@dataclass(frozen=True, eq=False)
class FractionalProblem:
    """A commensurate fractional system: sizes, names and the Taichi functions of its right side.

    Identity semantics (``eq=False``): the engine compiles one kernel per problem object.
    """

    name: str
    n_state: int
    n_params: int
    rhs: Callable
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    max_delay: float = 0.0
    n_aux: int = 0
    aux: Callable | None = None
    aux_names: tuple[str, ...] = field(default=())
    rhs_aux: Callable | None = None
    state_check: Callable | None = None
    n_tabulated: int = 0
    tabulate: Callable | None = None
    description: str = ""
    default_params: tuple[float, ...] = field(default=())
    default_initial_state: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        if len(self.state_names) != self.n_state:
            raise ValueError(f"{self.name}: {self.n_state} states but names {self.state_names}")
        if len(self.param_names) != self.n_params:
            raise ValueError(f"{self.name}: {self.n_params} params but names {self.param_names}")
        if (self.n_aux > 0) != (self.aux is not None):
            raise ValueError(f"{self.name}: n_aux={self.n_aux} needs an aux function and back")
        if self.rhs_aux is not None and self.aux is None:
            raise ValueError(f"{self.name}: rhs_aux returns aux signals, so it needs aux too")
        if self.aux_names and len(self.aux_names) != self.n_aux:
            raise ValueError(f"{self.name}: {self.n_aux} aux signals but names {self.aux_names}")
        if self.max_delay < 0:
            raise ValueError(f"{self.name}: max_delay must be >= 0")
        if (self.n_tabulated > 0) != (self.tabulate is not None):
            raise ValueError(f"{self.name}: n_tabulated > 0 needs a tabulate function, and back")
        if self.n_tabulated > 0 and self.max_delay <= 0:
            raise ValueError(f"{self.name}: tabulated signals repeat with max_delay, which is 0")

    @property
    def n_channels(self) -> int:
        """Channels of the history ring: the states, then the aux signals (the tabulated signals,
        if any, follow them in ``past``)."""
        return self.n_state + self.n_aux
