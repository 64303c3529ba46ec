"""Neighbour search: numba cell lists, CSR pair lists, a Verlet skin so lists are rebuilt only when needed.

A candidate list is built with cutoff ``re_max + skin`` by binning particles into cubic cells of
that size (cells found by binary search on the sorted cell keys, so a particle far away costs
nothing but a key). Until some particle has moved more than ``skin / 2`` since that build, the
pairs of any radius ``re <= re_max`` are the candidates closer than ``re``: filtering is one pass
over the candidates, rebuilding is one pass over the cells.
"""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _cell_keys(x, lo, size, dims):
    n, d = x.shape
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = 0
        for a in range(d):
            c = int((x[i, a] - lo[a]) / size)
            k = k * dims[a] + c
        keys[i] = k
    return keys


@nb.njit(cache=True)
def _cell_range(key, sorted_keys, cell_start, dense):
    if dense:
        return cell_start[key], cell_start[key + 1]
    return (np.searchsorted(sorted_keys, key, side="left"), np.searchsorted(sorted_keys, key, side="right"))


@nb.njit(cache=True, parallel=True)
def _build(x, cutoff, lo, dims, order, sorted_keys, cell_start, dense):
    """Candidate CSR (indptr, indices) of all pairs closer than cutoff, j != i.

    Cells are found through ``cell_start`` (dense grid, counting sort) or, when the grid would
    be too large, by binary search on the sorted keys.
    """
    n, d = x.shape
    ncell_off = 3**d
    counts = np.zeros(n + 1, dtype=np.int64)
    c2 = cutoff * cutoff
    for fill in range(2):
        if fill == 1:
            indptr = np.cumsum(counts)
            indices = np.empty(indptr[n], dtype=np.int64)
        for i in nb.prange(n):
            pos = indptr[i] if fill == 1 else 0
            cnt = 0
            for off in range(ncell_off):
                key, ok, rem = 0, True, off
                for a in range(d):
                    c = int((x[i, a] - lo[a]) / cutoff) + (rem % 3) - 1
                    rem //= 3
                    if c < 0 or c >= dims[a]:
                        ok = False
                    key = key * dims[a] + c
                if not ok:
                    continue
                start, stop = _cell_range(key, sorted_keys, cell_start, dense)
                for s in range(start, stop):
                    j = order[s]
                    if j == i:
                        continue
                    r2 = 0.0
                    for a in range(d):
                        dx = x[j, a] - x[i, a]
                        r2 += dx * dx
                    if r2 < c2:
                        if fill == 1:
                            indices[pos + cnt] = j
                        cnt += 1
            if fill == 0:
                counts[i + 1] = cnt
    return indptr, indices


@nb.njit(cache=True, parallel=True)
def _filter(x, re, cand_ptr, cand_idx):
    """Pairs closer than re among the candidates: CSR with rij = x_j - x_i and r = |rij|."""
    n, d = x.shape
    re2 = re * re
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        cnt = 0
        for k in range(cand_ptr[i], cand_ptr[i + 1]):
            j = cand_idx[k]
            r2 = 0.0
            for a in range(d):
                dx = x[j, a] - x[i, a]
                r2 += dx * dx
            if r2 < re2:
                cnt += 1
        counts[i + 1] = cnt
    indptr = np.cumsum(counts)
    m = indptr[n]
    indices = np.empty(m, dtype=np.int64)
    rij = np.empty((m, d))
    r = np.empty(m)
    for i in nb.prange(n):
        pos = indptr[i]
        for k in range(cand_ptr[i], cand_ptr[i + 1]):
            j = cand_idx[k]
            r2 = 0.0
            for a in range(d):
                dx = x[j, a] - x[i, a]
                r2 += dx * dx
            if r2 < re2:
                indices[pos] = j
                for a in range(d):
                    rij[pos, a] = x[j, a] - x[i, a]
                r[pos] = np.sqrt(r2)
                pos += 1
    return indptr, indices, rij, r


@nb.njit(cache=True, parallel=True)
def _max_displacement2(x, x_ref):
    n, d = x.shape
    best = np.zeros(n)
    for i in nb.prange(n):
        s = 0.0
        for a in range(d):
            dx = x[i, a] - x_ref[i, a]
            s += dx * dx
        best[i] = s
    return best.max() if n else 0.0


def build_candidates(x: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i, j), j != i, with |x_j - x_i| < cutoff, as CSR (indptr, indices)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise ValueError("neighbour search got non-finite positions")
    n, d = x.shape
    if n == 0:
        return np.zeros(1, np.int64), np.zeros(0, np.int64)
    lo = x.min(axis=0) - 1e-9 * cutoff
    dims = (np.floor((x.max(axis=0) - lo) / cutoff).astype(np.int64) + 1)
    if np.prod(dims.astype(float)) > 2.0**62:
        raise ValueError("particles spread over too many cells: the domain has blown up")
    keys = _cell_keys(x, lo, cutoff, dims)
    order = np.argsort(keys, kind="stable").astype(np.int64)
    ncell = int(np.prod(dims.astype(float)))
    dense = ncell <= 8 * n + 1024
    if dense:
        cell_start = np.zeros(ncell + 1, dtype=np.int64)
        np.cumsum(np.bincount(keys, minlength=ncell), out=cell_start[1:])
    else:  # a sparse cloud (a particle far away): binary search instead of a huge grid
        cell_start = np.zeros(1, dtype=np.int64)
    return _build(x, cutoff, lo, dims, order, keys[order], cell_start, dense)


class NeighbourSearch:
    """Pair lists for every radius up to ``max_radius`` (m), rebuilt only when particles moved far.

    ``skin`` (m) is added to the candidate cutoff; the candidates are rebuilt when the largest
    displacement since the last build exceeds skin/2, which keeps every pair closer than
    max_radius in the list. ``builds`` counts the rebuilds.
    """

    def __init__(self, max_radius: float, skin: float) -> None:
        if max_radius <= 0 or skin < 0:
            raise ValueError("max_radius must be > 0 and skin >= 0")
        self.max_radius, self.skin = float(max_radius), float(skin)
        self.builds = 0
        self._x_ref: np.ndarray | None = None
        self._cand: tuple[np.ndarray, np.ndarray] | None = None

    def _update(self, x: np.ndarray) -> None:
        if (self._x_ref is None or self._x_ref.shape != x.shape
                or _max_displacement2(x, self._x_ref) > (0.5 * self.skin) ** 2):
            self._cand = build_candidates(x, self.max_radius + self.skin)
            self._x_ref = x.copy()
            self.builds += 1

    def pairs(self, x: np.ndarray, re: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(indptr, indices, rij, r) of all pairs closer than re at positions x; rij = x_j - x_i (m)."""
        if re > self.max_radius * (1 + 1e-12):
            raise ValueError(f"radius {re} exceeds the search radius {self.max_radius}")
        x = np.ascontiguousarray(x, dtype=np.float64)
        if not np.all(np.isfinite(x)):
            raise ValueError("neighbour search got non-finite positions")
        self._update(x)
        return _filter(x, float(re), *self._cand)
