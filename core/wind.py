"""Wind (flow) fields shared by the simulator, the pursuit library and the reachability solver.

Every model evaluates the wind and its spatial Jacobian exactly, vectorised over points:

    velocity(x, t) -> (..., 2)      x: (..., 2) positions in metres, t: seconds
    jacobian(x, t) -> (..., 2, 2)   d w / d x

Models (report section 3.3-3.5):
- ``UniformWind``  w(t), constant or given as expressions of t (e.g. the section-3.4 wind
  ``["-0.2 - 0.2*cos(t)", "0.3"]``); ``displacement(t0, t1)`` integrates it.
- ``AffineWind``   w(x) = A x + b (the linearised flow of section 3.3).
- ``VortexWind``   eq. 133-134: w(x) = w0 + sum_i omega_i A_i (x - x_i),
  omega_i = 1 / max(r_i^2, |x - x_i|^2): linear inside each disk, decaying as 1/|d| outside.

``wind_from_dict`` / ``to_dict`` give the plain-dict (TOML, JSON, wire) form:

    >>> w = wind_from_dict({"kind": "uniform", "velocity": ["-0.2 - 0.2*cos(t)", "0.3"]})
    >>> w.velocity([0.0, 0.0], 0.0).round(6).tolist()
    [-0.4, 0.3]
    >>> wind_from_dict(w.to_dict()) == w
    True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.expr import compile_expression


def _vector2(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ZenswarmError(f"{name}: expected two finite numbers, got {value!r}")
    return arr


def _matrix2(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.size == 4:
        arr = arr.reshape(2, 2)
    if arr.shape != (2, 2) or not np.all(np.isfinite(arr)):
        raise ZenswarmError(f"{name}: expected a finite 2x2 matrix, got {value!r}")
    return arr


def _points(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != 2:
        raise ZenswarmError(f"wind: positions must have a last axis of length 2, got shape {x.shape}")
    return x


@dataclass(frozen=True, eq=False)
class UniformWind:
    """Spatially uniform wind w(t). ``components`` are numbers or expressions of t (strings)."""

    components: tuple[float | str, float | str] = (0.0, 0.0)
    _functions: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.components) != 2:
            raise ZenswarmError(f"uniform wind: expected two components, got {self.components!r}")
        functions = []
        for axis, c in zip("xy", self.components):
            if isinstance(c, str):
                functions.append(compile_expression(c, "t"))
            else:
                value = float(c)
                if not np.isfinite(value):
                    raise ZenswarmError(f"uniform wind: component {axis} is not finite")
                functions.append(lambda t, v=value: v + 0.0 * np.asarray(t, dtype=float))
        object.__setattr__(self, "_functions", tuple(functions))

    is_uniform = True

    @property
    def is_constant(self) -> bool:
        return not any(isinstance(c, str) for c in self.components)

    def at(self, t: float) -> np.ndarray:
        """w(t) as a (2,) array."""
        return np.array([float(f(t)) for f in self._functions])

    def at_many(self, times) -> np.ndarray:
        """w at many times at once, (k, 2) for k times (vectorised; used by quadratures)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        return np.stack([np.broadcast_to(np.asarray(f(times), dtype=float), times.shape)
                         for f in self._functions], axis=-1)

    def velocity(self, x, t: float) -> np.ndarray:
        x = _points(x)
        return np.broadcast_to(self.at(t), x.shape).copy()

    def jacobian(self, x, t: float) -> np.ndarray:
        return np.zeros(_points(x).shape + (2,))

    def displacement(self, t0: float, t1: float) -> np.ndarray:
        """Integral of w over [t0, t1] (exact for constant wind, adaptive quadrature otherwise)."""
        from scipy.integrate import quad  # lazily: agents that never integrate the wind skip scipy (~0.3 s)

        if self.is_constant:
            return self.at(t0) * (t1 - t0)
        return np.array([quad(lambda s, f=f: float(f(s)), t0, t1, epsabs=1e-12, epsrel=1e-12)[0]
                         for f in self._functions])

    def to_dict(self) -> dict:
        return {"kind": "uniform", "velocity": list(self.components)}

    def __eq__(self, other):
        return isinstance(other, UniformWind) and self.components == other.components

    def __hash__(self):
        return hash(self.components)


@dataclass(frozen=True, eq=False)
class AffineWind:
    """w(x) = A x + b, constant in time."""

    A: np.ndarray
    b: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self):
        object.__setattr__(self, "A", _matrix2(self.A, "affine wind A"))
        object.__setattr__(self, "b", _vector2(self.b, "affine wind b"))

    is_uniform = False

    def velocity(self, x, t: float = 0.0) -> np.ndarray:
        return _points(x) @ self.A.T + self.b

    def jacobian(self, x, t: float = 0.0) -> np.ndarray:
        return np.broadcast_to(self.A, _points(x).shape + (2,)).copy()

    def to_dict(self) -> dict:
        return {"kind": "affine", "A": self.A.tolist(), "b": self.b.tolist()}

    def __eq__(self, other):
        return isinstance(other, AffineWind) and np.array_equal(self.A, other.A) and np.array_equal(self.b, other.b)


@dataclass(frozen=True)
class Vortex:
    center: tuple[float, float]
    radius: float
    A: tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, eq=False)
