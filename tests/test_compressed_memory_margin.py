"""The compressed memory's state error against full memory depends on the stability margin: on
damped linear oscillators D^a x1 = x2, D^a x2 = -x1 - c x2 + F cos t (free and forced), the ratio
r = max|x_compressed - x_full| / (tolerance x max|x_full|) stays below BOUND / m, where m is the
margin min |arg lambda| - a pi / 2 (radians), and grows as m shrinks. Measured r x m: 0.28 .. 1.48
over scripts/memory_error_vs_margin.py's family at tolerances 1e-8 .. 1e-12, dt 0.005 .. 0.01 and
horizons 100 .. 600 (the README's Compressed memory section)."""

import importlib.util
import math
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "memory_error_vs_margin.py"
_spec = importlib.util.spec_from_file_location("memory_error_vs_margin", SCRIPT)
margin_script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(margin_script)

#: the README's stated bound: r <= BOUND / m (the largest r x m measured is 1.48)
BOUND = 2.0


def test_the_margin_is_matignons():
    # the eigenvalues of [[0, 1], [-1, -c]] are on the unit circle at pi/2 + asin(c/2)
    for alpha, c in ((0.9, 0.5), (0.99, 0.05), (1.0, 0.2)):
        assert margin_script.margin(alpha, c) == pytest.approx(
            math.pi / 2 + math.asin(c / 2) - alpha * math.pi / 2, abs=1e-12
        )
    assert margin_script.margin(0.5, 3.0) == pytest.approx(math.pi - 0.25 * math.pi)  # real


@pytest.mark.parametrize("tolerance", [1e-8, 1e-10, 1e-12])
def test_state_error_is_within_the_bound_over_the_margin(tolerance):
    rows = margin_script.table(tolerance, t_end=150.0)
    assert len(rows) == len(margin_script.FAMILY)
    for row in rows:
        worst = max(row["free"], row["forced"])
        print(f"a = {row['alpha']}, c = {row['c']}: r = {worst:.2f}, r x m = "
              f"{worst * row['margin']:.3f}")  # fmt: skip
        assert row["margin"] > 0
        assert worst <= BOUND / row["margin"], row


def test_the_ratio_grows_as_the_margin_shrinks():
    """Not a constant multiple of the tolerance: at a = 0.99 the ratio rises with every step down
    in damping, past 10 at c = 0.05 (margin 0.04 rad)."""
    cs = (0.5, 0.2, 0.05, 0.02)
    found = margin_script.ratios(0.99, cs, 1e-10, t_end=150.0)
    margins = [margin_script.margin(0.99, c) for c in cs]
    assert margins == sorted(margins, reverse=True)
    for column in (0, 1):  # free and forced
        ratios = list(found[:, column])
        assert ratios == sorted(ratios), ratios
    assert found[2].max() > 10
