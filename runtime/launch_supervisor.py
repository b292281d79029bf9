"""``zenswarm launch``, while it runs: supervising the children (``runtime/launch_children.py``
starts them), stopping them in order, and the run's summary.

The run ends when simworld reaches the duration, on Ctrl-C/SIGTERM, or if simworld dies; then
agents, simworld and hub stop in that order (SIGTERM, then SIGKILL after a grace period). A dead
agent is reported (and restarted if ``launch.restart_agents``); a dead hub is restarted (clients
reconnect). While the run goes, the summary so far is handed to ``checkpoint`` every
``LaunchSettings.checkpoint_every_s`` (the CLI writes it atomically to ``--summary``), so even a
SIGKILLed launcher leaves a summary up to its last checkpoint. A hosted agent whose law raised is
reported when its token goes while its host lives (the host restarts it if
``launch.restart_agents``); a dead host is reported with its agents and restarted under the same
policy.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time

import numpy as np

from zenswarm.core import keys
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import open_session, port_in_use
from zenswarm.runtime.launch_children import LEADER_FOLLOWER, Child, LaunchChildren, host_chunks
from zenswarm.runtime.monitor import Monitor

GRACE_S = 5.0
#: after the hub restarts, agents' tokens come back as their sessions reconnect: not a stop
HUB_GRACE_S = 10.0


def stopped_inside(seen: dict[int, int | None], alive: set[int], carriers: dict[int, int]) -> list[int]:
    """The robots whose agent stopped while its process runs on: its token was alive at the last
    look (``seen``: robot -> the pid its last stats gave, None before any) and is gone now, and the
    process carrying it (``carriers``: robot -> pid of its live process) is the one that held it.

    A SIGKILLed agent's token can go a moment after the supervisor saw its process exit and
    restarted it (the router has yet to notice the closed link; more so under load): that token
    was the old process's, whose exit is already reported, so it is not a stop of the new one.

    >>> stopped_inside({2: 41, 3: 50}, {3}, {2: 41, 3: 50})        # agent 2's law raised in process 41
    [2]
    >>> stopped_inside({2: 41, 3: 50}, {3}, {2: 77, 3: 50})        # 41 was killed, 77 restarted it
    []
    >>> stopped_inside({2: None}, set(), {2: 41}), stopped_inside({2: 41}, set(), {})   # no stats yet; no live process
    ([2], [])
    """
    return [i for i, pid in seen.items() if i not in alive and i in carriers and pid in (carriers[i], None)]


class Launcher(LaunchChildren):
    """``zenswarm launch`` of one machine: start the children, supervise them, stop them, summarise."""

    def run(self) -> dict:
        self.t_wall = t_wall = time.monotonic()
        self._compile_kernels()   # a cold cache: in a child, while credentials, the hub and the agents start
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
            self._load_monitor_kernels()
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
        t, _, stats, alive = monitor.snapshot()
        seen = getattr(self, "_seen_alive", {})
        self._seen_alive = {i: stats[i].pid if i in stats else None for i in alive}   # robot -> its process
        hub_down = self.hub is not None and (not self.hub.alive() or time.monotonic() - self._hub_restarted < HUB_GRACE_S)
        if hub_down or not alive:     # every token goes with the router: no agent stopped on its own
            return
        carriers = {}
        for name, c in self.children.items():
            if name.startswith(("host-", "agent-")) and c.alive():
                lo, _, hi = name.partition("-")[2].partition("-")
                carriers.update({i: c for i in range(int(lo), int(hi or lo) + 1)})
        for i in stopped_inside(seen, alive, {i: c.pid for i, c in carriers.items()}):
            c = carriers[i]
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
