"""``zenswarm console --replay RUN.json|RUN.mcap``: a recorded run on the console's page.

A run's summary (``zenswarm launch ... --summary RUN.json``) holds every robot's position at each
sample (``tracks``, every ``[launch] sample_every_s`` of sim time, 0.25 s by default), the domain,
every density version with its edit and author (``density_states``) and the centroid error series.
That is what a replay shows: robots, trails, cells and heat map recomputed for the moment, the
density and the edit log as they were, the error chart. A summary holds no headings, no haptic
forces and no UAV telemetry (pursuit summaries have no tracks), so leader-follower runs replay as
robots and density only, and pursuit runs not at all.

A recording (``zenswarm launch ... --record RUN.mcap``, ``runtime/records.py``) holds every bus
message: every frame (the replay keeps each one), every density version as the holder published it
(with its author), and in its metadata the domain and the initial density. The centroid error is
not on the bus: a recording's chart fills as scenes are computed (each scene has its own error).

``Replay`` answers the server as ``Live`` does (``state``, ``scene_at``, the event stream's one
scene); the page moves the playhead (play, pause, speed, scrub) and asks ``GET /api/scene?t=``.

    >>> import json, pathlib, tempfile
    >>> run = {"domain": [[0, 0], [1, 0], [1, 1], [0, 1]], "t": [0.0, 0.5], "centroid_error": [0.3, 0.2],
    ...        "tracks": {"t": [0.0, 0.5], "xy": [[[0.2, 0.2], [0.8, 0.8]], [[0.3, 0.3], None]]},
    ...        "density_states": [{"version": 0, "t_effective_s": 0.0, "density": {"floor": 1.0}},
    ...                           {"version": 1, "t_effective_s": 0.4, "density": {"floor": 2.0},
    ...                            "op": "set", "name": "", "author": "operator:ann@hq"}]}
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.json"; _ = path.write_text(json.dumps(run))
    >>> world, h = load_summary(path)
    >>> world.kind, h.span(), h.at(0.5).ids.tolist(), h.density_at(0.45)[0].version, h.edits()[0]["author"]
    ('coverage', (0.0, 0.5), [0], 1, 'operator:ann@hq')
    >>> load_summary(path.with_name("nosuch.json"))
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --replay: cannot read ...nosuch.json: No such file or directory
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.operator.web.history import History, scene_at, state_at


def load_recording(path: str | Path):
    """(World, History) of an MCAP recording."""
    from zenswarm.operator.web.live import World
    from zenswarm.runtime import records

    try:
        meta = records.read_metadata(Path(path))
        density = Density.from_dict(meta["density"])
        domain = np.asarray(meta["domain"], dtype=float)
    except OSError as exc:
        raise ZenswarmError(f"--replay: cannot read {path}: {exc.strerror}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise ZenswarmError(f"--replay: {path} holds no run metadata (domain, density): {exc}") from None
    history = History(density, span_s=float("inf"), every_s=0.0)
    kind = "coverage"
    swarm = str(meta.get("swarm", ""))
    wanted = {keys.sim_frame(swarm), keys.density_state(swarm), keys.haptic_force(swarm)}
    # only these keys' messages are decoded: the agents' states and commands are most of a recording
    for m in (s.message() for s in records.read_samples(Path(path)) if s.key in wanted):
        if isinstance(m, wire.Frame):
            history.record(m.t_s, m.ids, np.column_stack([m.x_m, m.y_m]) if m.ids else np.empty((0, 2)))
        elif isinstance(m, wire.DensityState):
            try:
                history.add_state(m, Density.from_dict(m.density))
            except (ZenswarmError, ValueError):
                continue
        elif isinstance(m, wire.HapticForce):
            kind = "leader_follower"
    if history.span() is None:
        raise ZenswarmError(f"--replay: {path} holds no robot frames (a pursuit run's recording?)")
    return World(kind, domain, density), history


def load_summary(path: str | Path):
    """(World, History) of a launch summary; a file that is not one is a ZenswarmError naming why."""
    from zenswarm.operator.web.live import World

    try:
        run = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ZenswarmError(f"--replay: cannot read {path}: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ZenswarmError(f"--replay: {path} is not JSON: {exc}") from None
    if not isinstance(run, dict) or not isinstance(run.get("tracks"), dict) or "density_states" not in run:
        raise ZenswarmError(f"--replay: {path} is not a launch summary with robot tracks "
                            "(zenswarm launch SCENARIO --summary RUN.json; pursuit summaries have none)")
    try:
        states = [wire.DensityState(**s) for s in run["density_states"]]
        densities = {s.version: Density.from_dict(s.density) for s in states}
        domain = np.asarray(run["domain"], dtype=float)
        history = History(densities[0], span_s=float("inf"), every_s=0.0)
        for s in states:
            history.add_state(s, densities[s.version])
        for t, row in zip(run["tracks"]["t"], run["tracks"]["xy"]):
            ids = [i for i, p in enumerate(row) if p is not None]
            history.record(float(t), ids, [row[i] for i in ids] if ids else np.empty((0, 2)))
        for t, e in zip(run.get("t", []), run.get("centroid_error", [])):
            if e is not None and np.isfinite(e):
                history.record_error(float(t), float(e))
    except (KeyError, TypeError, ValueError, ZenswarmError) as exc:
        raise ZenswarmError(f"--replay: {path}: a malformed summary ({type(exc).__name__}: {exc})") from None
    kind = "leader_follower" if "hsi" in run else "coverage"
    return World(kind, domain, densities[0]), history


class Replay:
    """A recorded run, served like a live one (no edits, no leader)."""

    replay = True
    client = None

    def __init__(self, world, history: History, name: str = "replay"):
        self.world, self.past, self.swarm = world, history, name
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        span = history.span() or (0.0, 0.0)
        first = scene_at(world, history, span[0], name, replay=True)   # the page opens at the start
        self.scene_bytes = json.dumps(first, separators=(",", ":"), allow_nan=False).encode()
        self.scene_seq = 1

    @staticmethod
    def open(path: str | Path) -> Replay:
        world, history = (load_recording if Path(path).suffix == ".mcap" else load_summary)(path)
        return Replay(world, history, Path(path).stem)

    def sim_time(self) -> float | None:
        span = self.past.span()
        return span[1] if span else None

    def state(self) -> dict:
        return state_at(self.world, self.past, self.sim_time() or 0.0)

    def scene_at(self, t: float) -> dict:
        return scene_at(self.world, self.past, t, self.swarm, replay=True)

    def drive(self, x: float, z: float) -> dict:
        raise ZenswarmError("a replay has no leader to drive")

    def start(self) -> None:
        pass

    def close(self) -> None:
        pass
