r"""Coverage laws as pure functions of local (or, for TVD-C, stacked) quantities.

    Lloyd       p_i' = kappa (c_i - p_i)                                             (static baseline)
    TVD-C       p'   = (I - dc/dp)^{-1} (dc/dt + kappa (c - p))                      (30)
    TVD-D1      round 1: e_i = dc_i/dt + kappa (c_i - p_i)
                round 2: p_i' = e_i + sum_{j in closed nbhd} dc_i/dp_j e_j           (38)
    k-hop       z_0 = e, z_{r+1} = e + (dc/dp) z_r, p' = z_k = sum_{l<=k} (dc/dp)^l e  (39, Horner form)

A distributed agent runs ``tvd_d1_error`` once, publishes e_i, then ``khop_round`` k times, each
time publishing its z and hearing its neighbours' (TVD-D1 is k = 1). Missing neighbour values (a
neighbour that died or has not answered yet) count as zero: the law degrades to fewer terms
rather than stopping. The round's arithmetic is the compiled ``kernels.khop_row``.

TVD-C runs guarded (``tvd_c_guarded``): eq. 30 while the smallest singular value of I - dc/dp is at
least ``SIGMA_GUARD``, its weak directions damped below; ``tvd_c`` is eq. 30 exactly (strict).

    >>> import numpy as np
    >>> from zenswarm.core.density import Density
    >>> from zenswarm.coverage.integrals import local_quantities
    >>> q = local_quantities([[0, 0], [1, 0], [1, 1], [0, 1]], [0.2, 0.5], {1: [0.8, 0.5]}, Density(1.0), 0.0)
    >>> (lloyd(q, [0.2, 0.5], 2.0).round(12) + 0.0).tolist()
    [0.1, 0.0]
    >>> saturate(np.array([6.0, 8.0]), 5.0).tolist()
    [3.0, 4.0]
"""

from __future__ import annotations

import logging
from typing import Mapping, Sequence

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage import kernels
from zenswarm.coverage.compiled import ensure_compiled
from zenswarm.coverage.integrals import LocalQuantities, Stacked

log = logging.getLogger(__name__)

__all__ = ["lloyd", "tvd_d1_error", "khop_round", "khop_among", "tvd_c", "tvd_c_guarded", "saturate", "saturate_rows",
           "jacobian", "velocities", "stacked_velocities", "first_vectors", "MAX_COND", "SIGMA_GUARD", "LAW_MODES"]

#: TVD-C refuses to solve with a worse condition number of I - dc/dp than this
MAX_COND = 1e8
#: below this smallest singular value of I - dc/dp the guarded TVD-C filters the weak directions
SIGMA_GUARD = 0.01
#: what ran, from least to most altered: eq. 30 exactly, eq. 30 with the weak directions damped,
#: TVD-D1 because the Jacobian could not be decomposed (not finite)
LAW_MODES = ("tvd-c", "guarded", "fallback")


def lloyd(q: LocalQuantities, p_i, kappa: float) -> np.ndarray:
    """kappa (c_i - p_i): gradient descent on H (eq. 28) for a frozen density."""
    return kappa * (q.centroid - np.asarray(p_i, dtype=float))


def tvd_d1_error(q: LocalQuantities, p_i, kappa: float) -> np.ndarray:
    """Round 1 of TVD-D1 / k-hop: e_i = dc_i/dt + kappa (c_i - p_i)."""
    return q.dcdt + kappa * (q.centroid - np.asarray(p_i, dtype=float))


def khop_round(q: LocalQuantities, e_i, z_self, z_neighbors: Mapping[int, object]) -> np.ndarray:
    """One exchange round: e_i + dc_i/dp_i z_self + sum_j dc_i/dp_j z_j (unknown z_j count as zero).

    The arithmetic is the compiled ``kernels.khop_row``, the same the offline simulation runs.
    """
    ids = list(q.dcdp)
    heard = np.array([j in z_neighbors for j in ids], dtype=bool)
    if not heard.all():
        log.debug("khop_round: no value from neighbours %s; their terms are left out",
                  [j for j, h in zip(ids, heard) if not h])
    blocks = np.array([q.dcdp[j] for j in ids]).reshape(-1, 2, 2)
    z = np.array([z_neighbors[j] if h else (0.0, 0.0) for j, h in zip(ids, heard)], dtype=float).reshape(-1, 2)
    ensure_compiled("khop_row")
    return kernels.khop_row(np.asarray(e_i, dtype=float), q.dcdp_self, np.asarray(z_self, dtype=float),
                            blocks, z, heard)


