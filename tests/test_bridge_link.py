"""The bridge's per-vehicle link driving a simulated autopilot in-process (pack, parse, no sockets)."""

import pytest
from pymavlink.dialects.v20 import common as mav

from zenswarm.bridge.link import LinkError, VehicleLink
from zenswarm.core.wind import UniformWind
from zenswarm.simworld.autopilot import Autopilot, AutopilotConfig

PARSER = mav.MAVLink(None)


def exchange(link, ap, now, deliver_to_vehicle=True, deliver_to_bridge=True):
    for msg in link.poll(now):
        if deliver_to_vehicle:
            for m in PARSER.parse_buffer(msg.pack(link.mav)) or []:
                for reply in ap.handle(m, now):
                    if deliver_to_bridge:
                        link.on_message(PARSER.parse_buffer(reply.pack(ap.encoder.mav))[0], now)
    for msg in ap.tick(now):
        if deliver_to_bridge:
            link.on_message(PARSER.parse_buffer(msg.pack(ap.encoder.mav))[0], now)


def run(link, ap, t0, t1, dt=0.02, command=None, **kw):
    t = t0
    while t < t1 - 1e-9:
        t = round(t + dt, 6)
        if command is not None:
            link.set_velocity(command, t)
        exchange(link, ap, t, **kw)
    return t


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_bring_up_reaches_ready_and_forwards_velocity(flavour):
    ap = Autopilot(AutopilotConfig(index=2, flavour=flavour), UniformWind((0.2, 0.0)))
    link = VehicleLink(3, flavour)
    t = run(link, ap, 0.0, 15.0)
    assert link.ready, link.step
    assert ap.armed and ap.mode == ("OFFBOARD" if flavour == "px4" else "GUIDED")
    assert ap.intervals_s[mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(0.05)
    t = run(link, ap, t, t + 4.0, command=[0.5, 0.0])
    assert link.telemetry.velocity_m_s[:2] == pytest.approx([0.5, 0.0], abs=0.03)  # world frame, east
    assert link.telemetry.position_m == pytest.approx(ap.vehicle.position_m, abs=0.15)


def test_setpoints_stream_at_10_hz_and_stop_when_the_agent_goes_quiet():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    link = VehicleLink(1)
    t = run(link, ap, 0.0, 15.0)
    before = ap.counters["setpoints"]
    link.set_velocity([0.3, 0.0], t)  # one command, agent then silent
    t2 = run(link, ap, t, t + 0.5)
    assert ap.counters["setpoints"] - before in (5, 6)  # re-sent at 10 Hz while fresh
    run(link, ap, t2, t2 + 2.0)
    assert ap.mode == "AUTO.LOITER" and ap.failsafe_active  # stream stopped on purpose -> PX4 Hold
    run(link, ap, t2 + 2.0, t2 + 5.0, command=[0.0, 0.3])
    assert ap.mode == "OFFBOARD" and link.ready  # re-entered once the agent is back


def test_link_loss_after_3_s_and_recovery():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    link = VehicleLink(1)
    t = run(link, ap, 0.0, 15.0, command=[0.0, 0.0])
    assert link.alive
    t = run(link, ap, t, t + 2.5, command=[0.0, 0.0], deliver_to_bridge=False)
    assert link.alive  # 2.5 s without heartbeat: not yet
    t = run(link, ap, t, t + 1.6, command=[0.0, 0.0], deliver_to_bridge=False)
    assert not link.alive and link.counters["link_losses"] == 1
    run(link, ap, t, t + 3.0, command=[0.0, 0.0])
    assert link.alive and link.ready and ap.mode == "OFFBOARD"


def test_a_rebooted_vehicle_is_brought_up_again():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    link = VehicleLink(1)
    t = run(link, ap, 0.0, 15.0, command=[0.0, 0.0])
    t = run(link, ap, t, t + 3.5, deliver_to_bridge=False, deliver_to_vehicle=False)
    assert not link.alive
    fresh = Autopilot(AutopilotConfig(), UniformWind(), now=t)  # power-cycled: on the ground, disarmed
    run(link, fresh, t, t + 15.0, command=[0.0, 0.0])
    assert link.ready and fresh.armed and fresh.mode == "OFFBOARD" and fresh.vehicle.position_m[2] > 2.0


def test_refused_command_is_a_typed_error():
    ap = Autopilot(AutopilotConfig(flavour="px4"), UniformWind())
    link = VehicleLink(1, "ardupilot")  # asks for GUIDED (custom mode 4) from a PX4: DENIED
    run(link, ap, 0.0, 3.0)
    assert link.step == "failed" and isinstance(link.error, LinkError)
    assert link.error.result == mav.MAV_RESULT_DENIED and "MAV_CMD_DO_SET_MODE" in str(link.error)


def test_messages_from_other_systems_are_ignored():
    link = VehicleLink(2)
    other = mav.MAVLink(None, srcSystem=7, srcComponent=1)
    hb = PARSER.parse_buffer(other.heartbeat_encode(2, 12, 0, 0, 3, 3).pack(other))[0]
    link.on_message(hb, 0.0)
    assert not link.alive and link.counters["received"] == 0


def test_a_new_setpoint_goes_out_at_the_next_poll_and_a_repeated_one_waits_for_its_slot():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    link = VehicleLink(1)
    t = run(link, ap, 0.0, 15.0)
    assert link.ready

    def setpoints(now):
        return [m for m in link.poll(now) if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]

    while not setpoints(t):  # a stream slot just went out
        t = round(t + 0.001, 6)
    link.set_velocity([0.4, 0.0], t + 0.001)
    (sent,) = setpoints(t + 0.002)  # 2 ms later, not at the next 100 ms slot
    assert (sent.vx, sent.vy) == pytest.approx((0.0, 0.4))  # NED: east is world x
    link.set_velocity([0.4, 0.0], t + 0.003)  # the same again: the stream's 10 Hz carries it
    assert not setpoints(t + 0.004) and not setpoints(t + 0.1)
    assert setpoints(t + 0.102)


def test_polling_only_when_due_sends_what_polling_every_tick_sends():
    """The runner polls a link only at ``next_poll_at`` or after a message or setpoint (not after a
    LOCAL_POSITION_NED while ready); that must send the same frames at the same times as polling
    every 10 ms tick, through bring-up, the stream, a stale agent (failsafe, re-entry) and a lost link."""

    def fly(every_tick):
        ap = Autopilot(AutopilotConfig(), UniformWind((0.2, 0.1)))
        link = VehicleLink(1)
        sent, due = [], 0.0
        for k in range(1, 3600):                          # 36 s on the 10 ms tick
            t = round(k * 0.01, 6)
            if k % 10 == 3 and not (20.0 <= t < 22.0 or 26.0 <= t < 29.5):   # a 10 Hz agent, now and then stale
                link.set_velocity([0.3 * ((k // 20) % 3 - 1), 0.2], t)     # a new command every other round
                due = min(due, t)
            if every_tick or t >= due:
                replied = False
                for msg in link.poll(t):
                    data = msg.pack(link.mav)
                    link.mav.seq = (link.mav.seq + 1) % 256
                    sent.append((t, data))
                    for m in PARSER.parse_buffer(data) or []:
                        for reply in ap.handle(m, t):
                            link.on_message(PARSER.parse_buffer(reply.pack(ap.encoder.mav))[0], t)
                            replied = True
                due = t if replied else link.next_poll_at(t)   # a reply: due at the next tick
            if k % 2 == 0 and not 26.0 <= t < 29.5:           # the vehicle's 50 Hz tick; silent 3.5 s
                for msg in ap.tick(t):
                    link.on_message(PARSER.parse_buffer(msg.pack(ap.encoder.mav))[0], t)
                    if msg.get_type() != "LOCAL_POSITION_NED" or link.step != "ready":
                        due = min(due, t)
        return sent, link.counters, ap.counters

    every, due_only = fly(True), fly(False)
    assert every[1]["link_losses"] == 1 and every[2]["failsafes"] >= 1 and every[1]["setpoints_sent"] > 200
    assert due_only[1] == every[1] and due_only[2] == every[2]
    assert due_only[0] == every[0]
