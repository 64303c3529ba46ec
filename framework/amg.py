"""Smoothed-aggregation AMG as a CG preconditioner: pyamg builds the hierarchy, numba runs the cycle.

pyamg's ``smoothed_aggregation_solver`` (symmetric, Vanek, Mandel & Brezina 1996) gives the levels'
prolongations P_l and Galerkin coarse matrices A_{l+1} = P_l^T A_l P_l. They are copied into flat
CSR arrays, and one V-cycle z = M r is, level by level,

    pre-smooth:  one forward Gauss-Seidel sweep on A_l x_l = b_l from x_l = 0
    restrict:    b_{l+1} = P_l^T (b_l - A_l x_l)   (sweep and residual read A_l once together)
    coarsest:    x_L = A_L^+ b_L (a dense symmetric pseudo-inverse, A_L has at most ``max_coarse`` rows)
    correct:     x_l += P_l x_{l+1}
    post-smooth: one backward Gauss-Seidel sweep on A_l x_l = b_l.

With the backward sweep the adjoint of the forward one and R = P^T, M is symmetric; it is positive
definite whenever A_l and A_L^+ are (the smoothed part is M_GS^-T (D) M_GS^-1 with D = diag(A_l) > 0,
the coarse part adds a positive semi-definite term), so CG may use it. The finest level smooths the
*current* matrix while P_l and the coarse matrices come from the matrix of the build: M stays SPD for
any SPD current matrix of the same size, and only its quality drifts as the system changes, which is
what lets ``mpsph.linalg.SPDSolver`` keep a hierarchy over many time steps. The finest level's
sweeps read a single-precision copy of the current matrix (:func:`_smoother`): M is then the
V-cycle of that rounded matrix, still symmetric positive definite. The CG loop (``_amg_pcg_*``,
called by :meth:`Hierarchy.solve`) is in numba too, so an iteration makes no Python call. On 30
consecutive flagship pressure systems at 48,654 and 99,431 unknowns (two numba threads, set-up
included) a solve took 0.33-0.42 of the time of SciPy's CG with pyamg's Python cycle, in 13-17 CG
iterations against 8-13 (``studies/benchmarks/bench_solver.py``), before the strong connections
were thinned (``STRENGTH``: 8 iterations at 99,431 unknowns for traditional MPS, 10 for ISPH).
"""
from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from .linalg import _as_csr, _inverse_diagonal, _renamed, _squared_norm, diagonal_of

# pyamg's default coarsest size is 10 rows; 50 is what mpsph used with pyamg's own cycle.
MAX_COARSE = 50

# The prolongation smoother P = (I - omega / rho(D^-1 A) D^-1 A) T (pyamg's default, omega = 4/3).
# pyamg estimates rho by Arnoldi iterations in NumPy, whose OpenBLAS threads spin on a busy
# machine: set-up of a 12,100-row pairwise system (29 entries a row), 2 cores loaded ~2.5x, took
# 3.3-4.8 s (0.39-0.49 s with OPENBLAS_NUM_THREADS=1). Its 'local' weighting (Gershgorin's bound row
# by row) avoids that (0.29-0.33 s) but damps P too little here: 16.1 against 13.1 CG iterations on
# 10 flagship MPS systems at 48,654 unknowns. So rho is estimated by a power iteration in numba
# (:func:`_spectral_radius`) handed to pyamg in place of its estimate during the set-up.
SMOOTH = ("jacobi", {"omega": 4.0 / 3.0, "weighting": "diagonal"})

# Strong connections: |a_ij| >= 0.25 max_k |a_ik| (pyamg's "classical" measure) instead of its default
# (symmetric, theta = 0: every entry strong). With every entry of a wide stencil strong (the MPS
# Laplacian at 4.1 l0 has 46 entries a row) the aggregates grew to 60 points: a weak coarse level.
# One flagship pressure system per case, solved from the run's warm start (rtol 1e-8, threads as a
# run of that size, medians of 5, set-up apart), default -> classical 0.25, CG iterations and ms:
#                         unknowns   traditional_mps             isph
#                           2,624    10 it 5.7 -> 7 it 3.8       10 it 3.3 -> 7 it 3.3
#                           9,244    11 it 23.8 -> 7 it 18.1     11 it 11.9 -> 7 it 8.4
#                          34,484    10 it 72.3 -> 7 it 74.6     12 it 57.2 -> 7 it 58.8
#                          99,431    13 it 503-630 -> 8 it 320   22 it 340-360 -> 10 it 200-235
# pyamg's symmetric measure with theta 0.03-0.07 did as well on both, but 0.1 took 93 iterations on
# the MPS system (w(r)/n0 crosses 0.1 at the nearest neighbours): a threshold relative to each row's
# largest entry does not depend on the kernel's scale.
STRENGTH = ("classical", {"theta": 0.25})
POWER_ITERATIONS = 30


