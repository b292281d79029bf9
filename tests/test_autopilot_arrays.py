"""The fleet's array step equals the per-vehicle autopilot, vehicle by vehicle, tick by tick.

Twelve vehicles of both flavours, with their own limits and failsafes, in a vortex and in a
time-varying wind, each commanded by its own seeded pilot (arming, take-off, offboard / GUIDED,
velocity and position setpoint streams that stop, land, RTL, forced disarms, stream rates): once
as one ``AutopilotArrays`` stepped by ``advance``, once as twelve ``ScalarAutopilot``
(tests/autopilot_reference.py: the old per-vehicle ``tick``). Replies, modes, arming, counters,
events and telemetry must be equal, and states equal to 1e-9. Why 1e-9: both sides evaluate the
same float64 expressions in the same order; only numpy's exp and the wind's vectorised sums may
differ from the scalar ones by an ulp (1e-16 relative), and the velocity lag is a contraction, so
such differences do not grow. A wrong term moves a vehicle by 1e-5 m or more in one 20 ms tick.
"""

import math

import numpy as np
import pytest
from autopilot_reference import ScalarAutopilot
from pymavlink.dialects.v20 import common as mav

from zenswarm.core.wind import UniformWind, wind_from_dict
from zenswarm.simworld import modes
from zenswarm.simworld.autopilot import AutopilotConfig, fleet_autopilots
from zenswarm.simworld.vehicle import VehicleParams

NAN = float("nan")
GCS = mav.MAVLink(None, srcSystem=255, srcComponent=190)
PARSER = mav.MAVLink(None)
TOL = 1e-9


def wire(msg):
    return PARSER.parse_buffer(msg.pack(GCS))[0]


def configs(n=12):
    out = []
    for i in range(n):
        params = VehicleParams(airspeed_max_m_s=0.6 if i % 4 == 3 else 1.0 + 0.1 * i, accel_max_m_s2=1.5 + 0.5 * (i % 3),
                               tau_s=0.2 + 0.05 * (i % 5))
        out.append(AutopilotConfig(index=i, flavour="ardupilot" if i % 3 == 2 else "px4", start_m=(2.0 * i, 1.0 - i),
                                   failsafe="land" if i % 5 == 4 else "hold", params=params))
    return out


class Pilot:
    """One vehicle's seeded commands: a scripted start (arm, take off), then random actions."""

    def __init__(self, config, seed):
        self.c, self.rng = config, np.random.default_rng(seed)
        self.stream, self.next_sp, self.v = False, 0.0, (0.0, 0.0, 0.0)

    def messages(self, t):
        sid, px4, rng = self.c.system_id, self.c.flavour == "px4", self.rng
        cmd = lambda c, *p: wire(GCS.command_long_encode(sid, 1, c, 0, *(list(p) + [NAN] * (7 - len(p)))))  # noqa: E731
        out = []
        if abs(t - 0.5) < 1e-9:
            out.append(cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) if px4 else cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4))
        if abs(t - 0.6) < 1e-9 and not px4:
            out.append(cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        if abs(t - 1.0) < 1e-9:
            out.append(cmd(mav.MAV_CMD_NAV_TAKEOFF, *([NAN] * 6 if px4 else [0, 0, 0, NAN, NAN, NAN, 2.0])))
        if t > 8.0:
            u = rng.random()
            if u < 0.004:
                self.stream = not self.stream
            elif u < 0.007:
                out.append(cmd(mav.MAV_CMD_DO_SET_MODE, 1, *((modes.PX4_MAIN["OFFBOARD"], 0) if px4 else (4,))))
            elif u < 0.0075:
                out.append(cmd(mav.MAV_CMD_NAV_LAND))
            elif u < 0.008:
                out.append(cmd(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH))
            elif u < 0.0085:
                out.append(cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
            elif u < 0.0087:
                out.append(cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196.0))  # forced, even in the air
            elif u < 0.0095:
                out.append(cmd(mav.MAV_CMD_NAV_TAKEOFF, *([NAN] * 6 if px4 else [0, 0, 0, NAN, NAN, NAN, 3.0])))
            elif u < 0.0100:
                out.append(cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                               float(rng.choice([20_000, 50_000, -1, 0]))))
            elif u < 0.02:
                self.v = tuple(rng.uniform(-1.5, 1.5, 3) * (1, 1, 0.3))
        if self.stream and t >= self.next_sp - 1e-9:
            self.next_sp = t + 0.1
            vn, ve, vd = self.v
            if rng.random() < 0.15:  # a position setpoint with yaw, now and then
                mask, xyz, vel, yaw = 0b0000_1001_1111_1000, rng.uniform(-5, 5, 3) * (1, 1, 0.2) - (0, 0, 2), (0, 0, 0), 0.5
            else:
                mask, xyz, vel, yaw = 0b0000_1101_1100_0111, (0, 0, 0), (vn, ve, vd), 0.0
            out.append(wire(GCS.set_position_target_local_ned_encode(int(t * 1000), sid, 1, mav.MAV_FRAME_LOCAL_NED,
                                                                     mask, *xyz, *vel, 0, 0, 0, yaw, 0)))
        return out


