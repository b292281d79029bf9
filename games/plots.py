"""Figures of the report's section 3.1, 3.2 and 3.4 (matplotlib imported lazily, Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> None:
    fig.tight_layout()
    fig.savefig(Path(path), dpi=110)
    _plt().close(fig)


def _circle(ax, center, r, **kw):
    s = np.linspace(0, 2 * math.pi, 200)
    ax.plot(center[0] + r * np.cos(s), center[1] + r * np.sin(s), **kw)


def spdg_figure(g, path) -> None:
    """Figure 10 (barrier, usable part, BUP), figure 12 (ZNP members) and figure 16(b) (time to capture)."""
    from zenswarm.games import spdg

    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 5))
    bar = spdg.barrier(g)
    s_bar = spdg.bup(g)
    s = np.linspace(-math.pi, math.pi, 400)
    usable = spdg.is_usable(s, g)
    l = g.capture_radius
    a.plot(l * np.sin(s), l * np.cos(s), color="0.7", lw=1)
    a.plot(np.where(usable, l * np.sin(s), np.nan), np.where(usable, l * np.cos(s), np.nan), "k", lw=3,
           label="usable part")
    for k in (-1, 1):
        a.plot(k * l * math.sin(s_bar), l * math.cos(s_bar), "ro")
    for member in spdg.znp_family(np.linspace(s_bar - 2.0, s_bar, 7)[:-1], g, n=200):
        a.plot(member[:, 0], member[:, 1], "--", color="tab:green", lw=0.8)
    a.plot(bar[:, 0], bar[:, 1], "b", lw=2, label="barrier (51)-(52)")
    a.plot([], [], "--", color="tab:green", label="time-optimal members (58)-(60)")
    a.set_title(f"SPDG barrier: v_e={g.evader_speed:g}, v_p={g.pursuer_speed:g}, R={g.turn_radius:g}, l={l:g}")
    a.set_aspect("equal")
    a.legend(loc="lower left", fontsize=8)
    a.set_xlabel("x (P relative to E)")
    a.set_ylabel("y (along E's velocity)")
    lim = 1.2 * np.abs(bar).max()
    xs = np.linspace(-lim, lim, 161)
    X, Y = np.meshgrid(xs, np.linspace(bar[:, 1].min() - 0.3, bar[:, 1].max() + 0.3, 161))
    T = spdg.time_to_capture(np.stack([X, Y], axis=-1), g)
    T = np.where(np.isfinite(T), T, np.nan)
    cs = b.contourf(X, Y, T, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=b, label="time to capture")
    b.plot(bar[:, 0], bar[:, 1], "w", lw=1.5)
    b.set_aspect("equal")
    b.set_title("time to capture (value of the game)")
    _save(fig, path)


def classify_figure(g, point, run, path) -> None:
    from zenswarm.games import spdg

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6))
    bar = spdg.barrier(g)
    ax.plot(bar[:, 0], bar[:, 1], "b", label="barrier")
    _circle(ax, (0, 0), g.capture_radius, color="k")
    ax.plot(run.states[:, 0], run.states[:, 1], "r", label=f"closed loop: {run.outcome}")
    ax.plot(*point, "ro")
    ax.set_aspect("equal")
    ax.legend()
    ax.set_title("P relative to E under both players' strategies")
    _save(fig, path)


def fast_boundary_figure(curve, alpha, path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(curve[:, 0], curve[:, 1], "b")
    ax.plot([0], [0], "k+")
    ax.set_aspect("equal")
    ax.set_xlabel("x / R")
    ax.set_ylabel("y / R")
    ax.set_title(f"boundary B (61)-(62), alpha = {alpha:g}")
    _save(fig, path)


def multi_pursuer_figure(game, pursuers, path) -> None:
    """Figure 15(b): S1, S2, the sets A and B, and the pursuers."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    s1 = game.s1(np.linspace(0, game.tau_m(), 400))
    ax.fill(np.r_[s1[:, 0], 0], np.r_[s1[:, 1], 0], color="tab:blue", alpha=0.2, label="A (u = -1)")
    ax.fill(-np.r_[s1[:, 0], 0], np.r_[s1[:, 1], 0], color="tab:red", alpha=0.2, label="B (u = +1)")
    ax.plot(s1[:, 0], s1[:, 1], "b", label="S1")
    ax.plot(-s1[:, 0], s1[:, 1], "r--", label="S2")
    if pursuers is not None and len(pursuers):
        P = np.asarray(pursuers, dtype=float)
        ax.plot(P[:, 0], P[:, 1], "k^", ms=9, label="pursuers")
    ax.plot([0], [0], "ko")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    ax.set_title(f"multi-pursuer danger zones: v={game.speed:g}, R={game.turn_radius:g}")
    _save(fig, path)


