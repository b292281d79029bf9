"""The same robots on one machine and over several, in one run: a deployment over network namespaces.

``--machines M`` namespaces on one bridge (``tests/netns_helpers.Lab``, needs root): ``base`` runs
its router and simworld; the robots go to the other M - 1 machines in contiguous thirds (numbered
along a Hilbert curve, so a machine's robots are neighbours in space), one host per machine, each
machine started by its own ``zenswarm launch --deployment --machine`` (mutual TLS, default-deny
access control). The one-machine reference runs the same hosts, all on ``base``. Per case: the
achieved rate (ticks per wall second over the run), message age p99 (the hosts' batch ages:
within one machine for the reference, across machines for the deployment, where every batch a
host hears comes from another machine), each router's CPU (% of a core over the run), start-up
(first launcher started -> the sim's clock), and the final centroid error.

Where the CPU goes: ``cpu_pct`` sums every process of the deployment by role (router, host, sim,
launcher: the monitor and supervision of each machine) over the run (while the sim lives), in % of
one core; ``cpu_pct_total`` is their sum, against the machine's ``cores``.

``--rate 20,10,5`` tries each rate, highest first, and stops at the first at which the deployment
holds (``holds``: both cases reach 90 % of it); the last line names the highest rate that held.

    sudo python benchmarks/multihost_scale.py --machines 4 --n 1000 --rate 20,10,5 --duration 10 --json

The load average is printed beside every row: on a shared machine the figures are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tests")]

from netns_helpers import Lab, unavailable  # noqa: E402
from runtime_scale import TEMPLATE, TICKS, positions  # noqa: E402

PORT = 7447


def scenario_text(n: int, rate: float, duration: float, hosts: int) -> str:
    side = (n / 12) ** 0.5
    pos = positions(n, side)
    return TEMPLATE.format(L=side, positions=json.dumps([[round(float(x), 4), round(float(y), 4)] for x, y in pos]),
                           sigma=0.25 * side, c=side / 2, r=0.2 * side, dt=1.0 / rate, duration=duration,
                           watchdog=5.0, k=-(-n // hosts), region=1e9, sample=0.5)


def deployment_text(lab: Lab, n: int, machines: int, solo: bool) -> str:
    robots = machines - 1
    size = -(-n // robots)
    out = []
    for k in range(machines):
        out += ["[[machine]]", f'name = "{"base" if k == 0 else f"m{k}"}"', f'addresses = ["{lab.addresses[k]}"]',
                f"port = {PORT}"]
        if k == 0:
            out.append('roles = ["hub", "sim", "operator"]')
            if solo:
                out += [f'ids = "0-{n - 1}"', f"hosts = {robots}"]
        else:
            out.append('connect = ["base"]')
            if not solo:
                out.append(f'ids = "{(k - 1) * size}-{min(k * size, n) - 1}"')
    return "\n".join(out) + "\n"


def cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / TICKS
    except (OSError, IndexError, ValueError):
        return 0.0


#: what a deployment's process is, from its command line: zenswarm.cli.main's subcommand, or the router
ROLES = {"launch": "launcher", "host": "host", "sim": "sim", "coverage": "kernels"}
HOLDS = 0.9       # a rate holds when both cases reach this share of it
STRAGGLER_S = 90.0   # a robot machine's launcher still running this long after base's is stopped (and named)


def role_of(cmdline: list[str]) -> str | None:
    """``router``, ``host``, ``sim``, ``launcher``, ``kernels``, or None (not a zenswarm process).

    >>> role_of(["python", "-m", "zenswarm.cli.main", "host", "--ids", "0-9"]), role_of(["python", "-m", "zenswarm.runtime.hub"])
    ('host', 'router')
    >>> role_of(["python", "-m", "zenswarm.cli.main", "-v", "launch", "x.toml"]), role_of(["ip", "netns"])
    ('launcher', None)
    """
    if "zenswarm.runtime.hub" in cmdline:
        return "router"
    if "zenswarm.cli.main" not in cmdline:
        return None
    rest = [a for a in cmdline[cmdline.index("zenswarm.cli.main") + 1:] if not a.startswith("-")]
    return ROLES.get(rest[0], rest[0]) if rest else None


def processes(lab: Lab) -> dict[int, tuple[str, str]]:
    """pid -> (machine, role) of every zenswarm process in the lab's namespaces."""
    out = {}
    for k, ns in enumerate(lab.names):
        for pid in os.popen(f"ip netns pids {ns}").read().split():
            try:
                role = role_of(Path(f"/proc/{pid}/cmdline").read_text().split("\0"))
            except OSError:
                continue
            if role is not None:
                out[int(pid)] = ("base" if k == 0 else f"m{k}", role)
    return out


def cpu_shares(seen: dict, window: tuple[float, float]) -> dict[tuple[str, str], float]:
    """(machine, role) -> % of one core over ``window`` (monotonic), from each pid's (time, CPU s) samples."""
    out: dict[tuple[str, str], float] = {}
    lo, hi = window
    for (m, role, _), rows in seen.items():
        inside = [r for r in rows if lo <= r[0] <= hi]
        if len(inside) >= 2 and hi > lo:
            out[(m, role)] = out.get((m, role), 0.0) + 100 * (inside[-1][1] - inside[0][1]) / (hi - lo)
    return out


