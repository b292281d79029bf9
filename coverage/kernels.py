r"""The compiled per-agent coverage step (numba, ``cache=True``): one implementation for every caller.

``agent_step`` does one agent's whole step from its own position and its neighbours' positions:

1. the Voronoi cell V_i ∩ D by half-plane clipping (nearest neighbour first, stopping at the first
   one farther than twice the cell's radius), each new edge labelled with its neighbour;
2. the area integrals of the analytic Gaussian mixture over a fan of the cell, hp-adaptively (a
   10 x 10 / 7 x 7 pair of collapsed Gauss-Legendre rules per triangle; a triangle whose pair
   differs by more than its share of ``tol`` is tried with a 14 x 14 / 12 x 12 pair, then split in
   four): mass, first and second moments about p_i, and the same of dphi/dt, giving m_i, c_i, H_i
   and dc_i/dt (eqs. 22, 25, 26, 36);
3. the line integrals along each shared face (12- and 8-point Gauss-Legendre, halving adaptively)
   giving the blocks dc_i/dp_j (33) and dc_i/dp_i (34, denominator ||p_k - p_i||).

``agents_among`` runs ``agent_step`` for every agent of a configuration (the offline simulation, the
TVD-C coordinator, the monitor) or for a host's agents among the positions it heard;
``khop_row`` is the laws' per-agent arithmetic (one exchange round of eq. 39), ``khop_all`` and
``khop_among`` the same for a whole configuration and for a host's agents. ``coverage.integrals``
and ``coverage.cells`` wrap these with their Python API, and ``coverage.compiled`` compiles them
once per machine. The arithmetic follows the numpy version it
replaced term by term (same integrands, same acceptance tests; the rules are p-refined before a
triangle is split), so both agree within the tolerance (to round-off from tol 1e-10 on);
tests/coverage_reference.py keeps that version as the independent reference.

The density travels as a (K, 9) array, one row per Gaussian at time t: mean x, y; the inverse
covariance a, b, c ([[a, b], [b, c]]); weight x normaliser; weight rate x normaliser; mean velocity
x, y. Status codes: 0 ok, 1 p_i outside the domain, 2 a neighbour at p_i, 3 the cell became empty.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: a piece whose error estimate is below this (relative to the scales) is accepted: round-off level
ROUNDOFF = 1e-15
#: at most this many halvings of a triangle or segment; beyond, the piece is kept and counted
MAX_LEVEL = 10
OK, OUTSIDE, COINCIDENT, EMPTY = 0, 1, 2, 3
#: a cell wider than this many of the narrowest Gaussian's sigmas starts with the high rule pair
WIDE = 3.5
#: scalar outputs of ``agent_step`` (indices into its ``scalars`` array)
MASS, CX, CY, DCDT_X, DCDT_Y, COST, MASS_RATE, FORCED, NVERTS, STATUS, BAD_NEIGHBOR = range(11)
N_SCALARS = 11
#: ``stable_argsort`` insertion-sorts runs this long before merging them
RUN = 8


@njit(cache=True)
def _density(x, y, dens, floor):
    """phi and dphi/dt at one point."""
    phi = floor
    rate = 0.0
    for k in range(dens.shape[0]):
        dx = x - dens[k, 0]
        dy = y - dens[k, 1]
        sx = dens[k, 2] * dx + dens[k, 3] * dy
        sy = dens[k, 3] * dx + dens[k, 4] * dy
        n = math.exp(-0.5 * (sx * dx + sy * dy))
        phi += dens[k, 5] * n
        rate += (dens[k, 6] + dens[k, 5] * (sx * dens[k, 7] + sy * dens[k, 8])) * n
    return phi, rate


@njit(cache=True)
def _phi(x, y, dens, floor):
    phi = floor
    for k in range(dens.shape[0]):
        dx = x - dens[k, 0]
        dy = y - dens[k, 1]
        phi += dens[k, 5] * math.exp(-0.5 * (dx * (dens[k, 2] * dx + dens[k, 3] * dy)
                                             + dy * (dens[k, 3] * dx + dens[k, 4] * dy)))
    return phi


@njit(cache=True)
def stable_argsort(keys):
    """``np.argsort(keys, kind="stable")`` written out (insertion sort of runs of ``RUN``, then bottom-up
    merges; NaN last, as numpy): numba's own argsort costs 1-2 s of compile in every kernel that clips
    a cell, this a fraction of that."""
    n = keys.shape[0]
    order = np.empty(n, np.int64)
    spare = np.empty(n, np.int64)
    for lo in range(0, n, RUN):
        for k in range(lo, min(lo + RUN, n)):   # entry k moves left past the keys it comes strictly before
            j = k
            while j > lo and _before(keys[k], keys[order[j - 1]]):
                order[j] = order[j - 1]
                j -= 1
            order[j] = k
    width = RUN
    while width < n:
        for lo in range(0, n, 2 * width):
            mid, hi = min(lo + width, n), min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):     # the left run's entry unless the right one's key comes strictly first
                if i < mid and (j >= hi or not _before(keys[order[j]], keys[order[i]])):
                    spare[k] = order[i]
                    i += 1
                else:
                    spare[k] = order[j]
                    j += 1
        order, spare = spare, order
        width *= 2
    return order


@njit(cache=True)
def _before(a, b):
    """Whether key a sorts strictly before key b (numpy's order: NaN after every number)."""
    return a < b or (b != b and a == a)


@njit(cache=True)
def _extent(pts, n):
    """The larger side of the bounding box of pts[:n] (n >= 1 finite points)."""
    x0 = x1 = pts[0, 0]
    y0 = y1 = pts[0, 1]
    for k in range(1, n):
        x0, x1 = min(x0, pts[k, 0]), max(x1, pts[k, 0])
        y0, y1 = min(y0, pts[k, 1]), max(y1, pts[k, 1])
    return max(x1 - x0, y1 - y0)


@njit(cache=True)
def _add(total, part):
    """total += part, in place (numba's array += compiles a ufunc loop for it)."""
    for c in range(total.shape[0]):
        total[c] += part[c]


@njit(cache=True)
def clip_cell(domain, p, nbrs, verts, labels):
    """Cell of p in the CCW convex ``domain`` clipped by the bisectors with ``nbrs`` (n, 2).

    Writes the vertices into ``verts`` (>= m + n + 1 rows; the first repeated after the last) and each edge's label (neighbour index, -1 on
    the domain boundary) into ``labels``; returns (vertex count, status, offending neighbour).
    """
    m = domain.shape[0]
    n = nbrs.shape[0]
    scale = _extent(domain, m)
    px, py = p[0], p[1]
    for k in range(m):   # inside test within 1e-9 of the domain's size (as core.geometry.inside_convex)
        ex = domain[(k + 1) % m, 0] - domain[k, 0]
        ey = domain[(k + 1) % m, 1] - domain[k, 1]
        if ex * (py - domain[k, 1]) - ey * (px - domain[k, 0]) < -1e-9 * scale * math.hypot(ex, ey):
            return 0, OUTSIDE, -1
    dist = np.empty(n)
    for k in range(n):
        dist[k] = math.hypot(nbrs[k, 0] - px, nbrs[k, 1] - py)
        if dist[k] <= 1e-12 * scale:
            return 0, COINCIDENT, k
    eps = 1e-14 * scale
    cap = verts.shape[0]
    vx, vy, lab = np.empty(cap), np.empty(cap), np.empty(cap, np.int64)
    wx, wy, wl = np.empty(cap), np.empty(cap), np.empty(cap, np.int64)
    s = np.empty(cap)
    nv = m
    radius = 0.0
    for k in range(m):
        vx[k], vy[k], lab[k] = domain[k, 0], domain[k, 1], -1
        radius = max(radius, math.hypot(vx[k] - px, vy[k] - py))
    for k in stable_argsort(dist):
        if dist[k] > 2.0 * radius + eps:
            break
        dx, dy = nbrs[k, 0] - px, nbrs[k, 1] - py
        nx, ny = dx / dist[k], dy / dist[k]
        offset = nx * (px + 0.5 * dx) + ny * (py + 0.5 * dy)
        smax = -np.inf
        for v in range(nv):
            s[v] = nx * vx[v] + ny * vy[v] - offset
            smax = max(smax, s[v])
        if smax <= eps:
            continue
        nw = 0
        for v in range(nv):     # Sutherland-Hodgman: edge v runs vertex v -> v + 1
            u = (v + 1) % nv
            a_in, b_in = s[v] <= eps, s[u] <= eps
            if a_in:
                wx[nw], wy[nw], wl[nw] = vx[v], vy[v], lab[v]
                nw += 1
            if a_in != b_in:
                t = s[v] / (s[v] - s[u])
                wx[nw] = vx[v] + t * (vx[u] - vx[v])
                wy[nw] = vy[v] + t * (vy[u] - vy[v])
                wl[nw] = k if a_in else lab[v]
                nw += 1
        nv = 0      # drop zero-length edges (an intersection on an existing vertex); the later label wins
        for v in range(nw):
            u = (v + 1) % nw
            if abs(wx[v] - wx[u]) + abs(wy[v] - wy[u]) <= eps:
                continue
            vx[nv], vy[nv], lab[nv] = wx[v], wy[v], wl[v]
            nv += 1
        if nv < 3:
            return nv, EMPTY, k
        radius = 0.0
        for v in range(nv):
            radius = max(radius, math.hypot(vx[v] - px, vy[v] - py))
    for v in range(nv):
        verts[v, 0], verts[v, 1], labels[v] = vx[v], vy[v], lab[v]
    verts[nv, 0], verts[nv, 1] = vx[0], vy[0]     # closed: edge e is verts[e:e + 2]
    return nv, OK, -1


@njit(cache=True)
def _triangle(ax, ay, bx, by, cx, cy, px, py, dens, floor, rule, hi, lo, n_hi):
    """Both collapsed rules (``rule`` rows xi, eta, w; the first ``n_hi`` the high rule) of the 7 area
    integrands phi (1, r, |r|^2) and dphi/dt (1, r), r = q - p, into ``hi`` and ``lo``."""
    e1x, e1y, e2x, e2y = bx - ax, by - ay, cx - ax, cy - ay
    jac = abs(e1x * e2y - e1y * e2x)
    hi[:] = 0.0
    lo[:] = 0.0
    for j in range(rule.shape[0]):
        qx = ax + rule[j, 0] * e1x + rule[j, 1] * e2x
        qy = ay + rule[j, 0] * e1y + rule[j, 1] * e2y
        phi, rate = _density(qx, qy, dens, floor)
        w = jac * rule[j, 2]
        rx, ry = qx - px, qy - py
        acc = hi if j < n_hi else lo
        acc[0] += w * phi
        acc[1] += w * phi * rx
        acc[2] += w * phi * ry
        acc[3] += w * phi * (rx * rx + ry * ry)
        acc[4] += w * rate
        acc[5] += w * rate * rx
        acc[6] += w * rate * ry
    return 0.5 * jac


@njit(cache=True)
def area_integrals(verts, nv, px, py, dens, floor, rule, n_hi, rule2, n_hi2, tol, total):
    """hp-adaptive integrals of the 7 area integrands over the fan of the cell; returns forced pieces.

    A triangle is accepted when max_k |high_k - low_k| / scale_k <= max(tol |T| / |V|, ROUNDOFF),
    the scales (m, m L, m L, m L^2, m, m L, m L; L the cell's size) taken from the first pass. A
    triangle that ``rule`` does not resolve is tried with the higher ``rule2``, and split in four
    only if that fails too (small cells pass with the cheap pair; cells wide against the Gaussians
    need the high one, and splitting them instead costs more points).
    """
    size = _extent(verts, nv)
    # a cell wide against the narrowest Gaussian starts with the high pair (the cheap one would fail)
    wide = size * size * _max_precision(dens) > WIDE * WIDE
    first_rule, first_n = (rule2, n_hi2) if wide else (rule, n_hi)
    nfan = nv - 2
    first_hi = np.empty((nfan, 7))
    first_lo = np.empty((nfan, 7))
    areas = np.empty(nfan)
    est = np.empty(7)       # not np.zeros: one more allocator to compile
    est[:] = 0.0
    for t in range(nfan):
        areas[t] = _triangle(verts[0, 0], verts[0, 1], verts[t + 1, 0], verts[t + 1, 1], verts[t + 2, 0],
                             verts[t + 2, 1], px, py, dens, floor, first_rule, first_hi[t], first_lo[t], first_n)
        _add(est, first_hi[t])
    area_total = 0.0
    for t in range(nfan):
        area_total += areas[t]
    m = abs(est[0])
    scales = np.empty(7)
    scales[0], scales[1], scales[2], scales[3] = m, m * size, m * size, m * size * size
    scales[4], scales[5], scales[6] = m, m * size, m * size
    for c in range(7):
        scales[c] = max(scales[c], 1e-300)
    total[:] = 0.0
    forced = 0
    cap = 3 * MAX_LEVEL + 4
    stack = np.empty((cap, 6))
    depth = np.empty(cap, np.int64)
    hi = np.empty(7)
    lo = np.empty(7)
    for t in range(nfan):
        if _error(first_hi[t], first_lo[t], scales) <= max(tol * areas[t] / area_total, ROUNDOFF):
            _add(total, first_hi[t])
            continue
        stack[0, 0], stack[0, 1], stack[0, 2] = verts[0, 0], verts[0, 1], verts[t + 1, 0]
        stack[0, 3], stack[0, 4], stack[0, 5] = verts[t + 1, 1], verts[t + 2, 0], verts[t + 2, 1]
        if wide:            # the high pair has failed already: split (int64, not literal 0 and 1: one signature)
            top = _push_children(stack, depth, np.int64(0), stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3],
                                 stack[0, 4], stack[0, 5], np.int64(1))
        else:
            depth[0] = -1   # the cheap pair has failed on this one already: try the high pair
            top = 1
        while top > 0:      # depth first: at most 3 pending siblings per level
            top -= 1
            ax, ay, bx, by = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
            cx, cy, level = stack[top, 4], stack[top, 5], depth[top]
            if level >= 0:
                area = _triangle(ax, ay, bx, by, cx, cy, px, py, dens, floor, rule, hi, lo, n_hi)
                if _error(hi, lo, scales) <= max(tol * area / area_total, ROUNDOFF):
                    _add(total, hi)
                    continue
            level = max(level, 0)
            area = _triangle(ax, ay, bx, by, cx, cy, px, py, dens, floor, rule2, hi, lo, n_hi2)
            bound = max(tol * area / area_total, ROUNDOFF)
            err = _error(hi, lo, scales)
            if err <= bound or level >= MAX_LEVEL:
                forced += err > bound
                _add(total, hi)
            else:
                top = _push_children(stack, depth, top, ax, ay, bx, by, cx, cy, level + 1)
    return forced


