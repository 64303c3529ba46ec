"""Neighbour search: numba cell lists, CSR pair lists, a Verlet skin so lists are rebuilt only when needed.

A candidate list is built with cutoff ``re_max + skin`` by binning particles into cells at least
that size (a dense grid with a counting sort; a binary search on the sorted cell keys when a
particle far away would make the grid huge); in 2D into cells half that size, whose stencil is five
runs of consecutive cells, the rows filled in ascending order without a sort. Until some particle
has moved more than ``skin / 2`` since that build, the pairs of any radius ``re <= re_max`` are the
candidates closer than ``re``: filtering is one pass over the candidates, rebuilding is one pass
over the cells.

Periodic axes (``period[a] > 0``, the box [origin, origin + period)) wrap the cells around and
use the minimum-image distance, so positions need not be wrapped for the search to be right.
"""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _cell_of(xa, lo, size, dim, periodic):
    c = int(np.floor((xa - lo) / size))
    if periodic:
        c = c % dim
    return c


@nb.njit(cache=True)
def _cell_keys(x, lo, size, dims, period):
    n, d = x.shape
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = 0
        for a in range(d):
            k = k * dims[a] + _cell_of(x[i, a], lo[a], size[a], dims[a], period[a] > 0.0)
        keys[i] = k
    return keys


@nb.njit(cache=True)
def _cell_range(key, sorted_keys, cell_start, dense):
    if dense:
        return cell_start[key], cell_start[key + 1]
    return (np.searchsorted(sorted_keys, key, side="left"), np.searchsorted(sorted_keys, key, side="right"))


@nb.njit(cache=True)
def _image(dx, period):
    """The minimum-image component of a separation along an axis of the given period (0: none)."""
    if period > 0.0:
        return dx - period * np.floor(dx / period + 0.5)
    return dx


@nb.njit(cache=True, parallel=True)
def _sort_rows(indptr, indices):
    """Sort each CSR row's column indices in place (so every pair list, and every matrix assembled
    from one, has its columns in ascending order)."""
    for i in nb.prange(indptr.shape[0] - 1):
        indices[indptr[i]:indptr[i + 1]].sort()


@nb.njit(cache=True)
def _empty_pairs(indptr):
    """Uninitialised (indices, r) for the pairs of the CSR row pointer indptr."""
    m = indptr[indptr.shape[0] - 1]
    return np.empty(m, dtype=np.int64), np.empty(m)


# A pair list holds (indptr, indices, r): the separations x_j - x_i are not stored but formed again
# by the kernels that need them (mpsph.pairwise.separation, the same numbers): writing them was two
# thirds of the filter's time. On the flagship's 3,256 particles, one thread, medians of 9 rounds:
# the 4.1 l0 filter 0.81 of the time with (indices, r) against (indices, rij, r), the two cuts to 3.1
# and 2.1 l0 0.65 (0.53 in one pass, _cut_two); a divergence forming x_j - x_i from the positions
# took 1.01 of the time of one reading them (docs/performance.md, item 40).
#
# The pair loops here and in every kernel over pair lists index with unsigned integers: a row's range
# as range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])) and a neighbour as np.uint64(indices[k]).
# numba wraps a negative signed index around (a compare and a select at every access), which it cannot
# rule out for a range read from indptr; an unsigned index is a plain load. The filters and cuts keep
# their write positions unsigned too. The same results to the bit in 0.39-0.76 of the time (the
# flagship's pairs at t = 0.3 s, one thread: this filter 0.65, the cuts 0.55, the divergence 0.64, the
# gradients 0.60-0.75; docs/performance.md, item 41). Arithmetic mixing a uint64 with a signed integer
# gives a float in numba (so pos += np.uint64(1)): these indices are only used to index.
@nb.njit(cache=True, parallel=True)
def _filter(x, re, cand_ptr, cand_idx, period):
    """Pairs closer than re among the candidates: CSR (indptr, indices, r), r = |x_j - x_i| (minimum
    image); rows keep the candidates' (ascending) order. The squared distance of each candidate is
    computed once, in the counting pass, and kept for the filling one."""
    n, d = x.shape
    re2 = re * re
    r2c = np.empty(cand_idx.shape[0])
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        cnt = 0
        for k in range(np.uint64(cand_ptr[i]), np.uint64(cand_ptr[i + 1])):
            j = np.uint64(cand_idx[k])
            r2 = 0.0
            for a in range(d):
                dx = separation(x, period, i, j, a)
                r2 += dx * dx
            r2c[k] = r2
            if r2 < re2:
                cnt += 1
        counts[i + 1] = cnt
    indptr = np.cumsum(counts)
    indices, r = _empty_pairs(indptr)
    for i in nb.prange(n):
        pos = np.uint64(indptr[i])
        for k in range(np.uint64(cand_ptr[i]), np.uint64(cand_ptr[i + 1])):
            if r2c[k] < re2:
                indices[pos] = cand_idx[k]
                r[pos] = np.sqrt(r2c[k])
                pos += np.uint64(1)
    return indptr, indices, r


