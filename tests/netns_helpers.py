"""Two test hosts as network namespaces joined by one veth link, and faults on that link.

Addresses exist only inside the namespaces this module creates (10.213.0.1 on host 0's end of the
veth, 10.213.0.2 on host 1's; each namespace has its own loopback), and ``close`` removes the
namespaces, which removes the veth pair with them. Faults are nftables rules on each host's input
from the link, so a dropped packet has left its sender as it would on a real wire (this kernel has
no netem): ``loss(20)`` drops 20 % at random in each direction, ``partition()`` drops everything,
``heal()`` removes the rules. ``cut_udp()`` drops one host's loopback UDP (its MAVLink links).
The link's route has ``rto_min 5ms``, as a LAN tuned for latency would: with Linux's default
200 ms a segment lost on the link is resent 4 control ticks later (docs/reliability.md measures both).
"""

from __future__ import annotations

import json
import os
import queue
import secrets
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

ADDRESSES = ("10.213.0.1", "10.213.0.2")
TABLE = "zsfault"


def unavailable() -> str | None:
    """Why network-namespace tests cannot run here, or None."""
    if os.geteuid() != 0:
        return "network-namespace tests need root (CI runs them as root)"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"network-namespace tests need '{tool}' (.ci/run installs iproute2 and nftables)"
    return None


def _run(*args: str) -> None:
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: {done.stderr.strip()}")


class Hosts:
    """Two namespaces ``zsf<tag>0``/``zsf<tag>1`` and the processes started in them."""

    def __init__(self, rto_min_ms: int | None = 5):
        tag = secrets.token_hex(3)
        self.names = (f"zsf{tag}0", f"zsf{tag}1")
        self.links = (f"zsf{tag}a", f"zsf{tag}b")
        self.procs: list[subprocess.Popen] = []
        self._made: list[str] = []
        try:
            for ns in self.names:
                _run("ip", "netns", "add", ns)
                self._made.append(ns)
                _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "link", "add", self.links[0], "netns", self.names[0], "type", "veth",
                 "peer", "name", self.links[1], "netns", self.names[1])
            for ns, dev, addr in zip(self.names, self.links, ADDRESSES):
                _run("ip", "-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
                _run("ip", "-n", ns, "link", "set", dev, "up")
                if rto_min_ms is not None:   # Linux waits >= 200 ms to resend a lost segment: 4 ticks at 20 Hz
                    _run("ip", "-n", ns, "route", "replace", "10.213.0.0/24", "dev", dev, "rto_min", f"{rto_min_ms}ms")
                self.nft(ns, f"add table inet {TABLE}")
                self.nft(ns, f"add chain inet {TABLE} input {{ type filter hook input priority 0 ; }}")
        except BaseException:
            self.close()
            raise

    # faults -----------------------------------------------------------------------------------------------
    def nft(self, ns: str, rule: str) -> None:
        _run("ip", "netns", "exec", ns, "nft", rule)

    def _on_link(self, match: str) -> None:
        for ns, dev in zip(self.names, self.links):
            self.nft(ns, f"flush chain inet {TABLE} input")
            if match:
                self.nft(ns, f'add rule inet {TABLE} input iifname "{dev}" {match}')

    def loss(self, percent: int) -> None:
        self._on_link(f"numgen random mod 100 < {int(percent)} drop")

    def partition(self) -> None:
        self._on_link("drop")

    def heal(self) -> None:
        self._on_link("")

    def cut_udp(self, host: int) -> None:
        self.nft(self.names[host], f'add rule inet {TABLE} input iifname "lo" meta l4proto udp drop')

    def heal_udp(self, host: int) -> None:
        self.nft(self.names[host], f"flush chain inet {TABLE} input")

    # processes ------------------------------------------------------------------------------------------------
    def start(self, host: int, *args: str) -> subprocess.Popen:
        """``python ARGS`` (the venv's python) inside host ``host``; stopped by ``close``."""
        proc = subprocess.Popen(["ip", "netns", "exec", self.names[host], sys.executable, *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True)
        self.procs.append(proc)
        return proc

    def zenswarm(self, host: int, *args: str) -> subprocess.Popen:
        return self.start(host, "-m", "zenswarm.cli.main", *args)

    def stop(self, proc: subprocess.Popen, sig=signal.SIGTERM, timeout: float = 10.0) -> None:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            except ProcessLookupError:
                pass

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)
        self.procs = []

    def close(self) -> None:
        self.stop_all()
        for ns in self._made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made = []


def router_args(host: int, port: int, lease_ms: int, connect_to: int | None = None) -> list[str]:
    """The hub of one host: listening on its loopback (for its clients) and its link address; a
    short lease and connect retry so a lost link is noticed and re-made within about a second."""
    args = ["-m", "zenswarm.runtime.hub", "--endpoint", f"tcp/127.0.0.1:{port}",
            "--listen", f"tcp/127.0.0.1:{port}", "--listen", f"tcp/{ADDRESSES[host]}:{port}",
            "--insecure",  # plain tcp: the hub certificate names only 127.0.0.1 (docs/reliability.md)
            "--zenoh-cfg", f"transport/link/tx/lease:{lease_ms}",
            "--zenoh-cfg", "connect/retry:{period_init_ms: 200, period_max_ms: 500, period_increase_factor: 2}"]
    if connect_to is not None:
        args += ["--connect", f"tcp/{ADDRESSES[connect_to]}:{port}"]
    return args


class Lines:
    """Reads a process's JSON stdout lines in a thread; ``rows`` holds them as they come."""

    def __init__(self, proc: subprocess.Popen):
        self.rows: list[dict] = []
        self._q: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc) -> None:
        for line in proc.stdout:
            try:
                self.rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue

    def where(self, key: str, since: float = 0.0) -> list:
        return [(r["w"], r[key]) for r in list(self.rows) if key in r and r["w"] >= since]


