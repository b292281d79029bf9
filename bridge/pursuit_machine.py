"""One machine's part of a UAV chase over a deployment (``zenswarm launch PURSUIT --deployment F
--machine M --credentials B``): the plan of ``runtime/deploy_pursuit.py``, started and stopped.

Every machine starts its router first (``runtime/deploy_run.py``: the identities it enforces, its
connections), then its processes, each a client of it with its own identity from the bundle. The
sim's machine starts the fleet, its own UAVs' bridges and pursuers, then the evader; the chase ends
when the evader (the referee) does, and that machine prints the chase's result and writes its
summary. A companion computer starts its UAVs' bridges and pursuers and ends when it hears the
referee's capture or timeout, or gives up with one line naming the sim's machine when it hears
nothing of the world for ``wait_sim_s`` (or the world falls silent for ``SIM_GONE_S``).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

from zenswarm.bridge.pursuit_launch import Interrupted, _end_all, _start, _stop, _wait_ready, cpu_seconds
from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import parse_identity, read_revoked
from zenswarm.runtime.deploy import Deployment
from zenswarm.runtime.deploy_pursuit import PursuitPlan, pursuit_plan
from zenswarm.runtime.deploy_run import (
    SIM_GONE_S,
    check_bundle,
    client_options,
    never_heard_sim,
    router_command,
)


class _WorldWatch:
    """What a companion computer hears of the chase: the target (the world is up) and the end.

    The referee announces the end once (a PursuitEvent); the world's target state repeats it at
    its rate (``captured``, or a chase older than ``max_duration_s``: a timeout), so one lost
    event does not keep the machine waiting."""

    def __init__(self, session, swarm: str, max_duration_s: float):
        self.heard_at: float | None = None
        self.ended: str | None = None
        self.max_duration_s = max_duration_s
        self._subs = [session.declare_subscriber(keys.target_state(swarm), self._on_target),
                      session.declare_subscriber(keys.pursuit_event(swarm), self._on_event)]

    def _on_target(self, sample) -> None:
        m = wire.decode(sample.payload, wire.TargetState)
        if m is None:
            return
        self.heard_at = time.monotonic()
        if m.captured:
            self.ended = self.ended or "capture"
        elif m.chase_start_s is not None and m.t_s - m.chase_start_s > self.max_duration_s:
            self.ended = self.ended or "timeout"

    def _on_event(self, sample) -> None:
        m = wire.decode(sample.payload, wire.PursuitEvent)
        if m is not None and m.kind in ("capture", "timeout"):
            self.ended = m.kind

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def launch_pursuit_machine(scenario_path: Path, dep: Deployment, machine: str, bundle: Path, swarm: str,
                           stop: threading.Event, log_dir: Path, wait_sim_s: float = 180.0) -> dict:
    """Run this machine's part until the chase ends; its summary (the referee's on the sim's machine)."""
    from zenswarm.core.acl import acl_config
    from zenswarm.core.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    n = len(scenario.initial_positions())
    p = pursuit_plan(dep, machine, n)
    check_bundle(bundle, p.base)
    log_dir.mkdir(parents=True, exist_ok=True)
    enforced = [parse_identity(i) for i in p.base.router.enforces if i not in read_revoked(bundle)]
    acl = log_dir / "acl.json"
    acl.write_text(json.dumps(acl_config(swarm, enforced)))
    procs: list = []
    started = time.monotonic()
    print(f"launch: machine {machine} of a chase of {n} UAVs, credentials {bundle}", flush=True)
    try:
        router = _start(router_command(p.base.router, bundle, swarm, acl, dep.lease_ms), "router", procs, log_dir)
        if "hub listening" not in (router.next_line(60.0, stop) or ""):
            raise ZenswarmError(f"the router of {machine} did not start (exit code {router.poll()}; "
                                f"see {log_dir / 'router.log'})")
        children = _start_children(p, scenario_path, swarm, bundle, dep.lease_ms, procs, log_dir, stop)
        if p.runs_sim:
            return _run_sim_machine(p, scenario, children, procs, stop, started)
        return _run_companion(p, dep, swarm, bundle, children, procs, stop, started, wait_sim_s,
                              scenario.pursuit.max_duration_s)
    finally:
        _end_all(procs)


def _start_children(p: PursuitPlan, scenario_path, swarm, bundle, lease_ms, procs, log_dir, stop) -> dict:
    """Fleet first (the bridges link to its vehicles), then each bridge (ready), pursuers, evader."""
    commands = {"fleet": ["zenswarm.cli.main", "sim", str(scenario_path)],
                "bridge": ["zenswarm.cli.main", "bridge", str(scenario_path)],
                "pursuers": ["zenswarm.cli.main", "host", "--role", "pursuer", "--scenario", str(scenario_path)],
                "evader": ["zenswarm.cli.main", "agent", "--scenario", str(scenario_path), "--role", "evader"]}
    children = {}
    for q in p.processes:
        opts = client_options(swarm, q.endpoints, bundle, q.identity, lease_ms)
        children[q.name] = _start([*commands[q.kind], *q.args, *opts.to_args()], q.name, procs, log_dir)
        if q.kind in ("fleet", "bridge"):
            _wait_ready(children[q.name], q.name, timeout=120.0, stop=stop)
    return children


