"""Find the period-T orbits of a plant, check which are unstable, pick the target, cross-check it.

1. Starts: the Fourier series of one-period windows of open-loop trajectories (the chaotic
   trajectory passes near the UPOs embedded in its attractor) plus a few low-harmonic guesses.
2. Newton on the harmonic-balance equations from each start
   (:func:`fomc.orbits.harmonic_balance.solve_harmonic_balance`); distinct solutions are kept
   (two are the same orbit when they agree up to a shift by a multiple of the forcing period).
3. Instability, by simulation: the open loop (Caputo, from t = 0) is started on the orbit at each
   phase the forcing allows (x*(k T_f) for k T_f < T: a shift of a T-periodic orbit by a forcing
   period T_f is an orbit too) and marched ``check_periods`` periods. A start "leaves" when the
   distance max_t ||x - x*|| over the last period exceeds ``growth`` times that over the first, or
   a tenth of the orbit's amplitude, and 1e-6. The orbit is unstable when every start leaves: a
   Caputo start is never exactly on the orbit (it lacks the orbit's past), and a start whose
   mismatch happens to be large may leave the basin of a stable orbit; one start pulled in is
   evidence enough of stability. The table reports the start that began closest.
4. Cross-check of every orbit against a time-domain orbit stabilised by delayed feedback: the
   exact-model Pyragas loop started on x*(0) for ``cross_check_periods`` periods, for a few gain
   pairs in one batch, on compressed memory (tolerance 1e-10); the best difference
   max_t ||x(t) - x*(t)|| over the last period is kept. An orbit within 0.1 is "confirmed".
5. Target rule (``rule``), among the unstable orbits, confirmed ones first: ``"shadowed"``
   (default: the one the open-loop trajectory follows most closely over a whole period),
   ``"largest"`` / ``"smallest"`` (amplitude), or ``"index:K"`` (any orbit, by its place in the
   list, which is sorted by amplitude then mean).

Results are cached on disk (JSON) keyed by plant (its name and a hash of its module's source,
:func:`fomc.provenance.plant_code_digest`), theta, constants, order, period and settings:
``$FOMC_CACHE_DIR`` or ``~/.cache/fomc``.
"""

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fomc.engine.runtime import keeping_deferred
from fomc.errors import FomcInputError
from fomc.model.loop import adjusted_step, run_loop
from fomc.model.plants.base import Plant
from fomc.orbits.harmonic_balance import Orbit, series_of, solve_harmonic_balance
from fomc.provenance import plant_code_digest
from fomc.validate import parse_orbit_rule

SEARCH_VERSION = 4  # 4: the cross-check runs on compressed memory


@dataclass(frozen=True)
class FoundOrbit:
    """One orbit with its checks: ``unstable``, the distance growth over ``check_periods``, how
    closely the open-loop trajectory shadows it (``shadow_distance``), its amplitude."""

    orbit: Orbit
    unstable: bool
    first_period_distance: float
    last_period_distance: float
    shadow_distance: float
    amplitude: float
    minimal_period: float
    cross_check_distance: float = float("nan")
    cross_check_control: float = float("nan")
    cross_check_gains: tuple[float, ...] = ()

    @property
    def confirmed(self) -> bool:
        """Delayed feedback on the exact model holds the loop within 0.1 of this orbit."""
        return bool(self.cross_check_distance < 0.1)

    def to_dict(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k != "orbit"}
        out["unstable"] = bool(self.unstable)
        out["orbit"] = self.orbit.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "FoundOrbit":
        values = dict(data)
        values["orbit"] = Orbit.from_dict(values["orbit"])
        values["cross_check_gains"] = tuple(values["cross_check_gains"])
        return cls(**values)


