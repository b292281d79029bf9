"""What the compiled kernels (``coverage.kernels``) need from Python: rules, the packed density, one compile.

numba keeps its cache next to the source (``coverage/__pycache__``, or ``NUMBA_CACHE_DIR``). A
cold cache must not make each of hundreds of agent processes compile the kernels at once (seconds
of CPU each). So the first use in any process goes through ``ensure_compiled``:

- if the stamp file for this kernels source (its size, mtime and hash, numba's and Python's
  versions) is in the cache directory, the kernels load from the cache lazily, no lock taken;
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
from zenswarm.coverage.quadrature import SEG_ORDERS, TRI_ORDERS, segment_rule, triangle_rule

__all__ = ["TRI_RULE", "TRI_HI", "SEG_RULE", "SEG_HI", "pack_density", "ensure_compiled", "warm", "cache_dir"]


def _stacked_rules():
    (ch, wh), (cl, wl) = triangle_rule(TRI_ORDERS[0]), triangle_rule(TRI_ORDERS[1])
    tri = np.concatenate([np.column_stack([ch, wh]), np.column_stack([cl, wl])])
    (xh, vh), (xl, vl) = segment_rule(SEG_ORDERS[0]), segment_rule(SEG_ORDERS[1])
    seg = np.concatenate([np.column_stack([xh, vh]), np.column_stack([xl, vl])])
    return np.ascontiguousarray(tri), len(wh), np.ascontiguousarray(seg), len(vh)


#: both collapsed triangle rules stacked, rows (xi, eta, w), the high rule's TRI_HI rows first
#: (and the same for segments, rows (x, w) on [0, 1])
TRI_RULE, TRI_HI, SEG_RULE, SEG_HI = _stacked_rules()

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
    src = Path(kernels.__file__)
    st = src.stat()
    digest = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
    tag = f"{st.st_size}-{st.st_mtime_ns}-{digest}-numba{numba.__version__}-py{platform.python_version()}"
    return cache_dir() / f"zenswarm-kernels-{hashlib.sha256(tag.encode()).hexdigest()[:16]}.ok"


def warm() -> float:
    """Compile (or load from the cache) every kernel signature the library uses; returns seconds."""
    t0 = time.perf_counter()
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pos = np.array([[0.2, 0.3], [0.7, 0.4], [0.5, 0.8]])
    dens = np.array([[0.5, 0.5, 10.0, 0.0, 10.0, 1.0, 0.0, 0.1, 0.0]])
    indptr = np.array([0, 2, 4, 6], dtype=np.int64)
    indices = np.array([1, 2, 0, 2, 0, 1], dtype=np.int64)
    n, nnz, vmax = len(pos), len(indices), len(square) + 3
    out = (np.empty((n, vmax, 2)), np.empty(n, np.int64), np.empty((n, kernels.N_SCALARS)),
           np.empty((n, 2, 2)), np.empty((nnz, 2, 2)), np.empty(nnz, np.int64))
    kernels.all_agents(square, pos, indptr, indices, dens, 0.1, TRI_RULE, TRI_HI, SEG_RULE, SEG_HI, 1e-8, *out)
    kernels.agent_step(square, pos[0], pos[1:], dens, 0.1, TRI_RULE, TRI_HI, SEG_RULE, SEG_HI, 1e-8,
                       np.empty((7, 2)), np.empty(7, np.int64), np.empty(kernels.N_SCALARS), np.empty((2, 2)),
                       np.empty((2, 2, 2)), np.empty(2, np.int64))
    kernels.clip_cell(square, pos[0], pos[1:], np.empty((7, 2)), np.empty(7, np.int64))
    e = np.zeros((n, 2))
    kernels.khop_all(e, out[3], indptr, indices, out[4], out[5], 1)
    kernels.khop_row(e[0], out[3][0], e[0], out[4][:2], e[:2], np.ones(2, np.bool_))
    return time.perf_counter() - t0


_READY = False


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
                        warm()
                        compiled_here = True
                        stamp.write_text(f"compiled by pid {os.getpid()}\n")
                finally:
                    fcntl.flock(lock, fcntl.LOCK_UN)
    except OSError:
        pass        # an unwritable cache: numba compiles in memory on first call, as without a cache
    _READY = True
    return compiled_here
