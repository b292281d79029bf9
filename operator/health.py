"""The fleet's health: one row per process, from its beats and its token (``core/health.py``).

``fleet_rows`` is the table, a pure function of what was heard (each process's last
``ProcessStats``, when it came, the clock offset it showed) and which process tokens are alive,
at time ``now``:

- ``ok``: its token is alive and its last beat is younger than ``STALE_S``;
- ``stalled``: its token is alive but its beats stopped (SIGSTOP, a loop stuck, a saturated link);
- ``dead``: its token went (it died, or its link to the router broke); the row stays ``KEEP_S``;
- ``silent``: a token but no beat heard yet (starting, or a process that does not beat).

Beats come every 0.2 s, so a stalled or dead process is marked within ``STALE_S`` plus the
reader's own period. ``clock_offset_ms`` is the process's machine's clock minus the reader's,
filtered over every beat of that machine (``core/clock_offset.py``: the largest stamp - received,
so within the smallest transit, a fraction of a millisecond on a LAN); ``clock_flagged`` marks a
machine off by more than ``FLAG_S`` (0.2 s).

    >>> from zenswarm.core.wire import ProcessStats
    >>> sim = Heard(ProcessStats(role="sim", pid=7, machine="base", identity="sim", rate_hz=20.0), 9.9)
    >>> host = Heard(ProcessStats(role="host", pid=8, machine="m3", identity="agents-0-3", ids=[0, 1, 2, 3],
    ...                           rate_hz=19.5, age_p99_ms=4.2, drops=1), 9.0)
    >>> rows = fleet_rows({("sim", 7): sim, ("agents-0-3", 8): host}, {("sim", 7), ("agents-0-3", 8)}, now=10.0,
    ...                   clocks={"base": -0.0003, "m3": 1.9962})
    >>> [(r["role"], r["state"], r["alive"], r["ids"], r["beat_age_ms"]) for r in rows]
    [('sim', 'ok', True, [], 100.0), ('host', 'stalled', False, [0, 1, 2, 3], 1000.0)]
    >>> [(r["machine"], r["clock_offset_ms"], r["clock_flagged"]) for r in rows]
    [('base', -0.3, False), ('m3', 1996.2, True)]
    >>> clock_notes(rows)
    ['clock: m3 runs 1.996 s ahead of this machine (over 0.2 s: check its time sync, docs/deploy.md)']
    >>> fleet_rows({("sim", 7): sim}, set(), now=10.0)[0]["state"], fleet_rows({("sim", 7): sim}, set(), 99.0)
    ('dead', [])
    >>> r = fleet_rows({}, {("operator", 9)}, now=1.0)[0]; r["state"], r["identity"], r["role"], r["link"]
    ('silent', 'operator', '?', 'up')
    >>> ids_text([0, 1, 2, 3, 7, 9, 10])
    '0-3,7,9-10'
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

from zenswarm.core import keys, wire
from zenswarm.core.clock_offset import FLAG_S, ClockOffsets
from zenswarm.core.keys import id_chunks
from zenswarm.core.wire import ProcessStats

STALE_S = 0.6     # three missed beats
KEEP_S = 60.0     # how long a dead process's row stays on the panel
ROLE_ORDER = ("launcher", "hub", "sim", "bridge", "coordinator", "host", "agent", "operator", "console", "viewer")

Key = tuple[str, int]      # (identity, pid), as in keys.health and keys.process_alive


@dataclass(frozen=True)
class Heard:
    msg: ProcessStats
    at_s: float              # the receiver's monotonic clock when the beat came


def ids_text(ids) -> str:
    return ",".join(f"{lo}" if lo == hi else f"{lo}-{hi}" for lo, hi in id_chunks(sorted(ids)))


def fleet_rows(heard: Mapping[Key, Heard], tokens: set[Key], now: float,
               clocks: Mapping[str, float] | None = None) -> list[dict]:
    """One row per process heard or alive, sorted by machine, role, first id and pid; ``clocks``:
    machine -> its clock minus the reader's (s)."""
    clocks = clocks or {}
    rows = []
    for key in set(heard) | set(tokens):
        h = heard.get(key)
        age = (now - h.at_s) if h is not None else math.inf
        up = key in tokens
        if not up and age > KEEP_S:
            continue
        state = "dead" if not up else "silent" if h is None else "stalled" if age > STALE_S else "ok"
        m = h.msg if h is not None else None
        offset = clocks.get(m.machine) if m else None
        rows.append({
            "machine": m.machine if m else "", "role": m.role if m else "?", "ids": list(m.ids) if m else [],
            "identity": m.identity if m and m.identity else key[0], "pid": key[1],
            "rate_hz": _round(m.rate_hz if m else None, 2), "age_p99_ms": _round(m.age_p99_ms if m else None, 2),
            "drops": m.drops if m else None, "restarts": m.restarts if m else None,
            "alive": state == "ok", "state": state, "link": "up" if up else "down",
            "clock_offset_ms": round(offset * 1000, 1) if offset is not None else None,
            "clock_flagged": offset is not None and abs(offset) > FLAG_S,
            "beat_age_ms": round(age * 1000, 1) if h is not None else None,
        })
    order = {r: n for n, r in enumerate(ROLE_ORDER)}
    return sorted(rows, key=lambda r: (r["machine"], order.get(r["role"], len(order)), min(r["ids"], default=-1),
                                       r["pid"]))


