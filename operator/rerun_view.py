"""The Rerun adapter of the live view (the only module that imports rerun).

Entities: ``world/density`` (heat map image), ``world/contours``, ``world/cells``, ``world/trails``,
``world/robots`` (labelled points), ``world/centroids``, and the scalar series
``metrics/centroid_error`` and ``metrics/cost``, on the ``sim_time`` timeline.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from zenswarm.operator.view_model import FrameModel, PixelFrame


class RerunView:
    def __init__(self, frame: PixelFrame, record: Path | None = None, spawn: bool = False, trail: int = 60):
        import rerun as rr

        self.rr, self.frame = rr, frame
        rr.init("zenswarm", spawn=spawn)
        if record is not None:
            rr.save(str(record))
        self.trails: dict[int, deque] = {}
        self.trail_len = trail

    def frame_at(self, t: float) -> None:
        self.rr.set_time("sim_time", duration=float(t))

    def log_density(self, phi: np.ndarray, lines: list[np.ndarray]) -> None:
        rr = self.rr
        w, h = self.frame.size
        img = (255 * (phi - phi.min()) / max(float(np.ptp(phi)), 1e-12)).astype(np.uint8)
        # nearest-neighbour upscale so the image spans the domain in pixel coordinates
        ys = np.linspace(0, img.shape[0] - 1, max(h, 1)).round().astype(int)
        xs = np.linspace(0, img.shape[1] - 1, max(w, 1)).round().astype(int)
        rr.log("world/density", rr.Image(img[np.ix_(ys, xs)], draw_order=-10.0))
        rr.log("world/contours", rr.LineStrips2D([self.frame.to_px(line) for line in lines], colors=[255, 255, 255],
                                                 radii=0.6, draw_order=-5.0))

    def log_model(self, ids: list[int], m: FrameModel) -> None:
        rr = self.rr
        px = self.frame.to_px(m.positions)
        for i, p in zip(ids, px):
            self.trails.setdefault(i, deque(maxlen=self.trail_len)).append(p)
        rr.log("world/cells", rr.LineStrips2D([self.frame.to_px(np.vstack([c, c[:1]])) for c in m.cells],
                                              colors=[40, 200, 255], radii=1.0))
        rr.log("world/trails", rr.LineStrips2D([np.array(t) for t in self.trails.values() if len(t) > 1],
                                               colors=[255, 160, 0], radii=0.8))
        rr.log("world/robots", rr.Points2D(px, radii=6.0, labels=[str(i) for i in ids], colors=[255, 80, 80]))
        rr.log("world/centroids", rr.Points2D(self.frame.to_px(m.centroids), radii=3.0, colors=[80, 255, 80]))
        rr.log("metrics/centroid_error", rr.Scalars([m.centroid_error]))
        rr.log("metrics/cost", rr.Scalars([m.cost]))

    def close(self, timeout_s: float = 5.0) -> None:
        """Flush what is still batched into the sink (the .rrd file), then close it. (While running,
        Rerun's batcher writes to the file by itself: a SIGKILLed viewer leaves a readable recording,
        tests/test_runtime_records.py.)"""
        try:
            self.rr.get_global_data_recording().flush(timeout_sec=timeout_s)
        finally:
            self.rr.disconnect()
