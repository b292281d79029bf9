"""Reach solver numerics: upwind orders, one-pass WENO5 == textbook, Hamiltonians, settings, band."""

import numpy as np
import pytest

from zenswarm.core.wind import REPORT_VORTICES, UniformWind, wind_from_dict
from zenswarm.reach.grid import Grid
from zenswarm.reach.hamiltonian import godunov, lax_friedrichs
from zenswarm.reach.solver import SolverSettings, Workspace, cfl_step, step
from zenswarm.reach.upwind import ORDER, SCHEMES, pad_linear, weno5, weno5_reference


def _errors(scheme, ns=(21, 41, 81)):
    out = []
    for n in ns:
        x = np.linspace(0, 1, n)
        X, Y = np.meshgrid(x, x, indexing="ij")
        P = pad_linear(np.sin(3 * X) + np.cos(2 * Y))
        m, p = SCHEMES[scheme](P, x[1] - x[0], -2)
        exact = 3 * np.cos(3 * X)
        out.append(max(np.abs(m - exact)[4:-4].max(), np.abs(p - exact)[4:-4].max()))
    return np.array(out)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_upwind_orders(scheme):
    e = _errors(scheme)
    order = np.log2(e[:-1] / e[1:])
    assert order.min() > ORDER[scheme] - 0.3


def test_one_pass_weno5_equals_textbook_form():
    rng = np.random.default_rng(3)
    for P in (0.1 * rng.random((30, 34)), np.abs(np.linspace(-1, 1, 30))[:, None] + np.zeros(34)):
        for axis in (-2, -1):
            for a, b in zip(weno5(P, 0.1, axis), weno5_reference(P, 0.1, axis)):
                assert np.abs(a - b).max() < 1e-4  # differ only through the regularising epsilon


def test_hamiltonians_agree_on_smooth_gradients():
    p = np.array([0.6, -0.3])
    args = (np.full(3, p[0]), np.full(3, p[0]), np.full(3, p[1]), np.full(3, p[1]), 1.5, 0.2, -0.4)
    exact = 1.5 * np.hypot(*p) + 0.2 * p[0] - 0.4 * p[1]
    assert np.allclose(godunov(*args), exact) and np.allclose(lax_friedrichs(*args), exact)


def test_settings_validate_and_echo_bad_names():
    with pytest.raises(ValueError, match="unknown upwind scheme 'weno9'"):
        SolverSettings(scheme="weno9")
    with pytest.raises(ValueError, match="unknown numerical Hamiltonian 'roe'"):
        SolverSettings(hamiltonian="roe")
    with pytest.raises(ValueError, match="cfl"):
        SolverSettings(cfl=1.5)
    with pytest.raises(ValueError, match="band"):
        SolverSettings(band=2)


def _advance(settings, wind, T=2.0, n=61):
    grid = Grid.box((-4, 4), (-4, 4), n)
    ws = Workspace(grid, wind, settings)
    phi, t = np.hypot(ws.X - 0.3, ws.Y + 0.2) - 1.0, 0.0
    phi = ws.clip_values(phi)
    while t < T - 1e-12:
        dt = min(cfl_step(ws, 1.0, t), T - t)
        phi, t = step(ws, phi, t, dt, 1.0), t + dt
    return grid, ws.crop(phi)


@pytest.mark.parametrize("hamiltonian", ["godunov", "lax_friedrichs"])
def test_front_of_uniform_wind_is_a_translated_circle(hamiltonian):
    wind = UniformWind((0.2, "0.1*cos(t)"))
    grid, phi = _advance(SolverSettings(hamiltonian=hamiltonian, band=None), wind)
    d = wind.displacement(0.0, 2.0)
    exact = np.hypot(grid.states[..., 0] - 0.3 - d[0], grid.states[..., 1] + 0.2 - d[1]) - 3.0
    near = np.abs(exact) < 2 * grid.spacing[0]
    assert np.abs(phi - exact)[near].max() < (2e-3 if hamiltonian == "godunov" else 2e-2)


def test_narrow_band_keeps_the_front():
    wind = wind_from_dict(REPORT_VORTICES)
    grid, full = _advance(SolverSettings(band=None), wind)
    _, band = _advance(SolverSettings(band=10), wind)
    near = np.abs(full) < 2 * grid.spacing[0]
    assert np.abs(full - band)[near].max() < 1e-3
    assert np.array_equal(full <= 0, band <= 0) or np.mean((full <= 0) != (band <= 0)) < 1e-3


def test_tube_never_increases():
    grid = Grid.box((-1, 1), (-1, 1), 41)
    from zenswarm.core.wind import AffineWind

    ws = Workspace(grid, AffineWind([[1.0, 2.0], [2.0, 1.0]]), SolverSettings(band=None, tube=True))
    phi = np.hypot(ws.X, ws.Y) - 0.2
    new = step(ws, phi, 0.0, cfl_step(ws, 0.1, 0.0), 0.1)
    assert np.all(new <= phi + 1e-15) and np.any(new < phi)


def test_float32_option_validates():
    assert SolverSettings(dtype="float32").dtype == "float32"
    with pytest.raises(ValueError, match="dtype"):
        SolverSettings(dtype="float16")


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_fused_weno5_lax_friedrichs_equals_the_two_step_form(dtype):
    from zenswarm.reach.hamiltonian import lax_friedrichs_mean_jump
    from zenswarm.reach.upwind import weno5_mean_jump

    rng = np.random.default_rng(5)
    x = np.linspace(-1, 1, 30)
    smooth = np.sin(2 * x)[:, None] * np.cos(x[:-2])[None]
    kink = np.abs(x)[:, None] + np.zeros(28)  # a front-like kink: the weights move off their linear values
    tol = 1e-12 if dtype == np.float64 else 3e-5
    for P in (rng.random((2, 30, 28)), np.stack([smooth, kink])):
        P = P.astype(dtype)
        for axis in (-2, -1):
            m, p = weno5(P, 0.1, axis)
            mean, jump = weno5_mean_jump(P, 0.1, axis)
            assert mean.dtype == dtype
            scale = np.abs(m).max() + 1.0
            assert np.abs(mean - 0.5 * (m + p)).max() < tol * scale
            assert np.abs(jump - 0.5 * (p - m)).max() < tol * scale
        shape = (2, 24, 22)
        for speed in (np.array([1.0, 0.5], dtype).reshape(2, 1, 1), rng.random(shape).astype(dtype)):
            for wx, wy in ((0.3, -0.2), (rng.normal(size=shape[1:]).astype(dtype), rng.normal(size=shape[1:]).astype(dtype))):
                ref = lax_friedrichs(*weno5(P, 0.1, -2), *weno5(P, 0.1, -1), speed, wx, wy)
                fused = lax_friedrichs_mean_jump(*weno5_mean_jump(P, 0.1, -2), *weno5_mean_jump(P, 0.1, -1),
                                                 speed, wx, wy)
                assert np.abs(fused - ref).max() < tol * (np.abs(ref).max() + 1.0)


def test_float32_fronts_stay_float32():
    wind = wind_from_dict(REPORT_VORTICES)
    ws = Workspace(Grid.box((-4, 4), (-4, 4), 41), wind, SolverSettings(dtype="float32", band=None))
    phi = (np.hypot(ws.X, ws.Y) - 1.0).astype(np.float32)
    dt = np.float64(cfl_step(ws, 1.0, 0.0))  # even a numpy float64 step must not promote the front
    assert pad_linear(phi).dtype == np.float32
    assert step(ws, phi, 0.0, dt, 1.0).dtype == np.float32
