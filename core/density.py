r"""Time-varying Gaussian-mixture densities: the operator's input to coverage (report section 2.3).

    phi(q, t) = floor + sum_k w_k(t) N(q; mu_k(t), Sigma_k)                       (the phi of eq. 22)

with a strictly positive ``floor`` (eq. 25-26 divide by the cell mass), constant covariances and
declared motions of the means, so that both phi and d(phi)/dt (eq. 35-36) are exact:

    d phi / dt = sum_k [ w_k'(t) + w_k(t) (q - mu_k)^T Sigma_k^{-1} mu_k'(t) ] N(q; mu_k, Sigma_k)

Motions: ``Static(mean)``, ``ConstantVelocity(mean, velocity, t0)``, ``Orbit(center, radius, omega,
phase)``, ``Keyframes(times, points)`` (piecewise linear, held before the first and after the last
key; at a key time the velocity is that of the segment that starts there). ``WeightRamp(t0, t1,
to)`` moves the weight linearly from ``weight`` (until t0) to ``to`` (from t1 on).

The plain-dict form (``to_dict`` / ``from_dict``) is the ``[density]`` table of a scenario file:

    >>> d = Density.from_dict({"floor": 0.01, "gaussian": [
    ...     {"name": "a", "weight": 1.0, "mean": [0.5, 0.5], "sigma": 0.1, "velocity": [0.1, 0.0]}]})
    >>> round(float(d.phi([0.6, 0.5], 1.0)), 6)          # the mean has moved onto this point
    15.925494
    >>> float(d.dphi_dt([0.6, 0.5], 1.0))                # ... so phi is momentarily stationary
    0.0
    >>> Density.from_dict(d.to_dict()) == d
    True
    >>> d.without("a").components
    ()
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.motion import (
    ConstantVelocity,
    Keyframes,
    Motion,
    Orbit,
    Static,
    WeightRamp,
    check_finite,
    check_table,
    check_vec2,
    mean_velocity,
)

__all__ = [
    "Static", "ConstantVelocity", "Orbit", "Keyframes", "WeightRamp", "GaussianComponent", "Density",
    "density_from_dict", "MOTION_KEYS",
]

#: keys of a component dict that declare its motion (at most one of them)
MOTION_KEYS = ("velocity", "orbit", "keyframes")


# --- components and the mixture ------------------------------------------------------------------

@dataclass(frozen=True)
class GaussianComponent:
    name: str
    weight: float
    cov: tuple[tuple[float, float], tuple[float, float]]
    motion: Motion
    weight_ramp: WeightRamp | None = None
    _inv: np.ndarray = field(init=False, repr=False, compare=False)
    _norm: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ZenswarmError(f"gaussian: name must be a non-empty string, got {self.name!r}")
        if not (math.isfinite(self.weight) and self.weight >= 0):
            raise ZenswarmError(f"gaussian '{self.name}': weight must be finite and >= 0, got {self.weight}")
        try:
            (a, b), (c, d) = ((float(x) for x in row) for row in self.cov)
        except (TypeError, ValueError):
            raise ZenswarmError(f"gaussian '{self.name}': cov must be a 2x2 matrix, got {self.cov!r}") from None
        if not all(math.isfinite(x) for x in (a, b, c, d)):
            raise ZenswarmError(f"gaussian '{self.name}': cov must be finite, got {self.cov!r}")
        object.__setattr__(self, "cov", ((a, b), (c, d)))
        object.__setattr__(self, "weight", float(self.weight))
        det = a * d - b * c
        if b != c or a <= 0 or det <= 0:
            raise ZenswarmError(f"gaussian '{self.name}': cov must be symmetric positive definite, got {self.cov}")
        object.__setattr__(self, "_inv", np.array([[d, -b], [-c, a]]) / det)
        object.__setattr__(self, "_norm", 1.0 / (2.0 * math.pi * math.sqrt(det)))

    def mean(self, t: float) -> np.ndarray:
        return self.motion.position(t)

    def mean_velocity(self, t: float) -> np.ndarray:
        return mean_velocity(self.motion, t)

    def weight_at(self, t: float) -> float:
        r = self.weight_ramp
        if r is None or t <= r.t0:
            return self.weight
        if t >= r.t1:
            return r.to
        return self.weight + (r.to - self.weight) * (t - r.t0) / (r.t1 - r.t0)

    def weight_rate(self, t: float) -> float:
        """dw/dt; at the ramp's corners, the rate of the interval that starts there."""
        r = self.weight_ramp
        if r is None or t < r.t0 or t >= r.t1:
            return 0.0
        return (r.to - self.weight) / (r.t1 - r.t0)

    def pdf(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """N(q; mu(t), Sigma) and Sigma^{-1} (q - mu(t)) for points q (..., 2)."""
        d = q - self.mean(t)
        s = d @ self._inv                               # Sigma^{-1} symmetric
        return self._norm * np.exp(-0.5 * np.einsum("...i,...i->...", s, d)), s

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"name": self.name, "weight": self.weight}
        (a, b), (_, d) = self.cov
        if b == 0 and a == d:
            out["sigma"] = math.sqrt(a)
        else:
            out["cov"] = [list(r) for r in self.cov]
        out.update(self.motion.to_dict())
        if self.weight_ramp is not None:
            out["weight_ramp"] = self.weight_ramp.to_dict()
        return out


