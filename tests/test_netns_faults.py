"""Faults between hosts: two network namespaces, a Zenoh router on each, the link between them
lossy, partitioned or cut; robots split between the hosts, one agent process per robot.

Host 0 runs its router, simworld (the density holder), agents 0-2 and the observer; host 1 runs
its router (connected to host 0's over the veth link) and agents 3-5. Every figure a test measures
is printed (``pytest -s``); docs/reliability.md has the table. Timings are asserted only loosely
(against a hang, not against a figure): a loaded machine stretches them.
"""

import json
import os
import statistics
import time

import pytest
from netns_helpers import OBSERVER, Hosts, Lines, router_args, unavailable
from runtime_helpers import wait_until

pytestmark = [pytest.mark.netns, pytest.mark.processes,
              pytest.mark.skipif(unavailable() is not None, reason=unavailable() or "")]

PORT = 7447
ENDPOINT = f"tcp/127.0.0.1:{PORT}"       # each host's own loopback: its clients reach its router
ON_HOST = {0: 0, 1: 0, 2: 0, 3: 1, 4: 1, 5: 1}
FAR = {3, 4, 5}                          # seen from host 0
LEASE_MS = 2000                          # router-to-router lease: a silent link is dropped after 2 s
LOSS_LEASE_MS = 10000                    # zenoh's default lease, for the loss test: under 20 % loss on a
                                         # loaded machine a 2 s lease dropped a healthy link (1 run in ~12)


@pytest.fixture(scope="module")
def hosts():
    try:
        h = Hosts()
    except RuntimeError as exc:         # root, but no right to make namespaces (a container, say)
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        yield h
    finally:
        h.close()


@pytest.fixture
def clean(hosts):
    yield hosts
    hosts.stop_all()
    hosts.heal()


SCENARIO = """
[domain]
polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]
[agents]
positions = [[0.1, 0.1], [0.2, 0.15], [0.15, 0.3], [0.35, 0.2], [0.3, 0.35], [0.12, 0.5]]
[density]
floor = 0.2
[[density.gaussian]]
name = "blob"
weight = 1.0
sigma = 0.15
orbit = {{ center = [0.5, 0.5], radius = 0.2, omega = 0.4, phase = 0.0 }}
[control]
law = "tvd-d1"
kappa = 2.0
dt = 0.05
[sim]
mode = "realtime"
[network]
swarm = "{swarm}"
endpoint = "tcp/127.0.0.1:7447"
exchange = "all"
max_age_s = 5.0
[launch]
sample_every_s = 0.1
"""


def _scenario(tmp_path, swarm):
    path = tmp_path / f"{swarm}.toml"
    path.write_text(SCENARIO.format(swarm=swarm))
    return path


class Swarm:
    def __init__(self, hosts: Hosts, path, swarm: str, duration: float | None = None, lease_ms: int = LEASE_MS):
        self.hosts, self.path, self.swarm, self.lease_ms = hosts, path, swarm, lease_ms
        self.routers = [self._router(0), self._router(1, connect_to=0)]
        self.observer = Lines(hosts.start(0, OBSERVER, "--endpoint", ENDPOINT, "--swarm", swarm,
                                          "--scenario", str(path)))
        self.agents = {i: self._agent(i) for i in ON_HOST}
        dur = ["--duration", str(duration)] if duration else []
        self.sim = hosts.zenswarm(0, "sim", str(path), "--realtime", "--client", *dur, *self._opts())
        assert wait_until(lambda: self.samples(), 180), self._why()

    def _opts(self):
        return ["--swarm", self.swarm, "--endpoint", ENDPOINT, "--insecure"]

    def _router(self, host, connect_to=None):
        proc = self.hosts.start(host, *router_args(host, PORT, self.lease_ms, connect_to))
        line = proc.stdout.readline()
        assert "hub listening" in line, proc.stderr.read() if proc.poll() is not None else line
        return proc

    def _agent(self, i):
        return self.hosts.zenswarm(ON_HOST[i], "agent", "--id", str(i), "--scenario", str(self.path), "--realtime",
                                   *self._opts())

    def restart_router(self, host):
        self.hosts.stop(self.routers[host], timeout=10)
        self.routers[host] = self._router(host, connect_to=0 if host == 1 else None)

    def samples(self, since=0.0):
        return self.observer.where("sample", since)

    def alive(self, since=0.0):
        """(wall, "kind/name", True when the token came / False when it went) for each change."""
        return [(r["w"], (r["alive"], r["put"])) for r in list(self.observer.rows) if "alive" in r and r["w"] >= since]

    def exits(self):
        procs = {"sim": self.sim, **{f"agent-{i}": p for i, p in self.agents.items()},
                 **{f"router-{h}": p for h, p in enumerate(self.routers)}}
        return {name: p.returncode for name, p in procs.items() if p.poll() is not None}

    def _why(self):
        return {name: p.stderr.read()[-1500:] for name, p in
                {"sim": self.sim, **{f"agent-{i}": p for i, p in self.agents.items()}}.items() if p.poll() is not None}