@nb.njit(cache=True, inline="always")
def separation(x, period, i, j, a):
    """x_j - x_i along axis a (m): the ``rij[k, a]`` of the pair (i, j) to the bit (:class:`mpsph.Pairs`),
    formed from the positions the pairs were found at, as the neighbour search does not store it.
    ``period`` is None without periodic axes (:func:`periods_or_none`: numba compiles the loop without
    the image test) or the periods (m, 0 for an open axis), giving the minimum image."""
    dx = x[j, a] - x[i, a]
    if period is not None:
        dx = _image(dx, period[a])
    return dx


@nb.njit(cache=True, inline="always")
def separation_2d(x, period, i, j, xi, yi):
    """(x_j - x_i, y_j - y_i) of :func:`separation` in 2D, (xi, yi) the row's position held in registers."""
    dx, dy = x[j, 0] - xi, x[j, 1] - yi
    if period is not None:
        dx, dy = _image(dx, period[0]), _image(dy, period[1])
    return dx, dy


def periods_or_none(period):
    """The ``period`` argument of the pair loops: None when no axis is periodic (``period`` None or all 0),
    so they carry no image test (a divergence on the flagship's pairs took 1.19 of the time of one
    reading stored separations with the test, 1.04 without it), else the periods as floats (m). The
    answer for a read-only array (a step's ``Pairs.period``) is remembered: about 10 us a call saved,
    six calls a step."""
    if period is None:
        return None
    hit = _PRUNED.get(id(period))
    if hit is not None and hit[0] is period:
        return hit[1]
    out = np.ascontiguousarray(period, dtype=np.float64)
    out = out if np.any(out > 0.0) else None
    if isinstance(period, np.ndarray) and not period.flags.writeable:
        if len(_PRUNED) > 64:
            _PRUNED.clear()
        _PRUNED[id(period)] = (period, out)
    return out


_PRUNED: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}  # periods_or_none of read-only arrays


@nb.njit(cache=True, parallel=True)
def _filter_2d(x, re, cand_ptr, cand_idx, period):
    """:func:`_filter` written out for two dimensions, the periodic images as loop-invariant branches:
    the same pairs to the bit in 0.57-0.6 of the time on the flagship's 3,256 particles (4.1 l0 out
    of 49 candidates a particle, one thread, medians of 41; the loop over the axes and the per-axis
    call kept the general one from holding the sums in registers)."""
    n = x.shape[0]
    re2 = re * re
    r2c = np.empty(cand_idx.shape[0])
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        xi, yi = x[i, 0], x[i, 1]
        cnt = 0
        for k in range(np.uint64(cand_ptr[i]), np.uint64(cand_ptr[i + 1])):
            j = np.uint64(cand_idx[k])
            dx, dy = separation_2d(x, period, i, j, xi, yi)
            r2 = dx * dx + dy * dy
            r2c[k] = r2
            if r2 < re2:
                cnt += 1
        counts[i + 1] = cnt
    indptr = np.cumsum(counts)
    indices, r = _empty_pairs(indptr)
    for i in nb.prange(n):
        pos = np.uint64(indptr[i])
        for k in range(np.uint64(cand_ptr[i]), np.uint64(cand_ptr[i + 1])):
            if r2c[k] < re2:
                indices[pos] = cand_idx[k]
                r[pos] = np.sqrt(r2c[k])
                pos += np.uint64(1)
    return indptr, indices, r


@nb.njit(cache=True)
def _pairs_up_to(n, size):
    """Uninitialised pair arrays (indptr with indptr[0] = 0, indices, r) for n rows and up to size pairs."""
    indptr = np.empty(n + 1, dtype=np.int64)
    indptr[0] = 0
    return indptr, np.empty(size, dtype=np.int64), np.empty(size)