@njit(cache=True)
def _max_precision(dens):
    """The largest eigenvalue of any component's inverse covariance: 1 / (narrowest sigma)^2."""
    out = 0.0
    for k in range(dens.shape[0]):
        a, b, c = dens[k, 2], dens[k, 3], dens[k, 4]
        out = max(out, 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b))
    return out


@njit(cache=True)
def _error(hi, lo, scales):
    err = 0.0
    for k in range(hi.shape[0]):
        err = max(err, abs(hi[k] - lo[k]) / scales[k])
    return err


@njit(cache=True)
def _push_children(stack, depth, top, ax, ay, bx, by, cx, cy, level):
    """The four midpoint children of triangle abc onto the stack; returns the new top."""
    abx, aby = 0.5 * (ax + bx), 0.5 * (ay + by)
    bcx, bcy = 0.5 * (bx + cx), 0.5 * (by + cy)
    cax, cay = 0.5 * (cx + ax), 0.5 * (cy + ay)
    kids = ((ax, ay, abx, aby, cax, cay), (abx, aby, bx, by, bcx, bcy),
            (cax, cay, bcx, bcy, cx, cy), (abx, aby, bcx, bcy, cax, cay))
    for kid in kids:
        for c in range(6):
            stack[top, c] = kid[c]
        depth[top] = level
        top += 1
    return top


