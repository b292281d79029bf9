"""``zenswarm launch``: start, supervise and stop a whole scenario on one machine.

Order: the swarm's identities (secure runs: a local CA and one certificate per process, created
once per credentials folder; each child gets its own), the embedded hub (router on the scenario's
endpoint; joined instead if a router already listens there, so a second swarm can share it when
insecure), the monitor (a client session in this process), on a cold numba cache a child that
compiles the kernels this run uses, the viewer if wanted, one agent process per robot or hosts of K
agents each (``agents_per_process``; or the TVD-C coordinator), which import while the kernels
compile, then simworld once they are compiled. The world starts ticking when every agent is alive.
The run ends when simworld reaches the duration, on Ctrl-C/SIGTERM, or if simworld dies; then
agents, simworld and hub stop in that order (SIGTERM, then SIGKILL after a grace period). Children get PR_SET_PDEATHSIG, so even a SIGKILLed launcher
leaves no orphans. A dead agent is reported (and restarted if ``launch.restart_agents``); a dead
hub is restarted (clients reconnect). While the run goes, the summary so far is handed to
``checkpoint`` every ``LaunchSettings.checkpoint_every_s`` (the CLI writes it atomically to
``--summary``), so even a SIGKILLed launcher leaves a summary up to its last checkpoint. A hosted
agent whose law raised is reported when its token goes while its host lives (the host restarts it
if ``launch.restart_agents``); a dead host is reported with its agents and restarted under the
same policy.
"""

from __future__ import annotations

import ctypes
import json
import logging
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from zenswarm.core import keys
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.health import HealthBeat
from zenswarm.core.identity import agent_identity
from zenswarm.core.ros2_acl import Ros2Access, write_access
from zenswarm.core.scenario import LAWS
from zenswarm.core.session import SessionOptions, endpoint_host, open_session, port_in_use
from zenswarm.runtime.credentials import ensure_swarm_credentials
from zenswarm.runtime.monitor import Monitor

log = logging.getLogger(__name__)

