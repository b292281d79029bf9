"""The coverage role's stepper: Lloyd, TVD-D1 and k-hop for all of a host's agents in one call per tick.

Per tick, with the exchange of ``agents/host.py`` (``agents/stepper.py``: the interface):

1. round 0: each agent's position and cell radius; wait for the live robots last heard within
   some agent's listen radius, however long ago (the first tick, or while an agent has no cell:
   every live robot). An awaited neighbour that missed the round stands in with the position it sent up to
   ``STAND_IN_TICKS`` ticks ago (on a lossy link a resent TCP segment misses the round,
   docs/reliability.md), rather than vanish from the cell;
2. every agent's cell and local quantities from the entries within its listen radius, in one
   compiled call (``agents/host_step.py``); an agent left without a cell holds still this tick
   (counted in ``errors``) while the others go on;
3. each further round: the z vectors, a wait for the face neighbours' entries, one Horner step;
4. the saturated commands, and the listen disks the host must hear next tick.

    >>> rounds_for("tvd-d1", 3), rounds_for("khop", 3), rounds_for("lloyd", 3)
    (1, 3, 0)
    >>> float(listen_radius(0.25, 0.01))            # 2 R plus what two ticks of motion can add
    0.54
    >>> heard = (np.array([1, 2, 3]), np.array([[0.3, 0.5], [0.9, 0.9], [0.1, 0.1]]))
    >>> expected_senders(np.array([[0.25, 0.5]]), np.array([0.5]), heard, 5).nonzero()[0].tolist()
    [1, 3]
    >>> expected_senders(np.array([[0.25, 0.5]]), np.array([0.5]), None, 5).all()   # nothing heard yet: all
    np.True_
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from zenswarm.agents.host_step import DENSE_PAIRS, host_step
from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wire import ENTRY, joined
from zenswarm.coverage.laws import saturate, saturate_rows

log = logging.getLogger(__name__)

#: an awaited neighbour whose position missed this tick's round stands in with the one it sent up
#: to this many ticks ago (it moved at most that many steps since) rather than vanish from the cell
STAND_IN_TICKS = 3


def rounds_for(law: str, hops: int) -> int:
    """Exchange rounds after the position round: 0 (Lloyd), 1 (TVD-D1), k (k-hop)."""
    if law == "lloyd":
        return 0
    if law == "tvd-d1":
        return 1
    if law == "khop":
        if hops < 1:
            raise ZenswarmError(f"khop: hops must be >= 1, got {hops}")
        return int(hops)
    raise ZenswarmError(f"an agent runs lloyd, tvd-d1 or khop, got {law!r} (tvd-c runs in the coordinator)")


def listen_radius(r_cell, step: float):
    """Hear the robots within 2 R (any farther cannot cut the cell) plus what two ticks of motion can add."""
    return 2.0 * r_cell + 4.0 * step


def expected_senders(xy: np.ndarray, need: np.ndarray, last_heard, n: int) -> np.ndarray:
    """(n,) mask: the robots last heard (``last_heard`` = ids, last positions) within some agent's
    ``need`` radius of its position ``xy``; every robot when nothing was heard yet."""
    if last_heard is None:
        return np.ones(n, dtype=bool)
    ids, pts = last_heard
    out = np.zeros(n, dtype=bool)
    if len(ids) * len(xy) <= DENSE_PAIRS:   # small hosts: every distance at once beats building a tree
        d = np.hypot(pts[None, :, 0] - xy[:, None, 0], pts[None, :, 1] - xy[:, None, 1])
        out[ids[(d <= np.asarray(need, float).reshape(-1, 1)).any(axis=0)]] = True
    else:
        from scipy.spatial import cKDTree

        hits = cKDTree(pts).query_ball_point(xy, need)
        out[ids[np.unique(np.concatenate([np.asarray(h, dtype=int) for h in hits] + [np.empty(0, int)]))]] = True
    return out


def command(v, vmax: float | None) -> tuple[float, float]:
    s = saturate(v, vmax)
    return float(s[0]), float(s[1])


@dataclass
class CoverageState:
    """One agent's law state: its last cell radius (None: no cell yet) and centroid error."""

    radius: float | None = None
    centroid_error: float = 0.0


