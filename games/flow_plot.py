"""Figures of the affine-flow game (cf. report figures 21-24); matplotlib imported lazily (Agg)."""

from __future__ import annotations

import numpy as np

from zenswarm.games.flow_barrier import barriers, optimal_trajectories
from zenswarm.games.flow_game import FlowGame, is_usable, terminal_surface


def plot_barriers(ax, game: FlowGame, tau_max: float, extent: float, value=None, trajectories: int = 16) -> None:
    """Panel (a): terminal circle (usable black, non-usable red), barriers, characteristics, V map."""
    if value is not None:
        V = np.where(np.isfinite(value.values), value.values, np.nan)
        X, Y = np.meshgrid(value.grid.x, value.grid.y, indexing="ij")
        cs = ax.contourf(X, Y, V, levels=12, cmap="Blues_r", alpha=0.6)
        ax.figure.colorbar(cs, ax=ax, shrink=0.8, label=f"time to capture (s), blank: not captured by {value.t_max} s")
    s = np.linspace(0, 2 * np.pi, 721)
    l = game.capture_radius
    usable = is_usable(game, s)
    for mask, colour in ((usable, "k"), (~usable, "r")):
        xs = np.where(mask, l * np.cos(s), np.nan)
        ys = np.where(mask, l * np.sin(s), np.nan)
        ax.plot(xs, ys, colour, lw=2)
    for tr in optimal_trajectories(game, tau_max, trajectories):
        ax.plot(tr.points[:, 0], tr.points[:, 1], "m--", lw=0.7)
    for k, b in enumerate(barriers(game, tau_max)):
        p = np.array([np.cos(b.s), np.sin(b.s)]) * l
        ax.plot(*p, "ko", ms=4)
        ax.annotate(f"P{k + 1}", p, textcoords="offset points", xytext=(4, 4), fontsize=8)
        if b.valid:
            ax.plot(b.points[:, 0], b.points[:, 1], "b-", lw=1.5)
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ts = terminal_surface(game)
    ax.set_title(f"(a) relative frame: sigma={ts.sigma:.4g}, zeta={ts.zeta:.4g}")


def plot_play(ax, game: FlowGame, play) -> None:
    """Panel (b): inertial optimal paths over the flow field."""
    pts = np.concatenate([play.pursuer, play.evader])
    lo, hi = pts.min(0) - 0.15, pts.max(0) + 0.15
    X, Y = np.meshgrid(np.linspace(lo[0], hi[0], 15), np.linspace(lo[1], hi[1], 15), indexing="ij")
    W = np.stack([X, Y], -1) @ game.A.T
    ax.quiver(X, Y, W[..., 0], W[..., 1], color="0.6")
    ax.plot(play.evader[:, 0], play.evader[:, 1], "g-", label="evader")
    ax.plot(play.pursuer[:, 0], play.pursuer[:, 1], "m--", label="pursuer")
    ax.add_patch(__import__("matplotlib.patches", fromlist=["Circle"]).Circle(
        play.pursuer[-1], game.capture_radius, fill=False, color="r"))
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"(b) optimal play, time to capture {play.tau:.3f} s")


def figure(game: FlowGame, out, tau_max: float, extent: float, value=None, play=None, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 2 if play is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 5.5), squeeze=False)
    plot_barriers(axes[0, 0], game, tau_max, extent, value)
    if play is not None:
        plot_play(axes[0, 1], game, play)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
