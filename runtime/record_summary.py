"""A launch summary's figures computed again from an MCAP recording (``zenswarm report run.mcap``).

The launcher's monitor (``runtime/monitor.py``) samples the mocap frames every
``[launch] sample_every_s`` of sim time and computes the centroid error and the cost with the
density in force; the same rule on the recorded frames and density states gives the same samples
(``sample_due``, ``coverage_metrics``). What the recording cannot know, and how it stands in:

- the agents alive at a sample are those whose tokens the recording shows alive then (a
  recording without tokens: every robot in the frame);
- an agent's final counters are printed at its exit, never published: the recording has the last
  ``AgentStats`` each agent published (about one a second), so the message ages are those.

    >>> due, kept = 0.0, []
    >>> for t in (0.0, 0.05, 0.1, 0.15, 0.2):
    ...     take, due = sample_due(t, due, 0.1)
    ...     kept += [t] if take else []
    >>> kept
    [0.0, 0.1, 0.2]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.runtime import records
from zenswarm.runtime.monitor import coverage_metrics
from zenswarm.simworld.density_keeper import pick


def sample_due(t_s: float, next_s: float, every_s: float) -> tuple[bool, float]:
    """(take this frame, next due time): the monitor's rule, a frame at or after the due time."""
    return (True, t_s + every_s) if t_s + 1e-9 >= next_s else (False, next_s)


def summary_from_recording(path: Path) -> dict:
    """The keys of a launch summary that ``cli/report.py`` reads, from a coverage run's recording
    (or a pursuit run's: ``runtime/record_pursuit.py``)."""
    from zenswarm.runtime.record_pursuit import is_pursuit, pursuit_summary

    meta = records.read_metadata(path)
    if "domain" not in meta or "swarm" not in meta:
        raise ZenswarmError(f"{path}: no zenswarm metadata (was it written by zenswarm record?)")
    if is_pursuit(records.channels(path), meta["swarm"]):
        return pursuit_summary(path, meta)
    swarm, every = meta["swarm"], float(meta.get("sample_every_s", 0.5))
    frame_key, density_key, clock_key = keys.sim_frame(swarm), keys.density_state(swarm), keys.sim_clock(swarm)
    domain = np.asarray(meta["domain"], dtype=float)
    states = [wire.DensityState(version=0, t_effective_s=0.0, density=meta["density"])]
    densities = {0: Density.from_dict(meta["density"])}
    stats: dict[int, wire.AgentStats] = {}
    series = {k: [] for k in ("t", "centroid_error", "cost", "alive", "mean_position", "density_version")}
    tracks = {"t": [], "xy": []}
    due, last_frame, mode, first_ns, last_ns = 0.0, None, None, None, None
    alive: set[int] | None = None     # None: no tokens recorded
    for s in records.read_samples(path):
        first_ns, last_ns = first_ns or s.log_time_ns, s.log_time_ns
        if s.key == frame_key:
            f = last_frame = s.message()
            take, due = sample_due(f.t_s, due, every)
            if take:
                _sample(f, set(f.ids) if alive is None else alive, domain, states, densities, series, tracks)
        elif s.is_liveliness:
            kind_name = keys.alive_of(s.key)
            if kind_name and kind_name[0] == "agent" and kind_name[1].isdigit():
                alive = set() if alive is None else alive
                (alive.add if s.message().alive else alive.discard)(int(kind_name[1]))
        elif s.key == density_key:
            m = s.message()
            if m.version == max(densities) + 1:       # one version at a time, as the monitor takes them
                densities[m.version] = Density.from_dict(m.density)
                states.append(m)
        elif s.key == clock_key and mode is None:
            mode = s.message().mode
        elif s.ros_type == records.ros_type(wire.AgentStats):
            m = s.message()
            if keys.agent_id_of(s.key) == m.id:
                stats[m.id] = m
    if last_frame is None:
        raise ZenswarmError(f"{path}: no frames of swarm '{swarm}' (not a coverage run's recording?)")
    agents = [{f: getattr(stats[i], f) for f in ("id", "ticks", "sent", "received", "dropped_malformed",
                                                 "dropped_stale", "age_p50_ms", "age_p99_ms", "rate_hz")}
              if i in stats else {"id": i} for i in range(int(meta.get("robots", max(last_frame.ids) + 1)))]
    p50s = [a["age_p50_ms"] for a in agents if "age_p50_ms" in a]
    p99s = [a["age_p99_ms"] for a in agents if "age_p99_ms" in a]
    return {
        "scenario": meta.get("scenario", str(path)), "swarm": swarm, "law": meta.get("law", "?"),
        "mode": mode or "?", "recording": str(path), "ticks": last_frame.tick + 1,
        "t_end_s": series["t"][-1] if series["t"] else 0.0, "wall_s": (last_ns - first_ns) / 1e9,
        "agents": agents, **series, "tracks": tracks, "domain": domain.tolist(),
        "age_ms": {"p50": float(np.median(p50s)) if p50s else 0.0, "p99": float(max(p99s)) if p99s else 0.0,
                   "how": "from the last AgentStats each agent published: p50 median of p50s, p99 worst p99"},
        "density_states": [{"version": d.version, "t_effective_s": d.t_effective_s, "density": d.density}
                           for d in states],
    }


def _sample(f: wire.Frame, alive: set[int], domain, states, densities, series, tracks) -> None:
    """One monitor sample of a frame: the alive robots' metrics with the density in force, and the
    track row (every robot)."""
    index = {i: k for k, i in enumerate(f.ids)}
    tracks["t"].append(f.t_s)
    tracks["xy"].append([[round(f.x_m[index[i]], 4), round(f.y_m[index[i]], 4)] if i in index else None
                         for i in range(max(f.ids) + 1 if f.ids else 0)])
    ids = [i for i in f.ids if i in alive]
    pos = np.array([[f.x_m[index[i]], f.y_m[index[i]]] for i in ids]).reshape(-1, 2)
    state = pick(states, f.t_s)
    try:
        err, cost = coverage_metrics(domain, pos, densities[state.version], f.t_s)
    except ValueError:   # coincident robots: the monitor skips the sample too
        return
    mean = pos.mean(axis=0) if len(pos) else (float("nan"), float("nan"))
    for key, value in (("t", f.t_s), ("centroid_error", err), ("cost", cost), ("alive", len(ids)),
                       ("mean_position", [float(mean[0]), float(mean[1])]), ("density_version", state.version)):
        series[key].append(value)
