"""The pymunk world: round differential-drive robots inside the convex domain's walls.

Each robot is a dynamic circle. Every physics substep sets its body velocity to the unicycle
(v, omega) from ``drive.unicycle_from_velocity`` (an ideal velocity controller) and lets pymunk
resolve contacts with other robots and the static wall segments, so robots push each other rather
than overlap. Poses are the body centres and headings.

    >>> w = World([[0, 0], [1, 0], [1, 1], [0, 1]], [[0.2, 0.5], [0.8, 0.5]])
    >>> for _ in range(20):
    ...     w.step({0: (0.1, 0.0)}, 0.05)
    >>> x, y, th = w.pose(0); round(x, 2), round(y, 2), w.pose(1)[:2]
    (0.3, 0.5, (0.8, 0.5))
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pymunk

from zenswarm.simworld.drive import unicycle_from_velocity


class World:
    def __init__(self, polygon, positions, headings=None, radius: float = 0.035, wheel_base: float = 0.053,
                 max_wheel_speed: float = 0.4, lookahead: float = 0.02, substeps: int = 4):
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.radius, self.wheel_base = radius, wheel_base
        self.max_wheel_speed, self.lookahead, self.substeps = max_wheel_speed, lookahead, substeps
        poly = np.asarray(polygon, dtype=float)
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            wall = pymunk.Segment(self.space.static_body, tuple(a), tuple(b), 0.0)
            wall.friction, wall.elasticity = 0.0, 0.0
            self.space.add(wall)
        self.bodies: list[pymunk.Body] = []
        headings = np.zeros(len(positions)) if headings is None else headings
        for p, th in zip(np.asarray(positions, dtype=float), headings):
            body = pymunk.Body(0.08, pymunk.moment_for_circle(0.08, 0, radius))
            body.position, body.angle = (float(p[0]), float(p[1])), float(th)
            shape = pymunk.Circle(body, radius)
            shape.friction, shape.elasticity = 0.0, 0.0
            self.space.add(body, shape)
            self.bodies.append(body)

    def __len__(self) -> int:
        return len(self.bodies)

    def step(self, commands: Mapping[int, tuple[float, float]], dt: float) -> None:
        """Advance ``dt`` seconds; robots missing from ``commands`` hold still."""
        h = dt / self.substeps
        for _ in range(self.substeps):
            for i, body in enumerate(self.bodies):
                ux, uy = commands.get(i, (0.0, 0.0))
                v, omega = unicycle_from_velocity(ux, uy, body.angle, self.lookahead, self.wheel_base,
                                                  self.max_wheel_speed)
                body.velocity = (v * math.cos(body.angle), v * math.sin(body.angle))
                body.angular_velocity = omega
            self.space.step(h)

    def pose(self, i: int) -> tuple[float, float, float]:
        b = self.bodies[i]
        return float(b.position.x), float(b.position.y), float(math.remainder(b.angle, math.tau))

    def poses(self) -> np.ndarray:
        """(n, 3) x, y, theta."""
        return np.array([self.pose(i) for i in range(len(self.bodies))])
