"""Classic MPS: Koshizuka & Oka 1996 (Nucl. Sci. Eng. 123), with Koshizuka, Nobe & Oka 1998.

Weight (eq. 4 of Xiang & Chen 2012): w(r) = re/r - 1 for 0 < r < re, 0 beyond (dimensionless).

Operators on the pairs of one radius re (r_ij = r_j - r_i, d the dimension, n0 and lambda of the
initial square/cubic lattice for that re, :mod:`mpsph.lattice_constants`):
- number density     n_i = sum_{j != i} w_ij
- gradient           <grad phi>_i = (d/n0) sum_j (phi_j - phi_i) r_ij w_ij / |r_ij|^2
- pressure gradient  the same with phi_i replaced by min(phi_i, phi_j over the neighbours) (1998),
                     which keeps every pair force repulsive
- divergence         <div u>_i = (d/n0) sum_j (u_j - u_i) . r_ij w_ij / |r_ij|^2
- Laplacian          <lap phi>_i = (2d/(lambda n0)) sum_j (phi_j - phi_i) w_ij
- viscous term       (1/rho) (2d/(lambda n0)) sum_j mu_ij (u_j - u_i) w_ij, mu_ij the arithmetic or
                     harmonic mean of mu_i and mu_j ("traditional MPS" for a variable viscosity);
                     for a fluid-wall pair either that mean with the wall particle's own mu
                     (``wall_viscosity = "mean"``) or the fluid particle's mu (``"fluid"``, below)
Dummy particles count in the number density only; every other sum skips them.

lambda and n0 are the aligned lattice's. In shear flow the rows slide past one another, and averaged
over their relative offsets the second moment sum_j dy_j^2 w_ij the Laplacian measures u'' with is
1.3% below the lattice value at re = 2.1 l0 (0.3% at 3.1 l0, +0.08% at 4.1 l0) at any resolution:
steady plane Poiseuille flow runs 1.6% fast at the centreline with re = 2.1 l0 (predicted 1.69%,
tests/test_poiseuille.py), an error that does not fall with l0.

The viscosity of a wall particle: the gradient above has no wall rows, so the core's strain-rate
stage gives every wall particle mu(0), the largest viscosity of a shear-dependent law (2500 Pa s
for Papanastasiou with tau_B = 25 Pa, m = 100 s). With ``wall_viscosity = "mean"`` that value enters
the mean mu_ij of every fluid-wall pair (arithmetic: about mu(0)/2, harmonic: about 2 mu_i), which
couples the fluid to the wall far too strongly: the rows next to the wall stick to it. Steady
channel flows of classic MPS, 2D, re = 2.1 l0, implicit viscous step (studies/couette.yaml,
studies/bingham_poiseuille.yaml): Couette of a Papanastasiou Bingham fluid (tau_B = 25 Pa,
mu_B = 0.07 Pa s, m = 100 s) at 100 1/s, 16 particles across: wall stress +22%, interior shear
rate +82% (harmonic mean: +5%, +18%); with ``"fluid"`` +1.1% and -0.4%. Bingham plane Poiseuille,
y0/h = 0.6, 40 across, harmonic mean: plug speed -26% (``"fluid"``: +0.3%).
``"fluid"`` (the default) takes mu_ij = mu_i of the fluid particle for a pair with a WALL particle (the wall
particle sits on the wall plane, so the segment between them is fluid); it changes nothing for a
Newtonian fluid.

Pressure Poisson equation (projection; the 2014 Koshizuka-lab textbook code for its structure):
    <lap p>_i - (rho c / dt^2) p_i = -gamma (rho/dt^2) (n*_i - n0)/n0                (number_density)
    <lap p>_i - (rho c / dt^2) p_i = (rho/dt) <div u*>_i - gamma (rho/dt^2) (n*_i - n0)/n0   (mixed)
the second being the mixed source of Tanaka & Masunaga 2010 (J. Comput. Phys. 229), c the
compressibility (1/Pa) of Ikeda et al. 2001 and gamma the relaxation. p = 0 on free-surface
particles (Dirichlet); fluid and wall particles are unknowns. Without any free-surface particle
(a closed domain) p is defined up to a constant: the source's mean is removed and the pressure
shifted so that its minimum is 0. The matrix is symmetric positive
definite and solved by preconditioned CG (``preconditioner``: by default SSOR for the small systems,
D-ILU while their solves need many iterations, AMG for the large ones; mpsph.linalg), warm-started
from the last pressures.
Correction: u^{n+1} = u* - dt (1/rho) <grad p>, r^{n+1} = r* + dt (u^{n+1} - u*).
Collision (``collision``, the textbook code's): at x*, before the free-surface detection, each pair of
particles closer than collision_distance that approach each other loses (1 + restitution) of the
approach speed along the line between them (a fluid pair half each, a wall immovable); the moved
particles' x* shifts by dt times the velocity change.
"""
from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np

