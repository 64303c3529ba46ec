"""The sparse linear-algebra back end shared by every implicit stage (pressure, viscosity).

Matrices are SciPy CSR; symmetric positive definite systems are solved by conjugate gradients,
warm-started from the previous solution. The tolerance is on the relative residual |b - A x| / |b|.

Two back ends:

* ``"jacobi"`` / ``"none"``: CG with a Jacobi (or no) preconditioner written entirely in numba,
  so an iteration costs one SpMV (rows in parallel for larger matrices) and three vector passes
  and no Python call.
* ``"ssor"``: CG preconditioned by symmetric SOR (``SSOR_OMEGA``) with Eisenstat's trick
  (S. C. Eisenstat, SIAM J. Sci. Stat. Comput. 2 (1981) 1-4): CG runs on the split system
  H L~^-1 A U~^-1 H, L~ = D/omega + L, U~ = D/omega + U, H = (D/omega)^1/2, whose product is one
  backward and one forward triangular sweep (one pass over the matrix, as one SpMV), and it takes
  about half Jacobi-CG's iterations. Serial (the sweeps are).
* ``"dilu"``: the same CG with M = (D~ + L) D~^-1 (D~ + U), D~ the diagonal of a relaxed modified
  D-ILU factorisation (R. Barrett et al., *Templates for the Solution of Linear Systems*, SIAM 1994,
  section 3.4.2: D-ILU, the only fill kept on the diagonal, and Eisenstat's trick for it; I.
  Gustafsson, BIT 18 (1978) 142-156: the modified factorisation, which keeps A's row sums; O.
  Axelsson & G. Lindskog, Numer. Math. 48 (1986) 479-498: relaxed between the two by
  ``DILU_RELAXATION``). The same cost an iteration as ``"ssor"``, and a pass over the lower triangle
  more a solve (about one iteration's time), for 0.82-0.96 of SSOR-CG's iterations on the flagship's
  pressure systems: it pays where SSOR-CG needs many iterations (ISPH's systems).
* ``"amg"``: CG preconditioned with a smoothed-aggregation AMG V-cycle (``mpsph.amg``: pyamg
  builds the hierarchy, the cycle and the CG loop run in numba). Its iteration count hardly grows
  with the size, so it wins for large systems.

``"auto"`` picks ``"amg"`` from ``AUTO_AMG_THRESHOLD`` unknowns on and ``"ssor"`` below, which an
``SPDSolver`` replaces by ``"dilu"`` while its recent solves needed more than ``DILU_ABOVE`` iterations.
"""
from __future__ import annotations

import types
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    from .amg import Hierarchy

PRECONDITIONERS = ("auto", "amg", "dilu", "ssor", "jacobi", "none")

# "auto" uses AMG from this many unknowns on. Measured on the flagship dam break's pressure systems
# (30 consecutive steps replayed through SPDSolver, set-up amortised as it builds: once here; rtol
# 1e-8, one thread, median of 3, 2 cores loaded ~2.3x; studies/benchmarks/bench_solver.py --kinds
# amg jacobi), ms per solve wall (CPU), CG iterations:
#                               unknowns   numba Jacobi-CG        numba AMG-CG (mpsph.amg)
#    traditional_mps l0 10 mm     2,624    8.2 (4.3), 30.8 it.      7.6 (4.1), 6.1 it.
#    isph            l0 10 mm     2,624    5.7 (2.9), 42.3 it.      4.8 (2.6), 6.4 it.
#    traditional_mps l0 4.4 mm   11,879   70.0 (34.7), 50.7 it.    45.5 (22.3), 6.0 it.
#    isph            l0 4.4 mm   11,879   66.5 (29.8), 88.6 it.    38.8 (16.4), 7.5 it.
# AMG breaks even near the flagship's 2,624 unknowns and is 0.54-0.61 of Jacobi at 11,879.
# (With pyamg's Python V-cycle the break-even was near 15,000 unknowns.) Below the threshold "auto"
# is SSOR-CG, 0.45-0.64 of Jacobi-CG and 0.64-0.78 of AMG-CG at 2,624 unknowns, but 1.2-1.7 times
# AMG-CG at 11,879 (one flagship system each, 17 December; docs/performance.md item 18).
AUTO_AMG_THRESHOLD = 5_000

# The relaxation factor of the "ssor" preconditioner. Flagship pressure systems (the state after 60
# steps, warm start extrapolated, rtol 1e-8, one thread), CG iterations for omega = 1.0 / 1.2 / 1.4:
# traditional_mps 13/12/11, xiang_chen 12/12/13, xiang_chen_fs31 13/12/11, isph 15/15/16 at
# 2,624 unknowns (Jacobi-CG 27, 20, 27, 33); traditional_mps 20/17/16 and isph 36/31/27 at 11,879
# (Jacobi-CG 42 and 78). Later in a run the systems are harder and prefer a larger omega: at t = 0.3-0.45 s
# (ten consecutive systems each) 16.4/15.0 (1.2/1.4) for traditional_mps and 38.4/35.2 for isph,
# 1.5 within 0.3 of 1.4 and 1.6 worse; whole flagship runs to 0.6 s (studies/benchmarks/bench_run.py),
# mean iterations a step at 1.2 and 1.4: traditional_mps 17.0/15.5, xiang_chen 16.1/15.2,
# xiang_chen_fs31 17.4/16.2, xiang_chen_split 14.4/13.2, isph 38.4/35.3, isph_split 36.0/32.5, the
# fronts at 0.6 s within 2e-5 of each other.
SSOR_OMEGA = 1.4

