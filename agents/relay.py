"""Distributed relay assignment: the pursuers agree, with no central node, on one active pursuer.

Report section 3.4 assigns the chase to the owner of the Zermelo-Voronoi cell holding the target,
i.e. the pursuer with the least Zermelo time T_i to the target (eq. 118). Here every pursuer
publishes, once per round, a ``Claim`` (its own T_i and whether it holds the active role) and each
runs ``decide`` on the claims it has heard. The rule is deterministic, so pursuers that hear the
same claims reach the same answer:

1. **Liveness.** A claim older than ``timeout_s`` is dropped: a dead pursuer leaves the assignment
   one timeout after its last claim.
2. **Order.** Pursuers compare by the key (T_i, id): the smaller time wins, a tie goes to the lower
   id (the tie rule).
3. **Incumbent.** Among the pursuers that claim the role (including oneself), the best *published*
   key is the incumbent; every pursuer that heard the same claims names the same one. A claimant
   that is not the incumbent yields, so two claimants settle in the round after they hear each
   other: never two active for longer than one round (plus message latency). The incumbent never
   yields pre-emptively, so the role is never empty while its holder lives.
4. **Hysteresis.** A challenger claims the role only if its fresh time is shorter than the
   incumbent's by more than ``margin(T) = abs_margin_s + rel_margin * T_incumbent``. The active
   role therefore does not flap when the target runs along a ZVD cell boundary.
5. **No incumbent** (start, or the holder died): the best published key takes the role.
6. **Rate** (``ClaimRate``, ``claim_validity``): holders, contenders near the best published time
   and pursuers whose role changed publish every round; the others at a slow rate, their claims
   carrying how long they stand. This cuts the all-to-all claim load without changing 1-5.

    >>> claims = {2: Claim(2, 4.0, False, 0.0), 3: Claim(3, 3.0, True, 0.0)}
    >>> decide(1, 2.95, None, claims, now=0.1).holder   # 3 is incumbent; 1 is not better by the margin
    3
    >>> decide(1, 2.0, None, claims, now=0.1).holder    # clearly better: 1 takes over
    1
    >>> decide(1, 2.0, None, claims, now=5.0).reason    # 2 and 3 went silent: 1 alone
    'no incumbent'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from zenswarm.core.errors import ZenswarmError


@dataclass(frozen=True)
class Claim:
    """What pursuer ``pursuer_id`` published: its Zermelo time and whether it holds the role."""

    pursuer_id: int
    time_to_target_s: float
    active: bool
    stamp_s: float  # sender's time of the claim (sim clock)
    valid_s: float | None = None  # how long it stands (a slow claimant's period + timeout); None: timeout_s


def stands(claim: Claim, now: float, timeout_s: float) -> bool:
    """A claim is live for its own ``valid_s`` (slow claimants) or the relay timeout."""
    return now - claim.stamp_s <= (claim.valid_s if claim.valid_s is not None else timeout_s)


@dataclass(frozen=True)
class RelaySettings:
    timeout_s: float = 0.5  # a claim older than this is a dead pursuer
    abs_margin_s: float = 0.05
    rel_margin: float = 0.02

    def __post_init__(self):
        if not (self.timeout_s > 0 and self.abs_margin_s >= 0 and self.rel_margin >= 0):
            raise ZenswarmError(f"pursuit.relay: timeout must be > 0 and margins >= 0, got {self}")

    def margin(self, incumbent_time: float) -> float:
        return self.abs_margin_s + self.rel_margin * incumbent_time


@dataclass(frozen=True)
class Decision:
    active: bool  # this pursuer holds the role after this round
    holder: int | None  # who this pursuer believes holds it
    live: tuple[int, ...]  # pursuers counted (own id included)
    reason: str


def _key(times: Mapping[int, float], j: int) -> tuple[float, int]:
    t = times[j]
    return (t if math.isfinite(t) else math.inf, j)


def decide(self_id: int, own_time_s: float, own_claim: Claim | None, claims: Mapping[int, Claim], now: float,
           settings: RelaySettings = RelaySettings()) -> Decision:
    """One round of the assignment for pursuer ``self_id`` (pure; see the module docstring).

    ``own_time_s`` is this pursuer's fresh Zermelo time; ``own_claim`` the claim it published last
    round (None at start). Who is incumbent is settled on *published* claims only, own included,
    so every pursuer that heard the same claims names the same incumbent; the fresh own time is
    used only to challenge.
    """
    live = {j: c for j, c in claims.items() if j != self_id and stands(c, now, settings.timeout_s)}
    times = {j: c.time_to_target_s for j, c in live.items()}
    times[self_id] = own_time_s
    published = dict(times)
    if own_claim is not None:
        published[self_id] = own_claim.time_to_target_s
    ids = tuple(sorted(times))
    holders = {j for j, c in live.items() if c.active}
    if own_claim is not None and own_claim.active:
        holders.add(self_id)
    if not holders:
        # nobody holds the role: the best published key takes it (the same answer everywhere)
        holder = min(published, key=lambda j: _key(published, j))
        reason = "no incumbent"
    else:
        incumbent = min(holders, key=lambda j: _key(published, j))
        best = min(times, key=lambda j: _key(times, j))
        if (best == self_id != incumbent
                and own_time_s < published[incumbent] - settings.margin(published[incumbent])):
            holder, reason = self_id, f"{self_id} beats incumbent {incumbent} by more than the margin"
        else:
            # the incumbent never yields pre-emptively: it yields when it hears a better claimant
            holder, reason = incumbent, "incumbent keeps the role"
    if not math.isfinite(times[holder]):
        return Decision(False, None, ids, "no pursuer can reach the target")
    return Decision(holder == self_id, holder, ids, reason)


@dataclass(frozen=True)
class ClaimRate:
    """When a pursuer publishes its claim (rule 6: message load). Every pursuer still computes its
    time and decides every round; only *publishing* slows down for pursuers far from contention.

    A claim is published this round if the pursuer holds the role, or its role changed, or it is a
    **contender**: its fresh time is within ``max(contend_abs_s, contend_rel * T_ref)`` of T_ref,
    the best published time it hears (own last claim included). Otherwise it publishes at
    ``slow_hz``, each claim standing for ``1 / slow_hz + timeout`` (carried in the claim, so
    receivers do not time it out between publications). ``slow_hz = 0`` turns the rule off (every
    round, the timeout as validity).

    Why the guarantees hold: holders, challengers (a fresh time beating the incumbent by the margin
    is within the band) and yielders publish every round, so rule 3 sees fresh holder keys as
    before. A non-holder's stale time matters in rule 4 (a challenger must beat every heard time),
    where a slow claim, at least the band worse than the best when published, can only delay a
    handover, and in rule 5 (no incumbent), where stale but identical claims give every receiver
    the same answer. A silently dead slow
    claimant drops out after its claim's validity (liveliness drops it at once).
    """

    slow_hz: float = 1.0
    contend_abs_s: float = 1.0
    contend_rel: float = 0.1

    def __post_init__(self):
        if not (self.slow_hz >= 0 and self.contend_abs_s >= 0 and self.contend_rel >= 0):
            raise ZenswarmError(f"pursuit.slow_claim_hz and the contention band must be >= 0, got {self}")


def claim_validity(active: bool, own_time_s: float, last: Claim | None, claims: Mapping[int, Claim], now: float,
                   settings: RelaySettings = RelaySettings(), rate: ClaimRate = ClaimRate(),
                   round_s: float = 0.1) -> float | None:
    """The ``valid_s`` of the claim to publish this round, or None to stay silent (pure; see
    ``ClaimRate``). Publishing every round gives ``settings.timeout_s``.

        >>> far = claim_validity(False, 9.0, Claim(4, 9.0, False, 0.0, 1.5), {1: Claim(1, 2.0, True, 0.0)}, now=0.3)
        >>> far is None     # 7 s behind the incumbent, published 0.3 s ago: silent until 1 s
        True
        >>> claim_validity(False, 2.5, Claim(4, 9.0, False, 0.0, 1.5), {1: Claim(1, 2.0, True, 0.0)}, now=0.3)
        0.5
    """
    fast = settings.timeout_s
    if rate.slow_hz <= 0 or last is None or active or last.active:
        return fast
    heard = [c.time_to_target_s for c in claims.values() if stands(c, now, settings.timeout_s)]
    ref = min([last.time_to_target_s, *heard])
    if not math.isfinite(ref) or own_time_s <= ref + max(rate.contend_abs_s, rate.contend_rel * ref):
        return fast
    period = 1.0 / rate.slow_hz
    slow = period + settings.timeout_s
    if last.valid_s is None or last.valid_s < slow:
        return slow  # going slow: announce the longer validity first
    return slow if now - last.stamp_s >= period - 0.5 * round_s else None


def simulate_rounds(times_by_round, settings: RelaySettings = RelaySettings(), round_s: float = 0.1,
                    dead: Mapping[int, float] | None = None, delay_rounds: int = 1, rate: ClaimRate | None = None,
                    published: list | None = None):
    """Run ``decide`` for every pursuer over rounds, each hearing the others' claims of
    ``delay_rounds`` rounds earlier (the round-trip of a real exchange). ``times_by_round[k][i]``
    is pursuer i's time at round k; ``dead[i]`` is when pursuer i stops. Returns the list, per
    round, of the set of pursuers that claimed the role. Used by tests and the offline baseline.
    With ``rate`` claims are published by ``claim_validity`` (others every round); ``published``,
    if given, receives the number of claims published per round.
    """
    dead = dict(dead or {})
    history: list[dict[int, Claim]] = []
    own: dict[int, Claim | None] = {i: None for i in range(len(times_by_round[0]))}
    out = []
    for k, times in enumerate(times_by_round):
        now = k * round_s
        heard = history[k - delay_rounds] if k >= delay_rounds else {}
        claims_now = {}
        active_now = set()
        for i, t in enumerate(times):
            if i in dead and now >= dead[i]:
                continue
            d = decide(i, t, own[i], heard, now, settings)
            if d.active:
                active_now.add(i)
            valid = (settings.timeout_s if rate is None else
                     claim_validity(d.active, t, own[i], {j: c for j, c in heard.items() if j != i}, now, settings,
                                    rate, round_s))
            if valid is not None:
                own[i] = claims_now[i] = Claim(i, t, d.active, now, None if rate is None else valid)
        if published is not None:
            published.append(len(claims_now))
        # a claim stays "heard" until it is replaced or no longer stands (a dead pursuer's last one too)
        merged = dict(history[-1]) if history else {}
        for i in list(merged):
            if i in claims_now or not stands(merged[i], now, settings.timeout_s):
                merged.pop(i, None)
        merged.update(claims_now)
        history.append(merged)
        out.append(active_now)
    return out
