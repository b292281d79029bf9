r"""A swarm across machines: the deployment file and each machine's part of it, as a plan.

A deployment file names the machines of one swarm, how the others reach each one, and what runs
where (``docs/deploy.md``)::

    [[machine]]
    name = "base"
    addresses = ["10.231.0.1", "base.lab"]    # how others reach it; all go into its router's SAN
    roles = ["hub", "sim", "operator"]
    [[machine]]
    name = "rack-a"
    addresses = ["10.231.0.2"]
    ids = "0-499"          # robots whose agents run here
    hosts = 2              # in this many host processes (contiguous chunks of the ids)
    connect = ["base"]     # routers this machine's router connects to

Every machine runs one router (identity ``router-<machine>``); its processes attach to it first,
then to the routers of the machines in its ``connect`` (a client retries its list in order when
its session closes: that is the failover). ``plan(scenario, deployment, machine)`` is a pure
function: the processes one machine starts, each with its identity, endpoints and robot ids.
The robots' chunks come from the deployment alone (``hosts``), so ``zenswarm credentials init``
can issue every machine's identities before any scenario is chosen.

    >>> dep = parse_deployment(EXAMPLE)
    >>> [(m.name, m.roles, m.connect) for m in dep.machine]
    [('base', ['hub', 'sim', 'operator'], []), ('rack-a', [], ['base'])]
    >>> host_groups(dep.machine[1])
    [(0, 2), (3, 5)]
    >>> p = plan(dep, "rack-a", n=6)
    >>> p.router.identity, p.router.listen, p.router.connect
    ('router-rack-a', ('tls/10.231.0.2:7447', 'tls/127.0.0.1:7447'), ('tls/10.231.0.1:7447',))
    >>> [(q.name, q.identity, q.ids[0], q.ids[-1], q.endpoints) for q in p.processes]   # doctest: +NORMALIZE_WHITESPACE
    [('host-0-2', 'agents-0-2', 0, 2, ('tls/127.0.0.1:7447', 'tls/10.231.0.1:7447')),
     ('host-3-5', 'agents-3-5', 3, 5, ('tls/127.0.0.1:7447', 'tls/10.231.0.1:7447'))]
    >>> [q.name for q in plan(dep, "base", n=6).processes]
    ['sim']
    >>> plan(dep, "base", n=8)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: deployment: robots 6-7 of the scenario's 8 are on no machine (give them to a machine's ids)
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass
from pathlib import Path

import msgspec

from zenswarm.core.config import convert_toml_text, load_toml
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import UAV_ROLES, Identity, agent_identity, bridge_identity

#: roles a machine may hold (each at most once in a swarm); robots are placed by ``ids`` instead
ROLES = ("hub", "sim", "operator", "viewer", "bridge")
DEFAULT_PORT = 7447
_NAME = re.compile(r"^[a-z0-9](?:[a-z0-9-]{0,30}[a-z0-9])?$")
_RANGE = re.compile(r"^(\d{1,6})(?:-(\d{1,6}))?$")

EXAMPLE = """
[[machine]]
name = "base"
addresses = ["10.231.0.1", "base.lab"]
roles = ["hub", "sim", "operator"]
[[machine]]
name = "rack-a"
addresses = ["10.231.0.2"]
ids = "0-5"
hosts = 2
connect = ["base"]
"""

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)


class Machine(msgspec.Struct, **_STRUCT):
    """[[machine]] one computer of the swarm."""
    name: str
    addresses: list[str] = msgspec.field(default_factory=list)
    roles: list[str] = msgspec.field(default_factory=list)
    ids: str = ""                # "0-499", or ranges and single ids: "0-9,20-29,40"
    hosts: int = 1               # host processes for this machine's robots
    connect: list[str] = msgspec.field(default_factory=list)
    port: int = DEFAULT_PORT     # its router's TLS port, on every address

    @property
    def robot_ids(self) -> list[int]:
        return parse_id_ranges(self.ids, f"machine {self.name!r}")

    @property
    def ip_addresses(self) -> list[str]:
        return [a for a in self.addresses if _is_ip(a)]

    def endpoint(self) -> str:
        """How other machines dial this machine's router: its first address."""
        return f"tls/{_host(self.addresses[0])}:{self.port}"