# The relaxation alpha of the "dilu" preconditioner (0: D-ILU, 1: modified D-ILU). Thirty recorded
# flagship pressure systems a method (ten consecutive from t = 0.1, 0.3 and 0.5 s, the study's
# tolerances, warm starts as in the run), mean CG iterations for alpha = 0 / 0.5 / 0.8 / 0.9 / 0.95 /
# 0.98 / 1: traditional_mps 13.6/11.8/10.2/9.4/9.5/10.4/13.2, isph 42.8/37.6/32.5/30.4/29.9/31.7/59.3,
# against SSOR-CG's 10.9 and 36.2 (docs/performance.md, twelfth session). The diagonal divided by an
# omega > 1 as in SSOR (1.1, 1.2) made some D~_i negative on most of these systems.
DILU_RELAXATION = 0.95

# An SPDSolver with "auto" solves its small systems by D-ILU-CG instead of SSOR-CG while the mean
# iterations of its last ten solves exceed this. Inside flagship runs (t = 0.3 s, one thread, blocks of
# 20 steps alternating between the two in one process, medians of 15): ISPH 36.0 -> 29.7 iterations a
# step, the solve 0.86 and the step 0.95 of SSOR's; classic MPS 9.3 -> 8.9, the solve 1.02 (the
# extra pass costs more than the iterations it saves); xiang_chen 1.04.
DILU_ABOVE = 20

# The numba CG runs the SpMV rows in parallel (prange) from this many stored entries on, when
# numba has more than one thread. Speed-up of a whole solve on 2 threads (3 runs, idle machine):
# 1.0 at 12k entries (n = 484), 1.2-1.35 at 27k-55k (n = 1,024-2,025), 1.35-1.55 at 84k-141k,
# 1.45-1.65 at 283k (n = 10,000). Caveat: when other processes keep the cores busy, each SpMV
# waits for a descheduled worker and the solve was 2-25x slower than serial; it is also slowed for
# ~0.1 s after a NumPy BLAS call on a vector longer than 10,000, while OpenBLAS's threads spin
# (78 ms instead of 33 ms, serial 46 ms, at n = 10,000). NUMBA_NUM_THREADS=1 selects serial.
PARALLEL_NNZ = 25_000


# ----------------------------------------------------------------------------------------------
# numba kernels. Indices are cast to unsigned before indexing so that numba emits no
# negative-index wraparound code (with it the SpMV was ~2.5x slower than SciPy's; without, equal).

@nb.njit(cache=True)
def _squared_norm(b):
    """|b|^2 (the CG kernels stop at |r|^2 <= rtol^2 |b|^2)."""
    bb = 0.0
    for i in range(b.shape[0]):
        bb += b[i] * b[i]
    return bb


@nb.njit(cache=True)
def _spmv(indptr, indices, data, x, out):
    """out = A x for A in CSR (indptr, indices, data)."""
    for i in range(out.shape[0]):
        s = 0.0
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            s += data[k] * x[np.uint64(indices[k])]
        out[i] = s


@nb.njit(cache=True)
def _inverse_diagonal(indptr, indices, data):
    """(1 / diag(A), the position of each row's diagonal entry) for A in canonical CSR (each row's
    columns ascending, none twice: :func:`_as_csr` makes it so), the entry found by bisection instead
    of a scan of the row (8.7 ms -> a fraction on a 99,431-row pressure matrix of 4.6 million
    entries). Raises if a diagonal entry is missing or not > 0 (an SPD matrix has them): the Jacobi
    preconditioner, and the smoother of mpsph.amg, whose sweeps split each row at the diagonal."""
    n = indptr.shape[0] - 1
    d = np.empty(n)
    at = np.empty(n, dtype=np.int64)
    for i in range(n):
        lo, hi = indptr[i], indptr[i + 1]
        while lo < hi:
            mid = (lo + hi) // 2
            if indices[mid] < i:
                lo = mid + 1
            else:
                hi = mid
        if not (lo < indptr[i + 1] and indices[lo] == i and data[lo] > 0.0):
            raise ValueError("Jacobi and AMG preconditioning need a positive diagonal (the matrix is not SPD)")
        d[i] = 1.0 / data[lo]
        at[i] = lo
    return d, at


@nb.njit(cache=True)
def _scatter_rows(x, row_of, shift, clip):
    n = row_of.shape[0]
    out = np.empty(n)
    for i in range(n):
        r = row_of[i]
        v = 0.0
        if r >= 0:
            v = x[r] - shift
        if clip and not (v > 0.0 or v != v):  # NumPy's maximum(v, 0): NaN kept, -0 and 0 give +0
            v = 0.0
        out[i] = v
    return out


def scatter_rows(x: np.ndarray, row_of: np.ndarray, shift: float = 0.0, clip: bool = False) -> np.ndarray:
    """The solution x of a system on rows back on the particles: x[row_of[i]] - shift where row_of[i] >= 0,
    0 elsewhere, and with ``clip`` no value below 0 (NumPy's ``maximum(., 0)``: NaN kept). The same
    numbers as ``p = zeros(n); p[rows] = x; p[rows] -= shift; maximum(p, 0, out=p)`` in one pass."""
    return _scatter_rows(np.ascontiguousarray(x, dtype=np.float64), row_of, float(shift), bool(clip))


