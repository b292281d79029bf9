"""The look back's pure parts against brute force: which snapshot a moment shows, what the history
keeps, the trails, who last edited what, and the API's reading of ``t``."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from zenswarm.core import wire
from zenswarm.core.density import Density
from zenswarm.operator.web import api
from zenswarm.operator.web.history import History, scene_at
from zenswarm.operator.web.live import World

SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)


def _filled(times, span_s=3.0, every_s=0.2):
    h = History(Density(1.0), span_s=span_s, every_s=every_s)
    kept = []
    for t in times:
        if h.record(t, [0, 1], [[t % 1, 0.5], [0.5, t % 1]]):
            kept.append(t)
    return h, kept


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0, 20, allow_nan=False), min_size=1, max_size=80).map(sorted),
       st.floats(-5, 30, allow_nan=False))
def test_a_moment_shows_the_last_snapshot_kept_at_or_before_it(times, t):
    h, kept = _filled(times)
    # brute force: what record() should have kept (every_s apart, the last span_s)
    expect = []
    for x in times:
        if not expect or x - expect[-1] >= 0.2 - 1e-9:
            expect.append(x)
    expect = [x for x in expect if x >= expect[-1] - 3.0 - 1e-9]
    assert list(h.times) == expect
    before = [x for x in expect if x <= t + 1e-9]
    assert h.at(t).t == (before[-1] if before else expect[0])


def test_a_clock_that_goes_back_starts_the_history_again():
    h, _ = _filled([0.0, 0.2, 0.4, 0.6])
    h.record_error(0.6, 0.1)
    assert h.record(0.1, [0], [[0.5, 0.5]]) and list(h.times) == [0.1] and not h.errors


def test_trails_are_each_robots_positions_over_the_last_seconds():
    h = History(Density(1.0), every_s=0.1)
    for k in range(50):
        h.record(k * 0.1, [3, 7] if k < 30 else [7], [[k / 100, 0.0], [0.0, k / 100]][: 2 if k < 30 else 1])
    trails = h.trails(4.0, trail_s=1.5)
    ts = [round(t, 9) for t in h.times if 2.5 - 1e-9 <= t <= 4.0 + 1e-9]
    assert len(trails["7"]) == len(ts) and len(trails["3"]) == len([t for t in ts if t < 2.95])
    assert math.isclose(trails["3"][0][0], 0.25, abs_tol=1e-6)   # robot 3 at k = 25


def test_who_last_edited_each_component_as_of_a_moment():
    h = History(Density(1.0))
    for v, t, op, name, who in [(1, 1.0, "add", "a", "operator:ann@x"), (2, 2.0, "move", "a", "operator:bo@y"),
                                (3, 3.0, "add", "b", "operator:ann@x")]:
        h.add_state(wire.DensityState(version=v, t_effective_s=t, density={"floor": 1.0}, op=op, name=name,
                                      author=who), Density(1.0))
    assert h.last_authors(1.5) == {"a": "operator:ann@x"}
    assert h.last_authors(9.0) == {"a": "operator:bo@y", "b": "operator:ann@x"}
    assert [e["version"] for e in h.edits(2.5)] == [2, 1] and h.density_at(2.5)[0].version == 2


def test_a_past_scene_has_the_live_scenes_keys_and_that_moments_cells():
    h = History(Density.from_dict({"floor": 0.1, "gaussian": [{"name": "g", "mean": [0.3, 0.3], "sigma": 0.1}]}))
    h.record(0.0, [0, 1], [[0.25, 0.5], [0.75, 0.5]])
    h.record(1.0, [0, 1], [[0.5, 0.25], [0.5, 0.75]])
    sc = scene_at(World("coverage", SQUARE, h.densities[0]), h, 0.5, "s")
    assert {"state", "trails", "edits", "world", "timeline", "coverage"} <= set(sc)
    assert sc["state"]["t"] == 0.0 and sc["timeline"] == {"from": 0.0, "to": 1.0, "replay": False, "at": 0.0}
    # two robots left and right of x = 0.5: the cells split the square there
    xs = sorted(round(max(p[0] for p in c), 6) for c in sc["coverage"]["cells"])
    assert xs == [0.5, 1.0]


@given(st.text(max_size=20))
def test_t_is_a_finite_number_or_a_one_line_bad_request(text):
    try:
        t = api.moment(text)
    except api.BadRequest as exc:
        assert "\n" not in str(exc)
    else:
        assert math.isfinite(t)