@nb.njit(cache=True)
def _power_iteration(indptr, indices, data, v, iterations):
    """|K^k v| / |K^(k-1) v| after ``iterations`` products with K (CSR), v normalised in between."""
    n = v.shape[0]
    w = np.empty(n)
    rho = 0.0
    for _ in range(iterations):
        nrm = 0.0
        for i in range(n):
            s = 0.0
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                s += data[k] * v[np.uint64(indices[k])]
            w[i] = s
            nrm += s * s
        nrm = np.sqrt(nrm)
        if nrm == 0.0:
            return 0.0
        rho = nrm
        for i in range(n):
            v[i] = w[i] / nrm
    return rho


def _spectral_radius(K, *args, **kwargs) -> float:
    """rho(K) of K = D^-1 A (real, positive eigenvalues) by power iteration from a fixed start, so a
    set-up is reproducible; stands in for pyamg.util.linalg.approximate_spectral_radius."""
    K = sp.csr_matrix(K)
    v = np.random.default_rng(0).uniform(0.5, 1.5, K.shape[0])
    v /= np.sqrt(v @ v)
    return float(_power_iteration(K.indptr, K.indices, K.data.astype(np.float64), v, POWER_ITERATIONS))


def _smoothed_aggregation(A: sp.csr_matrix, max_coarse: int):
    """pyamg's symmetric smoothed-aggregation set-up with :func:`_spectral_radius` for its estimate and
    ``STRENGTH`` for its strong connections."""
    import pyamg
    import pyamg.aggregation.smooth as smooth

    saved = smooth.approximate_spectral_radius
    smooth.approximate_spectral_radius = _spectral_radius
    try:
        return pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", strength=STRENGTH, max_coarse=max_coarse,
                                                 smooth=SMOOTH)
    finally:
        smooth.approximate_spectral_radius = saved


@nb.njit(cache=True)
def _gauss_seidel(indptr, indices, data, dinv, b, x, first, last, step):
    """One Gauss-Seidel sweep over rows first, first + step, ... (not reaching last), in place."""
    i = first
    while i != last:
        s = b[i]
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            s -= data[k] * x[np.uint64(indices[k])]
        x[i] += dinv[i] * s
        i += step


@nb.njit(cache=True)
def _presmooth_restrict(indptr, indices, data, dinv, diag, b, x, res, rptr, ridx, rval, out):
    """x = one forward Gauss-Seidel sweep on A x = b from x = 0, res = b - A x, out = R res.

    From zero the sweep reads only the entries left of the diagonal (at ``diag[i]`` in the sorted
    row), and afterwards b_i = sum_{j <= i} a_ij x_j, so res_i = -sum_{j > i} a_ij x_j: sweep and
    residual together read every entry once (the residual alone would read them all again; testing
    j < i on every entry instead of splitting the row at its diagonal took twice as long).
    """
    n = b.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(np.uint64(indptr[i]), np.uint64(diag[i])):
            s -= data[k] * x[np.uint64(indices[k])]
        x[i] = dinv[i] * s
    for i in range(n):
        s = 0.0
        for k in range(np.uint64(diag[i] + 1), np.uint64(indptr[i + 1])):
            s -= data[k] * x[np.uint64(indices[k])]
        res[i] = s
    for i in range(out.shape[0]):
        s = 0.0
        for k in range(np.uint64(rptr[i]), np.uint64(rptr[i + 1])):
            s += rval[k] * res[np.uint64(ridx[k])]
        out[i] = s


