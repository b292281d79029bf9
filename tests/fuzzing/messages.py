"""Fuzz targets for what arrives over Zenoh: wire messages, density edits and states, absurd
drive commands into simworld, neighbour messages into an agent."""


import math
import time
from typing import Any

import msgspec
import numpy as np
from hypothesis import strategies as st

from zenswarm.core import wire
from zenswarm.core.errors import ZenswarmError

from .base import ROOT, WILD, Target, value_for


# ------------------------------------------------------------------------------- wire messages
@st.composite
def wire_payloads(draw) -> tuple[type, bytes]:
    """(kind, payload): a message dict of ``kind`` with typed-but-extreme or wild field values,
    fields dropped or added, another tag or version; or a valid encoding mangled byte-wise."""
    kind = draw(st.sampled_from(wire.MESSAGES))
    fields = msgspec.structs.fields(kind)
    tag = kind.__struct_config__.tag
    raw: dict[str, Any] = {"type": tag if draw(st.integers(0, 9)) else draw(st.sampled_from(
        [m.__struct_config__.tag for m in wire.MESSAGES] + ["", "nope"]))}
    raw["v"] = wire.WIRE_VERSION if draw(st.integers(0, 9)) else draw(st.sampled_from([0, 2, -1, 1.0, "1"]))
    for f in fields:
        if f.name in ("v",):
            continue
        how = draw(st.integers(0, 19))
        if how == 0:
            continue  # dropped (required fields: refused; defaulted: fine)
        raw[f.name] = draw(WILD if how == 1 else value_for(f.type))
    if draw(st.integers(0, 9)) == 0:
        raw[draw(st.text(min_size=1, max_size=6))] = draw(WILD)
    payload = msgspec.msgpack.encode(raw)
    mangle = draw(st.integers(0, 9))
    if mangle == 1 and payload:
        cut = draw(st.integers(0, len(payload)))
        payload = payload[:cut]
    elif mangle == 2 and payload:
        i = draw(st.integers(0, len(payload) - 1))
        payload = payload[:i] + bytes([draw(st.integers(0, 255))]) + payload[i + 1:]
    elif mangle == 3:
        payload = draw(st.binary(max_size=64))
    return kind, payload


def _id_fields_in_range(msg) -> bool:
    for name in ("id", "pursuer"):
        value = getattr(msg, name, None)
        if value is not None and not 0 <= value <= wire.MAX_ID:
            return False
    return all(0 <= i <= wire.MAX_ID for i in getattr(msg, "ids", []) + getattr(msg, "neighbors", []))


def check_wire(case) -> None:
    """decode never raises; every payload is either accepted (counted in ``received``) or refused
    with exactly one reason; an accepted message is of the asked type, all finite, its ids in
    range, and re-encodes to an equal message."""
    kind, payload = case
    stats = wire.WireStats(log_interval_s=math.inf)
    msg = wire.decode(payload, kind, stats)
    refused = sum(stats.by_reason.values())
    assert (stats.received, refused) == ((1, 0) if msg is not None else (0, 1)), (stats.received, dict(stats.by_reason))
    if msg is not None:
        assert type(msg) is kind
        assert wire._all_finite(msg), msg
        assert _id_fields_in_range(msg), msg
        assert wire.decode(wire.encode(msg), kind) == msg
        if kind is wire.Frame:
            assert len(msg.ids) == len(msg.x_m) == len(msg.y_m) == len(msg.theta_rad), msg


WIRE = Target("wire", wire_payloads(), check_wire)


# ------------------------------------------------------------------- density edits and states
@st.composite
def density_edits(draw) -> bytes:
    """Edits that decode (typed, finite) but carry any op, name, shape or magnitude."""
    floats = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from([0.0, -1.0, 1e6, 1e300])
    point = st.lists(floats, max_size=3)
    edit = wire.DensityEdit(
        op=draw(st.sampled_from(["add", "move", "remove", "set", "", "ADD", "nope"])),
        name=draw(st.sampled_from(["orbiting", "drifting", "g", ""]) | st.text(max_size=70)),
        mean=draw(point), sigma=draw(floats), weight=draw(floats), velocity=draw(point), to=draw(point),
        over_s=draw(floats),
        density=draw(st.dictionaries(st.sampled_from(["floor", "gaussian", "x"]), WILD, max_size=3)
                     | st.just({"floor": 0.1, "gaussian": [{"name": "a", "weight": 1.0, "sigma": 0.1,
                                                             "mean": [0.5, draw(floats)]}]})))
    return wire.encode(edit)


def check_density_edit(payloads: list[bytes]) -> None:
    """The density holder (simworld's) applies any decoded edit without raising; versions go up by
    exactly one per accepted edit, and every state it holds validates and is finite."""
    from zenswarm.core.density import Density
    from zenswarm.core.scenario import load_scenario
    from zenswarm.simworld.density_keeper import DensityKeeper

    keeper = DensityKeeper(load_scenario(ROOT / "scenarios/coverage.toml").density_field(), lead_s=0.1)
    t = 0.0
    for payload in payloads:
        edit = wire.decode(payload, wire.DensityEdit, wire.WireStats(log_interval_s=math.inf))
        if edit is None:
            continue
        before = keeper.states[-1].version
        ok, message, state = keeper.apply(edit, t)
        assert isinstance(message, str) and "\n" not in message
        assert keeper.states[-1].version == before + (1 if ok else 0)
        for s in keeper.states:
            assert wire.decode(wire.encode(s), wire.DensityState) is not None, s
            Density.from_dict(s.density)
        t += 0.5


