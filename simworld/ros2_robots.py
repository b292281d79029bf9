"""Real ROS 2 robots as swarm robots: their pose from ROS 2, their commands out as Twist (pure).

A robot listed in ``[[ros2.robot]]`` is not simulated: its pose is the last one its ROS 2 pose
topic brought (Odometry or PoseStamped), and the velocity its agent commands goes to its
``cmd_vel`` as the unicycle the simulated robots get (``simworld/drive.py``: linear.x, angular.z).
The rule, per robot:

1. a pose younger than ``timeout_s`` makes the robot present: it is in the frame, its agent
   covers with the others, and each tick its latest command becomes a Twist;
2. when its newest pose grows older than ``timeout_s`` it leaves: one zero Twist (stop), and
   it is left out of the frame, so its agent sits out and the others re-tile without it;
3. a fresh pose brings it back (rule 1) at once.

    >>> r = RealRobots([2], timeout_s=1.0)
    >>> r.present(0.0)                        # no pose yet: not in the swarm
    set()
    >>> r.pose(2, (1.0, 2.0, 0.0), now=10.0); r.present(10.5), r.pose_of(2)
    ({2}, (1.0, 2.0, 0.0))
    >>> r.tick(10.5)                          # present: nothing to stop
    []
    >>> r.tick(11.2), r.tick(11.3), r.present(11.3)  # its pose is 1.2 s old: one stop, then it is out
    ([2], [], set())
    >>> r.pose(2, (1.1, 2.0, 0.0), now=12.0); r.present(12.0)
    {2}
"""

from __future__ import annotations

from collections.abc import Iterable


class RealRobots:
    def __init__(self, ids: Iterable[int], timeout_s: float):
        self.ids = tuple(ids)
        self.timeout_s = timeout_s
        self._pose: dict[int, tuple[float, float, float]] = {}
        self._heard: dict[int, float] = {}
        self._stopped: set[int] = set(self.ids)     # never heard counts as stopped: no zero Twist due

    def pose(self, robot_id: int, pose: tuple[float, float, float], now: float) -> None:
        """A pose arrived from the robot's ROS 2 topic (``now``: monotonic seconds)."""
        self._pose[robot_id], self._heard[robot_id] = pose, now
        self._stopped.discard(robot_id)

    def pose_of(self, robot_id: int) -> tuple[float, float, float] | None:
        return self._pose.get(robot_id)

    def present(self, now: float) -> set[int]:
        """The robots whose newest pose is younger than the timeout."""
        return {i for i, t in self._heard.items() if now - t < self.timeout_s}

    def tick(self, now: float) -> list[int]:
        """The robots that left since the last call: each gets one zero Twist."""
        gone = [i for i in self.ids if i not in self._stopped and now - self._heard.get(i, -1e18) >= self.timeout_s]
        self._stopped.update(gone)
        return gone
