"""Incompressible SPH: Shao & Lo 2003 (Adv. Water Resour. 26, 787-800), on any SPH kernel.

Notation (../shared/REFERENCE.md section 3): the pairs carry r_ij = x_j - x_i (the MPS convention),
so grad_i W_ij = W'(r) (x_i - x_j)/r = -W'_ij r_ij / r, W' = dW/dr <= 0. Every particle (fluid, wall,
dummy) has the same mass m = rho0 / n0, n0 = sum_j W_j over an interior particle of the initial
lattice including j = i, so that the lattice has exactly rho0; then rho_i = rho0 n_i / n0 with the
number density n_i = sum_j W_ij + W(0) and the volume V_i = m / rho_i = 1 / n_i. In these terms:

- density            rho_i / rho0 = n_i / n0 (all kinds: walls and dummies complete the support)
- gradient           <grad phi>_i = sum_j V_j (phi_j - phi_i) grad_i W_ij (for u: [i, a, b] = d u_b/d x_a),
                     the SPH velocity gradient of the strain rate; FLUID and WALL rows
- divergence         <div u>_i = sum_j V_j (u_j - u_i) . grad_i W_ij
- pressure gradient  (1/rho grad p)_i = sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij
                     = (n0/rho0) sum_j (p_i/n_i^2 + p_j/n_j^2) grad_i W_ij: antisymmetric pair by pair,
                     so the pressure forces of all particles sum to zero (momentum is conserved)
- Laplacian          the Shao-Lo form rho0 div((1/rho) grad phi)_i
                     = sum_j 8 n0/(n_i + n_j)^2 (-r W'_ij)/(r^2 + eta^2) (phi_j - phi_i), eta = 0.1 h,
                     h = re/2: symmetric, so the pressure matrix is SPD. On the square lattice with
                     re = 2.6 l0 (h = 1.3 l0) it gives 3.9996 for x^2 + y^2 (exact: 4) and sum V W = 0.99995
- viscous term       ``viscous_form = "stress"`` (Shao & Lo 2003): tau_i = mu_i (G_i + G_i^T), G the
                     gradient above, and (1/rho div tau)_i = (n0/rho0) sum_j (tau_i/n_i^2 + tau_j/n_j^2) . grad_i W_ij.
                     ``"split"``: div(mu grad u) by the Laplacian form of Morris, Fox & Zhu 1997
                     (J. Comput. Phys. 136), sum_j m (mu_i + mu_j)/(rho_i rho_j) (-r W')/(r^2 + eta^2)
                     (u_j - u_i) with (mu_i + mu_j)/2 replaced by the pairwise mean ``viscosity_mean``,
                     and div(mu grad u^T) by the stress form; the first part is linear in u (the
                     implicit viscous step solves it), the second is explicit.
Dummy particles count in the density and, with the pressure the solver gives them, in the pressure
gradient; they take part in no other sum (the core's wall treatment may turn them into walls for the
viscous stages, mpsph.walls).

The stress form composes two first differences, like eq. (8) of Xiang & Chen 2012: for a constant
mu a lattice mode u = u_hat exp(i k.x) has the eigenvalues -(nu/n0^2)|s|^2 (shear) and -2(nu/n0^2)|s|^2
(compression), s(k) = sum_j sin(k.r_j) grad W_j, and s = 0 at k = (0, pi)/l0 and (pi, pi)/l0: the
row-alternating and checkerboard modes are never damped. The split form damps them.

Pressure (projection, ``ISPHPressure``): with u* and x* = x^n + dt u* of the core's prediction,
    div((1/rho*) grad p)_i = (rho0 - rho*_i)/(rho0 dt^2) = (1 - n*_i/n0)/dt^2   (density_invariant)
    div((1/rho*) grad p)_i = <div u*>_i / dt                                     (divergence_free,
                                                                     Cummins & Rudman 1999)
or their sum (``mixed``: Asai, Aly, Sonoda & Sakai 2012, J. Appl. Math. 2012, 139583), the density
term weighted by the relaxation gamma in both (gamma = 1: Shao & Lo). The pure density source is
stiff near a free surface: on the square lattice with re = 2.6 l0 the second row under a flat
surface has rho/rho0 = 0.9904, just above the 0.99 threshold, so it is not a Dirichlet row and its
source 0.0096/dt^2 is 1e6 1/s^2 at dt = 1e-4 s: an l0 = 5 mm tank at rest blew up by 0.3 s, and
the flagship dam break left the domain at 0.377 s. The defaults are therefore the divergence-free
source with negative pressures clipped (``clip_negative``), which holds the tank within 3% at
dt = 5e-4 and 1e-4 s and passes Martin & Moyce (studies/hydrostatic_tank.yaml, tests). The PPE has
p = 0 on free-surface particles (Dirichlet); fluid and wall particles are unknowns; then
u^{n+1} = u* - dt (1/rho grad p), x^{n+1} = x^n + dt (u^n + u^{n+1})/2 (Shao & Lo's update).
Walls (the same wall and dummy particles as MPS): wall particles solve the PPE; each dummy particle
takes the pressure of its nearest wall particle plus the hydrostatic difference, p_d = p_w +
rho0 g . (x_d - x_w) (the extrapolation of Adami, Hu & Adams 2012, J. Comput. Phys. 231, with the
wall's own acceleration left out), so a fluid particle near a wall sees a full kernel support.
"""
from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np
from scipy.spatial import cKDTree

