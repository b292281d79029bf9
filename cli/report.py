"""``zenswarm report RUN.json --png out.png``: a launch summary in numbers, and as a figure.

``RUN.mcap``, a recording (``launch --record RUN.mcap``), gives the same numbers and figure,
computed from its frames and density states as the launcher's monitor computed them.

Coverage runs: a map (trajectories, final cells, density contours at the end, each operator edit
marked where and when it took effect), convergence, cost and message ages. Pursuit runs: a map of
the pursuers' and target's paths with the active pursuer's segments drawn bold and the capture
point, and the active pursuer over chase time.
"""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from zenswarm.cli.common import emit, json_option


def kind_of(summary: dict) -> str:
    """'coverage' or 'pursuit' (a summary of neither raises KeyError, reported by the command)."""
    if "centroid_error" in summary:
        return "coverage"
    if "active_sequence" in summary:
        return "pursuit"
    raise KeyError("neither 'centroid_error' (coverage) nor 'active_sequence' (pursuit)")


def tracks_array(tracks: dict) -> np.ndarray:
    """The summary's ``tracks`` (per sample, [x, y] by robot id or None) as (T, n, 2) with NaN gaps."""
    rows = tracks.get("xy") or []
    n = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), n, 2), np.nan)
    for k, row in enumerate(rows):
        for i, xy in enumerate(row):
            if xy is not None:
                out[k, i] = xy
    return out


def active_segments(summary: dict) -> list[tuple[int, float, float]]:
    """(pursuer, from, to) in chase time: who held the active role when, up to capture or the end."""
    seq, switches = summary.get("active_sequence") or [], summary.get("switch_times_s") or []
    paths_t = (summary.get("paths") or {}).get("t") or [0.0]
    end = summary.get("capture_time_s") or paths_t[-1]
    starts = [0.0, *switches]
    return [(p, starts[k], starts[k + 1] if k + 1 < len(starts) else end) for k, p in enumerate(seq)]


def _coverage_figure(summary: dict, plt):
    from zenswarm.core.density import Density
    from zenswarm.coverage.plot import draw_map
    from zenswarm.operator.edits import edit_marks

    has_map = bool(summary.get("tracks", {}).get("t")) and summary.get("domain") is not None
    if has_map:  # the map large on the left, the three time series beside it
        fig = plt.figure(figsize=(14, 7))
        grid = fig.add_gridspec(2, 3, width_ratios=[1.6, 1, 1])
        axes = [fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[0, 2]),
                fig.add_subplot(grid[1, 1:])]
    else:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    if has_map:
        states = summary["density_states"]
        t_end = float(summary["tracks"]["t"][-1])
        current = max((s for s in states if s["t_effective_s"] <= t_end + 1e-9), key=lambda s: s["version"])
        draw_map(axes[0], np.asarray(summary["domain"], dtype=float), tracks_array(summary["tracks"]),
                 Density.from_dict(current["density"]), t_end, edit_marks(states, t_end))
        axes[0].set_title(f"paths, final cells and phi at t = {t_end:.1f} s; operator edits in purple", fontsize=9)
        axes = axes[1:]
    t = summary["t"]
    axes[0].semilogy(t, summary["centroid_error"], color="C0")
    axes[0].set(xlabel="sim time (s)", ylabel="centroid error ||p - c|| (m)", title="convergence")
    axes[1].plot(t, summary["cost"], color="C1")
    axes[1].set(xlabel="sim time (s)", ylabel="locational cost H (eq. 22)", title="cost")
    if summary.get("alive"):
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
    return fig


def _pursuit_figure(summary: dict, plt):
    paths = summary.get("paths") or {"t": [], "target": [], "pursuers": []}
    t = np.asarray(paths["t"], dtype=float)
    fig, (ax, ax_seq) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.4, 1]})
    colours = plt.get_cmap("tab10" if len(paths["pursuers"]) <= 10 else "tab20")
    for i, track in enumerate(paths["pursuers"]):
        xy = np.array([p if p is not None else (np.nan, np.nan) for p in track], dtype=float).reshape(-1, 2)
        if not len(xy):
            continue
        ax.plot(xy[:, 0], xy[:, 1], color=colours(i % 20), lw=0.8, alpha=0.6)
        first = xy[~np.isnan(xy[:, 0])]
        if len(first):
            ax.plot(*first[0], marker="^", color=colours(i % 20), ms=6)
            ax.annotate(str(i), first[0], fontsize=7, xytext=(3, 3), textcoords="offset points")
        for p, t0, t1 in active_segments(summary):
            if p == i:
                on = (t >= t0) & (t <= t1)
                ax.plot(xy[on, 0], xy[on, 1], color=colours(i % 20), lw=3.0)
    target = np.asarray(paths["target"], dtype=float).reshape(-1, 2)
    if len(target):
        ax.plot(target[:, 0], target[:, 1], color="black", lw=1.6, ls="--", label="target")
        ax.plot(*target[0], marker="o", color="black", ms=6)
    if summary.get("capture_point_m"):
        ax.plot(*summary["capture_point_m"], marker="*", color="tab:red", ms=16, mec="black",
                label=f"capture by {summary['captured_by']} at {summary['capture_time_s']:.2f} s")
    ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="paths; bold: the active pursuer")
    ax.legend(fontsize=8, loc="best")
    for p, t0, t1 in active_segments(summary):
        ax_seq.plot([t0, t1], [p, p], color=colours(p % 20), lw=6, solid_capstyle="butt")
    ax_seq.set(xlabel="chase time (s)", ylabel="active pursuer", title="who was active")
    ax_seq.set_yticks(range(len(paths["pursuers"]) or 1))
    ax_seq.grid(True, alpha=0.3)
    outcome = f"captured at {summary['capture_time_s']:.2f} s" if summary.get("captured") else "not captured"
    fig.suptitle(f"pursuit: {summary.get('pursuers', '?')} pursuers, {outcome}", fontsize=10)
    return fig


def plot_summary(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = (_coverage_figure if kind_of(summary) == "coverage" else _pursuit_figure)(summary, plt)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


@click.command("report")
@click.argument("run", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write the figure here.")
@json_option
def report(run: Path, png, as_json) -> None:
    """Summarise a launch summary JSON or an MCAP recording, coverage or pursuit (and draw it with --png)."""
    from zenswarm.core.errors import ZenswarmError

    try:
        if run.suffix == ".mcap":   # a recording: the same figures, computed from its frames (runtime/record_summary.py)
            from zenswarm.runtime.record_summary import summary_from_recording

            s = summary_from_recording(run)
        else:
            s = json.loads(run.read_text())
        kind = kind_of(s)
        if kind == "coverage":
            err, cost = s["centroid_error"], s["cost"]
            out = {"kind": kind, "agents": len(s["agents"]), "t_end_s": s.get("t_end_s"),
                   "centroid_error_first": err[0] if err else None, "centroid_error_last": err[-1] if err else None,
                   "cost_first": cost[0] if cost else None, "cost_last": cost[-1] if cost else None,
                   "age_p50_ms": s["age_ms"]["p50"], "age_p99_ms": s["age_ms"]["p99"]}
        else:
            out = {"kind": kind, "pursuers": s.get("pursuers"), "captured": s["captured"],
                   "capture_time_s": s.get("capture_time_s"), "captured_by": s.get("captured_by"),
                   "active_sequence": s["active_sequence"], "capture_point_m": s.get("capture_point_m")}
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ZenswarmError(f"{run}: not a zenswarm launch summary ({exc})") from None
    if png is not None:
        plot_summary(s, png)
    emit(out | {"png": str(png) if png else None}, as_json)
