"""The Wendland C2 kernel (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068), 2D and 3D.

With q = r/h and h = re/2 (support r < 2h = re):

    W(r) = alpha (1 - q/2)^4 (1 + 2q),   dW/dr = -5 alpha q (1 - q/2)^3 / h,

alpha = 7/(4 pi h^2) in 2D and 21/(16 pi h^3) in 3D (units 1/m^dim), so that W integrates to 1.
Positive definite Fourier transform: no pairing instability at large neighbour numbers.
"""
from __future__ import annotations

import numpy as np

import mpsph


def _alpha(h: float, dim: int) -> float:
    if dim == 2:
        return 7.0 / (4.0 * np.pi * h * h)
    if dim == 3:
        return 21.0 / (16.0 * np.pi * h**3)
    raise ValueError(f"Wendland C2 is defined here for dim = 2 or 3, got {dim}")


class WendlandC2(mpsph.Kernel):
    """Wendland C2, W(r; h = re/2), 1/m^dim."""

    name = "wendland_c2"
    normalised = True

    def weight(self, r, re, dim):
        h = 0.5 * float(re)
        q = np.asarray(r, dtype=float) / h
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return np.where(q < 2.0, _alpha(h, dim) * t**4 * (1.0 + 2.0 * q), 0.0)

    def derivative(self, r, re, dim):
        h = 0.5 * float(re)
        q = np.asarray(r, dtype=float) / h
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return np.where(q < 2.0, -5.0 * _alpha(h, dim) * q * t**3 / h, 0.0)


@mpsph.hookimpl
def mpsph_kernels():
    return [WendlandC2]
