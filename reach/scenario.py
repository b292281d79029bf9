r"""The reach-game problem file (``zenswarm reach ttc --scenario FILE``), validated strictly.

A TOML file of its own kind (not the process scenario of ``core/scenario.py``): a box and grid, the
two players, the wind (any ``core/wind.py`` kind: uniform constant or w(t) as expressions of t,
affine, or a vortex list) and optional game and solver settings. A typo in a key is an error naming
key and line; bad values get one-line errors that say what to change.

    >>> text = '''
    ... [domain]
    ... x = [-5.0, 5.0]
    ... y = [-5.0, 5.0]
    ... grid = 51
    ... [pursuer]
    ... start = [-1.0, 0.0]
    ... speed = 1.0
    ... [evader]
    ... start = [1.0, 0.0]
    ... speed = 0.5
    ... [wind]
    ... kind = "uniform"
    ... velocity = ["0.1*cos(t)", 0.0]
    ... '''
    >>> problem = parse_problem(text)
    >>> problem.game.grid.shape, problem.game.evader.speed, problem.analytic_ttc()
    ((51, 51), 0.5, 4.0)
    >>> parse_problem(text.replace("speed = 0.5", "sped = 0.5"))
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ScenarioError: <string>:11: unknown key 'sped' in [evader]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from zenswarm.core.config import convert_toml_text, load_toml, locate
from zenswarm.core.errors import ScenarioError, ZenswarmError
from zenswarm.core.wind import wind_from_dict
from zenswarm.reach.capture import Player, ReachGame
from zenswarm.reach.grid import Grid
from zenswarm.reach.solver import SolverSettings

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)


class DomainSpec(msgspec.Struct, **_STRUCT):
    x: list[float]
    y: list[float]
    grid: int = 201


class PlayerSpec(msgspec.Struct, **_STRUCT):
    start: list[float]
    speed: float


class GameSpec(msgspec.Struct, **_STRUCT):
    capture_radius: float = 0.0
    t_max: float = 60.0


class SolverSpec(msgspec.Struct, **_STRUCT):
    preset: str = "high"
    scheme: str | None = None
    hamiltonian: str | None = None
    cfl: float | None = None
    band: float | None = None
    full_grid: bool = False
    reinit_every: int | None = None
    dtype: str | None = None  # "float32" (default) or "float64" where accuracy needs it


class ProblemFile(msgspec.Struct, **_STRUCT):
    domain: DomainSpec
    pursuer: PlayerSpec
    evader: PlayerSpec
    wind: dict[str, Any] = msgspec.field(default_factory=lambda: {"kind": "uniform", "velocity": [0.0, 0.0]})
    game: GameSpec = msgspec.field(default_factory=GameSpec)
    solver: SolverSpec = msgspec.field(default_factory=SolverSpec)
    title: str = ""


@dataclass(frozen=True, eq=False)
class ReachProblem:
    game: ReachGame
    settings: SolverSettings
    title: str
    wind_max: float

    def analytic_ttc(self) -> float | None:
        """|X_E0 - X_P0| / (u - v) (minus the capture radius): exact in uniform wind, any w(t)."""
        g = self.game
        if not g.wind.is_uniform or g.pursuer.speed <= g.evader.speed:
            return None
        d = math.dist(g.pursuer.start, g.evader.start) - g.capture_radius
        return max(d, 0.0) / (g.pursuer.speed - g.evader.speed)

    def upper_bound(self) -> float | None:
        """Theorem 3 (eq. 124): |X_E0 - X_P0| / (u - v - lambda) when lambda = max |w| < u - v."""
        g = self.game
        margin = g.pursuer.speed - g.evader.speed - self.wind_max
        return math.dist(g.pursuer.start, g.evader.start) / margin if margin > 0 else None


MAX_GRID = 2001


def load_problem(path: str | Path, grid: int | None = None) -> ReachProblem:
    text = Path(path).read_text() if Path(path).exists() else None
    spec = load_toml(path, ProblemFile)
    return build_problem(spec, str(path), text or "", grid)


def parse_problem(text: str, origin: str = "<string>", grid: int | None = None) -> ReachProblem:
    return build_problem(convert_toml_text(text, ProblemFile, origin), origin, text, grid)


def _where(origin, text, table, key):
    line = locate(text, [table], key) if text else None
    return f"{origin}:{line}" if line else origin


def build_problem(spec: ProblemFile, origin: str = "<dict>", text: str = "", grid: int | None = None) -> ReachProblem:
    """Check values and build the game; every problem names the file, line and field."""
    d = spec.domain
    n = grid if grid is not None else d.grid
    for axis, rng in (("x", d.x), ("y", d.y)):
        if len(rng) != 2 or not rng[0] < rng[1]:
            raise ScenarioError(f"{_where(origin, text, 'domain', axis)}: domain.{axis} must be [min, max] with min < max, got {rng}")
    if not 21 <= n <= MAX_GRID:  # 2001^2 nodes: ~64 MB per field; 40000 (a typo) exhausted 23 GB here
        raise ScenarioError(f"{_where(origin, text, 'domain', 'grid')}: domain.grid must be 21..{MAX_GRID} nodes, got {n}")
    g = Grid.box(d.x, d.y, n)
    h = max(g.spacing)
    players = {}
    for name, p in (("pursuer", spec.pursuer), ("evader", spec.evader)):
        if len(p.start) != 2 or not all(map(math.isfinite, p.start)):
            raise ScenarioError(f"{_where(origin, text, name, 'start')}: {name}.start must be two finite numbers")
        if not (math.isfinite(p.speed) and p.speed > 0):
            raise ScenarioError(f"{_where(origin, text, name, 'speed')}: {name}.speed must be > 0, got {p.speed}")
        if not g.contains(p.start, margin=3 * h):
            raise ScenarioError(
                f"{_where(origin, text, name, 'start')}: {name}.start {p.start} is outside the grid "
                f"x {d.x}, y {d.y} (or within 3 cells of its edge)")
        players[name] = Player(tuple(map(float, p.start)), float(p.speed))
    try:
        wind = wind_from_dict(spec.wind)
    except ZenswarmError as exc:
        raise ScenarioError(f"{origin}: [wind] {exc}") from None
    radius = spec.game.capture_radius
    if radius < 0 or (0 < radius < 2 * h):
        raise ScenarioError(
            f"{_where(origin, text, 'game', 'capture_radius')}: game.capture_radius = {radius} is below 2 grid cells "
            f"(h = {h:.4g}): use a grid of at least {math.ceil(2 * (g.hi[0] - g.lo[0]) / radius) + 1} nodes, "
            f"or capture_radius = 0")
    if not spec.game.t_max > 0:
        raise ScenarioError(f"{_where(origin, text, 'game', 't_max')}: game.t_max must be > 0")
    times = [0.0] if not (wind.is_uniform and not wind.is_constant) else np.linspace(0, spec.game.t_max, 64)
    wmax = max(float(np.max(np.linalg.norm(wind.velocity(g.states, t), axis=-1))) for t in times)
    fastest = max(players["pursuer"].speed, players["evader"].speed)
    if wmax >= fastest:
        raise ScenarioError(
            f"{origin}: [wind] reaches |w| = {wmax:.3g} on the grid, as fast as or faster than both players "
            f"(pursuer {players['pursuer'].speed}, evader {players['evader'].speed}): the fronts of eqs. 126-128 "
            f"then stop expanding and the set-inclusion test of Proposition 3 does not apply")
    s = spec.solver
    try:
        settings = SolverSettings.preset(s.preset)
        changes = {k: v for k, v in (("scheme", s.scheme), ("hamiltonian", s.hamiltonian), ("cfl", s.cfl),
                                     ("band", s.band), ("reinit_every", s.reinit_every), ("dtype", s.dtype))
                   if v is not None}
        if s.full_grid:
            changes["band"] = None
        settings = settings.with_(**changes)
    except ValueError as exc:
        raise ScenarioError(f"{origin}: [solver] {exc}") from None
    game = ReachGame(g, wind, players["pursuer"], players["evader"], float(radius), float(spec.game.t_max))
    return ReachProblem(game, settings, spec.title, wmax)
