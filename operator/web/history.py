"""The console's look back: the run's recent past, kept compactly, and the scene at any moment of it.

A live console records one ``Snapshot`` per ``every_s`` of sim time (robots' ids and positions as
small numpy arrays, the centroid error when known) for the last ``span_s`` (10 minutes at 5 Hz by
default: 3,000 snapshots, 5 MB at 200 robots), and every density version it has seen with who made
the edit. The heavy parts of a scene (cells, heat map, contours) are not stored: ``scene_at``
recomputes them for the moment asked, which costs one scene (``scene.py``, tens of milliseconds)
whatever the span. A recorded run (``replay.py``) fills the same ``History`` from its file.

    >>> import numpy as np
    >>> from zenswarm.core.density import Density
    >>> h = History(Density(1.0), span_s=1.0, every_s=0.2)
    >>> [h.record(t, [0, 1], [[0.2, 0.5], [0.8, t / 10]]) for t in (0.0, 0.1, 0.2, 0.4)]
    [True, False, True, True]
    >>> h.span(), h.at(0.3).t, h.at(0.3).xy[1].tolist()
    ((0.0, 0.4), 0.2, [0.800000011920929, 0.019999999552965164])
    >>> [h.record(t, [0], [[0.5, 0.5]]) for t in (0.6, 0.8, 1.0, 1.2)][-1], h.span()    # older than 1 s: gone
    (True, (0.2, 1.2))
    >>> h.record(0.0, [0], [[0.5, 0.5]]), h.span()           # the clock went back: a new run
    (True, (0.0, 0.0))
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from zenswarm.core import wire
from zenswarm.core.density import Density
from zenswarm.simworld.density_keeper import pick

SPAN_S = 600.0      # the "at least the last 10 minutes"
EVERY_S = 0.2       # at 5 Hz
TRAIL_S = 15.0      # a trail drawn behind each robot at a past moment
CHART_POINTS = 600  # centroid-error samples on the page's chart


@dataclass(frozen=True, eq=False)
class Snapshot:
    t: float
    ids: np.ndarray           # (n,) int32
    xy: np.ndarray            # (n, 2) float32: a tenth of a millimetre in a 1 km domain
    error: float | None = None


class History:
    def __init__(self, density: Density, span_s: float = SPAN_S, every_s: float = EVERY_S):
        self.span_s, self.every_s = span_s, every_s
        self.snaps: deque[Snapshot] = deque()
        self.times: deque[float] = deque()
        self.states: dict[int, wire.DensityState] = {0: wire.DensityState(version=0, t_effective_s=0.0,
                                                                          density=density.to_dict())}
        self.densities: dict[int, Density] = {0: density}
        self.errors: deque[tuple[float, float]] = deque()   # (t, centroid error) as the live view computed it

    # ---- recording -------------------------------------------------------------------------------
    def record(self, t: float, ids, xy, error: float | None = None) -> bool:
        """Keep the robots at sim time t if ``every_s`` has passed since the last snapshot; a clock
        that goes back starts the history again (a restarted world). True if kept."""
        if self.times and t < self.times[-1] - 1e-9:
            self.snaps.clear(), self.times.clear(), self.errors.clear()
        elif self.times and t - self.times[-1] < self.every_s - 1e-9:
            return False
        self.snaps.append(Snapshot(float(t), np.asarray(ids, dtype=np.int32),
                                   np.asarray(xy, dtype=np.float32).reshape(-1, 2), error))
        self.times.append(float(t))
        while self.times[0] < t - self.span_s - 1e-9:
            self.snaps.popleft(), self.times.popleft()
        while self.errors and self.errors[0][0] < t - self.span_s - 1e-9:
            self.errors.popleft()
        return True

    def record_error(self, t: float, error: float) -> None:
        if not self.errors or t > self.errors[-1][0]:
            self.errors.append((round(t, 3), round(error, 5)))

    def add_state(self, state: wire.DensityState, density: Density) -> None:
        """A density version as the holder published it (a repeat replaces the scenario's version 0)."""
        self.states[state.version] = state
        self.densities[state.version] = density

    # ---- looking back ----------------------------------------------------------------------------
    def span(self) -> tuple[float, float] | None:
        return (self.times[0], self.times[-1]) if self.times else None

    def at(self, t: float) -> Snapshot | None:
        """The last snapshot at or before t (the first one before the history starts)."""
        if not self.times:
            return None
        k = bisect.bisect_right(self.times, t + 1e-9) - 1
        return self.snaps[max(k, 0)]

    def trails(self, t: float, trail_s: float = TRAIL_S) -> dict[str, list]:
        """Each robot's path over the trail_s before t, as the live trails: {"id": [[x, y], ...]}."""
        lo = bisect.bisect_left(self.times, t - trail_s)
        hi = bisect.bisect_right(self.times, t + 1e-9)
        out: dict[str, list] = {}
        for k in range(lo, hi):
            s = self.snaps[k]
            for i, p in zip(s.ids.tolist(), np.round(s.xy.astype(float), 4).tolist()):
                out.setdefault(str(i), []).append(p)
        return out

    def density_at(self, t: float) -> tuple[wire.DensityState, Density]:
        state = pick(list(self.states.values()), t)
        return state, self.densities[state.version]

    def edits(self, t: float | None = None) -> list[dict]:
        """The density edits seen (newest first), up to sim time t if given: version, in force from,
        what was done to which component (``op``, ``name``) and by whom (``author``)."""
        out = [edit_row(s) for v, s in sorted(self.states.items(), reverse=True) if v > 0
               and (t is None or s.t_effective_s <= t + 1e-9)]
        return out

    def last_authors(self, t: float) -> dict[str, str]:
        """Who last edited each component, as of sim time t."""
        out: dict[str, str] = {}
        for row in reversed(self.edits(t)):
            if row["name"]:
                out[row["name"]] = row["author"]
        return out

    def error_series(self, t: float, last: int = CHART_POINTS) -> list[tuple[float, float]]:
        """The centroid error's last ``last`` samples up to sim time t (the page's chart)."""
        k = bisect.bisect_right(self.errors, (t + 1e-9, math.inf))
        return [self.errors[j] for j in range(max(k - last, 0), k)]

    def frozen(self) -> History:
        """A copy to read outside the lock while recording goes on (snapshots are never changed)."""
        h = History.__new__(History)
        h.span_s, h.every_s = self.span_s, self.every_s
        h.snaps, h.times, h.errors = deque(self.snaps), deque(self.times), deque(self.errors)
        h.states, h.densities = dict(self.states), dict(self.densities)
        return h


def edit_row(s: wire.DensityState) -> dict:
    return {"version": s.version, "t": s.t_effective_s, "op": s.op, "name": s.name, "author": s.author}


def components_by(density: Density, t: float, authors: dict[str, str]) -> list[dict]:
    """``scene.components`` with ``by``: who last edited each one ("" for the scenario's own)."""
    from zenswarm.operator.web import scene

    return [{**c, "by": authors.get(c["name"], "")} for c in scene.components(density, t)]


def state_at(world, history: History, t: float) -> dict:
    """``GET /api/state`` as it was at sim time t (the last snapshot at or before t)."""
    snap = history.at(t)
    t = snap.t if snap is not None else t
    state, density = history.density_at(t)
    ids = snap.ids.tolist() if snap is not None else []
    xy = np.round(snap.xy.astype(float), 4).tolist() if snap is not None else []
    return {"t": t, "kind": world.kind.replace("_", "-"),       # /api/state's spelling
            "robots": [{"id": i, "x": x, "y": y} for i, (x, y) in zip(ids, xy)],
            "density": components_by(density, t, history.last_authors(t)), "density_floor": density.floor,
            "density_version": state.version, "density_latest_version": state.version,   # nothing pending then
            "density_latest_from_t": state.t_effective_s, "alive": {}}


def scene_at(world, history: History, t: float, swarm: str, replay: bool = False, author: str | None = None) -> dict:
    """The scene as it was at sim time t: the robots of the last snapshot at or before t, the
    density version then in force, trails, the edits made until then, and the cells and heat map
    recomputed for that moment; the same keys as a live scene (``live.py``), ``state.t`` the
    snapshot's time. ``author`` is the asking console's own (its edits are marked as its own)."""
    from zenswarm.operator.web import scene

    st = state_at(world, history, t)
    t = st["t"]
    ids, xy = [r["id"] for r in st["robots"]], [(r["x"], r["y"]) for r in st["robots"]]
    _, density = history.density_at(t)
    xmin, xmax, ymin, ymax = scene.window(world.domain)
    out = {"state": st, "trails": history.trails(t), "edits": history.edits(t)[:EDITS_SHOWN],
           "world": {"kind": world.kind, "domain": np.round(world.domain, 4).tolist(),
                     "window": [xmin, xmax, ymin, ymax], "swarm": swarm, "author": author},
           "timeline": timeline(history, replay, at=t)}
    if world.kind == "coverage":
        cov = scene.coverage_scene(world.domain, ids, xy, density, t)
        cov["history"] = history.error_series(t)
        out["coverage"] = cov
    return out


EDITS_SHOWN = 50


def timeline(history: History, replay: bool, at: float | None = None) -> dict:
    """What the page's scrubber spans: the history's first and last moments, whether this is a
    recorded run, and (for a past scene) the moment shown."""
    span = history.span() or (0.0, 0.0)
    return {"from": span[0], "to": span[1], "replay": replay, "at": at}