@dataclass(frozen=True)
class OrbitSearch:
    """Everything :func:`find_orbits` found, the chosen target and its cross-check."""

    plant: str
    alpha: float
    period: float
    theta: tuple[float, ...]
    constants: tuple[float, ...]
    harmonics: int
    orbits: tuple[FoundOrbit, ...]
    rule: str
    target_index: int | None
    dt: float
    starts: int
    from_cache: bool = field(default=False, compare=False)

    @property
    def target(self) -> Orbit:
        if self.target_index is None:
            raise FomcInputError(
                "upo",
                "no unstable period-T orbit found",
                "a plant and period with an unstable orbit (try more harmonics or starts)",
            )
        return self.orbits[self.target_index].orbit

    def to_dict(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k not in ("orbits", "from_cache")}
        out["orbits"] = [o.to_dict() for o in self.orbits]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "OrbitSearch":
        values = dict(data)
        values["orbits"] = tuple(FoundOrbit.from_dict(o) for o in values["orbits"])
        values["theta"] = tuple(values["theta"])
        values["constants"] = tuple(values["constants"])
        return cls(**values, from_cache=True)

    def table(self) -> str:
        lines = [
            f"{self.plant}: orbits of period T = {self.period:.6g} at alpha = {self.alpha:g} "
            f"({self.harmonics} harmonics, {self.starts} starts, rule {self.rule!r})",
            "  #  mean(x1)  amplitude  min.period  residual  first->last period distance  "
            "shadow  unstable  Pyragas check (distance, max|u|, gains)",
        ]
        for index, found in enumerate(self.orbits):
            mark = "*" if index == self.target_index else " "
            lines.append(
                f"{mark}{index:2d}  {found.orbit.coefficients[0, 0]:+8.4f}  "
                f"{found.amplitude:9.4f}  "
                f"{found.minimal_period:10.4f}  {found.orbit.residual:8.1e}   "
                f"{found.first_period_distance:9.2e} -> {found.last_period_distance:9.2e}      "
                f"{found.shadow_distance:7.3f}   {'yes' if found.unstable else 'no ':3s}     "
                f"{found.cross_check_distance:8.2e} {found.cross_check_control:8.2e} "
                f"{found.cross_check_gains}"
            )
        lines.append(
            "(* target. distance: max over a period of ||x - x*||; shadow: closest whole-period "
            "approach of the open-loop trajectory; Pyragas check: exact-model delayed feedback "
            "started on x*(0), distance to x* over its last period, best of the gains tried)"
        )
        return "\n".join(lines)


def _cache_path(key: dict) -> Path:
    root = Path(os.environ.get("FOMC_CACHE_DIR", Path.home() / ".cache" / "fomc")) / "upo"
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    return root / f"{key['plant']}-{digest}.json"


def _same_orbit(a: Orbit, b: Orbit, shifts: np.ndarray, tolerance: float = 1e-6) -> bool:
    t = np.linspace(0.0, a.period, 256, endpoint=False)
    base = a(t)
    return any(
        np.max(np.abs(base - b(t + s))) < tolerance * max(1.0, a.amplitude()) for s in shifts
    )


def _distance_per_period(y: np.ndarray, reference: np.ndarray, per_period: int) -> np.ndarray:
    """(B, P): max over each whole period of ||y - reference||_2."""
    distance = np.linalg.norm(y - reference, axis=-1)
    periods = distance.shape[1] // per_period
    return (
        distance[:, : periods * per_period].reshape(distance.shape[0], periods, per_period).max(2)
    )


