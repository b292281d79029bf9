"""Figure for docs/uav.md: the section-3.4 scenario's offline relay and single-pursuer runs with the
Zermelo-Voronoi cells at t = 0 (bridge/pursuit_offline.py, games/zvd.py).

    python benchmarks/mavlink_figure.py docs/img/pursuit_wind.png
"""

from __future__ import annotations

import sys

import numpy as np


def main(out: str) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from zenswarm.bridge.pursuit_offline import relay_pursuit
    from zenswarm.bridge.pursuit_view import pursuit_frame
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.wind import wind_from_dict

    s = load_scenario("scenarios/pursuit_wind.toml")
    wind, P, e = wind_from_dict(s.wind), s.initial_positions(), s.evader
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), sharey=True)
    for ax, single, title in ((axes[0], None, "relay"), (axes[1], 11, "single pursuer 11")):
        r = relay_pursuit(P, e.start, e.velocity, wind, 1.0, s.pursuit.capture_radius_m, single=single, trace=True)
        f = pursuit_frame(list(range(len(P))), P, [r["active_sequence"][0]], e.start, wind, 0.0, 1.0, (-9, 9, -9, 9))
        for c in f.cells:
            if len(c):
                ax.plot(*np.vstack([c, c[:1]]).T, color="#28c8ff", lw=0.7)
        paths = r["pursuers_path"]
        for i in range(len(P)):
            moved = np.ptp(paths[:, i], axis=0).max() > 1e-9
            ax.plot(*paths[:, i].T, color="#ff7a00" if moved else "0.6", lw=1.5)
            ax.annotate(str(i), P[i], fontsize=8, xytext=(3, 3), textcoords="offset points")
        ax.scatter(*P.T, s=18, color="0.3", zorder=3)
        ax.plot(*r["target_path"].T, color="green", lw=1.5, label="target")
        ax.quiver([-7.5], [7.5], *wind.at(0.0), color="k", scale=3, width=0.006)
        ax.set_title(f"{title}: capture {r['capture_time_s']:.2f} s, active {r['active_sequence']}")
        ax.set_aspect("equal")
        ax.set_xlim(-9, 9)
        ax.set_ylim(-9, 9)
    axes[0].legend(loc="lower right")
    fig.suptitle("Zermelo relay pursuit, w(t) = [-0.2 - 0.2 cos t, 0.3] (arrow: w(0)); ZVD cells at t = 0")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/img/pursuit_wind.png"))