@njit(cache=True)
def _segment(ax, ay, bx, by, cx, cy, px, py, dens, floor, rule, hi, lo, n_hi):
    """Both Gauss-Legendre rules (``rule`` rows x, w on [0, 1]) of the 6 face integrands phi u and
    phi u w^T (u = q - c, w = q - p) along a -> b, by arc length."""
    dx, dy = bx - ax, by - ay
    length = math.hypot(dx, dy)
    hi[:] = 0.0
    lo[:] = 0.0
    for j in range(rule.shape[0]):
        qx, qy = ax + rule[j, 0] * dx, ay + rule[j, 0] * dy
        f = length * rule[j, 1] * _phi(qx, qy, dens, floor)
        ux, uy, wx, wy = qx - cx, qy - cy, qx - px, qy - py
        acc = hi if j < n_hi else lo
        acc[0] += f * ux
        acc[1] += f * uy
        acc[2] += f * ux * wx
        acc[3] += f * ux * wy
        acc[4] += f * uy * wx
        acc[5] += f * uy * wy


@njit(cache=True)
def face_integrals(ax, ay, bx, by, cx, cy, px, py, dens, floor, rule, n_hi, tol, scales, total):
    """Adaptive line integrals of the face integrands along one face; returns forced pieces.

    A piece of relative length r is accepted when max_k |high_k - low_k| / scales_k <= max(tol r, ROUNDOFF).
    """
    cap = MAX_LEVEL + 2
    stack = np.empty((cap, 4))
    depth = np.empty(cap, np.int64)
    hi = np.empty(6)
    lo = np.empty(6)
    total[:] = 0.0
    forced = 0
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = ax, ay, bx, by
    depth[0] = 0
    top = 1
    while top > 0:
        top -= 1
        x0, y0, x1, y1, level = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3], depth[top]
        _segment(x0, y0, x1, y1, cx, cy, px, py, dens, floor, rule, hi, lo, n_hi)
        bound = max(tol * 0.5 ** level, ROUNDOFF)
        err = _error(hi, lo, scales)
        if err <= bound or level >= MAX_LEVEL:
            forced += err > bound
            _add(total, hi)
            continue
        mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = mx, my, x1, y1
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = x0, y0, mx, my
        depth[top] = depth[top + 1] = level + 1
        top += 2
    return forced


