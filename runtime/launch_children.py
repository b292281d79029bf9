"""``zenswarm launch``, what it starts: the settings of a run, where each robot's agent runs, and
each child process, started in order (``runtime/launch_supervisor.py`` supervises and stops them).

Order: the swarm's identities (secure runs: a local CA and one certificate per process, created
once per credentials folder; each child gets its own), the embedded hub (router on the scenario's
endpoint; joined instead if a router already listens there, so a second swarm can share it when
insecure), the monitor (a client session in the launcher), on a cold numba cache a child that
compiles the kernels this run uses, the viewer if wanted, one agent process per robot or hosts of K
agents each (``agents_per_process``; or the TVD-C coordinator), which import while the kernels
compile and then compile the parts no other process is compiling (``coverage.compiled``), then
simworld once they are compiled, and only then the monitor's kernels into the launcher (loading
them first held up the sim's start). The world starts ticking when every agent is alive.
Every child runs in its own process group (Ctrl-C reaches only the launcher, which stops them in
order) and gets PR_SET_PDEATHSIG (``core/signals``), so even a SIGKILLed launcher leaves no orphans.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import agent_identity
from zenswarm.core.ros2_acl import Ros2Access, write_access
from zenswarm.core.scenario import LAWS
from zenswarm.core.session import SessionOptions, endpoint_host
from zenswarm.core.signals import die_with_parent
from zenswarm.runtime.credentials import ensure_swarm_credentials
from zenswarm.runtime.monitor import Monitor

LEADER_FOLLOWER = "leader-follower"   # the law named in a [leader_follower] run's lines and summary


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
                                     stdin=subprocess.DEVNULL, text=True, preexec_fn=die_with_parent, process_group=0,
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


class LaunchChildren:
    """One run's child processes: which there are, their arguments and identities, and starting
    each (``_child``); ``Launcher`` (runtime/launch_supervisor.py) adds the run around them."""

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

    @property
    def hosted(self) -> bool:
        return self.cfg.agents_per_process > 1

    def _carrier(self, i: int) -> Child | None:
        """The process that runs robot i's agent."""
        if not self.hosted:
            return self.children.get(f"agent-{i}")
        k = self.cfg.agents_per_process
        lo = i // k * k
        return self.children.get(f"host-{lo}-{min(lo + k, self.n) - 1}")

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
        """Until the kernels are compiled (the sim's deadline for every agent to go live starts after)."""
        c = self.children.get("kernels")
        while c is not None and c.alive() and not self.stop.wait(0.1):
            pass
        if c is not None and c.proc.poll() == 0:      # its one line: wall and CPU seconds of the compile
            c.output += c.proc.stdout.read() or ""
            self._say(f"launch: {c.output.strip()}")
        elif c is not None and c.proc.poll() is not None:
            self._say(f"launch: compiling the kernels failed (code {c.proc.returncode}; see {c.log_path}); "
                      f"the agents compile them")

    def _load_monitor_kernels(self) -> None:
        """The monitor's kernels into this process, while the agents load theirs: loaded at its first
        sample, they held up the supervision loop (0.3-0.4 s of CPU, seconds under load); the launcher
        loads them after it has started the sim, which they held up as long."""
        from zenswarm.coverage.compiled import load_kernels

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

    def _start_agents(self) -> None:
        if self.hosted:
            for lo, hi in host_chunks(self.n, self.cfg.agents_per_process):
                self.children[f"host-{lo}-{hi}"] = self._child(f"host-{lo}-{hi}", self._host_args(lo, hi))
        else:
            for i in range(self.n):
                self.children[f"agent-{i}"] = self._child(f"agent-{i}", self._agent_args(i))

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