class Deployment(msgspec.Struct, **_STRUCT):
    machine: list[Machine]
    lease_ms: int = 10000        # router-to-router and client link lease (zenoh's default: 10 s)

    def by_name(self, name: str) -> Machine:
        for m in self.machine:
            if m.name == name:
                return m
        raise ZenswarmError(f"deployment: no machine {name!r} (machines: {', '.join(m.name for m in self.machine)})")

    def holder(self, role: str) -> Machine | None:
        return next((m for m in self.machine if role in m.roles), None)


def _is_ip(text: str) -> bool:
    try:
        ipaddress.ip_address(text)
        return True
    except ValueError:
        return False


def _host(address: str) -> str:
    return f"[{address}]" if ":" in address else address


def parse_id_ranges(text: str, where: str, origin: str = "deployment") -> list[int]:
    """``"0-3,7"`` -> ``[0, 1, 2, 3, 7]``; an id listed twice is an error.

    >>> parse_id_ranges("0-3,7", "m")
    [0, 1, 2, 3, 7]
    >>> parse_id_ranges("3-1", "machine 'a'")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: deployment: machine 'a': ids '3-1': a range runs low to high (lo-hi)
    """
    out: list[int] = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        m = _RANGE.match(part)
        if not m:
            raise ZenswarmError(f"{origin}: {where}: ids {text!r}: {part!r} is not an id or a range lo-hi")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ZenswarmError(f"{origin}: {where}: ids {text!r}: a range runs low to high (lo-hi)")
        out += range(lo, hi + 1)
    if len(set(out)) != len(out):
        raise ZenswarmError(f"{origin}: {where}: ids {text!r} lists an id twice")
    return out


def ranges_text(ids) -> str:
    """``[0, 1, 2, 5]`` -> ``'0-2, 5'``.

    >>> ranges_text([5, 0, 1, 2])
    '0-2, 5'
    """
    ids = sorted(ids)
    out, start = [], None
    for k, i in enumerate(ids):
        start = i if start is None else start
        if k + 1 == len(ids) or ids[k + 1] != i + 1:
            out.append(str(i) if start == i else f"{start}-{i}")
            start = None
    return ", ".join(out)


