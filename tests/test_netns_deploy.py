"""A swarm deployed over four machines, as a lab runs one: four network namespaces on one bridge
(``netns_helpers.Lab``): ``base`` (router, simworld, the observer) and three robot computers
``m1``-``m3``, each started by its own ``zenswarm launch --deployment lab.toml --machine NAME
--credentials BUNDLE`` (mutual TLS, default-deny access control, one router per machine, meshed).

Every figure a test measures is printed (``pytest -s``); docs/deploy.md has the table. Deadlines
are set from the lease and the clients' retry (they bound a hang, they do not time a figure), so
the tests hold on a machine busy with other work.
"""

import json
import os
import signal
import statistics
import subprocess
import sys
import time

import pytest
from netns_helpers import OBSERVER, Lab, Lines, unavailable
from runtime_helpers import wait_until

pytestmark = [pytest.mark.netns, pytest.mark.processes,
              pytest.mark.skipif(unavailable() is not None, reason=unavailable() or "")]

PORT = 7447                      # inside fresh namespaces: no other process has it
LEASE_MS = 2000                  # the deployment's link lease: a silent link is dropped after 2 s
MACHINES = ("base", "m1", "m2", "m3")


@pytest.fixture(scope="module")
def lab():
    try:
        lab = Lab(len(MACHINES))
    except RuntimeError as exc:         # root, but no right to make namespaces (a container, say)
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        yield lab
    finally:
        lab.close()


@pytest.fixture
def clean(lab):
    yield lab
    lab.stop_all()
    lab.heal_all()


SCENARIO = """
[domain]
polygon = [[0, 0], [{side}, 0], [{side}, {side}], [0, {side}]]
[agents]
count = {n}
seed = 7
[density]
floor = 0.2
[[density.gaussian]]
name = "blob"
weight = 1.0
sigma = {sigma}
orbit = {{ center = [{mid}, {mid}], radius = {radius}, omega = 0.4, phase = 0.0 }}
[control]
law = "tvd-d1"
kappa = 2.0
dt = 0.05
[sim]
mode = "{mode}"
[network]
swarm = "{swarm}"
{max_age}
[launch]
sample_every_s = 0.1
restart_hub = {restart}
"""


def deployment(lab, per_machine: int, hosts: int = 1, solo: bool = False) -> str:
    """base holds the sim; m1-m3 hold the robots in thirds (``solo``: base holds them all, in the
    same hosts, as the one-machine reference). A star around base, as a lab's switch: with m2 and
    m3 also connected to m1, m1 kept its link to a partitioned m3 open for over 10 s (its send
    queue full, 66 KB; base dropped its own at the 3 s lease), so base still routed m3's
    liveliness through m1 and never saw m3's robots go (zenoh 1.x; docs/deploy.md)."""
    lines = [f"lease_ms = {LEASE_MS}"]
    for k, name in enumerate(MACHINES):
        ids = (f"0-{3 * per_machine - 1}" if k == 0 else "") if solo else \
            ("" if k == 0 else f"{(k - 1) * per_machine}-{k * per_machine - 1}")
        lines += ["[[machine]]", f'name = "{name}"', f'addresses = ["{lab.addresses[k]}"]', f"port = {PORT}"]
        if k == 0:
            lines.append('roles = ["hub", "sim", "operator"]')
        else:
            lines.append('connect = ["base"]')
        if ids:
            lines += [f'ids = "{ids}"', f"hosts = {3 * hosts if solo else hosts}"]
    return "\n".join(lines) + "\n"


