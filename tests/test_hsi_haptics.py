"""Force maps (eqs. 5-6) at their end points and rendering (eqs. 7-10) against the printed formulas."""

import math

import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi import haptics


@pytest.mark.parametrize("n_f", [1, 4, 7])
@pytest.mark.parametrize("h", [1.0, 2.5])
def test_maps_at_end_points(n_f, h):
    assert haptics.linear_map(0.0, n_f, h) == h
    assert haptics.linear_map(n_f, n_f, h) == 0.0
    for alpha in (-50.0, -2.0, -0.5, 0.0, 0.5, 2.0, 50.0, 500.0, -500.0):
        assert haptics.exp_map(0.0, n_f, alpha, h) == pytest.approx(h, rel=1e-12)
        assert haptics.exp_map(float(n_f), n_f, alpha, h) == pytest.approx(0.0, abs=1e-12)


def test_exp_map_matches_eq6_as_printed_and_tends_to_linear():
    n_f, h = 4, 1.0
    for alpha in (-2.0, -0.5, 0.5, 2.0):
        for mm in np.linspace(0, n_f, 9):
            printed = h * (math.exp(-alpha * mm) - math.exp(-alpha * n_f)) / (1 - math.exp(-alpha * n_f))
            assert haptics.exp_map(mm, n_f, alpha, h) == pytest.approx(printed, rel=1e-12, abs=1e-15)
    for mm in (0.3, 1.7, 3.9):
        assert haptics.exp_map(mm, n_f, 1e-7) == pytest.approx(haptics.linear_map(mm, n_f), abs=1e-6)


def test_negative_alpha_keeps_force_high_longer_as_figure_2_says():
    grid = np.linspace(0.01, 3.99, 50)
    for a_lo, a_hi in ((-2.0, -0.5), (-0.5, 0.5), (0.5, 2.0)):
        assert all(haptics.exp_map(mm, 4, a_lo) > haptics.exp_map(mm, 4, a_hi) for mm in grid)
    assert all(haptics.exp_map(mm, 4, -0.5) > haptics.linear_map(mm, 4) > haptics.exp_map(mm, 4, 0.5)
               for mm in grid)
    values = [haptics.exp_map(mm, 4, -2.0) for mm in grid]
    assert all(a > b for a, b in zip(values, values[1:]))   # decreasing in M~


def test_rendering_with_atan2_equals_the_printed_formula_off_the_axis():
    rng = np.random.default_rng(0)
    for _ in range(200):
        x, z = rng.normal(size=2) * 0.05          # every quadrant
        f = rng.random()
        ours = haptics.render(f, x, z)
        printed = haptics.render_report_literal(f, x, z)
        np.testing.assert_allclose(ours, printed, atol=1e-15)
        np.testing.assert_allclose(ours, (-f * x, 0.0, -f * z), atol=1e-15)   # simply opposite


def test_rendering_on_the_axis_where_arctan_fails():
    with pytest.raises(ZeroDivisionError):
        haptics.render_report_literal(0.5, 0.0, 0.02)
    assert haptics.render(0.5, 0.0, 0.02) == pytest.approx((0.0, 0.0, -0.01))
    assert haptics.render(0.5, 0.0, 0.0) == (0.0, 0.0, 0.0)


def test_saturation_never_pushes_harder_than_the_user():
    rng = np.random.default_rng(1)
    for _ in range(100):
        x, z = rng.normal(size=2)
        f = rng.normal() * 3                       # out-of-range F (stale or wrong) is clipped
        fx, fy, fz = haptics.render(f, x, z, h=1.0)
        assert math.hypot(fx, fz) <= math.hypot(x, z) + 1e-12
        assert fy == 0.0 and fx * x <= 0 and fz * z <= 0     # always resists
    fx, _, fz = haptics.render(1.0, 3.0, 4.0, limit=1.0)
    assert math.hypot(fx, fz) == pytest.approx(1.0)
    net = haptics.resisted([0.03, 0.04], [-0.03 * 0.25, -0.04 * 0.25])
    np.testing.assert_allclose(net, [0.0225, 0.03])


def test_bad_values_are_named():
    with pytest.raises(ZenswarmError, match="finite"):
        haptics.linear_map(math.nan, 4)
    with pytest.raises(ZenswarmError, match=">= 0"):
        haptics.linear_map(-0.1, 4)
    with pytest.raises(ZenswarmError, match="unknown force map 'cubic'"):
        haptics.force_magnitude(1.0, 4, "cubic")
    with pytest.raises(ZenswarmError, match="H"):
        haptics.exp_map(1.0, 4, 1.0, h=0.0)
    assert haptics.linear_map(4.0 + 1e-12, 4) == 0.0      # round-off above N_f is clipped
