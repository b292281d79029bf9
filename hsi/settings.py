"""The ``[leader_follower]`` scenario table: the team, its graph, the marks, the law and the force map.

Defaults reproduce the report's experiment (§2.1, Figures 3 and 5): five robots numbered 0-4 from
left to right, a triangle 1-2-3 with a pendant robot on each side (0 joined only to 1, 4 only to
3), the right-most robot 4 is the leader, two target marks. The report points out that this graph
is not rigid (the pendants swing), which is what makes M~ vary as the operator drives.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi.haptics import MAPS
from zenswarm.hsi.rigidity import as_edges, as_leaders, as_positions, is_connected

REPORT_POSITIONS = [[0.0, 0.0], [0.3, 0.0], [0.45, 0.26], [0.6, 0.0], [0.9, 0.0]]
REPORT_EDGES = [[0, 1], [1, 2], [2, 3], [1, 3], [3, 4]]


class LeaderFollower(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """[leader_follower]; ``positions`` default to the scenario's [agents] positions (or, with no
    scenario, the report's five); ``resolved()`` fills them in and checks the graph against them."""

    positions: list[list[float]] | None = None
    edges: list[list[int]] = msgspec.field(default_factory=lambda: [list(e) for e in REPORT_EDGES])
    leaders: list[int] = msgspec.field(default_factory=lambda: [4])
    marks: list[list[float]] = msgspec.field(default_factory=lambda: [[1.6, 0.6], [1.6, -0.6]])
    mark_radius_m: float = 0.05
    gain: float = 40.0            # follower law k, 1/(m^2 s) (followers.keep_distances)
    vmax_m_s: float = 0.3         # robot speed limit
    device_gain: float = 10.0     # leader speed (m/s) per metre of device deflection
    map: str = "exp"              # linear (eq. 5) | exp (eq. 6)
    alpha: float = -0.5
    H: float = 1.0
    rate_hz: float = 20.0         # control rate: agents, operator and device
    device: str = "scripted"      # scripted | keyboard | joystick (a game controller, /dev/input/js*)
    script: str = "leader_follower_path.toml"   # timed path, relative to the scenario file
    duration_s: float = 40.0

    def __post_init__(self):
        if self.positions is not None:
            self._check_graph()
        if self.map not in MAPS:
            raise ZenswarmError(f"leader_follower.map must be one of {', '.join(MAPS)}, got {self.map!r}")
        if self.device not in ("scripted", "keyboard", "joystick"):
            raise ZenswarmError(f"leader_follower.device must be scripted, keyboard or joystick, got {self.device!r}")
        for name in ("gain", "vmax_m_s", "device_gain", "H", "rate_hz", "duration_s", "mark_radius_m"):
            if not getattr(self, name) > 0:
                raise ZenswarmError(f"leader_follower.{name} must be > 0, got {getattr(self, name)}")

    def _check_graph(self) -> None:
        x = as_positions(self.positions)
        edges = as_edges(self.edges, x.shape[0])
        as_leaders(self.leaders, x.shape[0])
        if not is_connected(x.shape[0], edges):
            raise ZenswarmError("leader_follower.edges: the graph must be connected")
        if any(len(m) != x.shape[1] for m in self.marks):
            raise ZenswarmError(f"leader_follower.marks must be points of dimension {x.shape[1]}")

    def resolved(self, positions=None) -> "LeaderFollower":
        """These settings with positions filled in (own, else ``positions``, else the report's) and checked."""
        if self.positions is not None:
            return self
        chosen = REPORT_POSITIONS if positions is None else [list(map(float, p)) for p in positions]
        out = msgspec.structs.replace(self, positions=[list(p) for p in chosen])
        out._check_graph()
        return out


class _Table(msgspec.Struct):
    leader_follower: LeaderFollower | None = None


def load_leader_follower(path: str | Path) -> LeaderFollower:
    """The scenario's [leader_follower] table, validated here (the core schema keeps it raw), with
    the team's positions taken from [agents] unless the table gives its own. Errors name the key
    and its line, as ``load_scenario``'s do."""
    from zenswarm.core.config import convert_dict
    from zenswarm.core.scenario import load_scenario

    scenario = load_scenario(path)
    table = convert_dict({"leader_follower": scenario.leader_follower}, _Table, str(path), Path(path).read_text())
    settings = table.leader_follower or LeaderFollower()
    try:
        return settings.resolved(scenario.initial_positions() if settings.positions is None else None)
    except ZenswarmError as exc:
        raise ZenswarmError(f"{path}: {exc}") from None
