"""Live view of a UAV pursuit: ZVD cells, trajectories, the active pursuer, the target, the wind.

    python -m zenswarm.bridge.pursuit_view SCENARIO --record chase.rrd [--spawn] [--endpoint E]

``pursuit_frame`` is the pure part (tested without rerun): from the pursuers' positions, the
target, the active set and the wind at chase time tau it builds the Zermelo-Voronoi cells
(``games.zvd``: the ordinary Voronoi cells mapped by Phi_t, report section 3.4) and a wind arrow.
``RerunPursuitView`` is the only code that imports rerun (style pattern 8); entities in metres,
``world/zvd``, ``world/trails``, ``world/pursuers`` (active in red), ``world/target``,
``world/wind`` on the ``sim_time`` timeline.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class PursuitFrame:
    ids: list[int]
    positions: np.ndarray  # (n, 2)
    active: list[int]
    target: np.ndarray  # (2,)
    cells: list[np.ndarray]  # closed curves, one per pursuer (may be empty)
    wind_origin: np.ndarray
    wind_vector: np.ndarray


def pursuit_frame(ids, positions, active, target, wind, tau: float, airspeed: float, window) -> PursuitFrame:
    """The view model of one instant (pure). ``window`` = (xmin, xmax, ymin, ymax)."""
    from zenswarm.games.zvd import build_zvd

    P = np.asarray(positions, dtype=float).reshape(-1, 2)
    cells = []
    if len(P) >= 3:
        zvd = build_zvd(P, wind, tau, airspeed)
        cells = [zvd.zermelo_cell(i, window, samples=120) for i in range(len(P))]
    xmin, xmax, ymin, ymax = window
    origin = np.array([xmin + 0.1 * (xmax - xmin), ymax - 0.1 * (ymax - ymin)])
    return PursuitFrame(list(ids), P, list(active), np.asarray(target, dtype=float), cells, origin,
                        np.asarray(wind.velocity(origin, tau), dtype=float))


class RerunPursuitView:
    def __init__(self, record=None, spawn: bool = False, trail: int = 200):
        import rerun as rr

        self.rr = rr
        rr.init("zenswarm-pursuit", spawn=spawn)
        if record is not None:
            rr.save(str(record))
        self.trails: dict[int, deque] = {}
        self.target_trail: deque = deque(maxlen=trail)
        self.trail = trail

    def log(self, t: float, f: PursuitFrame) -> None:
        rr = self.rr
        rr.set_time("sim_time", duration=float(t))
        for i, p in zip(f.ids, f.positions):
            self.trails.setdefault(i, deque(maxlen=self.trail)).append(p)
        self.target_trail.append(f.target)
        rr.log("world/zvd", rr.LineStrips2D([np.vstack([c, c[:1]]) for c in f.cells if len(c)],
                                            colors=[40, 200, 255], radii=0.02))
        rr.log("world/trails", rr.LineStrips2D([np.array(t) for t in self.trails.values() if len(t) > 1],
                                               colors=[255, 160, 0], radii=0.02))
        colors = [[255, 40, 40] if i in f.active else [200, 200, 200] for i in f.ids]
        rr.log("world/pursuers", rr.Points2D(f.positions, radii=0.12, colors=colors, labels=[str(i) for i in f.ids]))
        rr.log("world/target", rr.Points2D([f.target], radii=0.15, colors=[80, 255, 80]))
        if len(self.target_trail) > 1:
            rr.log("world/target_trail", rr.LineStrips2D([np.array(self.target_trail)], colors=[80, 255, 80], radii=0.02))
        rr.log("world/wind", rr.Arrows2D(origins=[f.wind_origin], vectors=[2.0 * f.wind_vector], colors=[255, 255, 255]))

    def close(self) -> None:
        self.rr.disconnect()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zenswarm.bridge.pursuit_view")
    ap.add_argument("scenario")
    ap.add_argument("--record", default=None)
    ap.add_argument("--spawn", action="store_true")
    ap.add_argument("--endpoint", default="tcp/127.0.0.1:7447")
    ap.add_argument("--swarm", default="default")
    ap.add_argument("--every", type=float, default=0.2, help="wall seconds between frames")
    ap.add_argument("--credentials", default=None, help="this process's identity folder (DIR/viewer)")
    ap.add_argument("--insecure", action="store_true", help="plain tcp, no identity")
    args = ap.parse_args(argv)
    from zenswarm.core import keys, wire
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.session import SessionOptions, open_session
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.core.wind import wind_from_dict

    scn = load_scenario(args.scenario)
    wind = wind_from_dict(scn.wind)
    poly = scn.domain_polygon()
    window = (poly[:, 0].min(), poly[:, 0].max(), poly[:, 1].min(), poly[:, 1].max())
    stop = wait_for_signal()
    lock = threading.Lock()
    states, active, target = {}, {}, {}

    def on_state(s):
        m = wire.decode(s.payload, wire.VehicleState)
        if m is not None:
            with lock:
                states[m.id] = m

    def on_claim(s):
        m = wire.decode(s.payload, wire.PursuerClaim)
        if m is not None:
            with lock:
                active[m.id] = m.active

    def on_target(s):
        m = wire.decode(s.payload, wire.TargetState)
        if m is not None:
            with lock:
                target["m"] = m

    view = RerunPursuitView(args.record, args.spawn)
    print('{"ready": true}', flush=True)
    opts = SessionOptions(args.swarm, args.endpoint, insecure=args.insecure,
                          credentials=Path(args.credentials) if args.credentials else None).as_identity("viewer")
    with open_session(opts, "client") as session:
        subs = [session.declare_subscriber(keys.uav_state(args.swarm), on_state),
                session.declare_subscriber(keys.pursuit_claim(args.swarm), on_claim),
                session.declare_subscriber(keys.target_state(args.swarm), on_target)]
        while not stop.wait(args.every):
            with lock:
                ids = sorted(states)
                tgt = target.get("m")
                if not ids or tgt is None:
                    continue
                pos = [(states[i].x_m, states[i].y_m) for i in ids]
                act = [i for i in ids if active.get(i)]
            tau = 0.0 if tgt.chase_start_s is None else max(tgt.t_s - tgt.chase_start_s, 0.0)
            try:
                frame = pursuit_frame(ids, pos, act, (tgt.x_m, tgt.y_m), wind, tau, scn.pursuit.airspeed_m_s, window)
            except Exception:  # noqa: BLE001 - a degenerate diagram must not stop the view
                continue
            view.log(tgt.t_s, frame)
        for s in subs:
            s.undeclare()
    view.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
