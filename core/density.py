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

__all__ = [
    "Static", "ConstantVelocity", "Orbit", "Keyframes", "WeightRamp", "GaussianComponent", "Density",
    "density_from_dict", "MOTION_KEYS",
]

#: keys of a component dict that declare its motion (at most one of them)
MOTION_KEYS = ("velocity", "orbit", "keyframes")


def _finite(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ZenswarmError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ZenswarmError(f"{name} must be finite, got {value!r}")
    return x


def _vec2(value: Any, name: str) -> tuple[float, float]:
    if isinstance(value, str) or not hasattr(value, "__len__") or len(value) != 2:
        raise ZenswarmError(f"{name} must be two numbers [x, y], got {value!r}")
    return (_finite(value[0], f"{name}[0]"), _finite(value[1], f"{name}[1]"))


def _table(value: Any, name: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ZenswarmError(f"{name} must be a table, got {value!r}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ZenswarmError(f"{name}: unknown key '{unknown[0]}' (expected: {', '.join(allowed)})")
    missing = [k for k in required if k not in value]
    if missing:
        raise ZenswarmError(f"{name}.{missing[0]} is required")
    return value


# --- motions of a component's mean ---------------------------------------------------------------

def _fix(obj, **fields):
    """Store validated float tuples on a frozen dataclass (array inputs compare and hash like tuples)."""
    for name, value in fields.items():
        object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class Static:
    mean: tuple[float, float]

    def __post_init__(self):
        _fix(self, mean=_vec2(self.mean, "static.mean"))

    def position(self, t: float) -> np.ndarray:
        return np.array(self.mean, dtype=float)

    def velocity(self, t: float) -> np.ndarray:
        return np.zeros(2)

    def to_dict(self) -> dict:
        return {"mean": list(self.mean)}


@dataclass(frozen=True)
class ConstantVelocity:
    mean: tuple[float, float]          # position at time t0
    velocity: tuple[float, float]
    t0: float = 0.0

    def __post_init__(self):
        _fix(self, mean=_vec2(self.mean, "velocity motion mean"), velocity=_vec2(self.velocity, "velocity"),
             t0=_finite(self.t0, "t0"))

    def position(self, t: float) -> np.ndarray:
        return np.array(self.mean) + (float(t) - self.t0) * np.array(self.velocity)

    def to_dict(self) -> dict:
        out = {"mean": list(self.mean), "velocity": list(self.velocity)}
        if self.t0:
            out["t0"] = self.t0
        return out


@dataclass(frozen=True)
class Orbit:
    center: tuple[float, float]
    radius: float
    omega: float                       # rad/s, positive counter-clockwise
    phase: float = 0.0                 # angle at t = 0

    def __post_init__(self):
        _fix(self, center=_vec2(self.center, "orbit.center"), radius=_finite(self.radius, "orbit.radius"),
             omega=_finite(self.omega, "orbit.omega"), phase=_finite(self.phase, "orbit.phase"))
        if self.radius < 0:
            raise ZenswarmError(f"orbit.radius must be >= 0, got {self.radius}")

    def position(self, t: float) -> np.ndarray:
        a = self.omega * float(t) + self.phase
        return np.array(self.center) + self.radius * np.array([math.cos(a), math.sin(a)])

    def velocity(self, t: float) -> np.ndarray:
        a = self.omega * float(t) + self.phase
        return self.radius * self.omega * np.array([-math.sin(a), math.cos(a)])

    def to_dict(self) -> dict:
        return {"orbit": {"center": list(self.center), "radius": self.radius, "omega": self.omega,
                          "phase": self.phase}}


@dataclass(frozen=True)
class Keyframes:
    times: tuple[float, ...]           # strictly increasing
    points: tuple[tuple[float, float], ...]

    def __post_init__(self):
        times = tuple(_finite(x, f"keyframes.times[{i}]") for i, x in enumerate(self.times))
        points = tuple(_vec2(p, f"keyframes.points[{i}]") for i, p in enumerate(self.points))
        if not times or len(times) != len(points):
            raise ZenswarmError(f"keyframes: need as many times as points (at least one), "
                                f"got {len(times)} and {len(points)}")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ZenswarmError(f"keyframes.times must be strictly increasing, got {list(times)}")
        _fix(self, times=times, points=points)

    def _segment(self, t: float) -> int:
        """Index k of the segment [times[k], times[k+1]) holding t, or -1 / len-1 outside."""
        return int(np.searchsorted(self.times, float(t), side="right")) - 1

    def position(self, t: float) -> np.ndarray:
        x = np.interp(float(t), self.times, [p[0] for p in self.points])
        y = np.interp(float(t), self.times, [p[1] for p in self.points])
        return np.array([x, y])

    def velocity(self, t: float) -> np.ndarray:
        k = self._segment(t)
        if k < 0 or k >= len(self.times) - 1:
            return np.zeros(2)
        dt = self.times[k + 1] - self.times[k]
        return (np.array(self.points[k + 1]) - np.array(self.points[k])) / dt

    def to_dict(self) -> dict:
        return {"keyframes": {"times": list(self.times), "points": [list(p) for p in self.points]}}


Motion = Static | ConstantVelocity | Orbit | Keyframes


def _mean_velocity(motion: Motion, t: float) -> np.ndarray:
    if isinstance(motion, ConstantVelocity):
        return np.array(motion.velocity, dtype=float)
    return motion.velocity(t)


@dataclass(frozen=True)
class WeightRamp:
    """Weight moves linearly from the component's ``weight`` at ``t0`` to ``to`` at ``t1``."""

    t0: float
    t1: float
    to: float

    def __post_init__(self):
        _fix(self, t0=_finite(self.t0, "weight_ramp.t0"), t1=_finite(self.t1, "weight_ramp.t1"),
             to=_finite(self.to, "weight_ramp.to"))
        if self.t1 <= self.t0:
            raise ZenswarmError(f"weight_ramp.t1 must be > t0, got {self.t1} <= {self.t0}")
        if self.to < 0:
            raise ZenswarmError(f"weight_ramp.to must be >= 0, got {self.to}")

    def to_dict(self) -> dict:
        return {"t0": self.t0, "t1": self.t1, "to": self.to}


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
        return _mean_velocity(self.motion, t)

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
        target = _vec2(target, "target")
        over = _finite(over, "over")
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
        d = _table(d, where, ("floor", "gaussian"), ())
        floor = _finite(d.get("floor", 0.01), f"{where}.floor")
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
        d = q[None] - self.means[:, None, :]                            # (K, N, 2)
        s = np.matmul(d, self.inv)                                      # Sigma^{-1} d (symmetric)
        n = self.norm[:, None] * np.exp(-0.5 * (s[..., 0] * d[..., 0] + s[..., 1] * d[..., 1]))
        return n, s

    def phi(self, q) -> np.ndarray:
        q = _points(q)
        flat = q.reshape(-1, 2)
        n, _ = self._gauss(flat)
        return (self.floor + self.weights @ n).reshape(q.shape[:-1])

    def phi_and_rate(self, q) -> tuple[np.ndarray, np.ndarray]:
        q = _points(q)
        flat = q.reshape(-1, 2)
        n, s = self._gauss(flat)
        sv = s[..., 0] * self.velocities[:, 0, None] + s[..., 1] * self.velocities[:, 1, None]   # (K, N)
        phi = self.floor + self.weights @ n
        rate = self.weight_rates @ n + self.weights @ (n * sv)
        return phi.reshape(q.shape[:-1]), rate.reshape(q.shape[:-1])

_COMPONENT_KEYS = ("name", "weight", "mean", "sigma", "cov", "velocity", "t0", "orbit", "keyframes", "weight_ramp")


def component_from_dict(g: Mapping, where: str, default_name: str = "g") -> GaussianComponent:
    """One ``[[density.gaussian]]`` table -> GaussianComponent; errors name ``where`` and the key."""
    g = _table(g, where, _COMPONENT_KEYS, ())
    name = g.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ZenswarmError(f"{where}.name must be a non-empty string, got {name!r}")
    weight = _finite(g.get("weight", 1.0), f"{where}.weight")
    if weight < 0:
        raise ZenswarmError(f"{where}.weight must be >= 0, got {weight}")
    cov = _cov(g, where)
    motion = _motion(g, where)
    ramp = None
    if g.get("weight_ramp") is not None:
        r = _table(g["weight_ramp"], f"{where}.weight_ramp", ("t0", "t1", "to"), ("t0", "t1", "to"))
        t0, t1 = _finite(r["t0"], f"{where}.weight_ramp.t0"), _finite(r["t1"], f"{where}.weight_ramp.t1")
        to = _finite(r["to"], f"{where}.weight_ramp.to")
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
        s = _finite(g["sigma"], f"{where}.sigma")
        if s <= 0:
            raise ZenswarmError(f"{where}.sigma must be > 0, got {s}")
        return ((s * s, 0.0), (0.0, s * s))
    m = g["cov"]
    if isinstance(m, str) or not hasattr(m, "__len__") or len(m) != 2:
        raise ZenswarmError(f"{where}.cov must be a 2x2 matrix [[sxx, sxy], [sxy, syy]], got {m!r}")
    (a, b), (c, d) = _vec2(m[0], f"{where}.cov[0]"), _vec2(m[1], f"{where}.cov[1]")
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
        mean = _vec2(g["mean"], f"{where}.mean")
        if kind == "static":
            return Static(mean)
        return ConstantVelocity(mean, _vec2(g["velocity"], f"{where}.velocity"),
                                _finite(g.get("t0", 0.0), f"{where}.t0"))
    if kind == "orbit":
        o = _table(g["orbit"], f"{where}.orbit", ("center", "radius", "omega", "phase"),
                   ("center", "radius", "omega"))
        radius = _finite(o["radius"], f"{where}.orbit.radius")
        if radius < 0:
            raise ZenswarmError(f"{where}.orbit.radius must be >= 0, got {radius}")
        return Orbit(_vec2(o["center"], f"{where}.orbit.center"), radius,
                     _finite(o["omega"], f"{where}.orbit.omega"), _finite(o.get("phase", 0.0), f"{where}.orbit.phase"))
    k = _table(g["keyframes"], f"{where}.keyframes", ("times", "points"), ("times", "points"))
    times = tuple(_finite(x, f"{where}.keyframes.times[{i}]") for i, x in enumerate(k["times"]))
    points = tuple(_vec2(p, f"{where}.keyframes.points[{i}]") for i, p in enumerate(k["points"]))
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
