"""The pursuer agent (``zenswarm agent --role pursuer``): one UAV's Zermelo law and relay claim.

A thin shell (style pattern 4) around two pure functions: ``games.zermelo`` (the law, eq. 118-120)
and ``agents.relay.decide`` (the distributed assignment). Every round (``pursuit.round_hz``):

1. time t from the own vehicle's clock (VehicleState.t_s, extrapolated since receipt); the wind's
   clock is tau = max(t - t0, 0) with t0 the chase start the target's state carries, the same
   clock the simulated world uses (core/scenario_uav.py);
2. own Zermelo time T_i to the target's current position (stationary-target law, eq. 118);
3. relay round on the claims heard (a peer whose liveliness token goes is dropped at once, a
   silent one when its claim's validity ends); publish the own claim (every round when holding
   or near the best time, else at ``slow_claim_hz``: agents/relay.py rule 6). A pursuer that just joined only
   listens (claims inactive) for one claim timeout first, so a start does not begin with every
   pursuer claiming the role;
4. setpoint: active and the target moving (the referee started the chase): ground velocity =
   u_ZN (eq. 119-120) + w(t_w), the autopilot
   subtracting the true wind again; otherwise hold (zero ground velocity). Altitude is held at the
   takeoff altitude by a P term on z.
"""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np

from zenswarm.agents.relay import Claim, ClaimRate, RelaySettings, claim_validity, decide
from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.core.signals import wait_for_signal
from zenswarm.core.wind import wind_from_dict

log = logging.getLogger(__name__)
ALT_GAIN = 1.0


def pursuit_setpoint(own_xyz, target_xy, wind, tau: float, airspeed: float, alt_m: float, active: bool):
    """World-frame ground-velocity setpoint (3,) of one round at wind time ``tau`` (pure)."""
    from zenswarm.games.zermelo import pursuit_command

    v = np.zeros(3)
    v[2] = ALT_GAIN * (alt_m - own_xyz[2])
    if active:
        u = pursuit_command(np.asarray(own_xyz[:2]), np.asarray(target_xy), wind, tau, airspeed)
        v[:2] = u + wind.velocity(np.asarray(own_xyz[:2]), tau)
    return v


def zermelo_time(own_xy, target_xy, wind, tau: float, airspeed: float) -> float:
    from zenswarm.games.zermelo import time_to_reach

    try:
        return float(time_to_reach(np.asarray(own_xy), np.asarray(target_xy), wind, tau, airspeed))
    except ZenswarmError:
        return math.inf


