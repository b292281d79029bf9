"""Replay: a recording's messages back onto a bus, on their original keys, as their original bytes,
paced by the times they were recorded (``records.read_samples``).

The pacing is a pure function of the recorded times, so a slow publish never shifts the rest of
the run: each sample is due at ``(t - t_first) / speed`` after the replay started, and a late
one goes at once.

    >>> [round(due_s(t, 1.0, speed=2.0), 3) for t in (1.0, 1.5, 3.0)]
    [0.0, 0.25, 1.0]

Liveliness tokens come and go as recorded (the console and the viewer see who was alive). ROS 2
topics are replayed as a ROS 2 node would publish them: a node ``replay`` with a publisher
(liveliness token, GID) per topic, declared before the first sample so ``ros2 topic list`` and
``ros2 topic echo`` find them, and every sample with a fresh rmw_zenoh attachment (its
subscribers drop samples without one).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from zenswarm.core import ros2
from zenswarm.core.ros2_node import Ros2Participant, Ros2Settings
from zenswarm.runtime.records import LIVELINESS, Sample, topic_of, wire_type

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


class Publishers:
    """One publisher per recorded key: plain for zenswarm's keys, a ROS 2 node's for ROS 2 topics."""

    def __init__(self, session, channels: Iterable[tuple[str, str]]):
        self.session = session
        self._plain: dict[str, object] = {}
        self._ros2: dict[str, object] = {}
        self._participants: dict[tuple[int, str], Ros2Participant] = {}
        self._nodes: dict[tuple[int, str], object] = {}
        self._tokens: dict[str, object] = {}
        for key, ros_type in channels:
            if wire_type(ros_type) is None and ros_type != LIVELINESS and key not in self._ros2:
                self._declare_ros2(key, ros_type)

    def _declare_ros2(self, key: str, ros_type: str) -> None:
        domain, type_hash = int(key.split("/", 1)[0]), key.rsplit("/", 1)[1]
        distro = "humble" if type_hash == ros2.HUMBLE_TYPE_HASH else "jazzy"
        where = (domain, distro)
        if where not in self._nodes:
            self._participants[where] = Ros2Participant(self.session, Ros2Settings(domain, "/", distro))
            self._nodes[where] = self._participants[where].node("replay")
        pub = self._nodes[where].publisher(topic_of(key)[0], ros_type)
        if str(pub.publisher.key_expr) == key:
            self._ros2[key] = pub
        # else: a type hash this rosbags store does not give (another release's): published plainly below

    def put(self, sample: Sample) -> None:
        """Publish one recorded sample; a liveliness change declares or drops that token."""
        key = sample.key
        if sample.is_liveliness:
            token = self._tokens.pop(key, None)
            if token is not None:
                token.undeclare()
            if sample.message().alive:
                self._tokens[key] = self.session.liveliness().declare_token(key)
            return
        payload = sample.payload
        pub = self._ros2.get(key)
        if pub is not None:
            pub.sequence_number += 1
            pub.publisher.put(payload, attachment=ros2.attachment(pub.sequence_number, time.time_ns(), pub.gid))
            return
        plain = self._plain.get(key)
        if plain is None:
            plain = self._plain[key] = self.session.declare_publisher(key)
        plain.put(payload)

    def close(self) -> None:
        for entity in [*self._tokens.values(), *self._plain.values()]:
            entity.undeclare()
        for participant in self._participants.values():
            participant.close()


def replay(publishers: Publishers, samples: Iterable[Sample], speed: float, stop: threading.Event,
           progress: Callable[[float], None] = lambda t: None, from_s: float | None = None,
           to_s: float | None = None) -> ReplayResult:
    """Publish the samples (a whole recording, in order) on their keys at their pace, from ``from_s``
    to ``to_s`` seconds after the first one, until they end or ``stop`` is set. The presence before
    ``from_s`` is put in place at once (the tokens alive at that moment); data before it is skipped;
    the pace starts at the first data sample."""
    out = ReplayResult()
    start = first = origin = None
    for s in samples:
        if stop.is_set():
            break
        t = s.log_time_ns / 1e9
        origin = t if origin is None else origin
        if to_s is not None and t - origin > to_s:
            break
        if from_s is not None and t - origin < from_s:
            if s.is_liveliness:
                publishers.put(s)
            continue
        if start is None and not s.is_liveliness:     # the clock starts at the first data sample:
            start, first = time.monotonic(), t          # the tokens before it (a launch's start-up) go at once
            out.first_s = t - origin
        if start is not None:
            wait = start + due_s(t, first, speed) - time.monotonic()
            if wait > 0 and stop.wait(wait):
                break
            out.late_max_s = max(out.late_max_s, -wait)
        publishers.put(s)
        out.messages += 1
        out.last_s = t - origin
        progress(out.last_s)
    out.wall_s = time.monotonic() - start if start is not None else 0.0
    return out
