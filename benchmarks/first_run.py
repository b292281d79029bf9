"""The main job as a new user first runs it, and the run after: ``zenswarm launch scenarios/coverage.toml``.

Each round starts from nothing this machine keeps between runs: an empty numba cache
(``NUMBA_CACHE_DIR``) and no credentials (``XDG_STATE_HOME``), both in a fresh temporary folder.
The first launch ("cold") compiles the kernels and issues the identities; the second ("cached")
finds both. Each launch runs headless on a free port, with ``--summary``.

``--tree PATH`` (repeatable) runs the launches of another checkout too, with that checkout's own
``.venv`` (e.g. ``main`` before a change); trees are interleaved within each round, so a change of
the machine's load hits them all. Figures: wall seconds of the whole command, its start-up (wall
less the summary's ``run_wall_s``, first frame to last), the CPU seconds of the launcher and
every process it started, the CPU seconds of the compile (the launch's ``coverage warm`` child, as the launch
prints it; cold launches only), the CPU seconds a fresh process then takes to load the kernels of
a host and the monitor from that cache (``kernel load``, on the cached row), the CPU seconds of
the launch's processes summed by role (``cpu_by_role``: launch, hub, kernels, sim, host or agent,
read from /proc while they run), and the load average before each launch. ``--agents-per-process``
passes that option to every launch (e.g. 1: the old layout, one process per robot). The machine's load changes
wall times a lot, CPU seconds much less; compare trees within a round. With ``--tree``, the last
lines give each tree's medians and their ratio to this checkout's.

    python benchmarks/first_run.py                          # this checkout, 1 round
    python benchmarks/first_run.py --tree /work/wt/base --rounds 2 --json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from statistics import median

from zenswarm.core.session import free_port

HERE = Path(__file__).resolve().parents[1]


def role_of(cmdline: list[str]) -> str:
    """A launch's process by what it runs: launch, hub, kernels (coverage warm), sim, host, agent, ...

    >>> role_of(["python", "-m", "zenswarm.cli.main", "-v", "host", "--ids", "0-5"]), role_of(["python", "-m", "zenswarm.runtime.hub"])
    ('host', 'hub')
    >>> role_of([".venv/bin/zenswarm", "launch", "x.toml"]), role_of(["python", "-m", "zenswarm.cli.main", "coverage", "warm"])
    ('launch', 'kernels')
    """
    words = [w for w in cmdline[1:] if not w.startswith("-") and w != "zenswarm.cli.main" and not w.endswith("zenswarm")]
    first = words[0].rsplit(".", 1)[-1] if words else "?"
    return "kernels" if first == "coverage" else first


def _cpu_by_pid(root: int) -> dict[int, tuple[str, float]]:
    """Every live process under ``root`` (itself included): its role and CPU seconds so far."""
    tick, out, todo = os.sysconf("SC_CLK_TCK"), {}, [root]
    while todo:
        pid = todo.pop()
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{pid}/cmdline") as f:
                cmdline = f.read().split("\0")
            for task in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            continue      # gone meanwhile
        out[pid] = (role_of(cmdline), (int(fields[11]) + int(fields[12])) / tick)
    return out


def launch(tree: Path, scratch: Path, case: str, agents_per_process: str | None = None) -> dict:
    """One ``zenswarm launch`` of the main job from ``tree``, its caches in ``scratch``; its processes'
    CPU seconds by role (``cpu_by_role``: the sum over that role's processes, read from /proc every
    0.1 s, so the last 0.1 s of each is missed)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(scratch / "numba"), XDG_STATE_HOME=str(scratch / "state"))
    summary = scratch / f"{case}.json"
    exe = tree / ".venv" / "bin" / "zenswarm"
    cmd = [str(exe if exe.exists() else Path(sys.executable).with_name("zenswarm")), "launch",
           "scenarios/coverage.toml", "--headless", "--summary", str(summary),
           "--endpoint", f"tls/127.0.0.1:{free_port()}",
           *(["--agents-per-process", agents_per_process] if agents_per_process else [])]
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as child:
        seen: dict[int, tuple[str, float]] = {}
        reader = threading.Thread(target=lambda: setattr(child, "out", child.communicate()))
        reader.start()
        while reader.is_alive():
            for pid, (role, cpu) in _cpu_by_pid(child.pid).items():   # an exited child's cmdline is empty: keep its role
                seen[pid] = (seen[pid][0] if role == "?" and pid in seen else role, cpu)
            reader.join(0.1)
    proc = subprocess.CompletedProcess(cmd, child.returncode, *child.out)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    by_role: dict[str, float] = {}
    for role, cpu in seen.values():
        by_role[role] = round(by_role.get(role, 0.0) + cpu, 2)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: launch failed ({proc.returncode}): {proc.stderr[-800:]}")
    s = json.loads(summary.read_text())
    compile_cpu = re.search(r"launch: coverage kernels compiled in [0-9.]+ s \(([0-9.]+) s of CPU", proc.stdout)
    return {"tree": str(tree), "case": case, "wall_s": round(wall, 2), "startup_s": round(wall - s["run_wall_s"], 2),
            "run_wall_s": round(s["run_wall_s"], 2),
            "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 2),
            "compile_cpu_s": float(compile_cpu.group(1)) if compile_cpu else None,
            "completed": s["completed"], "final_centroid_error": s["centroid_error"][-1],
            "compiling_line": "compiling the coverage kernels once" in proc.stdout, "load_1min": round(load, 2),
            "processes": len(seen), "cpu_by_role": by_role}


