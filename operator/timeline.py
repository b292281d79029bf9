"""Scripted density timelines: ``zenswarm operator play TIMELINE.toml``.

    [[step]]
    at = 2.0                                        # sim seconds
    do = "density move blob --to 0.8,0.8 --over 2"  # any operator command

Steps run in time order; each waits for the sim clock to reach ``at``.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from zenswarm.core.config import load_toml
from zenswarm.core.errors import ZenswarmError


class Step(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    at: float
    do: str


class Timeline(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    step: list[Step] = []


def load_timeline(path: str | Path) -> list[Step]:
    steps = sorted(load_toml(path, Timeline).step, key=lambda s: s.at)
    for i, s in enumerate(steps):
        if s.at < 0 or not s.do.strip():
            raise ZenswarmError(f"{path}: step[{i}] needs at >= 0 and a command in 'do'")
        if s.do.split()[0] in ("play", "console"):
            raise ZenswarmError(f"{path}: step[{i}]: '{s.do.split()[0]}' cannot run inside a timeline")
    return steps