@nb.njit(cache=True)
def _recorded_diagonal(indptr, indices, data, at):
    """(1 / diag(A), whether ``at`` holds every row's diagonal position and the diagonal is > 0): the
    positions :func:`pairwise_matrix` recorded, checked in one pass over the rows."""
    n = indptr.shape[0] - 1
    d = np.empty(n)
    for i in range(n):
        k = at[i]
        if not (indptr[i] <= k < indptr[i + 1] and indices[k] == i and data[k] > 0.0):
            return d, False
        d[i] = 1.0 / data[k]
    return d, True


def diagonal_of(A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """(1 / diag(A), each row's diagonal position) of a canonical CSR matrix: from the positions
    :func:`pairwise_matrix` records on its matrices (``A.diagonal_at``) where they still hold, else by
    bisection (:func:`_inverse_diagonal`, which raises on a diagonal entry missing or not > 0)."""
    at = getattr(A, "diagonal_at", None)
    if at is not None and at.shape == (A.shape[0],):
        d, ok = _recorded_diagonal(A.indptr, A.indices, A.data, at)
        if ok:
            return d, at
    return _inverse_diagonal(A.indptr, A.indices, A.data)


def _pcg_py(indptr, indices, data, dinv, b, x0, rtol, maxiter):
    """Preconditioned CG for A x = b with M^-1 = diag(dinv), from x0 (not modified).

    Stops when the recursively updated residual r satisfies |r| <= rtol |b|, after ``maxiter``
    iterations, or on breakdown (p.Ap <= 0 or not finite: A is not SPD). Returns
    (x, iterations, converged). Only the SpMV rows are a ``prange``; the dot products are serial
    loops, so the parallel build gives bitwise the serial result whatever the number of threads.
    """
    n = b.shape[0]
    x = x0.copy()
    r = np.empty(n)
    p = np.empty(n)
    q = np.empty(n)
    bb = _squared_norm(b)
    if bb == 0.0:  # x = 0
        return np.zeros(n), 0, True
    tol2 = rtol * rtol * bb
    _spmv(indptr, indices, data, x, q)
    rr = 0.0
    rz = 0.0
    for i in range(n):
        ri = b[i] - q[i]
        r[i] = ri
        zi = dinv[i] * ri
        p[i] = zi
        rr += ri * ri
        rz += ri * zi
    if rr <= tol2:
        return x, 0, True
    for it in range(1, maxiter + 1):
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
        rz_new = 0.0
        for i in range(n):
            x[i] += alpha * p[i]
            ri = r[i] - alpha * q[i]
            r[i] = ri
            rr += ri * ri
            rz_new += dinv[i] * ri * ri
        if rr <= tol2:
            return x, it, True
        if not np.isfinite(rr):
            return x, it, False
        beta = rz_new / rz
        rz = rz_new
        for i in range(n):
            p[i] = dinv[i] * r[i] + beta * p[i]
    return x, maxiter, False


def _renamed(f, name: str):
    """A copy of function f under another name, so that two numba builds of it (serial and
    parallel) get separate cache files instead of overwriting each other's."""
    g = types.FunctionType(f.__code__, f.__globals__, name, f.__defaults__, f.__closure__)
    g.__qualname__ = name
    return g


# Two builds of one body: in the serial one ``prange`` is ``range``. (A serial kernel calling a
# separate parallel SpMV would be simpler but segfaults when loaded from numba's cache,
# numba issue #8578.)
_pcg_serial = nb.njit(cache=True)(_renamed(_pcg_py, "_pcg_serial"))
_pcg_parallel = nb.njit(cache=True, parallel=True)(_renamed(_pcg_py, "_pcg_parallel"))


def _pcg_jacobi(indptr, indices, data, b, x0, rtol, maxiter, parallel=False):
    """Jacobi-preconditioned CG for the CSR matrix (indptr, indices, data): (x, iterations, converged)."""
    pcg = _pcg_parallel if parallel else _pcg_serial
    n = indptr.shape[0] - 1
    A = _as_csr(sp.csr_matrix((data, indices, indptr), shape=(n, n)), n)
    return pcg(A.indptr, A.indices, A.data, _inverse_diagonal(A.indptr, A.indices, A.data)[0], b, x0, rtol, maxiter)


@nb.njit(cache=True)
def _residual(indptr, indices, data, b, x, r):
    """r = b - A x (each row's products subtracted from b_i in turn); returns |r|^2."""
    rr = 0.0
    for i in range(b.shape[0]):
        s = b[i]
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            s -= data[k] * x[np.uint64(indices[k])]
        r[i] = s
        rr += s * s
    return rr


@nb.njit(cache=True)
def _upper_solve(indptr, indices, data, at, dinv, w, t):
    """t = U~^-1 w (U~ = D~ + U, ``dinv`` = 1/D~_i: omega/d_i for SSOR), rows backwards; each row's entries from
    its end, so that the neighbour just solved for (column i + 1, last in a sorted row) comes last
    in the sum and the next row waits the least (with the multiplication by omega/d_i instead of a
    division, the whole SSOR-CG solve of a flagship pressure system took 1.09 ms instead of 1.98)."""
    for i in range(w.shape[0] - 1, -1, -1):
        s = w[i]
        k = np.int64(indptr[i + 1]) - 1
        while k > at[i]:
            s -= data[np.uint64(k)] * t[np.uint64(indices[np.uint64(k)])]
            k -= 1
        t[i] = s * dinv[i]


@nb.njit(cache=True)
def _ssor_pcg(indptr, indices, data, at, b, x0, omega, rtol, maxiter):
    """CG preconditioned by SSOR, D~ = D/omega (:func:`_eisenstat_pcg`; ``at``: each row's diagonal
    position, :func:`_inverse_diagonal`)."""
    n = b.shape[0]
    dinv = np.empty(n)  # omega / d_i
    h = np.empty(n)     # (d_i / omega)^1/2
    kd = np.empty(n)    # K = 2 D/omega - D = (2 - omega) D/omega
    for i in range(n):
        dinv[i] = omega / data[np.uint64(at[i])]
        h[i] = np.sqrt(1.0 / dinv[i])
        kd[i] = (2.0 - omega) / dinv[i]
    return _eisenstat_pcg(indptr, indices, data, at, dinv, h, kd, b, x0, rtol, maxiter)


@nb.njit(cache=True)
def _dilu_diagonal(indptr, indices, data, at, alpha):
    """(1/D~, D~^1/2, 2 D~ - D, all D~_i > 0) of the relaxed modified D-ILU (module docstring):
    D~_i = a_ii - sum_{j<i} a_ij ((1 - alpha) a_ji + alpha s_j) / D~_j, s_j the sum of row j's
    entries right of its diagonal (alpha = 0: D-ILU, diag(M) = diag(A); alpha = 1: M's row sums are
    A's), for a symmetric A. One pass over the lower triangle, in order; it stops at the first D~_i
    not > 0, which for an SPD M-matrix (the particle Laplacians) does not happen."""
    n = at.shape[0]
    dinv = np.empty(n)
    h = np.empty(n)
    kd = np.empty(n)
    g = np.empty(n)  # alpha s_j / D~_j
    for i in range(n):
        s = 0.0
        for k in range(np.uint64(at[i] + 1), np.uint64(indptr[i + 1])):
            s += data[k]
        g[i] = alpha * s
    keep = 1.0 - alpha
    for i in range(n):
        d = data[np.uint64(at[i])]
        t = d
        for k in range(np.uint64(indptr[i]), np.uint64(at[i])):
            j = np.uint64(indices[k])
            a = data[k]
            t -= a * (keep * a * dinv[j] + g[j])  # a_ji = a_ij
        if not (t > 0.0 and t < np.inf):
            return dinv, h, kd, False
        dinv[i] = 1.0 / t
        g[i] *= dinv[i]
        h[i] = np.sqrt(t)
        kd[i] = 2.0 * t - d
    return dinv, h, kd, True


@nb.njit(cache=True)
def _dilu_pcg(indptr, indices, data, at, b, x0, alpha, rtol, maxiter):
    """CG preconditioned by the relaxed modified D-ILU (:func:`_dilu_diagonal`, :func:`_eisenstat_pcg`);
    the iterations returned as -1 (nothing solved) where a D~_i is not > 0."""
    dinv, h, kd, ok = _dilu_diagonal(indptr, indices, data, at, alpha)
    if not ok:
        return x0.copy(), -1, False, -1.0
    return _eisenstat_pcg(indptr, indices, data, at, dinv, h, kd, b, x0, rtol, maxiter)


@nb.njit(cache=True)
def _eisenstat_pcg(indptr, indices, data, at, dinv, h, kd, b, x0, rtol, maxiter):
    """CG preconditioned by M = (D~ + L) D~^-1 (D~ + U) by Eisenstat's trick (module docstring), from x0.

    ``at`` holds each row's diagonal position (rows sorted); ``dinv`` = 1/D~, ``h`` = D~^1/2 and ``kd``
    = 2 D~ - D per row (:func:`_ssor_pcg`, :func:`_dilu_pcg`). CG runs on z = H^-1 U~ x with the
    residual rh = H L~^-1 r (L~ = D~ + L, U~ = D~ + U, H = D~^1/2); with t = U~^-1 H p the product is
    H (t + L~^-1 (H p - K t)). The stopping test is on the true residual
    |b - A x| <= rtol |b|: CG watches |rh| scaled by |r|/|rh| as last measured, and when that says
    converged, x is formed and its residual computed (once per solve, as a rule); if it is not yet
    below the tolerance the ratio is updated and CG goes on. Returns (x, iterations, converged,
    |b - A x| / |b| as measured at the end, or -1 where it was not: breakdown, the iteration limit).
    """
    n = b.shape[0]
    bb = _squared_norm(b)
    if bb == 0.0:  # x = 0
        return np.zeros(n), 0, True, 0.0
    tol2 = rtol * rtol * bb
    x = x0.copy()
    r = np.empty(n)
    rr_true = _residual(indptr, indices, data, b, x, r)
    if rr_true <= tol2:
        return x, 0, True, np.sqrt(rr_true / bb)
    z = np.empty(n)  # H^-1 U~ x0
    for i in range(n):
        s = x[i] / dinv[i]
        for k in range(np.uint64(at[i] + 1), np.uint64(indptr[i + 1])):
            s += data[k] * x[np.uint64(indices[k])]
        z[i] = s / h[i]
    for i in range(n):  # rh = H L~^-1 r, in place (row i reads the rows before it, already solved)
        s = r[i]
        for k in range(np.uint64(indptr[i]), np.uint64(at[i])):
            s -= data[k] * r[np.uint64(indices[k])]
        r[i] = s * dinv[i]
    rr = 0.0
    for i in range(n):
        r[i] *= h[i]
        rr += r[i] * r[i]
    ratio = rr_true / rr
    p = r.copy()
    w = np.empty(n)   # scratch of _ssor_x
    t = np.empty(n)
    q = np.empty(n)   # L~^-1 (H p - K t), row by row
    qh = np.empty(n)  # the product H (t + q)
    beta = 0.0
    # three passes an iteration: the last iteration's p = r + beta p formed in the backward sweep where
    # row i first reads it, H p formed where it is read (twice, the same product), and H (t + q) and
    # p . H (t + q) in the forward sweep as each row is solved; the same operations in the same order
    # as six separate loops, in 0.97-0.98 of the time (ten flagship systems of classic MPS and ISPH)
    for it in range(1, maxiter + 1):
        for i in range(n - 1, -1, -1):  # t = U~^-1 H p (_upper_solve)
            if it > 1:
                p[i] = r[i] + beta * p[i]
            s = h[i] * p[i]
            k = np.int64(indptr[i + 1]) - 1
            while k > at[i]:
                s -= data[np.uint64(k)] * t[np.uint64(indices[np.uint64(k)])]
                k -= 1
            t[i] = s * dinv[i]
        pq = 0.0
        for i in range(n):
            s = h[i] * p[i] - kd[i] * t[i]
            for k in range(np.uint64(indptr[i]), np.uint64(at[i])):
                s -= data[k] * q[np.uint64(indices[k])]
            qi = s * dinv[i]
            q[i] = qi
            v = h[i] * (t[i] + qi)
            qh[i] = v
            pq += p[i] * v
        if not (pq > 0.0 and np.isfinite(pq)):
            return _ssor_x(indptr, indices, data, at, dinv, h, z, w), it - 1, False, -1.0
        alpha = rr / pq
        rr_new = 0.0
        for i in range(n):
            z[i] += alpha * p[i]
            r[i] -= alpha * qh[i]
            rr_new += r[i] * r[i]
        if not np.isfinite(rr_new):
            return _ssor_x(indptr, indices, data, at, dinv, h, z, w), it, False, -1.0
        if rr_new * ratio <= tol2:
            x = _ssor_x(indptr, indices, data, at, dinv, h, z, w)
            rr_true = _residual(indptr, indices, data, b, x, q)  # q: scratch, formed anew next iteration
            if rr_true <= tol2:
                return x, it, True, np.sqrt(rr_true / bb)
            ratio = rr_true / rr_new
        beta = rr_new / rr
        rr = rr_new
    return _ssor_x(indptr, indices, data, at, dinv, h, z, w), maxiter, False, -1.0


@nb.njit(cache=True)
def _ssor_x(indptr, indices, data, at, dinv, h, z, w):
    """x = U~^-1 H z (``w`` is scratch)."""
    x = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        w[i] = h[i] * z[i]
    _upper_solve(indptr, indices, data, at, dinv, w, x)
    return x


@nb.njit(cache=True)
def _relative_residual(indptr, indices, data, b, x):
    """|b - A x| / |b| (in numba: a NumPy norm of a long vector would wake OpenBLAS's threads,
    which then spin and slow the next parallel kernel about 2x)."""
    q = np.empty(b.shape[0])
    _spmv(indptr, indices, data, x, q)
    rr = 0.0
    bb = 0.0
    for i in range(b.shape[0]):
        d = b[i] - q[i]
        rr += d * d
        bb += b[i] * b[i]
    return np.sqrt(rr / bb)


# ----------------------------------------------------------------------------------------------

@dataclass
class LinearSolve:
    """Result of one solve: the solution, Krylov iterations, the relative residual reached, converged."""

    x: np.ndarray
    iterations: int
    residual: float
    converged: bool


def _check_kind(kind: str) -> None:
    if kind not in PRECONDITIONERS:
        raise ValueError(f"unknown preconditioner {kind!r}; valid: {', '.join(PRECONDITIONERS)}")


def _resolve(kind: str, n: int) -> str:
    """The preconditioner actually used for ``n`` unknowns ("auto" resolved by size)."""
    _check_kind(kind)
    if kind == "auto":
        return "amg" if n >= AUTO_AMG_THRESHOLD else "ssor"
    return kind


def _amg(A: sp.csr_matrix) -> Hierarchy:
    from .amg import Hierarchy  # here: mpsph.amg builds on this module's kernels

    return Hierarchy(A)


def solve_spd(A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None = None, *, rtol: float = 1e-8,
              maxiter: int = 1000, preconditioner: str = "amg") -> LinearSolve:
    """Solve A x = b for a symmetric positive definite CSR matrix A by preconditioned CG.

    Stops at |b - A x| <= rtol |b| or after ``maxiter`` iterations; ``preconditioner`` is one of
    ``PRECONDITIONERS``. An AMG hierarchy is built for this one solve (see ``SPDSolver`` to reuse it).
    """
    kind = _resolve(preconditioner, b.shape[0])
    b, x0 = _prepare(b, x0)
    if b.shape[0] == 0 or not np.any(b):
        return LinearSolve(np.zeros(b.shape[0]), 0, 0.0, True)
    A = _as_csr(A, b.shape[0])
    if kind == "amg":
        return _amg_cg(A, b, x0, rtol, maxiter, _amg(A))
    return _numba_cg(A, b, x0, rtol, maxiter, kind)


def _prepare(b, x0):
    b = np.ascontiguousarray(b, dtype=np.float64)
    if x0 is None or x0.shape != b.shape or not np.all(np.isfinite(x0)):
        x0 = np.zeros(b.shape[0])
    return b, np.ascontiguousarray(x0, dtype=np.float64)


def _as_csr(A, n: int) -> sp.csr_matrix:
    """A as float64 CSR in canonical form (rows sorted, no entry twice: a copy if it was not), checked
    to be n x n (the numba kernels do not bounds-check)."""
    if not sp.issparse(A) or A.format != "csr":
        A = sp.csr_matrix(A)
    if A.data.dtype != np.float64:
        A = A.astype(np.float64)
    if not A.has_canonical_format:
        A = A.copy()
        A.sum_duplicates()
    if A.shape != (n, n):
        raise ValueError(f"matrix of shape {A.shape} for a right-hand side of length {n}")
    return A


def _numba_cg(A: sp.csr_matrix, b, x0, rtol, maxiter, kind: str) -> LinearSolve:
    """CG in numba: D-ILU- ("dilu"), SSOR- ("ssor") or Jacobi-preconditioned ("jacobi"), or
    unpreconditioned ("none"). Where D-ILU finds a D~_i not > 0 (a matrix that is not an M-matrix),
    the solve is SSOR-CG's."""
    args = (A.indptr, A.indices, A.data)
    if kind in ("dilu", "ssor"):
        at = diagonal_of(A)[1]
        iterations = -1
        if kind == "dilu":
            x, iterations, converged, residual = _dilu_pcg(*args, at, b, x0, DILU_RELAXATION, float(rtol), int(maxiter))
        if iterations < 0:
            x, iterations, converged, residual = _ssor_pcg(*args, at, b, x0, SSOR_OMEGA, float(rtol), int(maxiter))
        if residual < 0.0:  # not measured at the exit (the solve's own check measured it otherwise)
            residual = _relative_residual(*args, b, x)
        return LinearSolve(x, int(iterations), float(residual), bool(converged))
    dinv = diagonal_of(A)[0] if kind == "jacobi" else np.ones(b.shape[0])
    pcg = _pcg_parallel if _parallel(A) else _pcg_serial
    x, iterations, converged = pcg(*args, dinv, b, x0, float(rtol), int(maxiter))
    residual = _relative_residual(*args, b, x)
    return LinearSolve(x, int(iterations), float(residual), bool(converged))


def _parallel(A) -> bool:
    return A.nnz >= PARALLEL_NNZ and nb.get_num_threads() > 1


def _amg_cg(A: sp.csr_matrix, b, x0, rtol, maxiter, hierarchy: Hierarchy) -> LinearSolve:
    """CG in numba preconditioned by the numba V-cycle over ``hierarchy`` (mpsph.amg)."""
    x, iterations, converged = hierarchy.solve(A, b, x0, rtol, maxiter, _parallel(A))
    residual = _relative_residual(A.indptr, A.indices, A.data, b, x)
    return LinearSolve(x, iterations, float(residual), converged)


class SPDSolver:
    """A CG solver for a sequence of slowly changing SPD systems of one size (one per time step).

    The AMG hierarchy is built for one matrix and reused for the next ones: its V-cycle smooths the
    current matrix on the finest level (``mpsph.amg``), so it stays an SPD preconditioner for any
    SPD matrix of that size (a free surface that moves only changes which rows are identity rows;
    the size, the non-dummy particles, stays), and CG stays correct; only its iteration count grows.
    On the flagship dam break it was built at most once in 30 steps at 51,620 and 103,719
    particles (``studies/benchmarks/bench_solver.py``). It is rebuilt when the size changes, every
    ``max_age`` solves, or when a solve needs more than ``growth`` times the iterations measured
    right after the last build ("auto" is also re-resolved then). SSOR and Jacobi take
    the diagonal of each new matrix, so their "build" only records the size. Unless ``x0`` is given,
    each solve starts from the linear extrapolation 2 x_{k-1} - x_{k-2} of the last two solutions
    (``extrapolate``; on the flagship dam break it cuts the Jacobi-CG iterations at rtol 1e-8 from
    33 to 28 for the MPS pressure and from 73 to 67 for ISPH's, against 62 and 117 from zero), or
    from the last one. The result meets ``rtol`` either way. ``builds`` counts the (re)builds.
    """

    def __init__(self, preconditioner: str = "amg", *, rtol: float = 1e-8, maxiter: int = 1000,
                 max_age: int = 50, growth: float = 1.5, extrapolate: bool = True) -> None:
        _check_kind(preconditioner)
        self.kind, self.rtol, self.maxiter, self.max_age, self.growth = preconditioner, rtol, maxiter, max_age, growth
        self.extrapolate = extrapolate
        self._before: np.ndarray | None = None
        self.builds = 0
        self._active: str | None = None  # the resolved kind of the current build
        self._M = None
        self._size = -1
        self._age = 0
        self._base_iterations = 0
        self._last: np.ndarray | None = None
        self._recent: deque[int] = deque(maxlen=10)  # the iterations of the last ten solves ("auto": SSOR or D-ILU)
        self._used: str | None = None  # the preconditioner of the last solve

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None = None) -> LinearSolve:
        """Solve A x = b to the relative residual ``rtol``, from x0 or the previous solution."""
        if x0 is None and self._last is not None and self._last.shape == b.shape:
            x0 = self._last
            if self.extrapolate and self._before is not None and self._before.shape == b.shape:
                x0 = 2.0 * self._last - self._before
        b, x0 = _prepare(b, x0)
        n = b.shape[0]
        if n == 0 or not np.any(b):
            out = LinearSolve(np.zeros(n), 0, 0.0, True)
        else:
            A = _as_csr(A, n)
            fresh = self._active is None or self._size != n or self._age >= self.max_age
            if fresh:
                self._build(A)
            out = self._solve(A, b, x0)
            self._age += 1
            if fresh:
                self._base_iterations = max(out.iterations, 1)
            elif out.iterations > self.growth * self._base_iterations + 2 or not out.converged:
                self._build(A)
                self._base_iterations = max(out.iterations, 1)
        self._before, self._last = self._last, out.x
        self._recent.append(out.iterations)
        return out

    def _solve(self, A, b, x0) -> LinearSolve:
        kind = self._active
        if kind == "ssor" and self.kind == "auto" and sum(self._recent) > DILU_ABOVE * len(self._recent):
            kind = "dilu"
        self._used = kind
        if kind == "amg":
            return _amg_cg(A, b, x0, self.rtol, self.maxiter, self._M)
        return _numba_cg(A, b, x0, self.rtol, self.maxiter, kind)

    def _build(self, A: sp.csr_matrix) -> None:
        self._active = _resolve(self.kind, A.shape[0])
        self._M = _amg(A) if self._active == "amg" else None
        self._size, self._age = A.shape[0], 0
        self.builds += 1