@dataclass(frozen=True)
class Density:
    floor: float
    components: tuple[GaussianComponent, ...] = ()

    def __post_init__(self):
        if not (math.isfinite(self.floor) and self.floor > 0):
            raise ZenswarmError(f"density.floor must be > 0, got {self.floor}")
        names = [c.name for c in self.components]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ZenswarmError(f"density: component name '{dupes[0]}' is used twice")
        object.__setattr__(self, "components", tuple(self.components))

    # evaluation ---------------------------------------------------------------------------------
    def at(self, t: float) -> DensityAt:
        """The mixture's parameters at time t, stacked: evaluate many point sets at one t cheaply."""
        k = len(self.components)
        return DensityAt(
            float(t), self.floor,
            np.array([c.mean(t) for c in self.components]).reshape(k, 2),
            np.array([c._inv for c in self.components]).reshape(k, 2, 2),
            np.array([c._norm for c in self.components]),
            np.array([c.weight_at(t) for c in self.components]),
            np.array([c.weight_rate(t) for c in self.components]),
            np.array([c.mean_velocity(t) for c in self.components]).reshape(k, 2))

    def phi(self, q, t: float) -> np.ndarray:
        """phi(q, t) for points q (..., 2) -> (...)."""
        return self.at(t).phi(q)

    def dphi_dt(self, q, t: float) -> np.ndarray:
        """Exact d(phi)/dt at points q (..., 2) -> (...)."""
        return self.at(t).phi_and_rate(q)[1]

    def phi_and_rate(self, q, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(phi, dphi/dt) sharing the exponentials: what the quadrature calls."""
        return self.at(t).phi_and_rate(q)

    # immutable edits ----------------------------------------------------------------------------
    def component(self, name: str) -> GaussianComponent:
        for c in self.components:
            if c.name == name:
                return c
        raise ZenswarmError(f"density has no component named '{name}' (have: {[c.name for c in self.components]})")

    def with_component(self, c: GaussianComponent) -> Density:
        """A new density with ``c`` added, or replacing the component of the same name."""
        kept = [x for x in self.components if x.name != c.name]
        if len(kept) == len(self.components):
            return replace(self, components=(*self.components, c))
        return replace(self, components=tuple(c if x.name == c.name else x for x in self.components))

    def without(self, name: str) -> Density:
        self.component(name)
        return replace(self, components=tuple(x for x in self.components if x.name != name))

    def frozen(self, t: float) -> Density:
        """The snapshot at time t: every component static at its mean and weight at t."""
        return replace(self, components=tuple(
            replace(c, weight=c.weight_at(t), motion=Static(tuple(float(v) for v in c.mean(t))), weight_ramp=None)
            for c in self.components))

    def moved(self, name: str, target, t_now: float, over: float) -> Density:
        """Operator ``density move NAME --to X,Y --over S``: keyframes from mu(t_now) to target."""
        c = self.component(name)
        target = check_vec2(target, "target")
        over = check_finite(over, "over")
        if over <= 0:
            raise ZenswarmError(f"over must be > 0, got {over}")
        start = tuple(float(v) for v in c.mean(t_now))
        motion = Keyframes((float(t_now), float(t_now) + over), (start, target))
        return self.with_component(replace(c, motion=motion))

    # plain dicts --------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"floor": self.floor, "gaussian": [c.to_dict() for c in self.components]}

    @staticmethod
    def from_dict(d: Mapping, where: str = "density") -> Density:
        d = check_table(d, where, ("floor", "gaussian"), ())
        floor = check_finite(d.get("floor", 0.01), f"{where}.floor")
        if floor <= 0:
            raise ZenswarmError(f"{where}.floor must be > 0, got {floor}")
        items = d.get("gaussian", [])
        if not isinstance(items, list | tuple):
            raise ZenswarmError(f"{where}.gaussian must be a list of tables")
        comps = tuple(component_from_dict(g, f"{where}.gaussian[{i}]", default_name=f"g{i}")
                      for i, g in enumerate(items))
        return Density(floor, comps)


density_from_dict = Density.from_dict


@dataclass(frozen=True, eq=False)
class DensityAt:
    """``Density.at(t)``: K components' means, inverse covariances, normalisers, weights, dw/dt, dmu/dt."""

    t: float
    floor: float
    means: np.ndarray          # (K, 2)
    inv: np.ndarray            # (K, 2, 2)
    norm: np.ndarray           # (K,)
    weights: np.ndarray        # (K,)
    weight_rates: np.ndarray   # (K,)
    velocities: np.ndarray     # (K, 2)

    def _gauss(self, q: np.ndarray):
        """N_k(q) and Sigma_k^{-1} (q - mu_k) as (K, N) arrays (coordinates split: faster than (K, N, 2))."""
        x, y = q[:, 0], q[:, 1]
        dx = x[None, :] - self.means[:, 0, None]
        dy = y[None, :] - self.means[:, 1, None]
        a, b, c = self.inv[:, 0, 0, None], self.inv[:, 0, 1, None], self.inv[:, 1, 1, None]
        sx = a * dx + b * dy
        sy = b * dx + c * dy
        n = self.norm[:, None] * np.exp(-0.5 * (sx * dx + sy * dy))
        return n, sx, sy

    def phi(self, q) -> np.ndarray:
        q = _points(q)
        flat = q.reshape(-1, 2)
        n, _, _ = self._gauss(flat)
        return (self.floor + self.weights @ n).reshape(q.shape[:-1])

    def phi_and_rate(self, q) -> tuple[np.ndarray, np.ndarray]:
        q = _points(q)
        flat = q.reshape(-1, 2)
        n, sx, sy = self._gauss(flat)
        sv = sx * self.velocities[:, 0, None] + sy * self.velocities[:, 1, None]     # (K, N)
        phi = self.floor + self.weights @ n
        rate = self.weight_rates @ n + self.weights @ (n * sv)
        return phi.reshape(q.shape[:-1]), rate.reshape(q.shape[:-1])

_COMPONENT_KEYS = ("name", "weight", "mean", "sigma", "cov", "velocity", "t0", "orbit", "keyframes", "weight_ramp")


def component_from_dict(g: Mapping, where: str, default_name: str = "g") -> GaussianComponent:
    """One ``[[density.gaussian]]`` table -> GaussianComponent; errors name ``where`` and the key."""
    g = check_table(g, where, _COMPONENT_KEYS, ())
    name = g.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ZenswarmError(f"{where}.name must be a non-empty string, got {name!r}")
    weight = check_finite(g.get("weight", 1.0), f"{where}.weight")
    if weight < 0:
        raise ZenswarmError(f"{where}.weight must be >= 0, got {weight}")
    cov = _cov(g, where)
    motion = _motion(g, where)
    ramp = None
    if g.get("weight_ramp") is not None:
        r = check_table(g["weight_ramp"], f"{where}.weight_ramp", ("t0", "t1", "to"), ("t0", "t1", "to"))
        t0, t1 = check_finite(r["t0"], f"{where}.weight_ramp.t0"), check_finite(r["t1"], f"{where}.weight_ramp.t1")
        to = check_finite(r["to"], f"{where}.weight_ramp.to")
        if t1 <= t0:
            raise ZenswarmError(f"{where}.weight_ramp.t1 must be > t0, got {t1} <= {t0}")
        if to < 0:
            raise ZenswarmError(f"{where}.weight_ramp.to must be >= 0, got {to}")
        ramp = WeightRamp(t0, t1, to)
    return GaussianComponent(name, weight, cov, motion, ramp)


def _cov(g: Mapping, where: str):
    if ("sigma" in g) == ("cov" in g):
        raise ZenswarmError(f"{where}: give exactly one of sigma or cov")
    if "sigma" in g:
        s = check_finite(g["sigma"], f"{where}.sigma")
        if s <= 0:
            raise ZenswarmError(f"{where}.sigma must be > 0, got {s}")
        return ((s * s, 0.0), (0.0, s * s))
    m = g["cov"]
    if isinstance(m, str) or not hasattr(m, "__len__") or len(m) != 2:
        raise ZenswarmError(f"{where}.cov must be a 2x2 matrix [[sxx, sxy], [sxy, syy]], got {m!r}")
    (a, b), (c, d) = check_vec2(m[0], f"{where}.cov[0]"), check_vec2(m[1], f"{where}.cov[1]")
    if abs(b - c) > 1e-12 * max(abs(a), abs(d)):
        raise ZenswarmError(f"{where}.cov must be symmetric, got {m!r}")
    if a <= 0 or a * d - b * b <= 0:
        raise ZenswarmError(f"{where}.cov must be positive definite, got {m!r}")
    return ((a, b), (b, d))


def _motion(g: Mapping, where: str) -> Motion:
    given = [k for k in MOTION_KEYS if g.get(k) is not None]
    if len(given) > 1:
        raise ZenswarmError(f"{where}: give at most one motion ({' / '.join(MOTION_KEYS)}), got {given}")
    kind = given[0] if given else "static"
    if kind in ("orbit", "keyframes") and "mean" in g:
        raise ZenswarmError(f"{where}.mean cannot be combined with {kind} (the motion defines the mean)")
    if "t0" in g and kind != "velocity":
        raise ZenswarmError(f"{where}.t0 only applies to a velocity motion")
    if kind in ("static", "velocity"):
        if "mean" not in g:
            raise ZenswarmError(f"{where}.mean is required")
        mean = check_vec2(g["mean"], f"{where}.mean")
        if kind == "static":
            return Static(mean)
        return ConstantVelocity(mean, check_vec2(g["velocity"], f"{where}.velocity"),
                                check_finite(g.get("t0", 0.0), f"{where}.t0"))
    if kind == "orbit":
        o = check_table(g["orbit"], f"{where}.orbit", ("center", "radius", "omega", "phase"),
                   ("center", "radius", "omega"))
        radius = check_finite(o["radius"], f"{where}.orbit.radius")
        if radius < 0:
            raise ZenswarmError(f"{where}.orbit.radius must be >= 0, got {radius}")
        return Orbit(check_vec2(o["center"], f"{where}.orbit.center"), radius,
                     check_finite(o["omega"], f"{where}.orbit.omega"), check_finite(o.get("phase", 0.0), f"{where}.orbit.phase"))
    k = check_table(g["keyframes"], f"{where}.keyframes", ("times", "points"), ("times", "points"))
    for key in ("times", "points"):
        if not isinstance(k[key], list | tuple):
            raise ZenswarmError(f"{where}.keyframes.{key} must be a list, got {k[key]!r}")
    times = tuple(check_finite(x, f"{where}.keyframes.times[{i}]") for i, x in enumerate(k["times"]))
    points = tuple(check_vec2(p, f"{where}.keyframes.points[{i}]") for i, p in enumerate(k["points"]))
    if not times or len(times) != len(points):
        raise ZenswarmError(f"{where}.keyframes: need as many times as points (at least one), "
                            f"got {len(times)} and {len(points)}")
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ZenswarmError(f"{where}.keyframes.times must be strictly increasing, got {list(times)}")
    return Keyframes(times, points)


def _points(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (2,):
        raise ZenswarmError(f"density: points must have a last axis of length 2, got shape {q.shape}")
    return q
