"""The distributed relay assignment, pure: rounds of decide() with delayed, lossy claim exchange."""

import math

import numpy as np
import pytest

from zenswarm.agents.relay import Claim, RelaySettings, decide, simulate_rounds


def zermelo_time(pursuer, target, target_velocity, wind_velocity, airspeed=1.0):
    """Brute-force oracle for constant wind: first t with |X_T + v_T t - X_P - w t| = u t, by bisection."""
    d0, r = np.asarray(target) - pursuer, np.asarray(target_velocity) - wind_velocity

    def f(t):
        return airspeed * t - np.linalg.norm(d0 + r * t)

    hi = 1.0
    while f(hi) < 0:
        hi *= 2
        if hi > 1e6:
            return math.inf
    lo = 0.0
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return hi


def switches(active_sets):
    holders = [min(s) if len(s) == 1 else None for s in active_sets]
    seq = [h for h in holders if h is not None]
    return sum(1 for a, b in zip(seq, seq[1:]) if a != b)


def max_run(active_sets, predicate):
    run = best = 0
    for s in active_sets:
        run = run + 1 if predicate(s) else 0
        best = max(best, run)
    return best


def test_static_times_pick_the_fastest_and_keep_it():
    rounds = simulate_rounds([[3.0, 1.0, 2.0]] * 50)
    assert all(s == {1} for s in rounds[2:])


def test_exact_tie_goes_to_the_lower_id():
    rounds = simulate_rounds([[2.0, 1.5, 1.5, 1.5]] * 20)
    assert all(s == {1} for s in rounds[2:])


def test_crossing_times_switch_once_after_the_margin():
    s = RelaySettings(abs_margin_s=0.05, rel_margin=0.0)
    times = [[2.0 + 0.01 * k, 3.0 - 0.01 * k] for k in range(100)]  # cross at k = 50
    rounds = simulate_rounds(times, s)
    assert switches(rounds) == 1
    first_1 = next(k for k, r in enumerate(rounds) if k > 1 and 1 in r)
    # pursuer 1 needs T_1 < T_0 - 0.05 : 3 - 0.01k < 2 + 0.01k - 0.05  ->  k > 52.5
    assert first_1 in (53, 54)
    assert max_run(rounds, lambda r: len(r) > 1) <= 1 and max_run(rounds, lambda r: len(r) == 0) <= 1


def test_no_flapping_on_a_noisy_boundary():
    rng = np.random.default_rng(1)
    times = [[2.0 + rng.normal(0, 0.01), 2.0 + rng.normal(0, 0.01)] for _ in range(300)]
    assert switches(simulate_rounds(times)[2:]) == 0


def test_without_hysteresis_the_same_boundary_flaps():  # the test above can fail
    rng = np.random.default_rng(1)
    times = [[2.0 + rng.normal(0, 0.01), 2.0 + rng.normal(0, 0.01)] for _ in range(300)]
    assert switches(simulate_rounds(times, RelaySettings(abs_margin_s=0.0, rel_margin=0.0))) > 20


def test_a_dead_holder_is_replaced_within_the_timeout():
    s = RelaySettings(timeout_s=0.5)
    rounds = simulate_rounds([[1.0, 2.0, 3.0]] * 60, s, round_s=0.1, dead={0: 2.0})
    assert rounds[19] == {0}
    takeover = next(k for k, r in enumerate(rounds) if r == {1})
    assert 20 <= takeover <= 20 + 5 + 2  # one timeout (5 rounds) plus the exchange delay
    assert all(r == {1} for r in rounds[takeover:])


@pytest.mark.parametrize("seed", range(5))
def test_random_walks_never_two_active_for_more_than_one_round(seed):
    rng = np.random.default_rng(seed)
    n, k = 6, 400
    walk = 3.0 + np.cumsum(rng.normal(0, 0.05, size=(k, n)), axis=0)
    rounds = simulate_rounds(np.abs(walk).tolist())
    assert max_run(rounds[1:], lambda r: len(r) > 1) <= 1
    assert max_run(rounds[1:], lambda r: len(r) == 0) <= 1


def test_holder_is_always_within_the_margin_of_the_zvd_owner():
    """Section-3.4 geometry, constant wind: the holder is the ZVD owner (argmin of the Zermelo time)
    or within the hysteresis margin of it."""
    rng = np.random.default_rng(7)
    pursuers = rng.uniform(-6, 6, size=(12, 2))
    wind, vt = np.array([-0.4, 0.3]), np.array([-0.4, -0.5])
    settings = RelaySettings()
    times = []
    for k in range(80):
        target = np.array([3.0, 4.0]) + vt * 0.1 * k
        times.append([zermelo_time(p, target, vt, wind) for p in pursuers])
    rounds = simulate_rounds(times, settings)
    for k, r in enumerate(rounds[2:], start=2):
        assert len(r) <= 2
        (h,) = r if len(r) == 1 else (min(r, key=lambda j: times[k][j]),)
        best = min(times[k])
        assert times[k][h] <= best + settings.margin(times[k][h]) + 0.25  # + one round of target motion