@nb.njit(cache=True, inline="always")
def _matrix_row(indptr, indices, coef, scale, col, i, row, pos, diag_extra, cols, vals):
    """Write row ``row`` of A (particle i, not fixed) from position pos on: -c_ij at column col[j] for
    every neighbour j with a column (col[j] >= 0) and c_ij = scale coef_k != 0, and the diagonal
    diag_extra + sum_j c_ij where it belongs among them; a neighbour with col[j] = SKIPPED counts as
    c_ij = 0 (with ascending neighbour indices, as the neighbour search gives them, the row comes out
    sorted). Returns (the position after the row, the diagonal's position, whether the row's columns
    ascend without the diagonal's among them: then the row is sorted and canonical)."""
    p = np.uint64(pos)  # write positions unsigned, as the pair loops' indices (mpsph.neighbours)
    at = p
    placed = False
    diag = diag_extra
    last = -1
    ascending = True
    for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
        cj = col[np.uint64(indices[k])]
        if cj == SKIPPED:
            continue
        c = scale * coef[k]
        if c == 0.0:
            continue
        diag += c
        if cj >= 0:
            ascending = ascending and cj > last and cj != row
            last = cj
            if not placed and cj > row:
                at, placed = p, True
                p += np.uint64(1)
            cols[p] = cj
            vals[p] = -c
            p += np.uint64(1)
    if not placed:
        at = p
        p += np.uint64(1)
    cols[at] = row
    vals[at] = diag
    return np.int64(p), np.int64(at), ascending


