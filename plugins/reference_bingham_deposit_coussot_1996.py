"""The static deposit of a Bingham column on a horizontal bed (Coussot, Proust & Ancey 1996).

A Bingham layer stops where its surface slope can no longer overcome the yield stress; in the
long-wave limit the deposit behind the front is (d measured back from it)

    h(d) = sqrt(2 tau_B d / (rho g))                                    (m)

Coussot, Proust & Ancey 1996, "Rheological interpretation of deposits of yield stress fluids",
J. Non-Newtonian Fluid Mech. 66, 55-70 (../shared/REFERENCE.md section 6). A column of width a and
height H against a wall at x = 0 keeps a plateau of height H up to x_p and ends in that profile:
the wedge is D = rho g H^2 / (2 tau_B) long and holds (2/3) D H, so by area conservation
x_p = a - (2/3) D and the runout is x_p + D (for the seed's case, tau_B = 25 Pa, rho = 1200 kg/m^3,
a = 2 m, H = 0.1 m: D = 2.354 m, x_p = 0.431 m, runout 2.785 m). A column too short for a plateau
(x_p < 0) spreads into a pure wedge of the same area: D = (3 a H / (2 sqrt(2 tau_B/(rho g))))^(2/3).

Quantities: ``runout`` (m from the wall) and ``h`` (m) at the points x: min(H, sqrt(2 tau_B
(x_f - x)/(rho g))) up to the front x_f, 0 beyond it. a and H are the scene lengths ``width`` and
``height`` name (``dam_break``: column_width, column_height); tau_B defaults to the rheology's
``yield_stress`` or ``bingham_yield_stress``. A fluid without a yield stress has no static
deposit: both quantities are None then.
"""
from __future__ import annotations

import numpy as np

import mpsph
from mpsph.errors import MpsphError, nearest


def coussot_runout(width: float, height: float, yield_stress: float, density: float, gravity: float) -> float:
    """Runout (m, from the wall) of the static deposit of a column width x height (m), 2D."""
    k = 2.0 * yield_stress / (density * gravity)  # h^2 = k d, m
    wedge = height**2 / k
    plateau = width - 2.0 / 3.0 * wedge
    if plateau >= 0.0:
        return plateau + wedge
    return (3.0 * width * height / (2.0 * np.sqrt(k))) ** (2.0 / 3.0)


class BinghamDeposit(mpsph.Reference):
    """The final deposit of a Bingham column (Coussot, Proust & Ancey 1996): runout (m) and height h(x) (m)."""

    name = "bingham_deposit_coussot_1996"
    quantities = ("runout", "h")

    class Params(mpsph.Params):
        yield_stress: float | None = mpsph.param(None, unit="Pa", gt=0, description="tau_B (default: the "
                                                 "rheology's yield_stress or bingham_yield_stress)")
        width: str = mpsph.param("column_width", unit="1",
                                 description="the scene length giving the column width a (m)")
        height: str = mpsph.param("column_height", unit="1",
                                  description="the scene length giving the column height H (m)")

    def yield_stress(self, case) -> float | None:
        """tau_B (Pa): the parameter, else the rheology's; None if neither has one."""
        if self.params.yield_stress is not None:
            return self.params.yield_stress
        params = getattr(case.rheology, "params", None)
        for key in ("yield_stress", "bingham_yield_stress"):
            value = getattr(params, key, None)
            if value:
                return float(value)
        return None

    def _length(self, case, key: str) -> float:
        name = getattr(self.params, key)
        if name not in case.scene.lengths:
            raise MpsphError(f"reference {self.name}: {key}: the scene has no length {name!r}; "
                             f"{nearest(name, case.scene.lengths)}")
        return float(case.scene.lengths[name])

    def evaluate(self, quantity, case, x=None, t=None):
        if quantity not in self.quantities:
            raise self.unknown(quantity)
        tau = self.yield_stress(case)
        if tau is None:
            return None
        width, height = self._length(case, "width"), self._length(case, "height")
        g = float(np.linalg.norm(case.scene.gravity))
        runout = float(coussot_runout(width, height, tau, case.density, g))
        if quantity == "runout":
            return runout
        if x is None:
            raise ValueError(f"reference {self.name}: h needs the points x, (n, dim) m")
        behind = np.maximum(runout - np.asarray(x, dtype=float)[:, 0], 0.0)  # d, m back from the front
        return np.minimum(height, np.sqrt(2.0 * tau * behind / (case.density * g)))


@mpsph.hookimpl
def mpsph_references():
    return [BinghamDeposit]
