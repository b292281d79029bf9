r"""UAV pursuit over a deployment: each machine's part of a chase, as a plan (pure).

A pursuit scenario's UAVs are placed by a machine's ``ids`` as coverage robots are: that machine
is their companion computer, holding their MAVLink links, so their **bridge** (``zenswarm bridge
--ids``, identity ``bridge-<lo>-<hi>``) and their **pursuers** (``zenswarm host --role pursuer``,
``agents-<lo>-<hi>``) run there, one of each per chunk of ``hosts``. The sim's machine keeps the
world: the simulated **fleet** (``fleet``; its vehicles' MAVLink goes to each one's bridge, on
this machine over loopback or across the network to the companion computer's first IP address)
and the **evader**, which is also the referee (``evader``). With real vehicles, the autopilot's
MAVLink reaches its companion computer directly and the fleet is not needed.

    >>> from zenswarm.runtime.deploy import parse_deployment
    >>> dep = parse_deployment('''
    ... [[machine]]
    ... name = "base"
    ... addresses = ["10.231.0.1"]
    ... roles = ["hub", "sim"]
    ... ids = "0-1"
    ... [[machine]]
    ... name = "uav-2"
    ... addresses = ["10.231.0.2"]
    ... ids = "2-3"
    ... connect = ["base"]
    ... ''')
    >>> [(q.name, q.identity, q.args) for q in pursuit_plan(dep, "base", 4).processes]   # doctest: +NORMALIZE_WHITESPACE
    [('fleet', 'fleet', ('--bridge-at', '2-3=10.231.0.2', '--mavlink-address', '10.231.0.1')),
     ('bridge-0-1', 'bridge-0-1', ('--ids', '0-1', '--mavlink-address', '127.0.0.1')),
     ('pursuers-0-1', 'agents-0-1', ('--ids', '0-1')),
     ('evader', 'evader', ())]
    >>> [(q.name, q.args) for q in pursuit_plan(dep, "uav-2", 4).processes]   # doctest: +NORMALIZE_WHITESPACE
    [('bridge-2-3', ('--ids', '2-3', '--mavlink-address', '10.231.0.2')), ('pursuers-2-3', ('--ids', '2-3'))]
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import agent_identity, bridge_identity
from zenswarm.core.mavlink_udp import HOST
from zenswarm.runtime.deploy import Deployment, MachinePlan, Process, host_groups, plan, ranges_text


@dataclass(frozen=True)
class PursuitProcess:
    name: str                           # the launcher's child name
    kind: str                           # "fleet", "evader", "bridge" or "pursuers"
    identity: str
    ids: tuple[int, ...]                # the UAVs it links or flies (fleet, evader: none)
    endpoints: tuple[str, ...]
    args: tuple[str, ...] = ()          # its own command-line options beyond the scenario and session


@dataclass(frozen=True)
class PursuitPlan:
    base: MachinePlan                   # the router, and which machine holds each UAV
    processes: tuple[PursuitProcess, ...]

    @property
    def machine(self) -> str:
        return self.base.machine

    @property
    def runs_sim(self) -> bool:
        return self.base.runs_sim

    def to_json(self) -> dict:
        out = self.base.to_json()
        out["processes"] = [{"name": p.name, "kind": p.kind, "identity": p.identity,
                             "ids": ranges_text(p.ids) if p.ids else "", "endpoints": list(p.endpoints),
                             "args": list(p.args)} for p in self.processes]
        return out


def mavlink_address(dep: Deployment, machine: str) -> str:
    """Where a machine's UAV links arrive from another machine: its first IP address."""
    m = dep.by_name(machine)
    if not m.ip_addresses:
        raise ZenswarmError(f"deployment: machine {machine!r} links UAVs over MAVLink/UDP across machines and "
                            f"needs an IP address in its addresses")
    return m.ip_addresses[0]


def pursuit_plan(dep: Deployment, machine: str, n: int) -> PursuitPlan:
    """What machine ``machine`` starts for a chase of ``n`` UAVs (pure)."""
    base = plan(dep, machine, n)                   # checks the ids against the scenario
    m = dep.by_name(machine)
    endpoints = base.processes[0].endpoints if base.processes else (base.router.listen[-1],)
    sim = dep.holder("sim").name
    procs: list[PursuitProcess] = []
    if m.name == sim:
        routes = [f"{lo}-{hi}={mavlink_address(dep, other.name)}"
                  for other in dep.machine if other.name != sim for lo, hi in host_groups(other)]
        local = ("--mavlink-address", mavlink_address(dep, sim)) if routes else ()
        procs.append(PursuitProcess("fleet", "fleet", "fleet", (), endpoints,
                                    tuple(a for r in routes for a in ("--bridge-at", r)) + local))
    here = HOST if m.name == sim else mavlink_address(dep, m.name)
    for lo, hi in host_groups(m):
        ids = tuple(range(lo, hi + 1))
        chunk = f"{lo}-{hi}"
        procs.append(PursuitProcess(f"bridge-{chunk}", "bridge", bridge_identity(ids).name, ids, endpoints,
                                    ("--ids", chunk, "--mavlink-address", here)))
        procs.append(PursuitProcess(f"pursuers-{chunk}", "pursuers", agent_identity(ids).name, ids, endpoints,
                                    ("--ids", chunk)))
    if m.name == sim:
        procs.append(PursuitProcess("evader", "evader", "evader", (), endpoints))
    # the router plan's own process list is the coverage one: keep only its router and placements
    return PursuitPlan(replace(base, processes=tuple(Process(p.name, p.kind, p.identity, p.ids, p.endpoints)
                                                     for p in procs)), tuple(procs))


def describe_pursuit(p: PursuitPlan) -> list[str]:
    """The dry run's lines."""
    what = {"fleet": "the simulated vehicles and the target", "evader": "the evader and referee"}
    lines = [f"machine {p.machine}: router {p.base.router.identity} listening on {', '.join(p.base.router.listen)}"
             + (f", connecting to {', '.join(p.base.router.connect)}" if p.base.router.connect else "")
             + f"; it enforces {len(p.base.router.enforces)} identities"]
    for q in p.processes:
        role = what.get(q.kind) or f"{'the bridge of' if q.kind == 'bridge' else 'the pursuers of'} UAVs {ranges_text(q.ids)}"
        lines.append(f"  {q.name}: {role}, as {q.identity}" + (f" ({' '.join(q.args)})" if q.args else ""))
    return lines