def table_text(rows: list[dict]) -> str:
    """The rows as the terminal table ``operator status`` prints.

    >>> print(table_text([{"machine": "base", "role": "sim", "ids": [], "identity": "sim", "pid": 7,
    ...     "rate_hz": 20.0, "age_p99_ms": 0.0, "drops": 0, "restarts": 0, "state": "ok", "link": "up",
    ...     "clock_offset_ms": 0.3}]))
    machine  role  ids  identity  pid  rate Hz  age p99 ms  drops  restarts  link  offset ms  state
    base     sim   -    sim       7       20.0        0.00      0         0  up          0.3  ok
    """
    head = ("machine", "role", "ids", "identity", "pid", "rate Hz", "age p99 ms", "drops", "restarts", "link",
            "offset ms", "state")
    body = [(r["machine"], r["role"], ids_text(r["ids"]) or "-", r["identity"], str(r["pid"]),
             _num(r["rate_hz"], 1), _num(r["age_p99_ms"], 2), _num(r["drops"], 0), _num(r["restarts"], 0), r["link"],
             _num(r["clock_offset_ms"], 1) + (" !" if r.get("clock_flagged") else ""), r["state"]) for r in rows]
    widths = [max(len(c) for c in col) for col in zip(head, *body)]
    right = {5, 6, 7, 8, 10}
    lines = ["  ".join(c.rjust(w) if n in right else c.ljust(w) for n, (c, w) in enumerate(zip(row, widths)))
             for row in (head, *body)]
    return "\n".join(line.rstrip() for line in lines)


def clock_notes(rows: list[dict]) -> list[str]:
    """One line per machine whose clock is flagged (under the table of ``operator status``)."""
    off = {r["machine"]: r["clock_offset_ms"] / 1000 for r in rows if r.get("clock_flagged")}
    return [f"clock: {m} runs {abs(o):.3f} s {'ahead of' if o > 0 else 'behind'} this machine (over {FLAG_S:g} s: "
            f"check its time sync, docs/deploy.md)" for m, o in sorted(off.items())]


def _round(value, digits: int):
    return None if value is None else round(value, digits)


def _num(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def robot_figures(stats, now_wall: float) -> dict:
    """One robot's own figures from its agent's last ``AgentStats`` (the console's robot details).

    >>> from zenswarm.core.wire import AgentStats
    >>> m = AgentStats(stamp=99.5, id=3, pid=8, ticks=10, sent=1, received=2, dropped_malformed=0, dropped_stale=0,
    ...                age_p50_ms=1.0, age_p99_ms=2.0, rate_hz=20.0, centroid_error_m=0.01, neighbors=[1, 4],
    ...                cell_mass=0.083, cmd_vx_m_s=0.1, cmd_vy_m_s=-0.2)
    >>> f = robot_figures(m, 100.0); f["neighbours"], f["distance_to_centroid_m"], f["command_m_s"], f["stats_age_s"]
    ([1, 4], 0.01, [0.1, -0.2], 0.5)
    """
    return {"id": stats.id, "pid": stats.pid, "rate_hz": round(stats.rate_hz, 2), "neighbours": list(stats.neighbors),
            "cell_mass": stats.cell_mass, "distance_to_centroid_m": stats.centroid_error_m,
            "command_m_s": [stats.cmd_vx_m_s, stats.cmd_vy_m_s], "age_p99_ms": round(stats.age_p99_ms, 2),
            "ticks": stats.ticks, "stats_age_s": round(max(0.0, now_wall - stats.stamp), 3)}


class FleetWatch:
    """The shell: every process's beats and token, every agent's stats, kept for ``rows``/``robot``."""

    def __init__(self, session, swarm: str):
        self.session, self.swarm = session, swarm
        self.heard: dict[Key, Heard] = {}
        self.clocks = ClockOffsets()      # per machine, from every beat's stamp
        self.tokens: set[Key] = set()
        self.agents: dict[int, object] = {}
        self._lock = threading.Lock()
        self._subs: list = []

    def start(self) -> FleetWatch:
        s, sw = self.session, self.swarm
        self._subs = [s.declare_subscriber(keys.health(sw), self._on_beat),
                      s.declare_subscriber(keys.agent_stats(sw), self._on_agent),
                      s.liveliness().declare_subscriber(keys.process_alive(sw), self._on_token, history=True)]
        return self

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._subs = []

    def _on_beat(self, sample) -> None:
        m = wire.decode(sample.payload, wire.ProcessStats)
        key = keys.process_of(str(sample.key_expr))
        if m is None or key is None or key != ((m.identity or m.role), m.pid):   # a beat must name its own key
            return
        with self._lock:
            self.heard[key] = Heard(m, time.monotonic())
            self.clocks.add(m.machine, m.stamp, time.time())

    def _on_agent(self, sample) -> None:
        m = wire.decode(sample.payload, wire.AgentStats)
        if m is not None and keys.agent_id_of(str(sample.key_expr)) == m.id:
            with self._lock:
                self.agents[m.id] = m

    def _on_token(self, sample) -> None:
        import zenoh

        key = keys.process_of(str(sample.key_expr))
        if key is not None:
            with self._lock:
                (self.tokens.add if sample.kind == zenoh.SampleKind.PUT else self.tokens.discard)(key)

    def rows(self) -> list[dict]:
        with self._lock:
            return fleet_rows(dict(self.heard), set(self.tokens), time.monotonic(), self.clocks.offsets())

    def robot(self, i: int) -> dict | None:
        with self._lock:
            m = self.agents.get(i)
        return None if m is None else robot_figures(m, time.time())
