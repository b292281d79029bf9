"""The wire language: keys, round trips, and decoding that drops (and counts) anything bad."""

import math
import random

import msgspec
import numpy as np
import pytest

from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError

SAMPLES = [
    wire.Pose(stamp=1.0, tick=3, t_s=0.15, id=2, x_m=0.1, y_m=0.2, theta_rad=1.0),
    wire.Frame(stamp=1.0, tick=3, t_s=0.15, ids=[0, 1], x_m=[0.1, 0.2], y_m=[0.3, 0.4], theta_rad=[0.0, 1.0]),
    wire.Clock(stamp=1.0, tick=3, t_s=0.15, dt_s=0.05, mode="lockstep"),
    wire.AgentState(stamp=1.0, tick=3, id=2, x_m=0.1, y_m=0.2, cell_radius_m=0.3),
    wire.LawMsg(stamp=1.0, tick=3, id=2, round=1, zx_m_s=0.01, zy_m_s=-0.02),
    wire.Command(stamp=1.0, tick=3, id=2, vx_m_s=0.01, vy_m_s=-0.02),
    wire.AgentStats(stamp=1.0, id=2, pid=123, ticks=5, sent=10, received=20, dropped_malformed=0,
                    dropped_stale=1, age_p50_ms=0.5, age_p99_ms=2.0, rate_hz=20.0, neighbors=[1, 3]),
    wire.DensityState(stamp=1.0, version=2, t_effective_s=3.0, density={"floor": 0.1, "gaussian": []}),
    wire.DensityEdit(stamp=1.0, op="move", name="blob", to=[0.5, 0.5], over_s=2.0),
    wire.EditReply(stamp=1.0, ok=True, message="ok", version=3, t_effective_s=2.0),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip_and_wrong_type_is_dropped(msg):
    assert wire.decode(wire.encode(msg), type(msg)) == msg
    stats = wire.WireStats()
    for other in wire.MESSAGES:
        if other is not type(msg):
            assert wire.decode(wire.encode(msg), other, stats) is None
    assert stats.malformed == len(wire.MESSAGES) - 1 and stats.received == 0


def test_every_message_has_a_unique_tag_version_and_stamp():
    tags = [m.__struct_config__.tag for m in wire.MESSAGES]
    assert len(set(tags)) == len(tags)
    for m in wire.MESSAGES:
        assert {"v", "stamp"} <= set(m.__struct_fields__)


@pytest.mark.parametrize("field,value,reason", [
    ("id", -1, "schema"), ("id", wire.MAX_ID + 1, "schema"), ("x_m", math.inf, "non-finite"),
    ("v", 2, "version"), ("tick", "7", "schema"), ("extra", 1, "schema"),
])
def test_bad_fields_are_dropped_with_reason(field, value, reason):
    raw = msgspec.to_builtins(SAMPLES[3])
    raw[field] = value
    stats = wire.WireStats()
    assert wire.decode(msgspec.msgpack.encode(raw), wire.AgentState, stats) is None
    assert stats.by_reason[reason] == 1


def test_oversized_list_and_payload_are_dropped():
    stats = wire.WireStats()
    n = wire.MAX_LIST + 1
    big = dict(type="frame", v=1, stamp=0.0, tick=0, t_s=0.0, ids=[0] * n, x_m=[0.0] * n, y_m=[0.0] * n,
               theta_rad=[0.0] * n)
    assert wire.decode(msgspec.msgpack.encode(big), wire.Frame, stats) is None
    assert wire.decode(b"\x00" * (wire.MAX_PAYLOAD + 1), wire.Frame, stats) is None
    assert stats.by_reason["schema"] == 1 and stats.by_reason["oversize"] == 1


def test_random_bytes_never_raise():
    rng = random.Random(0)
    stats = wire.WireStats()
    good = [wire.encode(m) for m in SAMPLES]
    for _ in range(3000):
        data = bytearray(rng.choice(good))
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        for kind in wire.MESSAGES:
            msg = wire.decode(bytes(data), kind, stats)
            assert msg is None or isinstance(msg, kind)
    assert stats.malformed > 0


def test_keys_reject_bad_swarm_names_and_parse_ids():
    for bad in ["", "a/b", "a*", "x" * 65, "$*"]:
        with pytest.raises(ZenswarmError, match="swarm name"):
            keys.agent_cmd(bad, 1)
    assert keys.agent_id_of(keys.agent_stats("s", 42)) == 42
    assert keys.agent_id_of(keys.sim_clock("s")) is None


def test_age_histogram_percentiles_match_numpy_within_one_bin():
    from zenswarm.core.ages import AgeHistogram

    rng = np.random.default_rng(0)
    ages = np.concatenate([rng.exponential(0.01, 5000), rng.uniform(0.1, 0.4, 50)])
    h = AgeHistogram(max_s=2.0)
    for a in ages:
        h.add(float(a))
    for p in (50, 90, 99, 99.9):
        # the histogram reads the smallest age with F(age) >= p: numpy's inverted-CDF percentile
        assert abs(h.percentile_ms(p) - np.percentile(ages * 1e3, p, method="inverted_cdf")) <= 0.1, p


def test_age_histogram_blocks_give_the_bin_a_cumsum_over_every_bin_gives():
    """The block counts only speed the search up: across block edges, an empty block, the overflow
    bin and short histograms, the bin found is the one a cumsum over all bins finds."""
    from zenswarm.core.ages import AgeHistogram

    rng = np.random.default_rng(3)
    for _ in range(100):
        h = AgeHistogram(max_s=float(rng.choice([0.5, 1.0, 2.0])))
        for a in rng.exponential(rng.choice([0.001, 0.01, 0.3]), size=int(rng.integers(1, 2000))):
            h.add(float(a))
        cum = np.cumsum(h.counts)
        for p in (0, 1, 50, 90, 99, 99.9, 100):
            i = int(np.searchsorted(cum, max(1.0, p / 100 * h.count) - 1e-9))
            assert h.percentile_ms(p) == (i if i == h.last else i + 0.5) * h.BIN_S * 1e3, (p, h.count)


def _float_slots(raw: dict):
    """(field, setter) for every float a message carries: plain fields and list elements."""
    for name, value in raw.items():
        if isinstance(value, float):
            yield name, lambda r, x, n=name: r.__setitem__(n, x)
        elif isinstance(value, list) and value and isinstance(value[0], float):
            yield f"{name}[0]", lambda r, x, n=name: r[n].__setitem__(0, x)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_every_float_of_every_message_refuses_nan_and_inf_but_keeps_large_finite_values(msg):
    raw = msgspec.to_builtins(msg)
    slots = list(_float_slots(raw))
    for name, put in slots:
        for bad in (math.nan, math.inf, -math.inf):
            r = msgspec.to_builtins(msg)
            put(r, bad)
            stats = wire.WireStats()
            assert wire.decode(msgspec.msgpack.encode(r), type(msg), stats) is None, (name, bad)
            assert stats.by_reason["non-finite"] == 1, (name, bad)
        r = msgspec.to_builtins(msg)
        put(r, 1e300)
        assert wire.decode(msgspec.msgpack.encode(r), type(msg)) is not None, name
