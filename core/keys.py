"""Key expressions of the zenswarm wire language: every process builds its keys here.

The examples below are the schema (they run as doctests). All keys start with
``zenswarm/<swarm>/`` so two swarms on one Zenoh network never hear each other.

    >>> agent_cmd("demo", 3), agent_cmd("demo")
    ('zenswarm/demo/agent/3/cmd', 'zenswarm/demo/agent/*/cmd')
    >>> agent_stats("demo", 3), agent_stats("demo")
    ('zenswarm/demo/agent/3/stats', 'zenswarm/demo/agent/*/stats')
    >>> agent_all("demo", 3)                     # every key robot 3's agent writes (access control)
    'zenswarm/demo/agent/3/**'
    >>> sim_pose("demo", 3), sim_pose("demo")
    ('zenswarm/demo/sim/pose/3', 'zenswarm/demo/sim/pose/*')
    >>> sim_clock("demo"), sim_frame("demo")
    ('zenswarm/demo/sim/clock', 'zenswarm/demo/sim/frame')
    >>> density_state("demo"), density_edit("demo")
    ('zenswarm/demo/density/state', 'zenswarm/demo/density/edit')
    >>> scenario("demo")                         # answered by whoever holds the running scenario
    'zenswarm/demo/scenario'
    >>> health("demo", "agents-0-49", 4242), health("demo", "operator"), health("demo")
    ('zenswarm/demo/health/agents-0-49/4242', 'zenswarm/demo/health/operator/*', 'zenswarm/demo/health/*/*')
    >>> process_alive("demo", "sim", 4242), process_alive("demo")        # one token per process
    ('zenswarm/demo/alive/process/sim/4242', 'zenswarm/demo/alive/process/*/*')
    >>> process_of("zenswarm/demo/alive/process/sim/4242"), process_of("zenswarm/demo/health/sim/4242")
    (('sim', 4242), ('sim', 4242))
    >>> alive("demo", "agent", 3), alive("demo", "agent"), alive("demo")
    ('zenswarm/demo/alive/agent/3', 'zenswarm/demo/alive/agent/*', 'zenswarm/demo/alive/**')
    >>> leader_input("demo"), haptic_force("demo")
    ('zenswarm/demo/hsi/leader_input', 'zenswarm/demo/hsi/haptic_force')
    >>> uav_state("demo", 3), uav_state("demo"), uav_setpoint("demo", 3)
    ('zenswarm/demo/uav/3/state', 'zenswarm/demo/uav/*/state', 'zenswarm/demo/uav/3/setpoint')
    >>> pursuit_claim("demo", 3), target_state("demo"), pursuit_event("demo")
    ('zenswarm/demo/pursuit/claim/3', 'zenswarm/demo/pursuit/target', 'zenswarm/demo/pursuit/event')
    >>> target_command("demo")
    'zenswarm/demo/pursuit/target_cmd'
    >>> alive("demo", "uav", 3), alive("demo", "pursuer")
    ('zenswarm/demo/alive/uav/3', 'zenswarm/demo/alive/pursuer/*')
    >>> swarm_all("demo")
    'zenswarm/demo/**'
    >>> agent_id_of("zenswarm/demo/agent/12/stats"), agent_id_of("zenswarm/demo/sim/pose/4")
    (12, 4)
    >>> agent_id_of("zenswarm/demo/agent/x/stats") is None
    True
    >>> alive_of("zenswarm/demo/alive/agent/7")
    ('agent', '7')

Batched keys (hosts, ``agents/host.py``): one message per round carries every entry a host has
in one region; the key names the region and the contiguous id range ``<lo>-<hi>`` the entries
belong to, so an allow-list can tie a key to the process that may publish it and a receiver drops
any entry whose id lies outside the range its key names.

    >>> batch("demo", (1, 2), 0, 49)
    'zenswarm/demo/batch/1_2/0-49'
    >>> batch_sub("demo", (1, 2)), batch_sub("demo")
    ('zenswarm/demo/batch/1_2/*', 'zenswarm/demo/batch/*/*')
    >>> batch_of("zenswarm/demo/batch/1_2/0-49")
    ((1, 2), 0, 49)
    >>> batch_of("zenswarm/demo/batch/1_2/49-0") is None, batch_of("zenswarm/demo/batch/x/0-4") is None
    (True, True)
    >>> cmd_batch("demo", 0, 49), cmd_batch("demo")
    ('zenswarm/demo/cmds/0-49', 'zenswarm/demo/cmds/*')
    >>> id_range_of("zenswarm/demo/cmds/0-49"), id_range_of("zenswarm/demo/cmds/7"), id_range_of("zenswarm/demo/cmds/3-1")
    ((0, 49), None, None)
    >>> id_chunks([0, 1, 2, 3, 7, 8, 12])                       # a host's ids as contiguous ranges
    [(0, 3), (7, 8), (12, 12)]
"""

