"""The example plugins through the mpsph.testing kit, and a short dam break that uses both."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mpsph.registry import default_registry
from mpsph.runner import run_study
from mpsph.testing import check_kernel, check_operator_set, check_rheology
from mpsph_example.herschel_bulkley import HerschelBulkley
from mpsph_example.wendland_c2 import WendlandC2

HERE = Path(__file__).resolve().parents[1]


def test_wendland_c2_is_a_kernel():
    check_kernel(WendlandC2())


def test_wendland_c2_with_the_sph_operators():
    """Wendland C2 needs a wider support than the cubic spline: on the square lattice the SPH gradient
    of a linear field / Laplacian of |x|^2 are off by 5.1% / 5.9% at re = 2.1 l0, 3.6% / 4.7% at 2.6,
    0.7% / 2.0% at 3.1, 0.7% / 2.05% at 3.6 and 0.2% / 1.6% at 4.1 (2D, measured). So the kit checks
    re >= 3.1 l0 to 2.5%, and the example study uses 3.6 l0."""
    sph = default_registry().create("operators", "sph")
    check_operator_set(sph, WendlandC2(), radii_=(3.1, 3.6, 4.1), tolerance=0.025)


def test_herschel_bulkley_is_a_rheology():
    hb = HerschelBulkley(yield_stress=10.0, consistency=1.0, index=0.5)
    check_rheology(hb, shear_thinning=True, yield_stress=10.0 * (1 - 1e-12), yield_rate=0.3)
    # tau_y = 0, n = 1: a Newtonian fluid of viscosity K (above gamma_min the power law is exact)
    check_rheology(HerschelBulkley(yield_stress=0.0, consistency=0.5, index=1.0), newtonian=0.5)
    g = np.array([0.1, 1.0, 10.0])  # tau = tau_y (1 - exp(-m g)) + K g^n
    assert np.allclose(hb.viscosity(g) * g, 10.0 * -np.expm1(-100.0 * g) + g**0.5, rtol=1e-12)


def test_the_plugins_are_installed_as_third_party():
    registry = default_registry()
    assert registry.origin("kernel", "wendland_c2") == "wendland_c2"
    assert registry.origin("rheology", "herschel_bulkley") == "herschel_bulkley"
    info = {p.name: p for p in registry.plugins()}
    assert not info["wendland_c2"].builtin


def test_a_small_study_runs_with_both(tmp_path):
    result = run_study(HERE / "study.yaml", tmp_path, quiet=True)
    row = result.rows[0]
    assert row["status"] == "finished", row["diagnosis"]
    assert row["front_final"] > 0.06  # the column (0.05 m wide) has started to spread
