r"""Single integrator to differential drive: the near-identity diffeomorphism.

A coverage law commands a planar velocity u = (ux, uy) for a point robot. A differential-drive
robot at (x, y, theta) cannot move sideways, but the point l ahead of its axle,
p = (x, y) + l (cos theta, sin theta), can follow u exactly when

    v     =  cos(theta) ux + sin(theta) uy
    omega = (-sin(theta) ux + cos(theta) uy) / l

(the standard map used on the Robotarium). The wheels then turn at v -/+ omega b / 2 (b the wheel
base); when one would exceed the wheel speed limit both are scaled by the same factor, which keeps
the direction of motion of p and slows it down. zenswarm publishes and controls the body centre,
so the tracking error of the centre is at most l.

A command so large that omega overflows to inf (1e308 m/s from a faulty or hostile sender) would
turn the scaled omega into inf * 0 = NaN and the robot's pose into NaN. Any |u| above
max_wheel_speed / min(1, b / 2l) saturates a wheel whatever its direction (peak wheel speed >=
|u| min(1, b / 2l)), and a saturated command keeps only its direction, so ``u`` is first scaled
down to about that bound: the same (v, omega) for every finite command, and never NaN.

    >>> v, w = unicycle_from_velocity(0.1, 0.0, 0.0, 0.02, 0.053, 0.4)     # straight ahead
    >>> round(v, 12), round(w, 12)
    (0.1, 0.0)
    >>> v, w = unicycle_from_velocity(0.0, 0.1, 0.0, 0.02, 0.053, 10.0)    # sideways: pure turn
    >>> round(v, 12), round(w, 12)
    (0.0, 5.0)
    >>> unicycle_from_velocity(1e308, 0.0, 0.0, 0.02, 0.053, 0.4)          # absurd: the wheel limit
    (0.4, 0.0)
    >>> v, w = unicycle_from_velocity(0.0, 0.1, 0.0, 0.02, 0.053, 0.1)     # wheel-limited
    >>> [round(s, 6) for s in wheel_speeds(v, w, 0.053)]
    [-0.1, 0.1]
"""

from __future__ import annotations

import numpy as np


def unicycle_from_velocity(ux: float, uy: float, theta: float, lookahead: float, wheel_base: float,
                           max_wheel_speed: float) -> tuple[float, float]:
    """(v, omega) for commanded planar velocity (ux, uy) of the point ``lookahead`` ahead."""
    v, omega = unicycles_from_velocities(np.array([[ux, uy]], dtype=float), np.array([theta], dtype=float),
                                         lookahead, wheel_base, max_wheel_speed)
    return float(v[0]), float(omega[0])


def unicycles_from_velocities(u: np.ndarray, theta: np.ndarray, lookahead: float, wheel_base: float,
                              max_wheel_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """``unicycle_from_velocity`` for n robots at once: u (n, 2), theta (n,) -> v (n,), omega (n,)."""
    bound = 2.0 * max_wheel_speed / min(1.0, wheel_base / (2.0 * lookahead))  # twice: surely saturated
    largest = np.abs(u).max(axis=1)    # not hypot: it overflows for components near 1.8e308
    with np.errstate(invalid="ignore", divide="ignore"):
        u = u * np.where(largest > bound, bound / largest, 1.0)[:, None]
    c, s = np.cos(theta), np.sin(theta)
    v = c * u[:, 0] + s * u[:, 1]
    omega = (-s * u[:, 0] + c * u[:, 1]) / lookahead
    left, right = wheel_speeds(v, omega, wheel_base)
    peak = np.maximum(np.abs(left), np.abs(right))
    k = np.where(peak > max_wheel_speed, max_wheel_speed / np.maximum(peak, 1e-300), 1.0)
    return v * k, omega * k


def wheel_speeds(v, omega, wheel_base: float):
    """(left, right) wheel rim speeds in m/s (floats or arrays)."""
    return v - omega * wheel_base / 2, v + omega * wheel_base / 2
