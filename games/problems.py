"""Problem files for the game CLIs (strict TOML via ``core.config``; a typo names key and line).

``games/data/zvd_report.toml`` is the section-3.4 case with our documented initial positions;
``games/data/relay_fig20.toml`` a three-pursuer relay-evasion case like figure 20.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from zenswarm.core.config import load_toml
from zenswarm.core.wind import wind_from_dict

DATA = Path(__file__).resolve().parent / "data"


class Target(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    position: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)


class Pursuers(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    positions: list[tuple[float, float]]
    airspeed: float = 1.0
    idle: str = "drift"


class Sim(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    dt: float = 0.01
    t_max: float = 30.0
    capture_radius: float = 0.01


class ZvdProblem(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    pursuers: Pursuers
    wind: dict = msgspec.field(default_factory=lambda: {"kind": "uniform", "velocity": [0.0, 0.0]})
    target: Target = Target()
    sim: Sim = Sim()
    description: str = ""

    def wind_model(self):
        return wind_from_dict(self.wind)


class Evader(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    position: tuple[float, float]


class RelayEvasionProblem(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """Active pursuer first in ``pursuers``; the others are stationary guards (section 3.2)."""

    pursuers: list[tuple[float, float]]
    evader: Evader
    capture_radius: float = 0.05
    nodes: int = 60
    description: str = ""


class MultiPursuerProblem(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """Pursuer positions in the evader's frame (y along her velocity), section 3.1 / eq. 63-77."""

    pursuers: list[tuple[float, float]]
    description: str = ""


def load_zvd_problem(path) -> ZvdProblem:
    return load_toml(path, ZvdProblem)


def load_relay_evasion_problem(path) -> RelayEvasionProblem:
    return load_toml(path, RelayEvasionProblem)


def load_multi_pursuer_problem(path) -> MultiPursuerProblem:
    return load_toml(path, MultiPursuerProblem)
