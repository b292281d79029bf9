"""Regenerate the figures and numbers of docs/control.md (not run by CI).

    python benchmarks/control_figures.py [OUTDIR]     # default docs/img
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np


def main(outdir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from zenswarm.control.ddp.continuous import solve_continuous
    from zenswarm.control.ddp.discrete import solve_discrete
    from zenswarm.control.ddp.plots import plot_ddp
    from zenswarm.control.ddp.problem import discretize
    from zenswarm.control.ddp.settings import DDPSettings, iterations_to_converge
    from zenswarm.control.ddp.systems.pendulum import pendulum
    from zenswarm.control.ddp.systems.quadrotor import quadrotor
    from zenswarm.control.fbsde.examples import lqr_coefficients, report_linear
    from zenswarm.control.fbsde.plots import plot_lsmc, plot_value

    outdir.mkdir(parents=True, exist_ok=True)
    p = pendulum()
    runs = {"discrete": solve_discrete(discretize(p), DDPSettings(max_iterations=30)),
            "continuous": solve_continuous(p, DDPSettings(max_iterations=30))}
    plot_ddp(runs, outdir / "control_pendulum.png", ["theta", "theta_dot"], None,
             "Inverted pendulum, conflicting controls (report Fig. 28)")
    print("pendulum: iterations to converge at relative tolerance")
    for name, r in runs.items():
        print(f"  {name:10s} costs {np.round(r.costs, 5).tolist()}")
        print("   ", {tol: iterations_to_converge(r.costs, tol) for tol in (1e-2, 1e-3, 1e-4, 1e-6)})
    print(f"  max |x_discrete - x_continuous| = {np.abs(runs['discrete'].xs - runs['continuous'].xs).max():.4f}")

    q = quadrotor()
    t0 = time.perf_counter()
    rq = solve_continuous(q, DDPSettings(max_iterations=50))
    print(f"quadrotor continuous: {rq.iterations} iterations in {time.perf_counter() - t0:.1f} s, "
          f"cost {rq.costs[0]:.1f} -> {rq.costs[-1]:.3f}; final pitch {rq.xs[-1, 4]:.4f} "
          f"(2 pi = {2 * math.pi:.4f}), final position {np.round(rq.xs[-1, :3], 4).tolist()}")
    print("   ", {tol: iterations_to_converge(rq.costs, tol) for tol in (1e-2, 1e-3, 1e-4, 1e-6)})
    plot_ddp({"continuous": rq}, outdir / "control_quadrotor.png", ["x", "y", "z", "phi", "theta", "psi"],
             q.meta["target"], "Quadrotor pitch flip, conflicting controls (report Fig. 29)")

    for Q in (50_000.0, 5.0):
        r = report_linear(Q)
        plot_lsmc(r, outdir / f"control_fbsde_q{int(Q)}.png", lqr_coefficients(r.ts),
                  f"dx = (0.2x + u + 0.5xv)dt + 0.5dW, Q = {Q:g}, 2000 paths, dt = 0.004 (Figs. 30-31)")
    rn = report_linear(5.0, nonlinear=True, passes=3)
    plot_value(rn, outdir / "control_fbsde_nonlinear.png",
               "dx = (4 cos x + u + 0.5xv)dt + 0.5dW, Q = 5 (Fig. 32), 3 importance-sampled passes")
    single = [report_linear(5.0, nonlinear=True, seed=s).value_at_x0 for s in range(6)]
    triple = []
    for s in range(6):
        try:
            triple.append(round(report_linear(5.0, nonlinear=True, seed=s, passes=3).value_at_x0, 3))
        except Exception as exc:  # the state-dependent adversary can make a pass diverge
            triple.append(f"seed {s}: {exc}")
    print(f"nonlinear (state-dependent adversary, Q = 5) V(0, 1): 1 pass {np.round(single, 2).tolist()}, "
          f"3 passes {triple}")
    from zenswarm.control.fbsde.bases import make_basis
    from zenswarm.control.fbsde.game import scalar_linear_game
    from zenswarm.control.fbsde.lsmc import LSMCSettings, solve_lsmc_iterated
    from zenswarm.control.fbsde.reference import cole_hopf_value

    additive = scalar_linear_game(4.0, 1.0, 0.5, 0.5, 2.0, 5.0, 40.0, drift=lambda t, x: 4.0 * np.cos(x))
    vals = np.array([[r.value_at_x0 for r in solve_lsmc_iterated(additive, [1.0], make_basis("poly", 1, 2),
                                                                  LSMCSettings(seed=s), 3)] for s in range(6)])
    pde = cole_hopf_value(lambda x: 4.0 * np.cos(x), 0.5, 0.45, lambda x: 40.0 * x**2, 1.0, 1.0)
    print(f"nonlinear additive adversary (Q = 5): PDE (Cole-Hopf) {pde:.4f}; per pass mean "
          f"{np.round(vals.mean(0), 3).tolist()} sd {np.round(vals.std(0, ddof=1), 3).tolist()} (6 seeds, 2000 paths, dt 0.004)")

    Qs = [5, 50, 500, 5000, 50_000]
    ts = np.linspace(0, 1, 251)
    lqr = lqr_coefficients(ts)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    print("Q sweep (state-dependent adversary, 2000 paths, 8 seeds): V(0,1) mean +- sd, LQR", lqr[0].sum())
    for Q in Qs:
        vals = [report_linear(float(Q), seed=s).value_at_x0 for s in range(8)]
        spread = [report_linear(float(Q), seed=s, x0_spread=0.5).alphas[125] for s in range(8)]
        print(f"  Q = {Q:6d}: V = {np.mean(vals):.3f} +- {np.std(vals, ddof=1):.3f};  "
              f"alpha(0.5) with spread 0.5 = {np.round(np.mean(spread, 0), 3).tolist()} (LQR {np.round(lqr[125], 3).tolist()})")
        ax.errorbar(Q, np.mean(vals), yerr=np.std(vals, ddof=1), fmt="o", color="tab:blue")
    ax.axhline(lqr[0].sum(), color="k", ls="--", label="LQR V(0, 1)")
    ax.set(xscale="log", xlabel="Q (maximiser weight)", ylabel="V(0, 1)", title="LSMC value vs Q (8 seeds, +- 1 sd)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(outdir / "control_fbsde_q_sweep.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"))
