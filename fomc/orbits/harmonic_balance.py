"""Period-T orbits of the nominal, undisturbed plant by harmonic balance on the Weyl form.

For a T-periodic x1(t) = sum_k X_k e^{i k w0 t} (w0 = 2 pi / T) the Weyl (periodic, lower
terminal -infinity) derivative of order b is sum_k (i k w0)^b X_k e^{i k w0 t}. The chain
D^a x_i = x_{i+1} then gives x_i = D^{(i-1)a} x1, and the orbit solves

    R(t) = D^{na} x1(t) - phi(t, x(t)) = 0,    phi = f(t, x) + F(t, x)^T theta,

projected on the harmonics 0..H (2H + 1 real equations in the 2H + 1 real coefficients of x1).
Newton's Jacobian is assembled from the operator, not by differencing over Fourier coefficients:
J = P [E_{na} - sum_i diag(d phi / d x_i) E_{(i-1)a}], with E_b the matrix from coefficients to
samples of D^b x1, P the projection of samples on harmonics, and the pointwise partial derivatives
d phi / d x_i taken by central differences in state space (absolute steps scaled by |x_i|), where
they are well conditioned whatever the size of the coefficients.

A Caputo system (lower terminal 0) has no exactly periodic solution; its solutions near a stable
periodic regime approach this Weyl orbit as t grows (NOTES.md, "Traps").
"""

import functools
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from fomc.model.plants.base import Plant, drift, evaluate_plant

# real coefficients of x1: [a0, a1..aH, b1..bH], x1 = a0 + sum a_k cos(k w0 t) + b_k sin(k w0 t)