class Swarm:
    """One deployment over the lab: credentials made, every machine's launcher started (robot
    machines first), an observer on base as base's router identity (it hears every key, as the
    launcher's own monitor does)."""

    def __init__(self, lab: Lab, tmp_path, name: str, n: int, mode="realtime", duration=None, solo=False,
                 restart_router=True, machines=MACHINES, prefixes=None, max_age_s=5.0, envs=None):
        self.lab, self.name = lab, name
        side = 1.0 if n <= 30 else 2.0
        self.path = tmp_path / f"{name}.toml"
        self.path.write_text(SCENARIO.format(n=n, side=side, mid=side / 2, sigma=0.15 * side, radius=0.2 * side,
                                             mode=mode, swarm=name, restart="true" if restart_router else "false",
                                             max_age="" if max_age_s is None else f"max_age_s = {max_age_s}"))
        self.dep = tmp_path / f"{name}-lab.toml"
        self.dep.write_text(deployment(lab, n // 3, solo=solo))
        self.creds = tmp_path / f"{name}-creds"
        done = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "credentials", "init", "--deployment", str(self.dep), "--dir",
                               str(self.creds)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        self.summary = tmp_path / f"{name}.json"
        self.duration = duration
        self.launchers = {}
        for m in reversed([m for m in machines if m != "base" and not solo]):
            self.launchers[m] = self.launch(m, prefix=(prefixes or {}).get(m, ()), env=(envs or {}).get(m))
        self.observer = Lines(lab.start(0, OBSERVER, "--endpoint", f"tls/127.0.0.1:{PORT}", "--swarm", name,
                                        "--scenario", str(self.path), "--lease-ms", str(LEASE_MS), "--credentials",
                                        str(self.bundle("base") / "router-base"),
                                        *[a for i in (5, 10, 25) for a in ("--cmd", str(i))]))
        self.launchers["base"] = self.launch("base", "--summary", str(self.summary))

    def bundle(self, machine):
        return self.creds / "bundles" / machine

    def launch(self, machine, *extra, prefix=(), env=None):
        k = MACHINES.index(machine)
        dur = ["--duration", str(self.duration)] if self.duration else []
        return self.lab.start(k, "-m", "zenswarm.cli.main", "launch", str(self.path), "--deployment", str(self.dep),
                              "--machine", machine, "--credentials", str(self.bundle(machine)), "--headless",
                              *dur, *extra, prefix=prefix, env=env)

    def samples(self, since=0.0):
        return self.observer.where("sample", since)

    def alive(self, since=0.0):
        return [(r["w"], (r["alive"], r["put"])) for r in list(self.observer.rows) if "alive" in r and r["w"] >= since]

    def stats(self, since=0.0):
        return self.observer.where("stats", since)

    def ticking(self, t=1.0):
        rows = self.samples()
        return bool(rows) and rows[-1][1]["t"] >= t

    def exits(self):
        return {m: p.returncode for m, p in self.launchers.items() if p.poll() is not None}

    def why(self):
        return {m: p.stderr.read()[-1500:] + p.stdout.read()[-1500:] for m, p in self.launchers.items()
                if p.poll() is not None}

    def finish(self, timeout):
        """Wait for every launcher to end by itself; their outputs."""
        outs = {}
        for m, p in self.launchers.items():
            out, err = p.communicate(timeout=timeout)
            outs[m] = (p.returncode, out, err)
        return outs


def _load():
    return f"load {os.getloadavg()[0]:.1f}"


def _router_pid(lab, k):
    """The pid of the router machine k's launcher started (its child ``zenswarm.runtime.hub``)."""
    out = subprocess.run(["ip", "netns", "pids", lab.names[k]], capture_output=True, text=True).stdout.split()
    for pid in out:
        try:
            cmd = open(f"/proc/{pid}/cmdline").read().split("\0")
        except OSError:
            continue
        if "zenswarm.runtime.hub" in cmd:
            return int(pid)
    return None


def _first(rows, predicate, since):
    return next((w for w, r in rows if w >= since and predicate(r)), None)


def _final_positions(path):
    s = json.loads(path.read_text())
    return s, s["final_positions"]


# --- (a) -------------------------------------------------------------------------------------------------

def test_robots_over_three_machines_converge_as_they_do_on_one(clean, tmp_path):
    n = 150
    runs = {}
    for name, solo in (("one", True), ("three", False)):
        swarm = Swarm(clean, tmp_path, name, n, mode="lockstep", duration=3.0, solo=solo)
        outs = swarm.finish(timeout=300)
        assert all(code == 0 for code, _, _ in outs.values()), {m: err[-1500:] for m, (_, _, err) in outs.items()}
        runs[name] = _final_positions(swarm.summary)
        clean.stop_all()
    (one, p1), (three, p3) = runs["one"], runs["three"]
    gap = max(abs(a - b) for u, v in zip(p1, p3) for a, b in zip(u, v))
    e1, e3 = one["centroid_error"], three["centroid_error"]
    machines = {a["machine"] for a in three["agents"]}
    print(f"\n{n} robots, lockstep 3 s: one machine {e1[0]:.4f} -> {e1[-1]:.4f} in {one['run_wall_s']:.1f} s wall, "
          f"three machines {e3[0]:.4f} -> {e3[-1]:.4f} in {three['run_wall_s']:.1f} s wall, start-up "
          f"{three['wall_s'] - three['run_wall_s']:.1f} s; largest position difference {gap:.2e} m; {_load()}")
    assert machines == {"m1", "m2", "m3"} and len(three["agents"]) == n
    assert {r["machine"] for r in three["processes"]} == {"m1", "m2", "m3"}
    assert three["completed"] and three["t_end_s"] == pytest.approx(3.0)
    assert e3[-1] < 0.5 * e3[0]                                  # it converged
    assert e3[-1] <= 1.2 * e1[-1] + 1e-3, (e1[-1], e3[-1])       # as on one machine
    assert gap < 0.02, gap


def _gone_and_back(swarm, ids, since):
    """For each robot: (wall when its token went, wall when it came back), from ``since``."""
    alive = swarm.alive(since)
    out = {}
    for i in ids:
        gone = _first(alive, lambda a, i=i: a == (f"agent/{i}", False), since)
        back = _first(alive, lambda a, i=i: a == (f"agent/{i}", True), gone) if gone else None
        out[i] = (gone, back)
    return out


def _all_alive_since(swarm, since, n):
    return [w for w, s in swarm.samples(since) if s["alive"] == n]


# --- (d) -------------------------------------------------------------------------------------------------

def test_a_killed_router_sends_its_machines_agents_to_the_next_router_in_their_list(clean, tmp_path):
    n = 30
    swarm = Swarm(clean, tmp_path, "fail", n, duration=600, restart_router=False)
    assert wait_until(lambda: swarm.ticking(3.0), 240), swarm.why()
    m1 = set(range(0, 10))
    router = _router_pid(clean, 1)
    t_kill = time.time()
    os.kill(router, signal.SIGKILL)
    # the link's TCP connections close at once (no lease to wait for); the clients retry their list
    # every 0.1-0.5 s: 60 s only bounds a hang
    assert wait_until(lambda: all(b for _, b in _gone_and_back(swarm, m1, t_kill).values()), 60), swarm.alive(t_kill)
    marks = _gone_and_back(swarm, m1, t_kill)
    t_back = max(b for _, b in marks.values())
    assert wait_until(lambda: swarm.stats(t_back) and {r["id"] for _, r in swarm.stats(t_back)} >= m1, 60)
    assert wait_until(lambda: len(_all_alive_since(swarm, t_back, n)) >= 20, 60), swarm.samples(t_back)[-5:]
    others = _gone_and_back(swarm, set(range(10, n)), t_kill)
    before = statistics.median(s["err"] for w, s in swarm.samples() if t_kill - 2 <= w < t_kill)
    after = statistics.median(s["err"] for w, s in swarm.samples(t_back + 1))
    print(f"\nrouter of m1 SIGKILLed (not restarted): its 10 robots gone at base after "
          f"{max(g for g, _ in marks.values()) - t_kill:.2f} s, alive again through base's router "
          f"{t_back - t_kill:.2f} s after the kill; centroid error {before:.4f} before, {after:.4f} after; "
          f"robots of m2, m3 that blinked: {sum(1 for g, _ in others.values() if g)}; {_load()}")
    assert swarm.exits() == {}, swarm.why()                       # every launcher kept running
    assert not any(g for g, _ in others.values()), others         # m2 and m3 never lost a robot
    assert after < 2 * before + 0.02, (before, after)             # and the swarm kept converging


# --- (e) -------------------------------------------------------------------------------------------------

def _longest_gap(rows, since, until):
    walls = [w for w, _ in rows if since <= w <= until]
    return max((b - a for a, b in zip(walls, walls[1:])), default=0.0)


def test_a_machine_partitioned_for_five_seconds_drops_out_and_comes_back(clean, tmp_path):
    n = 30
    swarm = Swarm(clean, tmp_path, "part", n, duration=600)
    assert wait_until(lambda: swarm.ticking(4.0), 240), swarm.why()
    m3 = set(range(20, 30))
    before = statistics.median(s["err"] for _, s in swarm.samples()[-10:])
    t_cut = time.time()
    clean.partition(3)
    # base counts a robot in the swarm while its token holds and the beats naming it are not
    # silent for the lease (core/presence.py): zenoh 1.10 keeps m3's tokens at base until m3's
    # router redials (zenoh issues 2602, 2718), its beats stop with the link; 60 s bounds a hang
    assert wait_until(lambda: any(s["alive"] == n - len(m3) for _, s in swarm.samples(t_cut)), 60), \
        swarm.samples(t_cut)[-5:]
    t_gone = next(w for w, s in swarm.samples(t_cut) if s["alive"] == n - len(m3))
    time.sleep(max(0.0, t_cut + 5.0 - time.time()))
    t_heal = time.time()
    during = [s for w, s in swarm.samples(t_gone) if w < t_heal]
    clean.heal(3)
    assert wait_until(lambda: any(s["alive"] == n for _, s in swarm.samples(t_heal)), 90), swarm.samples(t_heal)[-5:]
    t_back = next(w for w, s in swarm.samples(t_heal) if s["alive"] == n)
    assert wait_until(lambda: len(_all_alive_since(swarm, t_back + 2, n)) >= 10, 60), swarm.samples(t_back)[-5:]
    # all re-tile after healing: m3's robots held still while the others took their ground, so the
    # error climbs at healing and falls as the swarm re-tiles, at the pace the machine allows (on a
    # busy machine 10 samples 2 s after healing were too early): its last 10 samples, within 90 s
    recent = lambda: statistics.median(s["err"] for w, s in swarm.samples(t_back + 2)[-10:])  # noqa: E731
    retiled = wait_until(lambda: recent() < 2 * before + 0.02, 90)
    after, t_retiled = recent(), time.time()
    others = _gone_and_back(swarm, set(range(0, 20)), t_cut)
    tokens = _gone_and_back(swarm, m3, t_cut)
    token_gone = [g - t_cut for g, _ in tokens.values() if g]
    nan = float("nan")
    stall = _longest_gap(swarm.samples(), t_cut, t_back)
    print(f"\nm3 partitioned 5 s (lease {LEASE_MS / 1000:g} s): its robots out of base's swarm {t_gone - t_cut:.2f} s "
          f"after the cut (their tokens went {min(token_gone, default=nan):.2f} s after it), "
          f"centroid error of the other 20 {during[0]['err'] if during else nan:.4f} -> "
          f"{during[-1]['err'] if during else nan:.4f} meanwhile; back "
          f"{t_back - t_heal:.2f} s after healing; longest gap between base's samples {stall:.2f} s; "
          f"centroid error {before:.4f} before, {after:.4f} {t_retiled - t_back:.1f} s after; {_load()}")
    assert t_gone - t_cut <= LEASE_MS / 1000 + 1.0, t_gone - t_cut     # the rest re-tile within the lease + 1 s
    assert {s["alive"] for s in during} == {n - len(m3)}, during        # and stay 20 while m3 is away
    assert swarm.exits() == {}, swarm.why()                       # every machine kept running
    assert not any(g for g, _ in others.values()), others         # the rest never lost a robot
    assert retiled, (before, after)                               # and all re-tiled after healing


# --- (c) -------------------------------------------------------------------------------------------------

def _last(rows, robot):
    """The last liveliness change of a robot: True (alive), False (gone) or None (no change)."""
    changes = [put for _, (name, put) in rows if name == f"agent/{robot}"]
    return changes[-1] if changes else None


def test_a_host_revoked_mid_run_drops_out_and_cannot_rejoin(clean, tmp_path):
    n = 30
    swarm = Swarm(clean, tmp_path, "rev", n, duration=600)
    assert wait_until(lambda: swarm.ticking(3.0), 240), swarm.why()
    revoked, rest = set(range(10, 20)), set(range(0, 10)) | set(range(20, 30))
    rate = statistics.median(r["rate_hz"] for _, r in swarm.stats() if r["id"] in rest and r["ticks"] > 20)
    t_rev = time.time()
    done = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "credentials", "revoke", "agents-10-19", "--dir",
                           str(swarm.creds)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    # the routers of m2 and base (the two that enforce it) see their bundles' lists change within
    # 0.1 s and restart; the other clients redial within 0.5 s: 60 s bounds a hang
    assert wait_until(lambda: all(_last(swarm.alive(t_rev), i) is False for i in revoked), 60), swarm.alive(t_rev)
    t_gone = max(_first(swarm.alive(t_rev), lambda a, i=i: a == (f"agent/{i}", False), t_rev) for i in revoked)
    assert wait_until(lambda: all(_last(swarm.alive(t_rev), i) in (True, None) for i in rest), 60), swarm.alive(t_rev)
    t_rest = max([_first(swarm.alive(t_rev), lambda a, i=i: a == (f"agent/{i}", True), t_rev) or t_rev for i in rest])
    # a restart of its own router rebuilds the same access control: still refused
    os.kill(_router_pid(clean, 2), signal.SIGKILL)
    time.sleep(1.0)
    assert wait_until(lambda: _router_pid(clean, 2) is not None, 30), (swarm.why(), subprocess.run(
        ["ip", "netns", "pids", clean.names[2]], capture_output=True, text=True).stdout)
    t_restart = time.time()
    assert wait_until(lambda: len(_all_alive_since(swarm, t_restart, 20)) >= 40, 60), swarm.samples()[-5:]
    later = swarm.alive(t_gone)
    back = [i for i in revoked if _last(later, i)]
    heard = {r["id"] for _, r in swarm.stats(t_gone + 1)}
    rate_after = statistics.median(r["rate_hz"] for _, r in swarm.stats(t_rest + 3) if r["id"] in rest)
    tail = [s["alive"] for _, s in swarm.samples(time.time() - 2)]
    print(f"\nagents-10-19 revoked mid-run: its 10 robots gone at base {t_gone - t_rev:.2f} s after the revoke "
          f"(the routers of m2 and base rebuilt their access control and restarted), the other 20 alive again "
          f"{t_rest - t_rev:.2f} s after it; rate of the others {rate:.1f} Hz before, {rate_after:.1f} Hz after; "
          f"the revoked host still refused after another restart of its router; {_load()}")
    assert not back, back                                         # it cannot rejoin
    assert not heard & revoked, heard & revoked                   # nor be heard
    assert set(tail) == {20}, tail                                # the rest run on, 20 robots
    assert swarm.exits() == {}, swarm.why()                       # every launcher kept running
    assert rate_after > 0.5 * rate, (rate, rate_after)


# --- (b) -------------------------------------------------------------------------------------------------

ROGUE = """
import sys, time
from pathlib import Path
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
sw, endpoint, identity, marker = sys.argv[1], sys.argv[2], Path(sys.argv[3]), float(sys.argv[4])
robots = [int(i) for i in sys.argv[5].split(",")]
s = open_session(SessionOptions(swarm=sw, endpoint=endpoint, credentials=identity), wait_s=60)
time.sleep(1.0)
cmd = lambda i: wire.encode(wire.stamped(wire.Command(tick=1, id=i, vx_m_s=marker, vy_m_s=marker)))
for _ in range(100):
    for i in robots:
        s.put(keys.agent_cmd(sw, i), cmd(i))
    time.sleep(0.02)
print("done", flush=True)
s.close()
"""


def _marked(swarm, robot, marker):
    return [r for _, r in swarm.observer.where("cmd") if r["id"] == robot and r["vx_m_s"] == marker]


def test_another_machines_identity_cannot_command_a_robot_and_another_ca_is_refused(clean, tmp_path):
    n = 30
    swarm = Swarm(clean, tmp_path, "imp", n, duration=600)
    assert wait_until(lambda: swarm.ticking(2.0), 240), swarm.why()
    host_m2 = str(swarm.bundle("m2") / "agents-10-19")
    # m2's host identity, through m2's router and straight to base's: robot 10 is its own, 5 is m1's
    rogues = {where: clean.start(2, "-c", ROGUE, "imp", endpoint, host_m2, str(marker), "5,10")
              for where, endpoint, marker in (("own router", f"tls/127.0.0.1:{PORT}", 0.321),
                                               ("base's router", f"tls/{clean.addresses[0]}:{PORT}", 0.123))}
    # another CA's bundle (the same file, initialised elsewhere): its router on m3 and a client of it
    foreign = tmp_path / "foreign"
    done = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "credentials", "init", "--deployment",
                           str(swarm.dep), "--dir", str(foreign)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    router = clean.start(3, "-m", "zenswarm.runtime.hub", "--swarm", "imp", "--endpoint", "tls/127.0.0.1:7448",
                         "--connect", f"tls/{clean.addresses[0]}:{PORT}", "--credentials",
                         str(foreign / "bundles" / "m3" / "router-m3"))
    assert "hub listening" in router.stdout.readline()
    behind = clean.start(3, "-c", ROGUE, "imp", "tls/127.0.0.1:7448", str(foreign / "bundles" / "m3" / "agents-20-29"),
                         "0.777", "25")
    status = clean.start(0, "-m", "zenswarm.cli.main", "operator", "--swarm", "imp", "--endpoint",
                         f"tls/{clean.addresses[0]}:{PORT}", "--credentials",
                         str(foreign / "bundles" / "base" / "operator"), "status")
    for name, p in {**rogues, "behind a foreign router": behind}.items():
        out, err = p.communicate(timeout=120)
        assert "done" in out, (name, err[-1500:])
    out, err = status.communicate(timeout=120)
    time.sleep(1.0)
    own, via_base = _marked(swarm, 10, 0.321), _marked(swarm, 10, 0.123)
    print(f"\nm2's host identity sent robot 5 (on m1) and robot 10 (its own) 100 commands each, through its "
          f"router and through base's: robot 10 heard {len(own)} and {len(via_base)}, robot 5 heard "
          f"{len(_marked(swarm, 5, 0.321)) + len(_marked(swarm, 5, 0.123))}; robot 25 heard "
          f"{len(_marked(swarm, 25, 0.777))} of 100 from behind another CA's router; {_load()}")
    assert own and via_base                                      # the rogue was connected and heard
    assert not _marked(swarm, 5, 0.321) and not _marked(swarm, 5, 0.123)   # but never commanded robot 5
    assert not _marked(swarm, 25, 0.777)                         # another CA's router is not let in
    assert status.returncode == 2 and "is not issued by this identity's CA" in err, err
    assert swarm.exits() == {}, swarm.why()


# --- (f) -------------------------------------------------------------------------------------------------

SKEWED = """
import time
_wall = time.time
time.time = lambda: _wall() + 2.0      # this machine's wall clock runs 2 s ahead; its monotonic clock is right
"""


def test_a_machine_whose_clock_runs_two_seconds_ahead_is_measured_and_flagged(clean, tmp_path):
    from zenswarm.core.clock_offset import ClockOffsets

    n = 30
    # m3's launcher and every Python process it starts read a wall clock 2 s ahead (a sitecustomize
    # on their PYTHONPATH; zenoh's own clock stays right). Not libfaketime: with the monotonic clock
    # faked, Event.wait(0.2) never returned in a thread (m3's health beats never came); unfaked,
    # time.sleep failed with EINVAL. The default max_age_s (1 s): ages are taken against each
    # source's clock (core/clock_offset.py)
    site = tmp_path / "skewed"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SKEWED)
    swarm = Swarm(clean, tmp_path, "skew", n, duration=600, envs={"m3": {"PYTHONPATH": str(site)}}, max_age_s=None)
    assert wait_until(lambda: swarm.ticking(4.0), 240), swarm.why()
    t0 = time.time()
    assert wait_until(lambda: {r["id"] for _, r in swarm.stats(t0)} == set(range(n)), 60), \
        (sorted({r["id"] for _, r in swarm.stats(t0)}), swarm.samples()[-3:], swarm.why())
    time.sleep(4.0)
    status = clean.start(0, "-m", "zenswarm.cli.main", "operator", "--swarm", "skew", "--endpoint",
                         f"tls/{clean.addresses[0]}:{PORT}", "--credentials", str(swarm.bundle("base") / "operator"),
                         "status", "--json", "--listen", "3")
    out, err = status.communicate(timeout=120)
    assert status.returncode == 0, err[-1500:]
    rows = json.loads(out)["processes"]
    shown = {r["machine"]: (r["clock_offset_ms"], r["clock_flagged"]) for r in rows if r["clock_offset_ms"] is not None}
    t1 = time.time()
    machine = {i: MACHINES[1 + i // 10] for i in range(n)}
    clocks = ClockOffsets()
    for w, r in swarm.stats(t0):
        clocks.add(machine[r["id"]], r["stamp"], w)
    offsets = clocks.offsets()
    alive = [s["alive"] for _, s in swarm.samples(t0)]
    rates = {m: statistics.median(r["rate_hz"] for _, r in swarm.stats(t0) if machine[r["id"]] == m) for m in offsets}
    stale = {m: max(r["dropped_stale"] for _, r in swarm.stats(t0) if machine[r["id"]] == m) for m in offsets}
    err_start, err_end = (statistics.median(s["err"] for w, s in swarm.samples(a) if w < b) for a, b in
                          ((t0, t0 + 2), (t1 - 2, t1)))
    print(f"\nm3 2 s ahead, max_age_s 1 s: clock offsets measured at base "
          f"{({m: round(o, 3) for m, o in offsets.items()})}, flagged {clocks.flagged()}; operator status shows "
          f"{shown}; robots alive in the frame {min(alive)}-{max(alive)}; rates "
          f"{({m: round(r, 1) for m, r in rates.items()})} Hz; stale batches dropped {stale}; centroid error "
          f"{err_start:.4f} -> {err_end:.4f}; {_load()}")
    assert clocks.flagged() == ["m3"], offsets
    assert offsets["m3"] == pytest.approx(2.0, abs=0.2) and all(abs(offsets[m]) < 0.2 for m in ("m1", "m2"))
    assert shown["m3"][1] and shown["m3"][0] == pytest.approx(2000, abs=200), shown      # shown and flagged
    assert not any(flag for m, (_, flag) in shown.items() if m != "m3"), shown
    assert min(alive) == n                                       # its robots stay in the swarm (liveliness)
    assert stale["m3"] == 0 and stale["m1"] == 0, stale           # nobody's messages are taken as old
    assert swarm.exits() == {}, swarm.why()