def khop_among(e, dcdp_self, z_self, indptr, nbr_ids, blocks, face_edge, z_by_id, heard_by_id) -> np.ndarray:
    """One exchange round for K agents at once (a host's): row i is ``khop_round`` of agent i, its
    candidates' robot ids ``nbr_ids[indptr[i]:indptr[i+1]]`` and its z_j read from ``z_by_id``
    where ``heard_by_id`` (both indexed by robot id). Compiled: ``kernels.khop_among``."""
    f, i = (lambda a: np.ascontiguousarray(a, dtype=float)), (lambda a: np.ascontiguousarray(a, dtype=np.int64))
    ensure_compiled("khop_among")
    return kernels.khop_among(f(e), f(dcdp_self), f(z_self), i(indptr), i(nbr_ids), f(blocks), i(face_edge),
                              f(z_by_id), np.ascontiguousarray(heard_by_id, dtype=np.bool_))


def saturate(v, vmax: float | None) -> np.ndarray:
    """v scaled down to speed vmax if faster (direction kept); vmax None means no limit."""
    v = np.asarray(v, dtype=float)
    if vmax is None:
        return v
    speed = float(np.hypot(v[0], v[1]))
    return v * (vmax / speed) if speed > vmax else v


def saturate_rows(v, vmax: float | None) -> np.ndarray:
    """``saturate`` for each row of an (n, 2) array of velocities."""
    v = np.asarray(v, dtype=float)
    if vmax is None:
        return v.copy()
    speed = np.hypot(v[:, 0], v[:, 1])
    return v * np.where(speed > vmax, vmax / np.maximum(speed, 1e-300), 1.0)[:, None]


def jacobian(quantities: Sequence[LocalQuantities]) -> np.ndarray:
    """The stacked (2n, 2n) dc/dp from everyone's blocks (ids are indices into the list)."""
    n = len(quantities)
    J = np.zeros((2 * n, 2 * n))
    for i, q in enumerate(quantities):
        J[2 * i:2 * i + 2, 2 * i:2 * i + 2] = q.dcdp_self
        for j, block in q.dcdp.items():
            J[2 * i:2 * i + 2, 2 * j:2 * j + 2] = block
    return J


def tvd_c(quantities: Sequence[LocalQuantities], positions, kappa: float, max_cond: float = MAX_COND) -> np.ndarray:
    """Eq. 30 by one dense solve; (n, 2) velocities.

    Raises ``ZenswarmError`` when I - dc/dp is singular or its condition number exceeds
    ``max_cond`` (Corollary 1 only guarantees the inverse near a strongly convex CVT): no fallback
    is silently substituted; callers may switch to k-hop (eq. 39) explicitly.
    """
    p = np.asarray(positions, dtype=float)
    e = np.stack([tvd_d1_error(q, p[i], kappa) for i, q in enumerate(quantities)]).ravel()
    A = np.eye(len(e)) - jacobian(quantities)
    cond = np.linalg.cond(A)
    if not np.isfinite(cond) or cond > max_cond:
        raise ZenswarmError(f"tvd-c: I - dc/dp is singular or ill-conditioned (condition number {cond:.3g} "
                            f"> {max_cond:.3g}); use the k-hop law instead")
    return np.linalg.solve(A, e).reshape(-1, 2)


