"""Reach solver numerics: upwind orders, one-pass WENO5 == textbook, Hamiltonians, settings, band."""

import numpy as np
import pytest

from zenswarm.core.wind import REPORT_VORTICES, UniformWind, wind_from_dict
from zenswarm.reach import kernels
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


def _kernel_hamiltonian(P, dx, dy, speed, wx, wy, scheme, hamiltonian):
    """H on the interior of padded fronts P from one compiled stage: out = P - 1 * H(P)."""
    typed = P.dtype.type
    m, nx, ny = P.shape[0], P.shape[1] - 6, P.shape[2] - 6
    out = P.copy()
    kernels.rk_stage(P, P, out, kernels.all_runs(m, nx, ny, 8), 8, typed(0), typed(1), typed(1),
                     typed(1 / dx), typed(1 / dy), typed(12e-6 * dx * dx), typed(12e-6 * dy * dy),
                     speed, wx, wy, kernels.SCHEME_CODES[scheme], kernels.HAMILTONIAN_CODES[hamiltonian], False)
    inner = (slice(None), slice(3, -3), slice(3, -3))
    return P[inner].astype(float) - out[inner].astype(float)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_compiled_stage_equals_the_numpy_forms(dtype):
    """Every scheme and Hamiltonian of the kernel against the plain-numpy forms in float64 (WENO5:
    the one-pass form, which test_one_pass_weno5_equals_textbook_form ties to the textbook)."""
    rng = np.random.default_rng(5)
    x = np.linspace(-1, 1, 30)
    smooth = np.sin(2 * x)[:, None] * np.cos(x[:-2])[None]
    kink = np.abs(x)[:, None] + np.zeros(28)  # a front-like kink: the weights move off their linear values
    rounding = 1e-12 if dtype == np.float64 else 3e-5
    shape = (2, 24, 22)
    for phi in (rng.random((2, 24, 22)), np.stack([smooth, kink])[:, 3:-3, 3:-3]):
        P = pad_linear(phi.astype(dtype))
        for speed in (np.broadcast_to(np.array([1.0, 0.5]).reshape(2, 1, 1), shape), rng.random(shape)):
            for wx, wy in ((np.full(shape[1:], 0.3), np.full(shape[1:], -0.2)),
                           (rng.normal(size=shape[1:]), rng.normal(size=shape[1:]))):
                args = [np.ascontiguousarray(v, dtype) for v in (speed, wx, wy)]
                for scheme, upwind in SCHEMES.items():
                    for name, ham in (("lax_friedrichs", lax_friedrichs), ("godunov", godunov)):
                        P64 = P.astype(float)
                        ref = ham(*upwind(P64, 0.1, -2), *upwind(P64, 0.12, -1), *[a.astype(float) for a in args])
                        got = _kernel_hamiltonian(P, 0.1, 0.12, *args, scheme, name)
                        tol = rounding * (np.abs(ref).max() + 1.0)
                        assert np.abs(got - ref).max() < tol, (scheme, name)


def test_active_runs_are_the_tiles_within_the_band():
    """Against a brute-force numpy reading of the rule: a tile is active when a node of it or of
    its 3-node ghost ring lies strictly between the lower and upper clip."""
    rng = np.random.default_rng(9)
    m, nx, ny, b, hi = 2, 37, 45, 8, 1.0
    lo = np.array([-1.0, -0.5])
    phi = np.clip(rng.normal(0.0, 3.0, (m, nx, ny)), lo.reshape(-1, 1, 1), hi)
    phi[0, :20] = hi  # a wide plateau: these tiles are inactive
    P = pad_linear(phi)
    free = (P > lo.reshape(-1, 1, 1) * (1 - 1e-9)) & (P < hi * (1 - 1e-9))
    expected = {(f, ti, tj) for f in range(m) for ti in range(-(-nx // b)) for tj in range(-(-ny // b))
                if free[f, ti * b: min(ti * b + b, nx) + 6, tj * b: min(tj * b + b, ny) + 6].any()}
    runs = kernels.active_runs(P, lo, hi, b)
    got = [(f, ti, tj) for f, ti, j0, j1 in runs for tj in range(j0, j1)]
    assert sorted(got) == sorted(expected) and len(got) == len(set(got))
    assert 0 < len(got) < m * 5 * 6


def test_compiled_ghosts_equal_the_numpy_padding():
    phi = np.random.default_rng(2).random((2, 12, 15))
    P = pad_linear(phi)
    Q = P.copy()
    Q[:, :3], Q[:, -3:], Q[:, :, :3], Q[:, :, -3:] = 0.0, 0.0, 0.0, 0.0
    kernels.fill_ghosts(Q)
    assert np.allclose(Q, P, rtol=0, atol=1e-13)


def test_float32_fronts_stay_float32():
    wind = wind_from_dict(REPORT_VORTICES)
    ws = Workspace(Grid.box((-4, 4), (-4, 4), 41), wind, SolverSettings(dtype="float32", band=None))
    phi = (np.hypot(ws.X, ws.Y) - 1.0).astype(np.float32)
    dt = np.float64(cfl_step(ws, 1.0, 0.0))  # even a numpy float64 step must not promote the front
    assert pad_linear(phi).dtype == np.float32
    assert step(ws, phi, 0.0, dt, 1.0).dtype == np.float32
