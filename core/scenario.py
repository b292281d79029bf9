r"""The one scenario-file schema every zenswarm process reads (``load_scenario(path) -> Scenario``).

One ``msgspec.Struct`` per TOML table, each declared ``forbid_unknown_fields=True, frozen=True``
and every table optional with defaults, so a typo is an error naming key and line (see
``core/config.py``) and a file only states what differs from the defaults. Areas add their own
tables by adding one Struct and one field of ``Scenario`` (additive edits only):

    [domain] [agents] [[density.gaussian]] [control]      coverage (this file's first tables)
    [sim] [network] [launch] [runtime]                    runtime
    [wind] [uav] [pursuit] [evader]                       mavlink
    [ros2] [ros2.clicked_point] [[ros2.robot]]            ros2 (core/scenario_ros2.py)
    [leader_follower]                                     hsi (kept raw here: hsi/settings.py
                                                          validates it, so core imports no area)

Value checks that go beyond types (sigma > 0, convex domain, agents inside it) run in
``Scenario.__post_init__`` and come out as one-line ``ScenarioError``\ s naming the field.

    >>> s = convert_toml_text('[agents]\ncount = 3\nseed = 1\n[control]\nlaw = "lloyd"\n', Scenario)
    >>> s.control.law, s.initial_positions().shape, s.density_field().floor
    ('lloyd', (3, 2), 0.01)
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from zenswarm.core.config import convert_toml_text, load_toml
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import convex_polygon, inside_convex
from zenswarm.core.scenario_ros2 import Ros2Spec, check_ros2
from zenswarm.core.scenario_runtime import (
    LaunchSpec,
    NetworkSpec,
    RuntimeSpec,
    SimSpec,
    check_runtime,
    check_runtime_tables,
)
from zenswarm.core.scenario_uav import EvaderSpec, PursuitSpec, UavSpec, check_uav_tables
from zenswarm.core.wire import MAX_ID

__all__ = ["Scenario", "Domain", "Agents", "DensitySpec", "GaussianSpec", "Control", "load_scenario",
           "convert_toml_text", "LAWS", "user_law_parts"]

LAWS = ("lloyd", "tvd-c", "tvd-d1", "khop")

#: a user-written law (``agents/user_law.py``): "package.module:function", dotted Python names
_USER_LAW = re.compile(r"([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*):([A-Za-z_]\w*)")


def user_law_parts(law: str) -> tuple[str, str] | None:
    """("package.module", "function") for a user law, None for a built-in one; a value with ':'
    that is not of that form is a ``ZenswarmError``.

    >>> user_law_parts("spread_law:spread"), user_law_parts("tvd-d1")
    (('spread_law', 'spread'), None)
    """
    if ":" not in law:
        return None
    m = _USER_LAW.fullmatch(law)
    if m is None:
        raise ZenswarmError(f"control.law {law!r}: a user law is 'package.module:function' (dotted Python names)")
    return m.group(1), m.group(2)

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)


class Domain(msgspec.Struct, **_STRUCT):
    """[domain] the convex workspace D (metres), either orientation."""
    polygon: list[list[float]] = msgspec.field(default_factory=lambda: [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


class Agents(msgspec.Struct, **_STRUCT):
    """[agents] ``count`` + ``seed`` (uniform random in the domain) or explicit ``positions``."""
    count: int | None = None
    seed: int = 0
    positions: list[list[float]] | None = None


class OrbitSpec(msgspec.Struct, **_STRUCT):
    center: list[float]
    radius: float
    omega: float
    phase: float = 0.0


class KeyframesSpec(msgspec.Struct, **_STRUCT):
    times: list[float]
    points: list[list[float]]


class WeightRampSpec(msgspec.Struct, **_STRUCT):
    t0: float
    t1: float
    to: float


class GaussianSpec(msgspec.Struct, omit_defaults=True, **_STRUCT):
    """[[density.gaussian]] one component; see ``core/density.py`` for the meaning of each key."""
    name: str | None = None
    weight: float = 1.0
    mean: list[float] | None = None
    sigma: float | None = None
    cov: list[list[float]] | None = None
    velocity: list[float] | None = None
    t0: float | None = None
    orbit: OrbitSpec | None = None
    keyframes: KeyframesSpec | None = None
    weight_ramp: WeightRampSpec | None = None


class DensitySpec(msgspec.Struct, **_STRUCT):
    """[density] ``floor`` (> 0) plus the [[density.gaussian]] components."""
    floor: float = 0.01
    gaussian: list[GaussianSpec] = msgspec.field(default_factory=list)


class Control(msgspec.Struct, **_STRUCT):
    """[control] the coverage law and its integration."""
    law: str = "tvd-d1"                # one of LAWS, or "package.module:function" (agents/user_law.py)
    kappa: float = 1.0
    hops: int = 2                      # k of the k-hop law (eq. 39)
    dt: float = 0.01
    duration: float = 10.0
    integrator: Literal["rk4", "euler"] = "rk4"
    vmax: float | None = None          # speed saturation (m/s); none by default
    tol: float = 1e-10                 # quadrature tolerance (relative)


class Scenario(msgspec.Struct, **_STRUCT):
    domain: Domain = msgspec.field(default_factory=Domain)
    agents: Agents = msgspec.field(default_factory=Agents)
    density: DensitySpec = msgspec.field(default_factory=DensitySpec)
    control: Control = msgspec.field(default_factory=Control)
    leader_follower: dict | None = None                # hsi: validated by hsi.settings.load_leader_follower
    wind: dict = msgspec.field(default_factory=lambda: {"kind": "uniform", "velocity": [0.0, 0.0]})  # mavlink
    uav: UavSpec = msgspec.field(default_factory=UavSpec)  # mavlink
    pursuit: PursuitSpec = msgspec.field(default_factory=PursuitSpec)  # mavlink
    evader: EvaderSpec = msgspec.field(default_factory=EvaderSpec)  # mavlink
    sim: SimSpec = msgspec.field(default_factory=SimSpec)  # runtime: see core/scenario_runtime.py
    network: NetworkSpec = msgspec.field(default_factory=NetworkSpec)  # runtime
    launch: LaunchSpec = msgspec.field(default_factory=LaunchSpec)  # runtime
    runtime: RuntimeSpec = msgspec.field(default_factory=RuntimeSpec)  # runtime: agents per process
    ros2: Ros2Spec = msgspec.field(default_factory=Ros2Spec)  # ros2: see core/scenario_ros2.py

    def __post_init__(self):
        poly = convex_polygon(self.domain.polygon, "domain.polygon")
        self.density_field()
        a = self.agents
        if a.positions is None and a.count is None:
            raise ZenswarmError("agents: give count (with seed) or positions")
        if a.positions is not None:
            try:
                pts = np.array(a.positions, dtype=float)
            except (ValueError, TypeError):  # ragged rows: numpy's message would not name the key
                pts = np.empty(0)
            if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
                raise ZenswarmError("agents.positions must be a non-empty list of [x, y] points")
            if a.count is not None and a.count != len(pts):
                raise ZenswarmError(f"agents.count = {a.count} but {len(pts)} positions are given")
            outside = np.flatnonzero(~inside_convex(poly, pts, 1e-12))
            if len(outside):
                raise ZenswarmError(f"agents.positions[{outside[0]}] = {a.positions[outside[0]]} is outside the domain")
        elif not 1 <= a.count <= MAX_ID + 1:  # ids travel as 0..MAX_ID
            raise ZenswarmError(f"agents.count must be in 1..{MAX_ID + 1}, got {a.count}")
        c = self.control
        if c.law not in LAWS and user_law_parts(c.law) is None:
            raise ZenswarmError(f"control.law must be one of {', '.join(LAWS)} or 'package.module:function' "
                                f"(a law you write), got {c.law!r}")
        for name in ("kappa", "dt", "duration"):
            value = getattr(c, name)
            if not (np.isfinite(value) and value > 0):
                raise ZenswarmError(f"control.{name} must be > 0, got {value}")
        if c.hops < 1:
            raise ZenswarmError(f"control.hops must be >= 1, got {c.hops}")
        if c.vmax is not None and not c.vmax > 0:
            raise ZenswarmError(f"control.vmax must be > 0, got {c.vmax}")
        if not 0 < c.tol < 1:
            raise ZenswarmError(f"control.tol must be in (0, 1), got {c.tol}")
        check_uav_tables(self.wind, self.uav, self.pursuit, self.evader)
        check_runtime_tables(self.sim, self.network, self.launch)
        check_runtime(self.runtime)
        check_ros2(self.ros2, len(a.positions) if a.positions is not None else a.count)

    def domain_polygon(self) -> np.ndarray:
        """The domain as a counter-clockwise (m, 2) array."""
        return convex_polygon(self.domain.polygon, "domain.polygon")

    def density_field(self) -> Density:
        """The [density] table as a ``Density`` (validated; errors name density.gaussian[i].key)."""
        return Density.from_dict(msgspec.to_builtins(self.density))

    def initial_positions(self) -> np.ndarray:
        """(n, 2): the given positions, or ``count`` uniform samples in the domain from ``seed``."""
        if self.agents.positions is not None:
            return np.array(self.agents.positions, dtype=float)
        poly = self.domain_polygon()
        rng = np.random.default_rng(self.agents.seed)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        out = np.empty((0, 2))
        while len(out) < self.agents.count:
            q = rng.uniform(lo, hi, size=(2 * self.agents.count, 2))
            out = np.vstack([out, q[inside_convex(poly, q)]])
        return out[: self.agents.count]


def tables_of(path: str | Path) -> set[str]:
    """The top-level tables a scenario file names (what it is about: [uav], [pursuit], ...)."""
    import tomllib

    with open(path, "rb") as f:
        return set(tomllib.load(f))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file; any problem is a ``ScenarioError`` naming file and key."""
    return load_toml(path, Scenario)
