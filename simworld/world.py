"""The pymunk world: round differential-drive robots inside the convex domain's walls.

Each robot is a dynamic circle dragged by a kinematic control body through a pivot joint and a
gear joint of bounded force (pymunk's top-down "tank" pattern): every substep the control body
moves with the unicycle (v, omega) from ``drive.unicycles_from_velocities``, and the joints make the
robot follow unless a contact (another robot, a wall) resists, so robots push each other rather
than overlap or pass through walls. (Setting body velocities directly overrides the contact
solver: robots then tunnel through walls.) Poses are the body centres and headings.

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

from zenswarm.core.geometry import convex_polygon, inside_convex, project_into
from zenswarm.simworld.drive import unicycles_from_velocities


class World:
    def __init__(self, polygon, positions, headings=None, radius: float = 0.035, wheel_base: float = 0.053,
                 max_wheel_speed: float = 0.4, lookahead: float = 0.02, substeps: int = 4):
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.radius, self.wheel_base = radius, wheel_base
        self.max_wheel_speed, self.lookahead, self.substeps = max_wheel_speed, lookahead, substeps
        poly = np.asarray(polygon, dtype=float)
        self.polygon = convex_polygon(poly, "domain.polygon")
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            # walls 2 cm thick (outside the domain) so robots driven against them cannot tunnel through
            n = np.array([b[1] - a[1], a[0] - b[0]]) / max(float(np.hypot(*(b - a))), 1e-12)
            wall = pymunk.Segment(self.space.static_body, tuple(a + 0.02 * n * self._outward(poly)),
                                  tuple(b + 0.02 * n * self._outward(poly)), 0.02)
            wall.friction, wall.elasticity = 0.0, 0.0
            self.space.add(wall)
        self.space.collision_slop = 0.0005      # metres (the default 0.1 assumes pixel units)
        self.bodies: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        headings = np.zeros(len(positions)) if headings is None else headings
        for p, th in zip(np.asarray(positions, dtype=float), headings):
            body = pymunk.Body(0.08, pymunk.moment_for_circle(0.08, 0, radius))
            body.position, body.angle = (float(p[0]), float(p[1])), float(th)
            shape = pymunk.Circle(body, radius)
            shape.friction, shape.elasticity = 0.0, 0.0
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position, control.angle = body.position, body.angle
            pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            pivot.max_bias, pivot.max_force = 0.0, 5.0           # velocity constraint, bounded force (N)
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.error_bias, gear.max_bias, gear.max_force = 0.0, 0.0, 0.5
            self.space.add(body, shape, control, pivot, gear)
            self.bodies.append(body)
            self.controls.append(control)

    @classmethod
    def for_scenario(cls, scenario, rng: np.random.Generator) -> "World":
        """The scenario's robots ([agents], [sim] robot sizes) with headings drawn from ``rng``."""
        s, positions = scenario.sim, scenario.initial_positions()
        headings = rng.uniform(-np.pi, np.pi, len(positions))
        return cls(scenario.domain_polygon(), positions, headings, s.robot_radius_m, s.wheel_base_m,
                   s.max_wheel_speed_m_s, s.lookahead_m, s.substeps)

    @staticmethod
    def _outward(poly: np.ndarray) -> float:
        """+1 if the edge normal (dy, -dx) points outward (counter-clockwise polygon), else -1."""
        x, y = poly[:, 0], poly[:, 1]
        return 1.0 if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) > 0 else -1.0

    def __len__(self) -> int:
        return len(self.bodies)

    def step(self, commands: Mapping[int, tuple[float, float]], dt: float) -> None:
        """Advance ``dt`` seconds; robots missing from ``commands`` hold still."""
        n, h = len(self.bodies), dt / self.substeps
        u = np.zeros((n, 2))
        for i, c in commands.items():
            if 0 <= i < n:
                u[i] = c
        for _ in range(self.substeps):
            theta = np.fromiter((b.angle for b in self.bodies), float, n)
            v, omega = unicycles_from_velocities(u, theta, self.lookahead, self.wheel_base, self.max_wheel_speed)
            vx, vy = (v * np.cos(theta)).tolist(), (v * np.sin(theta)).tolist()
            for control, cx, cy, w in zip(self.controls, vx, vy, omega.tolist()):
                control.velocity = (cx, cy)
                control.angular_velocity = w
            self.space.step(h)
        xy = np.array([tuple(b.position) for b in self.bodies]).reshape(-1, 2)
        for i in np.flatnonzero(~inside_convex(self.polygon, xy)):
            # last resort: a robot pushed out of the convex domain comes back in
            self.bodies[i].position = tuple(project_into(self.polygon, xy[i]))

    def place(self, i: int, x: float, y: float, theta: float) -> None:
        """Put robot i at a pose measured elsewhere (a real ROS 2 robot): the simulated robots collide
        with it where it really is."""
        for body in (self.bodies[i], self.controls[i]):
            body.position, body.angle, body.velocity, body.angular_velocity = (x, y), theta, (0.0, 0.0), 0.0

    def pose(self, i: int) -> tuple[float, float, float]:
        b = self.bodies[i]
        return float(b.position.x), float(b.position.y), float(math.remainder(b.angle, math.tau))

    def poses(self) -> np.ndarray:
        """(n, 3) x, y, theta."""
        return np.array([self.pose(i) for i in range(len(self.bodies))])