class VortexWind:
    """The generalised Rankine vortex mixture of eq. 133-134."""

    centers: np.ndarray  # (n, 2)
    radii: np.ndarray  # (n,)
    matrices: np.ndarray  # (n, 2, 2)
    w0: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self):
        centers = np.asarray(self.centers, dtype=float).reshape(-1, 2)
        radii = np.asarray(self.radii, dtype=float).reshape(-1)
        matrices = np.asarray(self.matrices, dtype=float).reshape(-1, 2, 2)
        if not (len(centers) == len(radii) == len(matrices)):
            raise ZenswarmError("vortex wind: centers, radii and matrices must have the same length")
        if not (np.all(np.isfinite(centers)) and np.all(np.isfinite(matrices))):
            raise ZenswarmError("vortex wind: centers and matrices must be finite")
        if np.any(~np.isfinite(radii)) or np.any(radii <= 0):
            raise ZenswarmError(f"vortex wind: every radius must be positive, got {radii.tolist()}")
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "matrices", matrices)
        object.__setattr__(self, "w0", _vector2(self.w0, "vortex wind w0"))

    is_uniform = False

    def _parts(self, x):
        x = _points(x)
        d = x[..., None, :] - self.centers  # (..., n, 2)
        r2 = np.einsum("...i,...i->...", d, d)  # (..., n)
        inside = r2 < self.radii**2
        omega = 1.0 / np.where(inside, self.radii**2, r2)
        Ad = np.einsum("nij,...nj->...ni", self.matrices, d)  # (..., n, 2)
        return x, d, r2, inside, omega, Ad

    def velocity(self, x, t: float = 0.0) -> np.ndarray:
        _, _, _, _, omega, Ad = self._parts(x)
        return self.w0 + np.einsum("...n,...ni->...i", omega, Ad)

    def jacobian(self, x, t: float = 0.0) -> np.ndarray:
        _, d, r2, inside, omega, Ad = self._parts(x)
        J = np.einsum("...n,nij->...ij", omega, self.matrices)
        # outside a disk omega = 1/|d|^2, so d omega / dx = -2 d / |d|^4
        domega = np.where(inside[..., None], 0.0, -2.0 * d * (omega**2)[..., None])
        return J + np.einsum("...ni,...nj->...ij", Ad, domega)

    def to_dict(self) -> dict:
        return {
            "kind": "vortex",
            "w0": self.w0.tolist(),
            "vortices": [
                {"center": c.tolist(), "radius": float(r), "A": A.tolist()}
                for c, r, A in zip(self.centers, self.radii, self.matrices)
            ],
        }

    def __eq__(self, other):
        return isinstance(other, VortexWind) and self.to_dict() == other.to_dict()


Wind = UniformWind | AffineWind | VortexWind

#: The report's three-vortex field of section 3.5.
REPORT_VORTICES = {
    "kind": "vortex",
    "w0": [0.0, 0.0],
    "vortices": [
        {"center": [3.0, 2.0], "radius": 3.0, "A": [[0.0, 0.3], [-0.15, 0.0]]},
        {"center": [-3.0, 4.0], "radius": 2.0, "A": [[0.4, 0.2], [0.0, -0.2]]},
        {"center": [0.0, -5.0], "radius": 3.0, "A": [[0.2, 0.1], [-0.2, 0.2]]},
    ],
}


def wind_from_dict(spec: dict) -> Wind:
    """Build a wind model from its plain-dict form; unknown kinds or keys name themselves, and a
    value of the wrong shape or type is a ZenswarmError naming the kind (never a TypeError from
    deep inside numpy: scenario files reach here)."""
    if not isinstance(spec, dict):
        raise ZenswarmError(f"wind: expected a table, got {spec!r}")
    spec = dict(spec)
    kind = spec.pop("kind", "uniform")
    allowed = {"uniform": {"velocity"}, "affine": {"A", "b"}, "vortex": {"w0", "vortices"}}
    if not isinstance(kind, str) or kind not in allowed:
        raise ZenswarmError(f"wind: unknown kind {kind!r} (expected one of: {', '.join(allowed)})")
    extra = set(spec) - allowed[kind]
    if extra:
        raise ZenswarmError(f"wind ({kind}): unknown key {sorted(extra)[0]!r} (allowed: {', '.join(sorted(allowed[kind]))})")
    try:
        return _wind_of_kind(kind, spec)
    except (TypeError, ValueError, KeyError, IndexError) as exc:
        keys = ", ".join(sorted(allowed[kind]))
        raise ZenswarmError(f"wind ({kind}): invalid {keys}: {exc}") from None


def _wind_of_kind(kind: str, spec: dict) -> Wind:
    if kind == "uniform":
        velocity = spec.get("velocity", [0.0, 0.0])
        if not isinstance(velocity, list | tuple) or len(velocity) != 2:
            raise ZenswarmError(f"wind (uniform): velocity must be two numbers or expressions of t, got {velocity!r}")
        return UniformWind(tuple(v if isinstance(v, str) else float(v) for v in velocity))
    if kind == "affine":
        if "A" not in spec:
            raise ZenswarmError("wind (affine): missing key 'A'")
        return AffineWind(spec["A"], spec.get("b", [0.0, 0.0]))
    vortices = spec.get("vortices", [])
    if not isinstance(vortices, list | tuple) or not all(isinstance(v, dict) for v in vortices):
        raise ZenswarmError(f"wind (vortex): vortices must be a list of tables, got {vortices!r}")
    for k, v in enumerate(vortices):
        missing = {"center", "radius", "A"} - set(v)
        unknown = set(v) - {"center", "radius", "A"}
        if missing or unknown:
            raise ZenswarmError(f"wind (vortex) vortices[{k}]: missing {sorted(missing)} unknown {sorted(unknown)}")
    return VortexWind(
        centers=[v["center"] for v in vortices] or np.zeros((0, 2)),
        radii=[v["radius"] for v in vortices],
        matrices=[v["A"] for v in vortices] or np.zeros((0, 2, 2)),
        w0=spec.get("w0", [0.0, 0.0]),
    )
