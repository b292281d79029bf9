"""The evader/referee as a stepper of the one host loop (``agents/evader.EvaderStepper``), run as
the launcher runs it: ``zenswarm agent --role evader`` under its own identity on a secure hub.

A stand-in for the vehicles and the pursuers (the ``replay`` identity, which may put any key)
sends two ready vehicles' states on a sim clock and their claims: pursuer 0, active, flies at
1 m/s onto the target's start (where it stays: no world moves it here), pursuer 1 holds. The referee must start the chase once both are ready and have
claimed for one claim timeout, see the capture by pursuer 0, announce it, and
end by itself (no signal) with the referee's summary; its health beat says "evader" and names no
robot."""

import json
import re
import threading
import time

import pytest
from runtime_helpers import hub, stop, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.identity import pursuit_identities
from zenswarm.core.session import SessionOptions, free_port, open_session
from zenswarm.runtime.credentials import ensure_credentials

pytestmark = pytest.mark.processes
SW = "ref"
TARGET = (4.0, 4.0)      # scenarios/pursuit_wind.toml's evader.start
ARRIVES_S = 4.0          # pursuer 0 reaches it at this sim time
CLAIMS_FROM_S = 1.0      # the pursuers claim from this sim time on (start_s): settled one claim timeout later


def _scenario(tmp_path):
    text = open("scenarios/pursuit_wind.toml").read()
    text = re.sub(r"(?ms)^positions = \[.*?^\]\n", f"positions = [[{TARGET[0] + ARRIVES_S}, {TARGET[1]}], [-5.0, -5.0]]\n", text)
    text = re.sub(r"(?m)^start_s = .*$", "start_s = 1.0", text)
    path = tmp_path / "referee.toml"
    path.write_text(text)
    return path


def _feed(session, stop_feeding: threading.Event) -> None:
    """Both vehicles' states (ready) and, from ``CLAIMS_FROM_S``, both pursuers' claims at 20 Hz, on a clock from 0."""
    t0 = time.monotonic()
    while not stop_feeding.wait(0.05):
        t = time.monotonic() - t0
        for i, (x, y) in enumerate([(TARGET[0] + max(0.0, ARRIVES_S - t), TARGET[1]), (-5.0, -5.0)]):
            session.put(keys.uav_state(SW, i), wire.encode(wire.stamped(wire.VehicleState(
                id=i, t_s=t, x_m=x, y_m=y, z_m=2.5, vx_m_s=0.0, vy_m_s=0.0, vz_m_s=0.0, armed=True, mode=0,
                ready=True))))
            if t >= CLAIMS_FROM_S:
                session.put(keys.pursuit_claim(SW, i), wire.encode(wire.stamped(wire.PursuerClaim(
                    id=i, t_s=t, time_to_target_s=0.0 if i == 0 else 9.0, active=i == 0))))


def test_the_referee_host_ends_by_itself_after_the_capture_with_its_summary(tmp_path):
    folder = tmp_path / "creds"
    ensure_credentials(folder, pursuit_identities([[0], [1]]))
    opts = SessionOptions(swarm=SW, endpoint=f"tls/127.0.0.1:{free_port()}", credentials=folder / "hub")
    commands, events, beats = [], [], []
    stop_feeding = threading.Event()
    with hub(opts):
        sessions = {name: open_session(opts.with_(credentials=folder / name)) for name in ("replay", "fleet", "operator")}
        feeder = threading.Thread(target=_feed, args=(sessions["replay"], stop_feeding), daemon=True)
        evader = None
        try:
            fleet = sessions["fleet"]      # what the world hears of the evader
            fleet.declare_subscriber(keys.target_command(SW),
                                     lambda s: commands.append(wire.decode(s.payload, wire.TargetCommand)))
            fleet.declare_subscriber(keys.pursuit_event(SW),
                                     lambda s: events.append(wire.decode(s.payload, wire.PursuitEvent)))
            sessions["operator"].declare_subscriber(keys.health(SW, "evader"),
                                                    lambda s: beats.append(wire.decode(s.payload, wire.ProcessStats)))
            evader = zenswarm("agent", "--role", "evader", "--scenario", str(_scenario(tmp_path)), "--swarm", SW,
                              "--endpoint", opts.endpoint, "--credentials", str(folder / "evader"))
            feeder.start()
            out, err = evader.communicate(timeout=120)     # it must end by itself: nothing stops it
            assert evader.returncode == 0, err[-3000:]
            wait_until(lambda: beats, 5)
        finally:
            stop_feeding.set()
            if evader is not None and evader.poll() is None:
                stop(evader)
            for s in sessions.values():
                s.close()
    summary = json.loads(out.splitlines()[-1])
    assert summary["role"] == "evader" and summary["ticks"] > 0 and "agents" not in summary   # the host's, no robot's
    assert summary["end"] == "capture" and summary["captured"] and summary["captured_by"] == 0
    assert summary["active_sequence"] == [0] and summary["vehicles_ready_at_start"] == 2 and summary["pursuers"] == 2
    assert summary["chase_start_s"] >= CLAIMS_FROM_S + 0.5 and summary["start_delay_s"] >= 0.5   # one claim timeout
    assert summary["capture_point_m"] == list(TARGET) and summary["target_final_m"] == list(TARGET)
    # within the capture radius (0.25 m) of the target, no sooner: 0.25 s before pursuer 0 arrives
    assert summary["chase_start_s"] + summary["capture_time_s"] >= ARRIVES_S - 0.25
    assert summary["cpu_s"] > 0 and summary["dropped_messages"] == {}
    assert [e.kind for e in events] == ["start", "capture"] and events[1].pursuer == 0
    last = commands[-1]      # it went on commanding through the linger: the world hears "captured"
    assert last.captured and not last.moving and last.chase_start_s == pytest.approx(summary["chase_start_s"], abs=1e-3)
    assert {b.role for b in beats} == {"evader"} and all(b.ids == [] for b in beats)