DENSITY_EDITS = Target("density-edit", st.lists(density_edits(), min_size=1, max_size=6), check_density_edit)


def check_density_state(raw: dict) -> None:
    """What an agent does with a received DensityState's dict: ``Density.from_dict`` either builds
    a finite density or raises one of the errors the agent catches (ZenswarmError, ValueError,
    TypeError); anything else would kill the agent's callback."""
    from zenswarm.core.density import Density

    try:
        d = Density.from_dict(raw)
    except (ZenswarmError, ValueError, TypeError):
        return
    value = d.phi(np.array([[0.5, 0.5]]), 0.0)
    assert np.all(np.isfinite(value)), (raw, value)


@st.composite
def density_dicts(draw) -> dict:
    base = {"floor": 0.05, "gaussian": [{"name": "g", "weight": 1.0, "sigma": 0.12, "mean": [0.5, 0.5]}]}
    gauss = base["gaussian"][0]
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["floor", "g.weight", "g.sigma", "g.mean", "g.cov", "g.velocity", "g.orbit",
                                      "g.name", "g.extra", "gaussian", "extra"]))
        value = draw(WILD)
        if where.startswith("g."):
            gauss[where[2:]] = value
        else:
            base[where] = value
    return base


DENSITY_STATES = Target("density-state", density_dicts(), check_density_state)


# ------------------------------------------------------------------- absurd but well-formed input
def check_drive(case) -> None:
    """simworld applying any finite command (up to 1.8e308 m/s): poses stay finite and in the
    domain, the commanded robot moves no faster than its wheels allow, the others do not move."""
    from zenswarm.simworld.world import World

    (ux, uy), heading = case
    w = World([[0, 0], [1, 0], [1, 1], [0, 1]], [[0.2, 0.2], [0.8, 0.8]], headings=[heading, 0.0],
              max_wheel_speed=0.4)
    before = w.poses()
    dt = 0.05
    w.step({0: (ux, uy)}, dt)
    after = w.poses()
    assert np.all(np.isfinite(after)), after
    assert np.all((after[:, :2] >= -1e-9) & (after[:, :2] <= 1 + 1e-9)), after
    assert math.dist(before[0, :2], after[0, :2]) <= 0.4 * dt * 1.01 + 1e-9
    assert np.allclose(before[1], after[1])


FINITE = st.floats(allow_nan=False, allow_infinity=False)
DRIVE = Target("sim-drive", st.tuples(st.tuples(FINITE, FINITE), st.floats(-4.0, 4.0)), check_drive)


@st.composite
def neighbour_messages(draw) -> list[tuple[tuple[int, int], bytes]]:
    """(the id range its key names, payload): exchange batches of any finite magnitude, mostly from
    the range their key names, some absurd (positions 1e6 m away, 1e3 m/s, ids of another range)."""
    out = []
    coord = st.floats(-0.1, 1.1) | st.sampled_from([1e6, -1e6, 1e300, 1.0001, -0.0001]) | FINITE
    for _ in range(draw(st.integers(1, 12))):
        lo = draw(st.integers(1, 11))
        hi = draw(st.integers(lo, 11))
        lo_msg, hi_msg = (lo, hi) if draw(st.integers(0, 5)) else (draw(st.integers(0, 11)), hi)
        ids = draw(st.lists(st.integers(lo, hi) | st.integers(0, wire.MAX_ID), min_size=1, max_size=4))
        k = len(ids)
        a, b = draw(st.lists(coord, min_size=k, max_size=k)), draw(st.lists(coord, min_size=k, max_size=k))
        c = draw(st.lists(st.floats(0.0, 1.0) | FINITE | st.just(1e3), min_size=k, max_size=k))
        msg = wire.ExchangeBatch(tick=draw(st.integers(0, 3)), round=draw(st.integers(0, 16)), lo=lo_msg, hi=hi_msg,
                                 entries=wire.pack(ids, a, b, c), stamp=time.time())
        out.append(((lo, hi), wire.encode(msg)))
    return out


def check_neighbours(messages) -> None:
    """A host's exchange callback (agents/host.py, no Zenoh needed for it): every position that
    reaches its batch box is inside the domain (one from outside is refused and counted, never
    projected onto the boundary as a phantom neighbour), from the range its key names, and every
    batch is either taken or counted."""
    from types import SimpleNamespace

    from runtime_helpers import host_for

    from zenswarm.core import keys
    from zenswarm.core.geometry import inside_convex

    host = host_for(ROOT / "scenarios/coverage.toml", ids=(0,))
    for (lo, hi), payload in messages:
        host.exchange.file([SimpleNamespace(key_expr=keys.batch("default", (0, 0), lo, hi), payload=payload)])
    for tick in range(4):
        for j, (x, y, _) in host.exchange.box.values(tick, 0, set(range(host.n))).items():
            assert 1 <= j <= 11 and inside_convex(host.domain, np.array([x, y]), 1e-3), (j, x, y)
        for rnd in range(1, 17):
            assert all(1 <= j <= 11 for j in host.exchange.box.values(tick, rnd, set(range(host.n))))
    taken = host.exchange.batches_received
    assert taken <= len(messages) and sum(host.stats.by_reason.values()) + host.stats.received >= len(messages)


NEIGHBOURS = Target("agent-neighbours", neighbour_messages(), check_neighbours)