import mpsph
from mpsph.collision import CollisionParams, collide
from mpsph.pairwise import (apply_pairwise, pair_divergence, pair_gradient, row_sums,
                            skip_dummy, viscosity_coefficients, viscous_pairwise)
from mpsph.lattice_constants import lattice_constants
from mpsph.linalg import SPDSolver, scatter_rows


@nb.njit(cache=True, parallel=True)
def _mps_weight(r, re):
    w = np.empty_like(r)
    for k in nb.prange(r.size):
        w[k] = re / r[k] - 1.0 if 0.0 < r[k] < re else 0.0
    return w


@nb.njit(cache=True)
def _mps_weight_derivative(r, re):
    dw = np.zeros_like(r)
    for k in range(r.size):
        if 0.0 < r[k] < re:
            dw[k] = -re / (r[k] * r[k])
    return dw


class MPSWeight(mpsph.Kernel):
    """The MPS weight w(r) = re/r - 1 (Koshizuka & Oka 1996), dimensionless, singular at r = 0."""

    name = "mps"

    def weight(self, r, re, dim):
        return _mps_weight(np.asarray(r, dtype=np.float64), float(re))

    def derivative(self, r, re, dim):
        return _mps_weight_derivative(np.asarray(r, dtype=np.float64), float(re))

    def self_weight(self, re, dim):
        """w(0) is infinite: the MPS weight has no self term (n_i sums over j != i)."""
        return np.inf


# ----------------------------------------------------------------------------- operator kernels

@nb.njit(cache=True, parallel=True)
def _gradient_corrected(indptr, indices, rij, r, w, kind, phi, coef, use_min, rho):
    """Gradient with the corrective matrix C_i = [sum_j w_ij r_ij (x) r_ij / |r_ij|^2]^-1 (exact for linear fields)."""
    n, d = indptr.shape[0] - 1, rij.shape[1]
    out = np.zeros((n, d))
    for i in nb.prange(n):
        if kind[i] != 0:
            continue
        base = phi[i]
        if use_min:
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                j = np.uint64(indices[k])
                if kind[j] != 2 and phi[j] < base:
                    base = phi[j]
        v = np.zeros(d)
        m = np.zeros((d, d))
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            j = np.uint64(indices[k])
            if kind[j] == 2:
                continue
            f = w[k] / (r[k] * r[k])
            for a in range(d):
                v[a] += (phi[j] - base) * f * rij[k, a]
                for b in range(d):
                    m[a, b] += f * rij[k, a] * rij[k, b]
        tr = 0.0
        for a in range(d):
            tr += m[a, a]
        det = np.linalg.det(m) if tr > 0.0 else 0.0
        if tr > 0.0 and det > 0.05 * (tr / d) ** d:
            g = np.linalg.solve(m, v)
            for a in range(d):
                out[i, a] = g[a] / rho
        else:
            for a in range(d):
                out[i, a] = coef * v[a] / rho
    return out


