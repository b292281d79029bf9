"""The report's three affine-flow cases (section 3.3) as runnable examples with their figures.

    python -m zenswarm.games.flow_examples docs/img        # writes flow_<case>.png, prints the BUP

Each case: l = 0.1, v_P = 1, v_E = 0.9, the report's A and the report's initial positions for the
inertial play; ``EXAMPLES[name]`` holds the plot extent and barrier length used for the figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

from zenswarm.games.flow_game import report_case, terminal_surface

#: case -> (pursuer start, evader start, tau_max for barriers, plot half-width, value-map t_max)
EXAMPLES = {
    "center": ((-0.524, 0.336), (-0.764, 0.337), 1.5, 0.6, 1.2),
    "unstable-spiral": ((-0.230, 0.579), (-0.20, 0.683), 2.0, 0.25, 2.0),
    "saddle": ((1.265, -1.165), (0.951, -0.852), 1.5, 0.8, 1.0),
}


def run(name: str, out_dir: Path, n: int = 121) -> dict:
    from zenswarm.games import flow_plot
    from zenswarm.games.flow_value import play, value_map

    game = report_case(name)
    p0, e0, tau_max, extent, t_value = EXAMPLES[name]
    vm = value_map(game, extent, n, t_value)
    pl = play(game, p0, e0)
    out = Path(out_dir) / f"flow_{name}.png"
    flow_plot.figure(game, out, tau_max, extent, vm, pl, f"case {name}: A = {game.A.tolist()}")
    ts = terminal_surface(game)
    return {"case": name, "sigma": ts.sigma, "zeta": ts.zeta, "bup": ts.bup, "time_to_capture": pl.tau,
            "figure": str(out)}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out_dir = Path(argv[0] if argv else ".")
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in EXAMPLES:
        r = run(name, out_dir)
        print(f"{r['case']}: sigma={r['sigma']:.4f} zeta={r['zeta']:.4f} bup={[round(s, 4) for s in r['bup']]} "
              f"play T={r['time_to_capture']:.4f} s -> {r['figure']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
