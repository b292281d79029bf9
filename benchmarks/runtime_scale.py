"""N = 50 ... 1000 robots in real time: one process per robot against hosts of K agents.

Runs the real launcher (hub, simworld, agent processes or hosts) on loopback and reports, per case:
achieved control rate (Hz: mean and minimum over agents); message age p50 / p99 (ms: median of the
agents' p50, worst agent's p99; the exchange between processes, so zero with one host); the control
loop's latency p50 / p99 (hosts: ms from the sim's frame stamp to that tick's commands sent, rounds
and law included); CPU per agent-tick (us: all agent-carrying processes' CPU between the sampler's
first and last reading, once a second, divided by the agent-ticks of that window: the run's
agent-ticks times the share of the sim's ticks it spans); RSS per robot (MB: their RSS summed over
N; PSS beside it, shared library pages divided among the processes that map them); start-up time
(s: launch to the first frame, which simworld sends once every agent is alive); messages received
per agent-tick; and the final centroid error beside the offline ``coverage run``
(``coverage.simulate``, Euler at the same dt) of the same scenario and seed, and beside the same
law driving the same pymunk robots offline (exact neighbours, no middleware: what separates the
robots' dynamics from the exchange). The domain grows with N at the main scenario's robot density
(side sqrt(N / 12) m); robots are numbered along a Hilbert curve so that a host's contiguous ids
are neighbours in space (the batch keys' regions then localise).

Modes: ``process`` (one process per robot, ``zenswarm agent``: a host of one), ``host1`` (one
``zenswarm host`` per robot: the same code by the other command), ``legacy`` (one ``zenswarm
agent`` per robot run by ``--legacy-python``, the Python of another checkout: e.g. one before the
one runtime, whose agents ran their own per-agent loop; ``--other-python NAME=PYTHON`` adds a mode
NAME the same way, for a third checkout), ``auto`` (``agents_per_process = "auto"``: one host per
core) and ``K`` (an integer: hosts of K agents). ``--repeat R`` runs the whole list R times,
interleaved, every other repeat in the reverse order (a trend in the load then favours no mode);
the last tables give each mode's median over the repeats and each mode's CPU over the first
mode's, repeat by repeat.

    python benchmarks/runtime_scale.py --n 50 200 --modes process auto 25
    python benchmarks/runtime_scale.py --n 1000 --modes auto --rate 5 --duration 10
    python benchmarks/runtime_scale.py --n 200 --modes 50 --region-size 1e9   # batching without localisation
    python benchmarks/runtime_scale.py --n 200 --modes auto --ros2 --repeat 5   # CPU with / without ROS 2 publishing
    git worktree add --detach /tmp/old OLD && python3 -m venv /tmp/old/.venv && /tmp/old/.venv/bin/pip install -e /tmp/old
    python benchmarks/runtime_scale.py --n 12 25 --modes legacy process --repeat 3 --legacy-python /tmp/old/.venv/bin/python

The machine's load average is printed with every row: figures taken on a shared machine are upper
bounds of what an idle one gives.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from zenswarm.core.scenario import load_scenario
from zenswarm.core.session import SessionOptions, free_port
from zenswarm.runtime.launch_children import Child, settings_from
from zenswarm.runtime.launch_supervisor import Launcher

TEMPLATE = """
[domain]
polygon = [[0, 0], [{L}, 0], [{L}, {L}], [0, {L}]]
[agents]
positions = {positions}
[density]
floor = 0.05
[[density.gaussian]]
name = "blob"
sigma = {sigma}
orbit = {{ center = [{c}, {c}], radius = {r}, omega = 0.3 }}
[control]
law = "tvd-d1"
kappa = 1.0
dt = {dt}
duration = {duration}
vmax = 0.3
integrator = "euler"
[sim]
mode = "realtime"
start_timeout_s = 300.0
watchdog_s = {watchdog}
[network]
exchange = "all"
region_size_m = 0.25
max_age_s = 2.0
[runtime]
agents_per_process = {k}
batch_region_m = {region}
[launch]
sample_every_s = {sample}
"""

#: --ros2: every process also publishes in ROS 2 (docs/ros2.md): poses, /tf, cmd_vel, markers; a
#: subscriber on every ROS 2 topic in this process makes each publisher publish (they skip unheard topics)
ROS2_TABLE = "[ros2]\nenabled = true\n"

TICKS = os.sysconf("SC_CLK_TCK")


def load() -> str:
    return "load %.1f %.1f %.1f" % os.getloadavg()


def hilbert_index(order: int, x: int, y: int) -> int:
    """Position of cell (x, y) along the Hilbert curve over a 2^order square (the classic xy2d)."""
    d, s = 0, 1 << (order - 1)
    while s > 0:
        rx, ry = int(x & s > 0), int(y & s > 0)
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:
            if rx == 1:
                x, y = s - 1 - x, s - 1 - y
            x, y = y, x
        s >>= 1
    return d


def positions(n: int, side: float, seed: int = 1) -> np.ndarray:
    """n uniform positions in the square, numbered along a Hilbert curve."""
    p = np.random.default_rng(seed).uniform(0.02 * side, 0.98 * side, (n, 2))
    cells = np.minimum((p / side * 64).astype(int), 63)
    return p[np.argsort([hilbert_index(6, int(x), int(y)) for x, y in cells], kind="stable")]


def proc_sample(pid: int) -> tuple[float, float, float] | None:
    """(cpu seconds, RSS MB, PSS MB) of a live process, None if gone. PSS divides each shared page
    among the processes mapping it (llvmlite's 70 MB library is counted once over all hosts)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / TICKS
        mem = {line.split(":")[0]: int(line.split()[1]) for line in
               Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()[1:] if line.endswith("kB")}
        return cpu, mem["Rss"] / 1024, mem["Pss"] / 1024
    except (OSError, KeyError, IndexError, ValueError):
        return None


class Sampler(threading.Thread):
    """CPU seconds and RSS of the launcher's children, once a second, from the first tick on.

    Only readings taken while the run still ticked count: a reading at the run's final tick (the
    sim stopped, the processes tearing down) adds the teardown's CPU with no tick for it. With ROS 2
    on, a host's teardown (100 publishers, their tokens and matching listeners) took 0.1-0.15 s of
    CPU, which read as +9 us an agent-tick at 200 robots in the runs whose last reading fell after it."""

    def __init__(self, launcher: Launcher):
        super().__init__(daemon=True)
        self.launcher = launcher
        self.done = threading.Event()
        self.role: dict[int, str] = {}
        self.readings: list[tuple[int, dict[int, tuple[float, float, float]]]] = []   # (sim tick, pid -> sample)

    def run(self) -> None:
        while not self.done.wait(1.0):
            mon = getattr(self.launcher, "monitor", None)
            if mon is None or mon.tick < 0:
                continue
            tick, reading = mon.tick, {}
            hub = getattr(self.launcher, "hub", None)
            for name, c in [*list(self.launcher.children.items()), *([("hub", hub)] if hub is not None else [])]:
                if c.proc is None or (s := proc_sample(c.proc.pid)) is None:
                    continue
                self.role[c.proc.pid] = "agents" if name.startswith(("agent-", "host-")) else name
                reading[c.proc.pid] = s
            self.readings.append((tick, reading))

    def _span(self) -> list:
        """The readings taken before the run's final tick (all of them if none was)."""
        final = self.readings[-1][0] if self.readings else 0
        return [r for r in self.readings if r[0] < final] or self.readings

    def _ends(self, pid: int) -> tuple | None:
        mine = [r[pid] for _, r in self._span() if pid in r]
        return (mine[0], mine[-1]) if mine else None

    def window_share(self, last_tick: int) -> float:
        """The share of the run's ticks (0 .. ``last_tick``) between the first and the last reading:
        CPU over that window is compared with as many agent-ticks (against all of the run's, a
        window up to 2 s short of a 10 s run read 0-20 % too little, a different share each run)."""
        span = self._span()
        return math.nan if not span else (span[-1][0] - span[0][0]) / max(last_tick + 1, 1)

    def cpu_s(self, role: str) -> float:
        return sum(last[0] - first[0] for p in self.role if self.role[p] == role and (ends := self._ends(p))
                   for first, last in [ends])

    def rss_mb(self, role: str) -> float:
        return sum(ends[1][1] for p in self.role if self.role[p] == role and (ends := self._ends(p)))

    def pss_mb(self, role: str) -> float:
        return sum(ends[1][2] for p in self.role if self.role[p] == role and (ends := self._ends(p)))


class OtherPython(Child):
    """A launcher child run by another checkout's Python (mode ``legacy``)."""

    python = sys.executable

    def start(self) -> None:
        with open(self.log_path, "a") as out:
            self.proc = subprocess.Popen([self.python, "-m", *self.args], stdout=subprocess.PIPE, stderr=out,
                                         stdin=subprocess.DEVNULL, text=True, process_group=0,
                                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.reported = False


class MonitoredLauncher(Launcher):
    """The launcher, with its monitor reachable by the sampler (to start sampling at the first tick);
    ``hosts_of_one`` runs ``zenswarm host`` per robot, ``legacy_python`` runs the agents by that Python."""

    hosts_of_one = False
    legacy_python: str | None = None     # the agents' Python (modes legacy and --other-python)
    ros2_heard = 0      # --ros2: samples a ROS 2 viewer on every topic received (so every publisher has a subscriber)

    @property
    def hosted(self) -> bool:
        return self.hosts_of_one or super().hosted

    def _child(self, name: str, args: list[str]) -> Child:
        if self.legacy_python is None or not name.startswith("agent-"):
            return super()._child(name, args)
        c = OtherPython(name, args, self.logs / f"{name}.log")
        c.python = self.legacy_python
        c.start()
        return c

    def _supervise(self, monitor):
        self.monitor = monitor
        if not self.scn.ros2.enabled:
            return super()._supervise(monitor)
        from zenswarm.core.scenario_ros2 import domain_id
        from zenswarm.core.session import open_session

        viewer = open_session(self._opts("ros2"), role="client")   # like RViz2 on every topic, as identity ros2

        def heard(_sample) -> None:
            self.ros2_heard += 1
        viewer.declare_subscriber(f"{domain_id(self.scn.ros2)}/**", heard)
        try:
            return super()._supervise(monitor)
        finally:
            viewer.close()


def offline_error(path: Path) -> float:
    from zenswarm.coverage.simulate import simulate_scenario

    r = simulate_scenario(load_scenario(path))
    return float(r.centroid_error[-1])


def offline_robots_error(path: Path) -> float:
    """The same law on the same pymunk robots (simworld's world, seed and headings), stepped in one
    process with every robot's exact neighbours: the swarm's error if the middleware added nothing.
    The integrator reference above moves points; these robots turn before they drive (unicycles
    tracking a point 2 cm ahead), which is the rest of the gap."""
    from zenswarm.coverage.integrals import stacked_quantities
    from zenswarm.coverage.laws import stacked_velocities
    from zenswarm.runtime.monitor import coverage_metrics
    from zenswarm.simworld.world import World

    scn = load_scenario(path)
    c, dom, density = scn.control, scn.domain_polygon(), scn.density_field()
    world = World.for_scenario(scn, np.random.default_rng(scn.sim.seed))
    steps = int(round(c.duration / c.dt))
    for k in range(steps):
        p = world.poses()[:, :2]
        v, _ = stacked_velocities(c.law, stacked_quantities(dom, p, density, k * c.dt, c.tol), c.kappa, c.hops, c.vmax)
        world.step(dict(enumerate(map(tuple, v.tolist()))), c.dt)
    return coverage_metrics(dom, world.poses()[:, :2], density, steps * c.dt)[0]


def _stat(values, f) -> float:
    vals = [v for v in values if v is not None]
    return float(f(vals)) if vals else math.nan


ONE_PER_ROBOT = ("process", "host1", "legacy")     # and the modes of --other-python (run_case's ``pythons``)


def run_case(n: int, mode: str, rate: float, duration: float, region: float, workdir: Path,
             offline: dict, secure: bool = False, pythons: dict | None = None, ros2: bool = False) -> dict:
    side = math.sqrt(n / 12)
    dt = 1.0 / rate
    pythons = pythons or {}
    k = 1 if mode in ONE_PER_ROBOT or mode in pythons else mode
    path = workdir / f"scale_{n}_{mode}{'_ros2' if ros2 else ''}.toml"
    path.write_text(ROS2_TABLE * ros2 + TEMPLATE.format(
        L=round(side, 4), positions=json.dumps(np.round(positions(n, side), 5).tolist()), sigma=round(0.15 * side, 4),
        c=round(side / 2, 4), r=round(side / 4, 4), dt=dt, duration=duration, watchdog=max(0.5, 3 * dt),
        k=f'"{k}"' if k == "auto" else k, region='"auto"' if region == "auto" else float(region),
        # the launcher's monitor computes every robot's cell per sample (one compiled call: ~50 ms
        # at N = 1000), ten samples a run
        sample=max(0.5, duration / 10)))
    scn = load_scenario(path)
    # plain tcp by default, as the figures of docs/runtime.md; --security secure: mutual TLS + access control
    if secure:
        opts = SessionOptions(swarm=f"bench{n}", endpoint=f"tls/127.0.0.1:{free_port()}", credentials=workdir / "creds")
    else:
        opts = SessionOptions(swarm=f"bench{n}", endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)
    cfg = replace(settings_from(scn, path, None, False, True, None, None, False), progress=False)
    launcher = MonitoredLauncher(scn, opts, cfg, threading.Event())
    launcher.hosts_of_one = mode == "host1"
    if mode == "legacy" or mode in pythons:
        if pythons.get(mode) is None:
            raise SystemExit("mode legacy needs --legacy-python (the Python of the checkout to compare with)")
        launcher.legacy_python = pythons[mode]
    sampler = Sampler(launcher)
    sampler.start()
    load_before = load()
    t0 = time.monotonic()
    s = launcher.run()
    sampler.done.set()
    agents = s["agents"]
    ticks = sum(a.get("ticks", 0) for a in agents)
    rates = [a.get("rate_hz", 0.0) for a in agents]
    if not launcher.hosted or not s["processes"] or "received" not in s["processes"][0]:
        received = sum(a.get("received", 0) for a in agents)
    else:   # a host's batches reach all its agents at once: per agent-tick, batches / agents of the host
        received = sum(p.get("received", 0) for p in s["processes"])
    if n not in offline:
        big = n > offline.get("max_n", 200)
        offline[n] = (math.nan, math.nan) if big else (offline_error(path), offline_robots_error(path))
    run_s = s["run_wall_s"]
    share = sampler.window_share(launcher.monitor.tick)
    window_ticks, window_s = max(ticks * share, 1), max(run_s * share, 1e-9)     # what the CPU readings span
    return {"n": n, "mode": str(mode) + ("+ros2" if ros2 else ""), "ros2": ros2, "k": cfg.agents_per_process, "rate": rate, "hosts": len(s["processes"]),
            "rate_hz_mean": float(np.mean(rates)), "rate_hz_min": float(np.min(rates)),
            "age_p50_ms": s["age_ms"]["p50"], "age_p99_ms": s["age_ms"]["p99"],
            # hosts: frame stamp -> that tick's commands sent (median of the hosts' p50, worst p99)
            "loop_p50_ms": _stat([p.get("loop_p50_ms") for p in s["processes"]], np.median),
            "loop_p99_ms": _stat([p.get("loop_p99_ms") for p in s["processes"]], np.max),
            "cpu_us_per_agent_tick": 1e6 * sampler.cpu_s("agents") / window_ticks,
            # hosts: what is not the law (exchange, Zenoh's threads, stats), from the hosts' own law timer
            "nonlaw_us_per_agent_tick": 1e6 * sampler.cpu_s("agents") / window_ticks
                                        - 1e6 * sum(p.get("law_cpu_s", math.nan) for p in s["processes"]) / max(ticks, 1),
            "rss_mb_per_robot": sampler.rss_mb("agents") / n, "pss_mb_per_robot": sampler.pss_mb("agents") / n,
            "hub_cpu_pct": 100 * sampler.cpu_s("hub") / window_s,
            "sim_cpu_pct": 100 * sampler.cpu_s("sim") / window_s,
            # launch to the first frame (the world starts once every agent is alive)
            "startup_s": (launcher.monitor.first_wall or math.nan) - t0, "messages_per_agent_tick": received / max(ticks, 1),
            "centroid_error_first": s["centroid_error"][0] if s["centroid_error"] else math.nan,
            "centroid_error_last": s["centroid_error"][-1] if s["centroid_error"] else math.nan,
            "offline_error_last": offline[n][0], "offline_robots_error_last": offline[n][1], "completed": s["completed"], "exits": len(s["events"]),
            "ros2_samples_heard": launcher.ros2_heard,
            # --ros2: the hosts' own thread CPU in ROS 2 publishing (within this run, so the load cancels)
            "ros2_us_per_agent_tick": 1e6 * sum(p.get("ros2_cpu_s", 0.0) for p in s["processes"]) / max(ticks, 1),
            "agent_ticks": ticks, "window_share": share, "agents_cpu_s": sampler.cpu_s("agents"),
            "wall_s": time.monotonic() - t0, "load_before": load_before, "load_after": load()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=[50, 100, 200, 500, 1000])
    ap.add_argument("--modes", nargs="*", default=["process", "auto", "25", "100"],
                    help="process, host1 or legacy (one per robot, N <= 50), auto, or an integer K")
    ap.add_argument("--repeat", type=int, default=1, help="run the cases this many times, interleaved")
    ap.add_argument("--legacy-python", default=None, help="mode legacy: the Python of the checkout to compare with")
    ap.add_argument("--other-python", action="append", default=[], metavar="NAME=PYTHON",
                    help="a mode NAME (one agent per robot) run by that Python (repeatable)")
    ap.add_argument("--rate", type=float, default=20.0, help="control rate (Hz): the sim's dt is 1 / rate")
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per case (real time)")
    ap.add_argument("--region-size", default="auto", help="side of the batch keys' regions (m), or auto")
    ap.add_argument("--offline-max-n", type=int, default=200, help="offline reference only up to this N (slow)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument("--security", choices=["insecure", "secure"], default="insecure",
                    help="plain tcp (default, as the docs' figures) or mutual TLS + access control")
    ap.add_argument("--ros2", action="store_true",
                    help="run every case without and then with ROS 2 publishing ([ros2] enabled), and compare CPU")
    args = ap.parse_args()
    print(f"zenswarm runtime_scale: python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, {args.rate:g} Hz real time, {args.duration:g} s per case; {load()}")
    rows, offline = [], {"max_n": args.offline_max_n}
    with tempfile.TemporaryDirectory() as tmp:
        # --ros2: without and with back to back, the order swapped every other repeat (a trend in the load then
        # favours neither)
        # and the modes in the reverse order every other repeat, for the same reason
        pythons = {"legacy": args.legacy_python}
        for other in args.other_python:
            name, _, python = other.partition("=")
            if not python:
                raise SystemExit(f"--other-python takes NAME=PYTHON, got {other!r}")
            pythons[name] = python
        one_per_robot = (*ONE_PER_ROBOT, *pythons)
        cases = [(rep, n, mode, ros2) for rep in range(args.repeat) for n in args.n
                 for mode in (args.modes if rep % 2 == 0 else args.modes[::-1])
                 for ros2 in (((False, True) if rep % 2 == 0 else (True, False)) if args.ros2 else (False,))]
        for r, n, mode, ros2 in cases:
            if mode in one_per_robot and n > 50:
                continue
            m = mode if mode in (*one_per_robot, "auto") else int(mode)
            row = run_case(n, m, args.rate, args.duration, args.region_size, Path(tmp), offline,
                           secure=args.security == "secure", pythons=pythons, ros2=ros2)
            row["repeat"] = r
            rows.append(row)
            print(f"N={n:4d} {row['mode']:7s} K={row['k']:4d} hosts={row['hosts']:4d} rate {row['rate_hz_mean']:5.1f} "
                  f"(min {row['rate_hz_min']:5.1f}) Hz  age p50 {row['age_p50_ms']:6.1f} p99 {row['age_p99_ms']:7.1f} ms  "
                  f"loop p50 {row['loop_p50_ms']:6.1f} p99 {row['loop_p99_ms']:6.1f} ms  "
                  f"CPU {row['cpu_us_per_agent_tick']:6.0f} (not law {row['nonlaw_us_per_agent_tick']:5.0f}) us/agent-tick  RSS {row['rss_mb_per_robot']:5.1f} (PSS {row['pss_mb_per_robot']:4.1f}) MB/robot  "
                  f"start {row['startup_s']:5.1f} s  msgs {row['messages_per_agent_tick']:6.2f}/agent-tick  "
                  f"err {row['centroid_error_first']:.3f} -> {row['centroid_error_last']:.3f} "
                  f"(offline {row['offline_error_last']:.3f}, same robots {row['offline_robots_error_last']:.3f})  hub {row['hub_cpu_pct']:4.1f} % sim "
                  f"{row['sim_cpu_pct']:4.1f} %  [{row['load_before']} -> {row['load_after']}]", flush=True)
    ratios: dict[tuple, list[float]] = {}
    for off, on in (sorted(pair, key=lambda r: r["ros2"]) for pair in zip(rows[0::2], rows[1::2]) if args.ros2):
        if on["ros2"] and not off["ros2"]:   # --ros2: the target is at most 10 % more CPU per agent-tick
            ratios.setdefault((off["n"], off["mode"]), []).append(on["cpu_us_per_agent_tick"] / off["cpu_us_per_agent_tick"])
            print(f"ROS 2: N={off['n']} {off['mode']}: CPU {off['cpu_us_per_agent_tick']:.0f} -> "
                  f"{on['cpu_us_per_agent_tick']:.0f} us/agent-tick "
                  f"({100 * (on['cpu_us_per_agent_tick'] / off['cpu_us_per_agent_tick'] - 1):+.1f} %; the hosts' own "
                  f"ROS 2 publishing {on['ros2_us_per_agent_tick']:.1f} us/agent-tick, "
                  f"{100 * on['ros2_us_per_agent_tick'] / (on['cpu_us_per_agent_tick'] - on['ros2_us_per_agent_tick']):.1f} % "
                  f"of the rest in the same run), sim "
                  f"{off['sim_cpu_pct']:.1f} -> {on['sim_cpu_pct']:.1f} % of a core; a viewer on every ROS 2 topic "
                  f"heard {on['ros2_samples_heard']} samples  [{off['load_before']} -> {on['load_after']}]")
    for (n, mode), r in ratios.items():
        print(f"ROS 2: N={n} {mode}: CPU per agent-tick with / without, median of {len(r)} interleaved pairs "
              f"{100 * (np.median(r) - 1):+.1f} % (pairs {', '.join(f'{100 * (x - 1):+.1f}' for x in r)} %; "
              f"spread {100 * (max(r) - min(r)):.1f} points)  [{load()}]")
    print("| N | mode | K | rate Hz mean (min) | age p50 ms | age p99 ms | loop p50 / p99 ms | CPU us / agent-tick (not law) | RSS (PSS) MB / robot "
          "| start-up s | msgs / agent-tick | centroid error (offline; same robots offline) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['mode']} | {r['k']} | {r['rate_hz_mean']:.1f} ({r['rate_hz_min']:.1f}) | "
              f"{r['age_p50_ms']:.1f} | {r['age_p99_ms']:.1f} | {r['loop_p50_ms']:.1f} / {r['loop_p99_ms']:.1f} | {r['cpu_us_per_agent_tick']:.0f} ({r['nonlaw_us_per_agent_tick']:.0f}) | "
              f"{r['rss_mb_per_robot']:.1f} ({r['pss_mb_per_robot']:.1f}) | {r['startup_s']:.1f} | {r['messages_per_agent_tick']:.2f} | "
              f"{r['centroid_error_last']:.3f} ({r['offline_error_last']:.3f}; {r['offline_robots_error_last']:.3f}) | "
              f"{r['load_after']} |")
    if args.repeat > 1:
        print("\nmedian over the repeats:\n| N | mode | runs | CPU us / agent-tick | rate Hz | final centroid error |")
        print("|---|---|---|---|---|---|")
        for n, mode in dict.fromkeys((r["n"], r["mode"]) for r in rows):
            same = [r for r in rows if (r["n"], r["mode"]) == (n, mode)]
            med = {key: float(np.median([r[key] for r in same]))
                   for key in ("cpu_us_per_agent_tick", "rate_hz_mean", "centroid_error_last")}
            print(f"| {n} | {mode} | {len(same)} | {med['cpu_us_per_agent_tick']:.0f} | {med['rate_hz_mean']:.1f} | "
                  f"{med['centroid_error_last']:.3f} |")
        print(f"\nCPU per agent-tick over {args.modes[0]}'s in the same repeat:\n| N | mode | repeat by repeat | median |")
        print("|---|---|---|---|")
        cpu = {(r["n"], r["mode"], r["repeat"]): r["cpu_us_per_agent_tick"] for r in rows if not r["ros2"]}
        for n, mode in dict.fromkeys((n, m) for n, m, _ in cpu if m != str(args.modes[0])):
            ratios = [cpu[(n, mode, r)] / cpu[(n, str(args.modes[0]), r)] for r in range(args.repeat)
                      if (n, mode, r) in cpu and (n, str(args.modes[0]), r) in cpu]
            if ratios:
                print(f"| {n} | {mode} | {', '.join(f'{x:.2f}' for x in ratios)} | {np.median(ratios):.2f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
