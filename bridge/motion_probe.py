"""Setpoint-to-motion probes: when did a vehicle start to obey a changed setpoint, and how soon could it have?

A probe opens when an agent's setpoint changes by more than ``min_change_m_s`` and the vehicle
has to change its velocity by more than that too; it closes at the first telemetry whose ground
velocity has covered ``FRACTION`` (10 %) of the commanded change. The commanded change is
measured from the vehicle's velocity when the probe opened (its last telemetry), not from the
previous setpoint: a vehicle still on its way to the previous setpoint goes straight from where it
is to the new one (first-order lag), so progress along (new - previous setpoint) can be small or
negative for hundreds of milliseconds. Measured that way it was at 50 and 200 UAVs: probes opened
while an earlier change was in flight were 23 of 24 and 26 of 26 of those above 150 ms on a calm
run, with the vehicle's own progress taking 240-260 ms at p99 instead of 45-80 ms (docs/uav.md).

``motion_floor_s`` is the vehicle model's own share (simworld/vehicle.py: the air velocity tracks
its target to first order, tau, with the acceleration capped): the time 10 % of a change takes
once the setpoint is applied, with no network, no scheduling and continuous telemetry. Each probe
keeps its floor beside its latency, so the summary reports the latency in excess of it too.
Assumed: the change is within the airspeed and climb limits after the wind (a change the vehicle
cannot make at all is dropped after ``give_up_s`` and counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FRACTION = 0.1  # of the commanded change, for "it moved"


def motion_floor_s(change_m_s: float, tau_s: float, accel_max_m_s2: float, fraction: float = FRACTION) -> float:
    """Time for a first-order velocity lag ``tau_s`` with acceleration cap ``accel_max_m_s2`` to
    cover ``fraction`` of a velocity change of size ``change_m_s``. The error shrinks along a straight
    line at min(error / tau, accel_max): capped while the error exceeds accel_max * tau.

    >>> round(motion_floor_s(0.5, 0.3, 3.0) * 1000, 1)     # lag-bound: -tau ln 0.9
    31.6
    >>> round(motion_floor_s(2.0, 0.3, 3.0) * 1000, 1)     # capped throughout: 0.2 m/s at 3 m/s^2
    66.7
    """
    e0, e1, knee = change_m_s, (1.0 - fraction) * change_m_s, accel_max_m_s2 * tau_s
    if e0 <= 0.0:
        return 0.0
    if e0 <= knee:
        return tau_s * math.log(e0 / e1)
    if e1 >= knee:
        return (e0 - e1) / accel_max_m_s2
    return (e0 - knee) / accel_max_m_s2 + tau_s * math.log(knee / e1)


@dataclass
class _Open:
    stamp_wall: float
    v0: tuple[float, float, float]
    dv: tuple[float, float, float]
    floor_s: float


class MotionProbes:
    """The probes of ``count`` vehicles, one open at a time per vehicle; plain floats (called per
    setpoint and per telemetry). ``latencies_s[i]`` and ``floors_s[i]`` are the closed probes'
    latency (agent stamp to the telemetry's arrival) and floor, in the same order."""

    def __init__(self, count: int, tau_s: float = 0.3, accel_max_m_s2: float = 3.0, min_change_m_s: float = 0.2,
                 give_up_s: float = 5.0):
        self.tau_s, self.accel_max, self.min_change, self.give_up_s = tau_s, accel_max_m_s2, min_change_m_s, give_up_s
        self._open: list[_Open | None] = [None] * count
        self.latencies_s: list[list[float]] = [[] for _ in range(count)]
        self.floors_s: list[list[float]] = [[] for _ in range(count)]
        self.dropped = 0

    def on_setpoint(self, i: int, stamp_wall: float, command, previous, velocity) -> bool:
        """A setpoint ``command`` replaced ``previous`` while the vehicle flew ``velocity`` (all
        world-frame 3-tuples); opens a probe if it is a change worth timing. True if it opened one."""
        if self._open[i] is not None:
            return False
        if math.dist(command, previous) <= self.min_change:
            return False
        dv = (command[0] - velocity[0], command[1] - velocity[1], command[2] - velocity[2])
        size = math.hypot(*dv)
        if size <= self.min_change:   # already flying (about) that: nothing to time
            return False
        self._open[i] = _Open(stamp_wall, tuple(velocity), dv, motion_floor_s(size, self.tau_s, self.accel_max))
        return True

    def on_velocity(self, i: int, velocity, wall: float) -> None:
        """Telemetry of vehicle ``i``: its ground velocity (world frame) arrived at ``wall``."""
        probe = self._open[i]
        if probe is None:
            return
        v0, dv = probe.v0, probe.dv
        moved = (velocity[0] - v0[0]) * dv[0] + (velocity[1] - v0[1]) * dv[1] + (velocity[2] - v0[2]) * dv[2]
        if moved >= FRACTION * (dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]):
            self.latencies_s[i].append(wall - probe.stamp_wall)
            self.floors_s[i].append(probe.floor_s)
            self._open[i] = None
        elif wall - probe.stamp_wall > self.give_up_s:
            self._open[i] = None   # never reached (pushed off by wind, or overridden): counted, not timed
            self.dropped += 1

    def excess_s(self) -> list[float]:
        """Every closed probe's latency minus its floor: what the network, the scheduling and the
        telemetry's period add to the vehicle's own response."""
        return [lat - floor for lats, floors in zip(self.latencies_s, self.floors_s) for lat, floor in zip(lats, floors)]
