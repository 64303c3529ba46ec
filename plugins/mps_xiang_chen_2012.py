"""MPS with SPH-kernel operators and the SPH divergence of the stress: Xiang & Chen 2012.

Xiang H., Chen B., "An improved MPS method for non-Newtonian free-surface flows" (in Chinese),
7th National Conference on Fluid Mechanics, Guilin 2012, CSTAM 2012-B03-0022; equations (4)-(13)
(../shared/REFERENCE.md section 1). The method keeps the MPS projection and operators
(Koshizuka & Oka 1996) but evaluates them with the SPH cubic spline (eq. 5, the plugin
``sph_cubic_spline``; any kernel works) and discretises the stress with the SPH divergence.

Operators on the pairs of one radius re (r_ij = x_j - x_i, d the dimension, w_ij the operator
weight, n0 and lambda its values on the initial square/cubic lattice for that re):
- number density     n_i = sum_{j != i} W_ij with the method's kernel W (all kinds, dummies too);
                     n0 of the kernel is :meth:`~XiangChenOperators.reference_density`
- gradient           <grad phi>_i = (d/n0) sum_j (phi_j - phi_i) r_ij w_ij / |r_ij|^2, for a vector
                     field [i, a, b] = d u_b/d x_a; rows of FLUID and WALL particles
- pressure gradient  (1/rho) times the same, with phi_i replaced by the neighbourhood minimum
                     (Koshizuka, Nobe & Oka 1998) if ``gradient_correction = "minimum"``; FLUID rows
- divergence         <div u>_i = (d/n0) sum_j (u_j - u_i) . r_ij w_ij / |r_ij|^2; FLUID and WALL rows
- Laplacian          <lap phi>_i = (2d/(lambda n0)) sum_j (phi_j - phi_i) w_ij; FLUID and WALL rows
- viscous term       eq. (8)-(10): with grad_i W_ij = (dW/dr) (x_i - x_j)/|x_i - x_j| = -W'_ij r_ij/r_ij,
                         <div tau>_i = sum_j (tau_i + tau_j) . grad_i W_ij / S_i,
                         S_i = sum_j W_ij (+ W(0) with ``self_term``),
                     tau_i = mu_i gamma_i, gamma = G + G^T, G the MPS gradient of u above (eq. 10, the
                     same form in 3D); acceleration <div tau>_i / rho on FLUID rows.
Dummy particles count in the number density and in S_i (both are number densities) and nowhere
else: no sum of a gradient, divergence, Laplacian or stress takes a dummy neighbour. Pairs at
zero distance (coincident particles) are skipped by the gradient-type sums.

The open points of the paper, as parameters:
- ``self_term`` (default True): eq. (8) comes from eq. (6) with rho_i = sum_j m_j W_ij (eq. 7),
  the SPH density, which includes j = i; then S_i = 1/V_i, the reciprocal particle volume, and on
  a square lattice l0^2 S_i = 1.000 to 1.004 (h = 1.0 to 1.55 l0). Without it S_i is short by
  W(0) = 10/(7 pi h^2), 19% of 1/l0^2 at re = 3.1 l0, and every viscous force is 23% too large
  (the Poiseuille test measures both). A kernel without a finite W(0) (the MPS weight) needs
  ``self_term = False``.
- ``gradient_weight`` (default "kernel"): the weight w of the MPS gradient, divergence and
  Laplacian. "kernel" is the method's kernel (the cubic spline in the study: "an MPS method based
  on the SPH kernel", the paper's conclusion), "mps" is re/r - 1 of classic MPS (eq. 4) whatever
  the kernel; n0 and lambda are computed for the weight chosen. The number density and eq. (8)
  always use the kernel.
- ``gradient_correction`` (default "minimum"): the pressure gradient relative to the neighbourhood
  minimum (1998, keeps every pair force repulsive) or to p_i ("none").
- ``wall_stress`` (default "gradient"): how a WALL particle gets its tau. "gradient": the same MPS
  gradient at the wall particle over the velocities the core's wall treatment gives the walls
  (``wall_velocity`` of the method: prescribed, mirrored ghosts, or none; mpsph.walls), with its
  own mu; "zero": tau = 0 on walls, so walls only enter through tau_i of the fluid particle.
- ``null_mode_damping`` c (default 0, the paper): eq. (10) then eq. (8) are two first differences,
  and their composition cannot see the row-alternating mode u = (-1)^row (g = s = 0 at
  k = (0, pi)/l0): once excited (by a wall, a free surface, the pressure correction) it never
  decays. c > 0 adds c (L_mu u - D_mu u)/rho, L_mu the compact MPS Laplacian with the pairwise mean
  viscosity and D_mu u = <div(mu G)> by eq. (8); both approximate div(mu grad u), so the
  correction vanishes for smooth fields, and it damps that mode at c times the MPS Laplacian's
  rate. c = 1 is the split form: the MPS Laplacian for div(mu grad u) and eq. (8) only for
  div(mu grad u^T).
  Steady plane Poiseuille flow, a full run (pressure solve, moving particles; re = 3.1 l0, h = 10 l0,
  mirrored wall velocities): RMS error 7.4% of U with c = 0 (the profile alternates row by row by
  +-8%, also at h = 20 l0: 6.5%), 2.3% with c = 0.05, 1.9% with 0.2, 0.15% with 1 (classic MPS: 0.5%).
  With the prescribed wall velocity instead of mirrored ghosts, c = 0 gives 45%.

Properties measured on lattices (tests/test_xiang_chen.py):
- For constant mu a Fourier mode u = u_hat exp(i k.x) of the infinite lattice is an eigenvector,
  with eigenvalues -(nu/S)(g.s) (shear) and -2 (nu/S)(g.s) (compression), g(k) = (d/n0)
  sum_j w_j r_j sin(k.r_j)/r_j^2 and s(k) = -sum_j W'_j r_j sin(k.r_j)/r_j. The checkerboard
  k = (pi, pi)/l0 is a null mode (g = s = 0), unlike the MPS Laplacian for which it is the
  stiffest one. The stiffest mode is near k = 0.28 (pi, pi)/l0: inside the lattice forward Euler
  is stable for dt <= S/(nu max g.s) = 1.687 l0^2/nu (2D, re = 3.1 l0, defaults).
- A free surface is stiffer (S_i is smaller there): over free square patches of 2 to 8 particles a
  side the bound falls to 1.526 l0^2/nu (side 5); larger patches (2D up to 11, 3D up to 6 a side)
  were never more than 0.4% stiffer than the scanned ones. :meth:`~XiangChenOperators.explicit_viscous_limit`
  returns the smaller bound. In l0^2/nu (inside the lattice / with a free surface), defaults:
      2D  re = 2.1 l0: 0.849 / 0.839    3.1 l0: 1.687 / 1.526    4.1 l0: 2.862 / 2.563
      3D  re = 2.1 l0: 0.783 / 0.686    3.1 l0: 1.632 / 1.496    4.1 l0: 2.827 / 2.716
  i.e. dt nu/h^2 = 0.61 to 0.76 (h = re/2): the usual SPH bound 0.125 h^2/nu is five times too
  strict for this operator. Without the self term the free-surface bound drops to 0.956 l0^2/nu
  (2D, 3.1 l0), a further reason for the default.
- g.s is slightly negative near k = (0.43 pi, pi)/l0 (the sign of s flips there, g's does not):
  those modes grow, at a rate up to 2.4e-3 nu/l0^2 (2D, re = 3.1 l0; 1.8e-3 at 4.1 l0, none at
  2.1 l0), 500 times slower than the stiffest mode decays, whatever dt is
  (:meth:`XiangChenOperators.viscous_spectrum`). For the seed's nu_0 = 0.058 m^2/s at l0 = 0.01 m
  that is an e-folding time of 0.7 s.
- eq. (8) is antisymmetric pair by pair only before the division by S_i: sum_i S_i a_i = 0 to
  round-off for any cloud, but sum_i m a_i = 0 only where S is uniform (periodic lattice); on a
  jittered cloud with free edges the imbalance is about 1% of sum_i |m a_i|.
"""
from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np