class MPSOperators(mpsph.OperatorSet):
    """The operator set of classic MPS (Koshizuka & Oka 1996; Koshizuka, Nobe & Oka 1998)."""

    name = "mps"

    class Params(mpsph.Params):
        viscosity_mean: Literal["arithmetic", "harmonic"] = mpsph.param(
            "arithmetic", unit="1", description="pairwise mean mu_ij of the viscous Laplacian")
        wall_viscosity: Literal["mean", "fluid"] = mpsph.param(
            "fluid", unit="1", description="mu_ij of a fluid-wall pair: the pairwise mean with the wall particle's mu "
            "(mu(0) from the strain-rate stage: far too stiff for a shear-thinning law) or the fluid particle's mu")
        gradient_correction: Literal["minimum", "none"] = mpsph.param(
            "minimum", unit="1", description="pressure gradient relative to the neighbourhood minimum (1998) or to p_i")
        corrective_matrix: bool = mpsph.param(
            False, unit="1", description="pressure gradient with the corrective matrix (exact for a linear p on any arrangement)")

    def prepare(self, kernel, l0, dim):
        super().prepare(kernel, l0, dim)
        self._constants: dict[float, tuple[float, float]] = {}

    def constants(self, re: float) -> tuple[float, float]:
        """(n0, lambda) of the initial lattice for radius re; lambda in m^2."""
        c = self._constants.get(re)
        if c is None:
            c = lattice_constants(lambda r: self.kernel.weight(r, re, self.dim), self.l0, re, self.dim)
            self._constants[re] = c
        return c

    def number_density(self, pairs):
        """n_i = sum_j w_ij, kept in ``pairs.cache`` (the free-surface detection and the pressure source
        read it on the same pairs)."""
        return pairs.cached("mps_n", lambda: row_sums(pairs.indptr, pairs.w, 0.0))

    def reference_density(self, re):
        return self.constants(re)[0]

    def _laplacian_coef(self, re):
        n0, lam = self.constants(re)
        return 2.0 * self.dim / (lam * n0)

    def _gradient_coef(self, re: float) -> float:
        """d/n0: the pair factor of the gradient and divergence is (d/n0) w_ij / r_ij^2."""
        return self.dim / self.constants(re)[0]

    def gradient(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        field = np.ascontiguousarray(phi.reshape(phi.shape[0], -1))
        out = pair_gradient(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.w, pairs.kind, field, False, False,
                            r=pairs.r, coef=self._gradient_coef(pairs.re))
        return out[:, :, 0] if phi.ndim == 1 else out

    def divergence(self, pairs, u):
        return pair_divergence(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.w, pairs.kind,
                               np.ascontiguousarray(u, dtype=np.float64), r=pairs.r, coef=self._gradient_coef(pairs.re))

    def laplacian(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        out = apply_pairwise(pairs.indptr, pairs.indices, pairs.kind, self.laplacian_coefficients(pairs),
                             np.ascontiguousarray(phi.reshape(phi.shape[0], -1)), True)
        return out.reshape(phi.shape)

    def laplacian_coefficients(self, pairs):
        return skip_dummy(pairs.indptr, pairs.indices, pairs.kind, *self.laplacian_factors(pairs))

    def laplacian_factors(self, pairs):
        """(w_ij, 2d/(lambda n0)): the Laplacian's coefficients before the dummy mask."""
        return pairs.w, self._laplacian_coef(pairs.re)

    def pressure_gradient(self, pairs, p, rho):
        n0 = self.constants(pairs.re)[0]
        use_min = self.params.gradient_correction == "minimum"
        if self.params.corrective_matrix:
            return _gradient_corrected(pairs.indptr, pairs.indices, pairs.rij, pairs.r, pairs.w, pairs.kind,
                                       np.asarray(p, dtype=np.float64), self.dim / n0, use_min, rho)
        field = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 1))
        return pair_gradient(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.w, pairs.kind, field, use_min, False,
                             r=pairs.r, coef=(1.0 / rho) * self.dim / n0)[:, :, 0]

    def viscous_acceleration(self, pairs, u, mu, rho):
        return viscous_pairwise(pairs.indptr, pairs.indices, pairs.w, pairs.kind, mu, *self._viscous_means(pairs, rho),
                                np.ascontiguousarray(u, dtype=np.float64))

    def _viscous_means(self, pairs, rho):
        """(coef, harmonic, wall_fluid) of k_ij = coef mu_ij w_ij: the pairwise mean and the fluid-wall rule."""
        return (self._laplacian_coef(pairs.re) / rho, self.params.viscosity_mean == "harmonic",
                self.params.wall_viscosity == "fluid")

    def viscous_coefficients(self, pairs, mu, rho):
        """k_ij = (2d/(lambda n0)) mu_ij w_ij / rho (1/s), dummy pairs 0: the viscous term is linear in u
        (mu_ij of a fluid-wall pair as ``wall_viscosity`` says)."""
        return viscosity_coefficients(pairs.indptr, pairs.indices, pairs.w, pairs.kind, mu,
                                      *self._viscous_means(pairs, rho))

    def explicit_viscous_limit(self, re, nu_max):
        """Forward-Euler bound dt <= 2 / (nu_max |lambda_max|) of the MPS Laplacian on the lattice.

        A Fourier mode exp(i k.x) has the eigenvalue -(2d/(lambda n0)) S(k) with
        S(k) = sum_j w_j (1 - cos k.r_j); |lambda_max| is the maximum of S over the Brillouin zone
        [0, pi/l0]^d, found on a grid and refined (the checkerboard mode k = (pi, pi) is the
        maximum in 2D for re = 3.1 and 4.1 l0, not for 2.1 l0 nor in 3D). On the square lattice:
        0.514 l0^2/nu for re = 2.1 l0, 0.999 for 3.1, 1.675 for 4.1 (../shared/REFERENCE.md s. 7).
        """
        if nu_max <= 0:
            return np.inf
        from scipy.optimize import minimize

        from mpsph.lattice_constants import lattice_offsets

        off = lattice_offsets(self.l0, re, self.dim) / self.l0
        w = self.kernel.weight(np.linalg.norm(off, axis=1) * self.l0, re, self.dim)

        def S(k):
            return float(np.sum(w * (1.0 - np.cos(off @ k))))

        axis = np.linspace(0.0, np.pi, 33 if self.dim == 2 else 17)
        grid = np.stack(np.meshgrid(*[axis] * self.dim, indexing="ij"), axis=-1).reshape(-1, self.dim)
        values = np.sum(w[None, :] * (1.0 - np.cos(grid @ off.T)), axis=1)
        k0 = grid[np.argmax(values)]
        best = minimize(lambda k: -S(k), k0, bounds=[(0.0, np.pi)] * self.dim, method="L-BFGS-B")
        smax = max(S(best.x), float(values.max()))
        return 2.0 / (nu_max * self._laplacian_coef(re) * smax)


