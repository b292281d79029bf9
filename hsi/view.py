"""The live view of a leader-follower run in Rerun: graph, marks, M~ over time, best push, force.

An adapter: rerun is imported only here, inside the functions, so the laws never depend on it.
``log_tick`` is what a live viewer calls per tick; ``save_recording`` writes a whole in-process
run to an ``.rrd`` file (open it with ``rerun FILE.rrd``).
"""

from __future__ import annotations

import numpy as np


def log_tick(rec, t: float, positions, settings, fb) -> None:
    """One tick: robots (leader red), edges, marks, M~ and |F| scalars, best-push and force arrows."""
    import rerun as rr

    x = np.asarray(positions, dtype=float)
    leader = settings.leaders[0]
    rec.set_time("sim", duration=float(t))
    colors = [(220, 60, 40) if i in settings.leaders else (40, 90, 200) for i in range(len(x))]
    rec.log("team/robots", rr.Points2D(x, radii=0.03, colors=colors, labels=[str(i) for i in range(len(x))]))
    rec.log("team/edges", rr.LineStrips2D([[x[i], x[j]] for i, j in settings.edges], colors=(30, 30, 30)))
    rec.log("team/marks", rr.Points2D(np.asarray(settings.marks), radii=settings.mark_radius_m,
                                      colors=(40, 170, 60)))
    best = 0.2 * np.asarray(fb.best[:2])
    rec.log("team/best_push", rr.Arrows2D(origins=[x[leader], x[leader]], vectors=[best, -best],
                                          colors=(40, 170, 60)))
    # the force, drawn at the leader in world axes (device x -> world x, device z -> world y), 10 m per m
    rec.log("team/force", rr.Arrows2D(origins=[x[leader]], vectors=[[10 * fb.force[0], 10 * fb.force[2]]],
                                      colors=(240, 150, 20)))
    if fb.m is not None:
        rec.log("plots/M_tilde", rr.Scalars(fb.m))
    rec.log("plots/force", rr.Scalars(float(np.hypot(fb.force[0], fb.force[2]))))


def save_recording(trace, settings, path) -> None:
    """Write an in-process run (``loop.Trace``) to ``path`` (.rrd)."""
    import rerun as rr

    from zenswarm.hsi.feedback import Feedback

    settings = settings.resolved()
    rec = rr.RecordingStream("zenswarm_hsi")
    rec.save(str(path))
    for k, t in enumerate(trace.t):
        fb = Feedback(trace.m[k], 0.0, trace.force[k], trace.best[k], 0.0, 0.0)
        log_tick(rec, t, trace.positions[k], settings, fb)
    rec.flush()