import mpsph
from mpsph.pairwise import (apply_pairwise, pair_divergence, pair_gradient, periods_or_none, row_blocks, row_sums,
                            separation, separation_2d, skip_dummy, viscosity_coefficients, viscous_pairwise,
                            viscous_stress)
from mpsph.lattice_constants import lattice_constants, lattice_offsets
from mpsph.viscous_limits import free_patch_limit, viscous_jacobian

FLUID, WALL, DUMMY = mpsph.FLUID, mpsph.WALL, mpsph.DUMMY


# ----------------------------------------------------------------------------- numba kernels

@nb.njit(cache=True, parallel=True)
def _mps_weight(r, re):
    """w = re/r - 1 for 0 < r < re (eq. 4), else 0."""
    w = np.empty_like(r)
    for k in nb.prange(r.size):
        w[k] = re / r[k] - 1.0 if 0.0 < r[k] < re else 0.0
    return w


@nb.njit(cache=True, parallel=True)
def _stress_divergence(blocks, indptr, indices, x, period, r, w, dw, kind, tau, self_w, coef):
    """coef * sum_j (tau_i + tau_j) . grad_i W_ij / (self_w + sum_j W_ij) on FLUID rows (eq. 8); r_ij
    formed from the positions x (mpsph.pairwise.separation)."""
    n, d = indptr.shape[0] - 1, x.shape[1]
    out = np.zeros((n, d))
    for c in nb.prange(blocks.shape[0] - 1):
        for i in range(blocks[c], blocks[c + 1]):
            if kind[i] != 0:
                continue
            den = self_w
            acc = np.zeros(d)
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                den += w[k]
                j = np.uint64(indices[k])
                if kind[j] == 2 or r[k] == 0.0:
                    continue
                f = -dw[k] / r[k]  # grad_i W_ij = f * r_ij, r_ij = x_j - x_i
                for a in range(d):
                    g = f * separation(x, period, i, j, a)
                    for b in range(d):
                        acc[b] += (tau[i, a, b] + tau[j, a, b]) * g
            if den > 0.0:
                for b in range(d):
                    out[i, b] = coef * acc[b] / den
    return out


