"""agents/pursuer_step.py (one batched round of a host's pursuers) against the per-pursuer round the
pursuer agents ran on their own threads (tests/pursuit_reference.py), pursuer by pursuer, over
multi-round chases with the claims fed back as a network would."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pursuit_reference import reference_round

from zenswarm.agents.pursuer_step import Heard, PursuerMemory, PursuitLaw, Target, pursuer_step
from zenswarm.agents.relay import ClaimRate, RelaySettings
from zenswarm.core.wind import AffineWind, UniformWind

WINDS = {"constant": UniformWind((0.2, -0.3)), "report": UniformWind(("-0.2 - 0.2*cos(t)", "0.3")),
         "crossing": UniformWind(("0.6*sin(0.7*t)", "-0.3 + 0.2*cos(1.9*t)"))}


def run_both(wind, seed, rounds=40, n=9, hosted=range(2, 8), single=None, slow_hz=1.0):
    """Both implementations side by side for the hosted pursuers; the others' claims come from the
    reference too; every claim is heard one round later (the old threads heard host-mates through
    Zenoh as well)."""
    rng = np.random.default_rng(seed)
    p = SimpleNamespace(airspeed_m_s=1.0, claim_timeout_s=0.5, single_pursuer=single)
    settings, rate, period = RelaySettings(0.5, 0.05, 0.02), ClaimRate(slow_hz, 1.0, 0.1), 0.1
    law = PursuitLaw(wind, 1.0, 2.5, 0.5, single, settings, rate, period)
    ids = np.array(list(hosted))
    pos = np.c_[rng.uniform(-8, 8, (n, 2)), rng.uniform(0, 3, n)]
    ref_mem = {i: (None, None) for i in range(n)}
    memory = tuple(PursuerMemory() for _ in ids)
    heard_claims = {}
    compared = 0
    for k in range(rounds):
        t_common = 2.0 + k * period
        clocks = t_common + rng.uniform(0, 0.02, n)
        seen = rng.uniform(size=n) > (0.3 if k < 3 else 0.05)
        armed, ready = rng.uniform(size=n) > 0.1, rng.uniform(size=n) > 0.2
        if k < 5:
            tgt = None
        else:
            tgt = SimpleNamespace(chase_start_s=None if k < 10 else 3.4, captured=k >= rounds - 3, moving=k >= 10)
        xt = np.array([2.0 + 0.3 * math.sin(0.2 * k), -1.0 + 0.05 * k])
        pos[:, :2] += rng.normal(0, 0.05, (n, 2))
        new_claims, expected = {}, {}
        for i in range(n):
            if not seen[i]:
                continue
            others = {j: c for j, c in heard_claims.items() if j != i}
            v, claim, own, listen, T, active = reference_round(
                i, clocks[i], pos[i], ready[i], armed[i], tgt, xt, others, *ref_mem[i], p, wind, 2.5, settings,
                rate, period)
            ref_mem[i] = (own, listen)
            expected[i] = (v, claim, T, active)
            if claim is not None:
                new_claims[i] = claim
        target = None if tgt is None else Target(xt, tgt.moving, tgt.captured, tgt.chase_start_s)
        heard = Heard(ids, seen[ids], clocks[ids], pos[ids], ready[ids], armed[ids], target)
        out = pursuer_step(law, heard, heard_claims, memory)
        memory = out.memory
        by_id = {c.pursuer_id: c for c in out.claims}
        for row, i in enumerate(ids):
            assert out.ran[row] == seen[i]
            if not seen[i]:
                assert i not in by_id
                continue
            v, claim, T, active = expected[i]
            assert out.send[row] == (v is not None)
            if v is not None:
                np.testing.assert_allclose(out.setpoints[row], v, atol=1e-9)
            assert out.active[row] == active
            if T is None:
                assert math.isnan(out.times[row])
            else:
                assert out.times[row] == pytest.approx(T, abs=1e-9) or (math.isinf(T) and math.isinf(out.times[row]))
            got = by_id.get(int(i))
            assert (got is None) == (claim is None)
            if claim is not None:
                assert (got.pursuer_id, got.active, got.stamp_s, got.valid_s) == (
                    claim.pursuer_id, claim.active, claim.stamp_s, claim.valid_s)
                assert got.time_to_target_s == pytest.approx(claim.time_to_target_s, abs=1e-9)
            assert memory[row].listen_until == ref_mem[int(i)][1]
            compared += 1
        heard_claims.update(new_claims)
    return compared


@pytest.mark.parametrize("wind", list(WINDS), ids=list(WINDS))
@pytest.mark.parametrize("seed", range(3))
def test_every_pursuer_matches_its_own_round(wind, seed):
    assert run_both(WINDS[wind], seed) > 150


def test_single_pursuer_and_every_round_claims():
    run_both(WINDS["report"], 7, single=4)
    run_both(WINDS["report"], 8, slow_hz=0.0)


def test_the_rounds_hand_the_role_over_and_keep_one_holder():
    """Not only equal to the reference: the hosted pursuers do settle on one holder."""
    wind = WINDS["constant"]
    law = PursuitLaw(wind, 1.0, 2.5)
    ids = np.arange(5)
    pos = np.c_[np.linspace(-8, 8, 5), np.zeros(5), np.full(5, 2.5)]
    memory, claims, holders = tuple(PursuerMemory() for _ in ids), {}, []
    for k in range(30):
        xt = np.array([-8.0 + 0.6 * k, 1.0])     # the target runs past every pursuer in turn
        heard = Heard(ids, np.ones(5, bool), np.full(5, 1.0 + 0.1 * k), pos, np.ones(5, bool), np.ones(5, bool),
                      Target(xt, True, False, 0.0))
        out = pursuer_step(law, heard, claims, memory)
        memory = out.memory
        claims.update({c.pursuer_id: c for c in out.claims})
        holders.append(tuple(np.nonzero(out.active)[0]))
    settled = [h for h in holders[8:] if len(h) == 1]
    assert len(settled) >= len(holders[8:]) - 4        # a hand-over takes a round or two
    assert settled[0][0] < settled[-1][0]              # the role moved along with the target


def test_non_uniform_wind_nobody_chases_as_before():
    wind = AffineWind(np.array([[0.0, -0.1], [0.1, 0.0]]), np.zeros(2))
    run_both(wind, 1, rounds=15)