def tvd_c_guarded(J: np.ndarray, e: np.ndarray, sigma_guard: float = SIGMA_GUARD) -> tuple[np.ndarray, str]:
    """Eq. 30 that stays bounded where I - dc/dp is near singular; returns (velocity (2n,), mode).

    With I - J = U diag(s) V^T, TVD-C is v = V diag(1/s) U^T e. Where the smallest singular value
    is below ``sigma_guard`` the gains 1/s become s / sigma_guard^2 for s < sigma_guard (continuous
    at s = sigma_guard, zero at s = 0): the well-conditioned directions keep eq. 30 exactly and the
    weak ones, which no bounded velocity can correct, are damped, so |v| <= |e| / sigma_guard
    (mode "guarded"). A Jacobian that cannot be decomposed (not finite) runs TVD-D1 for that
    evaluation, v = e + J e (mode "fallback").
    """
    A = np.eye(len(e)) - J
    try:
        if not np.all(np.isfinite(A)):
            raise np.linalg.LinAlgError("not finite")
        U, s, Vt = np.linalg.svd(A)
    except np.linalg.LinAlgError:
        J0 = np.where(np.isfinite(J), J, 0.0)
        return e + J0 @ e, "fallback"
    if s[-1] >= sigma_guard:
        return Vt.T @ ((U.T @ e) / s), "tvd-c"
    gain = s / np.maximum(s, sigma_guard) ** 2
    return Vt.T @ (gain * (U.T @ e)), "guarded"


def first_vectors(law: str, s: Stacked, kappa: float) -> np.ndarray:
    """``lloyd`` / ``tvd_d1_error`` for every agent of ``s`` at once: kappa (c - p) for Lloyd, else
    e = dc/dt + kappa (c - p) (TVD-D1, k-hop, and the right-hand side of TVD-C)."""
    e = kappa * (s.centroid - s.positions)
    return e if law == "lloyd" else e + s.dcdt


def stacked_velocities(law: str, s: Stacked, kappa: float, hops: int = 2, vmax: float | None = None,
                       sigma_guard: float = SIGMA_GUARD) -> tuple[np.ndarray, str | None]:
    """Everyone's velocity from the stacked quantities, as ``velocities`` but without per-agent objects.

    Returns ((n, 2) velocities, mode): mode is one of ``LAW_MODES`` for TVD-C (guarded), None otherwise.
    """
    mode = None
    if law == "lloyd":
        v = first_vectors(law, s, kappa)
    elif law == "tvd-c":
        v, mode = tvd_c_guarded(s.jacobian(), first_vectors(law, s, kappa).ravel(), sigma_guard)
        v = v.reshape(-1, 2)
    elif law in ("tvd-d1", "khop"):
        rounds = 1 if law == "tvd-d1" else int(hops)
        if rounds < 1:
            raise ZenswarmError(f"khop: hops must be >= 1, got {hops}")
        ensure_compiled("khop_all")
        v = kernels.khop_all(first_vectors(law, s, kappa), s.dcdp_self, s.indptr, s.indices, s.blocks, s.face_edge,
                             rounds)
    else:
        raise ZenswarmError(f"unknown coverage law {law!r} (expected lloyd, tvd-c, tvd-d1 or khop)")
    return saturate_rows(v, vmax), mode


def velocities(law: str, quantities: Sequence[LocalQuantities], positions, kappa: float, hops: int = 2,
               vmax: float | None = None) -> np.ndarray:
    """Everyone's velocity under ``law`` (lloyd | tvd-c | tvd-d1 | khop), computed as the agents would."""
    p = np.asarray(positions, dtype=float)
    if law == "lloyd":
        v = np.stack([lloyd(q, p[i], kappa) for i, q in enumerate(quantities)])
    elif law == "tvd-c":
        e = np.stack([tvd_d1_error(q, p[i], kappa) for i, q in enumerate(quantities)]).ravel()
        v = tvd_c_guarded(jacobian(quantities), e)[0].reshape(-1, 2)
    elif law in ("tvd-d1", "khop"):
        rounds = 1 if law == "tvd-d1" else int(hops)
        if rounds < 1:
            raise ZenswarmError(f"khop: hops must be >= 1, got {hops}")
        e = [tvd_d1_error(q, p[i], kappa) for i, q in enumerate(quantities)]
        z = list(e)
        for _ in range(rounds):
            z = [khop_round(q, e[i], z[i], {j: z[j] for j in q.dcdp}) for i, q in enumerate(quantities)]
        v = np.stack(z)
    else:
        raise ZenswarmError(f"unknown coverage law {law!r} (expected lloyd, tvd-c, tvd-d1 or khop)")
    if vmax is not None:
        v = np.stack([saturate(x, vmax) for x in v])
    return v
