"""core/clock_offset.py: the kept offsets against a brute-force maximum over each source's window."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from zenswarm.core.clock_offset import ClockOffsets


def brute_offset(messages, source, period_s, buckets):
    """The largest (stamp - received) over the last ``buckets`` periods that held a message of the
    source, counted back from its latest such period (what ClockOffsets' docstring defines)."""
    periods = []      # [period, largest term] as the messages came, one entry per new period
    for s, stamp, received in messages:
        if s != source or stamp <= 0:
            continue
        k, term = int(received // period_s), stamp - received
        if periods and periods[-1][0] >= k:
            periods[-1][1] = max(periods[-1][1], term)
        else:
            periods.append([k, term])
    if not periods:
        return None
    kept = periods[-buckets:]
    return max(t for k, t in kept if k >= kept[-1][0] - buckets + 1)


message = st.tuples(st.sampled_from("abc"), st.floats(-5.0, 5.0), st.floats(0.0, 3.0))


@settings(max_examples=300, deadline=None)
@given(st.lists(message, max_size=60), st.integers(1, 5))
def test_the_kept_offset_is_the_windows_maximum(raw, buckets):
    clocks = ClockOffsets(window_s=buckets * 1.0, buckets=buckets)
    messages, received = [], 100.0
    for source, skew, gap in raw:     # receive times move forward (a receiver's clock), gaps up to 3 periods
        received += gap
        messages.append((source, received + skew, received))
        clocks.age_s(source, received + skew, received)
        for s in "abc":
            want = brute_offset(messages, s, 1.0, buckets)
            got = clocks.offset(s)
            assert (got is None and want is None) or math.isclose(got, want, abs_tol=1e-12), (s, got, want)
    assert clocks.offsets() == {s: clocks.offset(s) for s in "abc" if clocks.offset(s) is not None}
