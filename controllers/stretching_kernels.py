"""Compiled loops of the stretching rows (:func:`controllers.stretching_rows.pair_rows` and
:func:`~controllers.stretching_rows.path_rows`).

A pair row is a handful of floating-point operations on a few dozen points, but written as NumPy
array expressions it took about 60 calls of 2-5 us each, and the most strained pairs of a cloth one
pass over 37 000 pairs plus a partial sort: 250-290 us (ropes) to 420-480 us (cloths) per controller
call, most of what ``dirigid`` cost beyond the paper's cone-only controller. Here the same operations
run as loops compiled by Numba, **in the same order as the NumPy expressions they replace**, so that
every number is the same bit for bit (``tests/test_stretching_kernels.py`` compares them with the
NumPy formulas):

- a distance is ``sqrt((dx^2 + dy^2) + dz^2)``, as ``scipy.spatial.distance.pdist`` and
  :func:`controllers.motion.vector_norms` sum the squares;
- a contraction over the 3 coordinates starts from 0 and adds the products in order, as
  ``np.einsum("rk,rkn->rn")`` and ``u @ point_motion_map(r)`` do, so that the zeros of the motion
  pattern keep their signs;
- a path's length is NumPy's pairwise sum (:func:`_pairwise_sum`);
- Numba compiles without fast-math: no reassociation and no fused multiply-adds.

The model's prediction is compiled too (:mod:`controllers.models.directional_kernels`), but not in
the order of the NumPy products it replaced: those were BLAS matmuls over the grippers, with fused
multiply-adds in orders not measured here, so it agrees with them to rounding. The obstacle
geometry's 3 x 3 frame changes were measured and are reproduced (:mod:`dirigid_suite.geometry._kernels`).

Compiled on first use and cached on disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def strain_top(coords: np.ndarray, inv_rho: np.ndarray, count: int):
    """Strains ``|p_i - p_j| / rho_ij`` of every pair ``i < j`` and the ``count`` largest.

    Args:
        coords: (3, P) [m], the points' coordinates by rows (contiguous: the inner loop vectorises).
        inv_rho: (P (P - 1) / 2,) ``1 / rho_ij`` [1/m], condensed (pdist) order.
        count: 1 <= count < number of pairs.

    Returns:
        ``(strain, top, unique)``: ``strain`` condensed (the numbers of ``pdist(points) * inv_rho``);
        ``top`` (count,) condensed indices of the ``count`` largest strains; ``unique`` False when
        that set is not determined by the values (a tie at the cut, or a point not finite), which
        leaves the choice to ``np.argpartition`` as before.
    """
    xs, ys, zs = coords[0], coords[1], coords[2]
    n = xs.size
    strain = np.empty(n * (n - 1) // 2)
    c = 0
    for i in range(n):
        xi, yi, zi = xs[i], ys[i], zs[i]
        m = n - 1 - i
        out, inv = strain[c : c + m], inv_rho[c : c + m]
        for k in range(m):
            dx, dy, dz = xi - xs[i + 1 + k], yi - ys[i + 1 + k], zi - zs[i + 1 + k]
            out[k] = math.sqrt((dx * dx + dy * dy) + dz * dz) * inv[k]
        c += m
    # The count + 1 largest, in decreasing order (ties in any order: only their values matter). With
    # finite points every strain is a number >= 0, so the first count + 1 of them fill the -inf places.
    best = np.full(count + 1, -np.inf)
    where = np.full(count + 1, -1)
    for c in range(strain.size):
        v = strain[c]
        if v > best[count]:
            k = count
            while k > 0 and v > best[k - 1]:
                best[k], where[k] = best[k - 1], where[k - 1]
                k -= 1
            best[k], where[k] = v, c
    unique = best[count - 1] > best[count]
    for v in coords.ravel():
        if not math.isfinite(v):
            unique = False
    return strain, where[:count].copy(), unique


@numba.njit(cache=True)
def merged_pairs(keys: np.ndarray, extra: np.ndarray, n: int) -> np.ndarray:
    """(R, 2) pairs ``(k // n, k % n)`` of the sorted union of ``keys`` (sorted, unique) and ``extra``."""
    more = extra.copy()
    for a in range(1, more.size):  # a handful: insertion sort
        key, b = more[a], a - 1
        while b >= 0 and more[b] > key:
            more[b + 1] = more[b]
            b -= 1
        more[b + 1] = key
    out = np.empty((keys.size + more.size, 2), np.int64)
    a = b = r = 0
    while a < keys.size or b < more.size:
        if b == more.size or (a < keys.size and keys[a] <= more[b]):
            key = keys[a]
            a += 1
        else:
            key = more[b]
            b += 1
        if r == 0 or key != out[r - 1, 0] * n + out[r - 1, 1]:
            out[r, 0], out[r, 1] = key // n, key % n
            r += 1
    return out[:r].copy()


@numba.njit(cache=True)
def _point_motion(p, points, gripper_pos, has_anchor, anchors, anchored, rest_geodesic, held, safe_rho, inv,
                  inv_sum, theta_static, w_r, nearest, any_held, held_theta, k_D, out):
    """:func:`controllers.stretching_rows.linear_motion` of point ``p`` into ``out`` (3, 6G), zeroed."""
    num_g = gripper_pos.shape[0]
    theta = np.empty(num_g)
    if has_anchor:
        rho_a = np.inf
        for a in anchored:
            if rest_geodesic[p, a] < rho_a:
                rho_a = rest_geodesic[p, a]
        inv_a = 1.0 / rho_a if rho_a != 0.0 else np.inf
        for g in range(num_g):
            t = inv[p, g] / (inv_sum[p] + inv_a)
            theta[g] = t if math.isfinite(t) else 0.0
        if anchors[p]:
            theta[:] = 0.0
        if any_held[p]:
            theta[:] = held_theta[p]
    else:
        theta[:] = theta_static[p]
    for g in range(num_g):
        q = nearest[p, g]
        dx, dy, dz = points[q, 0] - points[p, 0], points[q, 1] - points[p, 1], points[q, 2] - points[p, 2]
        d = math.sqrt((dx * dx + dy * dy) + dz * dz)
        beta = 1.0 if held[p, g] else min(1.0, d / safe_rho[p, g]) ** k_D
        scale = theta[g] * w_r[p, g]
        x = (points[p, 0] - gripper_pos[g, 0]) * scale
        y = (points[p, 1] - gripper_pos[g, 1]) * scale
        z = (points[p, 2] - gripper_pos[g, 2]) * scale
        trans = theta[g] * beta
        col = 6 * g
        out[0, col], out[1, col + 1], out[2, col + 2] = trans, trans, trans
        out[0, col + 4], out[0, col + 5] = z, -y
        out[1, col + 3], out[1, col + 5] = -z, x
        out[2, col + 3], out[2, col + 4] = y, -x


@numba.njit(cache=True)
def pair_row_values(points, gripper_pos, pairs, anchors, anchored, rest_geodesic, held, safe_rho, inv, inv_sum,
                    theta, w_r, nearest, any_held, held_theta, rho_near, spanned, k_D, pair_follow, kappa, gamma_t,
                    cap):
    """Rows ``a`` (R, 6G), right-hand sides (R,) and ``sum_g |a_g|`` (R,) of the pairs (R, 2).

    The per-point arrays are :func:`controllers.stretching_rows._motion_static`'s; ``anchors`` (P,)
    bool and ``anchored`` its indices; ``cap`` is ``pair_cap * d_max`` [m]. The formulas are
    ``pair_rows``'.
    """
    num_r, num_g = pairs.shape[0], gripper_pos.shape[0]
    n = 6 * num_g
    has_anchor = anchored.size > 0
    rows, rhs, block = np.empty((num_r, n)), np.empty(num_r), np.empty(num_r)
    d_i, d_j = np.empty((3, n)), np.empty((3, n))
    for r in range(num_r):
        i, j = pairs[r, 0], pairs[r, 1]
        d_i[:] = 0.0
        d_j[:] = 0.0
        _point_motion(i, points, gripper_pos, has_anchor, anchors, anchored, rest_geodesic, held, safe_rho, inv,
                      inv_sum, theta, w_r, nearest, any_held, held_theta, k_D, d_i)
        _point_motion(j, points, gripper_pos, has_anchor, anchors, anchored, rest_geodesic, held, safe_rho, inv,
                      inv_sum, theta, w_r, nearest, any_held, held_theta, k_D, d_j)
        vx, vy, vz = points[j, 0] - points[i, 0], points[j, 1] - points[i, 1], points[j, 2] - points[i, 2]
        length = math.sqrt((vx * vx + vy * vy) + vz * vz)
        safe = max(length, 1e-12)
        e0, e1, e2 = vx / safe, vy / safe, vz / safe
        # The end farther from every grasp lags by pair_follow (ties: i is the far end).
        far_i = rho_near[i] >= rho_near[j]
        lag = 1.0 if (spanned[i] and spanned[j]) else pair_follow
        w_j = 1.0 if far_i else lag
        w_i = lag if far_i else 1.0
        total = 0.0
        for g in range(num_g):
            sq = 0.0
            for c in range(6):
                col = 6 * g + c
                m0 = w_j * d_j[0, col] - w_i * d_i[0, col]
                m1 = w_j * d_j[1, col] - w_i * d_i[1, col]
                m2 = w_j * d_j[2, col] - w_i * d_i[2, col]
                a = -(((0.0 + e0 * m0) + e1 * m1) + e2 * m2)
                rows[r, col] = a
                sq = a * a if c == 0 else sq + a * a
            norm = math.sqrt(sq)
            total = norm if g == 0 else total + norm
        block[r] = total
        s = length / rest_geodesic[i, j]
        want, limit = ((kappa * length) * (s - gamma_t)) / s, cap * total
        rhs[r] = want if (want < limit or want != want) else limit
    return rows, rhs, block


@numba.njit(cache=True)
def _pairwise_block(a: np.ndarray, start: int, n: int) -> float:
    """NumPy's sum of ``a[start : start + n]``, ``n <= 128``: in order below 8, else 8 lanes."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r = a[start : start + 8].copy()
    i = 8
    while i < n - n % 8:
        for lane in range(8):
            r[lane] += a[start + i + lane]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for j in range(i, n):
        res += a[start + j]
    return res


@numba.njit(cache=True)
def _pairwise_sum(a: np.ndarray, start: int, n: int) -> float:
    """``a[start : start + n].sum()`` as NumPy adds a contiguous float64 array: blocks of at most 128
    (:func:`_pairwise_block`), halves (rounded down to a multiple of 8) added left + right. NumPy
    recurses; here an explicit stack does (a cached recursive Numba function crashes when loaded)."""
    if n <= 128:
        return _pairwise_block(a, start, n)
    starts, sizes = np.empty(64, np.int64), np.empty(64, np.int64)
    stages, lefts = np.zeros(64, np.int64), np.empty(64)
    depth, ret = 0, 0.0
    starts[0], sizes[0] = start, n
    while depth >= 0:
        s, m = starts[depth], sizes[depth]
        if m <= 128:
            ret = _pairwise_block(a, s, m)
            depth -= 1
            continue
        half = m // 2
        half -= half % 8
        if stages[depth] == 0:  # the left half first
            stages[depth] = 1
            depth += 1
            starts[depth], sizes[depth], stages[depth] = s, half, 0
        elif stages[depth] == 1:  # its sum kept, then the right half
            lefts[depth], stages[depth] = ret, 2
            depth += 1
            starts[depth], sizes[depth], stages[depth] = s + half, m - half, 0
        else:
            ret = lefts[depth] + ret
            depth -= 1
    return ret


@numba.njit(cache=True)
def _end_row(u0, u1, u2, point, origin, row, col):
    """``row[col : col + 6] = u @ point_motion_map(point - origin)``, the matmul's sums in order."""
    x, y, z = point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]
    # [I, -skew(lever)] by rows; the zeros as point_motion_map writes them.
    m = ((1.0, 0.0, 0.0, -0.0, z, -y), (0.0, 1.0, 0.0, -z, -0.0, x), (0.0, 0.0, 1.0, y, -x, -0.0))
    for c in range(6):
        row[col + c] = ((0.0 + u0 * m[0][c]) + u1 * m[1][c]) + u2 * m[2][c]


