"""The pursuit scenario file and the offline reference (no processes)."""

import numpy as np
import pytest

from zenswarm.agents.evader import Referee
from zenswarm.agents.evader_laws import straight_line
from zenswarm.bridge.pursuit_offline import offline_for_scenario, relay_pursuit
from zenswarm.core.config import convert_toml_text
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.scenario import Scenario, load_scenario
from zenswarm.core.wind import UniformWind


def test_scenario_file_is_the_report_case():
    s = load_scenario("scenarios/pursuit_wind.toml")
    assert len(s.initial_positions()) == 12
    assert s.wind == {"kind": "uniform", "velocity": ["-0.2 - 0.2*cos(t)", "0.3"]}
    assert s.evader.velocity == [-0.4, -0.5] and s.pursuit.airspeed_m_s == 1.0


@pytest.mark.parametrize("text, message", [
    ("[agents]\ncount = 2\n[pursuit]\ncapture_radiuss = 1\n", "capture_radiuss"),
    ("[agents]\ncount = 2\n[pursuit]\nairspeed_m_s = 2.0\n", "exceeds uav.airspeed_max_m_s"),
    ("[agents]\ncount = 2\n[uav]\nstream_hz = 2.0\n", "uav.stream_hz"),
    ("[agents]\ncount = 2\n[wind]\nkind = \"gust\"\n", "unknown kind"),
])
def test_bad_pursuit_tables_name_the_field(text, message):
    with pytest.raises(ZenswarmError, match=message):
        convert_toml_text(text, Scenario)


def test_offline_relay_beats_the_single_pursuer():
    s = load_scenario("scenarios/pursuit_wind.toml")
    relay, single = offline_for_scenario(s), offline_for_scenario(s, single=11)
    assert relay["captured"] and single["captured"]
    assert relay["active_sequence"] == [11, 6] and relay["capture_time_s"] < single["capture_time_s"]


def test_offline_head_on_capture_time_is_analytic():
    # pursuer at the origin, target at (5, 0) coming at 1 m/s, no wind, airspeed 1: meet at t = 2.5
    # only if the law leads the target; the report's law aims at the current position (stationary
    # target), which head-on is the same straight line, so capture (radius 0.01) at 2.5 s
    r = relay_pursuit([[0.0, 0.0]], [5.0, 0.0], [-1.0, 0.0], UniformWind((0.0, 0.0)), 1.0, 0.01, dt=0.001)
    assert r["capture_time_s"] == pytest.approx(2.5, abs=0.01)


def test_referee_counts_capture_by_the_active_pursuer_only():
    ref = Referee(capture_radius=0.25)
    ref.on_claim(1, True, -1.0)
    assert not ref.on_position(2, (0.0, 0.0), np.zeros(2), 1.0)  # a holding pursuer brushed: no capture
    assert ref.on_position(1, (0.1, 0.0), np.zeros(2), 1.5)
    ref.on_claim(2, True, 1.6)
    ref.on_claim(1, False, 1.65)
    summary = ref.summary(end_tau=3.0)
    assert summary["capture_time_s"] == 1.5 and summary["active_sequence"] == [1, 2]
    assert summary["max_overlap_s"] == pytest.approx(0.05)


def test_straight_line_target_waits_for_the_start():
    xy, v = straight_line([4.0, 4.0], [-0.4, -0.5], -1.0)
    assert xy.tolist() == [4.0, 4.0] and v.tolist() == [0.0, 0.0]
    assert straight_line([4.0, 4.0], [-0.4, -0.5], 2.0)[0] == pytest.approx([3.2, 3.0])


def test_relay_suboptimal_evader_runs_along_the_line_of_sight_when_free():
    from zenswarm.agents.evader_laws import relay_suboptimal_velocity

    v = relay_suboptimal_velocity([3.0, 4.0], [0.0, 0.0], np.zeros((0, 2)), 1.0, 0.6)
    assert v == pytest.approx([0.36, 0.48])  # 0.6 along (3, 4) / 5


def _inside(poly, point):
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(poly, np.roll(poly, -1, axis=0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def test_pursuit_view_frame_puts_the_target_in_the_zvd_cell_of_the_zermelo_fastest():
    from zenswarm.bridge.pursuit_view import pursuit_frame
    from zenswarm.core.wind import wind_from_dict
    from zenswarm.games.zermelo import time_to_reach

    s = load_scenario("scenarios/pursuit_wind.toml")
    wind = wind_from_dict(s.wind)
    P = s.initial_positions()
    f = pursuit_frame(list(range(12)), P, [11], (4.0, 4.0), wind, 0.0, 1.0, (-10, 10, -10, 10))
    fastest = int(np.argmin([time_to_reach(p, [4.0, 4.0], wind, 0.0, 1.0) for p in P]))
    assert fastest == 11 and _inside(f.cells[fastest], (4.0, 4.0))
    assert sum(_inside(c, (4.0, 4.0)) for c in f.cells) == 1
    assert f.wind_vector == pytest.approx([-0.4, 0.3])


def test_offline_reference_agrees_with_the_pursuit_library():
    from zenswarm.bridge.pursuit_offline import library_reference

    s = load_scenario("scenarios/pursuit_wind.toml")
    for single in (None, 11):
        ours, lib = offline_for_scenario(s, single), library_reference(s, single)
        assert ours["active_sequence"] == lib["active_sequence"] and ours["captured_by"] == lib["captured_by"]
        # ours switches later by the hysteresis margin, so it captures a little later
        assert lib["capture_time_s"] - 0.02 <= ours["capture_time_s"] <= lib["capture_time_s"] + 0.3  # dt = 0.01
