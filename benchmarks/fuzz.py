"""A bounded fuzzing campaign over every target of tests/fuzzing/ (CI runs the same targets
briefly and deterministically in tests/test_fuzz.py).

    python benchmarks/fuzz.py --budget 600               # ~600 s shared by the targets
    python benchmarks/fuzz.py --budget 60 --target wire --target autopilot --json

Per target it prints the inputs tried, the failing batches (hypothesis stops a batch at its first
failure and shrinks it) and the first failing input, shrunk. The console target runs against a
real density holder (``zenswarm sim`` as the hub, no agents). Exit status 1 if anything failed.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import resource
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fuzzing  # noqa: E402  (tests/fuzzing/: the targets, shared with the test suite)


def _console_target(budget_s: float, seed: int):
    with fuzzing.live_console() as harness:
        return fuzzing.campaign("console", fuzzing.console_lines(), lambda line: fuzzing.check_console(harness, line),
                                budget_s, seed, batch=50)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = [t.name for t in fuzzing.TARGETS] + ["console"]
    parser.add_argument("--budget", type=float, required=True, help="Seconds for the whole campaign.")
    parser.add_argument("--target", action="append", choices=names, help="Only these targets (repeatable).")
    parser.add_argument("--seed", type=int, default=0, help="First hypothesis seed (batches use seed, seed + 1, ...).")
    parser.add_argument("--json", action="store_true", help="One JSON object on stdout.")
    parser.add_argument("--max-memory-gb", type=int, default=4, help="Data segment limit of this process (GB).")
    args = parser.parse_args(argv)
    logging.disable(logging.CRITICAL)  # decode's rate-limited warnings are what the campaign provokes
    # a memory blow-up (a reach grid of 40000 nodes once took 23 GB and the OOM killer took this
    # process) becomes a MemoryError counted as a failure, not a machine shared with others in swap
    resource.setrlimit(resource.RLIMIT_DATA, (args.max_memory_gb << 30, resource.RLIM_INFINITY))
    chosen = args.target or names
    per_target = args.budget / len(chosen)
    load_before = os.getloadavg()
    outcomes = []
    for name in chosen:
        if name == "console":
            outcome = _console_target(per_target, args.seed)
        else:
            t = next(t for t in fuzzing.TARGETS if t.name == name)
            outcome = fuzzing.campaign(t.name, t.strategy, t.check, per_target, args.seed)
        outcomes.append(outcome)
        if not args.json:
            print(f"{outcome.name:15s} tried {outcome.tried:7d}  failures {outcome.failures:3d}  "
                  f"{outcome.seconds:6.1f} s  load {os.getloadavg()[0]:.1f}", flush=True)
            for text in outcome.distinct.values():
                print(f"    first failing input: {text}", flush=True)
    result = {"budget_s": args.budget, "seed": args.seed, "load_before": load_before, "load_after": os.getloadavg(),
              "targets": {o.name: {"tried": o.tried, "failures": o.failures, "seconds": round(o.seconds, 1),
                                   "first_failure": o.first_failure, "distinct_failures": list(o.distinct.values())}
                          for o in outcomes}}
    if args.json:
        print(json.dumps(result))
    else:
        total = sum(o.tried for o in outcomes)
        print(f"total: {total} inputs, {sum(o.failures for o in outcomes)} failing batches; "
              f"load {load_before[0]:.1f} -> {os.getloadavg()[0]:.1f}")
    return 1 if any(o.failures for o in outcomes) else 0


if __name__ == "__main__":
    raise SystemExit(main())
