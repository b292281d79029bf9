"""``zenswarm launch SCENARIO --deployment FILE --machine NAME``: one machine's part of a swarm.

The plan (``runtime/deploy.py: plan``) says what this machine starts; this module starts it and
supervises it, reusing the one-machine launcher's children, shutdown and summary
(``runtime/launch_children.py``, ``runtime/launch_supervisor.py``). Order: this machine's router (identity ``router-<machine>``, the access
control of the identities it enforces, less the revoked ones, connected to the routers in
``connect``), then its hosts; the machine with ``sim`` watches every robot of the swarm come alive
(at most ``wait_s``, else one line naming the ids still missing and their machine, and exit), then
starts simworld, whose clock starts the run. Every other machine ends when the sim's clock reaches
the duration (or the sim has been gone for ``SIM_GONE_S``, longer than a partition); the sim's
machine writes the whole swarm's summary. While it runs, a launcher restarts its router if it
dies and, when its bundle's ``revoked.json`` changes the identities its router enforces,
rebuilds the access control and restarts the router (its clients reconnect by themselves).
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

from zenswarm.core import keys, wire
from zenswarm.core.acl import acl_config
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import read_revoked
from zenswarm.core.session import IDENTITY_FILES, SessionOptions, open_session
from zenswarm.runtime.deploy import Deployment, MachinePlan, plan, ranges_text
from zenswarm.runtime.launch_children import Child
from zenswarm.runtime.launch_supervisor import Launcher
from zenswarm.runtime.monitor import Monitor

#: a non-sim machine ends its run when it has not heard the sim for this long (a partition is shorter)
SIM_GONE_S = 60.0
#: sim-time spacing of a robot machine's own centroid-error series (its result line; the sim's machine
#: keeps [launch] sample_every_s and writes the swarm's summary): a sample of 1,000 robots is ~135 ms
#: of CPU, and four a second on every machine took most of a four-machine deployment's two cores
ROBOT_MACHINE_SAMPLE_S = 2.0
#: clients retry their endpoint list this fast (zenoh's default starts at 1 s and doubles to 4 s)
RETRY = "connect/retry:{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}"


def check_bundle(bundle: Path, p: MachinePlan) -> None:
    """Every identity the plan needs is in the bundle (before any process says less)."""
    needed = [p.router.identity, *(q.identity for q in p.processes)]
    missing = [n for n in needed if not all((bundle / n / f).is_file() for f in IDENTITY_FILES)]
    if missing:
        raise ZenswarmError(f"{bundle}: not the bundle of machine {p.machine!r} (missing {', '.join(missing)}): "
                            f"zenswarm credentials init --deployment FILE makes DIR/bundles/{p.machine}")


def router_command(r, bundle: Path, swarm: str, acl: Path, lease_ms: int) -> list[str]:
    """The ``python -m`` arguments of a machine's router (``r``: its ``RouterPlan``) enforcing ``acl``."""
    return ["zenswarm.runtime.hub", "--acl", str(acl), "--swarm", swarm, "--endpoint", r.listen[-1],
            *[a for e in r.listen for a in ("--listen", e)], *[a for e in r.connect for a in ("--connect", e)],
            "--credentials", str(Path(bundle) / r.identity),
            "--zenoh-cfg", f"transport/link/tx/lease:{lease_ms}", "--zenoh-cfg", RETRY]


def client_options(swarm: str, endpoints, bundle: Path, identity: str, lease_ms: int) -> SessionOptions:
    """A client of a deployment's machine: its own router first, then the routers in its connect."""
    return SessionOptions(swarm, endpoints[0], connect=tuple(endpoints), credentials=Path(bundle) / identity,
                          zenoh_cfg=(f"transport/link/tx/lease:{lease_ms}", RETRY))


def never_heard_sim(dep: Deployment, machine: str, waited_s: float, what: str = "clock") -> str:
    """The one line of a robot machine whose launcher never heard the sim's clock (a chase's
    companion computer: its ``what``, the world).

    >>> from zenswarm.runtime.deploy import EXAMPLE, parse_deployment
    >>> never_heard_sim(parse_deployment(EXAMPLE), "rack-a", 30)
    "launch: rack-a: no clock from the sim's machine base (tls/10.231.0.1:7447) in 30 s: is its launcher running, and its router reachable? stopping"
    """
    sim = dep.holder("sim")
    return (f"launch: {machine}: no {what} from the sim's machine {sim.name} ({sim.endpoint()}) in {waited_s:g} s: "
            f"is its launcher running, and its router reachable? stopping")