@numba.njit(cache=True)
def path_row(points, gripper_pos, path, g, k, rest_length, own_stretch, gamma, kappa, gamma_t, cap):
    """The path row of grippers ``g < k`` along ``path`` (its rest length ``rest_length`` [m]).

    Returns ``(ok, row (6G,), rhs)``; ``ok`` False (no row) for a path of fewer than two points or
    with an end segment shorter than 1e-12 m. ``own_stretch``: the path's own ``L / L_0`` is
    compared with ``gamma_t``, else ``gamma``. The formulas are ``path_rows``'.
    """
    m = path.size
    row = np.zeros(6 * gripper_pos.shape[0])
    if m < 2:
        return False, row, 0.0
    seg = np.empty((m - 1, 3))
    lengths = np.empty(m - 1)
    for a in range(m - 1):
        p, q = path[a], path[a + 1]
        for c in range(3):
            seg[a, c] = points[q, c] - points[p, c]
        lengths[a] = math.sqrt((seg[a, 0] * seg[a, 0] + seg[a, 1] * seg[a, 1]) + seg[a, 2] * seg[a, 2])
    first, last = lengths[0], lengths[m - 2]
    if first < 1e-12 or last < 1e-12:
        return False, row, 0.0
    length = _pairwise_sum(lengths, 0, m - 1)
    # Into the path, from each end.
    _end_row(seg[0, 0] / first, seg[0, 1] / first, seg[0, 2] / first, points[path[0]], gripper_pos[g], row, 6 * g)
    _end_row(-seg[m - 2, 0] / last, -seg[m - 2, 1] / last, -seg[m - 2, 2] / last, points[path[m - 1]],
             gripper_pos[k], row, 6 * k)
    stretch = length / rest_length if own_stretch else gamma
    want = kappa * length * (stretch - gamma_t) / stretch
    return True, row, (cap if cap < want else want)