from __future__ import annotations

import re

from zenswarm.core.errors import ZenswarmError

ROOT = "zenswarm"
_NAME = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")

Region = tuple[int, int]


def check_swarm(swarm: str) -> str:
    """A swarm name is 1-64 letters, digits, '_' or '-' (no key-expression syntax)."""
    if not isinstance(swarm, str) or not _NAME.match(swarm):
        raise ZenswarmError(f"swarm name must be 1-64 of [A-Za-z0-9_-], got {swarm!r}")
    return swarm


def _id(agent_id: int | None) -> str:
    """One id chunk, or ``*`` for every id."""
    return "*" if agent_id is None else str(int(agent_id))


def _region(region: Region | None) -> str:
    """One region chunk, or ``*`` for every region."""
    return "*" if region is None else region_chunk(region)


def _base(swarm: str) -> str:
    return f"{ROOT}/{check_swarm(swarm)}"


def region_chunk(region: Region) -> str:
    """``(1, 2)`` -> ``'1_2'``."""
    return f"{int(region[0])}_{int(region[1])}"


def _agent(swarm: str, agent_id: int | None) -> str:
    return f"{_base(swarm)}/agent/{_id(agent_id)}"


def id_range_chunk(lo: int, hi: int) -> str:
    """``(0, 49)`` -> ``'0-49'``: the ids a batched message may carry, lo <= hi."""
    lo, hi = int(lo), int(hi)
    if not 0 <= lo <= hi:
        raise ZenswarmError(f"an id range needs 0 <= lo <= hi, got {lo}-{hi}")
    return f"{lo}-{hi}"


def id_chunks(ids) -> list[tuple[int, int]]:
    """Sorted ids as maximal contiguous ranges (lo, hi): one batched key each."""
    out: list[tuple[int, int]] = []
    for i in sorted(set(int(i) for i in ids)):
        if out and i == out[-1][1] + 1:
            out[-1] = (out[-1][0], i)
        else:
            out.append((i, i))
    return out


def batch(swarm: str, region: Region | None, lo: int, hi: int) -> str:
    """A host's batch of exchange entries (ids lo..hi) for agents in ``region`` (None: any region)."""
    return f"{_base(swarm)}/batch/{_region(region)}/{id_range_chunk(lo, hi)}"


def batch_sub(swarm: str, region: Region | None = None) -> str:
    """Every host's batches for one region (or all regions)."""
    return f"{_base(swarm)}/batch/{_region(region)}/*"


def cmd_batch(swarm: str, lo: int | None = None, hi: int | None = None) -> str:
    """A host's velocity commands for its robots lo..hi (or, with no range, every host's)."""
    return f"{_base(swarm)}/cmds/{'*' if lo is None else id_range_chunk(lo, hi)}"


_RANGE = re.compile(r"^(\d{1,6})-(\d{1,6})$")
_REGION = re.compile(r"^(\d{1,6})_(\d{1,6})$")


def _range_of(chunk: str) -> tuple[int, int] | None:
    m = _RANGE.match(chunk)
    if m is None or int(m.group(1)) > int(m.group(2)):
        return None
    return int(m.group(1)), int(m.group(2))


def id_range_of(key: str) -> tuple[int, int] | None:
    """The id range (lo, hi) a batched key names in its last chunk, None if it names none."""
    return _range_of(str(key).rsplit("/", 1)[-1])


