"""The main job as a new user first runs it, and the run after: ``zenswarm launch scenarios/coverage.toml``.

Each round starts from nothing this machine keeps between runs: an empty numba cache
(``NUMBA_CACHE_DIR``) and no credentials (``XDG_STATE_HOME``), both in a fresh temporary folder.
The first launch ("cold") compiles the kernels and issues the identities; the second ("cached")
finds both. Each launch runs headless on a free port, with ``--summary``.

``--tree PATH`` (repeatable) runs the launches of another checkout too, with that checkout's own
``.venv`` (e.g. ``main`` before a change); trees are interleaved within each round, so a change of
the machine's load hits them all. Figures: wall seconds of the whole command, its start-up (wall
less the summary's ``run_wall_s``, first frame to last), the CPU seconds of the launcher and
every process it started, and the load average before each launch. The machine's load changes
wall times a lot; compare trees within a round.

    python benchmarks/first_run.py                          # this checkout, 1 round
    python benchmarks/first_run.py --tree /work/wt/base --rounds 2 --json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from zenswarm.core.session import free_port

HERE = Path(__file__).resolve().parents[1]


def launch(tree: Path, scratch: Path, case: str) -> dict:
    """One ``zenswarm launch`` of the main job from ``tree``, its caches in ``scratch``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(scratch / "numba"), XDG_STATE_HOME=str(scratch / "state"))
    summary = scratch / f"{case}.json"
    exe = tree / ".venv" / "bin" / "zenswarm"
    cmd = [str(exe if exe.exists() else Path(sys.executable).with_name("zenswarm")), "launch",
           "scenarios/coverage.toml", "--headless", "--summary", str(summary),
           "--endpoint", f"tls/127.0.0.1:{free_port()}"]
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: launch failed ({proc.returncode}): {proc.stderr[-800:]}")
    s = json.loads(summary.read_text())
    return {"tree": str(tree), "case": case, "wall_s": round(wall, 2), "startup_s": round(wall - s["run_wall_s"], 2),
            "run_wall_s": round(s["run_wall_s"], 2),
            "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 2),
            "completed": s["completed"], "final_centroid_error": s["centroid_error"][-1],
            "compiling_line": "compiling the coverage kernels once" in proc.stdout, "load_1min": round(load, 2)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, action="append", default=[], help="another checkout to run too (its .venv)")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    trees = [HERE, *(t.resolve() for t in args.tree)]
    rows = []
    for _ in range(args.rounds):
        for tree in trees:
            with tempfile.TemporaryDirectory(prefix="zenswarm-first-run-") as scratch:
                for case in ("cold", "cached"):
                    rows.append(launch(tree, Path(scratch), case))
                    if not args.json:
                        r = rows[-1]
                        print(f"{r['tree']:28s} {case:6s} wall {r['wall_s']:6.1f} s  start-up {r['startup_s']:6.1f} s  "
                              f"run {r['run_wall_s']:5.1f} s  cpu {r['cpu_s']:6.1f} s  load {r['load_1min']:5.2f}  "
                              f"error {r['final_centroid_error']:.4f}{'  (compiled)' if r['compiling_line'] else ''}",
                              flush=True)
    if args.json:
        print(json.dumps({"rows": rows, "cpu_count": os.cpu_count()}))


if __name__ == "__main__":
    main()
