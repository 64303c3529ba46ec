"""mpsph.testing on every built-in kernel, operator set and rheology, and on deliberately broken ones.

Lattice errors of the SPH operators (cubic spline, interior particle; relative, gradient of a
linear field / Laplacian of |x|^2), the reason for ``SPHOperators.lattice_tolerance = 0.02``:
    2D  re = 2.1 l0: 0.57% / 0.33%   2.6: 1.06% / 0.01%   3.1: 0.38% / 1.54%   4.1: 0.11% / 1.14%
    3D  re = 2.1 l0: 1.71% / 0.94%   2.6: 0.38% / 1.24%   3.1: 0.18% / 0.74%   4.1: 0.01% / 0.96%
"""
from __future__ import annotations

import numpy as np
import pytest

import mpsph
from mpsph.testing import PropertyViolation, check_kernel, check_operator_set, check_rheology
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
    """SPH whose divergence depends on the particle numbering (adds a term in the index)."""

    name = "order_dependent"

    def divergence(self, pairs, u):
        return super().divergence(pairs, u) + 1e-3 * np.arange(pairs.n_particles)


class LeakyMomentum(SPHOperators):
    """SPH with the difference form sum_j V_j (p_j - p_i) grad W / rho as its pressure gradient (consistent,
    but not antisymmetric pair by pair), while claiming momentum conservation."""

    name = "leaky_momentum"

    def pressure_gradient(self, pairs, p, rho):
        return self.gradient(pairs, p) / rho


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


def test_a_negative_viscosity_is_caught():
    with pytest.raises(PropertyViolation, match="viscosity positive and finite"):
        check_rheology(NegativeAtRest())
