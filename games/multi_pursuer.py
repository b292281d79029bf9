"""One evader of turning radius R against N agile pursuers of the same speed v (eqs. 63-77).

Reduced coordinates of each pursuer in the evader's velocity-aligned frame, point capture,
Assumption 1: every pursuer starts in the upper half plane (y_i > 0).

* S1 (evader plays u = -1): x = -R + R cos c tau + v tau sin c tau, y = R sin c tau - v tau cos c tau
  (65)-(66), c = v / R, kept up to tau_m, the first tau > 0 where it returns to the x axis:
  R sin(c tau_m) = v tau_m cos(c tau_m) (67). S2 (u = +1) is its mirror image.
* A: points between S1 and the x axis, in polar form r < rho(g1^{-1}(theta)) with
  rho(tau) = sqrt(2 R^2 (1 - cos c tau) + v^2 tau^2 - 2 R tau v sin c tau) (71)-(74); B the mirror (75).
* Sigma = I_A + I_B (76)-(77): capture if and only if Sigma = 2 (Propositions 1-2, Lemma 5,
  Corollary 2).

    >>> g = MultiPursuerGame(speed=1.0, turn_radius=0.7)
    >>> round(g.tau_m(), 6)
    3.145387
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.integrate import rk4_step
from zenswarm.games.spdg import SpdgParameters, _first_root, reduced_dynamics


@dataclass(frozen=True)
class MultiPursuerGame:
    speed: float = 1.0  # v, every agent
    turn_radius: float = 0.7  # R, the evader's

    def __post_init__(self):
        for name in ("speed", "turn_radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ZenswarmError(f"multi-pursuer: {name} must be > 0, got {value}")

    @property
    def c(self) -> float:
        return self.speed / self.turn_radius

    def s1(self, tau) -> np.ndarray:
        """(65)-(66), shape tau.shape + (2,)."""
        tau = np.asarray(tau, dtype=float)
        ct, R, v = self.c * tau, self.turn_radius, self.speed
        return np.stack([-R + R * np.cos(ct) + v * tau * np.sin(ct), R * np.sin(ct) - v * tau * np.cos(ct)], axis=-1)

    def rho(self, tau) -> np.ndarray:
        """(71)."""
        tau = np.asarray(tau, dtype=float)
        ct, R, v = self.c * tau, self.turn_radius, self.speed
        return np.sqrt(np.maximum(2 * R * R * (1 - np.cos(ct)) + v * v * tau * tau - 2 * R * tau * v * np.sin(ct), 0))

    def tau_m(self) -> float:
        """First tau > 0 with R sin(c tau) = v tau cos(c tau) (67), by bracketing.

        Near 0 both sides agree to third order, so the scan starts a small fraction into the period."""
        f = lambda t: self.turn_radius * np.sin(self.c * t) - self.speed * t * np.cos(self.c * t)  # noqa: E731
        return _first_root(f, 2 * math.pi / self.c, t_lo=1e-3 / self.c)

    def _polar(self, n: int = 2000):
        tau = np.linspace(0.0, self.tau_m(), n)[1:]
        xy = self.s1(tau)
        theta = np.arctan2(xy[:, 1], xy[:, 0])  # g1 (72), in [0, pi]
        theta[-1] = math.pi
        if np.any(np.diff(theta) <= 0):
            raise ZenswarmError("multi-pursuer: S1 is not a polar graph for these parameters")
        return theta, self.rho(tau)

    def in_A(self, points) -> np.ndarray:
        """(74) vectorised over (..., 2): upper half plane and r < rho(g1^{-1}(theta))."""
        P = np.asarray(points, dtype=float)
        theta_s, rho_s = self._polar()
        r, th = np.hypot(P[..., 0], P[..., 1]), np.arctan2(P[..., 1], P[..., 0])
        bound = np.interp(th, theta_s, rho_s, left=0.0, right=0.0)
        return (P[..., 1] >= 0) & (r < bound)

    def in_B(self, points) -> np.ndarray:
        """(75): the mirror image of A."""
        P = np.asarray(points, dtype=float) * np.array([-1.0, 1.0])
        return self.in_A(P)

    def sigma(self, pursuers) -> int:
        P = np.asarray(pursuers, dtype=float).reshape(-1, 2)
        return int(self.in_A(P).any()) + int(self.in_B(P).any())

    def evader_escapes(self, pursuers) -> bool:
        """Corollary 2: evasion if and only if Sigma in {0, 1}."""
        P = np.asarray(pursuers, dtype=float).reshape(-1, 2)
        if np.any(P[:, 1] <= 0):
            raise ZenswarmError("multi-pursuer: Assumption 1 needs every pursuer in the upper half plane (y > 0)")
        return self.sigma(P) < 2

    def evader_choice(self, pursuers) -> float:
        """u = +1 when only A is populated, -1 otherwise (the side whose danger set is empty if any)."""
        P = np.asarray(pursuers, dtype=float).reshape(-1, 2)
        return 1.0 if (self.in_A(P).any() and not self.in_B(P).any()) else -1.0


@dataclass(frozen=True)
class MultiRun:
    outcome: str  # "capture" / "escape"
    time: float
    capturer: int | None
    states: np.ndarray  # (k, N, 2)


def _znp_heading(q: np.ndarray, u: float, g: MultiPursuerGame) -> float:
    """Zermelo heading of a pursuer against constant evader control u = -1 (mirror for +1);
    pure pursuit when no time-optimal member through q reaches the evader (the report's choice)."""
    sign = -u if u != 0 else 1.0  # u = -1 -> right-hand family as is
    x, y = sign * q[0], q[1]
    R, c, v = g.turn_radius, g.c, g.speed
    taus = np.linspace(0.0, 2 * math.pi / c, 1201)[1:]
    h = np.hypot(x + R - R * np.cos(c * taus), y - R * np.sin(c * taus)) - v * taus
    hit = np.nonzero(h <= 0)[0]
    if u == 0 or not len(hit):
        return math.atan2(q[0], q[1])  # pure pursuit in the reduced frame
    ct = c * taus[hit[0]]
    return sign * math.atan2(x + R - R * math.cos(ct), y - R * math.sin(ct))


def simulate(pursuers, g: MultiPursuerGame, dt: float = 2e-3, t_max: float = 20.0,
             capture_radius: float = 0.02) -> MultiRun:
    """Evader: picks u once by the Sigma rule and turns until every pursuer has passed into the lower
    half plane, where (the report's game termination and assumption) a pursuer no longer turns
    around: it is out of the game. Active pursuers fly the Zermelo law against u (eq. 68), pure
    pursuit when no time-optimal member reaches the evader. RK4 on (63)-(64)."""
    P = np.array(pursuers, dtype=float).reshape(-1, 2)
    u = g.evader_choice(P)
    params = SpdgParameters(g.speed, g.speed, g.turn_radius, 0.0)
    states, t = [P.copy()], 0.0
    passed = P[:, 1] < 0
    while t < t_max:
        d = np.where(passed, np.inf, np.hypot(P[:, 0], P[:, 1]))
        if d.min() <= capture_radius:
            return MultiRun("capture", t, int(np.argmin(d)), np.array(states))
        if passed.all():
            return MultiRun("escape", math.inf, None, np.array(states))
        phis = np.array([math.atan2(p[0], p[1]) if out else _znp_heading(p, u, g) for p, out in zip(P, passed)])
        P = rk4_step(lambda z: reduced_dynamics(z, phis, u, params), P, dt)
        t += dt
        passed |= P[:, 1] < 0
        states.append(P.copy())
    return MultiRun("escape", math.inf, None, np.array(states))
