"""Figures for GT-DDP runs (report Figs. 28-29); matplotlib is imported lazily with Agg."""

from __future__ import annotations


def plot_ddp(results: dict, path, state_labels=None, targets=None, title=""):
    """Cost per iteration for each run in ``results`` (name -> DDPResult), then the states and
    controls of each run; ``targets`` draws the desired terminal states dashed (Fig. 29)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for (name, r), style in zip(results.items(), ("-", "--", ":")):
        axes[0].plot(range(len(r.costs)), r.costs, "o" + style, ms=3, label=f"{name} ({r.iterations_to_converge} it.)")
        n = r.xs.shape[1]
        shown = range(n) if n <= 6 else [0, 1, 2, 3, 4, 5]
        for j in shown:
            label = state_labels[j] if state_labels else f"x{j}"
            axes[1].plot(r.ts, r.xs[:, j], style, label=f"{label} ({name})" if len(results) > 1 else label)
        axes[2].plot(r.ts[: len(r.us)], r.us[:, 0], style, label=f"u0 ({name})")
        if r.vs.shape[1]:
            axes[2].plot(r.ts[: len(r.vs)], r.vs[:, 0], style, label=f"v0 ({name})")
        if targets is not None:
            for j in shown:
                axes[1].axhline(targets[j], color="r", ls="--", lw=0.7)
    axes[0].set(xlabel="iteration", ylabel="cost", title="cost per iteration")
    axes[1].set(xlabel="t [s]", title="states")
    axes[2].set(xlabel="t [s]", title="controls (minimiser u, maximiser v)")
    for ax in axes:
        ax.legend(fontsize=7)
    if min(min(r.costs) for r in results.values()) > 0:
        axes[0].set_yscale("log")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
