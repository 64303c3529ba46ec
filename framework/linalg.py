"""The sparse linear-algebra back end shared by every implicit stage (pressure, viscosity).

Matrices are SciPy CSR; symmetric positive definite systems are solved by conjugate gradients
preconditioned with smoothed-aggregation algebraic multigrid (pyamg) or Jacobi, warm-started
from the previous solution. The tolerance is on the relative residual |b - A x| / |b|.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

PRECONDITIONERS = ("amg", "jacobi", "none")


def _preconditioner(A: sp.csr_matrix, kind: str):
    if kind == "amg":
        import pyamg  # imported here: only implicit stages need it

        return pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=50).aspreconditioner(cycle="V")
    if kind == "jacobi":
        return sp.diags(1.0 / A.diagonal())
    if kind == "none":
        return None
    raise ValueError(f"unknown preconditioner {kind!r}; valid: {', '.join(PRECONDITIONERS)}")


@dataclass
class LinearSolve:
    """Result of one solve: the solution, Krylov iterations, the relative residual reached, converged."""

    x: np.ndarray
    iterations: int
    residual: float
    converged: bool


def solve_spd(A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None = None, *, rtol: float = 1e-8,
              maxiter: int = 1000, preconditioner: str = "amg") -> LinearSolve:
    """Solve A x = b for a symmetric positive definite CSR matrix A by preconditioned CG."""
    n = b.shape[0]
    bnorm = float(np.linalg.norm(b))
    if n == 0 or bnorm == 0.0:
        return LinearSolve(np.zeros(n), 0, 0.0, True)
    if x0 is None or x0.shape != b.shape or not np.all(np.isfinite(x0)):
        x0 = np.zeros(n)
    return _cg(A, b, x0, rtol, maxiter, _preconditioner(A, preconditioner))


def _cg(A, b, x0, rtol, maxiter, M) -> LinearSolve:
    bnorm = float(np.linalg.norm(b))
    count = [0]

    def _count(_xk):
        count[0] += 1

    x, info = spla.cg(A, b, x0=x0, rtol=rtol, atol=0.0, maxiter=maxiter, M=M, callback=_count)
    residual = float(np.linalg.norm(b - A @ x) / bnorm)
    return LinearSolve(x, count[0], residual, info == 0)


class SPDSolver:
    """A CG solver for a sequence of slowly changing SPD systems of one size (one per time step).

    The preconditioner (AMG hierarchy or Jacobi) is built for one matrix and reused for the next
    ones: CG stays correct with any fixed SPD preconditioner, only its iteration count grows. It
    is rebuilt when the size changes, every ``max_age`` solves, or when a solve needs more than
    ``growth`` times the iterations measured right after the last build. Each solve starts from the
    previous solution (warm start) unless ``x0`` is given. ``builds`` counts the rebuilds.
    """

    def __init__(self, preconditioner: str = "amg", *, rtol: float = 1e-8, maxiter: int = 1000,
                 max_age: int = 50, growth: float = 1.5) -> None:
        if preconditioner not in PRECONDITIONERS:
            raise ValueError(f"unknown preconditioner {preconditioner!r}; valid: {', '.join(PRECONDITIONERS)}")
        self.kind, self.rtol, self.maxiter, self.max_age, self.growth = preconditioner, rtol, maxiter, max_age, growth
        self.builds = 0
        self._M = None
        self._age = 0
        self._base_iterations = 0
        self._last: np.ndarray | None = None

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None = None) -> LinearSolve:
        n = b.shape[0]
        if x0 is None:
            x0 = self._last if self._last is not None and self._last.shape == b.shape else None
        if x0 is None or not np.all(np.isfinite(x0)):
            x0 = np.zeros(n)
        if np.linalg.norm(b) == 0.0:
            out = LinearSolve(np.zeros(n), 0, 0.0, True)
        else:
            fresh = self._M is None or self._size != n or self._age >= self.max_age
            if fresh:
                self._build(A)
            out = _cg(A, b, x0, self.rtol, self.maxiter, self._M)
            self._age += 1
            if fresh:
                self._base_iterations = max(out.iterations, 1)
            elif out.iterations > self.growth * self._base_iterations + 2 or not out.converged:
                self._build(A)
                self._base_iterations = max(out.iterations, 1)
        self._last = out.x
        return out

    def _build(self, A: sp.csr_matrix) -> None:
        self._M, self._size, self._age = _preconditioner(A, self.kind), A.shape[0], 0
        self.builds += 1