@nb.njit(cache=True)
def _filter_2d_serial(x, re, cand_ptr, cand_idx, period):
    """:func:`_filter_2d` on one thread: one pass, each kept pair written at once into arrays the size
    of the candidate list (returned as views of their first part). The same pairs to the bit in
    0.62 of the time (the flagship's 4.1 l0 out of 49 candidates a particle: 0.80 against 1.30 ms,
    medians of 15); the two passes are what lets the rows be filled in parallel. The square roots
    are taken afterwards in a loop of their own: 0.90 of the time (0.515 against 0.571 ms, 4.1 l0
    at t = 0.3 s, medians of 7 rounds), the same values (sqrt is correctly rounded either way)."""
    n = x.shape[0]
    re2 = re * re
    indptr, indices, r = _pairs_up_to(n, cand_idx.shape[0])
    pos = np.uint64(0)  # unsigned, as the indices: a plain store (0.87 of the time)
    for i in range(n):
        xi, yi = x[i, 0], x[i, 1]
        for k in range(np.uint64(cand_ptr[i]), np.uint64(cand_ptr[i + 1])):
            j = np.uint64(cand_idx[k])
            dx, dy = separation_2d(x, period, i, j, xi, yi)
            r2 = dx * dx + dy * dy
            if r2 < re2:
                indices[pos] = j
                r[pos] = r2
                pos += np.uint64(1)
        indptr[i + 1] = pos
    for k in range(pos):  # a loop of its own, which the compiler vectorises
        r[k] = np.sqrt(r[k])
    return indptr, indices[:pos], r[:pos]


@nb.njit(cache=True)
def _subset_serial(indptr, indices, r, re):
    """:func:`_subset` on one thread, one pass as :func:`_filter_2d_serial`."""
    n = indptr.shape[0] - 1
    out_ptr, out_idx, out_r = _pairs_up_to(n, indices.shape[0])
    p = np.uint64(0)
    for i in range(n):
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            rk = r[k]
            if rk < re:
                out_idx[p] = indices[k]
                out_r[p] = rk
                p += np.uint64(1)
        out_ptr[i + 1] = p
    return out_ptr, out_idx[:p], out_r[:p]


@nb.njit(cache=True, inline="always")
def _copy_row_two(indptr, indices, r, re1, re2, i, p, q, idx1, r1, idx2, r2):
    """Copy row i's pairs closer than re1 to (idx1, r1) from position p on and those closer than re2
    < re1 to (idx2, r2) from q on (p, q unsigned); returns the next positions."""
    for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
        rk = r[k]
        if rk < re1:
            j = indices[k]
            idx1[p] = j
            r1[p] = rk
            p += np.uint64(1)
            if rk < re2:
                idx2[q] = j
                r2[q] = rk
                q += np.uint64(1)
    return p, q


@nb.njit(cache=True)
def _cut_two(indptr, indices, r, re1, re2):
    """The pairs closer than re1 and those closer than re2 < re1 of a pair list, in one pass on one
    thread: 0.81 of the time of two cuts in a row (the flagship's 3.1 and 2.1 l0 out of 4.1, medians
    of 9 rounds)."""
    n = indptr.shape[0] - 1
    ptr1, idx1, r1 = _pairs_up_to(n, indices.shape[0])
    ptr2, idx2, r2 = _pairs_up_to(n, indices.shape[0])
    p = np.uint64(0)
    q = np.uint64(0)
    for i in range(n):
        p, q = _copy_row_two(indptr, indices, r, re1, re2, i, p, q, idx1, r1, idx2, r2)
        ptr1[i + 1] = p
        ptr2[i + 1] = q
    return (ptr1, idx1[:p], r1[:p]), (ptr2, idx2[:q], r2[:q])


@nb.njit(cache=True, parallel=True)
def _cut_pointer(indptr, r, re):
    """The CSR row pointer of the pairs closer than re in a pair list of a larger radius."""
    n = indptr.shape[0] - 1
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        c = 0
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            if r[k] < re:
                c += 1
        counts[i + 1] = c
    return np.cumsum(counts)


@nb.njit(cache=True, parallel=True)
def _subset(indptr, indices, r, re, out_ptr):
    """The pairs closer than re of a CSR pair list (a larger radius at the same positions), their
    row pointer out_ptr given (:func:`_cut_pointer`)."""
    n = indptr.shape[0] - 1
    out_idx, out_r = _empty_pairs(out_ptr)
    for i in nb.prange(n):
        p = np.uint64(out_ptr[i])
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            if r[k] < re:
                out_idx[p] = indices[k]
                out_r[p] = r[k]
                p += np.uint64(1)
    return out_ptr, out_idx, out_r


