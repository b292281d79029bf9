"""The ``zenswarm coverage run --plot`` figure (trajectories, final cells, density contours, log error)
and its map panel, which ``zenswarm report`` draws for launched runs too.

matplotlib is imported inside the function with the Agg backend, so importing this module is free.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from zenswarm.core.density import Density
from zenswarm.coverage.integrals import global_quantities
from zenswarm.coverage.simulate import Run


def draw_map(ax, domain: np.ndarray, tracks: np.ndarray, density: Density, t_end: float, marks=()) -> None:
    """Trajectories, final cells (with centroids), density contours at ``t_end``, edit marks.

    ``tracks`` is (T, n, 2) with NaN where a robot was not seen; a robot's last seen position
    counts as its final one. ``marks`` are ``operator.edits.edit_marks`` dicts.
    """
    lo, hi = domain.min(axis=0), domain.max(axis=0)
    xs, ys = np.linspace(lo[0], hi[0], 160), np.linspace(lo[1], hi[1], 160)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    phi = density.phi(grid, t_end)
    ax.contourf(xs, ys, phi, levels=14, cmap="Greys", alpha=0.55)
    ax.contour(xs, ys, phi, levels=6, colors="0.35", linewidths=0.5)
    closed = np.vstack([domain, domain[:1]])
    ax.plot(closed[:, 0], closed[:, 1], color="black", lw=1.2)
    seen = ~np.isnan(tracks[..., 0])
    last = np.array([tracks[np.flatnonzero(seen[:, i])[-1], i] if seen[:, i].any() else (np.nan, np.nan)
                     for i in range(tracks.shape[1])])
    final = last[~np.isnan(last[:, 0])]
    if len(final):
        for q in global_quantities(domain, final, density, t_end):
            poly = np.vstack([q.cell.polygon, q.cell.polygon[:1]])
            ax.plot(poly[:, 0], poly[:, 1], color="tab:blue", lw=0.9)
            ax.plot(*q.centroid, marker="x", color="tab:red", ms=5)
    for i in range(tracks.shape[1]):
        path_i = tracks[seen[:, i], i]
        if len(path_i):
            ax.plot(path_i[:, 0], path_i[:, 1], color="tab:orange", lw=1.0)
            ax.plot(*path_i[0], marker="o", mfc="none", color="tab:orange", ms=4)
            ax.plot(*path_i[-1], marker="o", color="tab:blue", ms=4)
    symbols = {"add": "P", "remove": "X", "change": "D"}
    for m in marks:
        ax.plot(*m["xy"], marker=symbols.get(m["op"], "o"), color="tab:purple", ms=9, mec="white", mew=0.8)
        ax.annotate(f"{m['op']} {m['name']}\nv{m['version']}, t = {m['t']:.1f} s", m["xy"], fontsize=7,
                    color="tab:purple", xytext=(6, 6), textcoords="offset points",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.set_aspect("equal")


def plot_run(run: Run, domain: np.ndarray, density: Density, path: str | Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(10, 4.6), gridspec_kw={"width_ratios": [1, 1.15]})
    t_end = float(run.t[-1])
    draw_map(ax, domain, np.asarray(run.positions, dtype=float), density, t_end)
    ax.set_title(f"{run.law}: trajectories, cells and phi at t = {t_end:g} s", fontsize=10)
    ax_err.semilogy(run.t, np.maximum(run.centroid_error, 1e-16), color="tab:red", label="||p - c||")
    ax_err.set_xlabel("t (s)")
    ax_err.set_ylabel("centroid error ||p - c||", color="tab:red")
    ax_cost = ax_err.twinx()
    ax_cost.plot(run.t, run.cost, color="tab:green", lw=1.0, label="H (eq. 22)")
    ax_cost.set_ylabel("locational cost H", color="tab:green")
    ax_err.grid(True, which="both", alpha=0.3)
    ax_err.set_title(title or "centroid error (log) and cost", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
