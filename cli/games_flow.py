"""``zenswarm games flow-bup`` / ``flow-barrier``: the affine-flow game of report section 3.3.

    zenswarm games flow-bup --A 0,10,-5,0 --capture-radius 0.1 --pursuer-speed 1 --evader-speed 0.9 --json
    zenswarm games flow-barrier --A 1,2,2,1 --capture-radius 0.1 --pursuer-speed 1 --evader-speed 0.9 --plot b.png

flow-bup JSON: sigma, zeta, theta, usable ("all"/"none"/"partial"), bup (s_i in [0, 2 pi), sorted),
bup_report_order (s_1..s_4 as the report labels them). flow-barrier JSON: barriers (one per BUP
point: s, valid, reason, tau, points), closed_form_vs_integrated (max distance), plus the flow-bup keys.
Registered onto games1's ``games`` group by the import line at the bottom of cli/games.py.
"""

from __future__ import annotations

import click

from zenswarm.cli.common import emit, json_option, plot_option
from zenswarm.cli.games import games
from zenswarm.core.errors import ZenswarmError


def _matrix(ctx, param, value):
    try:
        parts = [float(v) for v in value.split(",")]
    except ValueError:
        raise click.BadParameter(f"expected a11,a12,a21,a22 as four numbers, got {value!r}") from None
    if len(parts) != 4:
        raise click.BadParameter(f"expected a11,a12,a21,a22 (four numbers), got {len(parts)}")
    return [[parts[0], parts[1]], [parts[2], parts[3]]]


def _game_options(f):
    f = click.option("--evader-speed", "ve", type=float, default=0.9, show_default=True, help="v_E")(f)
    f = click.option("--pursuer-speed", "vp", type=float, default=1.0, show_default=True, help="v_P (> v_E)")(f)
    f = click.option("--capture-radius", "radius", type=float, default=0.1, show_default=True, help="l")(f)
    f = click.option("--A", "A", required=True, callback=_matrix, help="Flow matrix a11,a12,a21,a22 (w = A x).")(f)
    return f


def _bup(game):
    from zenswarm.games.flow_game import terminal_surface

    ts = terminal_surface(game)
    return {"sigma": ts.sigma, "zeta": ts.zeta, "theta": ts.theta, "usable": ts.usable, "bup": sorted(ts.bup),
            "bup_report_order": list(ts.bup)}


def _game(A, radius, vp, ve):
    from zenswarm.games.flow_game import FlowGame

    return FlowGame(A, capture_radius=radius, pursuer_speed=vp, evader_speed=ve)


@games.command("flow-bup")
@_game_options
@json_option
def flow_bup(A, radius, vp, ve, as_json):
    """Usable part of the terminal circle and its boundary points (eqs. 94-98)."""
    out = _bup(_game(A, radius, vp, ve))
    human = (f"sigma = {out['sigma']:.4f}, zeta = {out['zeta']:.4f}, theta = {out['theta']:.4f}\n"
             f"usable part: {out['usable']}\n"
             + (f"BUP s_1..s_4 (report order): {', '.join(f'{s:.4f}' for s in out['bup_report_order'])}"
                if out["bup"] else "BUP: none"))
    emit(out, as_json, human)


@games.command("flow-barrier")
@_game_options
@click.option("--tau-max", type=float, default=1.5, show_default=True, help="Retrograde time of each barrier.")
@click.option("--points", type=click.IntRange(min=11), default=401, show_default=True, help="Samples per barrier.")
@click.option("--extent", type=float, default=None, help="Plot half-width (default: fit the barriers).")
@json_option
@plot_option
def flow_barrier(A, radius, vp, ve, tau_max, points, extent, as_json, plot):
    """Barriers from the BUP points, closed form (101)-(102) checked against solve_ivp of (99)."""
    import numpy as np

    from zenswarm.games.flow_barrier import barriers

    if not tau_max > 0:
        raise ZenswarmError(f"--tau-max must be > 0, got {tau_max}")
    game = _game(A, radius, vp, ve)
    out = _bup(game)
    closed = barriers(game, tau_max, "closed-form", points)
    numeric = barriers(game, tau_max, "integrated", points)
    gap = max((float(np.abs(a.points - b.points[: len(a.points)]).max()) for a, b in zip(closed, numeric)
               if len(b.points) >= len(a.points)), default=0.0)
    out["barriers"] = [{"s": b.s, "valid": b.valid, "reason": b.reason, "tau": b.taus.tolist(),
                        "points": b.points.tolist()} for b in closed]
    out["closed_form_vs_integrated"] = gap
    if plot is not None:
        from zenswarm.games.flow_plot import figure

        reach = max([float(np.abs(b.points).max()) for b in closed] + [2 * radius])
        figure(game, plot, tau_max, extent or 1.1 * reach, title=f"A = {game.A.tolist()}")
    human = "\n".join(
        [f"usable part: {out['usable']}"]
        + [f"P{k + 1} s = {b['s']:.4f}: {'barrier' if b['valid'] else 'discarded'} ({b['reason']})"
           for k, b in enumerate(out["barriers"])]
        + [f"closed form vs integrated: max distance {gap:.2e}"] + ([f"figure: {plot}"] if plot else []))
    emit(out, as_json, human)