@nb.njit(cache=True, parallel=True)
def _cut_two_parallel(indptr, indices, r, re1, re2):
    """:func:`_cut_two` over the rows in parallel: one counting pass for both radii, one filling pass."""
    n = indptr.shape[0] - 1
    c1 = np.zeros(n + 1, dtype=np.int64)
    c2 = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        a = 0
        b = 0
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            if r[k] < re1:
                a += 1
                if r[k] < re2:
                    b += 1
        c1[i + 1] = a
        c2[i + 1] = b
    ptr1, ptr2 = np.cumsum(c1), np.cumsum(c2)
    idx1, r1 = _empty_pairs(ptr1)
    idx2, r2 = _empty_pairs(ptr2)
    for i in nb.prange(n):
        _copy_row_two(indptr, indices, r, re1, re2, i, np.uint64(ptr1[i]), np.uint64(ptr2[i]), idx1, r1, idx2, r2)
    return (ptr1, idx1, r1), (ptr2, idx2, r2)


def _cut(pairs, re):
    """The pairs closer than re out of a CSR pair list (indptr, indices, r) of a larger radius."""
    if nb.get_num_threads() == 1:
        return _subset_serial(*pairs, re)
    return _subset(*pairs, re, _cut_pointer(pairs[0], pairs[2], re))


@nb.njit(cache=True, parallel=True)
def separations(indptr, indices, x, period):
    """rij[k] = x_j - x_i (m, the minimum image along axes of period > 0) of every pair of a CSR pair list."""
    n, d = x.shape
    rij = np.empty((indices.shape[0], d))
    for i in nb.prange(n):
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            j = np.uint64(indices[k])
            for a in range(d):
                rij[k, a] = _image(x[j, a] - x[i, a], period[a])
    return rij


@nb.njit(cache=True, parallel=True)
def _max_displacement2_parallel(x, x_ref):
    n, d = x.shape
    best = np.zeros(n)
    for i in nb.prange(n):
        s = 0.0
        for a in range(d):
            dx = x[i, a] - x_ref[i, a]
            s += dx * dx
        best[i] = s if s <= np.inf else np.inf  # a non-finite position: inf (so the lists are rebuilt)
    return best.max() if n else 0.0


@nb.njit(cache=True)
def _max_displacement2_serial(x, x_ref):
    """:func:`_max_displacement2_parallel` in one pass without the array of the rows' values."""
    n, d = x.shape
    best = 0.0
    for i in range(n):
        s = 0.0
        for a in range(d):
            dx = x[i, a] - x_ref[i, a]
            s += dx * dx
        best = max(best, s if s <= np.inf else np.inf)
    return best


def _max_displacement2(x, x_ref) -> float:
    """The largest squared displacement |x_i - x_ref_i|^2 (m^2), inf if a position is not finite: the
    serial pass on one thread (a step checks three or four times; 16 us each inside a flagship run
    with the parallel build on one thread, which starts its loop through numba's threading layer and
    fills an array to take its maximum)."""
    if nb.get_num_threads() == 1:
        return _max_displacement2_serial(x, x_ref)
    return _max_displacement2_parallel(x, x_ref)


def _periods(period, origin, d):
    period = np.zeros(d) if period is None else np.asarray(period, dtype=np.float64).reshape(d)
    origin = np.zeros(d) if origin is None else np.asarray(origin, dtype=np.float64).reshape(d)
    return period, origin


