"""mpsph.testing on every built-in kernel, operator set and rheology, and on deliberately broken ones.

Lattice errors of the SPH operators (cubic spline, interior particle; relative, gradient of a
linear field / Laplacian of |x|^2), the reason for ``SPHOperators.lattice_tolerance = 0.02``:
    2D  re = 2.1 l0: 0.57% / 0.33%   2.6: 1.06% / 0.01%   3.1: 0.38% / 1.54%   4.1: 0.11% / 1.14%
    3D  re = 2.1 l0: 1.71% / 0.94%   2.6: 0.38% / 1.24%   3.1: 0.18% / 0.74%   4.1: 0.01% / 0.96%

On lattices jittered by eps l0 (mpsph.testing.check_jittered_gradient) the error of the gradient
of a linear field is bounded by E_lat + eps C1 to first order. C1 of the built-ins (2D, measured by
mpsph.testing.jitter_sensitivity; the split and damped variants have the same gradient):
    re/l0                      2.1    2.6    3.1    4.1
    mps (re/r - 1)             6.58   5.61   4.93   4.01
    xiang_chen (cubic spline)  8.47   6.45   5.30   4.03
    sph (cubic spline, 1/n)    4.64   4.27   3.59   3.05
The SPH form, with its volumes 1/n_j, moves least with its particles; all fall as the support
widens (more neighbours average the displacements). The worst error found (40 random and corner
jitters per cell at eps = 0.01, 0.1 and 0.2; the linearisation's worst cases at 0.1) is 0.13 to 0.59
of the first-order bound, and at most 0.70 at eps = 0.2: the O(eps^2) term is small up to 0.1 l0.
"""
from __future__ import annotations

import numpy as np
import pytest

import mpsph
from mpsph.testing import (PropertyViolation, check_jittered_gradient, check_kernel, check_lattice_consistency,
                           check_operator_set, check_rheology, jitter_sensitivity)
from mpsph_plugins.isph_shao_lo_2003 import SPHOperators
from mpsph_plugins.mps_koshizuka_oka_1996 import MPSOperators, MPSWeight
from mpsph_plugins.mps_xiang_chen_2012 import XiangChenOperators
from mpsph_plugins.rheology_bingham import Bingham
from mpsph_plugins.rheology_cross import Cross
from mpsph_plugins.rheology_newtonian import Newtonian
from mpsph_plugins.sph_cubic_spline import CubicSpline


# ----------------------------------------------------------------------------- the built-ins

@pytest.mark.parametrize("kernel", [MPSWeight(), CubicSpline()], ids=lambda k: k.name)
def test_builtin_kernels(kernel):
    check_kernel(kernel)


@pytest.mark.parametrize("operators, kernel", [
    (MPSOperators(), MPSWeight()),
    (MPSOperators(viscosity_mean="harmonic"), MPSWeight()),
    (XiangChenOperators(), CubicSpline()),
    (XiangChenOperators(null_mode_damping=1.0), CubicSpline()),
    (SPHOperators(), CubicSpline()),
    (SPHOperators(viscous_form="split"), CubicSpline()),
], ids=["mps", "mps_harmonic", "xiang_chen", "xiang_chen_split", "sph", "sph_split"])
def test_builtin_operator_sets(operators, kernel):
    check_operator_set(operators, kernel, dims=(2,))


@pytest.mark.parametrize("operators, kernel", [(MPSOperators(), MPSWeight()), (SPHOperators(), CubicSpline())],
                         ids=["mps", "sph"])
def test_builtin_operator_sets_in_3d(operators, kernel):
    from mpsph.testing import check_lattice_consistency

    check_lattice_consistency(operators, kernel, dim=3)


#: C1 of the table in the module docstring, each cell rounded up in its last digit
SENSITIVITY = {("mps", 2.1): 6.59, ("mps", 3.1): 4.94, ("xiang_chen", 3.1): 5.31, ("sph", 2.6): 4.28,
               ("sph", 3.1): 3.59}


