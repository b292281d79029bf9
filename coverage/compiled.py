"""What the compiled kernels (``coverage.kernels``) need from Python: rules, the packed density, one compile.

numba keeps its cache next to the source (``coverage/__pycache__``, or ``NUMBA_CACHE_DIR``). A
cold cache must not make each of hundreds of agent processes compile the kernels at once (seconds
of CPU each), nor make a run compile kernels it never calls. So each public kernel (``KERNELS``)
is compiled on its own, at most once per machine, through ``ensure_compiled(name, ...)``:

- if the kernel's stamp file (this source: the kernels and their wrappers, numba's and Python's
  versions; and the kernel's name) is in the cache directory, it loads from the cache lazily, no
  lock taken;
- otherwise the process takes an exclusive ``flock`` on that kernel's lock file there, checks the
  stamp again, compiles the kernel (``warm``: one call of its Python wrapper) if it is still
  missing, writes the stamp and lets go. Processes that waited find the stamp and load from the
  cache. A kernel that calls another (``DEPENDS``) has that one made first, under its own lock,
  so no two processes ever compile the same code at once; and before it waits on any lock, a
  process first compiles whatever no other is compiling (agent_step's callees are kernels of
  their own for that), so processes that start together on a cold cache share the compile.

Each kind of process names what it calls (``USES``) and loads just that before it goes live
(``load_kernels``). ``zenswarm launch`` compiles the uses of its run in a child process while the
others start (agents first: they wait on the kernels' locks while it compiles), and ``zenswarm
coverage warm [--use USE]`` does it ahead of time. If the cache directory cannot be written,
numba compiles in memory in each process and nothing is locked.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import threading
import time
from functools import lru_cache
from pathlib import Path

import numba
import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage import kernels
from zenswarm.coverage.quadrature import SEG_ORDERS, TRI_ORDERS, TRI_ORDERS_HIGH, segment_rule, triangle_rule

__all__ = ["RULES", "pack_density", "KERNELS", "USES", "kernels_of", "ensure_compiled", "load_kernels", "is_warm", "warm",
           "cache_dir"]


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


#: the kernels compiled (and stamped) on their own: those called from Python, and agent_step's three
#: largest callees (75 % of its compile), which processes waiting for it compile meanwhile (``ensure_compiled``)
KERNELS = ("clip_cell", "area_integrals", "face_integrals", "agent_step", "khop_row", "agents_among", "khop_among",
           "khop_all")
#: the kernels whose own compile builds another's: that one is made first (then loaded, not compiled twice)
DEPENDS = {"agent_step": ("clip_cell", "area_integrals", "face_integrals"), "khop_row": ("agent_step",),
           "agents_among": ("agent_step",), "khop_all": ("agents_among",)}
#: what each kind of process calls, in the order it needs it (``load_kernels``)
USES = {
    "host": ("agents_among", "khop_among"),     # a host's agents (K >= 1) among the positions heard (agents/host.py)
    "monitor": ("agents_among",),               # everyone's quantities: the launcher's monitor, the console, TVD-C
    "stacked": ("agents_among", "khop_all"),    # the offline simulation (k-hop and TVD-D1 for everyone at once)
}


def kernels_of(*uses: str) -> tuple[str, ...]:
    """The kernels of ``uses``, each once, in the order they are needed.

    >>> kernels_of("host", "monitor")
    ('agents_among', 'khop_among')
    >>> kernels_of("stacked")
    ('agents_among', 'khop_all')
    >>> kernels_of("robot")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: unknown kernel use 'robot' (expected host, monitor or stacked)
    """
    for use in uses:
        if use not in USES:
            *first, last = USES
            raise ZenswarmError(f"unknown kernel use {use!r} (expected {', '.join(first)} or {last})")
    return tuple(dict.fromkeys(name for use in uses for name in USES[use]))


@lru_cache(maxsize=1)
def _source_tag() -> str:
    """What invalidates numba's cache (the kernels' size and mtime, numba's and Python's versions) and
    what decides the signatures warmed (the wrappers' sources)."""
    src = Path(kernels.__file__)
    st = src.stat()
    digest = hashlib.sha256()
    for module in ("kernels", "compiled", "cells", "integrals", "laws"):
        digest.update((src.parent / f"{module}.py").read_bytes())
    tag = f"{st.st_size}-{st.st_mtime_ns}-{digest.hexdigest()}-numba{numba.__version__}-py{platform.python_version()}"
    return hashlib.sha256(tag.encode()).hexdigest()[:16]


def _stamp_path(name: str) -> Path:
    return cache_dir() / f"zenswarm-kernels-{_source_tag()}-{name}.ok"


def _warm_one(name: str) -> None:
    """One call of the Python wrapper of kernel ``name`` on a small case: it compiles the kernel (or
    loads it from the cache) with exactly the argument types of real calls (read-only domains, fresh
    positions, the wrappers' own copies; agent_step's callees, which have none, are called with the
    types agent_step passes them); a signature missed here would be compiled by every process on
    first use."""
    from zenswarm.core.density import Density
    from zenswarm.coverage.cells import voronoi_cell
    from zenswarm.coverage.integrals import local_quantities, quantities_among, stacked_quantities
    from zenswarm.coverage.laws import khop_among, khop_round, stacked_velocities

    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    density = Density(0.1)
    pts = np.random.default_rng(0).uniform(0.05, 0.95, size=(5, 2))
    if name == "clip_cell":
        voronoi_cell(square, [0.2, 0.3], {1: [0.7, 0.4]})
    elif name in ("area_integrals", "face_integrals"):     # the argument types agent_step passes them
        dens, floor = pack_density(density, 0.0)
        tri, tri_hi, tri2, tri_hi2, seg, seg_hi = RULES
        if name == "area_integrals":
            closed = np.array(square + square[:1])
            kernels.area_integrals(closed, 4, 0.5, 0.5, dens, floor, tri, tri_hi, tri2, tri_hi2, 1e-6, np.empty(7))
        else:
            kernels.face_integrals(0.0, 0.0, 1.0, 0.0, 0.5, 0.5, 0.5, 0.25, dens, floor, seg, seg_hi, 1e-6, np.ones(6),
                                   np.empty(6))
    elif name in ("agent_step", "khop_row"):
        q = local_quantities(square, [0.2, 0.3], {1: [0.7, 0.4], 2: [0.5, 0.8]}, density, 0.0)
        if name == "khop_row":
            khop_round(q, q.dcdt, q.dcdt, {1: (0.0, 0.0)})
    elif name == "agents_among":     # the wrapper copies its inputs: one signature for hosts and stacked calls
        quantities_among(square, pts[:2], pts, [0, 4, 8], [1, 2, 3, 4, 0, 2, 3, 4], density, 0.0)
    elif name == "khop_among":       # the wrapper makes every argument a contiguous array of its dtype
        khop_among(np.zeros((1, 2)), np.zeros((1, 2, 2)), np.zeros((1, 2)), [0, 1], [0], np.zeros((1, 2, 2)), [0],
                   np.zeros((1, 2)), [True])
    elif name == "khop_all":
        stacked_velocities("khop", stacked_quantities(square, pts[:3], density, 0.0), 1.0, 2)
    else:
        raise ZenswarmError(f"unknown kernel {name!r} (expected one of {', '.join(KERNELS)})")


def warm(names=KERNELS) -> float:
    """Compile (or load from the cache) kernels ``names`` in this process now; returns seconds."""
    t0 = time.perf_counter()
    for name in names:
        if name not in _LIVE:
            _READY.add(name)        # the wrapper called comes back to ensure_compiled: let it through
            _warm_one(name)
            _LIVE.add(name)
    return time.perf_counter() - t0


#: kernels this process may call without a lock (stamped, or compiled here); kernels it holds (called once)
_READY: set[str] = set()
_LIVE: set[str] = set()
#: one thread of this process at a time past the stamps (a flock does not exclude the process's own threads)
_GUARD = threading.RLock()


def is_warm(*names: str) -> bool:
    """Whether kernels ``names`` (default: all) load without compiling (here already, or stamped in the cache)."""
    try:
        return all(n in _READY or _stamp_path(n).exists() for n in names or KERNELS)
    except OSError:
        return False


def ensure_compiled(*names: str) -> bool:
    """Make kernels ``names`` (default: all) usable in this process, each compiled at most once per
    machine (module docstring). Returns whether this call compiled any of them (False: the cache
    had them, or another process compiled them)."""
    wanted = [n for n in names or KERNELS if n not in _READY]
    if not wanted:
        return False
    compiled_here = False
    with _GUARD:
        for name in wanted:     # first whatever no other process is compiling: processes that would wait share the work
            compiled_here |= _ensure_one(name, block=False)
        for name in wanted:
            compiled_here |= _ensure_one(name)
    return compiled_here


def _ensure_one(name: str, block: bool = True) -> bool:
    """Kernel ``name``, its DEPENDS first, stamped or compiled here; whether this call compiled any.
    Without ``block``, what another process is compiling (and what depends on it) is left for later."""
    if name in _READY:
        return False
    if name not in KERNELS:
        raise ZenswarmError(f"unknown kernel {name!r} (expected one of {', '.join(KERNELS)})")
    compiled_here = False
    for dep in DEPENDS.get(name, ()):
        compiled_here |= _ensure_one(dep, block)
    if not all(dep in _READY for dep in DEPENDS.get(name, ())):
        return compiled_here
    try:
        stamp = _stamp_path(name)
        if not stamp.exists():
            stamp.parent.mkdir(parents=True, exist_ok=True)
            with open(stamp.parent / f"zenswarm-kernels-{name}.lock", "a") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX if block else fcntl.LOCK_EX | fcntl.LOCK_NB)
                try:
                    if not stamp.exists():
                        warm((name,))
                        compiled_here = True
                        stamp.write_text(f"compiled by pid {os.getpid()}\n")
                finally:
                    fcntl.flock(lock, fcntl.LOCK_UN)
    except BlockingIOError:
        return compiled_here      # another process is compiling it
    except OSError:
        pass        # an unwritable cache: numba compiles in memory on first call, as without a cache
    _READY.add(name)
    return compiled_here


_LOADED: set[str] = set()


def load_kernels(use: str) -> None:
    """Compile if needed (``ensure_compiled``), then load the kernels of ``use`` (one of ``USES``)
    into this process now: an agent or host calls this before it goes live, so that its first tick
    does not pay numba's cache load (0.3-0.4 s here: a hosted run's first loop latency was 333 ms
    without it)."""
    if use not in _LOADED:
        names = kernels_of(use)
        ensure_compiled(*names)
        warm(names)
        _LOADED.add(use)