@nb.njit(cache=True, parallel=True)
def _stress_divergence_2d(blocks, indptr, indices, x, period, r, w, dw, kind, tau, self_w, coef):
    """:func:`_stress_divergence` written out for two dimensions, the sums in scalars: the same sums to
    the bit (the same products added in the same order), 0.176 -> 0.078 us per particle-step on the
    flagship at t = 0.3 s (cProfile, one thread; the general loop allocated its accumulator in every row)."""
    n = indptr.shape[0] - 1
    out = np.zeros((n, 2))
    for c in nb.prange(blocks.shape[0] - 1):
        for i in range(blocks[c], blocks[c + 1]):
            if kind[i] != 0:
                continue
            t00, t01, t10, t11 = tau[i, 0, 0], tau[i, 0, 1], tau[i, 1, 0], tau[i, 1, 1]
            xi, yi = x[i, 0], x[i, 1]
            den = self_w
            s0 = 0.0
            s1 = 0.0
            for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
                den += w[k]
                j = np.uint64(indices[k])
                if kind[j] == 2 or r[k] == 0.0:
                    continue
                f = -dw[k] / r[k]
                dx, dy = separation_2d(x, period, i, j, xi, yi)
                g0 = f * dx
                s0 += (t00 + tau[j, 0, 0]) * g0
                s1 += (t01 + tau[j, 0, 1]) * g0
                g1 = f * dy
                s0 += (t10 + tau[j, 1, 0]) * g1
                s1 += (t11 + tau[j, 1, 1]) * g1
            if den > 0.0:
                out[i, 0] = coef * s0 / den
                out[i, 1] = coef * s1 / den
    return out


