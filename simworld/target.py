"""The pursued target's truth in the simulated world: a ground vehicle driven by velocity commands.

The evader agent only *commands* (wire.TargetCommand); the world integrates the target, as it
integrates every vehicle, and publishes what its sensor sees (wire.TargetState, like a
motion-capture fix, optionally with Gaussian position noise). A ground target is unaffected by the
wind (report section 3.4, eq. 117): x' = v_cmd. A command older than ``timeout_s`` stops the
target (its agent died or went silent), as a real ground robot's velocity watchdog would, and a
command faster than the target can drive (``max_speed_m_s``: a faulty or hostile sender's 1e3 m/s)
is clamped to that speed, its direction kept, and counted.

    >>> tgt = GroundTarget((4.0, 4.0))
    >>> tgt.command(-0.4, -0.5, now=0.0, moving=True, chase_start_s=0.0)
    >>> tgt.step(0.4); [round(float(v), 6) for v in tgt.position]
    [3.84, 3.8]
    >>> tgt.step(2.0); [round(float(v), 6) for v in tgt.position], tgt.velocity.tolist()  # stale after 0.5 s
    ([3.8, 3.75], [0.0, 0.0])
    >>> fast = GroundTarget((0.0, 0.0), max_speed_m_s=0.64)
    >>> fast.command(1e3, 0.0, now=0.0); fast.step(0.5); fast.position.tolist(), fast.clamped
    ([0.32, 0.0], 1)
"""

from __future__ import annotations

import math
import threading

import numpy as np


class GroundTarget:
    """Truth of the target: position integrated from the last fresh velocity command (pure; the
    lock lets Zenoh callbacks command while the world's loop steps)."""

    def __init__(self, start, timeout_s: float = 0.5, noise_m: float = 0.0, seed: int = 0,
                 max_speed_m_s: float = math.inf):
        self.position = np.asarray(start, dtype=float).copy()
        self.velocity = np.zeros(2)
        self.timeout_s = timeout_s
        self.noise_m = noise_m
        self.rng = np.random.default_rng(seed)
        self.flags = {"moving": False, "captured": False, "chase_start_s": None}
        self.commands = 0
        self.max_speed_m_s = max_speed_m_s
        self.clamped = 0
        self._cmd_at: float | None = None
        self._cmd = np.zeros(2)
        self._t: float | None = None
        self._lock = threading.Lock()

    def command(self, vx: float, vy: float, now: float, moving: bool = False, captured: bool = False,
                chase_start_s: float | None = None) -> None:
        cmd = np.array([vx, vy], dtype=float)
        speed = math.hypot(vx / 2, vy / 2) * 2  # halves: no overflow for components near 1.8e308
        if speed > self.max_speed_m_s:
            cmd = np.array([vx / speed, vy / speed]) * self.max_speed_m_s
        with self._lock:
            self.clamped += speed > self.max_speed_m_s
            self._cmd = cmd
            self._cmd_at = now
            self.flags = {"moving": moving, "captured": captured, "chase_start_s": chase_start_s}
            self.commands += 1
            if self._t is None:
                self._t = now

    def step(self, now: float) -> None:
        """Advance to ``now``: the command holds until it is ``timeout_s`` old, then zero velocity."""
        with self._lock:
            if self._t is None or now <= self._t:
                return
            fresh_until = min(now, max(self._t, self._cmd_at + self.timeout_s))
            self.position = self.position + self._cmd * (fresh_until - self._t)
            self.velocity = self._cmd.copy() if now <= self._cmd_at + self.timeout_s else np.zeros(2)
            self._t = now

    def sensed(self) -> tuple[np.ndarray, np.ndarray, dict]:
        """What the world's sensor reports: position (+ noise), velocity, the referee's flags."""
        with self._lock:
            xy = self.position.copy()
            if self.noise_m > 0:
                xy = xy + self.rng.normal(0.0, self.noise_m, 2)
            return xy, self.velocity.copy(), dict(self.flags)
