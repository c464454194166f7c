"""How far the compressed memory moves the state of a stable problem, against its stability margin.

    python scripts/memory_error_vs_margin.py            # the family below, tolerance 1e-10
    python scripts/memory_error_vs_margin.py --tolerance 1e-8

On damped linear oscillators D^a x1 = x2, D^a x2 = -x1 - c x2 + F cos t (F = 0: free, from
x(0) = (1, 0); F = 0.1: forced at the undamped frequency, from rest), each run with full and with
compressed memory (dt = 0.01, t = 0 .. T_END), it prints the ratio

    r = max_t |x_compressed - x_full| / (tolerance x max_t |x_full|)

beside the stability margin m = min |arg lambda| - a pi / 2 of the system's eigenvalues lambda
(Matignon: stable where m > 0; for this system |arg lambda| = pi / 2 + asin(c / 2)), and r x m.
The memory's weight error (<= tolerance relative, every weight) acts on the state like a forcing
of relative size tolerance, which the stable system passes through with a gain that grows as
1 / m where the margin shrinks (the resonance of a lightly damped mode): r x m stays below a
constant (the README's Compressed memory section states it; tests/test_compressed_memory_margin.py
asserts it on a family).
"""

import argparse
import math
import sys
from functools import cache

import numpy as np

#: (alpha, c) pairs from a wide margin to a narrow one; each run free and forced.
FAMILY = (
    (0.5, 0.5), (0.7, 0.2), (0.9, 1.0), (0.9, 0.5), (0.9, 0.2), (0.9, 0.05), (0.95, 0.1),
    (0.98, 0.5), (0.98, 0.15), (0.98, 0.05), (0.99, 0.5), (0.99, 0.2), (0.99, 0.05),
    (0.99, 0.02), (0.995, 0.02),
)  # fmt: skip
FORCING = 0.1
DT, T_END = 0.01, 200.0


def margin(alpha: float, c: float) -> float:
    """min |arg lambda| - alpha pi / 2 over the eigenvalues of [[0, 1], [-1, -c]] (radians)."""
    eigenvalues = np.linalg.eigvals(np.array([[0.0, 1.0], [-1.0, -c]]))
    return float(np.min(np.abs(np.angle(eigenvalues)))) - alpha * math.pi / 2


@cache
def oscillator():
    """The damped oscillator as a FractionalProblem (params row: c, F)."""
    import taichi as ti

    from fomc.engine import FractionalProblem

    @ti.func
    def rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
        c, forcing = params[traj, 0], params[traj, 1]
        return ti.Vector([y[1], -y[0] - c * y[1] + forcing * ti.cos(t)], dt=ti.f64)

    return FractionalProblem(
        name="damped_oscillator", n_state=2, n_params=2, rhs=rhs, state_names=("x1", "x2"),
        param_names=("c", "F"),
    )  # fmt: skip


def ratios(alpha: float, cs, tolerance: float, *, dt: float = DT, t_end: float = T_END):
    """r for each c, free and forced: (len(cs), 2) array (column 0 free, 1 forced)."""
    from fomc.engine import solve

    rows, initial = [], []
    for c in cs:
        for forcing, x0 in ((0.0, (1.0, 0.0)), (FORCING, (0.0, 0.0))):
            rows.append((c, forcing))
            initial.append(x0)
    settings = dict(alpha=alpha, dt=dt, t_end=t_end)
    full = solve(oscillator(), initial, rows, memory="full", **settings)
    memory = {"kind": "compressed", "tolerance": tolerance}
    compressed = solve(oscillator(), initial, rows, memory=memory, **settings)
    assert full.ok.all() and compressed.ok.all()
    error = np.max(np.abs(compressed.y - full.y), axis=(1, 2))
    size = np.max(np.abs(full.y), axis=(1, 2))
    return (error / (tolerance * size)).reshape(len(cs), 2)


def table(tolerance: float, family=FAMILY, *, dt: float = DT, t_end: float = T_END) -> list[dict]:
    out = []
    for alpha in sorted({a for a, _ in family}):
        cs = [c for a, c in family if a == alpha]
        found = ratios(alpha, cs, tolerance, dt=dt, t_end=t_end)
        for c, (free, forced) in zip(cs, found, strict=True):
            out.append({"alpha": alpha, "c": c, "margin": margin(alpha, c), "free": free,
                        "forced": forced})  # fmt: skip
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--tolerance", type=float, default=1e-10)
    parser.add_argument("--dt", type=float, default=DT)
    parser.add_argument("--t-end", type=float, default=T_END)
    args = parser.parse_args(argv)
    rows = table(args.tolerance, dt=args.dt, t_end=args.t_end)
    print(f"compressed memory at tolerance {args.tolerance:g} vs full, dt = {args.dt}, "
          f"t = 0..{args.t_end}: "
          f"r = max|x_c - x_f| / (tolerance max|x_f|), m = stability margin [rad]")
    print(f"{'alpha':>6} {'c':>5} {'m':>7} {'r free':>8} {'r forced':>9} {'r x m':>7}")
    for row in rows:
        worst = max(row["free"], row["forced"])
        print(f"{row['alpha']:>6} {row['c']:>5} {row['margin']:>7.4f} {row['free']:>8.2f} "
              f"{row['forced']:>9.2f} {worst * row['margin']:>7.3f}")  # fmt: skip
    largest = max(max(r["free"], r["forced"]) * r["margin"] for r in rows)
    print(f"largest r x m: {largest:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
