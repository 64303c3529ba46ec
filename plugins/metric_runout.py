"""Final runout of a yield-stress dam break against the static deposit (Coussot, Proust & Ancey 1996).

A Bingham layer on a horizontal bed stops where its surface slope can no longer overcome the
yield stress; in the long-wave limit the deposit behind the front is (d measured back from it)

    h(d) = sqrt(2 tau_B d / (rho g))                                    (m)

Coussot, Proust & Ancey 1996, "Rheological interpretation of deposits of yield stress fluids",
J. Non-Newtonian Fluid Mech. 66, 55-70 (../shared/REFERENCE.md section 6). A column of width a and
height H against a wall keeps a plateau of height H up to x_p and ends in that profile: the wedge is
D = rho g H^2 / (2 tau_B) long and holds (2/3) D H, so by area conservation x_p = a - (2/3) D and
the runout is x_p + D (for the seed's case, tau_B = 25 Pa, rho = 1200 kg/m^3, a = 2 m, H = 0.1 m:
D = 2.354 m, x_p = 0.431 m, runout 2.785 m). A column too short for a plateau (x_p < 0) spreads
into a pure wedge of the same area: D = (3 a H / (2 sqrt(2 tau_B/(rho g))))^(2/3).

Sampled: the front x_f = max x of the fluid + l0/2 (m). The summary gives the final front
(``runout``, m), the analytical one (``runout_exact``), their relative difference
(``runout_error``) and ``stop_time`` (s): the first sample after which the front moves slower than
``stop_speed`` over ``window`` (a regularised law creeps on, so "stopped" needs a threshold);
None if it never slowed down that much.
"""
from __future__ import annotations

import numpy as np

import mpsph


def coussot_runout(width: float, height: float, yield_stress: float, density: float, gravity: float) -> float:
    """Runout (m, from the wall) of the static deposit of a column width x height (m), 2D."""
    k = 2.0 * yield_stress / (density * gravity)  # h^2 = k d, m
    wedge = height**2 / k
    plateau = width - 2.0 / 3.0 * wedge
    if plateau >= 0.0:
        return plateau + wedge
    return (3.0 * width * height / (2.0 * np.sqrt(k))) ** (2.0 / 3.0)


class Runout(mpsph.Metric):
    """Final front of a yield-stress collapse, its stopping time, and the Coussot et al. 1996 runout."""

    name = "runout"
    errors = ("runout_error",)

    class Params(mpsph.Params):
        yield_stress: float | None = mpsph.param(None, unit="Pa", gt=0, description="tau_B of the deposit law "
                                                 "(default: the rheology's yield_stress or bingham_yield_stress)")
        stop_speed: float = mpsph.param(0.01, unit="m/s", gt=0, description="front speed below which it has stopped")
        window: float = mpsph.param(0.5, unit="s", gt=0, description="time over which the front speed is measured")

    def sample(self, state, scene):
        return {"runout_front": float(np.max(state.x[state.kind == mpsph.FLUID, 0]) + 0.5 * scene.l0)}

    def _yield_stress(self, case) -> float | None:
        if self.params.yield_stress is not None:
            return self.params.yield_stress
        params = getattr(case.rheology, "params", None)
        for key in ("yield_stress", "bingham_yield_stress"):
            value = getattr(params, key, None)
            if value:
                return float(value)
        return None

    def evaluate(self, series, case):
        t = np.asarray(series["t"], dtype=float)
        front = np.asarray(series["runout_front"], dtype=float)
        out = {"runout": float(front[-1]), "stop_time": None}
        later = np.searchsorted(t, t + self.params.window)
        moving = [k for k in range(len(t)) if later[k] < len(t)
                  and (front[later[k]] - front[k]) / (t[later[k]] - t[k]) >= self.params.stop_speed]
        settled = [k for k in range(len(t)) if later[k] < len(t)]
        if settled:
            first_still = (moving[-1] + 1) if moving else 0
            if first_still <= settled[-1]:
                out["stop_time"] = float(t[first_still])
        tau = self._yield_stress(case)
        lengths = case.scene.lengths
        if tau is not None and "column_width" in lengths and "column_height" in lengths:
            exact = coussot_runout(lengths["column_width"], lengths["column_height"], tau, case.density,
                                   float(np.linalg.norm(case.scene.gravity)))
            out.update(runout_exact=exact, runout_error=(out["runout"] - exact) / exact)
        return out


@mpsph.hookimpl
def mpsph_metrics():
    return [Runout]
