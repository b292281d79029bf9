"""The launcher's monitor in ROS 2: ``<ns>/cells`` (MarkerArray), the Voronoi cells as line strips
and their centroids as points, at the monitor's samples (``launch.sample_every_s`` of sim time).
Its node is ``monitor``; it never commands anything."""

from __future__ import annotations

import logging
import time

from zenswarm.core.ros2_msgs import cell_markers
from zenswarm.core.ros2_node import Ros2Participant, Ros2Settings
from zenswarm.coverage.integrals import global_quantities

log = logging.getLogger(__name__)


class MonitorRos2:
    def __init__(self, session, scenario):
        s = Ros2Settings.of(scenario.ros2)
        self.domain = scenario.domain_polygon()
        self.p = Ros2Participant(session, s)
        self.pub = self.p.node("monitor").publisher(s.topic("cells"), "visualization_msgs/msg/MarkerArray")

    def on_sample(self, t_s: float, positions, density) -> None:
        """One sample's cells and centroids (the monitor's hook; an error is logged, never raised)."""
        if len(positions) == 0 or not self.pub.wanted:   # nobody in ROS 2 listens: no cells to compute
            return
        try:
            qs = global_quantities(self.domain, positions, density, t_s, 1e-6)
        except ValueError as exc:   # coincident robots: no partition this sample
            log.info("cells at t = %.2f skipped: %s", t_s, exc)
            return
        self.pub.publish(cell_markers(self.p.types, time.time(), [q.cell.polygon for q in qs],
                                      [q.centroid for q in qs]))