# ----------------------------------------------------------------------------- pressure solve

@nb.njit(cache=True)
def _right_hand_side(n_star, n0, c_density, div, c_div, mixed, surface, row_of, m):
    """(-b on the m rows, 0 on free-surface ones; how many rows are free-surface ones) for the source
    b_i = c_density (n*_i - n0) / n0 (+ c_div <div u*>_i when ``mixed``): NumPy's operations on the
    same numbers in one pass (the source, the mask and the gather took 62 us of a flagship step)."""
    rhs = np.empty(m)
    dirichlet = 0
    for i in range(row_of.shape[0]):
        r = row_of[i]
        if r < 0:
            continue
        if surface[i]:
            rhs[r] = 0.0
            dirichlet += 1
            continue
        b = c_density * (n_star[i] - n0) / n0
        if mixed:
            b = b + c_div * div[i]
        rhs[r] = -b
    return rhs, dirichlet


@nb.njit(cache=True)
def _correct(x, u, acc, kind, dt):
    """On FLUID particles, in place: du = -dt acc, u += du, x += dt du (the correction)."""
    for i in range(x.shape[0]):
        if kind[i] != 0:
            continue
        for a in range(x.shape[1]):
            du = -dt * acc[i, a]
            u[i, a] += du
            x[i, a] += dt * du