def test_decide_ignores_stale_and_unreachable_claims():
    claims = {2: Claim(2, 0.5, True, 0.0)}
    assert decide(1, 3.0, None, claims, now=0.2).holder == 2
    assert decide(1, 3.0, None, claims, now=0.6).holder == 1  # stale beyond 0.5 s
    assert decide(1, math.inf, None, {}, now=0.0).active is False


def test_two_claimants_settle_on_the_better_key():
    a = decide(1, 1.85, Claim(1, 2.0, True, 0.0), {2: Claim(2, 1.9, True, 0.0)}, now=0.05)
    b = decide(2, 1.95, Claim(2, 1.9, True, 0.0), {1: Claim(1, 2.0, True, 0.0)}, now=0.05)
    assert (a.active, b.active) == (False, True)


# ---- rule 6: slow claims far from contention ---------------------------------------------------
from zenswarm.agents.relay import ClaimRate, claim_validity  # noqa: E402

NARROW = ClaimRate(slow_hz=1.0, contend_abs_s=0.2, contend_rel=0.0)


@pytest.mark.parametrize("seed", range(5))
def test_slow_claims_keep_the_invariants_on_random_walks(seed):
    rng = np.random.default_rng(seed)
    n, k = 6, 400
    walk = np.abs(3.0 + np.cumsum(rng.normal(0, 0.05, size=(k, n)), axis=0)).tolist()
    counts = []
    rounds = simulate_rounds(walk, rate=NARROW, published=counts)
    assert max_run(rounds[1:], lambda r: len(r) > 1) <= 1
    assert max_run(rounds[1:], lambda r: len(r) == 0) <= 1
    assert switches(rounds) == switches(simulate_rounds(walk))  # the same handovers as every-round claims
    assert np.mean(counts[10:]) < 0.8 * n  # and fewer messages


def test_slow_claims_cut_the_load_and_keep_the_handovers_in_the_report_geometry():
    rng = np.random.default_rng(7)
    pursuers = rng.uniform(-6, 6, size=(12, 2))
    wind, vt = np.array([-0.4, 0.3]), np.array([-0.4, -0.5])
    times = [[zermelo_time(p, np.array([3.0, 4.0]) + vt * 0.1 * k, vt, wind) for p in pursuers] for k in range(80)]
    counts = []
    slow = simulate_rounds(times, rate=ClaimRate(), published=counts)
    assert slow[2:] == simulate_rounds(times)[2:]
    assert switches(slow) >= 1  # the geometry does hand over
    assert np.mean(counts[10:]) < 0.5 * 12


def test_a_slow_claimant_is_not_timed_out_between_its_claims():
    """Pursuer 2 publishes once a second; its claim carries 1.5 s of validity, so the others keep
    counting it (with validity = the 0.5 s timeout it would drop out and back every second)."""
    def holder(now):
        return Claim(0, 1.0, True, now - 0.05)

    slow = claim_validity(False, 9.0, Claim(2, 9.0, False, 0.0, 0.5), {0: holder(0.1)}, now=0.1)
    assert slow == pytest.approx(1.5)  # going slow: first a claim that announces the longer validity
    claim = Claim(2, 9.0, False, 0.1, slow)
    assert claim_validity(False, 9.0, claim, {0: holder(0.6)}, now=0.6) is None
    assert claim_validity(False, 9.0, claim, {0: holder(1.1)}, now=1.1) == pytest.approx(1.5)
    assert 2 in decide(0, 1.0, holder(1.05), {2: claim}, now=1.05).live
    assert 2 not in decide(0, 1.0, holder(1.05), {2: Claim(2, 9.0, False, 0.1)}, now=1.05).live


def test_slow_claimant_entering_the_band_publishes_at_once_and_can_take_over():
    s = RelaySettings(abs_margin_s=0.05, rel_margin=0.0)
    times = [[2.0 + 0.01 * k, 4.0 - 0.03 * k] for k in range(100)]  # 1 enters the 1 s band at k = 25
    counts = []
    rounds = simulate_rounds(times, s, rate=ClaimRate(contend_rel=0.0), published=counts)
    assert rounds == simulate_rounds(times, s)
    assert counts[5:20].count(1) >= 12  # 1 is slow while far ...
    assert counts[26:75] == [2] * 49  # ... and publishes every round once it contends, then holds
    assert switches(rounds) == 1 and counts[80:].count(1) >= 15  # after the handover 0 falls behind: slow


def test_holders_and_role_changes_always_publish():
    last = Claim(3, 2.0, True, 0.0)
    assert claim_validity(False, 9.0, last, {}, now=0.1) == 0.5  # yielding: heard at once
    assert claim_validity(True, 9.0, Claim(3, 9.0, False, 0.0, 1.5), {0: Claim(0, 1.0, True, 0.0)}, 0.1) == 0.5
    assert claim_validity(False, 9.0, None, {}, now=0.0) == 0.5
    assert claim_validity(False, 9.0, Claim(3, 9.0, False, 0.0), {0: Claim(0, 1.0, True, 0.0)}, now=0.1,
                          rate=ClaimRate(slow_hz=0.0)) == 0.5  # the rule off