#: the column of a neighbour whose pairs count as c_ij = 0 in :func:`pairwise_matrix` (``skip``)
SKIPPED = -2


@nb.njit(cache=True)
def _columns(row_of, fixed, skip):
    """(each particle's column: its row, -1 if it has none (not a row, or fixed), SKIPPED if ``skip``;
    the number of rows; whether the rows are numbered 0, 1, ... in particle order; whether a skipped
    particle has a row, which pairwise_matrix refuses)."""
    n = row_of.shape[0]
    col = np.empty(n, dtype=np.int64)
    m = 0
    ordered = True
    bad = False
    for i in range(n):
        r = row_of[i]
        if r >= 0:
            ordered = ordered and r == m
            m += 1
        if skip[i]:
            col[i] = SKIPPED
            bad = bad or r >= 0
        else:
            col[i] = r if (r >= 0 and not fixed[i]) else -1
    return col, m, ordered, bad


@nb.njit(cache=True)
def _pairwise_csr(indptr, indices, coef, scale, row_of, fixed, col, m, diag_extra):
    """CSR arrays of A (see :func:`pairwise_matrix`; ``col`` and ``m`` from :func:`_columns`) for rows
    numbered in particle order (as every stage numbers them), in one pass into arrays of the largest
    size (pairs + rows), each neighbour's column looked up once. The same arrays to the bit in 0.42 of
    the time of the two passes (the flagship's 4.1 l0 pressure matrix, one thread, medians of 9)."""
    n = indptr.shape[0] - 1
    size = indices.shape[0] + m
    rowptr = np.empty(m + 1, dtype=np.int32)
    cols = np.empty(size, dtype=np.int32)
    vals = np.empty(size)
    diag_at = np.empty(m, dtype=np.int64)
    rowptr[0] = 0
    pos = 0
    unsorted = 0
    for i in range(n):
        row = row_of[i]
        if row < 0:
            continue
        if fixed[i]:
            cols[pos] = row
            vals[pos] = 1.0
            diag_at[row] = pos
            pos += 1
        else:
            pos, diag_at[row], ascending = _matrix_row(indptr, indices, coef, scale, col, i, row, pos, diag_extra,
                                                       cols, vals)
            unsorted += not ascending
        rowptr[row + 1] = pos
    return rowptr, cols[:pos], vals[:pos], diag_at, unsorted == 0


