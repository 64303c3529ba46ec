"""A regularised Herschel-Bulkley fluid: tau = tau_y + K |gamma|^n past yielding (Herschel & Bulkley 1926).

    mu(|gamma|) = K max(|gamma|, gamma_min)^(n - 1) + tau_y (1 - exp(-m |gamma|)) / |gamma|

The yield part is regularised as Papanastasiou 1987 (exponent m, s; its limit at |gamma| = 0 is
tau_y m), and the power law is held at gamma_min below that rate, where it would diverge for a
shear-thinning index n < 1. With tau_y = 0 it is a power-law fluid, with n = 1 a Bingham fluid.
The largest viscosity is the one at rest: K gamma_min^(n - 1) + tau_y m (n <= 1).
"""
from __future__ import annotations

import numpy as np

import mpsph


class HerschelBulkley(mpsph.Rheology):
    """Regularised Herschel-Bulkley viscosity (Pa s) from the shear-rate magnitude (1/s)."""

    name = "herschel_bulkley"

    class Params(mpsph.Params):
        yield_stress: float = mpsph.param(10.0, unit="Pa", ge=0.0, description="yield stress tau_y")
        consistency: float = mpsph.param(1.0, unit="Pa s^n", gt=0.0, description="consistency K")
        index: float = mpsph.param(0.5, unit="1", gt=0.0, le=1.0, description="flow index n (<= 1: shear-thinning)")
        exponent: float = mpsph.param(100.0, unit="s", gt=0.0, description="Papanastasiou exponent m of the yield part")
        min_shear_rate: float = mpsph.param(1e-3, unit="1/s", gt=0.0,
                                            description="gamma_min, below which the power law is held constant")

    def viscosity(self, shear_rate):
        p = self.params
        g = np.abs(np.asarray(shear_rate, dtype=float))
        power = p.consistency * np.maximum(g, p.min_shear_rate) ** (p.index - 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            yield_part = np.where(g > 0.0, p.yield_stress * -np.expm1(-p.exponent * g) / np.where(g > 0, g, 1.0),
                                  p.yield_stress * p.exponent)
        return power + yield_part

    def max_viscosity(self):
        p = self.params
        return p.consistency * p.min_shear_rate ** (p.index - 1.0) + p.yield_stress * p.exponent


@mpsph.hookimpl
def mpsph_rheologies():
    return [HerschelBulkley]
