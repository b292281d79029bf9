"""Figures for the FBSDE examples (report Figs. 30-32); matplotlib is imported lazily (Agg)."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_lsmc(result, path, reference=None, title="", show_paths=60):
    """(a) uncontrolled vs controlled paths, (b) value coefficients over time (+ reference)."""
    plt = _plt()
    controlled, free = result.controlled_paths(), result.uncontrolled_paths()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    ts = result.ts
    ax1.plot(ts, free[:, :show_paths, 0], color="tab:blue", lw=0.5, alpha=0.5)
    ax1.plot(ts, controlled[:, :show_paths, 0], color="tab:red", lw=0.5, alpha=0.6)
    ax1.set(xlabel="t", ylabel="x", title="uncontrolled (blue) vs controlled (red)")
    labels = result.basis.labels() if hasattr(result.basis, "labels") else None
    for j in range(result.alphas.shape[1]):
        ax2.plot(ts, result.alphas[:, j], label=f"alpha[{labels[j] if labels else j}]")
    if reference is not None:
        for j in range(reference.shape[1]):
            ax2.plot(ts, reference[:, j], "k--", lw=1, label="LQR" if j == 0 else None)
    ax2.set(xlabel="t", ylabel="coefficient", title="value coefficients")
    ax2.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_value(result, path, title=""):
    """(a) paths, (b) V(t, x) over a grid, (c) coefficients (Fig. 32)."""
    plt = _plt()
    controlled, free = result.controlled_paths(), result.uncontrolled_paths()
    fig = plt.figure(figsize=(13, 3.8))
    axes = [fig.add_subplot(1, 3, 1), fig.add_subplot(1, 3, 2, projection="3d"), fig.add_subplot(1, 3, 3)]
    ts = result.ts
    axes[0].plot(ts, free[:, :60, 0], color="tab:blue", lw=0.5, alpha=0.5)
    axes[0].plot(ts, controlled[:, :60, 0], color="tab:red", lw=0.5, alpha=0.6)
    axes[0].set(xlabel="t", ylabel="x", title="uncontrolled (blue) vs controlled (red)")
    lo, hi = np.percentile(result.X[..., 0], [1, 99])
    xs = np.linspace(lo, hi, 40)
    # from the first step on: with every path at x0, t = 0 identifies V(0, x0) only
    rows = np.unique(np.linspace(1, len(ts) - 1, 50).astype(int))
    V = np.array([result.value(i, xs[:, None]) for i in rows])
    T, Xg = np.meshgrid(ts[rows], xs, indexing="ij")
    axes[1].plot_surface(Xg, T, V, cmap="viridis", linewidth=0, antialiased=True)
    axes[1].set(xlabel="x", ylabel="t", zlabel="V", title="value function (visited x: 1-99 %)")
    for j in range(result.alphas.shape[1]):
        axes[2].plot(ts, result.alphas[:, j], label=f"alpha[{result.basis.labels()[j]}]")
    axes[2].set(xlabel="t", title="value coefficients")
    axes[2].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
