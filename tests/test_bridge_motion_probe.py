"""Setpoint-to-motion probes (bridge/motion_probe.py) against the vehicle model integrated step by
step (simworld/vehicle.step_many), and the bridge loop forwarding a setpoint without waiting for its
tick (bridge/runner.py) against a real simulated vehicle on loopback."""

import math
import threading
import time

import numpy as np
import pytest
from mavlink_helpers import free_port_offset
from runtime_helpers import wait_until

from zenswarm.bridge.motion_probe import FRACTION, MotionProbes, motion_floor_s
from zenswarm.bridge.runner import BridgeRunner
from zenswarm.simworld.endpoint import Ports
from zenswarm.simworld.uav_fleet import build_fleet
from zenswarm.simworld.vehicle import VehicleParams, step_many

TAU, ACCEL, DT = 0.3, 3.0, 0.0002
P = VehicleParams()


def fly(ground_v0, command, wind, seconds):
    """The ground velocity of one vehicle at 2.5 m, air velocity settled at ground_v0 - wind, flying
    ``command`` from t = 0: a list of (t, ground velocity) every DT."""
    pos, air = np.array([[0.0, 0.0, 2.5]]), np.array([[*(np.subtract(ground_v0[:2], wind)), ground_v0[2]]])
    limits = [np.array([x]) for x in (P.airspeed_max_m_s, P.climb_max_m_s, ACCEL, TAU)]
    out = []
    for k in range(int(seconds / DT)):
        pos, air, ground = step_many(pos, air, np.array([command]), np.array([True]), np.array([wind]), DT, *limits)
        out.append(((k + 1) * DT, ground[0].tolist()))
    return out


def first_reached(track, v0, dv):
    need = FRACTION * float(np.dot(dv, dv))
    return next(t for t, v in track if float(np.dot(np.subtract(v, v0), dv)) >= need)


@pytest.mark.parametrize("v0, command, wind", [
    ((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0)),          # lag-bound
    ((0.0, 0.0, 0.0), (0.7, 0.7, 0.0), (0.3, 0.2)),          # past the knee (0.9 m/s): capped, then lag
    ((0.8, 0.3, 0.0), (-0.6, -0.2, 0.0), (0.3, 0.4)),        # capped throughout
    ((1.2, 0.4, 0.0), (0.0, 0.0, 0.0), (0.3, -0.4)),         # stop, into the wind
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.6), (0.0, 0.0)),          # climb
])
def test_the_floor_is_when_the_integrated_vehicle_covers_ten_percent(v0, command, wind):
    dv = np.subtract(command, v0)
    floor = motion_floor_s(float(np.linalg.norm(dv)), TAU, ACCEL)
    assert first_reached(fly(v0, command, wind, 0.3), v0, dv) == pytest.approx(floor, abs=2 * DT)


def test_a_probe_opened_in_flight_closes_at_its_floor():
    """The vehicle is on its way to its previous setpoint (1.12, 0.38) at (0.31, -0.02) when (0.88,
    0.59) arrives (a case of the 200-UAV run): measured from the previous setpoint the change points
    where the vehicle does not go, so the probe would stay open; from the vehicle's velocity it
    closes when 10 % of that change is flown, with perfect telemetry at its floor."""
    v0, previous, command = (0.31, -0.02, 0.0), (1.12, 0.38, 0.0), (0.88, 0.59, 0.0)
    probes = MotionProbes(1, TAU, ACCEL)
    assert probes.on_setpoint(0, 100.0, command, previous, v0)
    for t, v in fly(v0, command, (0.3, 0.1), 1.0):
        probes.on_velocity(0, v, 100.0 + t)
    assert len(probes.latencies_s[0]) == 1 and probes.dropped == 0
    floor = motion_floor_s(math.dist(command, v0), TAU, ACCEL)
    assert probes.floors_s[0] == [floor]
    assert probes.latencies_s[0][0] == pytest.approx(floor, abs=2 * DT)
    assert probes.excess_s()[0] == pytest.approx(0.0, abs=2 * DT)


def test_no_probe_for_a_change_the_vehicle_already_flies_and_one_at_a_time():
    probes = MotionProbes(2)
    assert not probes.on_setpoint(0, 0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.9, 0.05, 0.0))   # there already
    assert not probes.on_setpoint(0, 0.0, (1.0, 0.0, 0.0), (0.9, 0.0, 0.0), (0.0, 0.0, 0.0))    # setpoint barely changed
    assert probes.on_setpoint(1, 0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert not probes.on_setpoint(1, 0.05, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))   # one open already


def test_a_change_never_flown_is_dropped_and_counted():
    probes = MotionProbes(1, give_up_s=5.0)
    assert probes.on_setpoint(0, 0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(1, 120):
        probes.on_velocity(0, (0.0, 0.05, 0.0), 0.05 * k)   # pushed sideways, never along the change
    assert probes.dropped == 1 and probes.latencies_s == [[]]


def test_a_setpoint_goes_out_at_once_not_at_the_next_tick():
    """With a 1 h tick the loop sleeps until a datagram or a setpoint wakes it: the vehicle gets
    the new setpoint all the same (without the wake-up it would get it an hour later)."""
    offset = free_port_offset(1)
    ports = Ports.with_offset(offset, gcs_port=0)
    fleet = build_fleet(1, _NoWind(), ports)
    runner = BridgeRunner(1, send_base=ports.send_base, listen_base=ports.listen_base)
    stop_fleet, stop_bridge = threading.Event(), threading.Event()
    threads = [threading.Thread(target=fleet.run, args=(stop_fleet,), daemon=True),
               threading.Thread(target=runner.run, args=(stop_bridge,), daemon=True)]
    try:
        for t in threads:
            t.start()
        assert wait_until(lambda: runner.links[0].ready, 120, 0.1)
        stop_bridge.set()
        threads[1].join(10)
        slow = threading.Event()
        threads[1] = threading.Thread(target=runner.run, args=(slow, 3600.0), daemon=True)
        threads[1].start()
        time.sleep(1.0)   # past the restarted loop's first tick, which would take the setpoint anyway
        runner.set_velocity(0, (0.4, -0.3, 0.0), stamp_wall=None)
        sp = fleet.state
        assert wait_until(lambda: sp.sp_velocity[0].round(3).tolist() == [0.4, -0.3, 0.0], 60, 0.05)
        slow.set()
        runner._wake_w.send(b"\0")   # let the slow loop see its stop
    finally:
        stop_fleet.set()
        stop_bridge.set()
        for t in threads:
            t.join(10)
        runner.close()
        fleet.close()


class _NoWind:
    @staticmethod
    def velocity(x, t):
        return np.zeros((len(x), 2))