@njit(cache=True)
def agent_step(domain, p, nbrs, dens, floor, tri_rule, tri_hi, tri_rule2, tri_hi2, seg_rule, seg_hi, tol,
               verts, labels, scalars, dcdp_self, blocks, face_edge):
    """One agent's cell, integrals, dc/dt and dc/dp blocks (module docstring); fills the outputs.

    ``verts`` (m + n + 1, 2) and ``labels`` get the cell (closed: the first vertex repeated after the last), ``scalars`` (N_SCALARS,) the named scalars,
    ``blocks[j]`` (n, 2, 2) dc_i/dp_j for neighbour index j (zero unless it shares a face), and
    ``face_edge[j]`` the cell edge shared with neighbour j (-1: none; faces shorter than 1e-12 of the
    domain's size do not count).
    """
    scalars[:] = 0.0
    dcdp_self[:] = 0.0
    blocks[:] = 0.0
    face_edge[:] = -1
    nv, status, bad = clip_cell(domain, p, nbrs, verts, labels)
    scalars[NVERTS], scalars[STATUS], scalars[BAD_NEIGHBOR] = nv, status, bad
    if status != OK:
        return status
    px, py = p[0], p[1]
    tot = np.empty(7)
    forced = area_integrals(verts, nv, px, py, dens, floor, tri_rule, tri_hi, tri_rule2, tri_hi2, tol, tot)
    m = tot[0]
    cx, cy = px + tot[1] / m, py + tot[2] / m
    scalars[MASS], scalars[CX], scalars[CY] = m, cx, cy
    scalars[DCDT_X] = (tot[5] - (cx - px) * tot[4]) / m
    scalars[DCDT_Y] = (tot[6] - (cy - py) * tot[4]) / m
    scalars[COST], scalars[MASS_RATE] = tot[3], tot[4]
    scale = _extent(domain, domain.shape[0])
    g = np.empty(6)
    scales = np.empty(6)
    for e in range(nv):
        j = labels[e]
        if j < 0:
            continue
        u = (e + 1) % nv
        ax, ay, bx, by = verts[e, 0], verts[e, 1], verts[u, 0], verts[u, 1]
        if math.hypot(bx - ax, by - ay) <= 1e-12 * scale:
            continue
        face_edge[j] = e
        dx, dy = nbrs[j, 0] - px, nbrs[j, 1] - py
        d = math.hypot(dx, dy)
        scales[0] = scales[1] = max(m, 1e-300)
        scales[2] = scales[3] = scales[4] = scales[5] = max(m * d, 1e-300)
        forced += face_integrals(ax, ay, bx, by, cx, cy, px, py, dens, floor, seg_rule, seg_hi, tol, scales, g)
        md = m * d
        # G = ∫ phi (q - c)(q - p_i)^T; dc_i/dp_i += G / (m d); dc_i/dp_j = -(G - ∫ phi (q - c) (p_j - p_i)^T) / (m d)
        dcdp_self[0, 0] += g[2] / md
        dcdp_self[0, 1] += g[3] / md
        dcdp_self[1, 0] += g[4] / md
        dcdp_self[1, 1] += g[5] / md
        blocks[j, 0, 0] = -(g[2] - g[0] * dx) / md
        blocks[j, 0, 1] = -(g[3] - g[0] * dy) / md
        blocks[j, 1, 0] = -(g[4] - g[1] * dx) / md
        blocks[j, 1, 1] = -(g[5] - g[1] * dy) / md
    scalars[FORCED] = forced
    return OK