@pytest.mark.parametrize("operators, kernel, k", [
    (MPSOperators(), MPSWeight(), 2.1), (SPHOperators(), CubicSpline(), 2.6),
], ids=["mps-2.1", "sph-2.6"])
def test_builtin_gradients_on_jittered_lattices(operators, kernel, k):
    """The first-order jitter bound with the documented sensitivity as the claim (3.1 l0, the
    flagship's MPS radius, runs in test_builtin_operator_sets; 2.6 l0 is the flagship's ISPH radius)."""
    out = check_jittered_gradient(operators, kernel, radii_=(k,), sensitivity=SENSITIVITY[(operators.name, k)])
    E_lat, C1 = out[k]
    assert C1 > 0.99 * SENSITIVITY[(operators.name, k)]  # the claim is the measured value, not a wide margin
    assert E_lat < (1e-12 if operators.name != "sph" else 0.02)  # exact on the lattice; SPH: lattice_tolerance


def test_sph_is_least_sensitive_to_jitter():
    """At the same support (3.1 l0) the SPH gradient with volumes 1/n_j moves least with its particles."""
    c = {name: jitter_sensitivity(ops, kernel, 3.1)[1] for name, ops, kernel in
         [("mps", MPSOperators(), MPSWeight()), ("xiang_chen", XiangChenOperators(), CubicSpline()),
          ("sph", SPHOperators(), CubicSpline())]}
    assert c["sph"] < c["mps"] < c["xiang_chen"], c
    for name, value in c.items():
        assert SENSITIVITY[(name, 3.1)] - 0.015 < value <= SENSITIVITY[(name, 3.1)], (name, value)


def test_builtin_rheologies():
    check_rheology(Newtonian(viscosity=1e-3), newtonian=1e-3)
    cross = Cross(bingham_viscosity=0.07, bingham_yield_stress=25.0)
    check_rheology(cross, shear_thinning=True, bounds=(0.07, 70.0))
    check_rheology(Cross(mu_0=5.0, mu_inf=0.01, K=0.3, m=0.7), shear_thinning=True, bounds=(0.01, 5.0))
    papanastasiou = Bingham(yield_stress=25.0, plastic_viscosity=0.07, exponent=100.0)
    # mu g = mu_B g + tau (1 - exp(-m g)) >= tau (1 - 1e-12) once m g >= 27.7
    check_rheology(papanastasiou, shear_thinning=True, yield_stress=25.0 * (1 - 1e-12), yield_rate=27.7 / 100.0)
    bi = Bingham(yield_stress=25.0, plastic_viscosity=0.07, regularisation="biviscosity", yield_viscosity=70.0)
    check_rheology(bi, shear_thinning=True, yield_stress=25.0, yield_rate=bi.yield_rate())
    check_rheology(Bingham(yield_stress=0.0, plastic_viscosity=0.07), newtonian=0.07)  # tau_B = 0: Newtonian


# ----------------------------------------------------------------------------- broken plugins

class HalfNormalised(CubicSpline):
    """A cubic spline with the 2D normalisation halved."""

    name = "half_normalised"

    def weight(self, r, re, dim):
        return 0.5 * super().weight(r, re, dim)

    def derivative(self, r, re, dim):
        return 0.5 * super().derivative(r, re, dim)


class WrongDerivative(CubicSpline):
    name = "wrong_derivative"

    def derivative(self, r, re, dim):
        return 1.1 * super().derivative(r, re, dim)


class FlippedGradient(MPSOperators):
    """MPS with a sign error in the gradient."""

    name = "flipped_gradient"

    def gradient(self, pairs, phi):
        return -super().gradient(pairs, phi)


class OrderDependent(SPHOperators):
    """SPH whose divergence depends on the particle numbering: a term in the index times the number
    density's departure from its lattice value (zero inside a lattice, so only the clouds see it)."""

    name = "order_dependent"

    def divergence(self, pairs, u):
        n, n0 = self.number_density(pairs), self.reference_density(pairs.re)
        return super().divergence(pairs, u) + 1e-3 * np.arange(pairs.n_particles) * (n / n0 - 1.0)


class LeakyMomentum(SPHOperators):
    """SPH with the difference form sum_j V_j (p_j - p_i) grad W / rho as its pressure gradient (consistent,
    but not antisymmetric pair by pair), while claiming momentum conservation."""

    name = "leaky_momentum"

    def pressure_gradient(self, pairs, p, rho):
        return self.gradient(pairs, p) / rho


