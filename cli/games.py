"""``zenswarm games``: the pursuit-evasion games of report sections 3.1, 3.2 and 3.4.

Every command prints a human summary or ``--json`` (keys are a contract) and can write the
report's figure with ``--plot out.png``. Bad parameters are one-line errors naming the condition.
"""

from __future__ import annotations

import math

import click

from zenswarm.cli.common import Progress, emit, json_option, plot_option
from zenswarm.core.errors import ZenswarmError


def _point(ctx, param, value):
    if value is None:
        return None
    try:
        x, y = (float(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y (two numbers), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise click.BadParameter(f"expected finite numbers, got {value!r}")
    return (x, y)


def _spdg_options(f):
    f = click.option("--capture-radius", "capture_radius", type=float, default=0.5, show_default=True,
                     help="l, capture radius (0 = point capture).")(f)
    f = click.option("--turn-radius", "turn_radius", type=float, default=0.7, show_default=True,
                     help="R, the evader's minimum turning radius.")(f)
    f = click.option("--pursuer-speed", "pursuer_speed", type=float, default=0.6, show_default=True,
                     help="v_p (must not exceed v_e).")(f)
    f = click.option("--evader-speed", "evader_speed", type=float, default=1.0, show_default=True,
                     help="v_e.")(f)
    return f


@click.group("games")
def games():
    """Pursuit-evasion games: SPDG, multi-pursuer, relay evasion, Zermelo-Voronoi relay pursuit."""


@games.command("spdg")
@_spdg_options
@click.option("--points", type=click.IntRange(2, 100000), default=200, show_default=True,
              help="Barrier points per branch.")
@json_option
@plot_option
def spdg_command(evader_speed, pursuer_speed, turn_radius, capture_radius, points, as_json, plot):
    """Usable part, BUP s_bar (50), tau_max (53) and the barrier (51)-(52)."""
    from zenswarm.games import spdg

    g = spdg.SpdgParameters(evader_speed, pursuer_speed, turn_radius, capture_radius)
    result = {"s_bar": spdg.bup(g), "tau_max": spdg.tau_max(g), "barrier": spdg.barrier(g, n=points)}
    if plot:
        from zenswarm.games.plots import spdg_figure

        spdg_figure(g, plot)
    top = spdg.family(result["s_bar"], result["tau_max"], g)
    b = result["barrier"]
    emit(result, as_json, None if as_json else
         f"s_bar = {result['s_bar']:.6f} rad (BUP)\ntau_max = {result['tau_max']:.6f}\n"
         f"barrier: {len(b)} points, from the left BUP ({b[0][0]:.3f}, {b[0][1]:.3f}) over "
         f"({abs(top[0]):.3f}, {top[1]:.3f}) to the right BUP ({b[-1][0]:.3f}, {b[-1][1]:.3f})")


@games.command("spdg-classify")
@_spdg_options
@click.option("--at", "at", required=True, callback=_point, help="P's position X,Y relative to E.")
@click.option("--simulate/--no-simulate", default=True, show_default=True,
              help="Also play both strategies in closed loop and report that outcome.")
@json_option
@plot_option
def spdg_classify_command(evader_speed, pursuer_speed, turn_radius, capture_radius, at, simulate, as_json, plot):
    """Capture or escape from one initial condition (and the time to capture)."""
    from zenswarm.games import spdg

    g = spdg.SpdgParameters(evader_speed, pursuer_speed, turn_radius, capture_radius)
    outcome, T = spdg.classify(at, g)
    result = {"outcome": outcome, "time_to_capture": T if outcome == "capture" else None}
    run = spdg.simulate(at, g) if (simulate or plot) else None
    if simulate:
        result["simulated_outcome"] = run.outcome
        result["simulated_time"] = run.time if run.outcome == "capture" else None
    if plot:
        from zenswarm.games.plots import classify_figure

        classify_figure(g, at, run, plot)
    emit(result, as_json)


@games.command("fast-boundary")
@click.option("--alpha", type=float, required=True, help="Speed ratio v_p / v_e (>= 1).")
@click.option("--theta", type=float, default=None,
              help="End of the parameter range (default: where the branch meets the y axis).")
@click.option("--points", type=click.IntRange(2, 100000), default=200, show_default=True)
@json_option
@plot_option
def fast_boundary_command(alpha, theta, points, as_json, plot):
    """Boundary B (61)-(62) between turning capture and end-game capture, in units of R."""
    from zenswarm.games.spdg import fast_boundary

    curve, theta_max = fast_boundary(alpha, theta, points)
    if plot:
        from zenswarm.games.plots import fast_boundary_figure

        fast_boundary_figure(curve, alpha, plot)
    emit({"alpha": alpha, "theta_max": theta_max, "boundary": curve}, as_json)


@games.command("multi-pursuer")
@click.option("--speed", type=float, default=1.0, show_default=True, help="v, every agent's speed.")
@click.option("--turn-radius", "turn_radius", type=float, default=0.7, show_default=True)
@click.option("--pursuers", "pursuers_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="TOML with pursuers = [[x, y], ...] in the evader's frame.")
@json_option
@plot_option
def multi_pursuer_command(speed, turn_radius, pursuers_file, as_json, plot):
    """tau_m (67), the sets A and B, and the Sigma evasion condition."""
    from zenswarm.games.multi_pursuer import MultiPursuerGame
    from zenswarm.games.problems import load_multi_pursuer_problem

    game = MultiPursuerGame(speed, turn_radius)
    result = {"tau_m": game.tau_m(), "evader_escapes": None}
    P = None
    if pursuers_file:
        P = load_multi_pursuer_problem(pursuers_file).pursuers
        if not P:
            raise ZenswarmError(f"{pursuers_file}: pursuers is empty")
        result.update(evader_escapes=game.evader_escapes(P), sigma=game.sigma(P),
                      in_A=game.in_A(P), in_B=game.in_B(P))
    if plot:
        from zenswarm.games.plots import multi_pursuer_figure

        multi_pursuer_figure(game, P, plot)
    emit(result, as_json)


@games.command("relay-evasion")
@click.option("--pursuer-speed", "pursuer_speed", type=float, required=True, help="u.")
@click.option("--evader-speed", "evader_speed", type=float, required=True, help="v (u > v > u/2).")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False), required=True,
              help="TOML: pursuers (active first), [evader] position, capture_radius, nodes.")
@json_option
@plot_option
def relay_evasion_command(pursuer_speed, evader_speed, scenario, as_json, plot):
    """Optimal (direct collocation) and suboptimal (analytic) evader against a relay."""
    from zenswarm.games import relay_evasion as re_
    from zenswarm.games.problems import load_relay_evasion_problem

    prob = load_relay_evasion_problem(scenario)
    if len(prob.pursuers) < 1:
        raise ZenswarmError(f"{scenario}: needs at least the active pursuer")
    P, G, E = prob.pursuers[0], prob.pursuers[1:], prob.evader.position
    sub = re_.simulate_suboptimal(E, P, G, pursuer_speed, evader_speed, prob.capture_radius)
    settings = re_.CollocationSettings(nodes=prob.nodes)
    with Progress("games relay-evasion (SLSQP)", settings.maxiter, " iterations") as progress:
        opt = re_.optimal_evasion(E, P, G, pursuer_speed, evader_speed, prob.capture_radius, settings, guess=sub,
                                  progress=progress)
    result = {"time_to_capture_optimal": opt.time_to_capture, "time_to_capture_suboptimal": sub.time_to_capture,
              "relative_difference": (opt.time_to_capture - sub.time_to_capture) / opt.time_to_capture,
              "max_constraint_violation_optimal": opt.max_violation}
    if plot:
        from zenswarm.games.plots import relay_evasion_figure

        relay_evasion_figure(prob.pursuers, sub, opt, plot)
    emit(result, as_json)


@games.command("zvd")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False), required=True,
              help="TOML: [wind], [target], [pursuers], [sim] (see games/data/zvd_report.toml).")
