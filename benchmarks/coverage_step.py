"""Per-agent coverage step: adaptive quadrature vs Monte Carlo (10^4) and raster (256^2) centroids.

    python benchmarks/coverage_step.py [--json]        (same as: zenswarm coverage bench)

Prints its conditions (agents, neighbours, Gaussians, tolerance, numpy, load) with the figures.
"""

import json
import sys

from zenswarm.coverage.bench import format_bench, run_bench

if __name__ == "__main__":
    result = run_bench()
    print(json.dumps(result) if "--json" in sys.argv[1:] else format_bench(result))