@nb.njit(cache=True, parallel=True)
def _query(points, x, cutoff, lo, size, dims, order, sorted_keys, cell_start, dense, period, skip_self):
    """CSR (indptr, indices, dist) of the x closer than cutoff to each point (minimum image); with
    ``skip_self`` (points is x) a particle is not its own neighbour."""
    m, d = points.shape
    ncell_off = 3**d
    c2 = cutoff * cutoff
    counts = np.zeros(m + 1, dtype=np.int64)
    indptr = counts
    indices = np.empty(0, dtype=np.int64)
    dist = np.empty(0)
    for fill in range(2):
        if fill == 1:
            indptr = np.cumsum(counts)
            indices = np.empty(indptr[m], dtype=np.int64)
            dist = np.empty(indptr[m])
        for i in nb.prange(m):
            pos = indptr[i] if fill == 1 else 0
            cnt = 0
            for off in range(ncell_off):
                key, ok, rem = 0, True, off
                for a in range(d):
                    c = int(np.floor((points[i, a] - lo[a]) / size[a])) + (rem % 3) - 1
                    rem //= 3
                    if period[a] > 0.0:
                        c = c % dims[a]
                    elif c < 0 or c >= dims[a]:
                        ok = False
                    key = key * dims[a] + c
                if not ok:
                    continue
                start, stop = _cell_range(key, sorted_keys, cell_start, dense)
                for s in range(np.uint64(start), np.uint64(stop)):
                    j = order[s]
                    if skip_self and j == i:
                        continue
                    r2 = 0.0
                    for a in range(d):
                        dx = _image(x[j, a] - points[i, a], period[a])
                        r2 += dx * dx
                    if r2 < c2:
                        if fill == 1:
                            indices[pos + cnt] = j
                            dist[pos + cnt] = np.sqrt(r2)
                        cnt += 1
            if fill == 0:
                counts[i + 1] = cnt
    return indptr, indices, dist


@nb.njit(cache=True, inline="always")
def _column_ranges(cx, cy, dx_off, dims, periodic, reach):
    """The cells (x column cx + dx_off, rows cy - reach .. cy + reach) of a 2D stencil as up to two
    runs of consecutive keys (key = column * dims[1] + row): (first0, last0, first1, last1), an empty
    run as first > last; the column is wrapped on a periodic x axis, none outside an open one."""
    c = cx + dx_off
    if periodic[0]:
        c = c % dims[0]
    elif c < 0 or c >= dims[0]:
        return 0, -1, 0, -1
    lo, hi = cy - reach, cy + reach
    base = c * dims[1]
    if not periodic[1]:
        return base + max(lo, 0), base + min(hi, dims[1] - 1), 0, -1
    if lo < 0:
        return base, base + hi, base + lo + dims[1], base + dims[1] - 1
    if hi >= dims[1]:
        return base + lo, base + dims[1] - 1, base, base + hi - dims[1]
    return base + lo, base + hi, 0, -1


@nb.njit(cache=True)
def _within_2d(points, x, cutoff, lo, size, dims, period, skip_self):
    """For each of ``points`` (m, 2), the particles x (n, 2) closer than cutoff, as CSR with ascending
    rows, from cells at least cutoff/2 wide laid over the points (a stencil of 5 columns, each one run
    of consecutive cells in the points' sorted order) on one thread: one sweep over the particles j in
    ascending order notes each pair (row, j) as found, and a counting sort by row then fills the rows,
    which so come out sorted. With ``skip_self`` (points is x) a particle is not its own neighbour. The
    same pairs as :func:`_query` and :func:`_sort_rows` (the separation is taken as x_i - x_j, whose
    square is the same, minimum image included). On the flagship at t = 0.3 s (one thread, medians):
    its 4.4 l0 candidates in 1.3-1.5 ms against 2.0-2.3 for a counting sweep and a filling sweep, and
    the mirror points' fluid neighbours (walls.GhostVelocities) in 175 us against 1,140 for
    :func:`points_within` and :func:`_sort_rows`."""
    m, n = points.shape[0], x.shape[0]
    c2 = cutoff * cutoff
    px, py = period[0], period[1]
    periodic = (px > 0.0, py > 0.0)
    keys = np.empty(m, dtype=np.int64)
    for i in range(m):
        keys[i] = (_cell_of(points[i, 0], lo[0], size[0], dims[0], px > 0.0) * dims[1]
                   + _cell_of(points[i, 1], lo[1], size[1], dims[1], py > 0.0))
    start, order = _buckets(keys, np.arange(m), dims[0] * dims[1])  # each cell's points in ascending order
    xs = np.empty((m, 2))
    for s in range(m):
        xs[s, 0], xs[s, 1] = points[order[s], 0], points[order[s], 1]
    # one sweep writes each pair's row as it is found (j ascending); a counting sort by row then gives
    # the rows, each still ascending in j
    rows = np.empty(max(64 * m, 1024), dtype=np.int64)  # untouched pages cost nothing; grown if short
    cols = np.empty(rows.shape[0], dtype=np.int64)
    runs = np.empty(20, dtype=np.int64)  # a particle's up to ten runs of the points' sorted order
    k = 0
    for j in range(n):
        xj, yj = x[j, 0], x[j, 1]
        cx = _cell_of(xj, lo[0], size[0], dims[0], px > 0.0)
        cy = _cell_of(yj, lo[1], size[1], dims[1], py > 0.0)
        nr, most = 0, 0
        for off in range(-2, 3):
            f0, l0, f1, l1 = _column_ranges(cx, cy, off, dims, periodic, 2)
            if f0 <= l0:
                runs[nr], runs[nr + 1] = start[f0], start[l0 + 1]
                most += runs[nr + 1] - runs[nr]
                nr += 2
            if f1 <= l1:
                runs[nr], runs[nr + 1] = start[f1], start[l1 + 1]
                most += runs[nr + 1] - runs[nr]
                nr += 2
        if k + most > rows.shape[0]:  # room for every point the stencil holds
            grow = max(k + most, 2 * rows.shape[0])
            rows = np.concatenate((rows[:k], np.empty(grow - k, dtype=np.int64)))
            cols = np.concatenate((cols[:k], np.empty(grow - k, dtype=np.int64)))
        for q in range(0, nr, 2):
            for s in range(np.uint64(runs[q]), np.uint64(runs[q + 1])):
                dx, dy = xs[s, 0] - xj, xs[s, 1] - yj
                if px > 0.0:
                    dx -= px * np.floor(dx / px + 0.5)
                if py > 0.0:
                    dy -= py * np.floor(dy / py + 0.5)
                if dx * dx + dy * dy < c2:
                    i = order[s]
                    if skip_self and i == j:
                        continue
                    rows[k] = i
                    cols[k] = j
                    k += 1
    return _buckets(rows[:k], cols[:k], m)


