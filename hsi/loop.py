r"""The leader-follower loop in one process: leader, distance-keeping followers, haptic feedback.

Each control tick (``rate_hz``), in the order the live processes run it:

1. the device is sampled; its command (the deflection, or for a motorless device the deflection
   plus the last rendered force) gives the leader's velocity, gain * command capped at vmax;
2. each follower computes ``followers.keep_distances`` from its neighbours' positions as published
   at the start of the tick, and holds that velocity for the tick (zero-order hold, like a robot
   that receives one command per tick);
3. the operator computes M~, F(M~) and the rendered force from the same poses and the leader's
   commanded velocity (``feedback.feedback``) and sends the force to the device.

The run summary records when the leader first came within ``mark_radius_m`` of each mark (in any
order, as in the report's user study), the mean force felt while the leader moved, the range of
M~ and the worst edge-length error of the followers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zenswarm.hsi.feedback import feedback
from zenswarm.hsi.followers import desired_lengths, keep_distances, neighbour_table
from zenswarm.hsi.haptics import device_velocity
from zenswarm.hsi.settings import LeaderFollower


@dataclass
class Trace:
    t: list[float] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    m: list[float | None] = field(default_factory=list)
    force: list[tuple[float, float, float]] = field(default_factory=list)
    best: list[tuple[float, ...]] = field(default_factory=list)
    edge_error: list[float] = field(default_factory=list)


def max_edge_error(x: np.ndarray, edges, lengths) -> float:
    return max(abs(float(np.linalg.norm(x[i] - x[j])) - lengths[(i, j)]) for i, j in edges)


def mark_times(t, leader_track, marks, radius) -> list[float | None]:
    out = []
    for mark in np.asarray(marks, dtype=float):
        hit = np.flatnonzero(np.linalg.norm(np.asarray(leader_track) - mark, axis=1) <= radius)
        out.append(float(t[hit[0]]) if hit.size else None)
    return out


def summarise(trace: Trace, settings: LeaderFollower) -> dict:
    settings = settings.resolved()
    leader = settings.leaders[0]
    track = np.array([p[leader] for p in trace.positions])
    moving = [k for k, m in enumerate(trace.m) if m is not None]
    forces = [float(np.hypot(trace.force[k][0], trace.force[k][2])) for k in moving]
    ms = [trace.m[k] for k in moving]
    times = mark_times(trace.t, track, settings.marks, settings.mark_radius_m)
    return {
        "time_to_mark": times,
        "reached_all": all(t is not None for t in times),
        "mean_force": float(np.mean(forces)) if forces else 0.0,
        "M_min": float(min(ms)) if ms else None,
        "M_max": float(max(ms)) if ms else None,
        "M_mean": float(np.mean(ms)) if ms else None,
        "max_edge_error_m": float(max(trace.edge_error)),
        "ticks": len(trace.t),
        "rate_hz": settings.rate_hz,
        "followers": len(settings.positions) - len(settings.leaders),
    }


class Team:
    """The simulated team and the per-tick exchange; ``tick`` is one control period."""

    def __init__(self, settings: LeaderFollower):
        self.settings = settings = settings.resolved()
        self.x = np.array(settings.positions, dtype=float)
        self.edges = [tuple(e) for e in settings.edges]
        self.lengths = desired_lengths(self.x, self.edges)
        self.leaders = list(settings.leaders)
        self.tables = {i: neighbour_table(self.edges, self.lengths, i)
                       for i in range(len(self.x)) if i not in self.leaders}
        self.force = (0.0, 0.0, 0.0)
        self.dt = 1.0 / settings.rate_hz

    def tick(self, t: float, device, trace: Trace | None = None):
        s, x = self.settings, self.x
        command = device.command(t, (self.force[0], self.force[2]))
        v_leader = device_velocity(*command, gain=s.device_gain, vmax=s.vmax_m_s)
        fb = feedback(x, self.edges, self.leaders, v_leader, device.sample(t), s)
        self.force = fb.force
        if trace is not None:
            trace.t.append(t)
            trace.positions.append(x.copy())
            trace.m.append(fb.m)
            trace.force.append(fb.force)
            trace.best.append(fb.best)
            trace.edge_error.append(max_edge_error(x, self.edges, self.lengths))
        v = np.zeros_like(x)
        for leader in self.leaders:
            v[leader] = v_leader
        for i, table in self.tables.items():
            v[i] = keep_distances(x[i], {j: x[j] for j in table}, table, s.gain, s.vmax_m_s)
        self.x = x + self.dt * v
        return fb


def run(settings: LeaderFollower, device, duration: float | None = None) -> Trace:
    """Simulate the loop for ``duration`` seconds (default: the settings' duration)."""
    team, trace = Team(settings), Trace()
    steps = int(round((settings.duration_s if duration is None else duration) * settings.rate_hz))
    for k in range(steps + 1):
        team.tick(k * team.dt, device, trace)
    return trace


def plot(trace: Trace, settings: LeaderFollower, path) -> None:
    """Trajectories with the graph at start and end, and M~ and |F| over time."""
    settings = settings.resolved()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2))
    pos = np.array(trace.positions)
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], lw=1, color="C3" if i in settings.leaders else "C0")
    for snap, style in ((pos[0], ":"), (pos[-1], "-")):
        for i, j in settings.edges:
            ax.plot(*zip(snap[i], snap[j]), style, color="k", lw=1)
        ax.scatter(snap[:, 0], snap[:, 1], s=25, color="k", zorder=3)
    for m in settings.marks:
        ax.scatter(*m, marker="x", s=90, color="C2", zorder=4)
    ax.set_aspect("equal")
    ax.set_title("team (dotted: start, solid: end; red: leader)")
    t = np.array(trace.t)
    mm = np.array([np.nan if m is None else m for m in trace.m])
    f = np.array([np.hypot(fx, fz) for fx, _, fz in trace.force])
    bx.plot(t, mm, label="M~ (eq. 4)")
    bx.set_ylim(-0.1, len(settings.positions) - len(settings.leaders) + 0.1)
    bx.set_xlabel("t (s)")
    bx2 = bx.twinx()
    bx2.plot(t, f * 1000, color="C1", lw=1, label="|F| (mm of deflection)")
    bx.legend(loc="upper left")
    bx2.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