import mpsph
from mpsph.collision import CollisionParams, collide
from mpsph.lattice_constants import lattice_density, lattice_offsets
from mpsph.linalg import SPDSolver, scatter_rows
from mpsph.pairwise import (apply_pairwise, pair_divergence, pair_gradient, periods_or_none, row_blocks, row_sums,
                            separation, separation_2d, skip_dummy, viscosity_coefficients, viscous_pairwise,
                            viscous_stress)
from mpsph.viscous_limits import free_patch_limit

DUMMY, WALL = mpsph.DUMMY, mpsph.WALL


# ----------------------------------------------------------------------------- numba kernels

@nb.njit(cache=True, parallel=True)
def _symmetric_divergence(blocks, indptr, indices, x, period, r, dw, kind, inv_n2, t, coef, with_dummies):
    """coef sum_j (t_i/n_i^2 + t_j/n_j^2) . grad_i W_ij on FLUID rows, t (N, d, m) -> (N, m), inv_n2 = 1/n^2;
    r_ij formed from the positions x (mpsph.pairwise.separation)."""
    n, d = indptr.shape[0] - 1, x.shape[1]
    m = t.shape[2]
    out = np.zeros((n, m))
    for c in nb.prange(blocks.shape[0] - 1):
        for i in range(blocks[c], blocks[c + 1]):
            if kind[i] != 0:
                continue
            ai = inv_n2[i]
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                j = np.uint64(indices[k])
                if (kind[j] == 2 and not with_dummies) or r[k] == 0.0:
                    continue
                aj = inv_n2[j]
                f = -dw[k] / r[k]
                for a in range(d):
                    g = f * separation(x, period, i, j, a)
                    for b in range(m):
                        out[i, b] += (t[i, a, b] * ai + t[j, a, b] * aj) * g
            for b in range(m):
                out[i, b] *= coef
    return out


@nb.njit(cache=True, parallel=True)
def _symmetric_divergence_22(blocks, indptr, indices, x, period, r, dw, kind, inv_n2, t, coef, with_dummies):
    """:func:`_symmetric_divergence` for d = m = 2 with the row's sums in scalars (the same additions
    in the same order, so the same result; 0.5 of the time on the flagship's pairs)."""
    n = indptr.shape[0] - 1
    out = np.zeros((n, 2))
    for c in nb.prange(blocks.shape[0] - 1):
        for i in range(blocks[c], blocks[c + 1]):
            if kind[i] != 0:
                continue
            ai = inv_n2[i]
            t00, t01, t10, t11 = t[i, 0, 0] * ai, t[i, 0, 1] * ai, t[i, 1, 0] * ai, t[i, 1, 1] * ai
            xi, yi = x[i, 0], x[i, 1]
            s0 = 0.0
            s1 = 0.0
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                j = np.uint64(indices[k])
                if (kind[j] == 2 and not with_dummies) or r[k] == 0.0:
                    continue
                aj = inv_n2[j]
                f = -dw[k] / r[k]
                dx, dy = separation_2d(x, period, i, j, xi, yi)
                g = f * dx
                s0 += (t00 + t[j, 0, 0] * aj) * g
                s1 += (t01 + t[j, 0, 1] * aj) * g
                g = f * dy
                s0 += (t10 + t[j, 1, 0] * aj) * g
                s1 += (t11 + t[j, 1, 1] * aj) * g
            out[i, 0] = s0 * coef
            out[i, 1] = s1 * coef
    return out