@nb.njit(cache=True)
def _buckets(keys, values, nkeys):
    """A counting sort of ``values`` by ``keys`` (each in 0..nkeys-1), stable: (start, sorted), start[c]
    where key c's run begins in sorted."""
    k = keys.shape[0]
    start = np.zeros(nkeys + 1, dtype=np.int64)
    for q in range(k):
        start[keys[q] + 1] += 1
    for c in range(nkeys):
        start[c + 1] += start[c]
    fill = start[:nkeys].copy()
    out = np.empty(k, dtype=np.int64)
    for q in range(k):
        out[fill[keys[q]]] = values[q]
        fill[keys[q]] += 1
    return start, out


@nb.njit(cache=True)
def _candidates_2d(x, cutoff, lo, size, dims, period):
    """All pairs closer than cutoff in 2D as CSR with ascending rows (:func:`_within_2d` of x and x)."""
    return _within_2d(x, x, cutoff, lo, size, dims, period, True)


def _grid(x: np.ndarray, cutoff: float, period: np.ndarray, origin: np.ndarray):
    """The cell list of particles x (n >= 1, finite) for a cutoff (m): (lo, size, dims, order,
    sorted keys, cell starts, dense), cells at least ``cutoff`` wide, wrapped on periodic axes."""
    periodic = period > 0
    if np.any(periodic & (period < 3 * cutoff)):
        raise ValueError(f"a periodic length {period[periodic].min()} m is shorter than 3 cutoffs ({3 * cutoff} m)")
    lo = np.where(periodic, origin, x.min(axis=0) - 1e-9 * cutoff)
    dims = np.where(periodic, np.floor(period / cutoff), np.floor((x.max(axis=0) - lo) / cutoff) + 1).astype(np.int64)
    size = np.where(periodic, period / np.maximum(dims, 1), cutoff)
    if np.prod(dims.astype(float)) > 2.0**62:
        raise ValueError("particles spread over too many cells: the domain has blown up")
    keys = _cell_keys(x, lo, size, dims, period)
    order = np.argsort(keys, kind="stable").astype(np.int64)
    ncell = int(np.prod(dims.astype(float)))
    dense = ncell <= 8 * x.shape[0] + 1024
    if dense:
        cell_start = np.zeros(ncell + 1, dtype=np.int64)
        np.cumsum(np.bincount(keys, minlength=ncell), out=cell_start[1:])
    else:  # a sparse cloud (a particle far away): binary search instead of a huge grid
        cell_start = np.zeros(1, dtype=np.int64)
    return lo, size, dims, order, keys[order], cell_start, dense


def _check_finite(*positions: np.ndarray) -> None:
    if not all(np.all(np.isfinite(p)) for p in positions):
        raise ValueError("neighbour search got non-finite positions")