def batch_of(key: str) -> tuple[Region, int, int] | None:
    """``(region, lo, hi)`` of a batch key, None if it is not one."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[2] != "batch" or (m := _REGION.match(parts[3])) is None:
        return None
    rng = _range_of(parts[4])
    return None if rng is None else ((int(m.group(1)), int(m.group(2))), *rng)


def agent_cmd(swarm: str, agent_id: int | None = None) -> str:
    return f"{_agent(swarm, agent_id)}/cmd"


def agent_stats(swarm: str, agent_id: int | None = None) -> str:
    return f"{_agent(swarm, agent_id)}/stats"


def agent_all(swarm: str, agent_id: int) -> str:
    """Every key under one robot's agent: what the access control lets that robot's identity publish."""
    return f"{_agent(swarm, agent_id)}/**"


def sim_pose(swarm: str, agent_id: int | None = None) -> str:
    return f"{_base(swarm)}/sim/pose/{_id(agent_id)}"


def sim_clock(swarm: str) -> str:
    return f"{_base(swarm)}/sim/clock"


def sim_frame(swarm: str) -> str:
    return f"{_base(swarm)}/sim/frame"


def density_state(swarm: str) -> str:
    """Published on every change and answered by the queryable that holds the current density."""
    return f"{_base(swarm)}/density/state"


def scenario(swarm: str) -> str:
    """Queried for the ``ScenarioFile`` the swarm runs; its holder (simworld) replies."""
    return f"{_base(swarm)}/scenario"


def health(swarm: str, identity: str | None = None, pid: int | None = None) -> str:
    """One process's ``ProcessStats``: ``health/<identity>/<pid>`` (an identity may run several
    processes, the operator's for one; access control ties the chunk to the certificate)."""
    return f"{_base(swarm)}/health/{'*' if identity is None else identity}/{_id(pid)}"


def process_alive(swarm: str, identity: str | None = None, pid: int | None = None) -> str:
    """A process's own liveliness token, named as its ``health`` key (``alive_of`` ignores it)."""
    return f"{_base(swarm)}/alive/process/{'*' if identity is None else identity}/{_id(pid)}"


_PROCESS = re.compile(r"^zenswarm/[^/]+/(?:alive/process|health)/([^/]+)/(\d+)$")


def process_of(key: str) -> tuple[str, int] | None:
    """``(identity, pid)`` of a process's token or health key, None if it is not one."""
    m = _PROCESS.match(str(key))
    return (m.group(1), int(m.group(2))) if m else None


def density_edit(swarm: str) -> str:
    """Queried by the operator with a ``DensityEdit``; the holder replies with an ``EditReply``."""
    return f"{_base(swarm)}/density/edit"


def alive(swarm: str, kind: str | None = None, name: int | str | None = None) -> str:
    """Liveliness token of one process (``kind`` is agent, sim, operator, coordinator, ...)."""
    if kind is None:
        return f"{_base(swarm)}/alive/**"
    return f"{_base(swarm)}/alive/{kind}/{'*' if name is None else name}"


def leader_input(swarm: str) -> str:
    """hsi: the operator device's ``LeaderInput`` samples (one device drives the leader)."""
    return f"{_base(swarm)}/hsi/leader_input"


def haptic_force(swarm: str) -> str:
    """hsi: the ``HapticForce`` the operator's feedback process sends back to the device."""
    return f"{_base(swarm)}/hsi/haptic_force"


def uav_state(swarm: str, uav_id: int | None = None) -> str:
    """Telemetry of one UAV as the bridge publishes it (mavlink area)."""
    return f"{_base(swarm)}/uav/{_id(uav_id)}/state"


def uav_setpoint(swarm: str, uav_id: int | None = None) -> str:
    """Velocity setpoint of one UAV from its agent to the bridge."""
    return f"{_base(swarm)}/uav/{_id(uav_id)}/setpoint"


def pursuit_claim(swarm: str, pursuer_id: int | None = None) -> str:
    """One pursuer's relay-assignment claim (agents/relay.py)."""
    return f"{_base(swarm)}/pursuit/claim/{_id(pursuer_id)}"


def target_state(swarm: str) -> str:
    """The pursued target as simworld senses it (truth + optional noise), published like a motion-capture fix."""
    return f"{_base(swarm)}/pursuit/target"


def target_command(swarm: str) -> str:
    """The evader agent's velocity command for the target the simulated world moves."""
    return f"{_base(swarm)}/pursuit/target_cmd"


def pursuit_event(swarm: str) -> str:
    """Chase start, capture, timeout."""
    return f"{_base(swarm)}/pursuit/event"


def swarm_all(swarm: str) -> str:
    return f"{_base(swarm)}/**"


_ID_IN_KEY = re.compile(r"^zenswarm/[^/]+/(?:agent|sim/pose)/(\d{1,6})(?:/|$)")
_ALIVE = re.compile(r"^zenswarm/[^/]+/alive/([^/]+)/([^/]+)$")


def agent_id_of(key: str) -> int | None:
    """The agent id carried by a key (agent/<id>/... or sim/pose/<id>), None if there is none."""
    m = _ID_IN_KEY.match(str(key))
    return int(m.group(1)) if m else None


def alive_of(key: str) -> tuple[str, str] | None:
    """``(kind, name)`` of a liveliness key, None if it is not one."""
    m = _ALIVE.match(str(key))
    return (m.group(1), m.group(2)) if m else None