def _settled(samples, start, window=1.0):
    """Median centroid error over ``window`` seconds of sim time from the sample at wall ``start``."""
    rows = [s for w, s in samples if w >= start]
    t0 = rows[0]["t"]
    return statistics.median(s["err"] for s in rows if s["t"] <= t0 + window)


def _load():
    return f"load {os.getloadavg()[0]:.1f}"


def test_twenty_percent_loss_on_the_link_keeps_the_swarm_converging(clean, tmp_path):
    finals, tails = {}, {}
    for loss in (0, 20):
        clean.loss(loss)
        swarm = Swarm(clean, _scenario(tmp_path, f"loss{loss}"), f"loss{loss}", duration=10.0, lease_ms=LOSS_LEASE_MS)
        assert wait_until(lambda: swarm.sim.poll() is not None, 120)
        exits = swarm.exits()
        rows = [s for _, s in swarm.samples()]
        finals[loss] = statistics.median(s["err"] for s in rows if s["t"] >= rows[-1]["t"] - 3.0)
        tails[loss] = [(round(s["t"], 1), round(s["err"], 3), s["alive"]) for s in rows if s["t"] >= rows[-1]["t"] - 3.0]
        print(f"\nloss {loss} %: centroid error {rows[0]['err']:.4f} -> {finals[loss]:.4f} "
              f"(median of the last 3 s of 10 s, 6 robots on 2 hosts); {_load()}")
        assert exits == {"sim": 0}, exits                        # simworld finished; nothing else exited
        assert min(s["alive"] for s in rows[len(rows) // 4:]) == 6   # no one dropped out under loss
        clean.stop_all()
    assert finals[20] <= 2 * finals[0], (finals, tails)


def _first(rows, predicate, since):
    return next((w for w, r in rows if w >= since and predicate(r)), None)


def _reconverged(samples, since, level, hold_s=1.0):
    """Wall time of the first sample after ``since`` with all 6 alive from which the error stays
    within ``level`` for ``hold_s`` of sim time."""
    rows = [(w, s) for w, s in samples if w >= since]
    for k, (w, s) in enumerate(rows):
        later = [r for _, r in rows[k:] if r["t"] <= s["t"] + hold_s]
        if later[-1]["t"] >= s["t"] + hold_s - 0.15 and all(r["alive"] == 6 and r["err"] <= level for r in later):
            return w
    return None


def test_a_partition_splits_the_swarm_and_an_edit_made_meanwhile_reaches_everyone_once(clean, tmp_path):
    swarm = Swarm(clean, _scenario(tmp_path, "part"), "part")
    assert wait_until(lambda: swarm.samples()[-1][1]["t"] >= 4.0, 60)
    before = statistics.median(s["err"] for _, s in swarm.samples()[-10:])
    t_cut = time.time()
    clean.partition()
    time.sleep(1.0)
    op = clean.zenswarm(0, "operator", "--swarm", "part", "--endpoint", ENDPOINT, "--insecure",
                        "density", "add", "extra", "--mean", "0.8,0.2", "--sigma", "0.12", "--weight", "0.3")
    out, err = op.communicate(timeout=60)
    assert op.returncode == 0 and "density v1" in out, err
    time.sleep(max(0.0, t_cut + 5.0 - time.time()))
    t_heal = time.time()
    clean.heal()
    level = 2 * before
    assert wait_until(lambda: _reconverged(swarm.samples(), t_heal, level) is not None, 60), swarm.samples()[-20:]
    assert wait_until(lambda: {r["id"] for _, r in swarm.observer.where("stats", t_heal)
                               if r["density_version"] == 1} == set(ON_HOST), 30)
    exits = swarm.exits()
    alive = swarm.alive(t_cut)
    gone = [_first(alive, lambda a, i=i: a == (f"agent/{i}", False), t_cut) for i in FAR]
    back = [_first(alive, lambda a, i=i: a == (f"agent/{i}", True), t_heal) for i in FAR]
    rows = swarm.samples()
    during = [s for w, s in rows if t_cut + 3.0 <= w <= t_heal]
    t_back = _reconverged(rows, t_heal, level)
    stats = swarm.observer.where("stats", t_heal)
    far_v1 = [_first(stats, lambda r, i=i: r["id"] == i and r["density_version"] == 1, t_heal) for i in FAR]
    updates = {r["id"]: r["density_updates"] for _, r in stats}
    near_v1 = {r["id"] for w, r in swarm.observer.where("stats", t_cut) if w < t_heal and r["density_version"] == 1}
    assert None not in gone and None not in back, alive
    print(f"\npartition 5 s: far agents gone after {max(gone) - t_cut:.2f} s, back {max(back) - t_heal:.2f} s "
          f"after healing; swarm within 2x of its pre-partition error ({before:.4f}) {t_back - t_heal:.2f} s "
          f"after healing; edit v1 at the far agents {max(far_v1) - t_heal:.2f} s after healing; {_load()}")
    assert exits == {}, exits                                      # both sides kept running
    assert during and all(s["alive"] == 3 for s in during)          # the near side ran on its own
    assert near_v1 == set(ON_HOST) - FAR, near_v1                    # the edit was live on the near side at once
    assert updates == {i: 1 for i in ON_HOST}, updates               # one version, taken once


def test_a_restarted_router_gets_its_clients_back(clean, tmp_path):
    swarm = Swarm(clean, _scenario(tmp_path, "router"), "router")
    assert wait_until(lambda: swarm.samples()[-1][1]["t"] >= 2.0, 60)
    t_kill = time.time()
    clean.stop(swarm.routers[1], sig=9)
    t_restart = time.time()
    swarm.routers[1] = swarm._router(1, connect_to=0)   # returns once it says it listens
    t_up = time.time()
    assert wait_until(lambda: {r["id"] for _, r in swarm.observer.where("stats", t_up)} >= FAR, 60)
    stats = swarm.observer.where("stats", t_restart)
    alive = swarm.alive(t_kill)
    gone = [_first(alive, lambda a, i=i: a == (f"agent/{i}", False), t_kill) for i in FAR]
    back = [_first(alive, lambda a, i=i: a == (f"agent/{i}", True), t_restart) for i in FAR]
    first_stats = [_first(stats, lambda r, i=i: r["id"] == i, t_restart) for i in FAR]
    assert None not in gone and None not in back, alive
    print(f"\nrouter of host 1 SIGKILLed and restarted (its process up and listening {t_up - t_restart:.2f} s after "
          f"the restart): its agents alive again at host 0 {max(back) - t_restart:.2f} s and their stats flowing "
          f"{max(first_stats) - t_restart:.2f} s after the restart; {_load()}")
    assert swarm.exits() == {}, swarm.exits()                        # the clients waited, none gave up


UAV_SCENARIO = """
[domain]
polygon = [[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]]
[agents]
positions = [[0.0, 0.0]]
[network]
swarm = "uav"
"""


def test_a_cut_mavlink_link_fails_the_vehicle_safe_and_the_bridge_recovers(clean, tmp_path):
    path = tmp_path / "uav.toml"
    path.write_text(UAV_SCENARIO)
    fleet = clean.start(0, "-m", "zenswarm.simworld.uav_fleet", "--scenario", str(path))
    assert fleet.stdout.readline().startswith("{")
    bridge = clean.zenswarm(0, "bridge", str(path), "--hub", "--swarm", "uav", "--endpoint", ENDPOINT, "--insecure")
    assert bridge.stdout.readline().startswith("{"), bridge.stderr.read() if bridge.poll() is not None else ""
    watch = Lines(clean.start(0, OBSERVER, "--endpoint", ENDPOINT, "--swarm", "uav", "--setpoint", "0,0.5,0"))

    def moving(since):
        return [(w, u) for w, u in watch.where("uav", since) if u["ready"] and u["vx_m_s"] > 0.4]

    assert wait_until(lambda: moving(0.0), 90), watch.rows[-5:]
    t_cut = time.time()
    clean.cut_udp(0)                       # MAVLink is UDP on host 0's loopback; Zenoh (TCP) is untouched
    time.sleep(3.0)
    t_heal = time.time()
    clean.heal_udp(0)
    assert wait_until(lambda: moving(t_heal), 30), watch.rows[-5:]
    clean.stop(fleet)
    clean.stop(bridge)
    vehicles = json.loads(fleet.stdout.read().strip().splitlines()[-1])["vehicles"]
    links = json.loads(bridge.stdout.read().strip().splitlines()[-1])["vehicles"]
    before = [u for w, u in watch.where("uav") if w < t_cut][-1]
    after = next(u for w, u in watch.where("uav", t_heal))
    alive = [(r["w"], r["put"]) for r in watch.rows if r.get("alive") == "uav/0"]
    lost = _first(alive, lambda put: not put, t_cut)
    back = _first(alive, lambda put: put, t_heal)
    resumed = moving(t_heal)[0][0]
    print(f"\nMAVLink cut 3 s: the vehicle drifted {after['x_m'] - before['x_m']:.2f} m at 0.5 m/s (failsafe hold "
          f"after 1 s without setpoints); the bridge reported the loss {lost - t_cut:.2f} s after the cut, the link "
          f"{back - t_heal:.2f} s and flight at the setpoint {resumed - t_heal:.2f} s after it healed; {_load()}")
    assert vehicles[0]["failsafes"] == 1 and links[0]["link_losses"] == 1
    assert lost is not None and back is not None
    assert after["x_m"] - before["x_m"] < 1.0          # it held, rather than flying its last setpoint 3 s on