class StaleFactors(MPSOperators):
    """MPS whose Laplacian coefficients halve every pair with a WALL end (symmetric, and nothing changes on
    the all-fluid lattices), while the inherited laplacian_factors still give the unchanged ones: the
    pressure matrix built from them would not be the set's Laplacian."""

    name = "stale_factors"

    def laplacian_coefficients(self, pairs):
        c = super().laplacian_coefficients(pairs)
        wall = (pairs.kind[pairs.rows()] == mpsph.WALL) | (pairs.kind[pairs.indices] == mpsph.WALL)
        return np.where(wall, 0.5 * c, c)


class NonVanishingWeight(MPSWeight):
    """w = re/r, the MPS weight without its - 1: it does not vanish at the support radius (w(re) = 1)."""

    name = "non_vanishing"

    def weight(self, r, re, dim):
        return np.where(np.asarray(r) < re, re / np.maximum(r, 1e-300), 0.0)

    def derivative(self, r, re, dim):
        return np.where(np.asarray(r) < re, -re / np.maximum(r, 1e-300) ** 2, 0.0)


class NegativeAtRest(mpsph.Rheology):
    name = "negative_at_rest"

    def viscosity(self, shear_rate):
        return np.where(np.asarray(shear_rate) == 0.0, -1.0, 1.0)

    def max_viscosity(self):
        return 1.0


def test_a_wrong_normalisation_is_caught():
    with pytest.raises(PropertyViolation, match=r"half_normalised' violates 'integrates to 1' on dim=2.*violation 0\.5"):
        check_kernel(HalfNormalised())


def test_a_wrong_derivative_is_caught():
    with pytest.raises(PropertyViolation, match="derivative matches a central difference"):
        check_kernel(WrongDerivative())


def test_a_sign_error_is_caught():
    with pytest.raises(PropertyViolation, match=r"flipped_gradient' violates 'gradient of a linear field is its "
                                                r"slope' on interior particle.*violation 2"):
        check_operator_set(FlippedGradient(), MPSWeight())


def test_a_dependence_on_the_particle_order_is_caught():
    with pytest.raises(PropertyViolation, match="divergence does not depend on the particle order"):
        check_operator_set(OrderDependent(), CubicSpline())


def test_a_false_claim_of_momentum_conservation_is_caught():
    with pytest.raises(PropertyViolation, match="pressure_gradient conserves momentum"):
        check_operator_set(LeakyMomentum(), CubicSpline())


def test_laplacian_factors_that_are_not_the_coefficients_are_caught():
    with pytest.raises(PropertyViolation, match="laplacian_factors are laplacian_coefficients before the dummy mask"):
        check_operator_set(StaleFactors(), MPSWeight(), dims=(2,))


def test_a_weight_that_jumps_at_the_support_is_caught_on_jittered_lattices():
    """re/r is exact on the lattice (n0 is its own lattice sum) but jumps by re/re = 1 as a neighbour
    crosses re: at re = 2.2365 l0 the eight lattice points at sqrt(5) l0 leave the support once they move
    0.0004 l0 outward, and the gradient jumps by d/n0 = 0.07, beyond eps C1 for every jitter up to about
    0.025 l0 (more than half of the log-uniform jitters the kit draws). The linearisation's worst case
    at 0.1 l0 already fails, deterministically: its pattern moves those points out of the support, and
    their jumps add to the first-order change (0.321 against the bound 0.292)."""
    check_lattice_consistency(MPSOperators(), NonVanishingWeight(), radii_=(2.2365,))
    with pytest.raises(PropertyViolation, match=r"'mps' violates 'gradient of a linear field within its "
                                                r"first-order jitter bound.*re = 2.2365 l0, 2D, kernel 'non_vanishing'"):
        check_jittered_gradient(MPSOperators(), NonVanishingWeight(), radii_=(2.2365,))


def test_a_false_sensitivity_claim_is_caught():
    with pytest.raises(PropertyViolation, match=r"first-order jitter sensitivity C1 within its claim.*"
                                                r"violation 4\.93, allowed 4"):
        check_jittered_gradient(MPSOperators(), MPSWeight(), radii_=(3.1,), sensitivity=4.0)


def test_a_negative_viscosity_is_caught():
    with pytest.raises(PropertyViolation, match="viscosity positive and finite"):
        check_rheology(NegativeAtRest())