def _pairwise_csr_two_pass(indptr, indices, coef, scale, row_of, fixed, col, m, diag_extra):
    """CSR arrays of A (see :func:`pairwise_matrix`) for rows numbered in any order: a counting pass and
    a filling pass, each over the rows in parallel in the parallel build."""
    n = indptr.shape[0] - 1
    rowptr = np.zeros(m + 1, dtype=np.int32)
    for i in nb.prange(n):
        row = row_of[i]
        if row < 0:
            continue
        cnt = 1
        if not fixed[i]:
            for k in range(indptr[i], indptr[i + 1]):
                if col[indices[k]] >= 0 and scale * coef[k] != 0.0:
                    cnt += 1
        rowptr[row + 1] = cnt
    for r in range(m):
        rowptr[r + 1] += rowptr[r]
    cols = np.empty(rowptr[m], dtype=np.int32)
    vals = np.empty(rowptr[m])
    diag_at = np.empty(m, dtype=np.int64)
    unsorted = 0
    for i in nb.prange(n):
        row = row_of[i]
        if row < 0:
            continue
        if fixed[i]:
            cols[rowptr[row]] = row
            vals[rowptr[row]] = 1.0
            diag_at[row] = rowptr[row]
        else:
            _, diag_at[row], ascending = _matrix_row(indptr, indices, coef, scale, col, i, row, rowptr[row], diag_extra,
                                                     cols, vals)
            unsorted += not ascending
    return rowptr, cols, vals, diag_at, unsorted == 0


