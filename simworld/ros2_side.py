"""The simworld process in ROS 2: what it owns, published in ROS 2 form beside its own keys.

Two nodes in the sim's one session (composition, as rmw_zenoh maps a process to a session):

- ``sim``: ``<ns>/robot_<id>/pose`` (PoseStamped in ``map``, like motion capture) and ``/tf``
  (``map`` -> ``<ns>/robot_<id>``); for each ``[[ros2.robot]]`` it subscribes to the robot's pose
  topic and publishes its ``cmd_vel`` (``simworld/ros2_robots.py`` has the rule);
- ``density``: ``<ns>/density`` (MarkerArray, one labelled 1-sigma ellipse per Gaussian) on every
  change and once a second for late joiners; with ``[ros2] edit_density = true`` it subscribes to
  the clicked-point topic, and each point becomes an ``add`` edit, applied and acknowledged
  (version up, state published) exactly like an operator's.

Poses and /tf go out at most ``MAX_RATE_HZ`` (every k-th tick, k from dt, so lockstep runs stay
deterministic); a real robot's Twist goes out every tick it is present. Poses and /tf are packed
into their CDR layouts (``core/ros2_cdr.py``: the frame ids fixed, one /tf layout per set of robots
present), not built and serialised by rosbags: 2.4 ms a publication at 200 robots, now a tenth of it.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from zenswarm.core import wire
from zenswarm.core.ros2_cdr import CdrLayout
from zenswarm.core.ros2_msgs import density_markers, point_of, pose_of, pose_stamped, tf_message, twist
from zenswarm.core.ros2_node import Ros2Participant, Ros2Settings
from zenswarm.core.ros2_types import stamp
from zenswarm.simworld.drive import unicycles_from_velocities
from zenswarm.simworld.ros2_robots import RealRobots

log = logging.getLogger(__name__)

#: what a viewer needs, not the control rate: every sample is a Zenoh put (about 1 us of the
#: publisher's thread, and its I/O threads' share), 200 poses and a /tf per publication at 200 robots
MAX_RATE_HZ = 10.0
POSE, TF, TWIST = "geometry_msgs/msg/PoseStamped", "tf2_msgs/msg/TFMessage", "geometry_msgs/msg/Twist"
MARKERS, POINT, ODOM = "visualization_msgs/msg/MarkerArray", "geometry_msgs/msg/PointStamped", "nav_msgs/msg/Odometry"


def publish_every(dt_s: float, max_rate_hz: float = MAX_RATE_HZ) -> int:
    """Publish every k-th tick so that the rate stays at most ``max_rate_hz``.

    >>> publish_every(0.05), publish_every(0.01), publish_every(1.0), publish_every(0.05, 30.0)
    (2, 10, 1, 1)
    """
    return max(1, math.ceil(1.0 / (dt_s * max_rate_hz) - 1e-9))


class SimRos2:
    def __init__(self, session, scenario, n: int, dt_s: float, apply_edit: Callable[[wire.DensityEdit], None]):
        spec = scenario.ros2
        self.settings = s = Ros2Settings.of(spec)
        self.spec, self.apply_edit, self.sim = spec, apply_edit, scenario.sim
        self.every = publish_every(dt_s)
        self.p = Ros2Participant(session, s)
        self.t = self.p.types
        sim, density = self.p.node("sim"), self.p.node("density")
        self.pose_pubs = [sim.publisher(s.topic(f"robot_{i}", "pose"), POSE) for i in range(n)]
        self.tf_pub = sim.publisher("/tf", TF)
        self.pose_layout = CdrLayout(self.t.store, pose_stamped(self.t, 0.0, 0.0, 0.0, 0.0))
        self._tf_layout: tuple[tuple[int, ...], CdrLayout] | None = None     # (ids, their /tf's layout)
        self.density_pub = density.publisher(s.topic("density"), MARKERS)
        self._density_sent = (-1, -math.inf)       # (version, monotonic time) of the last MarkerArray
        self._clicks = 0
        self._lock = threading.Lock()
        self.real = RealRobots([r.id for r in spec.robot], spec.pose_timeout_s)
        self.cmd_pubs = {}
        for r in spec.robot:
            sim.subscription(r.pose, (ODOM, POSE), self._on_pose(r.id))
            self.cmd_pubs[r.id] = sim.publisher(r.cmd_vel, TWIST)
        if spec.edit_density:
            density.subscription(spec.clicked_point.topic, (POINT,), self._on_point)

    def _on_pose(self, robot_id: int):
        def on_pose(ros_type: str, message) -> None:
            pose = pose_of(ros_type, message)
            if all(math.isfinite(v) for v in pose):
                with self._lock:
                    self.real.pose(robot_id, pose, time.monotonic())
        return on_pose

    def _on_point(self, ros_type: str, message) -> None:
        x, y = point_of(message)
        with self._lock:
            self._clicks += 1
            # named by wall time: a sim restarted on its edit log must not reuse an earlier click's name
            name = f"clicked_{time.time_ns() // 1_000_000}_{self._clicks}"
        cp = self.spec.clicked_point
        self.apply_edit(wire.DensityEdit(op="add", name=name, mean=[x, y], sigma=cp.sigma, weight=cp.weight))

    # per tick ------------------------------------------------------------------------------------------
    def poses(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The world's (n, 3) poses with the real robots' ROS 2 poses in place, and the mask of the
        robots in the swarm this tick (the simulated ones, and the real ones heard recently)."""
        out, present = poses.copy(), np.ones(len(poses), dtype=bool)
        with self._lock:
            here = self.real.present(time.monotonic())
            for i in self.real.ids:
                present[i] = i in here
                if i in here:
                    out[i] = self.real.pose_of(i)
        return out, present

    def publish(self, tick: int, stamp_s: float, ids: list[int], xy: np.ndarray, theta: np.ndarray) -> None:
        """The tick's poses and transforms, on every k-th tick."""
        if tick % self.every:
            return
        real = set(self.real.ids)
        sec, nsec = stamp(stamp_s)
        # the heading as a quaternion about z, by math as Ros2Types.yaw (numpy's sin may differ in the last bit)
        qz, qw = [math.sin(th / 2) for th in theta.tolist()], [math.cos(th / 2) for th in theta.tolist()]
        pack = self.pose_layout.pack
        for i, p, z, w in zip(ids, xy.tolist(), qz, qw):
            # a real robot's own pose topic is its truth; it is not echoed. Unheard topics cost nothing.
            if i not in real and self.pose_pubs[i].wanted:
                self.pose_pubs[i].publish_cdr(pack(sec, nsec, p[0], p[1], 0.0, 0.0, 0.0, z, w))
        if self.tf_pub.wanted:
            numbers = []
            for p, z, w in zip(xy.tolist(), qz, qw):
                numbers += (sec, nsec, p[0], p[1], 0.0, 0.0, 0.0, z, w)
            self.tf_pub.publish_cdr(self._tf_layout_of(ids).pack(*numbers))

    def _tf_layout_of(self, ids: list[int]) -> CdrLayout:
        """The /tf layout of these robots (their child frames fix it), rebuilt when the set changes."""
        key = tuple(ids)
        if self._tf_layout is None or self._tf_layout[0] != key:
            zero = np.zeros(len(ids))
            example = tf_message(self.t, 0.0, self.settings.namespace, ids, np.zeros((len(ids), 2)), zero)
            self._tf_layout = (key, CdrLayout(self.t.store, example))
        return self._tf_layout[1]

    def publish_density(self, state: wire.DensityState, density, t_s: float) -> None:
        """The density's markers on a new version, and once a second (a late RViz2 sees it)."""
        now = time.monotonic()
        version, sent = self._density_sent
        if self.density_pub.wanted and (state.version != version or now - sent >= 1.0):
            self._density_sent = (state.version, now)
            self.density_pub.publish(density_markers(self.t, time.time(), density, t_s, state.version))

    def drive(self, commands: dict[int, tuple[float, float]], poses: np.ndarray) -> dict[int, tuple[float, float]]:
        """Send the real robots' commands as Twist (zero to a robot that just left); return the
        commands for the simulated robots only."""
        with self._lock:
            gone = self.real.tick(time.monotonic())
            here = self.real.present(time.monotonic())
        for i in gone:
            log.warning("ROS 2 robot %d: no pose for %.1f s; stopped, out of the swarm until it returns",
                        i, self.real.timeout_s)
            self.cmd_pubs[i].publish(twist(self.t, 0.0, 0.0))
        ids = [i for i in self.real.ids if i in here]
        if ids:
            u = np.array([commands.get(i, (0.0, 0.0)) for i in ids], dtype=float)
            s = self.sim
            v, w = unicycles_from_velocities(u, poses[ids, 2], s.lookahead_m, s.wheel_base_m, s.max_wheel_speed_m_s)
            for i, vi, wi in zip(ids, v.tolist(), w.tolist()):
                self.cmd_pubs[i].publish(twist(self.t, vi, wi))
        return {i: c for i, c in commands.items() if i not in self.cmd_pubs}

    def close(self) -> None:
        self.p.close()