PAIRS_OK, PAIRS_NONE, PAIRS_TIE = 0, 1, 2


@numba.njit(cache=True)
def pair_rows_all(points, gripper_pos, count, inv_rho, one_end_keys, pair_keys, distance, has_distance,
                  anchor_distance, free, rest_geodesic, held, safe_rho, inv, inv_sum, theta, w_r, nearest, any_held,
                  held_theta, rho_near, spanned, k_D, pair_follow, kappa, gamma_t, cap, off_keys, off_values,
                  observe_cap, drop_spanned):
    """:func:`controllers.stretching_rows.pair_rows` in one call: the pairs
    (:func:`controllers.stretching_rows.strained_pairs`), the anchors, :func:`pair_row_values`, the
    observer's corrections and the rows the grippers cannot change dropped.

    Args:
        count: the most strained pairs wanted; inv_rho, one_end_keys, pair_keys: the topology's
            (condensed ``1 / rho``, the keys ``i P + j`` of the one-end-grasped edges and of every pair).
        distance, has_distance: (P,) the points' obstacle distances [m] (unused without obstacles);
            anchor_distance, free: anchors are free points nearer than this.
        rest_geodesic ... cap: as :func:`pair_row_values`.
        off_keys, off_values: sorted keys ``i P + j`` and their corrections [m]; observe_cap:
            ``OBSERVE_CAP * d_max``.
        drop_spanned: no row for a pair whose both ends are ``spanned`` (a slack rope between two
            grippers).

    Returns:
        ``(status, rows, rhs, pairs)``: :data:`PAIRS_TIE` when the strain cut is a tie (or a point is
        not finite: the caller's NumPy path decides which pairs then), :data:`PAIRS_NONE` when there
        is no pair at all, else :data:`PAIRS_OK`.
    """
    num_p, n = points.shape[0], 6 * gripper_pos.shape[0]
    if count <= 0:
        extra = one_end_keys[:0].copy()
    elif count < inv_rho.size:
        _, most, unique = strain_top(np.ascontiguousarray(points.T), inv_rho, count)
        if not unique:
            return PAIRS_TIE, np.empty((0, n)), np.empty(0), np.empty((0, 2), np.int64)
        extra = np.empty(count, np.int64)
        for k in range(count):
            extra[k] = pair_keys[most[k]]
    else:
        extra = pair_keys.copy()
    pairs = merged_pairs(one_end_keys, extra, num_p)
    if pairs.shape[0] == 0:
        return PAIRS_NONE, np.empty((0, n)), np.empty(0), pairs
    anchors = np.zeros(num_p, np.bool_)
    if has_distance:
        for p in range(num_p):
            anchors[p] = distance[p] < anchor_distance and free[p]
    anchored = np.flatnonzero(anchors)
    rows, rhs, block = pair_row_values(points, gripper_pos, pairs, anchors, anchored, rest_geodesic, held, safe_rho,
                                       inv, inv_sum, theta, w_r, nearest, any_held, held_theta, rho_near, spanned,
                                       k_D, pair_follow, kappa, gamma_t, cap)
    if off_keys.size:
        for r in range(pairs.shape[0]):
            key = pairs[r, 0] * num_p + pairs[r, 1]
            at = np.searchsorted(off_keys, key)
            if at < off_keys.size and off_keys[at] == key and off_values[at] != 0.0:
                # Python's max(rhs, min(rhs + off, cap)), the same comparisons.
                raised, limit = rhs[r] + off_values[at], observe_cap * block[r]
                low = limit if limit < raised else raised
                if low > rhs[r]:
                    rhs[r] = low
    kept = 0
    for r in range(pairs.shape[0]):
        if drop_spanned and spanned[pairs[r, 0]] and spanned[pairs[r, 1]]:
            continue
        if block[r] > 1e-9:  # a pair the grippers cannot change gets no row
            if kept != r:
                rows[kept] = rows[r]
                rhs[kept], pairs[kept, 0], pairs[kept, 1] = rhs[r], pairs[r, 0], pairs[r, 1]
            kept += 1
    return PAIRS_OK, rows[:kept].copy(), rhs[:kept].copy(), pairs[:kept].copy()