@njit(cache=True)
def agents_among(domain, centers, points, indptr, indices, dens, floor, tri_rule, tri_hi, tri_rule2, tri_hi2,
                 seg_rule, seg_hi, tol, verts, nverts, scalars, dcdp_self, blocks, face_edge):
    """``agent_step`` for every agent i at centers[i] with the candidate neighbours
    points[indices[indptr[i]:indptr[i+1]]] (a host's agents among the positions it heard).

    Per-agent outputs are stacked: verts (n, vmax, 2), nverts (n,), scalars (n, N_SCALARS),
    dcdp_self (n, 2, 2); per-candidate ones follow the candidate list: blocks (nnz, 2, 2), face_edge
    (nnz,). An agent whose status is not OK (scalars[i, STATUS]) does not stop the others.
    """
    for i in range(centers.shape[0]):
        lo, hi = indptr[i], indptr[i + 1]
        nbrs = np.empty((hi - lo, 2))
        for c in range(hi - lo):
            nbrs[c, 0], nbrs[c, 1] = points[indices[lo + c], 0], points[indices[lo + c], 1]
        labels = np.empty(verts.shape[1], np.int64)
        agent_step(domain, centers[i], nbrs, dens, floor, tri_rule, tri_hi, tri_rule2, tri_hi2, seg_rule, seg_hi, tol,
                   verts[i], labels, scalars[i], dcdp_self[i], blocks[lo:hi], face_edge[lo:hi])
        nverts[i] = int(scalars[i, NVERTS])


