r"""Distributed distance keeping for the followers, and the leader-follower team as a pure step.

Follower i knows only its own position and its neighbours' and moves down the gradient of
sum_j (||x_i - x_j||^2 - d_ij^2)^2 / 4:

    x_i' = -k sum_{j in N(i)} (||x_i - x_j||^2 - d_ij^2) (x_i - x_j)

Stacked over the followers this is x_f' = -k R_f^T e (e the squared-length errors), so the
followers' velocity always lies in the row space of R_f. Once the transient has settled, R_f x_f'
= -R_l x_l' and the only such velocity in that row space is -R_f^+ R_l x_l' = J x_l': this law
realises exactly the rigid-link response that M~ (eq. 4) assumes (tests/test_hsi_manipulability.py
checks M~ against the simulated ratio of eq. 1).

    >>> import numpy as np
    >>> keep_distances([0.0, 0.0], {1: [2.0, 0.0]}, {1: 1.0}, gain=1.0)   # too far: move closer
    array([6., 0.])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def keep_distances(p_i, neighbours: Mapping[int, Sequence[float]], desired: Mapping[int, float],
                   gain: float, vmax: float | None = None) -> np.ndarray:
    """One follower's velocity from its neighbours' positions (missing neighbours are skipped)."""
    p_i = np.asarray(p_i, dtype=float)
    v = np.zeros_like(p_i)
    for j, p_j in neighbours.items():
        if j not in desired:
            continue
        diff = p_i - np.asarray(p_j, dtype=float)
        v -= gain * (float(diff @ diff) - desired[j] ** 2) * diff
    speed = float(np.linalg.norm(v))
    if vmax is not None and speed > vmax:
        v *= vmax / speed
    return v


def desired_lengths(x, edges) -> dict[tuple[int, int], float]:
    """Edge lengths of a configuration, both orientations: the formation to keep."""
    x = np.asarray(x, dtype=float)
    out = {}
    for i, j in edges:
        length = float(np.linalg.norm(x[i] - x[j]))
        out[(i, j)] = out[(j, i)] = length
    return out


def neighbour_table(edges, lengths: Mapping[tuple[int, int], float], i: int) -> dict[int, float]:
    """Agent i's view of ``lengths``: {neighbour: desired distance}."""
    return {b: lengths[(a, b)] for a, b in ((a, b) for e in edges for a, b in (e, e[::-1])) if a == i}


def team_velocity(x, edges, lengths, leaders: Sequence[int], v_leaders, gain: float,
                  vmax: float | None = None) -> np.ndarray:
    """(N, d) velocities: leaders move as commanded, followers keep distances (centralised view of
    the same per-agent law, for simulation and tests)."""
    x = np.asarray(x, dtype=float)
    v = np.zeros_like(x)
    v_leaders = np.asarray(v_leaders, dtype=float).reshape(len(leaders), x.shape[1])
    for k, leader in enumerate(leaders):
        v[leader] = v_leaders[k]
    for i in range(x.shape[0]):
        if i in leaders:
            continue
        table = neighbour_table(edges, lengths, i)
        v[i] = keep_distances(x[i], {j: x[j] for j in table}, table, gain, vmax)
    return v


def settled_ratio(x, edges, leaders: Sequence[int], v_leaders, gain: float, settle_s: float = 0.5):
    """Eq. 1 measured on this law: run the team with the leaders at constant velocity for
    ``settle_s`` seconds (stiff integrator), then return (M exact at that instant, positions then)."""
    from scipy.integrate import solve_ivp

    x = np.asarray(x, dtype=float)
    n, d = x.shape
    lengths = desired_lengths(x, edges)
    rhs = lambda t, y: team_velocity(y.reshape(n, d), edges, lengths, leaders, v_leaders, gain).reshape(-1)  # noqa: E731
    y = solve_ivp(rhs, (0.0, settle_s), x.reshape(-1), method="LSODA", rtol=1e-9, atol=1e-12).y[:, -1]
    x_t = y.reshape(n, d)
    v = team_velocity(x_t, edges, lengths, leaders, v_leaders, gain)
    followers = [i for i in range(n) if i not in set(leaders)]
    v_l = np.asarray(v_leaders, dtype=float).reshape(-1)
    return float(np.sum(v[followers] ** 2) / np.sum(v_l**2)), x_t