@nb.njit(cache=True, parallel=True)
def _symmetric_gradient_2d(blocks, indptr, indices, x, period, r, dw, kind, inv_n2, p, coef, with_dummies):
    """coef sum_j (p_i/n_i^2 + p_j/n_j^2) grad_i W_ij on FLUID rows in 2D: :func:`_symmetric_divergence_22`
    of t = p I without the products of its zero entries (the same sums for finite p, up to the sign of a
    zero; 0.5 of the time and no (N, 2, 2) tensor formed)."""
    n = indptr.shape[0] - 1
    out = np.zeros((n, 2))
    for c in nb.prange(blocks.shape[0] - 1):
        for i in range(blocks[c], blocks[c + 1]):
            if kind[i] != 0:
                continue
            pa = p[i] * inv_n2[i]
            xi, yi = x[i, 0], x[i, 1]
            s0 = 0.0
            s1 = 0.0
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                j = np.uint64(indices[k])
                if (kind[j] == 2 and not with_dummies) or r[k] == 0.0:
                    continue
                f = -dw[k] / r[k]
                dx, dy = separation_2d(x, period, i, j, xi, yi)
                q = pa + p[j] * inv_n2[j]
                s0 += q * (f * dx)
                s1 += q * (f * dy)
            out[i, 0] = s0 * coef
            out[i, 1] = s1 * coef
    return out


def _divergence_of_tensor(indptr, indices, x, period, r, dw, kind, inv_n2, t, coef, with_dummies):
    """coef sum_j (t_i/n_i^2 + t_j/n_j^2) . grad_i W_ij on FLUID rows (the 2D form where it applies), given
    1/n^2 per particle (the same numbers as 1/(n_j n_j) formed per pair, without its division there)."""
    kernel = _symmetric_divergence_22 if x.shape[1] == 2 and t.shape[2] == 2 else _symmetric_divergence
    return kernel(row_blocks(kind), indptr, indices, x, periods_or_none(period), r, dw, kind, inv_n2, t, coef,
                  with_dummies)


@nb.njit(cache=True)
def _offsets(x, rows, of):
    """x[rows] - x[of] (m): NumPy's differences, without its two gathers of rows (22 against 3.4 us for
    the flagship's 632 dummy particles)."""
    out = np.empty((rows.shape[0], x.shape[1]))
    for k in range(rows.shape[0]):
        for a in range(x.shape[1]):
            out[k, a] = x[rows[k], a] - x[of[k], a]
    return out


@nb.njit(cache=True)
def _correct(x, u, x_n, u_n, acc, kind, dt, trapezoidal):
    """On FLUID particles, in place: u^{n+1} = u* - dt acc, and x^{n+1} = x^n + (dt/2)(u^n + u^{n+1})
    (trapezoidal) or x^n + dt u^{n+1}."""
    half = 0.5 * dt
    for i in range(x.shape[0]):
        if kind[i] != 0:
            continue
        for a in range(x.shape[1]):
            u[i, a] -= dt * acc[i, a]
            x[i, a] = x_n[i, a] + (half * (u_n[i, a] + u[i, a]) if trapezoidal else dt * u[i, a])


@nb.njit(cache=True, parallel=True)
def _pair_weights(indptr, indices, r, dw, n_i, eta2, harmonic_density, scale):
    """(-r W')/(r^2 + eta^2) times 8/(n_i + n_j)^2 (the Shao-Lo Laplacian) or 2/(n_i n_j) (Morris), per pair,
    times ``scale`` (the product taken last, as a pass of its own would)."""
    out = np.zeros(indices.shape[0])
    for i in nb.prange(indptr.shape[0] - 1):
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            j = np.uint64(indices[k])
            s = -r[k] * dw[k] / (r[k] * r[k] + eta2)
            if harmonic_density:
                out[k] = (2.0 * s / (n_i[i] * n_i[j])) * scale
            else:
                t = n_i[i] + n_i[j]
                out[k] = (8.0 * s / (t * t)) * scale
    return out


# ----------------------------------------------------------------------------- operators

