"""The velocity profile across a channel against plane Poiseuille or Couette flow.

Poiseuille (body force f, G = rho f, half-gap h, y from the lower wall; Bingham yield stress tau_B
and plastic viscosity mu_B, tau_B = 0 for a Newtonian fluid, ../shared/REFERENCE.md section 6):
plug half-width y0 = tau_B/G about the centreline; for y <= h - y0,
u = (G (h y - y^2/2) - tau_B y)/mu_B, and the plug moves at U = (G h - tau_B)^2/(2 mu_B G).
Couette (top wall at speed U, gap H): u = U y/H.

The profile is the mean u_x of the fluid particles in each row of the initial lattice (y from the
lower wall plane, y = 0), at the last sample. The error is the RMS over the layers of u - u_exact, relative to the largest exact
speed; the plug half-width is where the simulated profile comes within ``plug_tolerance`` of its
maximum.
"""
from __future__ import annotations

import numpy as np

import mpsph


class VelocityProfile(mpsph.Metric):
    """u_x(y) across a channel and its error against the analytical Poiseuille or Couette profile."""

    name = "velocity_profile"

    class Params(mpsph.Params):
        flow: str = mpsph.param("poiseuille", unit="1", pattern="^(poiseuille|couette)$",
                                description="the analytical flow: poiseuille (body force) or couette (moving wall)")
        plug_tolerance: float = mpsph.param(0.01, unit="1", gt=0, lt=1,
                                            description="a layer is in the plug within this fraction of the top speed")

    def __init__(self, params=None, **values):
        super().__init__(params, **values)
        self.profile: tuple[np.ndarray, np.ndarray] | None = None

    def sample(self, state, scene):
        fluid = state.kind == mpsph.FLUID
        y0 = scene.x[fluid, 1]
        base = y0.min()
        layers = np.unique(np.rint((y0 - base) / scene.l0).astype(int))
        y = base + layers * scene.l0
        index = np.rint((state.x[fluid, 1] - base) / scene.l0).astype(int)
        u = np.array([state.u[fluid, 0][index == k].mean() if np.any(index == k) else np.nan for k in layers])
        self.profile = (y, u)
        return {"profile_u_max": float(np.nanmax(u))}

    def exact(self, y, case):
        scene, rheology = case.scene, case.rheology
        prm = rheology.params
        if self.params.flow == "couette":
            speed = float(np.max(np.abs(scene.u[:, 0])))
            return speed * y / scene.lengths["gap"]
        h = scene.lengths["half_gap"]
        G = case.density * scene.gravity[0]
        tau = getattr(prm, "yield_stress", 0.0)
        mu = getattr(prm, "plastic_viscosity", None) or getattr(prm, "viscosity")
        s = np.minimum(y, 2 * h - y)  # distance from the nearer wall
        sheared = np.minimum(s, max(h - tau / G, 0.0))
        return (G * (h * sheared - sheared**2 / 2) - tau * sheared) / mu

    def evaluate(self, series, case):
        if self.profile is None:
            return {}
        y, u = self.profile
        exact = self.exact(y, case)
        scale = float(np.max(np.abs(exact)))
        out = {"profile_error_rms": float(np.sqrt(np.nanmean((u - exact) ** 2)) / scale),
               "profile_error_max": float(np.nanmax(np.abs(u - exact)) / scale),
               "profile_speed_max": float(np.nanmax(u)), "profile_speed_exact": scale,
               "profile": [{"y": float(a), "u": float(b), "u_exact": float(c)} for a, b, c in zip(y, u, exact)]}
        if self.params.flow == "poiseuille":
            h = case.scene.lengths["half_gap"]
            plug = np.abs(u - np.nanmax(u)) <= self.params.plug_tolerance * np.nanmax(u)
            out["plug_half_width"] = float(np.sum(plug) * case.scene.l0 / 2)
            out["plug_half_width_exact"] = float(min(getattr(case.rheology.params, "yield_stress", 0.0)
                                                     / (case.density * case.scene.gravity[0]), h))
        return out


@mpsph.hookimpl
def mpsph_metrics():
    return [VelocityProfile]
