"""One pure, batched round of a host's pursuers: what they heard in, setpoints and claims out.

For the K pursuers of a host, a round (``pursuit.round_hz``) applies the per-pursuer rules that
``agents/pursuer.py`` ran on one thread per pursuer (kept as ``tests/pursuit_reference.py``;
``tests/test_pursuit_step.py`` checks every output against it, pursuer by pursuer):

1. wind clock tau_k = max(t_k - t0, 0): t_k is pursuer k's vehicle clock (its last VehicleState,
   extrapolated since receipt), t0 the chase start the target's state carries;
2. every Zermelo time T_k to the target's current position and every heading in one vectorised
   call (``games.zermelo.pursuit_commands``, eq. 118-120);
3. the relay round of every pursuer on the claims heard, its own excluded: ``relay.decide`` and
   ``relay.claim_validity`` (the ZVD assignment, unchanged) on arrays (``agents/relay_batch.py``);
   a pursuer that just joined only listens for one claim timeout;
4. setpoints: active, its vehicle ready and the target moving: ground velocity u_ZN + w(tau_k),
   the autopilot subtracting the true wind again; otherwise hold. Altitude: a P term on z.

A pursuer whose vehicle has not been heard yet skips the round; one whose vehicle is not armed
sends no setpoint. With no target heard, or the target captured, every pursuer holds and claims
nothing.

    >>> from zenswarm.core.wind import UniformWind
    >>> law = PursuitLaw(UniformWind((0.0, 0.0)), 1.0, 2.5, single_pursuer=None)
    >>> heard = Heard(ids=np.array([0, 1]), seen=np.array([True, True]), t=np.array([1.0, 1.0]),
    ...               pos=np.array([[0.0, 0.0, 2.5], [5.0, 0.0, 2.5]]), ready=np.array([True, True]),
    ...               armed=np.array([True, True]), target=Target(np.array([1.0, 0.0]), True, False, 0.0))
    >>> r = pursuer_step(law, heard, {}, (PursuerMemory(), PursuerMemory()))
    >>> r.times.tolist(), r.active.tolist(), r.setpoints.tolist()   # both listen first: hold
    ([1.0, 4.0], [False, False], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    >>> later = Heard(**{**heard.__dict__, "t": np.array([1.5, 1.5])})
    >>> r2 = pursuer_step(law, later, {c.pursuer_id: c for c in r.claims}, r.memory)
    >>> r2.active.tolist(), r2.setpoints[0].tolist()               # 0 is nearer: it chases
    ([True, False], [1.0, 0.0, 0.0])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from zenswarm.agents.relay import Claim, ClaimRate, RelaySettings
from zenswarm.agents.relay_batch import Heard as HeardClaims
from zenswarm.agents.relay_batch import relay_round
from zenswarm.games.zermelo import pursuit_commands

ALT_GAIN = 1.0  # 1/s: vertical speed per metre off the takeoff altitude


@dataclass(frozen=True)
class PursuitLaw:
    """What every pursuer of a scenario shares: the wind, the law's constants, the relay's rules."""

    wind: object
    airspeed_m_s: float
    alt_m: float
    claim_timeout_s: float = 0.5
    single_pursuer: int | None = None
    settings: RelaySettings = RelaySettings()
    rate: ClaimRate = ClaimRate()
    round_s: float = 0.1

    @classmethod
    def of(cls, scenario) -> "PursuitLaw":
        from zenswarm.core.wind import wind_from_dict

        p = scenario.pursuit
        return cls(wind_from_dict(scenario.wind), p.airspeed_m_s, scenario.uav.takeoff_alt_m, p.claim_timeout_s,
                   p.single_pursuer, RelaySettings(p.claim_timeout_s, p.abs_margin_s, p.rel_margin),
                   ClaimRate(p.slow_claim_hz, p.contend_abs_s, p.contend_rel), 1.0 / p.round_hz)


@dataclass(frozen=True, eq=False)
class Target:
    """The target as the pursuers heard it (TargetState), its position extrapolated to now."""

    xy: np.ndarray
    moving: bool
    captured: bool
    chase_start_s: float | None


@dataclass(frozen=True, eq=False)
class Heard:
    """What a host's K pursuers heard this round (row k: pursuer ``ids[k]``)."""

    ids: np.ndarray     # (K,) pursuer ids
    seen: np.ndarray    # (K,) its vehicle's state heard at least once
    t: np.ndarray       # (K,) its vehicle's clock now, s
    pos: np.ndarray     # (K, 3) world position, m
    ready: np.ndarray   # (K,) the bridge brought it up (offboard)
    armed: np.ndarray   # (K,)
    target: Target | None


