"""Optimal versus suboptimal relay evader on random cases (report claim: always within 5 %).

Run: python benchmarks/games_relay_evasion.py [--cases 12] [--seed 2] [--nodes 30]
Active pursuer at the origin, evader at (1, 0), one guard ahead (so the cell constraint binds)
and one to the side; pursuer speed 1, evader speed uniform in (0.55, 0.9). Cases where the
suboptimal evader is cornered between two guards (its constraint cannot be kept) are skipped
and counted.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from zenswarm.games import relay_evasion as RE


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--nodes", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"numpy {np.__version__}, load average {os.getloadavg()[0]:.2f}, seed {args.seed}, "
          f"{args.nodes} Hermite-Simpson intervals, capture radius 0.05")
    print(f"{'v/u':>5} {'guards':>34} {'t_sub':>8} {'t_opt':>8} {'delta':>7} {'viol':>8} {'s':>6}")
    deltas, cornered = [], 0
    for _ in range(args.cases):
        v = float(rng.uniform(0.55, 0.9))
        G = [[rng.uniform(1.8, 3), rng.uniform(-0.6, 0.6)],
             [rng.uniform(0, 2.5), rng.choice([-1, 1]) * rng.uniform(1.2, 2.5)]]
        sub = RE.simulate_suboptimal([1.0, 0.0], [0.0, 0.0], G, 1.0, v)
        if sub.max_violation > 1e-3:
            cornered += 1
            continue
        t0 = time.perf_counter()
        opt = RE.optimal_evasion([1.0, 0.0], [0.0, 0.0], G, 1.0, v, guess=sub,
                                 settings=RE.CollocationSettings(nodes=args.nodes))
        d = (opt.time_to_capture - sub.time_to_capture) / opt.time_to_capture
        deltas.append(d)
        g = str(np.round(G, 2).tolist())
        print(f"{v:5.2f} {g:>34} {sub.time_to_capture:8.4f} {opt.time_to_capture:8.4f} {100 * d:6.2f}% "
              f"{opt.max_violation:8.1e} {time.perf_counter() - t0:6.1f}")
    deltas = np.array(deltas)
    print(f"{len(deltas)} cases ({cornered} cornered, skipped): delta mean {100 * deltas.mean():.2f}%, "
          f"max {100 * deltas.max():.2f}%, above 5%: {int(np.sum(deltas > 0.05))}, "
          f"optimal never worse: {bool(np.all(deltas >= -1e-9))}")


if __name__ == "__main__":
    main()