def main(scenario, pursuer_id: int, session_opts: SessionOptions = SessionOptions(),
         stop: threading.Event | None = None, session=None) -> dict:
    """Run one pursuer until ``stop``; over ``session`` when a host shares its own (agents/thread_host.py)."""
    n = len(scenario.initial_positions())
    if not 0 <= pursuer_id < n:
        raise ZenswarmError(f"--id {pursuer_id}: the scenario has pursuers 0..{n - 1}")
    p = scenario.pursuit
    wind = wind_from_dict(scenario.wind)
    settings = RelaySettings(p.claim_timeout_s, p.abs_margin_s, p.rel_margin)
    rate = ClaimRate(p.slow_claim_hz, p.contend_abs_s, p.contend_rel)
    stop = stop if session is not None else wait_for_signal(stop)
    swarm = session_opts.swarm
    stats = wire.WireStats()
    lock = threading.Lock()
    own: dict = {}
    target: dict = {}
    claims: dict[int, Claim] = {}

    def on_state(sample):
        msg = wire.decode(sample.payload, wire.VehicleState, stats)
        if msg is not None and msg.id == pursuer_id:
            with lock:
                own["msg"], own["at"] = msg, time.monotonic()

    def on_target(sample):
        msg = wire.decode(sample.payload, wire.TargetState, stats)
        if msg is not None:
            with lock:
                target["msg"] = msg

    def on_claim(sample):
        msg = wire.decode(sample.payload, wire.PursuerClaim, stats)
        if msg is not None and msg.id != pursuer_id:
            t = math.inf if msg.time_to_target_s is None else msg.time_to_target_s
            with lock:
                claims[msg.id] = Claim(msg.id, t, msg.active, msg.t_s, msg.valid_s)

    def on_alive(sample):
        import zenoh

        who = keys.alive_of(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.DELETE and who is not None and who[1].isdigit():
            with lock:
                claims.pop(int(who[1]), None)

    rounds = claims_sent = 0
    own_session = session is None
    session = open_session(session_opts, "client") if own_session else session
    token, subs = None, []
    try:
        token = session.liveliness().declare_token(keys.alive(swarm, "pursuer", pursuer_id))
        subs += [session.declare_subscriber(keys.uav_state(swarm, pursuer_id), on_state),
                session.declare_subscriber(keys.target_state(swarm), on_target),
                session.declare_subscriber(keys.pursuit_claim(swarm), on_claim),
                session.liveliness().declare_subscriber(keys.alive(swarm, "pursuer"), on_alive)]
        setpoint_pub = session.declare_publisher(keys.uav_setpoint(swarm, pursuer_id))
        claim_pub = session.declare_publisher(keys.pursuit_claim(swarm, pursuer_id))
        own_claim: Claim | None = None
        listen_until = None  # listen one claim timeout before claiming: no start-up storm of claims
        period = 1.0 / p.round_hz
        next_round = time.monotonic()
        while not stop.is_set():
            stop.wait(max(0.0, next_round - time.monotonic()))
            next_round += period
            with lock:
                state, at = own.get("msg"), own.get("at")
                tgt = target.get("msg")
                heard = dict(claims)
            if state is None:
                continue
            rounds += 1
            t = state.t_s + (time.monotonic() - at)
            t0 = tgt.chase_start_s if tgt is not None else None
            tau = 0.0 if t0 is None else max(t - t0, 0.0)
            pos = np.array([state.x_m, state.y_m, state.z_m])
            active = False
            if tgt is not None and not tgt.captured:
                xt = np.array([tgt.x_m + tgt.vx_m_s * max(0.0, time.time() - tgt.stamp),
                               tgt.y_m + tgt.vy_m_s * max(0.0, time.time() - tgt.stamp)])
                T = zermelo_time(pos[:2], xt, wind, tau, p.airspeed_m_s)
                if listen_until is None:
                    listen_until = t + p.claim_timeout_s
                if p.single_pursuer is not None:
                    active = pursuer_id == p.single_pursuer
                elif t >= listen_until:
                    active = decide(pursuer_id, T, own_claim, heard, t, settings).active
                valid = claim_validity(active, T, own_claim, heard, t, settings, rate, period)
                if valid is not None:  # rule 6: far from contention, claims go out at slow_claim_hz
                    own_claim = Claim(pursuer_id, T, active, t, valid)
                    claim_pub.put(wire.encode(wire.PursuerClaim(
                        id=pursuer_id, t_s=t, time_to_target_s=T if math.isfinite(T) else None,
                        active=active, valid_s=valid, stamp=time.time())))
                    claims_sent += 1
                v = pursuit_setpoint(pos, xt, wind, tau, p.airspeed_m_s, scenario.uav.takeoff_alt_m,
                                     active and state.ready and tgt.moving)
            else:
                v = pursuit_setpoint(pos, pos[:2], wind, tau, p.airspeed_m_s, scenario.uav.takeoff_alt_m, False)
            if state.armed:  # also while the bridge re-enters offboard after a failsafe
                setpoint_pub.put(wire.encode(wire.VehicleSetpoint(
                    id=pursuer_id, vx_m_s=float(v[0]), vy_m_s=float(v[1]), vz_m_s=float(v[2]), stamp=time.time())))
    finally:
        for sub in subs:
            sub.undeclare()
        if token is not None:
            token.undeclare()
        if own_session:
            session.close()
    return {"id": pursuer_id, "rounds": rounds, "claims_sent": claims_sent, "dropped": dict(stats.by_reason)}
