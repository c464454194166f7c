"""Sine and cosine for kernels, in plain arithmetic the compiler can see through.

Taichi lowers ``ti.sin`` and ``ti.cos`` to calls of the C library's ``sin``/``cos``, which LLVM
must treat as writing memory (errno): it cannot merge two calls with the same argument, cannot
vectorise around them, and every live value is spilled across each call. A closed loop asks for
the same ``cos(w t)`` several times per evaluation (the plant's regressor, the control law's copy
of it, the delayed term) and the step's evaluations at one time ask again (``perf`` over
``python scripts/profile_loop.py`` shows libm among the kernel's hottest code; README, "Where the
time goes"). These functions are
arithmetic only, so identical calls become one and the rest inline. fomc's plants, its
disturbance tones and the reference orbit's series use them for their arguments in time (the ones
that repeat within a step); a state-dependent ``ti.sin(x1)`` gains little (its argument differs
between evaluations) and keeps libm's correctly reduced argument.

Accuracy (``tests/test_trig.py``, against NumPy on arguments up to 1e6 in size): the argument is
reduced by one multiplication by 1/(2 pi), which costs an absolute error of about |x| eps
(eps = 2.2e-16), the same size as the rounding already carried by an argument such as ``w * t``;
on the reduced argument, |r| <= pi/4, fdlibm's polynomials (k_sin.c, k_cos.c; error below one
unit in the last place) give the value. So |sin x - fomc.engine.trig.sin x| <= 2 eps + |x| eps.
For |x| beyond 2^50 the reduction no longer resolves a turn and the result is that of a nearby
argument (every float that large is a whole number of radians apart from its neighbours by more
than 2 pi: no argument there means a phase).
"""

import math

import taichi as ti

#: 1 / (2 pi) and 2 pi, the reduction's constants (rounded to double).
INV_TWO_PI = 1.0 / (2.0 * math.pi)
TWO_PI = 2.0 * math.pi

# fdlibm's minimax coefficients on [-pi/4, pi/4] (k_sin.c: S1..S6, k_cos.c: C1..C6)
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@ti.func
def _reduce(x):
    """``(r, quadrant)``: x = r + quadrant pi/2 + 2 pi k, |r| <= pi/4, quadrant 0..3 (f64)."""
    turns = x * INV_TWO_PI
    quarter = ti.floor(4.0 * turns + 0.5)
    # exact: turns and quarter / 4 lie within 1/8 of each other (Sterbenz)
    r = (turns - 0.25 * quarter) * TWO_PI
    quadrant = quarter - 4.0 * ti.floor(0.25 * quarter)
    return r, quadrant


@ti.func
def _sin_kernel(r):
    z = r * r
    tail = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    return r + (z * r) * (_S1 + z * tail)


@ti.func
def _cos_kernel(r):
    z = r * r
    tail = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    return (1.0 - 0.5 * z) + z * tail


@ti.func
def sincos(x):
    """``(sin x, cos x)`` of a f64 ``x`` [rad]; both from one reduction."""
    r, quadrant = _reduce(x)
    s, c = _sin_kernel(r), _cos_kernel(r)
    sine, cosine = s, c
    if quadrant == 1.0:
        sine, cosine = c, -s
    elif quadrant == 2.0:
        sine, cosine = -s, -c
    elif quadrant == 3.0:
        sine, cosine = -c, s
    return sine, cosine


@ti.func
def sin(x):
    """sin x of a f64 ``x`` [rad] (accuracy: the module's docstring)."""
    sine, _ = sincos(x)
    return sine


@ti.func
def cos(x):
    """cos x of a f64 ``x`` [rad] (accuracy: the module's docstring)."""
    _, cosine = sincos(x)
    return cosine
