"""Cost of one leader-follower tick and of the operator's feedback (M~, F, push directions).

Runs the shipped scenario in-process and times: ``feedback.feedback`` (what the operator computes
per tick from live poses), one follower's ``keep_distances`` (what each follower computes), and a
full in-process tick. Prints conditions (numpy version, load) with the figures; minimum of repeats.

    python benchmarks/hsi_loop.py
"""

from __future__ import annotations

import os
import platform
import timeit
from pathlib import Path

import numpy as np

from zenswarm.hsi.devices import load_path
from zenswarm.hsi.feedback import feedback
from zenswarm.hsi.followers import keep_distances
from zenswarm.hsi.loop import Team, run, summarise
from zenswarm.hsi.settings import load_leader_follower

ROOT = Path(__file__).resolve().parents[1]


def best(stmt, number=200, repeat=5) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def main() -> None:
    s = load_leader_follower(ROOT / "scenarios" / "leader_follower.toml")
    device = load_path(ROOT / "scenarios" / s.script)
    x = np.array(s.positions)
    fb = best(lambda: feedback(x, s.edges, s.leaders, [0.07, 0.06], (0.007, 0.006), s))
    kd = best(lambda: keep_distances(x[1], {0: x[0], 2: x[2], 3: x[3]}, {0: 0.3, 2: 0.3, 3: 0.3}, 40.0, 0.3))
    team = Team(s)
    tick = best(lambda: team.tick(2.0, device), number=100)
    trace = run(s, device)
    summary = summarise(trace, s)
    print(f"python {platform.python_version()}, numpy {np.__version__}, load {os.getloadavg()[0]:.2f}")
    print(f"N = {len(x)} robots, |E| = {len(s.edges)}, rate {s.rate_hz} Hz")
    print(f"operator feedback (J, M~, F, push directions): {fb * 1e6:.0f} us")
    print(f"one follower's distance-keeping law:           {kd * 1e6:.0f} us")
    print(f"one in-process tick (all agents + operator):   {tick * 1e6:.0f} us")
    print(f"scripted run: marks at {summary['time_to_mark']} s, M~ in [{summary['M_min']:.3g}, "
          f"{summary['M_max']:.3g}] (mean {summary['M_mean']:.2f}), mean |F| {summary['mean_force'] * 1e3:.2f} mm, "
          f"max edge error {summary['max_edge_error_m'] * 100:.1f} cm")


if __name__ == "__main__":
    main()