@keeping_deferred()  # its kernels written to the disk cache once, when the search ends
def find_orbits(
    plant: Plant,
    *,
    alpha: float | None = None,
    period: float | None = None,
    theta=None,
    constants=None,
    harmonics: int = 32,
    rule: str = "shadowed",
    dt: float = 0.005,
    starts: int = 24,
    seed: int = 0,
    check_periods: int = 6,
    growth: float = 3.0,
    cross_check_periods: int = 20,
    use_cache: bool = True,
    rule_field: str = "plant.orbit_rule",
) -> OrbitSearch:
    """Search, check, select, cross-check (see the module docstring); cached on disk.

    ``rule`` is parsed first (:func:`parse_orbit_rule`); a rule that cannot be applied to the
    orbits found (``index:K`` past the last) is a :class:`FomcInputError` naming ``rule_field``,
    raised after the search (which is cached). ``use_cache=False`` neither reads nor writes the
    cache."""
    alpha = float(plant.alpha if alpha is None else alpha)
    period = float(plant.period if period is None else period)
    theta = tuple(float(v) for v in (plant.theta if theta is None else theta))
    constants = tuple(float(v) for v in (plant.constants if constants is None else constants))
    parse_orbit_rule(rule, rule_field)
    if not (isinstance(harmonics, int) and 4 <= harmonics <= 256):
        raise FomcInputError("harmonics", harmonics, "an integer in [4, 256]")
    key = {
        "plant": plant.name,
        # the equations, not just the name: an edited plant must not get its old orbits back
        "plant_code": plant_code_digest(plant),
        "alpha": alpha,
        "period": period,
        "theta": theta,
        "constants": constants,
        "harmonics": harmonics,
        "dt": dt,
        "starts": starts,
        "seed": seed,
        "check_periods": check_periods,
        "growth": growth,
        "version": SEARCH_VERSION,
        "cross_check_periods": cross_check_periods,
    }
    path = _cache_path(key)
    if use_cache and path.exists():
        cached = OrbitSearch.from_dict(json.loads(path.read_text()))
        return _with_rule(cached, rule, rule_field)

    from fomc.model.controllers.none import OpenLoop

    dt_used, delay_steps = adjusted_step(period, dt)
    rng = np.random.default_rng(seed)
    # 1. starts from open-loop windows (long run, several initial states)
    open_runs = max(2, starts // 8)
    x0 = np.array(plant.initial_state) + 0.2 * rng.standard_normal((open_runs, plant.n))
    x0[0] = plant.initial_state
    windows = 12
    open_loop = run_loop(
        plant,
        OpenLoop(),
        initial_states=x0,
        alpha=alpha,
        dt=dt_used,
        t_end=(windows + 4) * period,
        theta=theta,
        constants=constants,
    )
    guesses = []
    for b in range(open_runs):
        if open_loop.status[b] != 0:
            continue
        for w in range(4, 4 + windows):
            segment = open_loop.y[b, w * delay_steps : (w + 1) * delay_steps, 0]
            guesses.append(series_of(segment, harmonics))
    guesses = [guesses[i] for i in rng.permutation(len(guesses))[: max(0, starts - 6)]]
    for _ in range(min(6, starts)):
        c = np.zeros(2 * harmonics + 1)
        c[0] = rng.normal(0.0, 0.5)
        c[1], c[harmonics + 1] = rng.normal(0.0, 0.5, size=2)
        guesses.append(c)

    # 2. Newton from each start; keep distinct solutions
    forcing = plant.forcing_period(constants)
    shifts = np.arange(round(period / forcing)) * forcing if forcing else np.zeros(1)
    orbits: list[Orbit] = []
    for guess in guesses:
        orbit = solve_harmonic_balance(
            plant, guess, period=period, alpha=alpha, theta=theta, constants=constants
        )
        if orbit is not None and not any(_same_orbit(orbit, o, shifts) for o in orbits):
            orbits.append(orbit)
    orbits.sort(key=lambda o: (o.amplitude(), o.coefficients[0, 0]))

    # 3. instability by simulation (from every phase the forcing allows), and shadowing
    found: list[FoundOrbit] = []
    if orbits:
        grid = np.arange(check_periods * delay_steps + 1) * dt_used
        starts_of = [(index, shift) for index in range(len(orbits)) for shift in shifts]
        check = run_loop(
            plant,
            OpenLoop(),
            initial_states=np.array([orbits[i](np.array(s)) for i, s in starts_of]),
            alpha=alpha,
            dt=dt_used,
            t_end=check_periods * period,
            theta=theta,
            constants=constants,
        )
        distances = np.array(
            [
                _distance_per_period(
                    check.y[row : row + 1], orbits[i](grid + s)[None], delay_steps
                )[0]
                for row, (i, s) in enumerate(starts_of)
            ]
        )
        distances = np.nan_to_num(distances, nan=np.inf)
        open_t = open_loop.t
        for index, orbit in enumerate(orbits):
            rows = [row for row, (i, _) in enumerate(starts_of) if i == index]
            amplitude = orbit.amplitude()
            first, last = distances[rows, 0], distances[rows, -1]
            leaves = (last > 1e-6) & ((last > growth * first) | (last > 0.1 * amplitude))
            # report the start that begins closest to the orbit (the smallest Caputo mismatch)
            closest = int(np.argmin(first))
            first, last, unstable = float(first[closest]), float(last[closest]), bool(leaves.all())
            shadow = _distance_per_period(open_loop.y, orbit(open_t)[None], delay_steps)[:, 2:]
            check_distance, check_control, check_gains = _cross_check(
                plant,
                orbit,
                alpha=alpha,
                dt=dt_used,
                theta=theta,
                constants=constants,
                periods=cross_check_periods,
            )
            found.append(
                FoundOrbit(
                    orbit=orbit,
                    unstable=unstable,
                    first_period_distance=first,
                    last_period_distance=last,
                    shadow_distance=float(np.nanmin(shadow, initial=np.inf)),
                    amplitude=amplitude,
                    minimal_period=period / orbit.minimal_period_divisor(),
                    cross_check_distance=check_distance,
                    cross_check_control=check_control,
                    cross_check_gains=check_gains,
                )
            )
    search = OrbitSearch(
        plant=plant.name,
        alpha=alpha,
        period=period,
        theta=theta,
        constants=constants,
        harmonics=harmonics,
        orbits=tuple(found),
        rule=rule,
        target_index=None,
        dt=dt_used,
        starts=len(guesses),
    )
    if use_cache:  # before the rule is applied: the orbits found do not depend on it
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(search.to_dict()))
    return _with_rule(search, rule, rule_field)