OBSERVER = str(Path(__file__).with_name("netns_observer.py"))




LAB_NET = "10.231.0"


class Lab:
    """``machines`` network namespaces on one bridge, as a lab's computers on one switch: machine k
    has ``10.231.0.<k+1>`` on its link (each namespace its own loopback), the bridge lives in a
    namespace of its own. ``partition(k)`` drops everything machine k sends or receives on its
    link (nftables in its namespace), ``heal(k)`` lifts it. ``close`` removes every namespace, and
    with them the links."""

    def __init__(self, machines: int = 4, rto_min_ms: int | None = 5):
        tag = secrets.token_hex(3)
        self.switch = f"zsl{tag}s"
        self.names = tuple(f"zsl{tag}{k}" for k in range(machines))
        self.links = tuple(f"zsl{tag}{k}a" for k in range(machines))
        self.addresses = tuple(f"{LAB_NET}.{k + 1}" for k in range(machines))
        self.procs: list[subprocess.Popen] = []
        self._made: list[str] = []
        try:
            for ns in (self.switch, *self.names):
                _run("ip", "netns", "add", ns)
                self._made.append(ns)
                _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", self.switch, "link", "add", "br0", "type", "bridge")
            _run("ip", "-n", self.switch, "link", "set", "br0", "up")
            for k, (ns, dev, addr) in enumerate(zip(self.names, self.links, self.addresses)):
                port = f"zsl{tag}{k}b"
                _run("ip", "link", "add", dev, "netns", ns, "type", "veth", "peer", "name", port, "netns", self.switch)
                _run("ip", "-n", self.switch, "link", "set", port, "master", "br0")
                _run("ip", "-n", self.switch, "link", "set", port, "up")
                _run("ip", "-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
                _run("ip", "-n", ns, "link", "set", dev, "up")
                if rto_min_ms is not None:   # as Hosts: a LAN tuned for latency resends a lost segment in 5 ms
                    _run("ip", "-n", ns, "route", "replace", f"{LAB_NET}.0/24", "dev", dev, "rto_min", f"{rto_min_ms}ms")
                self.nft(ns, f"add table inet {TABLE}")
                for hook in ("input", "output"):
                    self.nft(ns, f"add chain inet {TABLE} {hook} {{ type filter hook {hook} priority 0 ; }}")
        except BaseException:
            self.close()
            raise

    def nft(self, ns: str, rule: str) -> None:
        _run("ip", "netns", "exec", ns, "nft", rule)

    def partition(self, k: int) -> None:
        self.nft(self.names[k], f'add rule inet {TABLE} input iifname "{self.links[k]}" drop')
        self.nft(self.names[k], f'add rule inet {TABLE} output oifname "{self.links[k]}" drop')

    def heal(self, k: int) -> None:
        for hook in ("input", "output"):
            self.nft(self.names[k], f"flush chain inet {TABLE} {hook}")

    def heal_all(self) -> None:
        for k in range(len(self.names)):
            self.heal(k)

    def start(self, k: int, *args: str, env: dict | None = None, prefix: tuple[str, ...] = ()) -> subprocess.Popen:
        """``[PREFIX] python ARGS`` inside machine k (``prefix``: faketime, say); stopped by ``close``."""
        proc = subprocess.Popen(["ip", "netns", "exec", self.names[k], *prefix, sys.executable, *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}, start_new_session=True)
        self.procs.append(proc)
        return proc

    stop = Hosts.stop
    stop_all = Hosts.stop_all

    def close(self) -> None:
        self.stop_all()
        for ns in self._made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made = []