def run_case(lab: Lab, tmp: Path, n: int, machines: int, rate: float, duration: float, solo: bool) -> dict:
    name = "solo" if solo else "spread"
    path, dep, creds, summary = (tmp / f"{name}.toml", tmp / f"{name}-lab.toml", tmp / f"{name}-creds",
                                 tmp / f"{name}.json")
    path.write_text(scenario_text(n, rate, duration, machines - 1))
    dep.write_text(deployment_text(lab, n, machines, solo))
    os.system(f"{sys.executable} -m zenswarm.cli.main credentials init --deployment {dep} --dir {creds} > /dev/null")
    t0 = time.monotonic()
    procs = {}
    order = ["base"] if solo else [f"m{k}" for k in range(machines - 1, 0, -1)] + ["base"]
    for m in order:
        k = 0 if m == "base" else int(m[1:])
        extra = ["--summary", str(summary)] if m == "base" else []
        procs[m] = lab.start(k, "-m", "zenswarm.cli.main", "launch", str(path), "--deployment", str(dep), "--machine",
                             m, "--credentials", str(creds / "bundles" / m), "--headless", "--quiet",
                             "--wait-robots", "300", *extra)
    t_base = time.monotonic() - t0
    seen: dict[tuple[str, str, int], list[tuple[float, float]]] = {}   # (machine, role, pid) -> (time, CPU s)
    done = threading.Event()

    def sample() -> None:
        while not done.wait(1.0):
            for pid, (m, role) in processes(lab).items():
                seen.setdefault((m, role, pid), []).append((time.monotonic(), cpu_s(pid)))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    outs = {"base": procs["base"].communicate(timeout=duration * 20 + 600)}
    stragglers = []
    for m, p in procs.items():     # the others end with the sim's clock; one that never heard it waits on
        if m != "base":
            try:
                outs[m] = p.communicate(timeout=STRAGGLER_S)
            except subprocess.TimeoutExpired:
                stragglers.append(m)
                lab.stop(p)
                outs[m] = p.communicate()
    done.set()
    sampler.join()
    bad = {m: err[-800:] for m, (_, err) in outs.items() if procs[m].returncode != 0 and m not in stragglers}
    if bad or not summary.exists():
        clean(lab)
        raise SystemExit(f"a launcher failed: {bad or {m: e[-800:] for m, (_, e) in outs.items()}}")
    s = json.loads(summary.read_text())
    ages = [a["age_p99_ms"] for a in s["agents"] if "age_p99_ms" in a]
    p99 = max(ages) if ages else None
    startup = t_base + (s["wall_s"] - s["run_wall_s"])
    # over the run: while the sim lives (before it, start-up parses the access control and compiles)
    sim = [t for (_, role, _), rows in seen.items() if role == "sim" for t, _ in rows]
    shares = cpu_shares(seen, (min(sim), max(sim)) if len(sim) >= 2 else (0.0, 0.0))
    cpu = {m: round(v, 1) for (m, role), v in sorted(shares.items()) if role == "router"}
    by_role: dict[str, float] = {}
    for (_, role), v in shares.items():
        by_role[role] = by_role.get(role, 0.0) + v
    clean(lab)
    return {"machines": 1 if solo else machines, "n": n, "rate_hz": round((s["ticks"] - 1) / s["run_wall_s"], 2),
            "target_hz": rate, "age_p99_ms_within": p99 if solo else None,
            "age_p99_ms_across": None if solo else p99, "centroid_error": round(s["centroid_error"][-1], 4),
            "centroid_error_start": round(s["centroid_error"][0], 4), "startup_s": round(startup, 1),
            "router_cpu_pct": cpu, "cpu_pct": {r: round(v, 1) for r, v in sorted(by_role.items())},
            "cpu_pct_total": round(sum(by_role.values()), 1), "cores": os.cpu_count(),
            "router_restarts": s.get("router_restarts", 0), "stragglers": stragglers,
            "load": [round(x, 1) for x in os.getloadavg()]}


def clean(lab: Lab) -> None:
    """Every launcher stopped, then whatever is left in the namespaces (a child that outlived its
    launcher would hold a router's port in the next case) killed."""
    lab.stop_all()
    for pid in processes(lab):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machines", type=int, default=4)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--rate", default="20", help="Hz, or a list (20,10,5): the highest that holds")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    why = unavailable()
    if why:
        raise SystemExit(why)
    if args.machines < 2:
        raise SystemExit("--machines must be >= 2 (base and at least one robot machine)")
    try:
        rates = sorted({float(r) for r in args.rate.split(",") if r.strip()}, reverse=True)
    except ValueError:
        raise SystemExit(f"--rate: Hz or a comma-separated list of Hz, got {args.rate!r}") from None
    if not rates or min(rates) <= 0:
        raise SystemExit(f"--rate: positive rates, got {args.rate!r}")
    lab = Lab(args.machines)
    rows, held = [], None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for rate in rates:
                pair = []
                for solo in (True, False):
                    pair.append(run_case(lab, Path(tmp), args.n, args.machines, rate, args.duration, solo))
                holds = all(r["rate_hz"] >= HOLDS * rate for r in pair)
                for r in pair:
                    r["holds"] = holds
                    rows.append(r)
                    if not args.json:
                        print(r, flush=True)
                if not args.json:
                    one, many = pair
                    ratio = many["centroid_error"] / one["centroid_error"] if one["centroid_error"] else float("nan")
                    print(f"{rate:g} Hz: centroid error over {args.machines} machines / on one: {ratio:.2f}; "
                          f"{'holds' if holds else 'does not hold'}", flush=True)
                if holds:
                    held = rate
                    break
    finally:
        lab.close()
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"highest rate that holds for {args.n} robots over {args.machines} machines: "
              + (f"{held:g} Hz" if held else f"none of {', '.join(f'{r:g}' for r in rates)} Hz"))


if __name__ == "__main__":
    main()