@njit(cache=True)
def khop_row(e_i, self_block, z_self, nbr_blocks, z_nbrs, heard):
    """One exchange round of agent i (eq. 39, Horner step): e_i + dc_i/dp_i z_i + sum_j dc_i/dp_j z_j
    over the neighbours heard (``heard[j]``); unheard neighbours' terms are left out."""
    out = np.empty(2)
    for a in range(2):
        out[a] = e_i[a] + self_block[a, 0] * z_self[0] + self_block[a, 1] * z_self[1]
        for j in range(nbr_blocks.shape[0]):
            if heard[j]:
                out[a] += nbr_blocks[j, a, 0] * z_nbrs[j, 0] + nbr_blocks[j, a, 1] * z_nbrs[j, 1]
    return out


@njit(cache=True)
def khop_all(e, dcdp_self, indptr, indices, blocks, face_edge, rounds):
    """``rounds`` exchange rounds for every agent at once: z_0 = e, z_{r+1} = e + (dc/dp) z_r."""
    n = e.shape[0]
    z = e.copy()
    for _ in range(rounds):
        new = np.empty_like(z)
        for i in range(n):
            lo, hi = indptr[i], indptr[i + 1]
            zn = np.empty((hi - lo, 2))
            heard = np.empty(hi - lo, np.bool_)
            for c in range(hi - lo):
                zn[c, 0], zn[c, 1] = z[indices[lo + c], 0], z[indices[lo + c], 1]
                heard[c] = face_edge[lo + c] >= 0
            new[i] = khop_row(e[i], dcdp_self[i], z[i], blocks[lo:hi], zn, heard)
        z = new
    return z


@njit(cache=True)
def khop_among(e, dcdp_self, z_self, indptr, nbr_ids, blocks, face_edge, z_by_id, heard_by_id):
    """One exchange round for each of a host's agents: e_i + dc_i/dp_i z_i + sum_j dc_i/dp_j z_j over
    its face neighbours j heard this round (``z_by_id``/``heard_by_id`` are indexed by robot id)."""
    out = np.empty((e.shape[0], 2))     # e is (K, 2) float; np.empty_like is one more allocator to compile
    for i in range(e.shape[0]):
        for a in range(2):
            v = e[i, a] + dcdp_self[i, a, 0] * z_self[i, 0] + dcdp_self[i, a, 1] * z_self[i, 1]
            for c in range(indptr[i], indptr[i + 1]):
                j = nbr_ids[c]
                if face_edge[c] >= 0 and heard_by_id[j]:
                    v += blocks[c, a, 0] * z_by_id[j, 0] + blocks[c, a, 1] * z_by_id[j, 1]
            out[i, a] = v
    return out
