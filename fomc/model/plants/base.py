"""The plant contract: a control-affine Caputo system in chain form (paper, eq. nonlinear_system).

    D^a x_i = x_{i+1}                                  i = 1 .. n-1
    D^a x_n = f(t, x) + F(t, x)^T theta + d(t) + g(t, x) u(t)

A plant is data plus three small Taichi functions, written once and used by every path (the batched
engine, the harmonic-balance orbit search, the gain rule of the linear controller, the tests):

1. ``n`` (states), ``theta_names`` and nominal ``theta`` (m unknown parameters: the controller
   never reads them), ``constant_names`` and ``constants`` (known constants such as the forcing
   amplitude and frequency: plant and controllers both read them).
2. ``known(t, x, c) -> f64``: f(t, x); ``regressor(t, x, c) -> ti.Vector(m)``: F(t, x);
   ``gain(t, x, c) -> f64``: g(t, x), nonzero. ``x`` is a ``ti.Vector(n)``, ``c`` a
   ``ti.Vector(len(constants))``, ``t`` the time [s]. A sine or cosine of time (a forcing) is
   best written with :mod:`fomc.engine.trig` (``trig.cos(c[0] * t)``): plain arithmetic, which
   the compiler computes once for all the evaluations of a step that share it, where it must
   call libm's ``ti.cos`` again each time.
3. ``period``: the UPO period T [s]; ``alpha``: the default order; ``initial_state``: x(0).
4. ``forcing_constant``: the name of the constant that is the forcing's angular frequency (the
   orbit search uses the forcing period's symmetry). Optionally ``admissible(x) -> i32``: 0
   while the state is in the model's domain, else a
   :class:`~fomc.engine.status.Status` code >= 16 (the Gyro's regressor is singular at |x1| = pi).
5. ``defaults``: a :class:`PlantDefaults`, the paper's choices for this plant (the step dt, the
   switch-on after ``t_on_periods`` periods, the disturbance, the adaptive law's theta_hat(0),
   k_hat(0), gamma, gamma_k): the defaults of every command and study, filled in by
   :func:`fomc.model.setup.resolve_setup`; ``scenarios``: named overrides of ``alpha``, ``period``
   and ``constants`` (the paper's printed values, a chaotic variant, ...).

Then declare it: an entry point ``fomc.plants`` of your own package (``examples/fomc-van-der-pol``),
or one line in ``_REGISTRY`` of :mod:`fomc.model.plants`. ``fomc/model/plants/duffing.py``
is the worked example.
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import taichi as ti

from fomc.engine import runtime  # noqa: F401  (configures Taichi before any ti.func is made)
from fomc.engine.runtime import ensure_runtime
from fomc.model.disturbance import Disturbance


@dataclass(frozen=True)
class Scenario:
    """A named setting of a plant: order, UPO period, known constants, and why it exists."""

    name: str
    alpha: float
    period: float
    constants: tuple[float, ...]
    note: str = ""


@dataclass(frozen=True)
class PlantDefaults:
    """The paper's choices for one plant: what a run of it uses where the user says nothing.

    ``dt``: the requested step [s] (adjusted to T / round(T / dt)); ``t_on_periods``: the
    controller switches on at t_on = t_on_periods T; ``disturbance``: d(t); ``theta_hat0``,
    ``k_hat0``, ``gamma``, ``gamma_k``: the adaptive law's initial estimates and adaptation rates
    (None: the plant has no paper value, and the adaptive controller needs them given)."""

    dt: float = 0.005
    t_on_periods: int = 4
    disturbance: Disturbance = field(default_factory=Disturbance)
    theta_hat0: tuple[float, ...] | None = None
    k_hat0: float | None = None
    gamma: tuple[float, ...] | None = None
    gamma_k: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, float) and np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"PlantDefaults.dt: {self.dt!r}, expected a float > 0")
        if isinstance(self.t_on_periods, bool) or not isinstance(self.t_on_periods, int) or (
            self.t_on_periods < 0
        ):
            raise ValueError(f"PlantDefaults.t_on_periods: {self.t_on_periods!r}, an integer >= 0")
        if not isinstance(self.disturbance, Disturbance):
            raise ValueError("PlantDefaults.disturbance: a fomc.model.disturbance.Disturbance")
        for name in ("theta_hat0", "gamma"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(float(v) for v in value))
        for name in ("k_hat0", "gamma_k"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))

    def t_on(self, period: float) -> float:
        """The default switch-on [s]: ``t_on_periods`` periods T (the one rule; read by
        :func:`fomc.model.loop.switch_on_time` and :func:`fomc.model.setup.resolve_setup`)."""
        return self.t_on_periods * period


@dataclass(frozen=True, eq=False)
class Plant:
    """One plant of the chain form above (identity semantics: kernels are compiled per plant)."""

    name: str
    n: int
    theta_names: tuple[str, ...]
    theta: tuple[float, ...]
    constant_names: tuple[str, ...]
    constants: tuple[float, ...]
    known: Callable
    regressor: Callable
    gain: Callable
    period: float
    alpha: float
    initial_state: tuple[float, ...]
    defaults: PlantDefaults = field(default_factory=PlantDefaults)
    scenarios: Mapping[str, Scenario] = field(default_factory=dict)
    admissible: Callable | None = None
    forcing_constant: str | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if len(self.theta) != len(self.theta_names):
            raise ValueError(f"{self.name}: theta and theta_names differ in length")
        if len(self.constants) != len(self.constant_names):
            raise ValueError(f"{self.name}: constants and constant_names differ in length")
        if len(self.initial_state) != self.n:
            raise ValueError(f"{self.name}: initial_state needs {self.n} entries")
        for name in ("theta_hat0", "gamma"):
            value = getattr(self.defaults, name)
            if value is not None and len(value) != len(self.theta):
                raise ValueError(f"{self.name}: defaults.{name} needs {len(self.theta)} entries")

    @property
    def m(self) -> int:
        return len(self.theta)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(f"x{i + 1}" for i in range(self.n))

    def forcing_period(self, constants=None) -> float | None:
        """2 pi / (the angular frequency named by ``forcing_constant``), or None if unforced."""
        if self.forcing_constant is None:
            return None
        values = self.constants if constants is None else constants
        return 2.0 * np.pi / float(values[self.constant_names.index(self.forcing_constant)])

    def scenario(self, name: str) -> Scenario:
        from fomc.errors import FomcInputError

        if name not in self.scenarios:
            raise FomcInputError("scenario", name, ", ".join(sorted(self.scenarios)))
        return self.scenarios[name]


def named_values(kind: str, names, nominal, given: Any) -> tuple[float, ...]:
    """``given`` (None: ``nominal``; a full sequence; or a mapping name -> value overriding
    ``nominal``) as a full tuple of finite floats; a wrong name or size is a FomcInputError naming
    ``kind.name``."""
    from fomc.errors import FomcInputError

    names = list(names)
    values = [float(v) for v in nominal]

    def finite(field: str, value: Any) -> float:
        try:
            number = float("nan") if isinstance(value, bool) else float(value)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an integer of 400 digits
            number = float("nan")
        if not np.isfinite(number):
            raise FomcInputError(field, value, "a finite number")
        return number

    if given is None:
        return tuple(values)
    if isinstance(given, Mapping):
        for name, value in given.items():
            if name not in names:
                raise FomcInputError(f"{kind}.{name}", value, ", ".join(names))
            values[names.index(name)] = finite(f"{kind}.{name}", value)
        return tuple(values)
    if not isinstance(given, (list, tuple, np.ndarray)):
        raise FomcInputError(kind, given, f"a table of name = value or {len(names)} numbers")
    given = tuple(given)
    if len(given) != len(names):
        raise FomcInputError(kind, given, f"{len(names)} numbers ({', '.join(names)})")
    return tuple(finite(f"{kind}[{i}]", v) for i, v in enumerate(given))


_evaluators: dict[Plant, Callable] = {}


def _evaluator(plant: Plant) -> Callable:
    n, m, n_c = plant.n, plant.m, len(plant.constants)
    vector_x = ti.types.vector(n, ti.f64)
    vector_c = ti.types.vector(n_c, ti.f64)
    array1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
    array2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
    known, regressor, gain = plant.known, plant.regressor, plant.gain

    @ti.kernel
    def evaluate(t: array1, x: array2, c: array1, f: array1, big_f: array2, g: array1):
        for k in range(t.shape[0]):
            state = vector_x(0.0)
            for i in ti.static(range(n)):
                state[i] = x[k, i]
            constants = vector_c(0.0)
            for i in ti.static(range(n_c)):
                constants[i] = c[i]
            f[k] = known(t[k], state, constants)
            row = regressor(t[k], state, constants)
            for j in ti.static(range(m)):
                big_f[k, j] = row[j]
            g[k] = gain(t[k], state, constants)

    return evaluate


def evaluate_plant(
    plant: Plant, t: np.ndarray, x: np.ndarray, constants: Any = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """f (N,), F (N, m) and g (N,) at times ``t`` (N,) and states ``x`` (N, n), from the plant's
    own Taichi functions (so NumPy-side analyses use exactly the engine's dynamics)."""
    ensure_runtime()
    if plant not in _evaluators:
        _evaluators[plant] = _evaluator(plant)
    t = np.ascontiguousarray(np.atleast_1d(t), dtype=np.float64)
    x = np.ascontiguousarray(np.reshape(x, (t.shape[0], plant.n)), dtype=np.float64)
    c = np.ascontiguousarray(plant.constants if constants is None else constants, dtype=np.float64)
    f = np.empty(t.shape[0])
    big_f = np.empty((t.shape[0], plant.m))
    g = np.empty(t.shape[0])
    _evaluators[plant](t, x, c, f, big_f, g)
    return f, big_f, g


def drift(
    plant: Plant, t: np.ndarray, x: np.ndarray, theta: Any = None, constants: Any = None
) -> np.ndarray:
    """The uncontrolled, undisturbed right side of D^a x_n: f + F^T theta, shape (N,)."""
    f, big_f, _ = evaluate_plant(plant, t, x, constants)
    theta = np.asarray(plant.theta if theta is None else theta, dtype=np.float64)
    return f + big_f @ theta
