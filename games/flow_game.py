r"""Pursuit-evasion of two agile players in an affine flow: the terminal surface (report section 3.3).

In the pursuer-centred frame the relative state x = x_E - x_P obeys (91)-(93)

    x' = v_E v - v_P u + A x,      |u| = |v| = 1,

and the game ends on the circle C = {|x| = l}. On C, parameterised by x = l (cos s, sin s) (94),

    min_phi max_psi r' = v_E - v_P + l/2 (a1 + b2) + l sigma/2 sin(theta + 2 s)        (96)-(97)

with sigma = sqrt((a1 - b2)^2 + (b1 + a2)^2), sin theta = (a1 - b2)/sigma, cos theta = (b1 + a2)/sigma.
The usable part (UP) is where that is negative, i.e. sin(theta + 2 s) < zeta with

    zeta = (2 (v_P - v_E) - l (a1 + b2)) / (l sigma)                                    (98)

so zeta >= 1: all of C is usable; zeta < -1: none (the evader always escapes); otherwise the
boundary of the usable part (BUP) is the four points sin(theta + 2 s) = zeta, labelled as the
report does: s_1 = (asin zeta - theta)/2, s_2 = (pi - asin zeta - theta)/2, s_3 = s_1 + pi,
s_4 = s_2 + pi (all mod 2 pi).

    >>> game = FlowGame([[0, 10], [-5, 0]], capture_radius=0.1, pursuer_speed=1.0, evader_speed=0.9)
    >>> ts = terminal_surface(game)
    >>> round(ts.sigma, 4), round(ts.zeta, 4), ts.usable
    (5.0, 0.4, 'partial')
    >>> [round(s, 4) for s in ts.bup]
    [0.2058, 1.365, 3.3474, 4.5066]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class FlowGame:
    """The game's data: flow matrix A = [[a1, b1], [a2, b2]] (89)-(90), l, v_P > v_E > 0."""

    A: np.ndarray
    capture_radius: float = 0.1
    pursuer_speed: float = 1.0
    evader_speed: float = 0.9

    def __post_init__(self):
        A = np.asarray(self.A, dtype=float)
        if A.size == 4:
            A = A.reshape(2, 2)
        if A.shape != (2, 2) or not np.all(np.isfinite(A)):
            raise ZenswarmError(f"flow game: A must be a finite 2x2 matrix, got {self.A!r}")
        object.__setattr__(self, "A", A)
        for name in ("capture_radius", "pursuer_speed", "evader_speed"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0:
                raise ZenswarmError(f"flow game: {name} must be > 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if self.pursuer_speed <= self.evader_speed:
            raise ZenswarmError(
                f"flow game: the report assumes pursuer_speed > evader_speed, got "
                f"{self.pursuer_speed} <= {self.evader_speed}")

    def flow(self, x) -> np.ndarray:
        """Relative flow w(x) = A x of eq. (93), vectorised over (..., 2)."""
        return np.asarray(x, dtype=float) @ self.A.T

    def relative_velocity(self, x, pursuer_heading, evader_heading) -> np.ndarray:
        """Right-hand side of (91)-(92) for headings phi (pursuer) and psi (evader)."""
        u = np.stack([np.cos(pursuer_heading), np.sin(pursuer_heading)], axis=-1)
        v = np.stack([np.cos(evader_heading), np.sin(evader_heading)], axis=-1)
        return self.evader_speed * v - self.pursuer_speed * u + self.flow(x)


@dataclass(frozen=True)
class TerminalSurface:
    """sigma, zeta, theta of (97)-(98); usable in {"all", "none", "partial"}; bup = (s_1..s_4) or ()."""

    sigma: float
    zeta: float
    theta: float
    usable: str
    bup: tuple[float, ...]


def rdot_star(game: FlowGame, s) -> np.ndarray:
    """min_phi max_psi r' on C at parameter s, eq. (96) (direct form, not the sigma/theta one)."""
    s = np.asarray(s, dtype=float)
    n = np.stack([np.cos(s), np.sin(s)], axis=-1)
    return game.evader_speed - game.pursuer_speed + game.capture_radius * np.einsum(
        "...i,ij,...j->...", n, game.A, n)


def terminal_surface(game: FlowGame) -> TerminalSurface:
    """Classify C and find the BUP (97)-(98); sigma = 0 is decided by the sign of (96) alone."""
    (a1, b1), (a2, b2) = game.A
    l, vp, ve = game.capture_radius, game.pursuer_speed, game.evader_speed
    sigma = math.hypot(a1 - b2, b1 + a2)
    mean = ve - vp + 0.5 * l * (a1 + b2)
    if sigma < 1e-14:
        return TerminalSurface(0.0, math.copysign(math.inf, -mean), 0.0, "all" if mean < 0 else "none", ())
    theta = math.atan2(a1 - b2, b1 + a2) % TWO_PI
    zeta = float((2.0 * (vp - ve) - l * (a1 + b2)) / (l * sigma))
    if zeta >= 1.0:
        return TerminalSurface(sigma, zeta, theta, "all", ())
    if zeta < -1.0:
        return TerminalSurface(sigma, zeta, theta, "none", ())
    a = math.asin(zeta)
    s1, s2 = (a - theta) / 2.0, (math.pi - a - theta) / 2.0
    bup = tuple(_wrap(s) for s in (s1, s2, s1 + math.pi, s2 + math.pi))
    return TerminalSurface(sigma, zeta, theta, "partial", bup)


def _wrap(s: float) -> float:
    """s in [0, 2 pi), with round-off just below 2 pi mapped to 0."""
    s = s % TWO_PI
    return 0.0 if TWO_PI - s < 1e-12 else float(s)


def is_usable(game: FlowGame, s) -> np.ndarray:
    """True where the point l (cos s, sin s) of C belongs to the usable part (eq. 95)."""
    return rdot_star(game, s) < 0.0


def eta(game: FlowGame, s) -> np.ndarray:
    """eta(s) = v_P - v_E - l n^T A n (after eq. 112); delta = 1/eta is the initial costate scale."""
    return -rdot_star(game, s)


#: The report's three cases of section 3.3 (l = 0.1, v_P = 1, v_E = 0.9).
REPORT_CASES = {
    "center": [[0.0, 10.0], [-5.0, 0.0]],
    "unstable-spiral": [[1.4020, -1.0772], [1.4770, 0.7756]],
    "saddle": [[1.0, 2.0], [2.0, 1.0]],
}


def report_case(name: str) -> FlowGame:
    """One of REPORT_CASES as a FlowGame; an unknown name is an error echoing it."""
    if name not in REPORT_CASES:
        raise ZenswarmError(f"flow game: unknown case {name!r} (expected one of: {', '.join(REPORT_CASES)})")
    return FlowGame(REPORT_CASES[name], capture_radius=0.1, pursuer_speed=1.0, evader_speed=0.9)
