"""A pursuit run's summary computed again from its MCAP recording (``zenswarm report run.mcap``).

The evader agent is the referee (``agents/evader.py``): its ``Referee`` turns the vehicles' states,
the pursuers' claims and the target's fixes into the active sequence, the capture and the paths.
Here the same ``Referee`` is fed the recorded messages, each at the moment the evader met it:

- a message at its receive time (the hub's timestamp, as recorded);
- an evader tick at its own ``TargetCommand``'s stamp (the evader puts one each tick, just after
  its step), so a state recorded between the tick and its command's arrival counts after it;
- the chase clock as the evader keeps it: the latest vehicle time plus the time since it came; its
  origin the ``chase_start_s`` the evader's commands carry (the tick that starts the chase is at
  chase time 0, exactly).

What the recording cannot know: the evader's own clock. Its ticks' chase times are the hub's
times of its states plus the evader's stamp, within the states' delivery time of its own; so
capture and switch times, and the paths' sample times, agree with the run's summary to a few
milliseconds, and a path sample near a 0.2 s boundary may fall one evader tick (``evader.rate_hz``)
later or earlier. Whether and by whom the target was caught is what the referee announced (its
``PursuitEvent``), and the active sequence comes from the claims, both as in the run.

    >>> sorted_events([(5, 0, "state", None), (3, 1, "tick", None)])[0][2]
    'tick'
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from zenswarm.agents.evader import Referee
from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.scenario_uav import PursuitSpec
from zenswarm.runtime import records

_KINDS = {records.ros_type(wire.VehicleState): "state", records.ros_type(wire.TargetState): "target",
          records.ros_type(wire.PursuerClaim): "claim", records.ros_type(wire.TargetCommand): "tick",
          records.ros_type(wire.PursuitEvent): "event"}


def is_pursuit(channels: list[tuple[str, str]], swarm: str) -> bool:
    """Does a recording (its channels' keys and types) hold a pursuit: the referee's events or commands."""
    return any(key in (keys.pursuit_event(swarm), keys.target_command(swarm)) for key, _ in channels)


def sorted_events(events: list) -> list:
    """``(t_ns, order, kind, message)`` in the order the evader met them (recorded order breaks ties)."""
    return sorted(events, key=lambda e: (e[0], e[1]))


def _events(path: Path, swarm: str) -> list:
    prefix = f"{keys.ROOT}/{swarm}/"
    out = []
    for order, s in enumerate(records.read_samples(path)):
        if not s.key.startswith(prefix):
            continue
        if s.is_liveliness:
            who = keys.alive_of(s.key)
            if who and who[0] == "pursuer" and who[1].isdigit() and not s.message().alive:
                out.append((s.log_time_ns, order, "gone", int(who[1])))
            continue
        kind = _KINDS.get(s.ros_type)
        if kind is None:
            continue
        m = s.message()
        t_ns = s.log_time_ns
        if kind == "tick" and math.isfinite(m.stamp) and 0 < m.stamp < 1e11:
            t_ns = min(t_ns, int(m.stamp * 1e9))       # the evader's tick, not its command's arrival
        out.append((t_ns, order, kind, m))
    return sorted_events(out)


def pursuit_summary(path: Path, meta: dict) -> dict:
    """The keys of a pursuit launch summary that ``cli/report.py`` reads, from its recording."""
    swarm = meta["swarm"]
    n = int(meta.get("robots", 0))
    referee = Referee(float(meta.get("capture_radius_m", PursuitSpec().capture_radius_m)), n)
    clock = {"t": None, "at": None}         # the evader's: latest vehicle time, and when it came (s)
    t0 = None
    target = None
    ended, end, announced, ready = False, "stopped", None, set()

    def sim_time(at_s: float) -> float | None:
        return None if clock["t"] is None else clock["t"] + (at_s - clock["at"])

    for t_ns, _, kind, m in _events(path, swarm):
        at = t_ns / 1e9
        if kind == "state":
            if clock["t"] is None or m.t_s > clock["t"]:
                clock["t"], clock["at"] = m.t_s, at
            if m.ready:
                ready.add(m.id)
            if t0 is not None and target is not None:
                referee.on_position(m.id, (m.x_m, m.y_m), np.asarray(target), sim_time(at) - t0)
        elif kind == "target":
            target = (m.x_m, m.y_m)
        elif kind == "claim":
            referee.on_claim(m.id, m.active, m.t_s - (t0 if t0 is not None else math.inf))
        elif kind == "gone":
            t = sim_time(at)
            referee.on_gone(m, t - t0 if t is not None and t0 is not None else -math.inf)
        elif kind == "tick":
            t = sim_time(at)
            if t0 is None and m.chase_start_s is not None:
                t0 = t = m.chase_start_s           # the tick that started the chase: chase time 0
            if t is not None and t0 is not None and not ended and target is not None:
                referee.sample_paths(t - t0, target)
        elif kind == "event" and m.kind in ("capture", "timeout"):
            ended, end = True, m.kind
            announced = (m.t_s, m.pursuer) if m.kind == "capture" else None
    if t0 is None and referee.capture is None and not referee.sequence:
        raise ZenswarmError(f"{path}: no chase of swarm '{swarm}' recorded (not a pursuit run's recording?)")
    if end == "timeout":            # the referee announced no capture: none stands
        referee.capture = referee.capture_point = None
    elif announced is not None and (referee.capture is None or referee.capture[1] != announced[1]):
        # the referee's announcement stands, at its tick (one evader tick after the capture at most)
        referee.capture = (announced[0] - t0, announced[1])
        referee.capture_point = None if target is None else np.asarray(target, dtype=float)
    return referee.summary(referee.capture[0] if referee.capture else None) | {
        "scenario": meta.get("scenario", str(path)), "swarm": swarm, "recording": str(path), "end": end,
        "pursuers": n, "chase_start_s": None if t0 is None else round(t0, 3),
        "vehicles_ready": len(ready),
    }
