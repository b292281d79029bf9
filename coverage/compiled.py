"""What the compiled kernels (``coverage.kernels``) need from Python: rules, the packed density, one compile.

numba keeps its cache next to the source (``coverage/__pycache__``, or ``NUMBA_CACHE_DIR``). A
cold cache must not make each of hundreds of agent processes compile the kernels at once (seconds
of CPU each). So the first use in any process goes through ``ensure_compiled``:

- if the stamp file for this kernels source (its size and mtime, the sources of the kernels and
  their wrappers, numba's and Python's versions) is in the cache directory, the kernels load from the cache lazily, no lock taken;
- otherwise the process takes an exclusive ``flock`` on a lock file there, checks the stamp again,
  compiles every kernel (``warm``) if it is still missing, writes the stamp and lets go. Processes
  that waited find the stamp and load from the cache.

So at most one process per machine compiles; ``zenswarm coverage warm`` does it ahead of time (the
launcher or an install step can run it before starting agents). If the cache directory cannot be
written, numba compiles in memory in each process and nothing is locked.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import time
from pathlib import Path

import numba
import numpy as np

from zenswarm.coverage import kernels
from zenswarm.coverage.quadrature import SEG_ORDERS, TRI_ORDERS, TRI_ORDERS_HIGH, segment_rule, triangle_rule

__all__ = ["RULES", "pack_density", "ensure_compiled", "load_kernels", "is_warm", "warm", "cache_dir"]


def _triangle_pair(orders):
    (ch, wh), (cl, wl) = triangle_rule(orders[0]), triangle_rule(orders[1])
    return np.ascontiguousarray(np.concatenate([np.column_stack([ch, wh]), np.column_stack([cl, wl])])), len(wh)


def _segment_pair(orders):
    (xh, vh), (xl, vl) = segment_rule(orders[0]), segment_rule(orders[1])
    return np.ascontiguousarray(np.concatenate([np.column_stack([xh, vh]), np.column_stack([xl, vl])])), len(vh)


#: a pair of collapsed triangle rules stacked, rows (xi, eta, w), the high rule's TRI_HI rows first;
#: the higher pair TRI_RULE2 (TRI_HI2); the segment pair, rows (x, w) on [0, 1]
TRI_RULE, TRI_HI = _triangle_pair(TRI_ORDERS)
TRI_RULE2, TRI_HI2 = _triangle_pair(TRI_ORDERS_HIGH)
SEG_RULE, SEG_HI = _segment_pair(SEG_ORDERS)
#: the rule arguments of ``kernels.agent_step`` / ``kernels.agents_among``, in their order
RULES = (TRI_RULE, TRI_HI, TRI_RULE2, TRI_HI2, SEG_RULE, SEG_HI)

_PACKED: dict[tuple[int, float], tuple[object, np.ndarray, float]] = {}


def pack_density(density, t: float) -> tuple[np.ndarray, float]:
    """The mixture at time t as the kernels' (K, 9) array and its floor (kept for repeated (density, t))."""
    key = (id(density), float(t))
    hit = _PACKED.get(key)
    if hit is not None and hit[0] is density:
        return hit[1], hit[2]
    f = density.at(t)
    k = len(f.norm)
    dens = np.empty((k, 9))
    dens[:, 0:2] = f.means
    dens[:, 2], dens[:, 3], dens[:, 4] = f.inv[:, 0, 0], f.inv[:, 0, 1], f.inv[:, 1, 1]
    dens[:, 5] = f.weights * f.norm
    dens[:, 6] = f.weight_rates * f.norm
    dens[:, 7:9] = f.velocities
    if len(_PACKED) >= 32:
        _PACKED.clear()
    _PACKED[key] = (density, dens, float(f.floor))
    return dens, float(f.floor)


def cache_dir() -> Path:
    """Where numba keeps the kernels' cache (and where the stamp and lock live)."""
    return Path(kernels.agent_step._cache.cache_path)