KERNEL_LOAD = """
import time
from zenswarm.coverage.compiled import load_kernels
t0 = time.process_time()
load_kernels("host")
load_kernels("monitor")
print(time.process_time() - t0)
"""


def kernel_load(tree: Path, scratch: Path) -> float:
    """CPU seconds a fresh process of ``tree`` takes to load a host's and the monitor's kernels from ``scratch``'s cache."""
    exe = tree / ".venv" / "bin" / "python"
    proc = subprocess.run([str(exe if exe.exists() else sys.executable), "-c", KERNEL_LOAD], cwd=tree, capture_output=True,
                          text=True, env=dict(os.environ, NUMBA_CACHE_DIR=str(scratch / "numba")), check=True)
    return round(float(proc.stdout.split()[-1]), 2)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, action="append", default=[], help="another checkout to run too (its .venv)")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--agents-per-process", metavar="K|auto", default=None,
                    help="pass --agents-per-process to every launch (default: the scenario's)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    trees = [HERE, *(t.resolve() for t in args.tree)]
    rows = []
    for _ in range(args.rounds):
        for tree in trees:
            with tempfile.TemporaryDirectory(prefix="zenswarm-first-run-") as scratch:
                for case in ("cold", "cached"):
                    rows.append(launch(tree, Path(scratch), case, args.agents_per_process))
                    rows[-1]["kernel_load_cpu_s"] = kernel_load(tree, Path(scratch)) if case == "cached" else None
                    if not args.json:
                        r = rows[-1]
                        compile_cpu = "" if r["compile_cpu_s"] is None else f"  compile cpu {r['compile_cpu_s']:5.1f} s"
                        if r["kernel_load_cpu_s"] is not None:
                            compile_cpu += f"  kernel load cpu {r['kernel_load_cpu_s']:4.2f} s"
                        print(f"{r['tree']:28s} {case:6s} wall {r['wall_s']:6.1f} s  start-up {r['startup_s']:6.1f} s  "
                              f"run {r['run_wall_s']:5.1f} s  cpu {r['cpu_s']:6.1f} s{compile_cpu}  load {r['load_1min']:5.2f}  "
                              f"error {r['final_centroid_error']:.4f}{'  (compiled)' if r['compiling_line'] else ''}",
                              flush=True)
                        print(f"{'':28s} {case:6s} cpu by role ({r['processes']} processes): "
                              + ", ".join(f"{k} {v:.1f}" for k, v in sorted(r["cpu_by_role"].items())), flush=True)
    ratios = compare(rows, trees) if len(trees) > 1 else []
    if args.json:
        print(json.dumps({"rows": rows, "ratios": ratios, "cpu_count": os.cpu_count()}))
    else:
        for r in ratios:
            print(f"{r['tree']:28s} {r['case']:6s} median {r['figure']:13s} {r['median']:6.2f}  x{r['vs_this']:.2f} of this checkout's")


FIGURES = ("wall_s", "startup_s", "cpu_s", "compile_cpu_s", "kernel_load_cpu_s")


def compare(rows: list[dict], trees: list[Path]) -> list[dict]:
    """Each tree's median of every figure and case, and its ratio to this checkout's (the first tree)."""
    def med(tree, case, figure):
        values = [r[figure] for r in rows if r["tree"] == str(tree) and r["case"] == case and r[figure] is not None]
        return median(values) if values else None

    out = []
    for tree in trees:
        for case in ("cold", "cached"):
            for figure in FIGURES:
                here, there = med(trees[0], case, figure), med(tree, case, figure)
                if here and there is not None:
                    out.append({"tree": str(tree), "case": case, "figure": figure, "median": there,
                                "vs_this": round(there / here, 3)})
    return out


if __name__ == "__main__":
    main()
