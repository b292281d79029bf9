"""TVD-C through near-singular configurations (issue 16): the case, confirmed independently, and the guard."""

from pathlib import Path

import numpy as np
import pytest

from zenswarm.core.scenario import load_scenario
from zenswarm.coverage.integrals import stacked_quantities
from zenswarm.coverage.laws import SIGMA_GUARD, tvd_c_guarded
from zenswarm.coverage.simulate import simulate, simulate_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "coverage_tvdc_singular.toml"


@pytest.fixture(scope="module")
def case():
    return load_scenario(SCENARIO)


def rises(error: np.ndarray) -> float:
    """The worst ratio of the error to its running minimum."""
    return float(np.max(error / np.minimum.accumulate(error)))


def centroid_map_jacobian(case, p, t, h=1e-6):
    """dc/dp by central differences of the stacked centroids (every cell recomputed)."""
    dom, dens = case.domain_polygon(), case.density_field()
    J = np.empty((p.size, p.size))
    for k in range(p.size):
        dp = np.zeros(p.size)
        dp[k] = h
        plus = stacked_quantities(dom, p + dp.reshape(-1, 2), dens, t, 1e-12).centroid.ravel()
        minus = stacked_quantities(dom, p - dp.reshape(-1, 2), dens, t, 1e-12).centroid.ravel()
        J[:, k] = (plus - minus) / (2 * h)
    return J


def test_eq_30_as_printed_jumps_where_dcdp_has_an_eigenvalue_at_1(case):
    """The case reproduces the issue: unguarded, the error jumps; there dc/dp has an eigenvalue at 1.

    Unguarded the trajectory is chaotic at each crossing (round-off decides where it lands: two
    builds differing only in their quadrature rules measured jumps of 36x and 7.6x its running
    minimum, 2-3 times in 5 s), so only the criterion itself is asserted.
    """
    c = case.control
    run = simulate(case.domain_polygon(), case.initial_positions(), case.density_field(), law="tvd-c",
                   kappa=c.kappa, dt=c.dt, duration=c.duration, sigma_guard=0.0)
    assert set(run.law_steps) == {"tvd-c"} and rises(run.centroid_error) > 2
    k = int(np.argmin(run.sigma_min))
    p, t = run.positions[k], run.t[k]
    fd = centroid_map_jacobian(case, p, t)
    J = stacked_quantities(case.domain_polygon(), p, case.density_field(), t, 1e-12).jacobian()
    assert np.abs(J - fd).max() < 1e-7 * np.abs(J).max()                  # the blocks are exact there
    assert np.min(np.abs(np.linalg.eigvals(fd) - 1)) < 1e-2                  # an eigenvalue within 1 %
    assert np.linalg.svd(np.eye(len(fd)) - fd, compute_uv=False)[-1] < SIGMA_GUARD


def test_guarded_tvd_c_never_rises_above_twice_its_running_minimum(case):
    run = simulate_scenario(case)
    e = run.centroid_error
    assert run.projections == 0 and rises(e) <= 2.0 and e[-1] <= e[0] / 10
    assert {"tvd-c", "guarded"} <= set(run.law_steps) <= {"tvd-c", "guarded", "fallback"}
    assert len(run.law_steps) == len(run.t) - 1 and run.sigma_min.min() < SIGMA_GUARD


def test_the_guard_keeps_eq_30_in_the_well_conditioned_directions():
    rng = np.random.default_rng(0)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    e = rng.normal(size=6)
    for s_min, mode in ((0.5, "tvd-c"), (0.02, "tvd-c"), (1e-3, "guarded"), (0.0, "guarded")):
        s = np.array([2.0, 1.5, 1.0, 0.7, 0.3, s_min])
        A = U @ np.diag(s) @ V.T
        v, got = tvd_c_guarded(np.eye(6) - A, e)
        assert got == mode
        if mode == "tvd-c":
            assert np.allclose(A @ v, e, atol=1e-12)                         # eq. 30 exactly
        else:
            assert np.allclose((U.T @ (A @ v))[:5], (U.T @ e)[:5], atol=1e-12)   # strong directions exact
            assert np.linalg.norm(v) <= np.linalg.norm(e) / SIGMA_GUARD
            w = U[:, 5] @ e
            assert U[:, 5] @ (A @ v) == pytest.approx(w * s_min ** 2 / SIGMA_GUARD ** 2, abs=1e-12)
    J = np.eye(6) - A
    J[0, 0] = np.nan
    v, got = tvd_c_guarded(J, e)
    assert got == "fallback" and np.all(np.isfinite(v))