class SPHOperators(mpsph.OperatorSet):
    """The SPH operators of ISPH (Shao & Lo 2003) on the method's SPH kernel (module docstring)."""

    name = "sph"
    #: the cubic spline's lattice quadrature error, re = 2.1 to 4.1 l0 (measured largest: see tests/test_testing_kit.py)
    lattice_tolerance = 0.02
    conserves_momentum = True

    class Params(mpsph.Params):
        eta: float = mpsph.param(0.1, unit="h", gt=0.0, description="eta of the Shao-Lo and Morris Laplacians, "
                                 "(r^2 + eta^2) in the denominator, as a multiple of h = re/2")
        viscous_form: Literal["stress", "split"] = mpsph.param(
            "stress", unit="1", description="viscous term: the SPH divergence of the stress (Shao & Lo 2003), or "
            "split (Morris 1997 Laplacian for div(mu grad u), implicit-capable, + stress form of div(mu grad u^T))")
        viscosity_mean: Literal["arithmetic", "harmonic"] = mpsph.param(
            "arithmetic", unit="1", description="pairwise mean mu_ij of the Morris Laplacian of the split form")

    def prepare(self, kernel, l0, dim):
        super().prepare(kernel, l0, dim)
        self._n0: dict[float, float] = {}
        self._patches: dict[float, float] = {}
        if not kernel.gives_density(l0, dim):
            w0 = kernel.self_weight(2.0 * l0, dim)
            raise mpsph.MpsphError(
                f"operators 'sph' need a normalised SPH kernel, finite at r = 0; kernel '{kernel.name}' "
                f"{'is not normalised' if not kernel.normalised else f'gives W(0) = {w0}'}: use cubic_spline")

    # ------------------------------------------------------------------ densities and volumes
    def number_density(self, pairs):
        """n_i = W(0) + sum_j W_ij (1/m^dim), all kinds; cached on the pairs."""
        return pairs.cached("sph_n", lambda: row_sums(pairs.indptr, pairs.w, self.kernel.self_weight(pairs.re, self.dim)))

    def _inverse_square_density(self, pairs):
        """1/n_i^2 (m^(2 dim)), cached on the pairs: the weights of the symmetric divergence, formed once a
        particle instead of once a pair."""
        return pairs.cached("sph_inv_n2", lambda: 1.0 / np.square(self.number_density(pairs)))

    def reference_density(self, re):
        if re not in self._n0:
            self._n0[re] = lattice_density(self.kernel, self.l0, re, self.dim)
        return self._n0[re]

    def _eta2(self, re):
        return (self.params.eta * 0.5 * re) ** 2

    def _weights(self, pairs, morris: bool) -> np.ndarray:
        return pairs.cached("sph_morris" if morris else "sph_shao_lo", lambda: _pair_weights(
            pairs.indptr, pairs.indices, pairs.r, pairs.dw, self.number_density(pairs), self._eta2(pairs.re), morris,
            self.reference_density(pairs.re)))

    # ------------------------------------------------------------------ operators
    def _volume(self, pairs):
        """V_i = 1/n_i (m^dim), cached on the pairs: the pair factor of the gradient and divergence is
        -V_j W'_ij / r_ij (0 at r = 0), formed in their loops (mpsph.pairwise, the DERIVATIVES mode):
        sum_j f (phi_j - phi_i) r_ij = sum_j V_j (phi_j - phi_i) grad_i W_ij."""
        return pairs.cached("sph_volume", lambda: 1.0 / self.number_density(pairs))

    def gradient(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        field = np.ascontiguousarray(phi.reshape(phi.shape[0], -1))
        out = pair_gradient(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.dw, pairs.kind, field,
                            False, True, r=pairs.r, volume=self._volume(pairs))
        return out[:, :, 0] if phi.ndim == 1 else out

    def divergence(self, pairs, u):
        return pair_divergence(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.dw, pairs.kind,
                               np.ascontiguousarray(u, dtype=np.float64), r=pairs.r, volume=self._volume(pairs))

    def laplacian_coefficients(self, pairs):
        """c_ij = 8 n0/(n_i + n_j)^2 (-r W')/(r^2 + eta^2), 1/m^2: rho0 div((1/rho) grad phi) = sum_j c_ij (phi_j - phi_i)."""
        return skip_dummy(pairs.indptr, pairs.indices, pairs.kind, *self.laplacian_factors(pairs))

    def laplacian_factors(self, pairs):
        """(c_ij of the Shao-Lo Laplacian, 1): its coefficients before the dummy mask."""
        return self._weights(pairs, False), 1.0

    def laplacian(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        field = np.ascontiguousarray(phi.reshape(phi.shape[0], -1))
        return apply_pairwise(pairs.indptr, pairs.indices, pairs.kind, self.laplacian_coefficients(pairs),
                              field, True).reshape(phi.shape)

    def pressure_gradient(self, pairs, p, rho):
        """(1/rho grad p)_i, symmetric form, FLUID rows; dummies take part with the pressure they are given."""
        p = np.ascontiguousarray(p, dtype=np.float64)
        coef = self.reference_density(pairs.re) / rho
        if self.dim == 2:
            return _symmetric_gradient_2d(row_blocks(pairs.kind), pairs.indptr, pairs.indices, pairs.x,
                                          periods_or_none(pairs.period), pairs.r, pairs.dw, pairs.kind,
                                          self._inverse_square_density(pairs), p, coef, True)
        return _divergence_of_tensor(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.r, pairs.dw, pairs.kind,
                                     self._inverse_square_density(pairs), np.ascontiguousarray(p[:, None, None] *
                                     np.eye(self.dim)[None]), coef, True)

    # ------------------------------------------------------------------ viscosity
    def stress(self, pairs, u, mu, transpose: bool = True) -> np.ndarray:
        """tau_i = mu_i (G_i + G_i^T) (Pa), G the SPH velocity gradient; ``transpose=False``: mu_i G_i^T only."""
        return viscous_stress(self.velocity_gradient(pairs, u), mu, pairs.kind, "symmetric" if transpose else "transpose")

    def _divergence_of(self, pairs, tau, rho):
        return _divergence_of_tensor(pairs.indptr, pairs.indices, pairs.x, pairs.period, pairs.r, pairs.dw, pairs.kind,
                                     self._inverse_square_density(pairs), tau,
                                     self.reference_density(pairs.re) / rho, False)

    def viscous_acceleration(self, pairs, u, mu, rho):
        u = np.ascontiguousarray(u, dtype=np.float64)
        if self.params.viscous_form == "stress":
            return self._divergence_of(pairs, self.stress(pairs, u, mu), rho)
        mu = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=np.float64), (pairs.n_particles,)))
        return (viscous_pairwise(pairs.indptr, pairs.indices, self._weights(pairs, True), pairs.kind, mu, 1.0 / rho,
                                 self.params.viscosity_mean == "harmonic", False, u)
                + self.viscous_remainder(pairs, u, mu, rho))

    def supports_implicit(self):
        return self.params.viscous_form == "split"

    def viscous_coefficients(self, pairs, mu, rho):
        """Split form: the Morris Laplacian, k_ij = 2 mu_ij n0/(rho0 n_i n_j) (-r W'_ij)/(r^2 + eta^2) (1/s)."""
        if self.params.viscous_form != "split":
            raise NotImplementedError("operators 'sph': an implicit viscous step needs viscous_form: split (the "
                                      "stress form has no symmetric linear form): use viscous_step: explicit")
        mu = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=np.float64), (pairs.n_particles,)))
        return viscosity_coefficients(pairs.indptr, pairs.indices, self._weights(pairs, True), pairs.kind, mu,
                                      1.0 / rho, self.params.viscosity_mean == "harmonic", False)

    def viscous_remainder(self, pairs, u, mu, rho):
        """Split form: (1/rho) div(mu G^T) by the stress form, the part the Morris Laplacian leaves out."""
        if self.params.viscous_form != "split":
            return None
        return self._divergence_of(pairs, self.stress(pairs, u, mu, transpose=False), rho)

    def viscous_spectrum(self, re: float) -> tuple[float, float, float]:
        """Maxima over the Brillouin zone of L(k), |s(k)|^2/n0^2 and their sum, 1/m^2, on the lattice of a
        constant viscosity: L(k) = sum_j (2/n0)(-r W'_j)/(r_j^2 + eta^2)(1 - cos k.r_j) is the Morris
        Laplacian's symbol, |s|^2/n0^2 the shear rate of the stress form (twice it in compression)."""
        off = lattice_offsets(self.l0, re, self.dim)
        r = np.linalg.norm(off, axis=1)
        dw = self.kernel.derivative(r, re, self.dim)
        n0 = self.reference_density(re)
        lap = 2.0 / n0 * (-r * dw) / (r**2 + self._eta2(re))
        grad = (-dw / r)[:, None] * off  # grad_i W of each neighbour, up to the sign
        axis = np.linspace(0.0, np.pi / self.l0, 49 if self.dim == 2 else 21)
        k = np.stack(np.meshgrid(*[axis] * self.dim, indexing="ij"), axis=-1).reshape(-1, self.dim)
        phase = k @ off.T
        L = (1.0 - np.cos(phase)) @ lap
        s = np.sin(phase) @ grad
        S = np.einsum("ka,ka->k", s, s) / n0**2
        return float(L.max()), float(S.max()), float((L + S).max())

    def explicit_viscous_limit(self, re, nu_max):
        """Forward-Euler bound (s) for a constant nu_max inside the lattice, from the Fourier symbols of
        :meth:`viscous_spectrum`: 2/(2 nu max|s|^2/n0^2) for the stress form, 2/(nu max(L + |s|^2/n0^2))
        for the split form explicit (a free surface, where n_i is smaller, is somewhat stiffer)."""
        if nu_max <= 0:
            return np.inf
        L, S, both = self.viscous_spectrum(re)
        if self.params.viscous_form == "stress":
            return 1.0 / (nu_max * S)
        return 2.0 / (nu_max * both)

    def free_surface_viscous_limit(self, re, nu_max):
        """The smaller of :meth:`explicit_viscous_limit` and the bound of free lattice patches
        (:func:`mpsph.viscous_limits.free_patch_limit`, sides 2 to 8): in 2D at 2.6 l0 0.323 of the
        lattice bound for the stress form (side 2; 0.543 from side 7 on, the free-surface corner mode
        that stopped the flagship at 103,719 particles and 0.9 of the lattice bound) and 0.568 for the
        split form (side 2; 0.710 from side 7 on)."""
        if nu_max <= 0:
            return np.inf
        got = self._patches.get(re)
        if got is None:
            got = self._patches[re] = free_patch_limit(self, re)[0]
        return min(self.explicit_viscous_limit(re, 1.0), got) / nu_max


