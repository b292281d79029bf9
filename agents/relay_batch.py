"""The relay's rules (agents/relay.py: ``decide``, ``claim_validity``) for K pursuers of one host
at once, on arrays: the same answers pursuer by pursuer (tests/test_pursuit_relay_batch.py checks
them against the scalar rules on random claim sets), in O(K M) numpy work instead of K Python
passes over the M claims heard (at 100 pursuers hearing 200 claims: most of a round's cost).

Each row k is pursuer ``ids[k]`` with its fresh time ``T[k]``, the claim it published last
(``last_*``; ``last_t`` nan: none yet) and its clock ``now[k]``; the claims heard are columns. A
pursuer's own claim among those heard is ignored, as ``decide`` ignores it and as its own
subscription never delivered it to the per-pursuer loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from zenswarm.agents.relay import Claim, ClaimRate, RelaySettings


@dataclass(frozen=True, eq=False)
class Heard:
    """Claims heard, as columns."""

    ids: np.ndarray      # (M,)
    T: np.ndarray        # (M,) inf: unreachable
    active: np.ndarray   # (M,)
    stamp: np.ndarray    # (M,)
    valid: np.ndarray    # (M,) how long each stands (nan: the relay timeout)

    @classmethod
    def of(cls, claims: Mapping[int, Claim]) -> "Heard":
        cs = list(claims.values())
        return cls(np.array([c.pursuer_id for c in cs], dtype=np.int64),
                   np.array([c.time_to_target_s for c in cs], dtype=float),
                   np.array([c.active for c in cs], dtype=bool),
                   np.array([c.stamp_s for c in cs], dtype=float),
                   np.array([np.nan if c.valid_s is None else c.valid_s for c in cs], dtype=float))


def _first(t: np.ndarray, ids: np.ndarray, member: np.ndarray) -> np.ndarray:
    """Per row, the column of the least key (t, id) among ``member`` (relay._key: non-finite -> inf)."""
    t = np.where(member, np.where(np.isfinite(t), t, np.inf), np.inf)
    tie = member & (t == t.min(axis=1, keepdims=True))
    return np.where(tie, ids, np.iinfo(np.int64).max).argmin(axis=1)


def relay_round(ids, T, last_T, last_active, last_t, last_valid, now, heard: Heard,
                settings: RelaySettings = RelaySettings(), rate: ClaimRate = ClaimRate(), round_s: float = 0.1,
                may_claim=True, forced=None) -> tuple[np.ndarray, np.ndarray]:
    """(active (K,), valid_s (K,), nan: stay silent) of every row: active is ``decide(...).active``
    where ``may_claim`` (a pursuer still listening holds nothing), or ``forced`` when given (the
    single-pursuer baseline); valid_s is ``claim_validity(active, ...)``."""
    ids, T, now = np.asarray(ids, dtype=np.int64), np.asarray(T, dtype=float), np.asarray(now, dtype=float)
    K = len(ids)
    has_last = ~np.isnan(np.asarray(last_t, dtype=float))
    last_T = np.where(has_last, last_T, np.inf)
    last_active = has_last & np.asarray(last_active, dtype=bool)
    # columns 0..M-1: the claims heard; column M: the pursuer itself
    validity = np.where(np.isnan(heard.valid), settings.timeout_s, heard.valid)
    live = (heard.ids[None, :] != ids[:, None]) & (now[:, None] - heard.stamp[None, :] <= validity[None, :])
    col_ids = np.concatenate([np.broadcast_to(heard.ids, (K, len(heard.ids))), ids[:, None]], axis=1)
    member = np.concatenate([live, np.ones((K, 1), dtype=bool)], axis=1)
    fresh = np.concatenate([np.broadcast_to(heard.T, live.shape), T[:, None]], axis=1)
    published = fresh.copy()
    published[:, -1] = np.where(has_last, last_T, T)
    holders = np.concatenate([live & heard.active[None, :], last_active[:, None]], axis=1)
    rows = np.arange(K)
    anyone = holders.any(axis=1)
    nobody = _first(published, col_ids, member)              # rule 5: the best published key
    incumbent = _first(published, col_ids, holders)          # rule 3
    best = _first(fresh, col_ids, member)
    inc_time = published[rows, incumbent]
    with np.errstate(invalid="ignore"):
        beats = (best == len(heard.ids)) & (incumbent != len(heard.ids)) & (
            T < inc_time - (settings.abs_margin_s + settings.rel_margin * inc_time))   # rule 4
    holder = np.where(anyone, np.where(beats, best, incumbent), nobody)
    active = (holder == len(heard.ids)) & np.isfinite(fresh[rows, holder]) & may_claim
    if forced is not None:
        active = np.asarray(forced, dtype=bool)
    # rule 6: when to publish
    heard_best = np.where(live, heard.T[None, :], np.inf).min(axis=1, initial=np.inf)
    ref = np.minimum(last_T, heard_best)
    with np.errstate(invalid="ignore"):
        contender = ~np.isfinite(ref) | (T <= ref + np.maximum(rate.contend_abs_s, rate.contend_rel * ref))
    fast = (rate.slow_hz <= 0) | ~has_last | active | last_active | contender
    period = 1.0 / rate.slow_hz if rate.slow_hz > 0 else np.inf
    slow = period + settings.timeout_s
    last_valid = np.asarray(last_valid, dtype=float)
    announce = np.isnan(last_valid) | (last_valid < slow)
    due = now - np.asarray(last_t, dtype=float) >= period - 0.5 * round_s
    valid = np.where(fast, settings.timeout_s, np.where(announce | due, slow, np.nan))
    return active, valid
