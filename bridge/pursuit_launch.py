"""Start, supervise and stop a whole UAV pursuit scenario; print one summary.

    python -m zenswarm.bridge.pursuit_launch scenarios/pursuit_wind.toml [--single-pursuer 11] [--json] [--insecure]

Processes (all on loopback): the Zenoh hub on ``tls/127.0.0.1:<zenoh-port>`` with the swarm's
access control (``core/acl.py``), the simulated vehicles (``zenswarm sim``, simworld/uav_fleet.py,
identity ``fleet``), the bridge (``bridge``), one pursuer agent per UAV (``agent-<id>``, or a host's
``agents-<lo>-<hi>``) and the evader (``evader``, also the referee), all clients, each with its own
identity: a pursuer may command only its own UAV and claim only as itself. With ``--insecure``:
plain tcp, and the bridge is the hub. The run ends when the evader reports capture or
timeout; the others are then stopped with SIGTERM and their summaries merged. ``zenswarm launch``
uses ``launch_pursuit`` for scenarios with a [pursuit] table.

SIGTERM or SIGINT (``core/signals``) end the chase the same way, with ``"interrupted": true`` in the
summary; during start-up they stop what has started and raise. Each child runs in its own process
group (Ctrl-C reaches only the launcher, which stops them in order) and gets SIGTERM if the launcher
dies (PR_SET_PDEATHSIG), so not even a SIGKILLed launcher leaves its hub behind.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

from zenswarm.agents.evader import START_WAIT_S
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import agent_identity
from zenswarm.core.signals import die_with_parent, stopped_by_signals

PY = [sys.executable, "-m"]


#: CPU of one pursuer's round in a host (its share of the batched step, decoding its vehicle's
#: state and the claims it hears, publishing its setpoint and claim): "auto" sizes pursuer hosts by
#: it as it does coverage hosts by AGENT_TICK_CPU_S. Measured as the hosts' process CPU per pursuer
#: and round (summary "pursuer_hosts"): 159-296 us at 50 a host, 71-78 us at 100, 61 us at 200
#: (docs/uav.md, load 20-80); the upper end, so 200 pursuers at 10 Hz make two hosts of 100
PURSUER_ROUND_CPU_S = 300e-6


class Interrupted(ZenswarmError):
    """SIGTERM or SIGINT came before the chase started (what had started is stopped): no summary."""


class _Child(subprocess.Popen):
    """A child whose stdout is read line by line on a thread from its start.

    The referee's summary is 40-60 KB at 50 pursuers, about the pipe's 64 KB: read only at the end,
    a child could block in its last write while the launcher waited for it to exit, and then be
    stopped mid-line (seen twice: a summary cut at 8,192 and at 38,086 characters).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.lines: queue.Queue = queue.Queue()
        self.first_line_at: float | None = None   # when it said it was up (the fleet: its clock starts about then)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.stdout:
            if self.first_line_at is None:
                self.first_line_at = time.monotonic()
            self.lines.put(line)
        self.lines.put(None)

    def next_line(self, timeout: float, stop: threading.Event | None = None) -> str | None:
        """Its next line, or None after ``timeout``; raises ``Interrupted`` once ``stop`` is set."""
        deadline = time.monotonic() + timeout
        while True:
            if stop is not None and stop.is_set():
                raise Interrupted("stopped by a signal while starting")
            try:
                return self.lines.get(timeout=min(0.1, max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                if time.monotonic() >= deadline:
                    return None

    def rest(self, timeout: float = 5.0) -> list[str]:
        """Every line not taken yet, once stdout has closed (or ``timeout``)."""
        self._reader.join(timeout)
        out = []
        while not self.lines.empty():
            line = self.lines.get_nowait()
            if line is not None:
                out.append(line)
        return out


def _start(args, name, procs, log_dir, nice: int = 0) -> _Child:
    def preexec() -> None:     # in the child, between fork and exec
        die_with_parent()
        if nice:
            os.nice(nice)

    err = open(Path(log_dir) / f"{name}.log", "w") if log_dir else subprocess.DEVNULL
    proc = _Child(PY + args, stdout=subprocess.PIPE, stderr=err, text=True, stdin=subprocess.DEVNULL,
                  preexec_fn=preexec, process_group=0)
    procs.append((name, proc))
    return proc


def _end_all(procs, grace_s: float = 5.0) -> None:
    """SIGTERM every child still running, then SIGKILL those still there after ``grace_s``."""
    running = [proc for _, proc in procs if proc.poll() is None]
    for proc in running:
        proc.terminate()
    deadline = time.monotonic() + grace_s
    for proc in running:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_ready(proc: _Child, name, timeout=30.0, stop: threading.Event | None = None):
    line = proc.next_line(timeout, stop) or ""
    if not line.startswith("{"):
        raise ZenswarmError(f"{name} did not start within {timeout:g} s (exit code {proc.poll()}): {line.strip()!r}")
    return json.loads(line)


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process (Linux /proc)."""
    try:
        fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


class _Identities:
    """The run's session options, and each process's own identity from one folder (None: insecure)."""

    def __init__(self, opts, folder: Path | None):
        self.opts, self.folder = opts, folder

    def of(self, name: str):
        return self.opts if self.folder is None else self.opts.with_(credentials=self.folder / name)


def pursuit_session(swarm: str, port: int, groups, insecure: bool, credentials: Path | None = None) -> _Identities:
    """The run's sessions on loopback ``port``: plain tcp, or TLS with every identity of a pursuit
    swarm whose pursuer processes run ``groups`` of ids (created once per folder, kept after)."""
    from zenswarm.core.identity import default_credentials_dir, pursuit_identities
    from zenswarm.core.session import SessionOptions
    from zenswarm.runtime.credentials import ensure_credentials

    if insecure:
        return _Identities(SessionOptions(swarm, f"tcp/127.0.0.1:{port}", insecure=True), None)
    folder = Path(credentials) if credentials is not None else default_credentials_dir(swarm)
    ensure_credentials(folder, pursuit_identities(groups), swarm)
    return _Identities(SessionOptions(swarm, f"tls/127.0.0.1:{port}"), folder)


def _stop(proc: _Child, timeout=10.0, name: str = "process") -> dict | None:
    """SIGTERM, then the last summary line it printed (None if none); SIGKILL after ``timeout`` s."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    lines = [line for line in proc.rest() if line.startswith("{")]
    try:
        return json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        raise ZenswarmError(f"the {name}'s summary was cut off after {len(lines[-1])} characters "
                            f"(exit code {proc.returncode}; see its log)") from None


class _sim_clock:
    """The simulation clock as the target's TargetState carries it (for timed fault injection)."""

    def __init__(self, opts):
        from zenswarm.core import keys, wire
        from zenswarm.core.session import open_session

        swarm = opts.swarm
        self.t = self.t0 = None
        self.session = open_session(opts, "client")

        def on_target(sample):
            msg = wire.decode(sample.payload, wire.TargetState)
            if msg is not None:
                self.t = msg.t_s
                if msg.moving and self.t0 is None:
                    self.t0 = msg.t_s

        self.sub = self.session.declare_subscriber(keys.target_state(swarm), on_target)

    def tau(self):
        """Chase time: since the target started moving."""
        return None if self.t0 is None else self.t - self.t0

    def close(self):
        self.session.close()


def _start_console(scenario_path, port: int, session_args: list[str], procs, log_dir, stop=None) -> None:
    """The web console of a pursuit run (UAVs, active pursuer, target, ZVD cells, wind); prints its URL."""
    console = _start(["zenswarm.cli.main", "console", "--port", str(port), "--scenario", str(scenario_path),
                      *session_args], "console", procs, log_dir)
    line = console.next_line(60.0, stop) or ""
    if "http://" not in line:
        raise ZenswarmError(f"the console did not start (exit code {console.poll()}; see its log)")
    print(f"launch: {line.strip().removeprefix('console: ')}", flush=True)


@stopped_by_signals
def launch_pursuit(scenario_path, single_pursuer: int | None = None, zenoh_port: int = 7447, swarm: str = "default",
                   log_dir=None, kill: dict[int, float] | None = None, record=None, viewer: bool = False,
                   agent_nice: int = 0, agents_per_process=None, insecure: bool = False,
                   credentials: Path | None = None, console_port: int | None = None, ros2: bool = False,
                   stop: threading.Event | None = None) -> dict:
    """Run the scenario; ``kill`` = {pursuer id: chase time} SIGKILLs pursuer agents mid-chase (tests);
    ``agents_per_process`` (K or "auto"; default the scenario's ``runtime.agents_per_process``) > 1
    runs the pursuers in hosts of K over one Zenoh session each (``zenswarm host --role pursuer``);
    ``agent_nice`` > 0 runs the agents at a lower CPU priority than the simulated world and the
    bridge (benchmarks: on real hardware the autopilots do not share the agents' processors).

    Secure by default (``pursuit_session``): a hub with the swarm's access control, every process a
    client with its own identity from ``credentials`` (default: the swarm's folder); ``insecure``
    runs plain tcp with the bridge as the hub. ``console_port`` (``launch --console``): the web console
    too, as the operator, once the bridge (which answers for the scenario) is up; its URL is printed.
    ``ros2`` (``launch --ros2``): the fleet publishes the UAVs' and target's poses in ROS 2, as with
    ``[ros2] enabled = true`` in the file; the hub grants the run's ROS 2 side either way.
    ``stop`` (set by SIGTERM and SIGINT while it runs: ``stopped_by_signals``) ends the chase early."""
    from zenswarm.bridge.pursuit_offline import library_reference, offline_for_scenario
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.scenario_ros2 import domain_id, with_ros2

    scenario = with_ros2(load_scenario(scenario_path), ros2)
    n = len(scenario.initial_positions())
    from zenswarm.runtime.launch_children import host_chunks, resolve_agents_per_process

    setting = agents_per_process or scenario.runtime.agents_per_process
    k = resolve_agents_per_process(setting, n, rate_hz=scenario.pursuit.round_hz, tick_cpu_s=PURSUER_ROUND_CPU_S)
    chunks = host_chunks(n, k)
    ids = pursuit_session(swarm, zenoh_port, [range(lo, hi + 1) for lo, hi in chunks], insecure, credentials)
    if ids.folder is not None:      # the hub grants this run's ROS 2 side (none when it is off), as launcher.py's
        from zenswarm.core.ros2_acl import Ros2Access, write_access

        write_access(ids.folder, Ros2Access.of(scenario.ros2))
    ros2_args = ["--ros2"] if ros2 else []
    common = lambda identity: ids.of(identity).to_args()   # noqa: E731 - each process its own identity
    single = ["--single-pursuer", str(single_pursuer)] if single_pursuer is not None else []
    procs: list = []
    started = time.monotonic()
    load_before = os.getloadavg()
    try:
        if not insecure:    # the hub enforces every identity's rows; the bridge is a client like the rest
            hub = _start(["zenswarm.runtime.hub", *common("hub")], "hub", procs, log_dir)
            if "hub listening" not in (hub.next_line(30.0, stop) or ""):
                raise ZenswarmError(f"the Zenoh hub did not start (exit code {hub.poll()}; see its log)")
        fleet = _start(["zenswarm.cli.main", "sim", str(scenario_path), *ros2_args, *common("fleet")], "fleet", procs, log_dir)
        _wait_ready(fleet, "fleet", stop=stop)
        bridge = _start(["zenswarm.cli.main", "bridge", str(scenario_path), *(["--hub"] if insecure else []),
                         *common("bridge")], "bridge", procs, log_dir)
        _wait_ready(bridge, "bridge", stop=stop)
        if console_port is not None:
            _start_console(scenario_path, console_port, common("operator"), procs, log_dir, stop)
        view = None
        if record is not None and str(record).endswith(".mcap"):   # every bus message (cli/record.py)
            domain = ["--ros2-domain", str(domain_id(scenario.ros2))] if scenario.ros2.enabled else []
            view = _start(["zenswarm.cli.main", "record", str(record), "--scenario", str(scenario_path), *domain,
                           *common("viewer")],
                          "record", procs, log_dir)
        elif record is not None or viewer:
            view = _start(["zenswarm.bridge.pursuit_view", str(scenario_path), *common("viewer"),
                           *(["--record", str(record)] if record is not None else []),
                           *(["--spawn"] if viewer else [])], "view", procs, log_dir)
        agent = ["zenswarm.cli.main", "agent", "--scenario", str(scenario_path)]
        if k > 1:
            if kill:
                raise ZenswarmError("killing single pursuers needs one process per pursuer (agents_per_process = 1)")
            host = ["zenswarm.cli.main", "host", "--role", "pursuer", "--scenario", str(scenario_path)]
            pursuers = [_start([*host, "--ids", f"{lo}-{hi}", *common(agent_identity(range(lo, hi + 1)).name), *single],
                               f"pursuers{lo}-{hi}", procs, log_dir, agent_nice) for lo, hi in chunks]
        else:
            pursuers = [_start([*agent, "--role", "pursuer", "--id", str(i), *common(f"agent-{i}"), *single],
                               f"pursuer{i}", procs, log_dir, agent_nice) for i in range(n)]
        evader = _start([*agent, "--role", "evader", *common("evader"), *single], "evader", procs, log_dir, agent_nice)
        # the referee may hold the chase up to START_WAIT_S for late vehicles, then it runs its course
        deadline = time.monotonic() + scenario.pursuit.start_s + START_WAIT_S + scenario.pursuit.max_duration_s + 30.0
        kills = dict(kill or {})
        clock = _sim_clock(ids.of("viewer")) if kills else None
        while evader.poll() is None and time.monotonic() < deadline and not stop.wait(0.02):
            tau = clock.tau() if clock else None
            for pid, at in list(kills.items()):
                if tau is not None and tau >= at:
                    pursuers[pid].kill()
                    kills.pop(pid)
        if clock:
            clock.close()
        cpu = {name: cpu_seconds(proc.pid) for name, proc in procs}
        chase_wall = time.monotonic() - started
        referee = _stop(evader, timeout=10.0, name="evader/referee")
        if referee is None and stop.is_set():    # stopped before it had set up its own handlers
            raise Interrupted("stopped by a signal before the chase started")
        if referee is None:
            raise ZenswarmError("the evader/referee ended without a summary (see its log)")
        for p in pursuers:      # all at once: one by one, their session closes added up (12 x 2-5 s at load)
            if p.poll() is None:
                p.terminate()
        hosts = [_stop(p, timeout=5.0) or {} for p in pursuers]
        pursuer_procs = [(name, proc) for name, proc in procs if name.startswith("pursuer")]
        pursuer_summaries = [row for h in hosts for row in h.get("agents", [h])]
        if view is not None:
            _stop(view)
        bridge_summary = _stop(bridge, timeout=30.0) or {}  # 200 links: a large summary, on a loaded machine
        fleet_summary = _stop(fleet, timeout=30.0) or {}
    finally:
        _end_all(procs)
    vehicles = []
    # a fleet stopped without its summary (starved past its exit deadline) leaves the bridge's side
    fleet_rows = fleet_summary.get("vehicles") or [{}] * len(bridge_summary.get("vehicles", []))
    for b, f in zip(bridge_summary.get("vehicles", []), fleet_rows):
        vehicles.append({"id": b["system_id"] - 1, "bridge_received": b["received"],
                         "bridge_setpoints_sent": b["setpoints_sent"], "vehicle_sent": f.get("sent"),
                         "vehicle_received": f.get("received"), "vehicle_setpoints": f.get("setpoints"),
                         "bad_datagrams": b["bad_datagrams"] + f.get("bad_datagrams", 0), "failsafes": f.get("failsafes"),
                         "failsafe_chase_times_s": [round(t - (referee.get("chase_start_s") or 0.0), 2)
                                                    for t in f.get("failsafe_times_s", [])],
                         "link_losses": b["link_losses"],
                         "link_loss_chase_times_s": [round(t - (referee.get("chase_start_s") or 0.0), 2)
                                                     for t in b.get("loss_vehicle_times_s", [])],
                         "setpoint_rate_hz": f.get("setpoint_rate_hz"),
                         "setpoint_loss": round(1 - f["setpoints"] / b["setpoints_sent"], 4)
                         if f and b["setpoints_sent"] else None,
                         "telemetry_loss": round(max(0.0, 1 - b["received"] / f["sent_to_peer"]), 4)
                         if f.get("sent_to_peer") else None,
                         "latency": b["latency"]})
    pursuer_cpu = [c for name, c in cpu.items() if name.startswith("pursuer") and c is not None]
    sent = [q.get("claims_sent", 0) for q in pursuer_summaries]
    rounds = max([q.get("rounds", 0) for q in pursuer_summaries] + [1])
    claim_rate = sum(sent) / rounds * scenario.pursuit.round_hz  # claims/s of the whole swarm
    end = referee.get("capture_time_s") or scenario.pursuit.max_duration_s
    # vehicles fail safe to Hold at teardown (agents stop first): only failsafes in the chase count
    in_chase = sum(1 for v in vehicles for t in v["failsafe_chase_times_s"] if 0.0 <= t <= end)
    return referee | {
        "interrupted": stop.is_set(),   # SIGTERM or SIGINT ended the chase
        "evader_strategy": scenario.evader.strategy,
        "offline": offline_for_scenario(scenario, single_pursuer if single_pursuer is not None
                                        else scenario.pursuit.single_pursuer),
        "library": library_reference(scenario, single_pursuer if single_pursuer is not None
                                     else scenario.pursuit.single_pursuer),
        "latency_setpoint_to_motion": bridge_summary.get("latency_setpoint_to_motion"),
        "latency_agent_to_bridge": bridge_summary.get("latency_agent_to_bridge"),  # its first leg
        "latency_floor": bridge_summary.get("latency_floor"),     # the vehicle model's own share (bridge/motion_probe.py)
        "latency_excess": bridge_summary.get("latency_excess"),   # each probe's latency beyond its floor
        "probes_dropped": bridge_summary.get("probes_dropped"),
        "failsafes_in_chase": in_chase,
        "target_world": fleet_summary.get("target"),  # the target as simworld integrated it
        "claims": {"sent": sum(sent), "per_s": round(claim_rate, 1), "every_round_per_s": n * scenario.pursuit.round_hz,
                   "deliveries_per_s": round(claim_rate * (n - 1), 0)},  # each claim reaches the other pursuers
        "mavlink": vehicles,
        "pursuer_hosts": [host_cost(h, cpu.get(name)) for (name, _), h in zip(pursuer_procs, hosts) if "agents" in h],
        "cpu_s": {"fleet": cpu.get("fleet"), "bridge": cpu.get("bridge"),
                  "evader": cpu.get("evader") if cpu.get("evader") is not None else referee.get("cpu_s"),
                  "pursuer_mean": round(sum(pursuer_cpu) / len(pursuer_cpu), 2) if pursuer_cpu else None,
                  "pursuer_max": max(pursuer_cpu) if pursuer_cpu else None, "over_wall_s": round(chase_wall, 1)},
        "conditions": {"wall_s": round(time.monotonic() - started, 1),
                       "fleet_up_s": round(fleet.first_line_at - started, 2),
                       "agents_per_process": k, "agent_nice": agent_nice, "load_before": [round(x, 2) for x in load_before],
                       "load_after": [round(x, 2) for x in os.getloadavg()], "cpus": os.cpu_count()},
    }


def host_cost(host: dict, process_cpu_s: float | None = None) -> dict:
    """A pursuer host's ids and rounds, and per pursuer and round: the CPU of its step (law and
    publishing) and of its whole process (with decoding what it hears; what
    ``PURSUER_ROUND_CPU_S`` is set from).

    >>> host_cost({"ids": [0, 1, 2, 3], "ticks": 100, "law_cpu_s": 0.08, "agents": []}, 0.2)
    {'ids': '0-3', 'rounds': 100, 'step_cpu_us': 200.0, 'process_cpu_us': 500.0}
    """
    ids, ticks = host["ids"], host.get("ticks") or 0
    per = 1e6 / ticks / len(ids) if ticks else None
    return {"ids": f"{min(ids)}-{max(ids)}", "rounds": ticks,
            "step_cpu_us": round(host.get("law_cpu_s", 0.0) * per, 1) if per else None,
            "process_cpu_us": round(process_cpu_s * per, 1) if per and process_cpu_s is not None else None}


def is_pursuit_scenario(path) -> bool:
    """A scenario file with a [pursuit] table is launched by this module."""
    import tomllib

    try:
        with open(path, "rb") as f:
            return "pursuit" in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False  # the regular loader reports the problem


def result_line(s: dict) -> str:
    lat = s.get("latency_setpoint_to_motion") or {}
    off, lib = s["offline"], s.get("library") or {"captured": False}
    got = f"captured by {s['captured_by']} at {s['capture_time_s']:.2f} s" if s["captured"] else "not captured"
    off_got = f"{off['capture_time_s']:.2f} s" if off["captured"] else "no capture"
    lib_got = f"{lib['capture_time_s']:.2f} s" if lib["captured"] else "no capture"
    if s.get("evader_strategy", "straight") != "straight":
        lib_got += ", both for a straight target"
    return (f"result: {s['pursuers']} pursuers, {got} (offline {off_got}, games.relay {lib_got}); "
            f"active {s['active_sequence']} "
            f"switching at {s['switch_times_s']} s; max overlap {s['max_overlap_s']:.2f} s; setpoint-to-motion "
            f"p50 {lat.get('p50_ms')} ms p99 {lat.get('p99_ms')} ms; chase started {s['start_delay_s']} s late")


def launch_and_report(scenario_path, single_pursuer, session, summary_path, obj, record=None, viewer=False,
                      agents_per_process=None, console_port: int | None = None, ros2: bool = False) -> None:
    """``zenswarm launch`` for pursuit scenarios: run, print the result line, write the summary."""
    from zenswarm.core.session import port_in_use

    if port_in_use(session.endpoint):
        raise ZenswarmError(f"{session.endpoint} is in use: the pursuit launcher hosts its own hub "
                            f"(pass --endpoint {'tcp' if session.insecure else 'tls'}/127.0.0.1:PORT)")
    port = int(session.endpoint.rpartition(":")[2])
    try:
        summary = launch_pursuit(scenario_path, single_pursuer, port, session.swarm, record=record, viewer=viewer,
                                 agents_per_process=agents_per_process, insecure=session.insecure,
                                 credentials=session.credentials, console_port=console_port, ros2=ros2)
    except Interrupted as exc:
        print(f"launch: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(130) from None
    if summary_path:
        Path(summary_path).write_text(json.dumps(summary, indent=1))
    print(result_line(summary))
    if summary_path:
        print(f"summary: {summary_path}")
    if summary["interrupted"]:    # as the one-machine launch: 130 after SIGTERM or Ctrl-C
        raise SystemExit(130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zenswarm.bridge.pursuit_launch")
    ap.add_argument("scenario")
    ap.add_argument("--single-pursuer", type=int, default=None)
    ap.add_argument("--zenoh-port", type=int, default=7447)
    ap.add_argument("--log-dir", default=None)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--record", default=None, help="save a Rerun recording of the chase (.rrd)")
    ap.add_argument("--insecure", action="store_true", help="plain tcp, no identities or access control")
    args = ap.parse_args(argv)
    summary = launch_pursuit(args.scenario, args.single_pursuer, args.zenoh_port, log_dir=args.log_dir,
                             record=args.record, insecure=args.insecure)
    if args.json:
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key}: {json.dumps(value)}")
        print(result_line(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
