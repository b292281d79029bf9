"""Deterministic fixed-step simulation of a coverage law (single integrator p_i' = u_i).

Every step evaluates the law exactly as the agents would (the same compiled kernels, through
``integrals.stacked_quantities`` and ``laws.stacked_velocities``) and advances with classical RK4
or explicit Euler. TVD-C runs guarded (``laws.tvd_c_guarded``): ``Run.law_steps`` says for each
step whether eq. 30 ran as printed, guarded or fell back (the most altered of the step's stages). A stage position that leaves the convex domain is projected back
onto it (a wall; counted in ``Run.projections``, zero for the shipped scenarios). At each recorded
time the run stores the positions, the stacked centroid error ||p - c|| (Theorem 2) and the
locational cost H (eq. 22).

    >>> from zenswarm.core.density import Density
    >>> run = simulate([[0, 0], [1, 0], [1, 1], [0, 1]], [[0.1, 0.5], [0.6, 0.5]], Density(1.0),
    ...                law="lloyd", kappa=1.0, dt=0.5, duration=20.0, integrator="euler")
    >>> np.round(run.positions[-1], 4).tolist()                  # the two-strip CVT of the unit square
    [[0.25, 0.5], [0.75, 0.5]]
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import project_into
from zenswarm.coverage.cells import as_domain
from zenswarm.coverage.integrals import stacked_quantities
from zenswarm.coverage.laws import LAW_MODES, SIGMA_GUARD, saturate, stacked_velocities

log = logging.getLogger(__name__)

__all__ = ["Run", "simulate", "simulate_scenario", "INTEGRATORS"]

INTEGRATORS = ("rk4", "euler")


@dataclass(frozen=True, eq=False)
class Run:
    law: str
    t: np.ndarray                    # (K,)
    positions: np.ndarray            # (K, n, 2)
    centroids: np.ndarray            # (K, n, 2)
    centroid_error: np.ndarray       # (K,) ||p - c|| stacked over agents
    cost: np.ndarray                 # (K,) H(p, t), eq. 22
    projections: int                 # stage positions pulled back into the domain
    law_steps: tuple[str, ...] = ()  # (K - 1,) what ran each step: the law, or for tvd-c one of LAW_MODES
    sigma_min: np.ndarray | None = None   # (K,) smallest singular value of I - dc/dp (tvd-c runs only)


def simulate(domain, positions, density: Density, law: str = "tvd-d1", kappa: float = 1.0, dt: float = 0.01,
             duration: float = 10.0, hops: int = 2, integrator: str = "rk4", vmax: float | None = None,
             tol: float = 1e-10, t0: float = 0.0, user_velocities: Callable | None = None,
             progress: Callable[[float], None] | None = None,
             sigma_guard: float = SIGMA_GUARD) -> Run:
    """Integrate ``law`` from ``positions`` (n, 2) at ``t0`` for ``duration`` seconds in steps of ``dt``.

    ``user_velocities(positions, t) -> (n, 2)`` replaces the named law (then only ``law`` names it
    in the result): a user-written law, wrapped by ``agents/user_law.py``; saturated to ``vmax`` too.
    ``progress(seconds simulated)`` is called after every step (``cli.common.Progress``).
    """
    if integrator not in INTEGRATORS:
        raise ZenswarmError(f"unknown integrator {integrator!r} (expected rk4 or euler)")
    if not (dt > 0 and duration > 0):
        raise ZenswarmError(f"dt and duration must be > 0, got dt={dt}, duration={duration}")
    steps = int(round(duration / dt))
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * duration:
        raise ZenswarmError(f"duration {duration} is not a whole number of steps dt={dt}")
    dom = as_domain(domain)
    p = np.array(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ZenswarmError(f"positions must be (n, 2), got shape {p.shape}")
    projections = 0
    edges = np.roll(dom, -1, axis=0) - dom

    def inside(x):
        nonlocal projections
        # core.geometry.inside_convex with tol 0, its edges computed once (this runs every stage)
        d = x[:, None, :] - dom
        bad = ~np.all(edges[:, 0] * d[..., 1] - edges[:, 1] * d[..., 0] >= 0, axis=1)
        if bad.any():
            projections += int(bad.sum())
            x = x.copy()
            for i in np.flatnonzero(bad):
                x[i] = project_into(dom, x[i])
        return x

    def rhs(x, t, stacked=None):
        if user_velocities is not None:
            v = np.asarray(user_velocities(x, t), dtype=float)
            return (v if vmax is None else np.stack([saturate(u, vmax) for u in v])), law
        st = stacked if stacked is not None else stacked_quantities(dom, x, density, t, tol)
        return stacked_velocities(law, st, kappa, hops, vmax, sigma_guard)

    def worst(*modes):
        return law if law != "tvd-c" else max(modes, key=LAW_MODES.index)

    ts, ps, cs, errs, costs, steps_law, sigmas = [], [], [], [], [], [], []
    for k in range(steps + 1):
        t = t0 + k * dt
        st = stacked_quantities(dom, p, density, t, tol)
        ts.append(t)
        ps.append(p.copy())
        cs.append(st.centroid)
        errs.append(float(np.sqrt(np.sum((p - st.centroid) ** 2))))
        costs.append(float(st.cost.sum()))
        if law == "tvd-c":
            sigmas.append(float(np.linalg.svd(np.eye(2 * len(p)) - st.jacobian(), compute_uv=False)[-1]))
        if progress is not None:
            progress(k * dt)
        if k == steps:
            break
        k1, m1 = rhs(p, t, st)
        if integrator == "euler":
            p = inside(p + dt * k1)
            steps_law.append(worst(m1))
            continue
        k2, m2 = rhs(inside(p + 0.5 * dt * k1), t + 0.5 * dt)
        k3, m3 = rhs(inside(p + 0.5 * dt * k2), t + 0.5 * dt)
        k4, m4 = rhs(inside(p + dt * k3), t + dt)
        p = inside(p + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
        steps_law.append(worst(m1, m2, m3, m4))
    if projections:
        log.info("%d stage positions were projected back into the domain", projections)
    return Run(law, np.array(ts), np.array(ps), np.array(cs), np.array(errs), np.array(costs), projections,
               tuple(steps_law), np.array(sigmas) if sigmas else None)


def simulate_scenario(scenario, law: str | None = None, hops: int | None = None, duration: float | None = None,
                      dt: float | None = None, user_velocities: Callable | None = None,
                      progress: Callable[[float], None] | None = None) -> Run:
    """Run a ``core.scenario.Scenario`` with its [control] settings, optionally overridden."""
    c = scenario.control
    return simulate(scenario.domain_polygon(), scenario.initial_positions(), scenario.density_field(),
                    law=law or c.law, kappa=c.kappa, dt=dt or c.dt, duration=duration or c.duration,
                    hops=hops or c.hops, integrator=c.integrator, vmax=c.vmax, tol=c.tol,
                    user_velocities=user_velocities, progress=progress)
