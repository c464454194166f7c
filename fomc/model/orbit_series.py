"""An orbit's Fourier series inside the parameter row, and its evaluation in a Taichi kernel.

Block layout (``block_size(n)`` numbers): ``[w0, H, then for each state i the padded series
a0, a1..a_MAX, b1..b_MAX]`` with ``MAX_HARMONICS`` slots per sine/cosine and H <= MAX_HARMONICS
of them used. The kernel loops over the H used harmonics only, with cos/sin of k w0 t by the
angle-addition recurrence (one cos and one sin per evaluation). Shared by the linear controller
(its target) and the online metrics (the reference of the tracking error), which evaluate it on
the grid steps of one period only, into a table the engine keeps (:mod:`fomc.engine.problem`,
item 6), and read it back at every step (:func:`repeats_every` says when they may).
"""

from collections.abc import Callable

import numpy as np
import taichi as ti

from fomc.engine import trig
from fomc.errors import FomcInputError
from fomc.model.params import Block

MAX_HARMONICS = 64
_WIDTH = 2 * MAX_HARMONICS + 1


def block(name: str, n: int) -> Block:
    """The parameter block ``name`` holding the series of an orbit of ``n`` states: ``w0``
    [rad/s], ``harmonics`` (H), ``coefficients`` (per state: a0, a1..a_MAX, b1..b_MAX)."""
    return Block(name, "w0", "harmonics", ("coefficients", n * _WIDTH))


def block_size(n: int) -> int:
    return block("orbit", n).size


def encode(orbit, n: int) -> np.ndarray:
    """The block of ``orbit`` (an :class:`~fomc.orbits.harmonic_balance.Orbit`); zeros for None
    (the series of x* = 0, which the caller may ignore)."""
    numbers = np.zeros(block_size(n))
    if orbit is None:
        return numbers
    h = orbit.harmonics
    if h > MAX_HARMONICS:
        raise FomcInputError("harmonics", h, f"at most {MAX_HARMONICS} (the kernel's orbit block)")
    padded = np.zeros((n, _WIDTH))
    padded[:, 0] = orbit.coefficients[:, 0]
    padded[:, 1 : h + 1] = orbit.coefficients[:, 1 : h + 1]
    padded[:, MAX_HARMONICS + 1 : MAX_HARMONICS + 1 + h] = orbit.coefficients[:, h + 1 :]
    return block("orbit", n).encode(
        {"w0": 2.0 * np.pi / orbit.period, "harmonics": h, "coefficients": padded.reshape(-1)}
    )


#: How closely w0 T must match 2 pi for a one-period table on the grid to stand for the series: a
#: relative mismatch e shifts the phase by e 2 pi per period (1e-12: below 1e-10 after 1000 T).
PERIOD_MATCH = 1e-12


@ti.func
def repeats_every(w0, period) -> ti.i32:
    """1 when an orbit of angular frequency ``w0`` repeats after ``period`` (w0 period = 2 pi to
    :data:`PERIOD_MATCH`), so that its values on one period of the grid serve for every step."""
    return ti.i32(ti.abs(w0 * period - 2.0 * np.pi) <= PERIOD_MATCH * 2.0 * np.pi)


def series_function(n: int, start: int) -> Callable:
    """``x_star(t, traj, params) -> ti.Vector(n)``: the orbit of the :func:`block` that starts at
    column ``start`` of the row."""
    vector_x = ti.types.vector(n, ti.f64)
    layout = block("orbit", n)
    w0_at, harmonics_at = start + layout.offset("w0"), start + layout.offset("harmonics")
    series_at = start + layout.offset("coefficients")

    @ti.func
    def x_star(t, traj, params: ti.template()):
        w0 = params[traj, w0_at]
        harmonics = ti.i32(params[traj, harmonics_at])
        s1, c1 = trig.sincos(w0 * t)
        ck, sk = 1.0, 0.0
        value = vector_x(0.0)
        for i in ti.static(range(n)):
            value[i] = params[traj, series_at + i * _WIDTH]
        for k in range(harmonics):
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
            for i in ti.static(range(n)):
                cosine_at = series_at + i * _WIDTH + 1
                sine_at = cosine_at + MAX_HARMONICS
                value[i] += params[traj, cosine_at + k] * ck + params[traj, sine_at + k] * sk
        return value

    return x_star