@dataclass(frozen=True)
class PursuerMemory:
    """One pursuer's state between rounds: the claim it published last, when it may claim."""

    own_claim: Claim | None = None
    listen_until: float | None = None


@dataclass(frozen=True, eq=False)
class PursuerRound:
    ran: np.ndarray        # (K,) the pursuer ran this round (its vehicle heard)
    setpoints: np.ndarray  # (K, 3) world ground velocity, m/s
    send: np.ndarray       # (K,) publish the setpoint (ran and armed)
    times: np.ndarray      # (K,) Zermelo time to the target, s (nan: no target to chase)
    active: np.ndarray     # (K,) holds the role after this round
    claims: tuple[Claim, ...]
    memory: tuple[PursuerMemory, ...]


def pursuer_step(law: PursuitLaw, heard: Heard, claims: Mapping[int, Claim],
                 memory: tuple[PursuerMemory, ...]) -> PursuerRound:
    """One round of all a host's pursuers (pure; see the module docstring)."""
    K = len(heard.ids)
    ran = np.asarray(heard.seen, dtype=bool)
    pos = np.asarray(heard.pos, dtype=float).reshape(K, 3)
    setpoints = np.zeros((K, 3))
    setpoints[:, 2] = ALT_GAIN * (law.alt_m - pos[:, 2])
    times = np.full(K, np.nan)
    active = np.zeros(K, dtype=bool)
    memory = list(memory)
    published: list[Claim] = []
    tgt = heard.target
    rows = np.nonzero(ran)[0]
    if tgt is not None and not tgt.captured and len(rows):
        t = np.asarray(heard.t, dtype=float)
        tau = np.zeros(K) if tgt.chase_start_s is None else np.maximum(t - tgt.chase_start_s, 0.0)
        if getattr(law.wind, "is_uniform", False):
            T, u = pursuit_commands(pos[rows, :2], tgt.xy, law.wind, tau[rows], law.airspeed_m_s)
        else:  # the live law is the uniform-wind one: w(x, t) has no time to reach, so nobody chases
            T, u = np.full(len(rows), math.inf), np.zeros((len(rows), 2))
        times[rows] = T
        now = t[rows]
        mems = [memory[k] for k in rows.tolist()]
        listen_until = np.array([m.listen_until if m.listen_until is not None else tk + law.claim_timeout_s
                                 for m, tk in zip(mems, now.tolist())])
        last = [m.own_claim for m in mems]
        ids = np.asarray(heard.ids, dtype=int)[rows]
        act, valid = relay_round(
            ids, T, [c.time_to_target_s if c else np.nan for c in last], [bool(c and c.active) for c in last],
            [c.stamp_s if c else np.nan for c in last],
            [c.valid_s if c and c.valid_s is not None else np.nan for c in last], now, HeardClaims.of(claims),
            law.settings, law.rate, law.round_s, may_claim=now >= listen_until,
            forced=None if law.single_pursuer is None else ids == law.single_pursuer)
        active[rows] = act
        for j, k in enumerate(rows.tolist()):
            own_claim = last[j]
            if not np.isnan(valid[j]):
                own_claim = Claim(int(ids[j]), float(T[j]), bool(act[j]), float(now[j]), float(valid[j]))
                published.append(own_claim)
            memory[k] = PursuerMemory(own_claim, float(listen_until[j]))
        chase = rows[active[rows] & np.asarray(heard.ready, dtype=bool)[rows]] if tgt.moving else rows[:0]
        if len(chase):
            # u + w(tau): the wind is uniform, one value per pursuer's clock
            at = np.searchsorted(rows, chase)
            setpoints[chase, :2] = u[at] + law.wind.at_many(tau[chase])
    return PursuerRound(ran, setpoints, ran & np.asarray(heard.armed, dtype=bool), times, active, tuple(published),
                        tuple(memory))
