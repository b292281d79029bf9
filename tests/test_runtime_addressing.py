"""The addressed exchange reaches every agent that needs a message (agents/addressing.py).

Brute force: the true Voronoi cells of random swarms (every agent's cell from everyone) say who
must hear whom; the addressing rules, fed only stale, locally known data, must cover them.
"""

import math

import numpy as np
import pytest

from zenswarm.agents.addressing import Heard, state_recipients, waiting_for
from zenswarm.agents.coverage_step import cell_radius, listen_radius
from zenswarm.core.density import Density
from zenswarm.core.keys import agent_exchange_to, agent_exchange_to_sub, exchange_kind
from zenswarm.coverage.cells import voronoi_cell
from zenswarm.coverage.integrals import local_quantities

SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2]]


def cells(pos):
    return [voronoi_cell(SQUARE, pos[i], {j: pos[j] for j in range(len(pos)) if j != i}) for i in range(len(pos))]


@pytest.mark.parametrize("seed", range(6))
def test_every_face_neighbour_and_every_agent_in_the_listen_disk_is_addressed(seed):
    rng = np.random.default_rng(seed)
    n, step, lag = 40, 0.015, int(rng.integers(1, 6))
    old = rng.uniform(0.05, 1.95, (n, 2))
    radii = [float(np.sqrt(((c.polygon - old[i]) ** 2).sum(axis=1)).max()) for i, c in enumerate(cells(old))]
    # everyone moves up to one step per tick for ``lag`` ticks after the states the others hold
    angle = rng.uniform(0, 2 * math.pi, (n, lag))
    new = old + step * np.stack([np.cos(angle).sum(axis=1), np.sin(angle).sum(axis=1)], axis=1) / lag * rng.uniform(0, lag, (n, 1))
    new = np.clip(new, 0.01, 1.99)
    tick = 100
    heard = {j: Heard(tick - lag, float(old[j, 0]), float(old[j, 1]), radii[j]) for j in range(n)}
    true_cells = cells(new)
    missed = []
    for i in range(n):
        to = state_recipients(new[i], tick, {j: h for j, h in heard.items() if j != i}, set(range(n)) - {i}, step)
        for j in range(n):
            if j == i:
                continue
            needs = i in true_cells[j].neighbors or math.dist(new[i], new[j]) <= listen_radius(radii[j], 0.0)
            if needs and j not in to:
                missed.append((i, j))
    assert not missed


def test_the_rules_can_fail_a_stale_radius_misses_a_neighbour():
    # j's advertised radius is far too small: i, a true face neighbour, is not addressed to j
    heard = {1: Heard(tick=9, x=1.0, y=0.0, radius=0.05)}
    true = voronoi_cell([[-1, -1], [3, -1], [3, 1], [-1, 1]], (1.0, 0.0), {0: (0.0, 0.0)})
    assert 0 in true.neighbors
    assert state_recipients((0.0, 0.0), 10, heard, {1}, step=0.01) == set()


def test_waiting_skips_far_broadcasters_the_dead_and_the_long_silent():
    # heard_at counts the receiver's own ticks: 5 was heard 4 of them ago (its sim tick is older:
    # it lags), 4 ten ago
    heard = {1: Heard(10, 0.1, 0.0, 0.2, 10), 2: Heard(10, 1.5, 0.0, 0.2, 10), 3: Heard(10, 0.0, 0.1, 0.2, 10),
             4: Heard(2, 0.0, 0.2, 0.2, 1), 5: Heard(3, 0.2, 0.2, 0.2, 7)}
    assert waiting_for(11, heard, alive={1, 2, 4, 5}, p=(0.0, 0.0), radius=0.5, recent=5) == {1, 5}


def test_tvd_d1_step_is_the_same_from_addressed_and_from_all_positions():
    # the cell and its derivatives from the addressed positions equal those from everyone's
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.05, 1.95, (30, 2))
    dens = Density.from_dict({"floor": 0.1, "gaussian": [{"name": "g", "sigma": 0.4, "mean": [1.0, 1.2]}]})
    step = 0.015
    radii = [cell_radius(local_quantities(SQUARE, pos[i], {j: pos[j] for j in range(30) if j != i}, dens, 0.0))
             for i in range(30)]
    heard = {j: Heard(9, float(pos[j, 0]), float(pos[j, 1]), radii[j]) for j in range(30)}
    for i in range(30):
        senders = {j for j in range(30) if j != i and i in state_recipients(pos[j], 10, {i: heard[i]}, {i}, step)}
        full = local_quantities(SQUARE, pos[i], {j: pos[j] for j in range(30) if j != i}, dens, 0.0)
        part = local_quantities(SQUARE, pos[i], {j: pos[j] for j in senders}, dens, 0.0)
        assert len(senders) < 29 or i == 0
        assert set(full.dcdp) == set(part.dcdp)
        np.testing.assert_allclose(part.centroid, full.centroid, rtol=0, atol=1e-12)


def test_addressed_keys_reach_only_their_recipients():
    import zenoh

    sub = zenoh.KeyExpr(agent_exchange_to_sub("t", 7))
    assert sub.intersects(zenoh.KeyExpr(agent_exchange_to("t", 3, "law", 7)))
    assert sub.intersects(zenoh.KeyExpr(agent_exchange_to("t", 3, "state", 7)))
    for other in (17, 70, 1):
        assert not sub.intersects(zenoh.KeyExpr(agent_exchange_to("t", 3, "state", other)))
    assert exchange_kind(agent_exchange_to("t", 3, "state", 4)) == "state"
    with pytest.raises(ValueError, match="'state' or 'law'"):
        agent_exchange_to("t", 3, "cmd", 4)