# ----------------------------------------------------------------------------- pressure

@nb.njit(cache=True)
def _right_hand_side(n, n0, relaxation, dt2, density, div, dt, divergence, neg_rho, surface, row_of, m):
    """(-rho0 b on the m rows, 0 on free-surface ones; how many rows are free-surface ones) for the source
    b_i = relaxation (1 - n_i/n0)/dt^2 (``density``) + <div u*>_i/dt (``divergence``), summed from 0 as
    NumPy summed it: the same numbers in one pass."""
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
        b = 0.0
        if density:
            b = b + relaxation * (1.0 - n[i] / n0) / dt2
        if divergence:
            b = b + div[i] / dt
        rhs[r] = neg_rho * b
    return rhs, dirichlet


class ISPHPressure(mpsph.PressureSolver):
    """The ISPH projection of Shao & Lo 2003 (module docstring): PPE, correction, position update."""

    name = "isph_ppe"
    stages = ("pressure", "operators")

    class Params(CollisionParams):
        source: Literal["density_invariant", "divergence_free", "mixed"] = mpsph.param(
            "divergence_free", unit="1", description="PPE source: gamma (rho0 - rho*)/(rho0 dt^2) (Shao & Lo 2003), "
            "div u*/dt (Cummins & Rudman 1999), or their sum (mixed, Asai et al. 2012)")
        relaxation: float = mpsph.param(1.0, unit="1", ge=0.0, le=1.0,
                                        description="gamma, the weight of the density deviation in the source")
        clip_negative: bool = mpsph.param(True, unit="1", description="set negative pressures to 0 after the solve")
        dummy_pressure: Literal["hydrostatic", "copy"] = mpsph.param(
            "hydrostatic", unit="1", description="pressure of a dummy particle: its nearest wall particle's plus "
            "rho0 g . (x_d - x_w), or that wall particle's pressure alone")
        position_update: Literal["trapezoidal", "projected"] = mpsph.param(
            "trapezoidal", unit="1", description="x^{n+1} = x^n + dt (u^n + u^{n+1})/2 (Shao & Lo 2003) or "
            "x^n + dt u^{n+1} (the positions whose density the PPE corrected)")
        rtol: float = mpsph.param(1e-8, unit="1", gt=0.0, lt=1.0, description="relative residual of the CG solve")
        max_iterations: int = mpsph.param(1000, unit="1", gt=0, description="CG iteration limit per step")
        preconditioner: Literal["auto", "amg", "dilu", "ssor", "jacobi", "none"] = mpsph.param(
            "auto", unit="1", description="CG preconditioner (mpsph.linalg): AMG, D-ILU, SSOR, Jacobi, none, or auto by size")
        # in flagship runs at l0 = 10 mm (t = 0.3 and 0.5 s, blocks of 20 steps alternating in one process)
        # CG needed 28.6-28.9 iterations a step from the last pressure against 29.7-29.9 from the
        # extrapolated one (the pressure changes by 13-17% a step as the front splashes), but at 103,719
        # particles early in the collapse (AMG-CG) 6.0 against 4.1: the extrapolation stays the default
        warm_start: Literal["extrapolated", "last"] = mpsph.param(
            "extrapolated", unit="1", description="CG's start: the linear extrapolation of the last two "
            "steps' pressures, or the last one (mpsph.linalg.SPDSolver)")

    def __init__(self, params=None, **values):
        super().__init__(params, **values)
        self._solver = SPDSolver(self.params.preconditioner, rtol=self.params.rtol, maxiter=self.params.max_iterations,
                                 extrapolate=self.params.warm_start == "extrapolated")
        self._backing: np.ndarray | None = None

    def _wall_of_dummies(self, st) -> tuple[np.ndarray, np.ndarray]:
        """(dummy indices, index of the nearest WALL particle of each), fixed at the first step (walls move rigidly)."""
        if self._backing is None:
            dummies, walls = np.flatnonzero(st.kind == DUMMY), np.flatnonzero(st.kind == WALL)
            nearest = walls[cKDTree(st.x[walls]).query(st.x[dummies])[1]] if walls.size and dummies.size \
                else np.zeros(0, dtype=np.int64)
            self._backing = (dummies if walls.size else dummies[:0], nearest)
        return self._backing

    def predicted(self, ctx):
        """With ``collision``: the pair collision at x*, before the free-surface detection
        (:func:`mpsph.collision.collide`). At a spreading front the density ratio flags the dry wall
        particles ahead of it as free surface, p = 0, so nothing in the projection keeps a front particle
        out of the floor (Martin & Moyce at a/l0 = 40 and 60: 1.001 and 1.007 l0 deep by t = 0.1 s)."""
        prm = self.params
        if prm.collision:
            collide(ctx, prm.collision_distance * ctx.l0, prm.restitution)

    def solve(self, ctx):
        prm, st, ops = self.params, ctx.state, ctx.operators
        rho, dt = ctx.rho, ctx.dt
        pairs = ctx.pairs("pressure")
        density = prm.source in ("density_invariant", "mixed")
        divergence = prm.source in ("divergence_free", "mixed")
        n = ops.number_density(pairs) if density else st.p
        div = ops.divergence(pairs, st.u) if divergence else st.p
        rows, row_of = self.unknowns(st.kind)
        with ctx.timer("pressure_assembly"):
            A = ops.laplacian_matrix(pairs, row_of, st.surface, 0.0)
            # A = -rho0 div(1/rho grad): A p = -rho0 b, 0 on the free-surface rows
            rhs, dirichlet = _right_hand_side(n, ops.reference_density(pairs.re), prm.relaxation, dt**2, density, div,
                                              dt, divergence, -rho, st.surface, row_of, int(A.shape[0]))
            closed = dirichlet == 0
            if closed:  # no Dirichlet row: p is defined up to a constant
                rhs -= rhs.mean()
        with ctx.timer("pressure_solve"):
            res = self._solver.solve(A, rhs)
        p = scatter_rows(res.x, row_of, res.x.min() if closed else 0.0, prm.clip_negative)
        dummies, walls = self._wall_of_dummies(st)
        p[dummies] = p[walls]
        if prm.dummy_pressure == "hydrostatic":
            p[dummies] += rho * _offsets(st.x, dummies, walls) @ np.asarray(ctx.gravity, dtype=np.float64)
        st.p = p
        acc = ops.pressure_gradient(ctx.pairs("operators"), p, rho)
        x_n, u_n = ctx.previous
        _correct(st.x, st.u, x_n, u_n, acc, st.kind, dt, prm.position_update == "trapezoidal")
        ctx.moved()
        return mpsph.SolveInfo(res.iterations, res.residual, int(rows.sum() - st.surface[rows].sum()), res.converged)


@mpsph.hookimpl
def mpsph_operator_sets():
    return [SPHOperators]


@mpsph.hookimpl
def mpsph_pressure_solvers():
    return [ISPHPressure]
