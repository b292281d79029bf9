"""agents/relay_batch.relay_round against relay.decide and relay.claim_validity, pursuer by
pursuer, on random claim sets built to hit every rule: ties of time and id, unreachable (inf)
times, stale and slow claims, several claimants, the pursuer's own claim among those heard."""

import math

import numpy as np
import pytest

from zenswarm.agents.relay import Claim, ClaimRate, RelaySettings, claim_validity, decide
from zenswarm.agents.relay_batch import Heard, relay_round


def random_case(rng, m=12, k=8):
    times = rng.choice([0.5, 1.0, 1.02, 2.0, 2.5, 3.0, math.inf], size=m) + rng.choice([0.0, 0.0, 0.01], size=m)
    claims = {j: Claim(j, float(times[j]), bool(rng.uniform() < 0.25), float(rng.uniform(0.0, 1.0)),
                       rng.choice([None, 1.5, 0.2])) for j in range(m) if rng.uniform() < 0.8}
    ids = rng.choice(m + 3, size=k, replace=False)      # some hosted pursuers are heard, some not
    own = rng.choice([0.5, 1.0, 2.0, 2.96, 9.0, math.inf], size=k)
    last = [None if rng.uniform() < 0.25 else
            Claim(int(i), float(rng.choice([0.5, 1.0, 2.0, 9.0, math.inf])), bool(rng.uniform() < 0.4),
                  float(rng.uniform(0.0, 1.0)), rng.choice([None, 0.5, 1.5])) for i in ids]
    now = 1.0 + rng.uniform(0, 0.3, size=k)
    return claims, ids, own, last, now


@pytest.mark.parametrize("slow_hz", [1.0, 0.0])
def test_every_row_is_the_scalar_rule(slow_hz):
    settings, rate = RelaySettings(0.5, 0.05, 0.02), ClaimRate(slow_hz, 1.0, 0.1)
    rng = np.random.default_rng(3)
    holders = silent = 0
    for _ in range(400):
        claims, ids, own, last, now = random_case(rng)
        active, valid = relay_round(
            ids, own, [c.time_to_target_s if c else np.nan for c in last], [bool(c and c.active) for c in last],
            [c.stamp_s if c else np.nan for c in last],
            [c.valid_s if c and c.valid_s is not None else np.nan for c in last], now, Heard.of(claims),
            settings, rate, 0.1)
        for k, i in enumerate(ids.tolist()):
            expect = decide(i, float(own[k]), last[k], claims, float(now[k]), settings).active
            assert active[k] == expect
            others = {j: c for j, c in claims.items() if j != i}
            v = claim_validity(expect, float(own[k]), last[k], others, float(now[k]), settings, rate, 0.1)
            assert (math.isnan(valid[k]) and v is None) or valid[k] == v
            holders += expect
            silent += v is None
    assert holders > 100 and (silent > 100 or slow_hz == 0)   # the cases reach every branch


def test_forced_and_listening_rows():
    claims = {1: Claim(1, 3.0, True, 0.0)}
    ids, own = np.array([0, 2]), np.array([1.0, 1.0])
    none = [np.nan, np.nan]
    active, _ = relay_round(ids, own, none, [False, False], none, none, np.array([0.1, 0.1]), Heard.of(claims))
    assert active.tolist() == [True, True]     # each beats 1 by the margin, neither heard the other yet
    active, _ = relay_round(ids, own, none, [False, False], none, none, np.array([0.1, 0.1]), Heard.of(claims),
                            may_claim=np.array([False, True]))
    assert active.tolist() == [False, True]    # 0 still listens: it holds nothing
    active, _ = relay_round(ids, own, none, [False, False], none, none, np.array([0.1, 0.1]), Heard.of(claims),
                            forced=ids == 2)
    assert active.tolist() == [False, True]
