"""``zenswarm games``: pursuit-evasion games (owner: games1; this minimal group only carries the hook
until games1's cli/games.py lands on main -- on merge, keep theirs)."""

from __future__ import annotations

import click


@click.group("games", help="Pursuit-evasion games: SPDG, relay, ZVD, flow-field barriers.")
def games() -> None:
    pass


# games2's affine-flow commands (flow-bup, flow-barrier) register themselves on this group.
import zenswarm.cli.games_flow  # noqa: E402,F401