def build_candidates(x: np.ndarray, cutoff: float, period=None, origin=None) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i, j), j != i, with |x_j - x_i| < cutoff (minimum image along periodic axes), as CSR
    with each row's columns in ascending order."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    _check_finite(x)
    n, d = x.shape
    period, origin = _periods(period, origin, d)
    if n == 0:
        return np.zeros(1, np.int64), np.zeros(0, np.int64)
    if d == 2:
        half = _half_cells(x, float(cutoff), period, origin)
        if half is not None:
            return _candidates_2d(x, float(cutoff), *half, period)
    indptr, indices, _ = _query(x, x, float(cutoff), *_grid(x, cutoff, period, origin), period, True)
    _sort_rows(indptr, indices)
    return indptr, indices


@nb.njit(cache=True)
def _half_grid(x, cutoff, period, origin):
    """(lo, size, dims, status) of :func:`_half_cells` in one pass (NumPy's calls on these few values took
    110 us): status 0 a dense grid, 1 a periodic length under 3 cutoffs, 2 a sparse one."""
    n, d = x.shape
    half = 0.5 * cutoff
    lo, size = np.empty(d), np.empty(d)
    dims = np.empty(d, dtype=np.int64)
    cells = 1.0
    for a in range(d):
        if period[a] > 0.0:
            if period[a] < 3 * cutoff:
                return lo, size, dims, 1
            lo[a] = origin[a]
            f = np.floor(period[a] / half)
        else:
            low, high = np.inf, -np.inf
            for i in range(n):
                low = min(low, x[i, a])
                high = max(high, x[i, a])
            lo[a] = low - 1e-9 * cutoff
            f = np.floor((high - lo[a]) / half) + 1
        cells *= f
        dims[a] = np.int64(f)
        size[a] = period[a] / dims[a] if period[a] > 0.0 else half
    return lo, size, dims, 0 if cells <= 8 * n + 1024 else 2


def _half_cells(x: np.ndarray, cutoff: float, period: np.ndarray, origin: np.ndarray):
    """(lo, size, dims) of a dense grid of cells at least cutoff/2 wide, or None where it would be
    sparse (a particle far away: :func:`_grid` then searches sorted keys)."""
    lo, size, dims, status = _half_grid(x, float(cutoff), period, origin)
    if status == 1:
        periodic = period > 0
        raise ValueError(f"a periodic length {period[periodic].min()} m is shorter than 3 cutoffs ({3 * cutoff} m)")
    return None if status == 2 else (lo, size, dims)


def points_within(points: np.ndarray, x: np.ndarray, cutoff: float, period=None, origin=None):
    """For each of ``points`` (m, d), the particles x (n, d) closer than cutoff (m): CSR (indptr,
    indices, distances), by the same cell list as the pair search (periodic axes as there)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    m, d = points.shape
    if x.shape[0] == 0 or m == 0:
        return np.zeros(m + 1, np.int64), np.zeros(0, np.int64), np.zeros(0)
    _check_finite(x, points)
    period, origin = _periods(period, origin, d)
    return _query(points, x, float(cutoff), *_grid(x, cutoff, period, origin), period, False)


def candidates_near(points: np.ndarray, x: np.ndarray, cutoff: float, period=None, origin=None):
    """For each of ``points`` (m, d), the particles x (n, d) closer than cutoff (m), as CSR (indptr,
    indices) with each row in ascending order: in 2D filled in that order (:func:`_within_2d`, cells
    laid over the points), else :func:`points_within` with its rows sorted."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    m, d = points.shape
    if d == 2 and m > 0 and x.shape[0] > 0:
        _check_finite(x, points)
        period_, origin_ = _periods(period, origin, d)
        half = _half_cells(points, float(cutoff), period_, origin_)
        if half is not None:
            return _within_2d(points, x, float(cutoff), *half, period_, False)
    indptr, indices, _ = points_within(points, x, cutoff, period, origin)
    _sort_rows(indptr, indices)
    return indptr, indices


# A request whose largest radius plus the skin is below this fraction of the search radius plus the
# skin is filtered from candidates of its own (NeighbourSearch._candidates).
THINNER_BELOW = 0.9