# as the CG kernels: a serial and a parallel build of one body (the serial one-pass assembly calls
# the serial one for rows in another order)
_pairwise_csr_any = nb.njit(cache=True)(_renamed(_pairwise_csr_two_pass, "_pairwise_csr_any"))
_pairwise_csr_parallel = nb.njit(cache=True, parallel=True)(_renamed(_pairwise_csr_two_pass, "_pairwise_csr_parallel"))


def pairwise_matrix(indptr, indices, coef, row_of, fixed, diagonal: float, *, scale: float = 1.0,
                    skip=None) -> sp.csr_matrix:
    """The SPD matrix of a pairwise-difference operator, sum_j c_ij (phi_j - phi_i), negated.

    c_ij = ``scale`` coef_k for pair k = (i, j), and 0 for a neighbour j with ``skip[j]`` (a boolean
    mask; such particles must have no row): ``scale`` and ``skip`` let a caller give the weights of
    its pairs as they are, instead of forming masked coefficients in a pass of their own (the same
    matrix to the bit as from ``skip_dummy(indptr, indices, kind, coef, scale)`` with skip = kind ==
    DUMMY). On the rows ``row_of[i] >= 0`` (numbered 0..m-1): A_ii = diagonal + sum_j c_ij and
    A_ij = -c_ij between free rows. A ``fixed`` row (a Dirichlet value, phi_i = 0) is an identity
    row and its column is dropped from the other rows, so A stays symmetric and keeps one size.
    Particles with ``row_of[i] < 0`` are left out; pairs with c_ij = 0 are skipped. The matrix is
    canonical (rows sorted, no entry twice); built from sorted pair rows in particle order, it also
    carries its diagonal positions (``diagonal_at``, which :func:`diagonal_of` checks and uses).
    """
    # 32-bit indices, which SciPy would otherwise convert to (a copy and a scan: 92 against 17 us for
    # the flagship's pressure matrix)
    if indices.shape[0] + indptr.shape[0] >= 2**31:
        raise ValueError(f"{indices.shape[0]} pairs: more than a matrix with 32-bit indices holds")
    # one pass; from three threads and PARALLEL_NNZ pairs, two passes over the rows in parallel. The two
    # passes do twice the work, so two threads do not pay for them: a jittered lattice at 4.1 l0, one
    # pass on one thread against two passes on two, 0.49 against 0.66 ms (3,249 particles), 8.7 against
    # 8.9 ms (51,529), 16.7 against 17.5 ms (103,684) (medians, 17 December)
    parallel = nb.get_num_threads() > 2 and indices.shape[0] >= PARALLEL_NNZ
    if skip is None:
        skip = np.zeros(row_of.shape[0], dtype=np.bool_)
    col, m, ordered, bad = _columns(row_of, fixed, skip)
    if bad:
        raise ValueError("pairwise_matrix: a particle in skip has a row (row_of >= 0); skipped particles have none")
    build = _pairwise_csr_parallel if parallel else (_pairwise_csr if ordered else _pairwise_csr_any)
    rowptr, cols, vals, diag_at, canonical = build(indptr, indices, coef, float(scale), row_of, fixed, col, m,
                                                   float(diagonal))
    m = rowptr.shape[0] - 1
    A = sp.csr_matrix((vals, cols, rowptr), shape=(m, m))
    if canonical:
        # every row's columns ascend, the diagonal's once (the neighbour search's sorted rows): say so,
        # instead of SciPy's check (110 against 36 us for building the flagship's pressure matrix), and
        # keep where the diagonals are for the solvers (diagonal_of)
        A.has_canonical_format = True
        A.diagonal_at = diag_at
    else:
        A.sum_duplicates()  # sorts the rows (and adds up a neighbour listed twice)
    return A
