"""Hydrostatic pressure at the floor: the lowest row of fluid particles against rho g H.

Analytical solution of a fluid of depth H at rest: p = rho g (H - y) (../shared/REFERENCE.md
section 6). The metric samples the mean pressure of the fluid particles within l0/2 of the height
of the lowest row of the initial lattice (a fixed band, so the row does not follow one stray
particle) and the largest fluid speed; over the last ``window`` seconds it reports the time mean of that
row pressure over rho g H, its noise (standard deviation over time, over rho g H) and the largest
spurious speed.
"""
from __future__ import annotations

import numpy as np

import mpsph


class FloorPressure(mpsph.Metric):
    """Mean pressure of the lowest fluid row (Pa) and the largest fluid speed (m/s)."""

    name = "floor_pressure"

    class Params(mpsph.Params):
        window: float = mpsph.param(0.2, unit="s", gt=0, description="averaging window at the end of the run")
        length: str = mpsph.param("height", unit="1", description="the scene length giving the fluid depth H")

    def sample(self, state, scene):
        fluid = state.kind == mpsph.FLUID
        y = state.x[fluid, -1]
        y_row = scene.x[scene.kind == mpsph.FLUID, -1].min()
        row = np.abs(y - y_row) < 0.5 * scene.l0
        return {"floor_pressure": float(np.mean(state.p[fluid][row])) if row.any() else float("nan"),
                "fluid_speed_max": float(np.max(np.linalg.norm(state.u[fluid], axis=1)))}

    def evaluate(self, series, case):
        t = np.asarray(series["t"])
        p = np.asarray(series["floor_pressure"])
        speed = np.asarray(series["fluid_speed_max"])
        expected = case.density * np.linalg.norm(case.scene.gravity) * case.scene.lengths[self.params.length]
        late = t >= t[-1] - self.params.window - 1e-12
        return {"floor_pressure_expected": float(expected),
                "floor_pressure_ratio": float(np.nanmean(p[late]) / expected),
                "floor_pressure_noise": float(np.nanstd(p[late]) / expected),
                "floor_speed_max": float(np.max(speed[late]))}


@mpsph.hookimpl
def mpsph_metrics():
    return [FloorPressure]