@nb.njit(cache=True)
def _vcycle(fptr, fidx, fval, fdinv, fdiag, r, z, sizes, voff, aptr, aidx, aval, aoff, annz, dinv, diag,
            pptr, pidx, pval, poff, pnnz, rptr, ridx, rval, roff, rnnz, coarse, xs, bs, res):
    """z = M r, the V-cycle of the module docstring. Level 0 is the CSR (fptr, fidx, fval); level
    l >= 1 of size sizes[l] is the slice aoff[l]:, annz[l]: of (aptr, aidx, aval); P_l, R_l likewise;
    vectors of level l live at voff[l] in xs, bs, res; ``coarse`` is the pseudo-inverse of the last."""
    L = sizes.shape[0]
    if L == 1:  # no coarse level: the dense pseudo-inverse of the build matrix
        n = sizes[0]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += coarse[i, j] * r[j]
            z[i] = s
        return
    # down: smooth, restrict the residual
    for lev in range(L - 1):
        n = sizes[lev]
        v = voff[lev]
        nc = sizes[lev + 1]
        vc = voff[lev + 1]
        r0, r1 = roff[lev], roff[lev] + nc + 1
        q0, q1 = rnnz[lev], rnnz[lev + 1]
        if lev == 0:
            _presmooth_restrict(fptr, fidx, fval, fdinv, fdiag, r, z, res[v:v + n], rptr[r0:r1], ridx[q0:q1],
                                rval[q0:q1], bs[vc:vc + nc])
        else:
            a0, a1 = aoff[lev], aoff[lev] + n + 1
            m0, m1 = annz[lev], annz[lev + 1]
            _presmooth_restrict(aptr[a0:a1], aidx[m0:m1], aval[m0:m1], dinv[v:v + n], diag[v:v + n], bs[v:v + n], xs[v:v + n],
                                res[v:v + n], rptr[r0:r1], ridx[q0:q1], rval[q0:q1], bs[vc:vc + nc])
    # coarsest
    nc = sizes[L - 1]
    vc = voff[L - 1]
    for i in range(nc):
        s = 0.0
        for j in range(nc):
            s += coarse[i, j] * bs[vc + j]
        xs[vc + i] = s
    # up: prolongate the correction, smooth backwards
    for lev in range(L - 2, -1, -1):
        n = sizes[lev]
        v = voff[lev]
        vc = voff[lev + 1]
        p0 = poff[lev]
        q0 = pnnz[lev]
        x = z if lev == 0 else xs[v:v + n]
        for i in range(n):
            s = 0.0
            for k in range(np.uint64(pptr[p0 + i]), np.uint64(pptr[p0 + i + 1])):
                s += pval[q0 + k] * xs[vc + np.uint64(pidx[q0 + k])]
            x[i] += s
        if lev == 0:
            _gauss_seidel(fptr, fidx, fval, fdinv, r, z, n - 1, -1, -1)
        else:
            a0, a1 = aoff[lev], aoff[lev] + n + 1
            m0, m1 = annz[lev], annz[lev + 1]
            _gauss_seidel(aptr[a0:a1], aidx[m0:m1], aval[m0:m1], dinv[v:v + n], bs[v:v + n], x, n - 1, -1, -1)