def _stop_all(p: PursuitPlan, children: dict, first: str | None = None) -> dict:
    """Stop in order (pursuers, bridges, fleet) and keep each one's summary."""
    out = {}
    if first is not None:
        out[first] = _stop(children[first], timeout=10.0, name=first)
    for kind in ("pursuers", "bridge", "fleet"):
        for q in p.processes:
            if q.kind == kind:
                children[q.name].terminate()
        for q in p.processes:
            if q.kind == kind:
                out[q.name] = _stop(children[q.name], timeout=30.0, name=q.name) or {}
    return out


def _run_sim_machine(p: PursuitPlan, scenario, children, procs, stop, started) -> dict:
    from zenswarm.agents.evader import START_WAIT_S

    evader = children["evader"]
    pursuit = scenario.pursuit
    deadline = time.monotonic() + pursuit.start_s + START_WAIT_S + pursuit.max_duration_s + 30.0
    while evader.poll() is None and time.monotonic() < deadline and not stop.wait(0.05):
        pass
    cpu = {name: cpu_seconds(proc.pid) for name, proc in procs}
    summaries = _stop_all(p, children, first="evader")
    referee = summaries.pop("evader")
    if referee is None and stop.is_set():
        raise Interrupted("stopped by a signal before the chase started")
    if referee is None:
        raise ZenswarmError("the evader/referee ended without a summary (see its log)")
    from zenswarm.bridge.pursuit_offline import library_reference, offline_for_scenario

    fleet = summaries.get("fleet") or {}
    single = scenario.pursuit.single_pursuer
    return referee | {"interrupted": stop.is_set(), "machine": p.machine, "evader_strategy": scenario.evader.strategy,
                      "offline": offline_for_scenario(scenario, single), "library": library_reference(scenario, single),
                      "processes": _rows(p, summaries, cpu),
                      "vehicles_commanded": [{"id": i, "setpoints": v.get("setpoints"),
                                              "setpoint_rate_hz": v.get("setpoint_rate_hz")}
                                             for i, v in enumerate(fleet.get("vehicles", []))],
                      "wall_s": round(time.monotonic() - started, 1)}


def _run_companion(p: PursuitPlan, dep, swarm, bundle, children, procs, stop, started, wait_sim_s,
                   max_duration_s: float) -> dict:
    from zenswarm.core.session import open_session

    session = open_session(client_options(swarm, p.base.processes[0].endpoints, bundle,
                                          p.base.router.identity, dep.lease_ms), role="client", wait_s=60)
    watch = _WorldWatch(session, swarm, max_duration_s)
    waiting_since = time.monotonic()
    completed, why = False, ""
    try:
        while not stop.wait(0.1):
            if watch.ended is not None:
                completed, why = True, f"the referee reported {watch.ended}"
                break
            now = time.monotonic()
            if watch.heard_at is None and now - waiting_since > wait_sim_s:
                why = never_heard_sim(dep, p.machine, wait_sim_s, "word of the world")
                print(why, file=sys.stderr, flush=True)
                break
            if watch.heard_at is not None and now - watch.heard_at > SIM_GONE_S:
                why = f"the world fell silent for {SIM_GONE_S:g} s"
                break
            dead = [name for name, c in children.items() if c.poll() is not None]
            if dead:
                why = f"{dead[0]} exited (code {children[dead[0]].poll()}; see its log)"
                break
    finally:
        watch.close()
        session.close()
    cpu = {name: cpu_seconds(proc.pid) for name, proc in procs}
    summaries = _stop_all(p, children)
    return {"machine": p.machine, "completed": completed, "interrupted": stop.is_set(), "ended": why,
            "processes": _rows(p, summaries, cpu), "wall_s": round(time.monotonic() - started, 1)}


def _rows(p: PursuitPlan, summaries: dict, cpu: dict) -> list[dict]:
    """One row per process this machine ran: its name, identity, UAVs and, for a bridge, each
    vehicle's setpoints sent (what its MAVLink side did)."""
    rows = []
    for q in p.processes:
        row = {"machine": p.machine, "name": q.name, "kind": q.kind, "identity": q.identity, "ids": list(q.ids),
               "cpu_s": cpu.get(q.name)}
        s = summaries.get(q.name) or {}
        if q.kind == "bridge":
            row["setpoints_sent"] = [v.get("setpoints_sent") for v in s.get("vehicles", [])]
        rows.append(row)
    return rows


def companion_result_line(s: dict) -> str:
    bridges = [r for r in s["processes"] if r["kind"] == "bridge"]
    sent = [x for r in bridges for x in r.get("setpoints_sent", [])]
    return (f"result: machine {s['machine']}: {len(sent)} UAVs bridged, setpoints sent per UAV "
            f"{min(sent, default=0)}-{max(sent, default=0)}; ended: {s['ended']}")