def same_replies(a, b):
    return [(m.get_type(), getattr(m, "result", None)) for m in a] == [(m.get_type(), getattr(m, "result", None)) for m in b]


@pytest.mark.parametrize("wind", [
    wind_from_dict({"kind": "vortex", "vortices": [{"center": [6, -4], "radius": 4, "A": [[0, -0.3], [0.3, 0]]}]}),
    UniformWind(("0.3", "0.5*sin(0.7*t)")),
], ids=["vortex", "time-varying"])
def test_array_fleet_equals_the_per_vehicle_step(wind):
    cs = configs()
    fleet = fleet_autopilots(cs, wind)
    state = fleet[0].state
    refs = [ScalarAutopilot(c, wind) for c in cs]
    pilots = [(Pilot(c, 100 + i), Pilot(c, 100 + i)) for i, c in enumerate(cs)]
    t, k = 0.0, 0
    while t < 60.0:
        k += 1
        t = round(t + (0.07 if k % 37 == 0 else 0.02), 9)  # now and then a late tick: sub-steps
        for ap, ref, (pa, pr) in zip(fleet, refs, pilots):
            for ma, mr in zip(pa.messages(t), pr.messages(t)):
                assert same_replies(ap.handle(ma, t), ref.handle(mr, t)), (ap.row, t)
        state.advance(t)
        due = dict(state.due(t))
        for i, (ap, ref) in enumerate(zip(fleet, refs)):
            got, want = ap.telemetry(due.get(i, []), t), ref.tick(t)
            assert [m.get_type() for m in got] == [m.get_type() for m in want], (i, t)
            va, vr = ap.vehicle, ref.vehicle
            assert np.allclose(va.position_m, vr.position_m, rtol=0, atol=TOL), (i, t, va, vr)
            assert np.allclose(va.air_velocity_m_s, vr.air_velocity_m_s, rtol=0, atol=TOL), (i, t)
            assert np.allclose(va.ground_velocity_m_s, vr.ground_velocity_m_s, rtol=0, atol=TOL), (i, t)
            assert (ap.mode, ap.armed, ap.failsafe_active) == (ref.mode, ref.armed, ref.failsafe_active), (i, t)
            assert np.allclose(ap.hold_m, ref.hold_m, rtol=0, atol=TOL) and ap.yaw_rad == ref.yaw_rad, (i, t)
    for ap, ref in zip(fleet, refs):
        assert ap.counters == ref.counters and ap.events == ref.events
    # the run went through every rule the array step implements (else it would prove little)
    text = " ".join(e for ap in fleet for _, e in ap.events)
    for seen in ("failsafe", "-> AUTO.LOITER", "AUTO.LAND", "disarmed", "-> OFFBOARD", "-> GUIDED"):
        assert seen in text, seen
    assert sum(ap.counters["setpoints"] for ap in fleet) > 500
    assert any(math.hypot(*ap.vehicle.ground_velocity_m_s[:2]) > 0.3 for ap in fleet)