def _amg_pcg_py(indptr, indices, data, sval, fdinv, fdiag, b, x0, rtol, maxiter, sizes, voff, aptr, aidx, aval, aoff,
                annz, dinv, diag, pptr, pidx, pval, poff, pnnz, rptr, ridx, rval, roff, rnnz, coarse):
    """CG for A x = b preconditioned by the V-cycle, from x0 (not modified): (x, iterations, converged).
    (sval, fdinv, fdiag) is the matrix the finest level's sweeps smooth (:func:`_smoother`).

    Stops when the recursively updated residual satisfies |r| <= rtol |b|, after ``maxiter``
    iterations, or on breakdown (p.Ap <= 0 or r.z <= 0 or not finite). Only the CG matrix-vector
    product is a ``prange`` (the smoother is sequential Gauss-Seidel); dot products are serial loops,
    so the parallel build gives bitwise the serial result.
    """
    n = b.shape[0]
    x = x0.copy()
    r = np.empty(n)
    z = np.empty(n)
    p = np.empty(n)
    q = np.empty(n)
    total = voff[-1]
    xs = np.zeros(total)
    bs = np.zeros(total)
    res = np.zeros(total)
    bb = _squared_norm(b)
    if bb == 0.0:  # x = 0
        return np.zeros(n), 0, True
    tol2 = rtol * rtol * bb
    rr = 0.0
    for i in nb.prange(n):
        s = b[i]
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            s -= data[k] * x[np.uint64(indices[k])]
        r[i] = s
    for i in range(n):
        rr += r[i] * r[i]
    if rr <= tol2:
        return x, 0, True
    _vcycle(indptr, indices, sval, fdinv, fdiag, r, z, sizes, voff, aptr, aidx, aval, aoff, annz, dinv, diag,
            pptr, pidx, pval, poff, pnnz, rptr, ridx, rval, roff, rnnz, coarse, xs, bs, res)
    rz = 0.0
    for i in range(n):
        p[i] = z[i]
        rz += r[i] * z[i]
    for it in range(1, maxiter + 1):
        if not (rz > 0.0 and np.isfinite(rz)):
            return x, it - 1, False
        for i in nb.prange(n):  # q = A p
            s = 0.0
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                s += data[k] * p[np.uint64(indices[k])]
            q[i] = s
        pq = 0.0
        for i in range(n):
            pq += p[i] * q[i]
        if not (pq > 0.0 and np.isfinite(pq)):
            return x, it - 1, False
        alpha = rz / pq
        rr = 0.0
        for i in range(n):
            x[i] += alpha * p[i]
            ri = r[i] - alpha * q[i]
            r[i] = ri
            rr += ri * ri
        if rr <= tol2:
            return x, it, True
        if not np.isfinite(rr):
            return x, it, False
        _vcycle(indptr, indices, sval, fdinv, fdiag, r, z, sizes, voff, aptr, aidx, aval, aoff, annz, dinv, diag,
                pptr, pidx, pval, poff, pnnz, rptr, ridx, rval, roff, rnnz, coarse, xs, bs, res)
        rz_new = 0.0
        for i in range(n):
            rz_new += r[i] * z[i]
        beta = rz_new / rz
        rz = rz_new
        for i in range(n):
            p[i] = z[i] + beta * p[i]
    return x, maxiter, False


@nb.njit(cache=True)
def _single(a):
    """a in single precision, or None if an entry is beyond 1e30 in magnitude (or not finite)."""
    out = np.empty(a.shape[0], dtype=np.float32)
    for k in range(a.shape[0]):
        if not abs(a[k]) <= 1e30:
            return None
        out[k] = a[k]
    return out


def _smoother(A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values, 1 / diagonal, diagonal positions) of the matrix the finest level's Gauss-Seidel sweeps
    smooth: A rounded to single precision. The sweeps are bound by memory at scale and read 8 bytes an
    entry instead of 12: on a 99,431-row MPS pressure matrix (4.6 million entries) a V-cycle took
    28-31 ms against 37-38 (the copy: one pass, once per solve). The preconditioner is the V-cycle of
    the rounded matrix (symmetric, within 6e-8 of A, its own diagonal in both sweeps), so it stays
    symmetric positive definite; CG itself, its products and residuals, stays in double precision
    and meets the same tolerance on A. A matrix with an entry beyond 1e30 is smoothed as it is."""
    dinv, at = diagonal_of(A)
    single = _single(A.data)
    if single is None or not np.all(single[at] > 0):
        return A.data, dinv, at
    return single, 1.0 / single[at].astype(np.float64), at


_amg_pcg_serial = nb.njit(cache=True)(_renamed(_amg_pcg_py, "_amg_pcg_serial"))
_amg_pcg_parallel = nb.njit(cache=True, parallel=True)(_renamed(_amg_pcg_py, "_amg_pcg_parallel"))


def _stack(mats: list[sp.csr_matrix]):
    """Concatenated CSR arrays of ``mats`` with the offsets of each one's indptr and entries (int32
    indices, as SciPy gives a pressure matrix's: one numba specialisation serves all levels)."""
    if any(m.nnz >= 2**31 for m in mats):
        raise ValueError("an AMG level with 2^31 or more entries")
    ptr = np.concatenate([m.indptr.astype(np.int32) for m in mats]) if mats else np.zeros(0, np.int32)
    idx = np.concatenate([m.indices.astype(np.int32) for m in mats]) if mats else np.zeros(0, np.int32)
    val = np.concatenate([m.data.astype(np.float64) for m in mats]) if mats else np.zeros(0)
    ptr_off = np.cumsum([0] + [m.shape[0] + 1 for m in mats]).astype(np.int64)
    nnz_off = np.cumsum([0] + [m.nnz for m in mats]).astype(np.int64)
    return ptr, idx, val, ptr_off, nnz_off