GRACE_S = 5.0
#: after the hub restarts, agents' tokens come back as their sessions reconnect: not a stop
HUB_GRACE_S = 10.0
LEADER_FOLLOWER = "leader-follower"   # the law named in a [leader_follower] run's lines and summary


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    name: str
    args: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    exits: list[int] = field(default_factory=list)
    reported: bool = False
    output: str = ""         # what it printed on stdout, collected when it stopped

    def start(self) -> None:
        out = open(self.log_path, "a")
        self.proc = subprocess.Popen([sys.executable, "-m", *self.args], stdout=subprocess.PIPE, stderr=out,
                                     stdin=subprocess.DEVNULL, text=True, preexec_fn=_die_with_parent, process_group=0,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1", ZENSWARM_RESTARTS=str(self.restarts)))
        out.close()
        self.reported = False

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


@dataclass(frozen=True)
class LaunchSettings:
    scenario_path: Path
    duration_s: float
    lockstep: bool
    viewer: bool
    record: Path | None
    summary: Path | None
    law: str
    exchange: str
    restart_agents: bool
    restart_hub: bool
    progress: bool = True
    verbose: int = 0
    hsi_device: str | None = None   # the validated [leader_follower] device (cli/launch.py reads the table)
    checkpoint_every_s: float = 2.0  # how often the summary so far goes to Launcher's ``checkpoint``
    agents_per_process: int = 1     # 1: one `zenswarm agent` per robot; K > 1: `zenswarm host` of K robots
    console_port: int | None = None  # `launch --console`: serve the web console on this port (0: any free one)


#: what "auto" assumes a hosted coverage agent costs per tick, all in (law, exchange, Zenoh's
#: threads): docs/runtime.md measured 44-208 us here, the upper end at N = 50 where a host's fixed
#: costs fall on few agents
AGENT_TICK_CPU_S = 200e-6
#: the share of a core "auto" gives one host before it adds another (the rest: simworld, Zenoh)
HOST_CORE_SHARE = 0.5


def resolve_agents_per_process(setting, n: int, cpus: int | None = None, rate_hz: float | None = None,
                               tick_cpu_s: float = AGENT_TICK_CPU_S) -> int:
    """K from ``[runtime] agents_per_process`` or ``--agents-per-process``: an int >= 1, or "auto".

    "auto" adds hosts only as the work needs them: as many as N robots at ``rate_hz`` take at
    ``tick_cpu_s`` each (``AGENT_TICK_CPU_S`` for coverage; pursuers pass their own) and
    ``HOST_CORE_SHARE`` of a core per host, at most one per core (the GIL serialises a host's
    agents, so a second host on one core buys nothing). Each host costs its own Python, numba and
    Zenoh (about 190 MB of RSS, 70 MB of it shared library pages), so 50 robots at 20 Hz run in
    one host, 200 in two. Without a rate: one host per core.

    >>> resolve_agents_per_process("auto", 50, cpus=2, rate_hz=20), resolve_agents_per_process("auto", 200, cpus=2, rate_hz=20)
    (50, 100)
    >>> resolve_agents_per_process("auto", 1000, cpus=2, rate_hz=5), resolve_agents_per_process("auto", 12, cpus=2)
    (500, 6)
    >>> resolve_agents_per_process("4", 12), resolve_agents_per_process(1, 12)
    (4, 1)
    >>> resolve_agents_per_process("many", 12)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: agents per process must be an integer >= 1 or "auto", got 'many'
    """
    if setting == "auto":
        hosts = max(1, cpus or os.cpu_count() or 1)
        if rate_hz is not None:
            hosts = min(hosts, max(1, math.ceil(n * rate_hz * tick_cpu_s / HOST_CORE_SHARE - 1e-9)))
        return max(1, -(-n // hosts))
    try:
        k = int(setting)
    except (TypeError, ValueError):
        k = 0
    if k < 1:
        raise ZenswarmError(f'agents per process must be an integer >= 1 or "auto", got {setting!r}')
    return min(k, max(n, 1))


def host_chunks(n: int, k: int) -> list[tuple[int, int]]:
    """Contiguous id ranges of at most k robots, one per host.

    >>> host_chunks(10, 4)
    [(0, 3), (4, 7), (8, 9)]
    """
    return [(lo, min(lo + k, n) - 1) for lo in range(0, n, k)]


def split_record(cfg: LaunchSettings) -> tuple[LaunchSettings, Path | None]:
    """``--record`` picks its format by suffix: ``RUN.mcap`` every bus message (the recorder,
    cli/record.py: returned apart), anything else the viewer's Rerun recording (``.rrd``)."""
    if cfg.record is None or cfg.record.suffix != ".mcap":
        return cfg, None
    from dataclasses import replace

    return replace(cfg, record=None), cfg.record


def settings_from(scenario, path: Path, duration, lockstep, headless: bool, record, summary, viewer_flag: bool,
                  verbose: int = 0, agents_per_process=None) -> LaunchSettings:
    ln = scenario.launch
    mode_lockstep = (scenario.sim.mode == "lockstep") if lockstep is None else lockstep
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    viewer = not headless and (viewer_flag or ln.viewer == "always" or (ln.viewer == "auto" and has_display))
    # a [leader_follower] team runs its own law: control.law (a coverage law) means nothing there
    law = LEADER_FOLLOWER if scenario.leader_follower is not None else scenario.control.law
    return LaunchSettings(path, duration or ln.duration_s or scenario.control.duration, mode_lockstep, viewer, record,
                          summary, law, "batch", ln.restart_agents,
                          ln.restart_hub, verbose=verbose, agents_per_process=resolve_agents_per_process(
                              agents_per_process or scenario.runtime.agents_per_process,
                              len(scenario.initial_positions()), rate_hz=1.0 / (scenario.sim.dt_s or scenario.control.dt)))


class Launcher:
    def __init__(self, scenario, opts: SessionOptions, cfg: LaunchSettings, stop: threading.Event,
                 checkpoint: Callable[[dict], None] | None = None):
        cfg, self.mcap = split_record(cfg)
        self.record_result: dict | None = None   # the MCAP recorder's final counts
        if scenario.leader_follower is not None and cfg.hsi_device is None:
            raise ZenswarmError("a [leader_follower] scenario needs LaunchSettings.hsi_device "
                                "(the table's device, from zenswarm.hsi.settings.load_leader_follower)")
        self.scn, self.opts, self.cfg, self.stop = scenario, opts, cfg, stop
        self.logs = Path(tempfile.mkdtemp(prefix="zenswarm-launch-"))
        self.n = len(scenario.initial_positions())
        self.hub: Child | None = None
        self.children: dict[str, Child] = {}
        self.events: list[dict] = []
        self.interrupted = False
        self.hsi: dict[str, dict] = {}      # leader-follower scenarios: the device's and feedback's summaries
        self.checkpoint = checkpoint
        self.t_wall = time.monotonic()
        self.credentials: Path | None = None  # the folder of identities (secure runs)
        self.host_counts: dict[str, dict] = {}   # hosts: batches received and sent
        self._hub_restarted = -math.inf

    @property
    def groups(self) -> list[list[int]]:
        """The robot ids of each agent process: one robot each, or a host's contiguous range."""
        if self.cfg.agents_per_process > 1:
            return [list(range(lo, hi + 1)) for lo, hi in host_chunks(self.n, self.cfg.agents_per_process)]
        return [[i] for i in range(self.n)]

    def _ensure_credentials(self) -> None:
        """Secure runs: the CA and every identity, created once per folder (``opts.credentials``, else the
        swarm's default folder); every child then gets its own identity."""
        if self.opts.insecure:
            return
        self.credentials, issued = ensure_swarm_credentials(self.opts.swarm, self.groups, self.opts.credentials,
                                                            hub_addresses=[endpoint_host(self.opts.endpoint)])
        write_access(self.credentials, Ros2Access.of(self.scn.ros2))   # the hub grants this run's ROS 2 side
        if self.scn.ros2.enabled:
            print(f"launch: ROS 2 nodes join as identity 'ros2' ({self.credentials / 'ros2'}; docs/ros2.md)", flush=True)
        new = f" ({len(issued)} identities issued)" if issued else ""
        print(f"launch: credentials in {self.credentials}{new}", flush=True)

    def _kernel_uses(self) -> tuple[str, ...]:
        """What this run's processes call (``coverage.compiled.USES``): the agents' kernels first (the
        clock waits for them), then the monitor's (it computes every sample's centroid error)."""
        agents = ("host",) if self.cfg.law in LAWS and self.cfg.law != "tvd-c" else ()
        return (*agents, "monitor")

    def _compile_kernels(self) -> None:
        """A cold cache: compile the kernels this run uses, once for this machine, in a child while the
        other processes start; they wait for each kernel on its lock in the cache (``coverage.compiled``)."""
        from zenswarm.coverage.compiled import is_warm, kernels_of

        uses = self._kernel_uses()
        if not is_warm(*kernels_of(*uses)):
            self._say("launch: compiling the coverage kernels once for this machine (numba, cached)")
            self.children["kernels"] = self._child("kernels", ["zenswarm.cli.main", "coverage", "warm",
                                                               *(f"--use={u}" for u in uses)])

    def _await_kernels(self) -> None:
        """Until the kernels are compiled (the sim's deadline for every agent to go live starts after),
        then the monitor's into this process while the agents start: loaded at its first sample, they
        held up the supervision loop (0.3-0.4 s of CPU, seconds under load)."""
        from zenswarm.coverage.compiled import load_kernels

        c = self.children.get("kernels")
        while c is not None and c.alive() and not self.stop.wait(0.1):
            pass
        if c is not None and c.proc.poll() not in (None, 0):
            self._say(f"launch: compiling the kernels failed (code {c.proc.returncode}; see {c.log_path}); "
                      f"the agents compile them")
        load_kernels("monitor")

    def _opts(self, identity: str) -> SessionOptions:
        """The session options of a child (or this process) running as ``identity``."""
        if self.opts.insecure:
            return self.opts
        return self.opts.with_(credentials=self.credentials / identity)

    def _args(self, identity: str) -> list[str]:
        return self._opts(identity).to_args()

    def _say(self, text: str) -> None:
        if self.cfg.progress:
            print(text, flush=True)

    def _child(self, name: str, args: list[str]) -> Child:
        c = Child(name, args, self.logs / f"{name}.log")
        c.start()
        return c

    def _start_hub(self) -> None:
        self.hub = self._child("hub", ["zenswarm.runtime.hub", *self._args("hub")])
        line = self.hub.proc.stdout.readline()
        if "hub listening" not in line:
            raise RuntimeError(f"the Zenoh hub did not start: {(self.logs / 'hub.log').read_text()[-500:]}")

    def _agent_args(self, i: int) -> list[str]:
        v = ["-v"] * self.cfg.verbose
        return ["zenswarm.cli.main", *v, "agent", "--id", str(i), "--scenario", str(self.cfg.scenario_path),
                "--lockstep" if self.cfg.lockstep else "--realtime",
                *(["--restart-agents"] if self.cfg.restart_agents else []), *self._ros2_flag(),
                *self._args(agent_identity([i]).name)]

    def _host_args(self, lo: int, hi: int) -> list[str]:
        v = ["-v"] * self.cfg.verbose
        return ["zenswarm.cli.main", *v, "host", "--ids", f"{lo}-{hi}", "--scenario", str(self.cfg.scenario_path),
                "--lockstep" if self.cfg.lockstep else "--realtime",
                *(["--restart-agents"] if self.cfg.restart_agents else []), *self._ros2_flag(),
                *self._args(agent_identity(range(lo, hi + 1)).name)]

    def _ros2_flag(self) -> list[str]:
        """``--ros2`` for the children that publish in ROS 2 when this run does (launch --ros2)."""
        return ["--ros2"] if self.scn.ros2.enabled else []

    @property
    def hosted(self) -> bool:
        return self.cfg.agents_per_process > 1

    def _start_agents(self) -> None:
        if self.hosted:
            for lo, hi in host_chunks(self.n, self.cfg.agents_per_process):
                self.children[f"host-{lo}-{hi}"] = self._child(f"host-{lo}-{hi}", self._host_args(lo, hi))
        else:
            for i in range(self.n):
                self.children[f"agent-{i}"] = self._child(f"agent-{i}", self._agent_args(i))

    def run(self) -> dict:
        self.t_wall = t_wall = time.monotonic()
        self._ensure_credentials()
        joined = port_in_use(self.opts.endpoint) and not (self.opts.connect or self.opts.zenoh_config)
        if joined:
            self._say(f"launch: a router already listens on {self.opts.endpoint}; joining it as swarm '{self.opts.swarm}'")
        elif not (self.opts.connect or self.opts.zenoh_config or self.opts.mode):
            self._start_hub()
        session = open_session(self._opts("viewer"), role="client")
        if joined and any(r.ok is not None for r in session.liveliness().get(keys.alive(self.opts.swarm, "sim"), timeout=1.0)):
            session.close()
            raise ZenswarmError(f"swarm '{self.opts.swarm}' is already running on {self.opts.endpoint}; "
                                f"pass --swarm NAME (or stop the other run)")
        monitor = Monitor(session, self.opts.swarm, self.scn.domain_polygon(), self.scn.density_field(),
                          self.scn.launch.sample_every_s)
        if self.scn.ros2.enabled:
            from zenswarm.runtime.ros2_monitor import MonitorRos2

            monitor.on_sample = MonitorRos2(session, self.scn).on_sample
        monitor.start()
        if self.mcap is not None:
            self._start_recorder(monitor)
        beat = HealthBeat(session, self._opts("viewer"), "launcher").start()    # its row of the fleet's health
        sim_ok = False
        try:
            self._compile_kernels()   # a cold cache: in a child, while the others start
            if self.cfg.viewer or self.cfg.record:
                args = ["zenswarm.cli.main", "viz", "--scenario", str(self.cfg.scenario_path), *self._args("viewer")]
                if self.cfg.record:
                    args += ["--record", str(self.cfg.record)]
                if not self.cfg.viewer:
                    args += ["--headless"]
                self.children["viz"] = self._child("viz", args)
                deadline = time.monotonic() + 60
                while not monitor.alive_kinds.get("viz") and time.monotonic() < deadline and self.children["viz"].alive():
                    time.sleep(0.05)  # the world must not start before the recorder listens
            if self.scn.leader_follower is not None:
                self._start_hsi()
            if self.cfg.law == "tvd-c":
                self.children["coordinator"] = self._child("coordinator", [
                    "zenswarm.agents.coordinator", "--scenario", str(self.cfg.scenario_path),
                    *self._args("coordinator")])
            else:
                self._start_agents()
            self._await_kernels()
            mode = "--lockstep" if self.cfg.lockstep else "--realtime"
            self.children["sim"] = self._child("sim", ["zenswarm.cli.main", "sim", str(self.cfg.scenario_path), mode,
                                                       "--duration", str(self.cfg.duration_s), "--client",
                                                       "--density-log", str(self.logs / "density-log.jsonl"),
                                                       *self._ros2_flag(), *self._args("sim")])
            if self.cfg.console_port is not None:
                self._start_console()
            mode_name = "lockstep" if self.cfg.lockstep else "real time"
            hosts = (f", {len(host_chunks(self.n, self.cfg.agents_per_process))} hosts of up to "
                     f"{self.cfg.agents_per_process} agents" if self.hosted else "")
            self._say(f"launch: {self.n} robots{hosts}, law {self.cfg.law}, {mode_name}, {self.cfg.duration_s:g} s of "
                      f"sim time, swarm '{self.opts.swarm}' on {self.opts.endpoint} (logs in {self.logs})")
            if self.scn.network.exchange is not None:
                self._say(f"launch: [network] exchange = \"{self.scn.network.exchange}\" is ignored: every agent runs "
                          f"the batched exchange (docs/runtime.md)")
            sim_ok = self._supervise(monitor)
            self.interrupted = self.stop.is_set()
        finally:
            agents = self._shutdown()
            monitor.process()
            monitor.stop()
            beat.close()
            session.close()
            if self.hub is not None:
                self._terminate([self.hub])
        return self._summary(monitor, agents, sim_ok, time.monotonic() - t_wall)

    def _sim_ended(self) -> bool | None:
        """None while simworld runs; once it has exited, whether it ended the run well (the run's end)."""
        sim = self.children["sim"]
        if sim.alive():
            return None
        code = sim.proc.returncode
        if code != 0:
            self._event("sim", sim, code)
            self._say(f"launch: simworld exited with code {code}; see {sim.log_path}")
        return code == 0

    def _start_console(self) -> None:
        """The web console, as the operator; its URL (with the run's token) is printed even with
        --quiet. It is given the scenario file, since simworld may not answer for it yet."""
        c = self.children["console"] = self._child("console", [
            "zenswarm.cli.main", "console", "--port", str(self.cfg.console_port), "--scenario",
            str(self.cfg.scenario_path), *self._args("operator")])
        line = c.proc.stdout.readline()
        if "http://" not in line:
            raise ZenswarmError(f"the console did not start: {(self.logs / 'console.log').read_text()[-500:]}")
        print(f"launch: {line.strip().removeprefix('console: ')}", flush=True)

    def _start_hsi(self) -> None:
        """hsi: the operator's haptic feedback and the scripted device, ready before the first tick."""
        path, opts = str(self.cfg.scenario_path), self._args("operator")
        rrd = ["--rrd", str(self.cfg.record.with_suffix(".hsi.rrd"))] if self.cfg.record else []
        self.children["hsi-feedback"] = self._child("hsi-feedback", ["zenswarm.cli.main", "hsi", "feedback", path,
                                                                     *rrd, *opts])
        names = ["hsi-feedback"]
        if self.cfg.hsi_device == "scripted":
            self.children["hsi-device"] = self._child("hsi-device", ["zenswarm.cli.main", "hsi", "device", path,
                                                                     "--duration", str(self.cfg.duration_s), *opts])
            names.append("hsi-device")
        else:
            self._say(f"launch: drive the leader from another terminal: zenswarm hsi device {path} --device "
                      f"{self.cfg.hsi_device} {' '.join(opts)}")
        for name in names:
            line = self.children[name].proc.stdout.readline()
            if "ready" not in line:
                raise RuntimeError(f"{name} did not start: {(self.logs / f'{name}.log').read_text()[-500:]}")

    def _supervise(self, monitor: Monitor) -> bool:
        last_progress = 0.0
        next_checkpoint = time.monotonic() + self.cfg.checkpoint_every_s
        while not self.stop.wait(0.1):
            monitor.process()
            if self.checkpoint is not None and time.monotonic() >= next_checkpoint:
                next_checkpoint = time.monotonic() + self.cfg.checkpoint_every_s
                self.checkpoint(self._summary(monitor, {}, False, time.monotonic() - self.t_wall, final=False))
            if (ended := self._sim_ended()) is not None:
                return ended
            if self.hub is not None and not self.hub.alive():
                self._event("hub", self.hub, self.hub.proc.returncode)
                if self.cfg.restart_hub:
                    self._say(f"launch: the Zenoh hub died (code {self.hub.proc.returncode}); restarting it")
                    restarts = self.hub.restarts + 1
                    self._hub_restarted = time.monotonic()
                    self._start_hub()
                    self.hub.restarts = restarts
            self._watch_hosted_agents(monitor)
            for name, c in self.children.items():
                if name.startswith(("agent-", "host-", "coordinator")) and not c.alive() and not c.reported:
                    c.reported = True
                    t, *_ = monitor.snapshot()
                    self._event(name, c, c.proc.returncode, t)
                    self._say(f"launch: {name} (pid {c.pid}) exited with code {c.proc.returncode} at t = {t:.2f} s")
                    if self.cfg.restart_agents:
                        c.restarts += 1
                        c.start()
                        self._say(f"launch: restarted {name} (pid {c.pid})")
            if self.cfg.progress and time.monotonic() - last_progress >= 2.0:
                last_progress = time.monotonic()
                self._progress(monitor)
        return False

    def _watch_hosted_agents(self, monitor: Monitor) -> None:
        """An agent whose token went while its host (or its own process, a host of one) lives stopped on
        its own (its law raised: the traceback is in the host's log); report it once per stop."""
        t, _, _, alive = monitor.snapshot()
        seen = getattr(self, "_seen_alive", set())
        self._seen_alive = set(alive)
        hub_down = self.hub is not None and (not self.hub.alive() or time.monotonic() - self._hub_restarted < HUB_GRACE_S)
        if hub_down or not alive:     # every token goes with the router: no agent stopped on its own
            return
        for name, c in self.children.items():
            if not name.startswith(("host-", "agent-")) or not c.alive():
                continue
            lo, _, hi = name.partition("-")[2].partition("-")
            lo, hi = int(lo), int(hi or lo)
            for i in range(lo, hi + 1):
                if i in seen and i not in alive:
                    self.events.append({"process": f"agent-{i}", "pid": c.pid, "exit_code": None, "t_s": t,
                                        "reason": f"agent stopped inside its host (see {c.log_path})"})
                    self._say(f"launch: agent {i} (host pid {c.pid}) stopped at t = {t:.2f} s; see {c.log_path}")

    def _event(self, name: str, c: Child, code, t: float | None = None) -> None:
        c.exits.append(code)
        self.events.append({"process": name, "pid": c.pid, "exit_code": code, "t_s": t})

    def _progress(self, monitor: Monitor) -> None:
        t, tick, stats, alive = monitor.snapshot()
        if tick < 0:  # still starting: one line per change of the live count
            if len(alive) != getattr(self, "_last_alive", -1):
                self._last_alive = len(alive)
                print(f"  starting: {len(alive)}/{self.n} agents alive", flush=True)
            return
        s = monitor.series
        err = f"{s['centroid_error'][-1]:.4f}" if s["centroid_error"] else "-"
        cost = f"{s['cost'][-1]:.5f}" if s["cost"] else "-"
        coverage = "" if self.cfg.law == LEADER_FOLLOWER else f"centroid error {err}   cost {cost}   "
        p99 = max((m.age_p99_ms for m in stats.values()), default=0.0)
        print(f"  t = {t:6.2f} / {self.cfg.duration_s:g} s   agents alive {len(alive):3d}/{self.n}   "
              f"{coverage}age p99 {p99:.1f} ms", flush=True)

    def _terminate(self, children: list[Child]) -> None:
        for c in children:
            if c.alive():
                c.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        for c in children:
            if c.proc is None:
                continue
            # read stdout while waiting: a host's summary (hundreds of agents) is larger than a pipe
            # holds, and a child blocked on writing it never exits
            try:
                c.output += c.proc.communicate(timeout=max(0.1, deadline - time.monotonic()))[0] or ""
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.output += c.proc.communicate()[0] or ""
            except ValueError:    # stdout already drained and closed by an earlier call
                c.proc.wait()

    def _shutdown(self) -> dict[int, dict]:
        workers = [c for n, c in self.children.items() if n not in ("sim", "record")]
        self._terminate(workers)
        # the recorder last: it keeps what the others sent until they stopped
        self._terminate([self.children[n] for n in ("sim", "record") if n in self.children])
        finals: dict[int, dict] = {}
        for name, c in self.children.items():
            out = c.output
            if name == "record":
                rows = [ln for ln in out.splitlines() if ln.startswith("{")]
                self.record_result = json.loads(rows[-1]) if rows else {"record": str(self.mcap), "error": "no result"}
            if name.startswith("hsi-"):
                rows = [ln for ln in out.splitlines() if ln.startswith("{")]
                if rows:
                    self.hsi[name[4:]] = json.loads(rows[-1])
            if name.startswith(("agent-", "host-")):
                for line in reversed(out.splitlines()):
                    if line.startswith("{"):
                        try:
                            row = json.loads(line)
                        except json.JSONDecodeError:
                            break
                        for r in row.get("agents", [row]):      # a host's summary lists its agents
                            finals[int(r["id"])] = r
                        if "batches_received" in row:
                            self.host_counts[name] = {"received": row["batches_received"], "sent": row["batches_sent"],
                                                      "law_cpu_s": row["law_cpu_s"], "ros2_cpu_s": row.get("ros2_cpu_s", 0.0),
                                                      "loop_p50_ms": row.get("loop_p50_ms"),
                                                      "loop_p99_ms": row.get("loop_p99_ms")}
                        break
        return finals

    def _carrier(self, i: int) -> Child | None:
        """The process that runs robot i's agent."""
        if not self.hosted:
            return self.children.get(f"agent-{i}")
        k = self.cfg.agents_per_process
        lo = i // k * k
        return self.children.get(f"host-{lo}-{min(lo + k, self.n) - 1}")

    def _start_recorder(self, monitor: Monitor) -> None:
        """``--record RUN.mcap``: the recorder (cli/record.py) listens before anything else publishes."""
        self.children["record"] = c = self._child("record", [
            "zenswarm.cli.main", "record", str(self.mcap), "--scenario", str(self.cfg.scenario_path),
            *self._ros2_domain_flag(), *self._args("viewer")])
        deadline = time.monotonic() + 60
        while "record" not in monitor.alive_kinds.get("viz", ()) and time.monotonic() < deadline and c.alive():
            time.sleep(0.05)
        if not c.alive():
            raise ZenswarmError(f"the recorder did not start: {c.log_path.read_text()[-500:]}")

    def _ros2_domain_flag(self) -> list[str]:
        """The ROS 2 domain the recorder also records when this run publishes in ROS 2 (also after launch --ros2)."""
        from zenswarm.core.scenario_ros2 import domain_id

        return ["--ros2-domain", str(domain_id(self.scn.ros2))] if self.scn.ros2.enabled else []

    def _summary(self, monitor: Monitor, finals: dict[int, dict], sim_ok: bool, wall: float,
                 final: bool = True) -> dict:
        _, tick, stats, _ = monitor.snapshot()
        agents = []
        for i in range(self.n):
            c = self._carrier(i)
            row = finals.get(i)
            if row is None and i in stats:
                m = stats[i]
                row = {f: getattr(m, f) for f in ("id", "pid", "ticks", "sent", "received", "dropped_malformed",
                                                  "dropped_stale", "age_p50_ms", "age_p99_ms", "rate_hz")}
            row = dict(row or {"id": i})
            row["pid"] = c.pid if c else row.get("pid")             # the process that hosted it (last start)
            row["restarts"] = (c.restarts if c else 0) + row.pop("restarts_in_host", 0)
            row["exit_codes"] = c.exits if c else []
            agents.append(row)
        p50s = [a["age_p50_ms"] for a in agents if "age_p50_ms" in a]
        p99s = [a["age_p99_ms"] for a in agents if "age_p99_ms" in a]
        s = monitor.series
        carriers = [(n, c) for n, c in self.children.items() if n.startswith(("agent-", "host-", "coordinator"))]
        processes = [{"pid": c.pid, "ids": list(range(self.n)) if n == "coordinator" else
                      [int(n[6:])] if n.startswith("agent-") else
                      list(range(int(n[5:].split("-")[0]), int(n[5:].split("-")[1]) + 1)),
                      **self.host_counts.get(n, {})} for n, c in carriers]
        frame = monitor.last_frame
        where = {j: m for m, j in enumerate(frame.ids)} if frame is not None else {}
        final_positions = [[float(frame.x_m[where[i]]), float(frame.y_m[where[i]])] if i in where else None
                           for i in range(self.n)] if frame is not None else []
        return {
            "scenario": str(self.cfg.scenario_path), "swarm": self.opts.swarm, "endpoint": self.opts.endpoint,
            "law": self.cfg.law, "mode": "lockstep" if self.cfg.lockstep else "realtime", "interrupted": self.interrupted,
            "final": final,   # False: a checkpoint written while the run went on
            "exchange": "batch", "completed": sim_ok,   # every agent runs the batched exchange (agents/host.py)
            "agents_per_process": self.cfg.agents_per_process, "processes": processes,
            "final_positions": final_positions, "duration_s": self.cfg.duration_s,
            "t_end_s": s["t"][-1] if s["t"] else 0.0, "ticks": tick + 1, "wall_s": wall,
            "run_wall_s": (monitor.last_wall - monitor.first_wall) if monitor.first_wall else 0.0,
            "agents": agents,
            "t": s["t"], "centroid_error": s["centroid_error"], "cost": s["cost"], "alive": s["alive"],
            "mean_position": [list(p) for p in zip(s["mean_x"], s["mean_y"])], "density_version": s["density_version"],
            "age_ms": {"p50": float(np.median(p50s)) if p50s else 0.0, "p99": float(max(p99s)) if p99s else 0.0,
                       "how": "p50: median of the agents' p50; p99: worst agent's p99"},
            "domain": monitor.domain.tolist(),
            "tracks": monitor.tracks,
            "density_states": [{"version": d.version, "t_effective_s": d.t_effective_s, "density": d.density,
                                "op": d.op, "name": d.name, "author": d.author} for d in monitor.density_states],
            "events": self.events, "hub_restarts": self.hub.restarts if self.hub else 0,
            "secure": not self.opts.insecure, "credentials": str(self.credentials) if self.credentials else None,
            **({"hsi": self.hsi} if self.hsi else {}),
            **({"record": self.record_result} if self.record_result else {}),   # --record RUN.mcap's counts
            "logs": str(self.logs),
        }
