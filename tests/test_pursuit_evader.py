"""The evader agent's per-tick laws (pure): the SPDG optimal turn against games.spdg's own closed
loop, the opponent choice, and the [evader] table's validation."""

import math

import numpy as np
import pytest

from zenswarm.agents.evader_laws import (
    SpdgTurn,
    initial_heading,
    opponent,
    spdg_parameters,
    strategy_function,
)
from zenswarm.core.config import convert_toml_text
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.scenario import Scenario, load_scenario
from zenswarm.games import spdg as S


def play_in_the_plane(start_reduced, g, heading0=0.9, dt=1e-3, t_max=8.0):
    """The agent's law for E (SpdgTurn) against P's optimal inertial heading, Euler in the plane.
    Returns (outcome, time, reduced states sampled every step)."""
    E = np.array([3.0, -1.0])
    c, s = math.cos(heading0), math.sin(heading0)
    P = E + start_reduced[0] * np.array([s, -c]) + start_reduced[1] * np.array([c, s])
    law, t, states = SpdgTurn(g, heading0), 0.0, []
    while t < t_max:
        states.append(S.reduced_state(E, law.heading, P))
        if np.linalg.norm(P - E) <= g.capture_radius:
            return "capture", t, np.array(states)
        phi_p = S.pursuer_inertial_heading(E, law.heading, P, g)
        v = law.velocity(E, P, dt)
        E = E + dt * v
        P = P + dt * g.pursuer_speed * np.array([math.cos(phi_p), math.sin(phi_p)])
        t += dt
    return "escape", math.inf, np.array(states)