class MachineLauncher(Launcher):
    """One machine of a deployment: the plan's router and processes, supervised."""

    def __init__(self, scenario, opts: SessionOptions, cfg, stop: threading.Event, dep: Deployment, machine: str,
                 bundle: Path, wait_s: float = 120.0, checkpoint=None, wait_sim_s: float | None = None):
        super().__init__(scenario, opts, cfg, stop, checkpoint)
        self.dep, self.bundle, self.wait_s = dep, Path(bundle), wait_s
        # a robot machine started long before the sim's still hears its clock: the sim waits wait_s for the robots
        self.wait_sim_s = wait_s + SIM_GONE_S if wait_sim_s is None else wait_sim_s
        self.plan = plan(dep, machine, self.n)
        check_bundle(self.bundle, self.plan)
        # the fleet's health names the machine of the deployment file, in this launcher and every child
        os.environ["ZENSWARM_MACHINE"] = self.plan.machine
        self.credentials = self.bundle
        self.enforced: tuple[str, ...] = ()
        self.revocations: list[dict] = []

    # --- what the plan says ---------------------------------------------------------------------------
    @property
    def hosted(self) -> bool:
        return True

    @property
    def groups(self) -> list[list[int]]:
        return [list(q.ids) for q in self.plan.processes if q.kind == "host"]

    def _opts(self, identity: str) -> SessionOptions:
        """A client of this machine: its own router first, then the routers in connect; the
        launcher's own sessions run as the router's identity (it holds that key anyway)."""
        if not (self.bundle / identity).is_dir():
            identity = self.plan.router.identity
        own = self.plan.processes[0].endpoints if self.plan.processes else (self.plan.router.listen[-1],)
        return self.opts.with_(endpoint=own[0], connect=tuple(own), credentials=self.bundle / identity,
                               zenoh_cfg=(*self.opts.zenoh_cfg, f"transport/link/tx/lease:{self.dep.lease_ms}", RETRY))

    def _carrier(self, i: int) -> Child | None:
        return next((c for name, c in self.children.items() if name.startswith("host-")
                     and int(name[5:].split("-")[0]) <= i <= int(name[5:].split("-")[1])), None)

    # --- the router -------------------------------------------------------------------------------------
    def enforced_now(self) -> tuple[str, ...]:
        revoked = read_revoked(self.bundle)
        return tuple(n for n in self.plan.router.enforces if n not in revoked)

    def _start_hub(self) -> None:
        from zenswarm.core.identity import parse_identity

        self.enforced = self.enforced_now()
        acl = self.logs / "acl.json"
        acl.write_text(json.dumps(acl_config(self.opts.swarm, [parse_identity(n) for n in self.enforced])))
        self.hub = self._child("router", router_command(self.plan.router, self.bundle, self.opts.swarm, acl,
                                                        self.dep.lease_ms))
        line = self.hub.proc.stdout.readline()
        if "hub listening" not in line:
            self._terminate([self.hub])
            tail = (self.logs / "router.log").read_text().strip().splitlines()[-1:] or [line.strip()]
            raise ZenswarmError(f"the router of {self.plan.machine} did not start: {tail[0]}")

    def _restart_router(self, why: str) -> None:
        """Restart the router; one that does not come up is tried again on the next round (the
        launcher, and every other process of the machine, keep running meanwhile)."""
        restarts = self.hub.restarts + 1
        if self.hub.alive():     # no graceful close: its links reset at once and every client redials
            self.hub.proc.kill()
        self._terminate([self.hub])
        self._say(f"launch: {why}; restarting the router of {self.plan.machine}")
        try:
            self._start_hub()
        except ZenswarmError as exc:
            self._say(f"launch: {exc}; trying again")
            self.hub.reported = True
            time.sleep(0.5)
        self.hub.restarts = restarts

    def _watch_router(self, monitor_t: float) -> None:
        if not self.hub.alive():
            if not self.hub.reported:
                self._event("router", self.hub, self.hub.proc.returncode, monitor_t)
                self.hub.reported = True
                if not self.cfg.restart_hub:   # [launch] restart_hub = false: its clients fail over
                    self._say(f"launch: the router of {self.plan.machine} died (code {self.hub.proc.returncode}); "
                              f"its clients move to the next router in their list")
            if self.cfg.restart_hub:
                self._restart_router(f"the router died (code {self.hub.proc.returncode})")
            return
        now = self.enforced_now()
        if now != self.enforced:
            gone = sorted(set(self.enforced) - set(now))
            self.revocations.append({"identities": gone, "t_s": monitor_t, "wall": time.time()})
            self._restart_router(f"revoked {', '.join(gone) or 'nothing'} (its bundle's revoked.json)")

    # --- the run ------------------------------------------------------------------------------------------
    def _start_agents(self) -> None:
        for q in self.plan.processes:
            if q.kind == "host":
                lo, hi = q.ids[0], q.ids[-1]
                self.children[q.name] = self._child(q.name, self._host_args(lo, hi))

    def _start_sim(self) -> None:
        mode = "--lockstep" if self.cfg.lockstep else "--realtime"
        self.children["sim"] = self._child("sim", ["zenswarm.cli.main", "sim", str(self.cfg.scenario_path), mode,
                                                   "--duration", str(self.cfg.duration_s), "--client",
                                                   "--density-log", str(self.logs / "density-log.jsonl"),
                                                   *self._args("sim")])

    def missing(self, alive: set[int]) -> str:
        """'robots 3-5 (rack-b), 9 (rack-c)': the robots not alive, by machine."""
        by_machine: dict[str, list[int]] = {}
        for i, m in self.plan.robots.items():
            if i not in alive:
                by_machine.setdefault(m, []).append(i)
        return ", ".join(f"{ranges_text(ids)} ({m})" for m, ids in by_machine.items())

    def run(self) -> dict:
        if self.scn.leader_follower is not None or self.cfg.law == "tvd-c":
            raise ZenswarmError("a deployment runs coverage teams of hosts; leader-follower and tvd-c run on one machine")
        self.t_wall = t_wall = time.monotonic()
        print(f"launch: machine {self.plan.machine}, credentials {self.bundle}", flush=True)
        self._start_hub()
        session = open_session(self._opts(self.plan.router.identity), role="client", wait_s=60)
        every_s = self.scn.launch.sample_every_s
        if not self.plan.runs_sim:
            every_s = max(every_s, ROBOT_MACHINE_SAMPLE_S)
        monitor = Monitor(session, self.opts.swarm, self.scn.domain_polygon(), self.scn.density_field(),
                          every_s, self.n, silence_s=self.dep.lease_ms / 1000)
        monitor.start()
        clock = _ClockWatch(session, self.opts.swarm)
        sim_ok = False
        try:
            self._compile_kernels()   # a cold cache: in a child, while the hosts start
            self._start_agents()
            self._say(f"launch: {self.plan.machine}: router and {len(self.children)} hosts up "
                      f"(robots {ranges_text(i for g in self.groups for i in g) or 'none'}); logs in {self.logs}")
            self._await_kernels()
            self._load_monitor_kernels()
            if not self.plan.runs_sim or self._wait_for_robots(monitor):   # else: robots missing, said
                if self.plan.runs_sim:
                    self._start_sim()
                sim_ok = self._supervise_machine(monitor, clock)
                self.interrupted = self.stop.is_set()
        finally:
            finals = self._shutdown()
            monitor.process()
            monitor.stop()
            clock.close()
            session.close()
            self._terminate([self.hub])
        return self._summary_all(monitor, finals, sim_ok, time.monotonic() - t_wall)

    def _wait_for_robots(self, monitor: Monitor) -> bool:
        deadline = time.monotonic() + self.wait_s
        last = -1
        while not self.stop.wait(0.1):
            _, _, _, alive = monitor.snapshot()
            alive &= set(self.plan.robots)
            if len(alive) == len(self.plan.robots):
                self._say(f"launch: all {len(alive)} robots alive on {len(self.dep.machine)} machines; starting the clock")
                return True
            if len(alive) != last and self.cfg.progress:
                last = len(alive)
                print(f"  waiting: {len(alive)}/{len(self.plan.robots)} robots alive", flush=True)
            if time.monotonic() > deadline:
                self._say(f"launch: robots still missing after {self.wait_s:g} s: {self.missing(alive)}")
                return False
            self._watch_router(-1.0)
        return False

    def _supervise_machine(self, monitor: Monitor, clock: _ClockWatch) -> bool:
        started = time.monotonic()
        next_checkpoint = time.monotonic() + self.cfg.checkpoint_every_s
        last_progress = 0.0
        while not self.stop.wait(0.1):
            monitor.process()
            t = monitor.snapshot()[0]
            self._watch_router(t)
            if self.plan.runs_sim:
                if (ended := self._sim_ended()) is not None:
                    return ended
                if self.checkpoint is not None and time.monotonic() >= next_checkpoint:
                    next_checkpoint = time.monotonic() + self.cfg.checkpoint_every_s
                    self.checkpoint(self._summary_all(monitor, {}, False, time.monotonic() - self.t_wall, final=False))
            else:
                if clock.t_s >= self.cfg.duration_s - 1e-9:
                    self._say(f"launch: {self.plan.machine}: the run reached t = {clock.t_s:g} s; stopping")
                    return True
                if clock.heard and time.monotonic() - clock.last_heard > SIM_GONE_S:
                    self._say(f"launch: {self.plan.machine}: no sim clock for {SIM_GONE_S:g} s; stopping")
                    return False
                if not clock.heard and time.monotonic() - started > self.wait_sim_s:
                    print(never_heard_sim(self.dep, self.plan.machine, self.wait_sim_s), file=sys.stderr, flush=True)
                    return False
            for name, c in self.children.items():
                if name.startswith("host-") and not c.alive() and not c.reported:
                    c.reported = True
                    self._event(name, c, c.proc.returncode, t)
                    self._say(f"launch: {name} (pid {c.pid}) exited with code {c.proc.returncode} at t = {t:.2f} s")
                    if self.cfg.restart_agents:
                        c.restarts += 1
                        c.start()
            if self.cfg.progress and time.monotonic() - last_progress >= 2.0:
                last_progress = time.monotonic()
                self._progress(monitor)
        return False

    def _summary_all(self, monitor: Monitor, finals: dict, sim_ok: bool, wall: float, final: bool = True) -> dict:
        """The one-machine summary, with every process of the swarm in ``processes`` (its machine,
        its pid as its stats say for the other machines') and this machine's router and revocations."""
        out = self._summary(monitor, finals, sim_ok, wall, final)
        stats = monitor.snapshot()[2]
        rows = []
        for m in self.dep.machine:
            for q in plan(self.dep, m.name, self.n).processes:
                if q.kind != "host":
                    continue
                local = self.children.get(q.name) if m.name == self.plan.machine else None
                pid = local.pid if local else next((stats[i].pid for i in q.ids if i in stats), None)
                rows.append({"machine": m.name, "name": q.name, "identity": q.identity, "pid": pid, "ids": list(q.ids),
                             **(self.host_counts.get(q.name, {}) if local else {})})
        machine_of = self.plan.robots
        for a in out["agents"]:
            a["machine"] = machine_of.get(a["id"])
            if self._carrier(a["id"]) is None and a["id"] in stats:
                a["pid"] = stats[a["id"]].pid
        out.update(processes=rows, machine=self.plan.machine, deployment=[m.name for m in self.dep.machine],
                   router_restarts=self.hub.restarts if self.hub else 0, revocations=self.revocations)
        return out


class _ClockWatch:
    """The sim's clock as this machine hears it (a non-sim machine's end of run)."""

    def __init__(self, session, swarm: str):
        self.t_s, self.heard, self.last_heard = -1.0, False, time.monotonic()
        self._sub = session.declare_subscriber(keys.sim_clock(swarm), self._on_clock)

    def _on_clock(self, sample) -> None:
        m = wire.decode(sample.payload, wire.Clock)
        if m is not None:
            self.t_s, self.heard, self.last_heard = m.t_s, True, time.monotonic()

    def close(self) -> None:
        self._sub.undeclare()
