"""How walls enter the viscous term: the velocity the fluid sees on its solid neighbours.

Three treatments (``Method.wall_velocity``), applied to the strain-rate and viscous stages only
(the pressure equation has its own wall rows):

- ``no_slip``: solid particles keep their prescribed velocity u_w (classic MPS, Koshizuka & Oka
  1996); dummies take no part. Exact for a wall particle on the wall surface, but the deeper layers
  at u_w make the near-wall stencil inconsistent once re > 2 l0.
- ``mirror``: no slip through ghost velocities (the linear extrapolation of Morris, Fox & Zhu 1997,
  J. Comput. Phys. 136, 214-226, generalised per particle as in Adami, Hu & Adams 2012, J. Comput.
  Phys. 231, 7057-7075). A solid particle j at distance d_j behind the surface (its nearest surface
  point s_j, inward normal n_j) takes

      u_j = u_w - (d_j / delta_j) (u~(s_j + delta_j n_j) - u_w),   delta_j = max(d_j, l0/2),

  u~ the Shepard average of the fluid velocity at the mirror point (cubic-spline weight of support
  ``reach`` l0); u_j = u_w on the surface (d_j = 0) and where no fluid is near. Dummies take part.
  On a flat wall the profile is continued oddly through u_w: that is exact for a linear profile
  and, unlike u_j = u_w, puts no forcing into the row-alternating mode that gradient-of-gradient
  operators (eq. 8 of Xiang & Chen 2012) cannot see.
- ``free_slip``: walls take no part in the viscous sums (zero shear stress on the wall).

Scenes give the nearest surface point of every solid particle in ``SceneData.surface``
(:func:`box_surface` for box-shaped containers); ``mirror`` needs it.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .neighbours import points_within
from .state import DUMMY, FLUID, WALL

TREATMENTS = ("no_slip", "mirror", "free_slip")


def box_surface(x: np.ndarray, kind: np.ndarray, lower, upper) -> np.ndarray:
    """Nearest point of the box [lower, upper] (m) for every solid particle; NaN rows for fluid."""
    s = np.clip(x, np.asarray(lower, float), np.asarray(upper, float))
    s[kind == FLUID] = np.nan
    return s


def viscous_kinds(kind: np.ndarray, treatment: str) -> np.ndarray:
    """The kind array the viscous operators see: dummies become walls for ``mirror``, walls become
    dummies for ``free_slip`` (operators skip dummy neighbours in their sums)."""
    if treatment == "mirror":
        return np.where(kind == DUMMY, WALL, kind).astype(np.int8)
    if treatment == "free_slip":
        return np.where(kind == WALL, DUMMY, kind).astype(np.int8)
    return kind


@nb.njit(cache=True)
def _shepard_sum(indptr, indices, dist, values, support):
    """sum_j w_j v_j / sum_j w_j per point, w the cubic-spline shape of support radius ``support``."""
    m, k = indptr.shape[0] - 1, values.shape[1]
    out = np.zeros((m, k))
    total = np.zeros(m)
    for i in range(m):
        for p in range(indptr[i], indptr[i + 1]):
            q = dist[p] / (0.5 * support)
            w = 1.0 - 1.5 * q * q + 0.75 * q * q * q if q < 1.0 else 0.25 * (2.0 - q) ** 3
            total[i] += w
            for a in range(k):
                out[i, a] += w * values[indices[p], a]
        if total[i] > 0.0:
            for a in range(k):
                out[i, a] /= total[i]
    return out, total > 0.0


def shepard_average(points: np.ndarray, x: np.ndarray, values: np.ndarray, support: float,
                    period=None, origin=None) -> tuple[np.ndarray, np.ndarray]:
    """Shepard average sum_j w_j v_j / sum_j w_j of per-particle ``values`` (n,) or (n, k) at
    ``points`` (m, d), over the particles x (n, d) closer than ``support`` (m), w the 2D/3D
    cubic-spline shape of that support; periodic axes as in :mod:`mpsph.neighbours`. Returns the
    averages ((m,) or (m, k); 0 where no particle is near) and a flag per point: some particle near."""
    v = np.asarray(values, dtype=np.float64)
    flat = v.ndim == 1
    indptr, indices, dist = points_within(points, x, support, period, origin)
    out, near = _shepard_sum(indptr, indices, dist, np.ascontiguousarray(v.reshape(len(v), -1)), float(support))
    return (out[:, 0] if flat else out), near


def ghost_velocities(x: np.ndarray, u: np.ndarray, kind: np.ndarray, surface: np.ndarray, l0: float,
                     period: np.ndarray, origin: np.ndarray, reach: float = 1.5) -> np.ndarray:
    """The velocities (N, d) m/s the viscous stages see under ``mirror``: u on fluid particles, the
    ghost velocity of the module docstring on solid ones (Shepard support ``reach`` l0)."""
    out = u.copy()
    solid = np.flatnonzero(kind != FLUID)
    fluid = kind == FLUID
    if solid.size == 0 or not np.any(fluid):
        return out
    xs, s, uw = x[solid], surface[solid], u[solid]
    gap = s - xs
    d = np.linalg.norm(gap, axis=1)
    behind = d > 1e-9 * l0
    n = np.zeros_like(gap)
    n[behind] = gap[behind] / d[behind, None]
    delta = np.maximum(d, 0.5 * l0)
    ut, near = shepard_average(s + delta[:, None] * n, x[fluid], u[fluid], reach * l0, period, origin)
    ratio = np.where(behind & near, d / delta, 0.0)
    out[solid] = uw - ratio[:, None] * (ut - uw)
    return out
