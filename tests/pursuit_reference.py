"""The per-pursuer round as ``agents/pursuer.py`` ran it on its own thread (before the batched
step): the reference ``agents/pursuer_step.py`` is tested against, pursuer by pursuer.

One call is one round of one pursuer, its body the old loop's, the scalar laws
(``games.zermelo.time_to_reach`` / ``pursuit_command``, ``relay.decide`` / ``claim_validity``)
called as they were; the clock and the target's extrapolation are passed in.
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.agents.relay import Claim, claim_validity, decide
from zenswarm.core.errors import ZenswarmError
from zenswarm.games.zermelo import pursuit_command, time_to_reach

ALT_GAIN = 1.0


def pursuit_setpoint(own_xyz, target_xy, wind, tau, airspeed, alt_m, active):
    v = np.zeros(3)
    v[2] = ALT_GAIN * (alt_m - own_xyz[2])
    if active:
        u = pursuit_command(np.asarray(own_xyz[:2]), np.asarray(target_xy), wind, tau, airspeed)
        v[:2] = u + wind.velocity(np.asarray(own_xyz[:2]), tau)
    return v


def zermelo_time(own_xy, target_xy, wind, tau, airspeed):
    try:
        return float(time_to_reach(np.asarray(own_xy), np.asarray(target_xy), wind, tau, airspeed))
    except ZenswarmError:
        return math.inf


def reference_round(pursuer_id, t, pos, ready, armed, tgt, xt, heard, own_claim, listen_until, p, wind, alt_m,
                    settings, rate, period):
    """One round: (setpoint or None, claim published or None, own_claim, listen_until, T, active).

    ``tgt`` is the TargetState heard (or None), ``xt`` its position extrapolated to now, ``heard``
    the claims of the *other* pursuers, ``p`` the scenario's [pursuit] table."""
    t0 = tgt.chase_start_s if tgt is not None else None
    tau = 0.0 if t0 is None else max(t - t0, 0.0)
    pos = np.asarray(pos, dtype=float)
    active, T, published = False, None, None
    if tgt is not None and not tgt.captured:
        T = zermelo_time(pos[:2], xt, wind, tau, p.airspeed_m_s)
        if listen_until is None:
            listen_until = t + p.claim_timeout_s
        if p.single_pursuer is not None:
            active = pursuer_id == p.single_pursuer
        elif t >= listen_until:
            active = decide(pursuer_id, T, own_claim, heard, t, settings).active
        valid = claim_validity(active, T, own_claim, heard, t, settings, rate, period)
        if valid is not None:
            own_claim = published = Claim(pursuer_id, T, active, t, valid)
        v = pursuit_setpoint(pos, xt, wind, tau, p.airspeed_m_s, alt_m, active and ready and tgt.moving)
    else:
        v = pursuit_setpoint(pos, pos[:2], wind, tau, p.airspeed_m_s, alt_m, False)
    return (v if armed else None), published, own_claim, listen_until, T, active