@pytest.mark.parametrize("start", [[0.55, 0.3], [-0.5, 0.6], [0.2, 1.0]])
def test_spdg_turn_law_reproduces_the_games_closed_loop(start):
    """Same initial reduced state: the agent's per-tick law (inertial frame, Euler, midpoint turn)
    and games.spdg.simulate (reduced frame, RK4) give the same outcome, capture time and path."""
    g = S.REPORT
    ref = S.simulate(start, g, dt=1e-3, t_max=8.0)
    outcome, t, states = play_in_the_plane(np.array(start), g)
    assert outcome == ref.outcome == "capture"
    assert t == pytest.approx(ref.time, abs=0.02)
    k = min(len(states), len(ref.states)) - 1
    np.testing.assert_allclose(states[k // 2], ref.states[k // 2], atol=0.02)


def test_spdg_turn_law_escapes_where_the_game_says_escape():
    g = S.REPORT
    start = [1.2, 1.5]  # outside the barrier
    assert S.classify(start, g)[0] == "escape" and S.simulate(start, g).outcome == "escape"
    outcome, _, states = play_in_the_plane(np.array(start), g, dt=5e-3, t_max=4.0)
    assert outcome == "escape" and np.hypot(*states[-1]) > 2.0


def test_spdg_turn_turns_away_from_the_pursuer_then_dashes():
    g = S.REPORT
    north = SpdgTurn(g, math.pi / 2)
    v = north.velocity([0.0, 0.0], [0.5, 0.4], dt=0.1)  # P ahead on her right
    assert v[0] < 0 and north.heading == pytest.approx(math.pi / 2 + g.c * 0.1)
    dash = SpdgTurn(g, math.pi / 2)
    v = dash.velocity([0.0, 0.0], [0.0, -3.0], dt=0.1)  # P far behind: a straight dash is safe
    assert v == pytest.approx([0.0, 1.0]) and dash.heading == pytest.approx(math.pi / 2)


def test_spdg_strategy_from_a_scenario():
    s = convert_toml_text('[agents]\ncount = 2\n[evader]\nstrategy = "spdg"\nturn_radius_m = 0.5\n'
                          'velocity = [0.0, -1.0]\n', Scenario)
    g = spdg_parameters(s.evader, s.pursuit)
    assert (g.evader_speed, g.pursuer_speed, g.turn_radius, g.capture_radius) == (0.64, 1.0, 0.5, 0.25)
    assert initial_heading(s.evader) == pytest.approx(-math.pi / 2)
    law = strategy_function(s.evader, s.pursuit)
    v = law(np.zeros(2), np.array([1.0, -1.0]), np.zeros((0, 2)), 0.05)
    assert np.hypot(*v) == pytest.approx(0.64)
    assert strategy_function(load_scenario("scenarios/pursuit_wind.toml").evader, s.pursuit) is None


def test_circuit_target_laps_its_circle_at_its_speed():
    """Integrated from off the circle (radius 5 through start = [3, 4]): it joins the circle and
    laps it counter-clockwise at speed_m_s, one lap in 2 pi r / v."""
    s = convert_toml_text('[agents]\ncount = 2\n[evader]\nstrategy = "circuit"\nstart = [3.0, 4.0]\n'
                          'speed_m_s = 2.0\n', Scenario)
    law = strategy_function(s.evader, s.pursuit)
    xy, dt, angle, last = np.array([6.0, 0.0]), 1e-3, 0.0, 0.0
    for _ in range(int(3 * 2 * math.pi * 5 / 2.0 / dt)):
        v = law(xy, None, np.zeros((0, 2)), dt)
        assert np.hypot(*v) == pytest.approx(2.0)
        xy = xy + v * dt
        now = math.atan2(xy[1], xy[0])
        angle += math.remainder(now - last, 2 * math.pi)
        last = now
    assert np.hypot(*xy) == pytest.approx(5.0, abs=1e-3)
    assert angle / (2 * math.pi) == pytest.approx(3.0 - 1.0 / (2 * math.pi * 5), abs=0.02)  # the first metre: joining


@pytest.mark.parametrize("text, message", [
    ('[evader]\nstrategy = "spdg"\nturn_radius_m = 0.0\n', "evader.turn_radius_m must be > 0"),
    ('[evader]\nspeed_m_s = -1.0\n', "evader.speed_m_s must be > 0"),
    ('[evader]\nstrategy = "spdgg"\n', "spdgg"),
])
def test_bad_evader_table_names_the_field(text, message):
    with pytest.raises(ZenswarmError, match=message):
        convert_toml_text("[agents]\ncount = 2\n" + text, Scenario)


def test_opponent_is_the_active_pursuer_else_the_nearest():
    positions = {0: np.array([5.0, 0.0]), 1: np.array([1.0, 1.0]), 2: np.array([-3.0, 0.0])}
    assert opponent({0: True, 1: False}, positions, [0.0, 0.0]) == 0
    assert opponent({0: False}, positions, [0.0, 0.0]) == 1
    assert opponent({}, {}, [0.0, 0.0]) is None


class _Pub:
    def __init__(self):
        self.sent = []

    def put(self, payload):
        self.sent.append(payload)


def test_world_integrates_the_commanded_target_and_publishes_it_like_mocap():
    """The fleet's chase link: commands in, the target integrated on the world's clock, its sensed
    state out at the evader's rate with the referee's flags; a silent evader stops the target."""
    from zenswarm.core import wire
    from zenswarm.core.wind import UniformWind
    from zenswarm.simworld.target import GroundTarget
    from zenswarm.simworld.uav_fleet import ChaseClockWind, ChaseLink

    now = {"t": 0.0}
    wind = ChaseClockWind(UniformWind((0.1, 0.0)))
    link = ChaseLink(wind, GroundTarget([4.0, 4.0]), rate_hz=10.0, clock=lambda: now["t"])
    link.pub = _Pub()
    for k in range(101):  # 2 s of 50 Hz world ticks; the evader commands at 20 Hz for the first 1 s
        now["t"] = 0.02 * k
        if k % 2 == 0 and now["t"] <= 1.0:
            link.on_command(wire.TargetCommand(vx_m_s=-0.4, vy_m_s=-0.5, moving=True, chase_start_s=0.0))
        link.on_tick(now["t"])
    states = [wire.decode(p, wire.TargetState) for p in link.pub.sent]
    assert 20 <= len(states) <= 21 and all(s is not None and s.moving and s.chase_start_s == 0.0 for s in states)
    assert wind.t0 == 0.0
    at_1s = next(s for s in states if abs(s.t_s - 1.0) < 1e-9)
    assert (at_1s.x_m, at_1s.y_m) == pytest.approx((3.6, 3.5))
    # last command at t = 1.0, held 0.5 s, then stopped
    assert (states[-1].x_m, states[-1].y_m) == pytest.approx((3.4, 3.25)) and states[-1].vx_m_s == 0.0


def test_target_sensor_noise_has_the_configured_spread():
    from zenswarm.simworld.target import GroundTarget

    tgt = GroundTarget([1.0, 2.0], noise_m=0.05, seed=3)
    xy = np.array([tgt.sensed()[0] for _ in range(4000)])
    assert xy.mean(axis=0) == pytest.approx([1.0, 2.0], abs=0.005)
    assert xy.std(axis=0) == pytest.approx([0.05, 0.05], rel=0.05)
    assert GroundTarget([1.0, 2.0]).sensed()[0].tolist() == [1.0, 2.0]
