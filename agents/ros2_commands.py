"""A host's agents in ROS 2: each agent's command as ``<ns>/robot_<id>/cmd_vel`` (Twist).

One node per host process (``host_<lo>_<hi>``, or ``agent_<id>`` for a process of one agent),
one publisher per hosted agent. The Twist is the command the agent sends, as the unicycle the
simulated robot drives (``simworld/drive.py``: linear.x forward, angular.z turn rate, at the
robot's heading in the tick's frame). At most ``MAX_RATE_HZ``, like the sim's poses; a ROS 2
robot's own Twist comes from the sim, which holds its freshest pose (``simworld/ros2_side.py``).
Every Twist has one layout (six float64), so it is packed in one ``struct`` call (``core/ros2_cdr.py``)
rather than built and serialised by rosbags.

    >>> node_name([3]), node_name(range(0, 50))
    ('agent_3', 'host_0_49')
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np

from zenswarm.core.ros2_cdr import CdrLayout
from zenswarm.core.ros2_msgs import twist
from zenswarm.core.ros2_node import Ros2Participant, Ros2Settings
from zenswarm.simworld.drive import unicycles_from_velocities
from zenswarm.simworld.ros2_side import TWIST, publish_every


def node_name(ids: Iterable[int]) -> str:
    ids = sorted(ids)
    return f"agent_{ids[0]}" if len(ids) == 1 else f"host_{ids[0]}_{ids[-1]}"


class HostRos2:
    def __init__(self, session, scenario, ids: Iterable[int], dt_s: float):
        ids = sorted(ids)
        self.settings = s = Ros2Settings.of(scenario.ros2)
        self.sim, self.every = scenario.sim, publish_every(dt_s)
        self.p = Ros2Participant(session, s)
        node = self.p.node(node_name(ids))
        real = {r.id for r in scenario.ros2.robot}
        self.pubs = {i: node.publisher(s.topic(f"robot_{i}", "cmd_vel"), TWIST) for i in ids if i not in real}
        self.twist = CdrLayout(self.p.types.store, twist(self.p.types, 0.0, 0.0))
        #: the host thread's CPU in publishing (the host's summary ``ros2_cpu_s``): what ROS 2 costs
        #: its loop, measured within one run (benchmarks/runtime_scale.py --ros2)
        self.cpu_s = 0.0

    def publish(self, tick: int, ids, v_xy: np.ndarray, frame) -> None:
        """The tick's commands (planar velocities ``v_xy`` (n, 2) of robots ``ids`` at their headings
        in ``frame``) as Twist, on every k-th tick."""
        if tick % self.every:
            return
        cpu0 = time.thread_time()
        try:
            self._publish(ids, v_xy, frame_headings(frame, ids))
        finally:
            self.cpu_s += time.thread_time() - cpu0

    def _publish(self, ids, v_xy: np.ndarray, theta: np.ndarray) -> None:
        pubs = [self.pubs.get(i) for i in ids]
        wanted = [n for n, pub in enumerate(pubs) if pub is not None and pub.wanted]   # someone listens
        if not wanted:
            return
        s = self.sim
        v, w = unicycles_from_velocities(np.asarray(v_xy, dtype=float)[wanted], np.asarray(theta, dtype=float)[wanted],
                                         s.lookahead_m, s.wheel_base_m, s.max_wheel_speed_m_s)
        pack = self.twist.pack
        for n, vi, wi in zip(wanted, v.tolist(), w.tolist()):
            pubs[n].publish_cdr(pack(vi, 0.0, 0.0, 0.0, 0.0, wi))     # linear (v, 0, 0), angular (0, 0, w)


def frame_headings(frame, ids) -> np.ndarray:
    """The headings of robots ``ids`` in a frame (whose ids may skip robots out of the swarm)."""
    where = {j: n for n, j in enumerate(frame.ids)}
    theta = frame.theta_rad
    return np.array([theta[where[i]] for i in ids], dtype=float)