@dataclass(frozen=True)
class Orbit:
    """A T-periodic solution of the Weyl-form plant, as a Fourier series of every state.

    ``coefficients``: (n, 2H+1) real, row i the series [a0, a1..aH, b1..bH] of x_{i+1}.
    ``residual``: max |R_k| of the harmonic-balance equations at the solution.
    """

    period: float
    alpha: float
    coefficients: np.ndarray
    residual: float
    iterations: int

    @property
    def harmonics(self) -> int:
        return (self.coefficients.shape[1] - 1) // 2

    @property
    def n(self) -> int:
        return self.coefficients.shape[0]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """States on the orbit at times ``t`` (any shape): array of shape t.shape + (n,)."""
        return _evaluate(self, np.asarray(t, dtype=np.float64))

    def amplitude(self) -> float:
        """max over a period of ||x(t)||_inf."""
        samples = self(np.linspace(0.0, self.period, 512, endpoint=False))
        return float(np.max(np.abs(samples)))

    def minimal_period_divisor(self, tolerance: float = 1e-8) -> int:
        """The largest p with only harmonics that are multiples of p: minimal period T / p."""
        h = self.harmonics
        power = self.coefficients[:, 1 : h + 1] ** 2 + self.coefficients[:, h + 1 :] ** 2
        active = (
            np.flatnonzero(np.max(power, axis=0) > tolerance**2 * max(np.max(power), 1e-300)) + 1
        )
        if active.size == 0:
            return 1
        return int(np.gcd.reduce(active))

    def to_dict(self) -> dict:
        return {
            "period": self.period,
            "alpha": self.alpha,
            "coefficients": self.coefficients.tolist(),
            "residual": self.residual,
            "iterations": self.iterations,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "Orbit":
        return cls(
            period=float(data["period"]),
            alpha=float(data["alpha"]),
            coefficients=np.asarray(data["coefficients"], dtype=np.float64),
            residual=float(data["residual"]),
            iterations=int(data["iterations"]),
        )


def _one_blas_thread(solve):
    """Run ``solve`` with one BLAS thread: a threaded OpenBLAS splits even a (1, k) @ (k, P)
    product or a small LU by thread on some CPUs (AMD EPYC, OpenBLAS 0.3: 1 and 2 threads gave
    orbits apart in the last bits), and an orbit must not depend on where it is computed (a
    Dask worker has one thread). These products are far too small to gain from threads."""

    @functools.wraps(solve)
    def one_thread(*args, **kwargs):
        with threadpool_limits(limits=1, user_api="blas"):
            return solve(*args, **kwargs)

    return one_thread


def _evaluate(orbit: Orbit, t: np.ndarray) -> np.ndarray:
    values = basis(t.reshape(-1), orbit.period, orbit.harmonics) @ orbit.coefficients.T
    return values.reshape(*t.shape, orbit.n)


def basis(t: np.ndarray, period: float, harmonics: int, order: float = 0.0) -> np.ndarray:
    """E_order: (len(t), 2H+1) matrix mapping x1's coefficients to samples of D^order x1 (Weyl)."""
    w0 = 2.0 * np.pi / period
    k = np.arange(1, harmonics + 1)
    # D^b e^{i k w0 t} = (i k w0)^b e^{i k w0 t} = |k w0|^b e^{i (k w0 t + b pi/2)}
    scale = (k * w0) ** order
    shift = order * np.pi / 2
    phase = np.outer(t, k * w0) + shift
    constant = np.ones((t.shape[0], 1)) if order == 0 else np.zeros((t.shape[0], 1))
    # a cos(wt) + b sin(wt) -> scale * (a cos(wt + shift) + b sin(wt + shift))
    return np.hstack([constant, scale * np.cos(phase), scale * np.sin(phase)])


def chain_basis(t: np.ndarray, period: float, harmonics: int, alpha: float, n: int) -> list:
    """[E_0, E_a, ..., E_{na}]: samples of x1, x2 = D^a x1, ..., x_n and D^{na} x1."""
    return [basis(t, period, harmonics, i * alpha) for i in range(n + 1)]


def state_coefficients(x1: np.ndarray, period: float, alpha: float, n: int) -> np.ndarray:
    """(n, 2H+1): the series of x_1..x_n given that of x1 (x_{i+1} = D^{ia} x1)."""
    harmonics = (x1.shape[0] - 1) // 2
    w0 = 2.0 * np.pi / period
    k = np.arange(1, harmonics + 1)
    rows = [x1]
    a, b = x1[1 : harmonics + 1], x1[harmonics + 1 :]
    for i in range(1, n):
        order = i * alpha
        scale, shift = (k * w0) ** order, order * np.pi / 2
        # a cos(wt+s) + b sin(wt+s) = (a cos s + b sin s) cos wt + (b cos s - a sin s) sin wt
        rows.append(
            np.concatenate(
                [
                    [0.0],
                    scale * (a * np.cos(shift) + b * np.sin(shift)),
                    scale * (b * np.cos(shift) - a * np.sin(shift)),
                ]
            )
        )
    return np.vstack(rows)


def collocation_points(period: float, harmonics: int) -> np.ndarray:
    """Uniform samples over one period, enough (>= 8H) that cubic terms do not alias."""
    count = int(2 ** np.ceil(np.log2(max(8 * harmonics, 64))))
    return np.arange(count) * period / count


def _projection(t: np.ndarray, period: float, harmonics: int) -> np.ndarray:
    """P: samples -> [mean, cos coefficients, sin coefficients] (least squares on the grid)."""
    return np.linalg.pinv(basis(t, period, harmonics))


@_one_blas_thread
def solve_harmonic_balance(
    plant: Plant,
    x1_start: np.ndarray,
    *,
    period: float,
    alpha: float,
    theta=None,
    constants=None,
    tolerance: float = 1e-11,
    max_iterations: int = 60,
) -> Orbit | None:
    """Newton on the harmonic-balance equations from the series ``x1_start`` (2H+1,).

    Returns the orbit, or None when Newton does not reach max |R_k| <= ``tolerance`` (relative to
    max(1, max |x1|)) within ``max_iterations`` damped steps.
    """
    n = plant.n
    harmonics = (x1_start.shape[0] - 1) // 2
    t = collocation_points(period, harmonics)
    operators = chain_basis(t, period, harmonics, alpha, n)
    projection = _projection(t, period, harmonics)
    coefficients = np.array(x1_start, dtype=np.float64)

    def residual_and_states(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        states = np.stack([operators[i] @ c for i in range(n)], axis=1)
        return projection @ (operators[n] @ c - drift(plant, t, states, theta, constants)), states

    residual, states = residual_and_states(coefficients)
    norm = float(np.max(np.abs(residual)))
    for iteration in range(1, max_iterations + 1):
        scale = max(1.0, float(np.max(np.abs(states))))
        if norm <= tolerance * scale:
            return Orbit(
                period=float(period),
                alpha=float(alpha),
                coefficients=state_coefficients(coefficients, period, alpha, n),
                residual=norm,
                iterations=iteration - 1,
            )
        # the sensitivity transposed, (2H+1, P): see _jacobian
        sensitivity = operators[n].T.copy()
        for i in range(n):
            step = 1e-6 * np.maximum(1.0, np.abs(states[:, i]))
            up, down = states.copy(), states.copy()
            up[:, i] += step
            down[:, i] -= step
            partial = (
                drift(plant, t, up, theta, constants) - drift(plant, t, down, theta, constants)
            ) / (2 * step)
            sensitivity -= partial[None, :] * operators[i].T
        jacobian = _jacobian(projection, sensitivity[None])[0]
        try:
            delta = np.linalg.solve(jacobian, -residual)
        except np.linalg.LinAlgError:
            return None
        # damped Newton: halve the step until the residual decreases
        damping = 1.0
        while damping > 1e-4:
            trial = coefficients + damping * delta
            trial_residual, trial_states = residual_and_states(trial)
            trial_norm = float(np.max(np.abs(trial_residual)))
            if np.isfinite(trial_norm) and trial_norm < norm:
                break
            damping *= 0.5
        else:
            return None
        coefficients, residual, states, norm = trial, trial_residual, trial_states, trial_norm
        if float(np.max(np.abs(states))) > 1e3:
            return None
    return None


def series_of(samples: np.ndarray, harmonics: int) -> np.ndarray:
    """The 2H+1 real Fourier coefficients of one period of uniform samples (len >= 2H+1)."""
    count = samples.shape[0]
    spectrum = np.fft.rfft(samples) / count
    out = np.zeros(2 * harmonics + 1)
    out[0] = spectrum[0].real
    top = min(harmonics, spectrum.shape[0] - 1)
    out[1 : top + 1] = 2 * spectrum[1 : top + 1].real
    out[harmonics + 1 : harmonics + 1 + top] = -2 * spectrum[1 : top + 1].imag
    return out


@_one_blas_thread
def solve_harmonic_balance_batch(
    plant: Plant,
    x1_start: np.ndarray,
    *,
    period: float,
    alpha: float,
    thetas: np.ndarray,
    constants=None,
    tolerance: float = 1e-11,
    max_iterations: int = 60,
) -> list[Orbit | None]:
    """:func:`solve_harmonic_balance` for B parameter vectors ``thetas`` (B, m) at once, each from
    the series ``x1_start`` (a neighbouring orbit, typically the nominal plant's): one evaluation
    of the plant's functions and one batched linear solve per Newton step for all of them.

    Each row's orbit is bitwise the same whatever else is in the batch and however many threads
    BLAS has (a study's table must not depend on its chunk size, nor on running in a Dask worker,
    which gets one BLAS thread): every product is a set of dot products of one scenario's vectors
    (:func:`_per_row`, :func:`_jacobian`), never a (B, k) @ (k, P) gemm, whose rounding depends on
    B (OpenBLAS blocks and kernels by size, NumPy takes gemv for B = 1), nor a (2H+1, P) @ (P,
    2H+1) gemm, whose rounding depends on the thread count; the linear solves are per matrix.

    Returns one orbit per row, None where Newton does not converge (the same criteria)."""
    n = plant.n
    harmonics = (x1_start.shape[0] - 1) // 2
    t = collocation_points(period, harmonics)
    points = t.shape[0]
    operators = chain_basis(t, period, harmonics, alpha, n)
    operators_t = [np.ascontiguousarray(operator.T) for operator in operators]  # (2H+1, P)
    projection = _projection(t, period, harmonics)
    thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
    batch = thetas.shape[0]

    def drift_of(states: np.ndarray, rows: np.ndarray) -> np.ndarray:
        # states (b, P, n) of the scenarios `rows`: f + F^T theta at every collocation point
        f, big_f, _ = evaluate_plant(
            plant, np.tile(t, rows.shape[0]), states.reshape(-1, n), constants
        )
        big_f = big_f.reshape(rows.shape[0], points, plant.m)
        # F^T theta summed over m in a fixed order per row (no einsum path chosen by shape)
        return f.reshape(rows.shape[0], points) + np.sum(big_f * thetas[rows][:, None, :], axis=2)

    def residual_and_states(c: np.ndarray, rows: np.ndarray):
        states = np.stack([_per_row(c, operators[i]) for i in range(n)], axis=-1)
        return _per_row(_per_row(c, operators[n]) - drift_of(states, rows), projection), states

    orbits: list[Orbit | None] = [None] * batch
    rows = np.arange(batch)
    coefficients = np.tile(np.asarray(x1_start, dtype=np.float64), (batch, 1))
    residual, states = residual_and_states(coefficients, rows)
    norm = np.max(np.abs(residual), axis=1)
    for iteration in range(max_iterations + 1):
        scale = np.maximum(1.0, np.max(np.abs(states), axis=(1, 2)))
        done = norm <= tolerance * scale
        for k in np.flatnonzero(done):
            orbits[rows[k]] = Orbit(
                period=float(period), alpha=float(alpha),
                coefficients=state_coefficients(coefficients[k], period, alpha, n),
                residual=float(norm[k]), iterations=iteration,
            )  # fmt: skip
        alive = ~done & np.isfinite(norm) & (np.max(np.abs(states), axis=(1, 2)) <= 1e3)
        if iteration == max_iterations or not alive.any():
            break
        rows, coefficients = rows[alive], coefficients[alive]
        residual, states, norm = residual[alive], states[alive], norm[alive]
        # the sensitivity transposed, (b, 2H+1, P): see _jacobian
        sensitivity = np.broadcast_to(operators_t[n], (rows.shape[0], *operators_t[n].shape)).copy()
        for i in range(n):
            step = 1e-6 * np.maximum(1.0, np.abs(states[:, :, i]))
            up, down = states.copy(), states.copy()
            up[:, :, i] += step
            down[:, :, i] -= step
            partial = (drift_of(up, rows) - drift_of(down, rows)) / (2 * step)
            sensitivity -= partial[:, None, :] * operators_t[i][None]
        jacobian = _jacobian(projection, sensitivity)
        try:
            delta = np.linalg.solve(jacobian, -residual[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            delta = np.stack(
                [_solve_or_nan(j, -r) for j, r in zip(jacobian, residual, strict=True)]
            )
        # damped Newton, per scenario: halve the step until its residual decreases
        damping = np.ones(rows.shape[0])
        accepted = np.zeros(rows.shape[0], dtype=bool)
        new_c, new_r, new_s = coefficients.copy(), residual.copy(), states.copy()
        new_norm = np.full(rows.shape[0], np.inf)
        while (~accepted).any() and damping[~accepted].max() > 1e-4:
            trying = ~accepted
            trial = coefficients[trying] + damping[trying, None] * delta[trying]
            trial_r, trial_s = residual_and_states(trial, rows[trying])
            trial_norm = np.max(np.abs(trial_r), axis=1)
            better = np.isfinite(trial_norm) & (trial_norm < norm[trying])
            where = np.flatnonzero(trying)[better]
            new_c[where], new_r[where], new_s[where] = (
                trial[better],
                trial_r[better],
                trial_s[better],
            )
            new_norm[where] = trial_norm[better]
            accepted[where] = True
            damping[trying & ~accepted] *= 0.5
        coefficients, residual, states, norm = new_c, new_r, new_s, new_norm  # inf: gives up
    return orbits


def _per_row(rows: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``rows @ matrix.T`` for ``rows`` (B, k) and ``matrix`` (P, k), shape (B, P), computed as B
    separate (1, k) @ (k, P) products: row b of the result depends on row b alone, bit for bit."""
    return (rows[:, None, :] @ matrix.T)[:, 0, :]


def _jacobian(projection: np.ndarray, sensitivity_t: np.ndarray) -> np.ndarray:
    """J = P S for every scenario: ``projection`` P (k, P), ``sensitivity_t`` the S^T (b, k, P);
    returns (b, k, k). Row j of J^T is S[:, j] @ P^T, one dot product per entry (gemv), so the
    result does not depend on the batch nor on BLAS's threads (a threaded gemm's does)."""
    b, k, points = sensitivity_t.shape
    transposed = _per_row(sensitivity_t.reshape(b * k, points), projection).reshape(b, k, k)
    return transposed.transpose(0, 2, 1)


def _solve_or_nan(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(matrix, vector)
    except np.linalg.LinAlgError:
        return np.full_like(vector, np.nan)