class NeighbourSearch:
    """Pair lists for every radius up to ``max_radius`` (m), rebuilt only when particles moved far.

    ``skin`` (m) is added to the candidate cutoff; the candidates are rebuilt when the largest
    displacement since the last build exceeds skin/2, which keeps every pair closer than
    max_radius in the list. ``builds`` counts the rebuilds. ``period`` (m per axis, 0 for an open
    axis) and ``origin`` (m) make axes periodic: the box [origin, origin + period).
    """

    def __init__(self, max_radius: float, skin: float, period=None, origin=None) -> None:
        if max_radius <= 0 or skin < 0:
            raise ValueError("max_radius must be > 0 and skin >= 0")
        self.max_radius, self.skin = float(max_radius), float(skin)
        self.period, self.origin = period, origin
        self.builds = 0
        self._x_ref: np.ndarray | None = None
        self._cand: tuple[np.ndarray, np.ndarray] | None = None
        self._thinner: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._period: np.ndarray | None = None

    def _period_array(self, d: int) -> np.ndarray:
        """The periods (m per axis, 0: open) as a read-only array, made once."""
        if self._period is None or self._period.shape[0] != d:
            self._period = _periods(self.period, self.origin, d)[0]
            self._period.flags.writeable = False
        return self._period

    def _update(self, x: np.ndarray) -> None:
        if (self._x_ref is None or self._x_ref.shape != x.shape
                or _max_displacement2(x, self._x_ref) > (0.5 * self.skin) ** 2):
            self._cand = build_candidates(x, self.max_radius + self.skin, self.period, self.origin)
            self._x_ref = x.copy()
            self._thinner.clear()
            self.builds += 1

    def _candidates(self, re: float, period: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The candidates of pairs closer than re: the full list, or for a radius well below the search
        radius the ones closer than re + skin at the reference positions (valid under the same skin/2
        rule, the rows' order kept, so the same pairs come out), cut once per rebuild. On the flagship
        the 3.1 l0 pairs of each step's start are filtered from 31 candidates a particle instead of 49."""
        cutoff = re + self.skin
        if cutoff > THINNER_BELOW * (self.max_radius + self.skin):
            return self._cand
        got = self._thinner.get(re)
        if got is None:
            filt = _filter_2d_serial if self._x_ref.shape[1] == 2 else _filter
            got = self._thinner[re] = filt(self._x_ref, cutoff, *self._cand, periods_or_none(period))[:2]
        return got

    def pairs(self, x: np.ndarray, re: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(indptr, indices, rij, r) of all pairs closer than re at positions x; rij = x_j - x_i (m).
        Each row's neighbours are in ascending order of their index."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        indptr, indices, r = self.pairs_many(x, [re])[0]
        period = self._period_array(x.shape[1])
        return indptr, indices, separations(indptr, indices, x, period), r

    def pairs_many(self, x: np.ndarray, radii) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(indptr, indices, r) of the pairs of each radius (m) at positions x, in the order given (the
        separations x_j - x_i are left to :func:`separations`): the candidates are filtered once, for
        the largest radius, and the smaller ones are cut out of the smallest above them, two at a time
        (:func:`_cut_two`)."""
        radii = [float(re) for re in radii]
        if not radii:
            return []
        if max(radii) > self.max_radius * (1 + 1e-12):
            raise ValueError(f"radius {max(radii)} exceeds the search radius {self.max_radius}")
        x = np.ascontiguousarray(x, dtype=np.float64)
        self._update(x)  # non-finite positions raise there (their displacement is infinite: a rebuild)
        period = self._period_array(x.shape[1])
        # the largest radius from the candidates, each smaller one cut out of the one above it (a
        # streaming pass: measured 2.8 ms for 4.1 l0 and 0.75 ms for 3.1 out of it, on the flagship's
        # 3,256 particles, against 6.3 ms for one pass filling three lists)
        order = sorted(set(radii), reverse=True)
        if x.shape[1] == 2:
            kernel = _filter_2d_serial if nb.get_num_threads() == 1 else _filter_2d
        else:
            kernel = _filter
        out = {order[0]: kernel(x, order[0], *self._candidates(order[0], period), periods_or_none(period))}
        rest = order[1:]
        while rest:
            bigger = out[min(out)]
            if len(rest) >= 2:
                two = _cut_two if nb.get_num_threads() == 1 else _cut_two_parallel
                out[rest[0]], out[rest[1]] = two(*bigger, rest[0], rest[1])
                rest = rest[2:]
            else:
                out[rest[0]] = _cut(bigger, rest[0])
                rest = rest[1:]
        return [out[re] for re in radii]

    @staticmethod
    def subset(pairs: tuple[np.ndarray, np.ndarray, np.ndarray], re: float):
        """The pairs (indptr, indices, r) closer than re (m) out of (indptr, indices, r) of a larger radius."""
        return _cut(pairs, float(re))
