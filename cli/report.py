"""``zenswarm report RUN.json --png out.png``: a static figure of a launch summary."""

from __future__ import annotations

import json
from pathlib import Path

import click

from zenswarm.cli.common import emit, json_option


def plot_summary(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    t = summary["t"]
    axes[0].semilogy(t, summary["centroid_error"], color="C0")
    axes[0].set(xlabel="sim time (s)", ylabel="centroid error ||p - c|| (m)", title="convergence")
    axes[1].plot(t, summary["cost"], color="C1")
    axes[1].set(xlabel="sim time (s)", ylabel="locational cost H (eq. 22)", title="cost")
    if "alive" in summary and summary["alive"]:
        ax2 = axes[1].twinx()
        ax2.step(t, summary["alive"], where="post", color="0.6", lw=0.8)
        ax2.set_ylabel("agents alive", color="0.5")
        ax2.set_ylim(0, max(summary["alive"]) + 1)
    agents = summary["agents"]
    ids = [a["id"] for a in agents]
    axes[2].bar([i - 0.2 for i in ids], [a.get("age_p50_ms", 0) for a in agents], width=0.4, label="p50")
    axes[2].bar([i + 0.2 for i in ids], [a.get("age_p99_ms", 0) for a in agents], width=0.4, label="p99")
    axes[2].set(xlabel="agent", ylabel="message age (ms)", title="message ages")
    axes[2].legend()
    fig.suptitle(f"{summary['scenario']}: {len(agents)} agents, {summary['law']}, {summary['mode']}, "
                 f"{summary['wall_s']:.1f} s wall", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


@click.command("report")
@click.argument("run", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write the figure here.")
@json_option
def report(run: Path, png, as_json) -> None:
    """Summarise a launch summary JSON (and draw it with --png)."""
    from zenswarm.core.errors import ZenswarmError

    try:
        s = json.loads(run.read_text())
        err, cost = s["centroid_error"], s["cost"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ZenswarmError(f"{run}: not a zenswarm launch summary ({exc})") from None
    if png is not None:
        plot_summary(s, png)
    out = {"agents": len(s["agents"]), "t_end_s": s.get("t_end_s"), "centroid_error_first": err[0] if err else None,
           "centroid_error_last": err[-1] if err else None, "cost_first": cost[0] if cost else None,
           "cost_last": cost[-1] if cost else None, "age_p50_ms": s["age_ms"]["p50"], "age_p99_ms": s["age_ms"]["p99"],
           "png": str(png) if png else None}
    emit(out, as_json)
