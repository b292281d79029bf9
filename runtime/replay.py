"""Replay: a recording's messages back onto a bus, on their original keys, as their original bytes,
paced by the times they were recorded (``records.read_samples``).

The pacing is a pure function of the recorded times, so a slow publish never shifts the rest of
the run: each sample is due at ``(t - t_first) / speed`` after the replay started, and a late
one goes at once.

    >>> [round(due_s(t, 1.0, speed=2.0), 3) for t in (1.0, 1.5, 3.0)]
    [0.0, 0.25, 1.0]
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from zenswarm.core import ros2
from zenswarm.runtime.records import Sample, wire_type

#: how long a new client gives the router's subscriber declarations to reach it before it publishes
#: (a publisher that knows of no subscriber drops its puts locally; declarations arrive within
#: milliseconds on loopback, the rest is margin for a loaded machine)
SETTLE_S = 1.0


def due_s(t_s: float, t_first_s: float, speed: float) -> float:
    """When a sample recorded at ``t_s`` is due, in seconds after the replay's start."""
    return (t_s - t_first_s) / speed


@dataclass
class ReplayResult:
    messages: int = 0
    first_s: float = 0.0      # the replayed span, in seconds after the recording's first message
    last_s: float = 0.0
    wall_s: float = 0.0
    late_max_s: float = 0.0   # the latest any sample went out after it was due


def replay(session, samples: Iterable[Sample], speed: float, stop: threading.Event,
           progress: Callable[[float], None] = lambda t: None, t_recording_start_ns: int | None = None) -> ReplayResult:
    """Publish every sample on its key at its pace; ROS 2 samples with a fresh rmw_zenoh attachment
    (its subscribers drop samples without one) from one GID for this replay."""
    gid = ros2.gid(f"zenswarm replay {time.time_ns()}")
    pubs: dict[str, object] = {}
    seq = 0
    out = ReplayResult()
    start = first = None
    for s in samples:
        if stop.is_set():
            break
        t = s.log_time_ns / 1e9
        if start is None:
            start, first = time.monotonic(), t
            origin = first if t_recording_start_ns is None else t_recording_start_ns / 1e9
            out.first_s = t - origin
        wait = start + due_s(t, first, speed) - time.monotonic()
        if wait > 0 and stop.wait(wait):
            break
        out.late_max_s = max(out.late_max_s, -wait)
        pub = pubs.get(s.key)
        if pub is None:
            pub = pubs[s.key] = session.declare_publisher(s.key)
        if wire_type(s.ros_type) is None:      # a ROS 2 topic's sample
            seq += 1
            pub.put(s.payload, attachment=ros2.attachment(seq, time.time_ns(), gid))
        else:
            pub.put(s.payload)
        out.messages += 1
        out.last_s = t - origin
        progress(out.last_s)
    out.wall_s = time.monotonic() - start if start is not None else 0.0
    for pub in pubs.values():
        pub.undeclare()
    return out

