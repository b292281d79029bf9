"""Offline relay pursuit (report section 3.4) with the same law and assignment as the live agents,
but ideal kinematics (no actuator lag, no network): the reference the live run is compared with.

Pursuer i moves as X_P' = u_ZN + w(t) (eq. 115, 119-120) while active and stays put otherwise;
the active pursuer is the argmin of the Zermelo time (eq. 118), i.e. the owner of the ZVD cell
holding the target, switched with the same hysteresis as agents/relay.py (``margin`` 0 gives the
report's exact rule). Capture: the target within ``capture_radius`` of the active pursuer.
"""

from __future__ import annotations

import numpy as np

from zenswarm.agents.relay import RelaySettings


def relay_pursuit(pursuers, target0, target_velocity, wind, airspeed: float = 1.0, capture_radius: float = 0.25,
                  dt: float = 0.01, t_max: float = 30.0, single: int | None = None,
                  settings: RelaySettings = RelaySettings(), trace: bool = False) -> dict:
    from zenswarm.games.zermelo import pursuit_command, time_to_reach

    P = np.array(pursuers, dtype=float)
    X = np.array(target0, dtype=float)
    vt = np.asarray(target_velocity, dtype=float)
    t, active, sequence, switches = 0.0, None, [], []
    path_p, path_x = [], []
    while t <= t_max:
        if trace:
            path_p.append(P.copy())
            path_x.append(X.copy())
        if single is None:
            times = np.array([time_to_reach(p, X, wind, t, airspeed) for p in P])
            best = int(np.argmin(times))
            if active is None or (best != active and times[best] < times[active] - settings.margin(times[active])):
                if active is not None:
                    switches.append(round(t, 3))
                active = best
                sequence.append(active)
        elif active is None:
            active = single
            sequence.append(active)
        if float(np.hypot(*(P[active] - X))) <= capture_radius:
            out = {"captured": True, "capture_time_s": round(t, 3), "captured_by": active,
                   "active_sequence": sequence, "switch_times_s": switches}
            if trace:
                out |= {"pursuers_path": np.array(path_p), "target_path": np.array(path_x)}
            return out
        u = pursuit_command(P[active], X, wind, t, airspeed)
        P[active] = P[active] + (u + wind.velocity(P[active], t)) * dt
        X = X + vt * dt
        t += dt
    return {"captured": False, "capture_time_s": None, "captured_by": None, "active_sequence": sequence,
            "switch_times_s": switches}


def offline_for_scenario(scenario, single: int | None = None) -> dict:
    """The offline reference for a scenario (same positions, wind, target, capture radius)."""
    from zenswarm.core.wind import wind_from_dict

    p, e = scenario.pursuit, scenario.evader
    settings = RelaySettings(p.claim_timeout_s, p.abs_margin_s, p.rel_margin)
    wind = wind_from_dict(scenario.wind)
    return relay_pursuit(scenario.initial_positions(), e.start, e.velocity, wind,
                         p.airspeed_m_s, p.capture_radius_m, single=single, t_max=p.max_duration_s,
                         settings=settings)




def library_reference(scenario, single: int | None = None) -> dict:
    """The pursuit library's own relay simulation (``games.relay.simulate_relay``, exact ZVD
    assignment without hysteresis, idle pursuers holding their ground position)."""
    import math

    from zenswarm.core.wind import wind_from_dict
    from zenswarm.games.relay import RelaySettings as LibrarySettings
    from zenswarm.games.relay import simulate_relay

    p, e = scenario.pursuit, scenario.evader
    r = simulate_relay(scenario.initial_positions(), e.start, e.velocity, wind_from_dict(scenario.wind),
                       p.airspeed_m_s, LibrarySettings(capture_radius=p.capture_radius_m, idle="hold",
                                                       t_max=p.max_duration_s), single=single)
    captured = math.isfinite(r.capture_time)
    return {"captured": captured, "capture_time_s": round(r.capture_time, 3) if captured else None,
            "captured_by": r.capturer, "active_sequence": [int(a) for a in r.active_sequence],
            "switch_times_s": [round(float(t), 3) for t in r.switch_times]}