class CoverageStepper(Stepper):
    role = "coverage"
    kernels = True

    def __init__(self, scenario, cfg):
        self.cfg, self.domain, self.n = cfg, scenario.domain_polygon(), len(scenario.initial_positions())
        self.rounds = rounds_for(cfg.law, cfg.hops)
        self.step_m = cfg.max_speed_m_s * cfg.dt_s
        self.last_pos = np.zeros((self.n, 2))          # each robot's last position heard, and when
        self.heard_at = np.full(self.n, -(10 ** 9))
        self.last_step = None                          # the last tick's HostStep (neighbours for the stats)

    def start(self, host) -> list:
        if len(host.agents) * self.n > DENSE_PAIRS:   # a tree will be built: import scipy before the first tick
            from scipy.spatial import cKDTree  # noqa: F401 - not during it (small hosts never need it: 0.13 s of CPU)

        self.host = host
        return []

    def fresh(self, agent_id: int) -> CoverageState:
        return CoverageState()

    def step(self, tick: Tick, agents: list[HostedAgent]) -> Step:
        cfg, k, xy = self.cfg, tick.k, tick.xy
        radius = np.array([a.law.radius or 0.0 for a in agents])
        has_cell = np.array([a.law.radius is not None for a in agents])
        need = listen_radius(radius, self.step_m)
        live = self.host.live_remote()
        known = np.flatnonzero(self.heard_at > -(10 ** 9))     # every robot heard, at its last position
        waits = (live if not has_cell.all() or not len(known) else
                 expected_senders(xy, need, (known, self.last_pos[known]), self.n) & live)
        heard = self._with_stand_ins(k, tick.exchange(0, xy[:, 0], xy[:, 1], radius, waits), waits)
        hid, pts = heard["id"].astype(np.int64), np.stack([heard["a"], heard["b"]], axis=1)
        st = host_step(self.domain, tick.ids, xy, np.where(has_cell, need, np.inf), hid, pts,
                       self.host.density.at(tick.t), tick.t, cfg.tol)
        ok = st.ok
        for row in np.flatnonzero(~ok):
            agents[row].errors += 1
            log.warning("agent %d tick %d: %s; holding still", agents[row].id, k, st.error(int(row)))
        for a, has, r, err, c in zip(agents, ok.tolist(), st.radius().tolist(), st.centroid_error().tolist(),
                                      np.diff(st.indptr).tolist()):
            if has:         # an agent without a cell this tick keeps last tick's radius
                a.law.radius, a.law.centroid_error = r, err
            a.received += c
        self.last_step = st
        e = st.first_vectors(cfg.law, cfg.kappa)
        z = e
        faces = st.face_mask(self.n)
        for rnd in range(1, self.rounds + 1):
            got = tick.exchange(rnd, z[:, 0], z[:, 1], 0.0, faces)
            z_by_id, heard_by_id = np.zeros((self.n, 2)), np.zeros(self.n, dtype=bool)
            z_by_id[got["id"], 0], z_by_id[got["id"], 1], heard_by_id[got["id"]] = got["a"], got["b"], True
            z = np.where(ok[:, None], st.next_vectors(e, z, z_by_id, heard_by_id), 0.0)
        v = saturate_rows(z, cfg.vmax)
        v[~ok] = 0.0
        return Step(v, listen=np.where(has_cell, need + self.step_m, np.inf))

    def _with_stand_ins(self, k: int, got: np.ndarray, awaited: np.ndarray) -> np.ndarray:
        """Round 0's entries, plus the last entry of each awaited robot that missed it if heard recently."""
        self.last_pos[got["id"], 0], self.last_pos[got["id"], 1] = got["a"], got["b"]
        self.heard_at[got["id"]] = k
        missing = awaited.copy()
        missing[got["id"]] = False
        stand = np.flatnonzero(missing & (k - self.heard_at <= STAND_IN_TICKS))
        if not len(stand):
            return got
        extra = np.zeros(len(stand), dtype=ENTRY)
        extra["id"], extra["a"], extra["b"] = stand, self.last_pos[stand, 0], self.last_pos[stand, 1]
        return joined([got, extra])

    def row(self, agent: HostedAgent) -> dict:
        return {"centroid_error_m": agent.law.centroid_error, "neighbors": self._neighbours(agent),
                "cell_mass": self._cell_mass(agent)}

    def _cell_mass(self, a: HostedAgent) -> float:
        st = self.last_step
        row = int(np.searchsorted(st.ids, a.id)) if st is not None and a.failed is None else -1
        return float(st.s.mass[row]) if 0 <= row < len(st.ids) and st.ids[row] == a.id and st.ok[row] else 0.0

    def _neighbours(self, a: HostedAgent) -> list[int]:
        """Agent a's face neighbours in the last tick it ran (worked out here, for the stats, not every tick)."""
        st = self.last_step
        if st is None or a.failed is not None:
            return []
        row = int(np.searchsorted(st.ids, a.id))
        return st.face_neighbours(row) if row < len(st.ids) and st.ids[row] == a.id else []