def _pinvh(A: np.ndarray) -> np.ndarray:
    """Symmetric pseudo-inverse (eigenvalues below 1e-12 of the largest dropped: a closed domain's
    pressure matrix is singular, with the constants as its null space)."""
    w, V = np.linalg.eigh(0.5 * (A + A.T))
    keep = w > 1e-12 * max(float(np.max(np.abs(w), initial=0.0)), 1e-300)
    return np.ascontiguousarray((V[:, keep] / w[keep]) @ V[:, keep].T)


class Hierarchy:
    """A smoothed-aggregation hierarchy of an SPD CSR matrix, flattened for the numba V-cycle.

    ``levels`` counts the levels (1: the matrix is small enough for a dense pseudo-inverse);
    ``n`` is the size of the finest level, which :meth:`solve` takes from the current matrix.
    """

    def __init__(self, A: sp.csr_matrix, max_coarse: int = MAX_COARSE) -> None:
        A = sp.csr_matrix(A, dtype=np.float64)
        self.n = A.shape[0]
        if self.n <= max_coarse:
            levels_A, Ps = [A], []
        else:
            ml = _smoothed_aggregation(A, max_coarse)  # pyamg is imported there: only large systems need it
            levels_A = [lv.A.tocsr() for lv in ml.levels]
            Ps = [lv.P.tocsr() for lv in ml.levels[:-1]]
        for M in levels_A + Ps:
            M.sum_duplicates()
            M.sort_indices()
        self.levels = len(levels_A)
        sizes = np.array([M.shape[0] for M in levels_A], dtype=np.int64)
        self.sizes, self.voff = sizes, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        mids = levels_A[1:-1]  # the smoothed coarse levels; level 0 is the current matrix, the last is dense
        # placeholders keep level l at index l of the offset arrays
        a = _stack([sp.csr_matrix((1, 1))] + mids)
        self._a = a
        self._dinv = np.zeros(self.voff[-1])
        self._diag = np.zeros(self.voff[-1], dtype=np.int64)  # each row's diagonal entry, in its level's CSR
        for lev, M in enumerate(mids, start=1):
            try:
                d, at = _inverse_diagonal(M.indptr, M.indices, M.data)
            except ValueError:
                raise ValueError("AMG coarse level with a non-positive diagonal (the matrix is not SPD)") from None
            self._dinv[self.voff[lev]:self.voff[lev + 1]] = d
            self._diag[self.voff[lev]:self.voff[lev + 1]] = at
        self._p = _stack(Ps)
        self._r = _stack([P.T.tocsr() for P in Ps])
        self._coarse = _pinvh(levels_A[-1].toarray())
        self.nnz = int(sum(M.nnz for M in levels_A))

    def _args(self):
        aptr, aidx, aval, aoff, annz = self._a
        pptr, pidx, pval, poff, pnnz = self._p
        rptr, ridx, rval, roff, rnnz = self._r
        return (self.sizes, self.voff, aptr, aidx, aval, aoff, annz, self._dinv, self._diag, pptr, pidx, pval, poff, pnnz,
                rptr, ridx, rval, roff, rnnz, self._coarse)

    def precondition(self, A: sp.csr_matrix, r: np.ndarray) -> np.ndarray:
        """z = M r, one V-cycle with A (the current matrix, of the build's size) on the finest level."""
        A = self._check(A)
        z = np.empty(self.n)
        xs, bs, res = np.zeros(self.voff[-1]), np.zeros(self.voff[-1]), np.zeros(self.voff[-1])
        sval, sdinv, sdiag = _smoother(A)
        _vcycle(A.indptr, A.indices, sval, sdinv, sdiag, np.ascontiguousarray(r, dtype=np.float64), z,
                *self._args(), xs, bs, res)
        return z

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, rtol: float, maxiter: int,
              parallel: bool = False):
        """CG on A x = b preconditioned by the V-cycle: (x, iterations, converged)."""
        A = self._check(A)
        pcg = _amg_pcg_parallel if parallel else _amg_pcg_serial
        x, iterations, converged = pcg(A.indptr, A.indices, A.data, *_smoother(A), b, x0, float(rtol), int(maxiter),
                                       *self._args())
        return x, int(iterations), bool(converged)

    def _check(self, A) -> sp.csr_matrix:
        """A as the smoother needs it (canonical float64 CSR, :func:`mpsph.linalg._as_csr`), of the build's size."""
        if A.shape != (self.n, self.n):
            raise ValueError(f"matrix of shape {A.shape} for an AMG hierarchy of size {self.n}")
        return _as_csr(A, self.n)
