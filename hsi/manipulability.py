r"""Multi-agent manipulability (report §2.1, eqs. 1, 3, 4) and where the operator should push.

Manipulability is the ratio of follower to leader squared speed, eq. 1, M = ||x_f'||^2 / ||x_l'||^2
(the report's sentence says "leaders' and followers'" the other way round; the formula is the one
meant). It depends on the followers' law; the rigid-link approximation (every edge length kept
exactly, R x' = 0) removes that dependence: x_f' = J x_l' with J = -R_f^+ R_l (eq. 3) and

    M~(x, x_l', G) = x_l'^T J^T J x_l' / ||x_l'||^2                                  (eq. 4)

so M~ is a Rayleigh quotient of J^T J: it lies between the extreme eigenvalues of J^T J, reached
along their eigenvectors (``push_directions``). With one leader, R_l = -R_f (1 ⊗ I_d) (translations
do not change lengths), so J x_l' = R_f^+ R_f (1 ⊗ x_l') is a projection of the "everyone moves like
the leader" velocity and 0 <= M~ <= N_f.

What the pseudoinverse means (checked numerically, not said in the report): among all follower
velocities that keep every length, J x_l' is the one of least norm. For a rigid team the others
add a rotation about the leader, so M~ = N_f only when the leader pushes along the line from
itself to the followers' centroid (then the least-norm response is the pure translation); pushed
sideways, the least-norm response is a translation plus a swing that trails the team behind the
leader, and M~ < N_f. The gradient distance-keeping law (``followers.py``) picks exactly this
least-norm response once its transient has settled, so M~ is then the exact index of eq. 1.

    >>> import numpy as np
    >>> x = [[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]]              # a rigid triangle, leader 2 on top
    >>> round(approximate(x, [(0, 1), (1, 2), (0, 2)], [2], [0.0, -1.0]), 9)   # towards the others
    2.0
    >>> round(approximate(x, [(0, 1), (1, 2), (0, 2)], [2], [1.0, 0.0]), 4)    # sideways
    0.5618
    >>> x = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]              # a chain 0-1-2 pulled by 2
    >>> approximate(x, [(0, 1), (1, 2)], [2], [0.0, 1.0])     # sideways: the chain just swings
    0.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi.rigidity import as_leaders, as_positions, followers_of, rigidity_matrix, split


def jacobian(x, edges, leaders) -> np.ndarray:
    """J(x, G) = -R_f^+ R_l, shape (N_f d, N_l d): follower velocities per unit leader velocity (eq. 3)."""
    x = as_positions(x)
    n, d = x.shape
    r_f, r_l = split(rigidity_matrix(x, edges), n, d, as_leaders(leaders, n))
    return -np.linalg.pinv(r_f, rcond=1e-10) @ r_l


def _leader_velocity(v, size: int) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1)
    if v.size != size:
        raise ZenswarmError(f"leader velocity must have {size} components (N_l * d), got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ZenswarmError("leader velocity must be finite")
    if not np.any(v):
        raise ZenswarmError("leader velocity is zero: manipulability (eq. 4) is a ratio and needs a motion")
    return v


def approximate_from_jacobian(j: np.ndarray, v_l) -> float:
    """Eq. 4 from a precomputed J: v^T J^T J v / ||v||^2."""
    v = _leader_velocity(v_l, j.shape[1])
    return float(np.sum((j @ v) ** 2) / np.sum(v**2))


def approximate(x, edges, leaders, v_l) -> float:
    """M~(x, x_l', G), eq. 4; ``v_l`` stacks the leaders' velocities (N_l d numbers)."""
    return approximate_from_jacobian(jacobian(x, edges, leaders), v_l)


def exact_ratio(v_f, v_l) -> float:
    """M = ||x_f'||^2 / ||x_l'||^2 (eq. 1) for velocities produced by some follower law."""
    v_f = np.asarray(v_f, dtype=float).reshape(-1)
    v_l = _leader_velocity(v_l, np.asarray(v_l).size)
    return float(np.sum(v_f**2) / np.sum(v_l**2))


@dataclass(frozen=True)
class PushDirections:
    """Extreme values of M~ over leader input directions and the unit directions that reach them."""

    best: np.ndarray        # unit leader velocity maximising M~ (eigenvector of J^T J, largest eigenvalue)
    worst: np.ndarray       # unit leader velocity minimising M~
    m_max: float
    m_min: float


def _canonical_sign(v: np.ndarray) -> np.ndarray:
    k = int(np.argmax(np.abs(v) > 1e-12))
    return v if v[k] >= 0 else -v


def push_directions(j: np.ndarray) -> PushDirections:
    """Eigen-directions of J^T J: M~ in [m_min, m_max] for every leader input (Rayleigh quotient).

    A direction and its opposite give the same M~; the sign is fixed so the first non-zero
    component is positive.
    """
    w, vecs = np.linalg.eigh(j.T @ j)
    return PushDirections(best=_canonical_sign(vecs[:, -1]), worst=_canonical_sign(vecs[:, 0]),
                          m_max=float(max(w[-1], 0.0)), m_min=float(max(w[0], 0.0)))


def bounds(x, edges, leaders) -> tuple[float, float]:
    """(min, max) of M~ over all leader inputs at configuration x; within [0, N_f] for one leader."""
    d = push_directions(jacobian(x, edges, leaders))
    return d.m_min, d.m_max


def follower_count(n: int, leaders) -> int:
    return len(followers_of(n, as_leaders(leaders, n)))