# ----------------------------------------------------------------------------- the operator set

class XiangChenOperators(mpsph.OperatorSet):
    """MPS operators with the method's kernel and the SPH stress divergence of Xiang & Chen 2012 (eq. 8)."""

    name = "xiang_chen"

    class Params(mpsph.Params):
        self_term: bool = mpsph.param(
            True, unit="1", description="include j = i (W(0)) in sum_j W_ij of eq. (8), the SPH density convention")
        gradient_weight: Literal["kernel", "mps"] = mpsph.param(
            "kernel", unit="1", description="weight of the MPS gradient, divergence and Laplacian: the method's "
            "kernel or re/r - 1 (eq. 4)")
        gradient_correction: Literal["minimum", "none"] = mpsph.param(
            "minimum", unit="1", description="pressure gradient relative to the neighbourhood minimum (1998) or to p_i")
        wall_stress: Literal["gradient", "zero"] = mpsph.param(
            "gradient", unit="1", description="tau of WALL particles: mu gamma from the MPS gradient at the wall "
            "(its own velocity), or 0")
        null_mode_damping: float = mpsph.param(
            0.0, unit="1", ge=0.0, le=1.0, description="c of the compact correction c (L_mu u - D_mu u)/rho that "
            "damps the row-alternating mode eq. (8) cannot see (0: the paper's method)")
        viscosity_mean: Literal["arithmetic", "harmonic"] = mpsph.param(
            "arithmetic", unit="1", description="pairwise mean mu_ij in L_mu of null_mode_damping (the harmonic "
            "mean conducts like rows in series: better across a yield surface)")

    def prepare(self, kernel, l0, dim):
        super().prepare(kernel, l0, dim)
        self._constants: dict[tuple[str, float], tuple[float, float]] = {}
        self._spectra: dict[float, tuple[float, float]] = {}
        self._patches: dict[float, tuple[float, int]] = {}
        if self.params.self_term:
            w0 = self.self_weight(2.0 * l0)
            if not (np.isfinite(w0) and w0 > 0.0):
                raise mpsph.MpsphError(
                    f"operators 'xiang_chen': self_term needs a kernel finite and positive at r = 0, and "
                    f"kernel '{kernel.name}' gives W(0) = {w0}; set self_term: false or use a kernel such as "
                    f"cubic_spline")

    # ------------------------------------------------------------------ weights and constants
    def self_weight(self, re: float) -> float:
        """W(0) of the kernel (1/m^dim), :meth:`mpsph.Kernel.self_weight`."""
        return float(self.kernel.self_weight(re, self.dim))

    def operator_weight(self, r: np.ndarray, re: float) -> np.ndarray:
        """w(r) of the gradient, divergence and Laplacian (``gradient_weight``)."""
        r = np.asarray(r, dtype=np.float64)
        if self.params.gradient_weight == "mps":
            return _mps_weight(r, float(re))
        return self.kernel.weight(r, re, self.dim)

    def _pair_weight(self, pairs):
        if self.params.gradient_weight == "kernel":
            return pairs.w
        return pairs.cached("xc_mps_weight", lambda: _mps_weight(pairs.r, float(pairs.re)))

    def constants(self, re: float, weight: str | None = None) -> tuple[float, float]:
        """(n0, lambda) of the initial lattice for radius re; lambda in m^2. ``weight`` is "operator"
        (default, the weight of the gradient and Laplacian) or "kernel" (the number density's)."""
        weight = weight or "operator"
        key = (weight, re)
        c = self._constants.get(key)
        if c is None:
            fn = (lambda r: self.kernel.weight(r, re, self.dim)) if weight == "kernel" else \
                (lambda r: self.operator_weight(r, re))
            c = lattice_constants(fn, self.l0, re, self.dim)
            self._constants[key] = c
        return c

    def _gradient_coef(self, re):
        return self.dim / self.constants(re)[0]

    def _laplacian_coef(self, re):
        n0, lam = self.constants(re)
        return 2.0 * self.dim / (lam * n0)

    # ------------------------------------------------------------------ MPS operators
    def number_density(self, pairs):
        """n_i = sum_j w_ij, kept in ``pairs.cache`` (the free-surface detection and the pressure source
        read it on the same pairs)."""
        return pairs.cached("mps_n", lambda: row_sums(pairs.indptr, pairs.w, 0.0))

    def reference_density(self, re):
        return self.constants(re, "kernel")[0]

    def gradient(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        field = np.ascontiguousarray(phi.reshape(phi.shape[0], -1))
        out = pair_gradient(pairs.indptr, pairs.indices, pairs.x, pairs.period, self._pair_weight(pairs), pairs.kind, field,
                            False, True, r=pairs.r, coef=self._gradient_coef(pairs.re))
        return out[:, :, 0] if phi.ndim == 1 else out

    def divergence(self, pairs, u):
        return pair_divergence(pairs.indptr, pairs.indices, pairs.x, pairs.period, self._pair_weight(pairs), pairs.kind,
                               np.ascontiguousarray(u, dtype=np.float64), r=pairs.r, coef=self._gradient_coef(pairs.re))

    def laplacian(self, pairs, phi):
        phi = np.asarray(phi, dtype=np.float64)
        out = apply_pairwise(pairs.indptr, pairs.indices, pairs.kind, self.laplacian_coefficients(pairs),
                             np.ascontiguousarray(phi.reshape(phi.shape[0], -1)), True)
        return out.reshape(phi.shape)

    def laplacian_coefficients(self, pairs):
        return skip_dummy(pairs.indptr, pairs.indices, pairs.kind, *self.laplacian_factors(pairs))

    def laplacian_factors(self, pairs):
        """(w_ij of the pair weight, 2d/(lambda n0)): the Laplacian's coefficients before the dummy mask."""
        return self._pair_weight(pairs), self._laplacian_coef(pairs.re)

    def pressure_gradient(self, pairs, p, rho):
        p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 1))
        out = pair_gradient(pairs.indptr, pairs.indices, pairs.x, pairs.period, self._pair_weight(pairs), pairs.kind, p,
                            self.params.gradient_correction == "minimum", False, r=pairs.r,
                            coef=self._gradient_coef(pairs.re) / rho)
        return out[:, :, 0]

    # ------------------------------------------------------------------ stress
    def stress(self, pairs, u, mu, transpose: bool = True) -> np.ndarray:
        """tau_i = mu_i (G_i + G_i^T), (N, d, d) Pa, G the MPS gradient of u (eq. 10); 0 on dummies
        and, with ``wall_stress = "zero"``, on walls. ``transpose=False`` gives mu_i G_i."""
        return self._stress_of(pairs, self.velocity_gradient(pairs, u), mu, transpose)

    def _stress_of(self, pairs, grad, mu, transpose: bool) -> np.ndarray:
        """:meth:`stress` from the velocity gradient G (one gradient serves both stresses of a step)."""
        return viscous_stress(grad, mu, pairs.kind, "symmetric" if transpose else "gradient",
                              self.params.wall_stress == "zero")

    def _divergence_of(self, pairs, tau, rho):
        self_w = self.self_weight(pairs.re) if self.params.self_term else 0.0
        kernel = _stress_divergence_2d if pairs.x.shape[1] == 2 else _stress_divergence
        return kernel(row_blocks(pairs.kind), pairs.indptr, pairs.indices, pairs.x, periods_or_none(pairs.period),
                      pairs.r, pairs.w, pairs.dw, pairs.kind, tau, self_w, 1.0 / rho)

    def viscous_acceleration(self, pairs, u, mu, rho):
        """(1/rho) <div tau>_i of eq. (8); with ``null_mode_damping`` c > 0 plus c (L_mu u - D_mu u)/rho,
        L_mu the compact MPS Laplacian with mu_ij = (mu_i + mu_j)/2 and D_mu u = <div (mu G)> by eq. (8):
        both approximate div(mu grad u), so the correction vanishes for smooth fields, but D_mu is blind
        to the row-alternating mode and L_mu is not."""
        u = np.ascontiguousarray(u, dtype=np.float64)
        grad = self.velocity_gradient(pairs, u)
        acc = self._divergence_of(pairs, self._stress_of(pairs, grad, mu, True), rho)
        c = self.params.null_mode_damping
        if c > 0.0:
            mu_all = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=np.float64), (u.shape[0],)))
            acc -= c * self._divergence_of(pairs, self._stress_of(pairs, grad, mu_all, False), rho)
            acc += c * viscous_pairwise(pairs.indptr, pairs.indices, self._pair_weight(pairs), pairs.kind, mu_all,
                                        *self._viscous_means(pairs, rho), u)
        return acc

    def _split(self) -> None:
        if self.params.null_mode_damping != 1.0:
            raise NotImplementedError(
                "operators 'xiang_chen': an implicit viscous step needs the split form (null_mode_damping: 1, "
                "the MPS Laplacian implicit and eq. (8) of mu grad u^T explicit); eq. (8) itself has no "
                "symmetric linear form: use viscous_step: explicit")

    def supports_implicit(self):
        return self.params.null_mode_damping == 1.0

    def viscous_laplacian_coefficients(self, pairs, mu, rho):
        """k_ij = (2d/(lambda n0)) mu_ij w_ij / rho (1/s) of L_mu, mu_ij as ``viscosity_mean`` says; dummy pairs 0."""
        mu = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=np.float64), (pairs.n_particles,)))
        return viscosity_coefficients(pairs.indptr, pairs.indices, self._pair_weight(pairs), pairs.kind, mu,
                                      *self._viscous_means(pairs, rho))

    def _viscous_means(self, pairs, rho):
        """(coef, harmonic, wall_fluid) of L_mu's k_ij = coef mu_ij w_ij (a fluid-wall pair takes the mean too)."""
        return self._laplacian_coef(pairs.re) / rho, self.params.viscosity_mean == "harmonic", False

    def viscous_coefficients(self, pairs, mu, rho):
        """Split form only (``null_mode_damping`` = 1): the k_ij of L_mu (:meth:`viscous_laplacian_coefficients`),
        the compact MPS Laplacian of div(mu grad u)."""
        self._split()
        return self.viscous_laplacian_coefficients(pairs, mu, rho)

    def viscous_remainder(self, pairs, u, mu, rho):
        """Split form: <div(mu G^T)>_i / rho by eq. (8), the part outside :meth:`viscous_coefficients`."""
        self._split()
        u = np.ascontiguousarray(u, dtype=np.float64)
        mu = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=np.float64), (u.shape[0],)))
        grad = self.velocity_gradient(pairs, u)
        full = self._stress_of(pairs, grad, mu, True)
        return self._divergence_of(pairs, np.ascontiguousarray(full - self._stress_of(pairs, grad, mu, False)), rho)

    # ------------------------------------------------------------------ time step
    def viscous_spectrum(self, re: float) -> tuple[float, float]:
        """(decay, growth): the largest decay rate and the largest growth rate (1/m^2, per unit nu) of the
        constant-viscosity operator u -> viscous_acceleration(u)/nu on the infinite lattice.

        Fourier analysis (module docstring): eq. (8) has the eigenvalues -(g.s)/S (shear) and
        -2 (g.s)/S (compression); the correction c (L - D) of ``null_mode_damping`` adds -c l(k) + c (g.s)/S
        to both, l(k) = (2d/(lambda n0)) sum_j w_j (1 - cos(k.r_j)) the MPS Laplacian's symbol. The
        extremes over the Brillouin zone [0, pi/l0]^d (the symbols are even in each component of k) are
        found on a grid, then refined with L-BFGS-B.
        """
        got = self._spectra.get(re)
        if got is not None:
            return got
        from scipy.optimize import minimize

        l0, d, c = self.l0, self.dim, self.params.null_mode_damping
        off = lattice_offsets(l0, re, d)
        r = np.linalg.norm(off, axis=1)
        wg = self.operator_weight(r, re)
        a_g = (d / np.sum(wg)) * wg[:, None] * off / r[:, None] ** 2          # g(k) = sin(k.r) @ a_g, 1/m
        a_s = -self.kernel.derivative(r, re, d)[:, None] * off / r[:, None]   # s(k) = sin(k.r) @ a_s
        a_l = self._laplacian_coef(re) * wg                                   # l(k) = (1 - cos(k.r)) @ a_l
        S = float(np.sum(self.kernel.weight(r, re, d))) + (self.self_weight(re) if self.params.self_term else 0.0)
        kx = off / l0  # k in units of 1/l0

        def rates(k):  # the decay rates of the compression and the shear branch, per unit nu
            phase = np.atleast_2d(k) @ kx.T
            sn = np.sin(phase)
            gs = np.sum((sn @ a_g) * (sn @ a_s), axis=1) / S
            lap = (1.0 - np.cos(phase)) @ a_l
            return np.stack([(2.0 - c) * gs + c * lap, (1.0 - c) * gs + c * lap])

        axis = np.linspace(0.0, np.pi, 61 if d == 2 else 25)
        grid = np.stack(np.meshgrid(*[axis] * d, indexing="ij"), axis=-1).reshape(-1, d)
        values = rates(grid)
        bounds = [(0.0, np.pi)] * d
        decay, slowest = float(values.max()), float(values.min())
        for b in range(2):
            hi = minimize(lambda k: -rates(k)[b, 0], grid[np.argmax(values[b])], bounds=bounds, method="L-BFGS-B")
            lo = minimize(lambda k: rates(k)[b, 0], grid[np.argmin(values[b])], bounds=bounds, method="L-BFGS-B")
            decay, slowest = max(decay, -float(hi.fun)), min(slowest, float(lo.fun))
        got = (decay, max(-slowest, 0.0))
        self._spectra[re] = got
        return got

    def jacobian(self, pairs) -> np.ndarray:
        """The dense matrix J (1/m^2) of u -> viscous_acceleration(pairs, u, mu = 1, rho = 1) on the FLUID
        particles of ``pairs``, ordered (particle, component): per unit nu (:func:`mpsph.viscous_limits.viscous_jacobian`)."""
        return viscous_jacobian(self, pairs)

    def free_patch_limit(self, re: float) -> tuple[float, int]:
        """(dt nu, side): the forward-Euler bound (m^2) of the stiffest free square (cubic) lattice patch of
        2 to 8 (2D) or 2 to 4 (3D) particles a side, and that side (:func:`mpsph.viscous_limits.free_patch_limit`).
        A free surface lowers S_i, so eq. (8) is stiffer there than inside the lattice."""
        got = self._patches.get(re)
        if got is None:
            got = self._patches[re] = free_patch_limit(self, re)
        return got

    def explicit_viscous_limit(self, re, nu_max):
        """Forward-Euler bound of eq. (8) for kinematic viscosity nu_max (m^2/s), s.

        The smaller of 2/(nu_max |lambda_max|) inside the lattice (:meth:`viscous_spectrum`) and the bound
        of free lattice patches (:meth:`free_patch_limit`). 2D, re = 3.1 l0, defaults: 1.687 l0^2/nu inside,
        1.526 l0^2/nu at a free surface (patch of side 5): 1.526 l0^2/nu = 0.635 h^2/nu, five times the
        usual 0.125 h^2/nu. The slow growth of the modes with g.s < 0 does not depend on dt.
        """
        if nu_max <= 0:
            return np.inf
        inside = 2.0 / self.viscous_spectrum(re)[0]
        return min(inside, self.free_patch_limit(re)[0]) / nu_max


@mpsph.hookimpl
def mpsph_operator_sets():
    return [XiangChenOperators]
