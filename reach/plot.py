"""Figures of a solved reach game: fronts at capture, optimal paths, front expansion (cf. report
figures 26-27). matplotlib is imported here only, with the Agg backend."""

from __future__ import annotations

import numpy as np


def _axes_setup(ax, grid, wind, t):
    ax.set_aspect("equal")
    ax.set_xlim(grid.lo[0], grid.hi[0])
    ax.set_ylim(grid.lo[1], grid.hi[1])
    xs = np.linspace(grid.lo[0], grid.hi[0], 21)
    ys = np.linspace(grid.lo[1], grid.hi[1], 21)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    w = wind.velocity(np.stack([X, Y], -1), t)
    if not np.any(w):
        return
    ax.quiver(X, Y, w[..., 0], w[..., 1], color="0.75", width=0.002)


def plot_game(game, result, paths, out, title: str = "") -> None:
    """Three panels: (a) fronts at T and capture point, (b) both optimal paths, (c) front expansion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid, h = game.grid, result.history
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    X, Y = np.meshgrid(grid.x, grid.y, indexing="ij")
    T = result.time_to_capture
    ax = axes[0]
    _axes_setup(ax, grid, game.wind, h.times[-1])
    ax.contour(X, Y, h.pursuer[-1], levels=[0], colors="tab:red")
    ax.contour(X, Y, h.evader[-1], levels=[0], colors="tab:green")
    ax.plot(*game.pursuer.start, "r^", *game.evader.start, "gs")
    if result.capture_point is not None:
        ax.plot(*result.capture_point, "k*", ms=12)
    ax.set_title(f"(a) fronts at T = {T:.3f} s" if T else "(a) fronts at t_max (no capture)")
    ax = axes[1]
    _axes_setup(ax, grid, game.wind, 0.0)
    if paths is not None:
        p, e = paths
        ax.plot(p.points[:, 0], p.points[:, 1], "m--", label="pursuer")
        ax.plot(e.points[:, 0], e.points[:, 1], "g-", label="evader")
        ax.plot(*result.capture_point, "k*", ms=12)
        ax.legend(loc="lower right")
    ax.set_title("(b) optimal paths (backtracked, eqs. 130-131)")
    ax = axes[2]
    _axes_setup(ax, grid, game.wind, 0.0)
    picks = np.unique(np.linspace(0, len(h.times) - 1, 8).astype(int))
    for k in picks:
        ax.contour(X, Y, h.pursuer[k], levels=[0], colors="tab:red", linewidths=0.8)
        ax.contour(X, Y, h.evader[k], levels=[0], colors="tab:green", linewidths=0.8)
    if paths is not None:
        ax.plot(paths[0].points[:, 0], paths[0].points[:, 1], "m--", lw=1)
        ax.plot(paths[1].points[:, 0], paths[1].points[:, 1], "g-", lw=1)
    ax.set_title("(c) front expansion, t = " + ", ".join(f"{h.times[k]:.1f}" for k in picks[::2]) + " ...")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