class MPSPressurePoisson(mpsph.PressureSolver):
    """The semi-implicit MPS pressure Poisson equation and correction (module docstring for the equations)."""

    name = "mps_ppe"
    stages = ("pressure", "operators", "free_surface")

    class Params(CollisionParams):
        source: Literal["number_density", "mixed"] = mpsph.param(
            "mixed", unit="1", description="PPE source: number-density deviation (Koshizuka & Oka 1996) or "
            "the mixed divergence + density source of Tanaka & Masunaga 2010")
        relaxation: float = mpsph.param(
            0.01, unit="1", ge=0.0, le=1.0, description="gamma, the weight of the number-density deviation in the source")
        source_radius: Literal["free_surface", "pressure"] = mpsph.param(
            "free_surface", unit="1", description="stage whose radius gives n* in the source (the Laplacian uses 'pressure')")
        compressibility: float = mpsph.param(
            4.5e-10, unit="1/Pa", ge=0.0, description="c in -(rho c/dt^2) p on the diagonal (Ikeda et al. 2001; water 4.5e-10)")
        clip_negative: bool = mpsph.param(True, unit="1", description="set negative pressures to 0 after the solve")
        rtol: float = mpsph.param(1e-8, unit="1", gt=0.0, lt=1.0, description="relative residual of the CG solve")
        max_iterations: int = mpsph.param(1000, unit="1", gt=0, description="CG iteration limit per step")
        preconditioner: Literal["auto", "amg", "dilu", "ssor", "jacobi", "none"] = mpsph.param(
            "auto", unit="1", description="CG preconditioner: smoothed-aggregation AMG (pyamg), D-ILU, SSOR, Jacobi, "
            "none, or auto (SSOR below mpsph.linalg.AUTO_AMG_THRESHOLD unknowns, or D-ILU while the solves need "
            "over mpsph.linalg.DILU_ABOVE iterations; AMG above)")
        collision: bool = mpsph.param(True, unit="1", description="inelastic collision of particles closer than collision_distance")

    def __init__(self, params=None, **values):
        super().__init__(params, **values)
        self.stages = ("pressure", "operators", self.params.source_radius)
        self._solver = SPDSolver(self.params.preconditioner, rtol=self.params.rtol, maxiter=self.params.max_iterations)

    def predicted(self, ctx):
        """The collision at x* (before the free-surface detection, as in the Koshizuka-lab code): approaching
        particles closer than collision_distance exchange (1 + restitution) of their approach speed,
        from the pairs within that distance alone (a few a particle), so the stages' pairs are formed
        once, after any particle moved."""
        prm = self.params
        if prm.collision:
            collide(ctx, prm.collision_distance * ctx.l0, prm.restitution)

    def solve(self, ctx):
        prm, st, ops = self.params, ctx.state, ctx.operators
        rho, dt = ctx.rho, ctx.dt
        src_pairs = ctx.pairs(prm.source_radius)
        n_star = ops.number_density(src_pairs)
        n0 = ops.reference_density(src_pairs.re)
        lap_pairs = ctx.pairs("pressure")
        mixed = prm.source == "mixed"
        div = ops.divergence(lap_pairs, st.u) if mixed else n_star
        rows, row_of = self.unknowns(st.kind)
        with ctx.timer("pressure_assembly"):
            A = ops.laplacian_matrix(lap_pairs, row_of, st.surface, rho * prm.compressibility / dt**2)
            m = A.shape[0]
            # A p = -b (A is the negated Laplacian), 0 on the free-surface rows
            rhs, dirichlet = _right_hand_side(n_star, n0, -prm.relaxation * rho / dt**2, div, rho / dt, mixed,
                                              st.surface, row_of, m)
            closed = dirichlet == 0
            if closed:  # no Dirichlet row: p is defined up to a constant; make the system consistent
                rhs -= rhs.mean()
        with ctx.timer("pressure_solve"):
            res = self._solver.solve(A, rhs)
        # the pressure level of a closed domain is arbitrary: its minimum set to 0
        p = scatter_rows(res.x, row_of, res.x.min() if closed else 0.0, prm.clip_negative)
        st.p = p
        _correct(st.x, st.u, ops.pressure_gradient(ctx.pairs("operators"), p, rho), st.kind, dt)
        ctx.moved()
        return mpsph.SolveInfo(res.iterations, res.residual, int(m - st.surface[rows].sum()), res.converged)


@mpsph.hookimpl
def mpsph_kernels():
    return [MPSWeight]


@mpsph.hookimpl
def mpsph_operator_sets():
    return [MPSOperators]


@mpsph.hookimpl
def mpsph_pressure_solvers():
    return [MPSPressurePoisson]