def _with_rule(search: OrbitSearch, rule: str, field: str = "plant.orbit_rule") -> OrbitSearch:
    """The search with ``target_index`` chosen by ``rule`` among the unstable orbits; orbits that
    the delayed-feedback cross-check confirms are preferred (a T-only controller can hold them).
    ``index:K`` picks orbit K of the list, stable or not; a K beyond the orbits found is a
    :class:`FomcInputError` naming ``field`` and how many were found."""
    from dataclasses import replace

    kind, wanted = parse_orbit_rule(rule, field)
    unstable = [i for i, o in enumerate(search.orbits) if o.unstable]
    confirmed = [i for i in unstable if search.orbits[i].confirmed]
    pool = confirmed or unstable
    index: int | None = None
    if kind == "index":
        found = len(search.orbits)
        if wanted >= found:
            allowed = (
                f"index:0 .. index:{found - 1} ({found} period-T orbits found)"
                if found
                else "a rule other than index:K (no period-T orbit was found)"
            )
            raise FomcInputError(field, rule, allowed)
        index = wanted
    elif pool:
        if kind == "shadowed":
            index = min(pool, key=lambda i: search.orbits[i].shadow_distance)
        elif kind == "largest":
            index = max(pool, key=lambda i: search.orbits[i].amplitude)
        else:
            index = min(pool, key=lambda i: search.orbits[i].amplitude)
    return replace(search, rule=rule, target_index=index)


CROSS_CHECK_GAINS = ((0.0, 0.5), (0.0, 1.0), (0.0, 2.0), (0.5, 1.0), (0.5, 2.0), (1.0, 4.0))
CROSS_CHECK_MEMORY = {"kind": "compressed", "tolerance": 1e-10}  # a study's default memory


def _cross_check(plant: Plant, orbit: Orbit, *, alpha, dt, theta, constants, periods: int):
    """Pyragas loops (exact model, no disturbance, on from t = 0) started on x*(0), one per gain
    pair of ``CROSS_CHECK_GAINS`` (in one batch); the best distance to x* over the last period,
    the max |u| there, and the gains that gave it."""
    from fomc.model.controllers.pyragas import Pyragas

    settings = [Pyragas(t_on=0.0, gains=(*(0.0,) * (plant.n - 2), *g)) for g in CROSS_CHECK_GAINS]
    solution = run_loop(
        plant,
        settings,
        initial_states=np.repeat(orbit(np.array(0.0))[None], len(settings), axis=0),
        alpha=alpha,
        dt=dt,
        t_end=periods * orbit.period,
        theta=theta,
        constants=constants,
        period=orbit.period,
        # a stabilised loop: the compressed memory moves it by about the tolerance (README,
        # Compressed memory), far below the 0.1 that confirms an orbit, at a tenth of the cost
        memory=CROSS_CHECK_MEMORY,
    )
    delay_steps = round(orbit.period / dt)
    last = slice(solution.y.shape[1] - delay_steps - 1, solution.y.shape[1])
    distance = np.linalg.norm(
        solution.y[:, last, : plant.n] - orbit(solution.t[last])[None], axis=2
    )
    worst = np.nan_to_num(np.nanmax(distance, axis=1), nan=np.inf)
    best = int(np.argmin(worst))
    control = float(np.nanmax(np.abs(solution.aux[best, last, 0])))
    return float(worst[best]), control, CROSS_CHECK_GAINS[best]