def _stamp_path() -> Path:
    """The stamp's name: what invalidates numba's cache (the kernels' size and mtime, numba's and
    Python's versions) and what decides the signatures warmed (the wrappers' sources)."""
    src = Path(kernels.__file__)
    st = src.stat()
    digest = hashlib.sha256()
    for module in ("kernels", "compiled", "cells", "integrals", "laws"):
        digest.update((src.parent / f"{module}.py").read_bytes())
    tag = f"{st.st_size}-{st.st_mtime_ns}-{digest.hexdigest()}-numba{numba.__version__}-py{platform.python_version()}"
    return cache_dir() / f"zenswarm-kernels-{hashlib.sha256(tag.encode()).hexdigest()[:16]}.ok"


#: what each kind of process calls (``load_kernels``); ``warm`` loads them all
USES = ("agent", "stacked", "host")


def warm(uses=USES) -> float:
    """Compile (or load from the cache) the kernel signatures of ``uses``; returns seconds.

    It goes through the public wrappers, so the argument types (read-only domain and candidate
    arrays, fresh positions) are exactly those of real calls: a signature missed here would be
    compiled by every process on first use.
    """
    from zenswarm.core.density import Density
    from zenswarm.coverage.cells import voronoi_cell
    from zenswarm.coverage.integrals import local_quantities, quantities_among, stacked_quantities
    from zenswarm.coverage.laws import khop_among, khop_round, stacked_velocities

    t0 = time.perf_counter()
    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    density = Density(0.1)
    rng = np.random.default_rng(0)
    if "agent" in uses:         # one agent's step and round (agents/process.py)
        q = local_quantities(square, [0.2, 0.3], {1: [0.7, 0.4], 2: [0.5, 0.8]}, density, 0.0)
        voronoi_cell(square, [0.2, 0.3], {1: [0.7, 0.4]})
        khop_round(q, q.dcdt, q.dcdt, {1: (0.0, 0.0)})
    if "stacked" in uses:       # a whole configuration: every other agent a candidate; Delaunay candidates
        for n in (3, 40):
            s = stacked_quantities(square, rng.uniform(0.05, 0.95, size=(n, 2)), density, 0.0)
            stacked_velocities("khop", s, 1.0, 2)
    if "host" in uses:          # a host's agents among the positions heard (the wrapper copies), one round
        pts = rng.uniform(0.05, 0.95, size=(5, 2))
        s, _ = quantities_among(square, pts[:2], pts, [0, 4, 8], [1, 2, 3, 4, 0, 2, 3, 4], density, 0.0)
        khop_among(s.dcdt, s.dcdp_self, s.dcdt, s.indptr, s.indices, s.blocks, s.face_edge, pts, np.ones(5, bool))
    return time.perf_counter() - t0


_READY = False


def is_warm() -> bool:
    """Whether the kernels load without compiling (this process has them, or the cache's stamp is there)."""
    try:
        return _READY or _stamp_path().exists()
    except OSError:
        return False


def ensure_compiled() -> bool:
    """Make the kernels usable in this process, compiling at most once per machine (module docstring).

    Returns whether this call compiled them (False: the cache had them, or another process did).
    """
    global _READY
    compiled_here = False
    if _READY:
        return compiled_here
    try:
        stamp = _stamp_path()
        if not stamp.exists():
            stamp.parent.mkdir(parents=True, exist_ok=True)
            with open(stamp.parent / "zenswarm-kernels.lock", "a") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                try:
                    if not stamp.exists():
                        _READY = True       # warm() goes through the wrappers, which call this again
                        warm()
                        compiled_here = True
                        stamp.write_text(f"compiled by pid {os.getpid()}\n")
                finally:
                    fcntl.flock(lock, fcntl.LOCK_UN)
    except OSError:
        pass        # an unwritable cache: numba compiles in memory on first call, as without a cache
    _READY = True
    return compiled_here


_LOADED: set[str] = set()


def load_kernels(use: str) -> None:
    """Compile if needed (``ensure_compiled``), then load the kernels of ``use`` (one of ``USES``)
    into this process now: an agent or host calls this before it goes live, so that its first tick
    does not pay numba's cache load (0.3-0.4 s here: a hosted run's first loop latency was 333 ms
    without it)."""
    if use not in _LOADED:
        if not ensure_compiled():
            warm((use,))
        _LOADED.add(use)