def host_groups(machine: Machine) -> list[tuple[int, int]]:
    """The machine's robots as ``hosts`` contiguous chunks (lo, hi) of near-equal size; a chunk
    never spans a gap in the ids (a host's identity names one contiguous range)."""
    ids = machine.robot_ids
    if not ids:
        return []
    runs: list[list[int]] = [[ids[0]]]
    for i in ids[1:]:
        if i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    size = -(-len(ids) // machine.hosts)
    return [(run[k], run[min(k + size, len(run)) - 1]) for run in runs for k in range(0, len(run), size)]


def check_deployment(dep: Deployment, origin: str = "deployment") -> Deployment:
    """Every check that needs no scenario: names, roles, ids, connections. One line per problem."""
    if not dep.machine:
        raise ZenswarmError(f"{origin}: no [[machine]]")
    names = [m.name for m in dep.machine]
    for m in dep.machine:
        if not _NAME.match(m.name):
            raise ZenswarmError(f"{origin}: machine name {m.name!r}: lower-case letters, digits and '-' (at most 32)")
        if names.count(m.name) > 1:
            raise ZenswarmError(f"{origin}: machine {m.name!r} is listed twice")
        if not 1 <= m.port <= 65535:
            raise ZenswarmError(f"{origin}: machine {m.name!r}: port {m.port} is not a TCP port")
        parse_id_ranges(m.ids, f"machine {m.name!r}", origin)
        if m.hosts < 1:
            raise ZenswarmError(f"{origin}: machine {m.name!r}: hosts must be >= 1, got {m.hosts}")
        for role in m.roles:
            if role not in ROLES:
                raise ZenswarmError(f"{origin}: machine {m.name!r}: unknown role {role!r} (roles: {', '.join(ROLES)}; "
                                    f"robots are placed with ids)")
        for other in m.connect:
            if other not in names:
                raise ZenswarmError(f"{origin}: machine {m.name!r} connects to unknown machine {other!r}")
            if other == m.name:
                raise ZenswarmError(f"{origin}: machine {m.name!r} connects to itself")
            if not dep.by_name(other).addresses:
                raise ZenswarmError(f"{origin}: machine {m.name!r} connects to {other!r}, which has no addresses")
    for role in ROLES:
        holders = [m.name for m in dep.machine if role in m.roles]
        if len(holders) > 1:
            raise ZenswarmError(f"{origin}: role {role!r} is placed twice (machines {', '.join(holders)})")
    if dep.holder("sim") is None:
        raise ZenswarmError(f"{origin}: no machine holds the role 'sim' (the world and its clock)")
    owner: dict[int, str] = {}
    for m in dep.machine:
        for i in m.robot_ids:
            if i in owner:
                raise ZenswarmError(f"{origin}: robot {i} is on two machines ({owner[i]} and {m.name})")
            owner[i] = m.name
        if m.robot_ids and m.hosts > len(m.robot_ids):
            raise ZenswarmError(f"{origin}: machine {m.name!r}: hosts = {m.hosts} but only {len(m.robot_ids)} robots")
    _check_connected(dep, origin)
    if dep.lease_ms < 500:
        raise ZenswarmError(f"{origin}: lease_ms must be >= 500, got {dep.lease_ms}")
    return dep


def _check_connected(dep: Deployment, origin: str) -> None:
    """Every router must reach the sim's through the connections (either direction carries data)."""
    links = {m.name: set(m.connect) for m in dep.machine}
    for m in dep.machine:
        for other in m.connect:
            links[other].add(m.name)
    start = dep.holder("sim").name
    seen, todo = {start}, [start]
    while todo:
        for nxt in links[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    for m in dep.machine:
        if m.name not in seen:
            raise ZenswarmError(f"{origin}: machine {m.name!r} is not connected to {start!r} "
                                f"(add connect = [\"{start}\"] to it)")


def parse_deployment(text: str, origin: str = "deployment") -> Deployment:
    return check_deployment(convert_toml_text(text, Deployment, origin), origin)


def load_deployment(path: str | Path) -> Deployment:
    return check_deployment(load_toml(path, Deployment), str(path))


# --- identities ---------------------------------------------------------------------------------------

def router_identity(machine: str) -> Identity:
    return Identity(f"router-{machine}", "router")


def machine_identities(dep: Deployment, machine: str) -> list[Identity]:
    """The identities a machine's bundle holds: its router's, its roles' (the sim's machine also
    holds UAV pursuit's fleet and evader), its hosts', and for a pursuit scenario the bridges of
    the UAVs placed here, one per host chunk (``runtime/deploy_pursuit.py``)."""
    m = dep.by_name(machine)
    uav = [Identity(n, n) for n in UAV_ROLES] if "sim" in m.roles else []
    groups = [range(lo, hi + 1) for lo, hi in host_groups(m)]
    return ([router_identity(m.name)] + [Identity(r, r) for r in m.roles if r != "hub"] + uav
            + [agent_identity(g) for g in groups] + [bridge_identity(g) for g in groups])


def enforced_by(dep: Deployment, machine: str) -> list[Identity]:
    """The identities machine's router enforces: those placed on it and on every machine that
    lists it in ``connect`` (their clients fail over to it), then every router (the others relay;
    its own identity is the launcher's, which supervises and watches the machine's part)."""
    clients = [m.name for m in dep.machine if m.name == machine or machine in m.connect]
    out = [i for name in clients for i in machine_identities(dep, name) if i.role != "router"]
    return out + [router_identity(m.name) for m in dep.machine]


def san_names(machine: Machine) -> list[str]:
    """Every name the machine's router certificate holds: its addresses, and loopback for its own clients."""
    return list(dict.fromkeys([*machine.addresses, "127.0.0.1", "localhost"]))


# --- the plan ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RouterPlan:
    identity: str
    listen: tuple[str, ...]
    connect: tuple[str, ...]
    enforces: tuple[str, ...]          # identity names in its access control


@dataclass(frozen=True)
class Process:
    name: str                           # the launcher's child name: "sim", "host-0-99"
    kind: str                           # "sim" or "host"
    identity: str
    ids: tuple[int, ...]                # robots it runs ("sim": none)
    endpoints: tuple[str, ...]          # its own router first, then the routers in connect


@dataclass(frozen=True)
class MachinePlan:
    machine: str
    router: RouterPlan
    processes: tuple[Process, ...]
    runs_sim: bool
    robots: dict[int, str]              # every robot of the swarm -> its machine (what the sim waits for)

    def to_json(self) -> dict:
        return {"machine": self.machine, "runs_sim": self.runs_sim,
                "router": {"identity": self.router.identity, "listen": list(self.router.listen),
                           "connect": list(self.router.connect), "enforces": list(self.router.enforces)},
                "processes": [{"name": p.name, "kind": p.kind, "identity": p.identity,
                               "ids": ranges_text(p.ids) if p.ids else "", "endpoints": list(p.endpoints)}
                              for p in self.processes]}


def check_robots(dep: Deployment, n: int) -> dict[int, str]:
    """Robot id -> machine, checked against the scenario's N robots."""
    owner = {i: m.name for m in dep.machine for i in m.robot_ids}
    extra = sorted(i for i in owner if i >= n)
    if extra:
        raise ZenswarmError(f"deployment: robots {ranges_text(extra)} are placed (on {owner[extra[0]]}) but the "
                            f"scenario has only {n} (ids 0-{n - 1})")
    missing = [i for i in range(n) if i not in owner]
    if missing:
        raise ZenswarmError(f"deployment: robots {ranges_text(missing)} of the scenario's {n} are on no machine "
                            f"(give them to a machine's ids)")
    return owner


def plan(dep: Deployment, machine: str, n: int) -> MachinePlan:
    """What machine ``machine`` starts for a swarm of ``n`` robots (pure)."""
    robots = check_robots(dep, n)
    m = dep.by_name(machine)
    own = f"tls/127.0.0.1:{m.port}"
    others = tuple(dep.by_name(c).endpoint() for c in m.connect)
    listen = tuple(f"tls/{_host(a)}:{m.port}" for a in m.ip_addresses if a != "127.0.0.1") + (own,)
    if m.addresses and not m.ip_addresses:   # names only: listen wherever they resolve
        listen = (f"tls/0.0.0.0:{m.port}",)
    router = RouterPlan(router_identity(m.name).name, listen, others,
                        tuple(i.name for i in enforced_by(dep, machine)))
    endpoints = (own, *others)
    procs = []
    if "sim" in m.roles:
        procs.append(Process("sim", "sim", "sim", (), endpoints))
    for lo, hi in host_groups(m):
        procs.append(Process(f"host-{lo}-{hi}", "host", agent_identity(range(lo, hi + 1)).name,
                             tuple(range(lo, hi + 1)), endpoints))
    return MachinePlan(m.name, router, tuple(procs), "sim" in m.roles, robots)


def describe(p: MachinePlan) -> list[str]:
    """The dry run's lines."""
    lines = [f"machine {p.machine}: router {p.router.identity} listening on {', '.join(p.router.listen)}"
             + (f", connecting to {', '.join(p.router.connect)}" if p.router.connect else "")
             + f"; it enforces {len(p.router.enforces)} identities"]
    for q in p.processes:
        what = f"robots {ranges_text(q.ids)}" if q.ids else "the world and its clock"
        lines.append(f"  {q.name}: {what}, as {q.identity}, via {', '.join(q.endpoints)}")
    if p.runs_sim:
        by_machine: dict[str, list[int]] = {}
        for i, name in p.robots.items():
            by_machine.setdefault(name, []).append(i)
        lines.append("  waits for " + "; ".join(f"robots {ranges_text(ids)} on {name}"
                                                 for name, ids in by_machine.items()) + ", then starts the clock")
    return lines