@click.option("--rebuild", is_flag=True, help="Rebuild the diagram every step instead of Algorithm 1.")
@click.option("--all-singles", is_flag=True, help="Also let every pursuer chase alone (one run each).")
@json_option
@plot_option
def zvd_command(scenario, rebuild, all_singles, as_json, plot):
    """Relay pursuit with Zermelo-Voronoi assignment; indices are 0-based positions in the file."""
    from zenswarm.games.problems import load_zvd_problem
    from zenswarm.games.relay import RelaySettings, simulate_relay

    prob = load_zvd_problem(scenario)
    settings = RelaySettings(prob.sim.dt, prob.sim.t_max, prob.sim.capture_radius, prob.pursuers.idle,
                             incremental=not rebuild)
    args = (prob.pursuers.positions, prob.target.position, prob.target.velocity, prob.wind_model(),
            prob.pursuers.airspeed, settings)
    relay = simulate_relay(*args)
    first = relay.active_sequence[0]
    alone = simulate_relay(*args, single=first)
    result = {"active_sequence": relay.active_sequence, "switch_times": relay.switch_times,
              "capture_time": relay.capture_time, "single_pursuer_capture_time": alone.capture_time,
              "single_pursuer": first, "capturer": relay.capturer}
    if all_singles:
        result["single_pursuer_capture_times"] = [
            alone.capture_time if i == first else simulate_relay(*args, single=i).capture_time
            for i in range(len(prob.pursuers.positions))]
    if plot:
        from zenswarm.games.plots import zvd_figure

        zvd_figure(prob, relay, plot)
    emit(result, as_json)


# the flow-field commands (flow-bup, flow-barrier) register themselves on this group
import zenswarm.cli.games_flow  # noqa: F401,E402