def relay_evasion_figure(pursuers, sub, opt, path) -> None:
    """Figure 20: the optimal (a) and suboptimal (b) evader against the active pursuer."""
    from zenswarm.games.delaunay import DelaunayTriangulation
    from zenswarm.games.zvd import clip_polygon

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharex=True, sharey=True)
    P = np.asarray(pursuers, dtype=float)
    pts = np.vstack([P, sub.evader, opt.evader])
    lo, hi = pts.min(axis=0) - 0.5, pts.max(axis=0) + 0.5
    window = (lo[0], hi[0], lo[1], hi[1])
    dt = DelaunayTriangulation.build(P) if len(P) > 1 else None
    for ax, run, name in ((axes[0], opt, "optimal (collocation)"), (axes[1], sub, "suboptimal (analytic)")):
        if dt is not None:
            for i in range(len(P)):
                cell = clip_polygon(dt.voronoi_cell(i), window)
                ax.fill(cell[:, 0], cell[:, 1], fill=False, ec="c")
        ax.plot(P[:, 0], P[:, 1], "k^", ms=8)
        ax.plot(run.pursuer[:, 0], run.pursuer[:, 1], "r", label="active pursuer")
        ax.plot(run.evader[:, 0], run.evader[:, 1], "g", label="evader")
        ax.set_title(f"{name}: t_c = {run.time_to_capture:.4f}")
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
    _save(fig, path)


def zvd_figure(problem, relay, path) -> None:
    """Figure 25: the ZVD at t = 0, at the first switch and at capture, with the trajectories."""
    from zenswarm.games.zvd import build_zvd

    plt = _plt()
    wind, v = problem.wind_model(), problem.pursuers.airspeed
    stops = [0.0] + relay.switch_times[:1] + [relay.times[-1]]
    fig, axes = plt.subplots(1, len(stops), figsize=(5 * len(stops), 5), sharex=True, sharey=True)
    allp = relay.pursuers.reshape(-1, 2)
    lo, hi = allp.min(axis=0) - 1, allp.max(axis=0) + 1
    window = (lo[0], hi[0], lo[1], hi[1])
    prev = 0
    for ax, t in zip(np.atleast_1d(axes), stops):
        k = int(np.searchsorted(relay.times, t - 1e-9))
        k = min(k, len(relay.times) - 1)
        zvd = build_zvd(relay.pursuers[k], wind, relay.times[k], v)
        for i in range(len(zvd.positions)):
            curve = zvd.zermelo_cell(i, window, samples=300)
            if len(curve):
                ax.plot(np.r_[curve[:, 0], curve[0, 0]], np.r_[curve[:, 1], curve[0, 1]], "c", lw=0.8)
        seg = slice(prev, k + 1)
        for i in range(relay.pursuers.shape[1]):
            ax.plot(relay.pursuers[seg, i, 0], relay.pursuers[seg, i, 1], "b", lw=0.8)
            ax.annotate(str(i + 1), relay.pursuers[k, i], fontsize=8)
        ax.plot(relay.pursuers[k, :, 0], relay.pursuers[k, :, 1], "b^", ms=5)
        ax.plot(relay.target[seg, 0], relay.target[seg, 1], "r", lw=1.5)
        ax.plot(*relay.target[k], "r*", ms=10)
        ax.set_title(f"t = {relay.times[k]:.2f}, active = pursuer {relay.active[min(k, len(relay.active) - 1)] + 1}")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        prev = k
    _save(fig, path)
