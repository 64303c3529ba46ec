"""Surge-front position of a dam break, against tabulated data (Martin & Moyce 1952; Koshizuka & Oka 1996).

The front z is the largest horizontal coordinate of the fluid particles plus l0/2 (a particle
stands for the cell around it), measured from the wall the column leans on (x = 0). In the
dimensionless form of Martin & Moyce, Z = z/L and T = t sqrt(2 g / L), L the column width.

Errors at each data point T_k <= ``max_time``: e_k = (Z_sim(T_k) - Z_k)/Z_k. Simulations lead this
experiment early on (the gate's lifting time), so the metric also fits one time shift s >= 0
(least squares of the relative errors of Z_sim(T_k - s)) and reports the errors after it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

import mpsph
from mpsph.data import read_table


class FrontPosition(mpsph.Metric):
    """Surge-front position z (m), and Z = z/L against T = t sqrt(2g/L) compared with data."""

    name = "front_position"

    class Params(mpsph.Params):
        reference: str | None = mpsph.param(None, unit="1", description="CSV of the data (columns 'T [1]', 'Z [1]'), relative to the study file")
        length: str = mpsph.param("column_width", unit="1", description="the scene length L that Z and T are scaled by")
        max_time: float = mpsph.param(3.5, unit="1", gt=0, description="last dimensionless time T of the comparison")
        max_shift: float = mpsph.param(1.0, unit="1", ge=0, description="largest time shift (in T) the fit may use")

    def sample(self, state, scene):
        fluid = state.kind == mpsph.FLUID
        return {"front": float(np.max(state.x[fluid, 0]) + 0.5 * scene.l0)}

    def _scales(self, scene):
        L = scene.lengths[self.params.length]
        return L, np.sqrt(2.0 * np.linalg.norm(scene.gravity) / L)

    def _reference(self, base_dir):
        table = read_table(Path(base_dir) / self.params.reference)
        keep = table["T"] <= self.params.max_time + 1e-12
        return table["T"][keep], table["Z"][keep]

    def dimensionless(self, series, scene):
        L, rate = self._scales(scene)
        return np.asarray(series["t"]) * rate, np.asarray(series["front"]) / L

    def evaluate(self, series, case):
        T, Z = self.dimensionless(series, case.scene)
        out = {"front_final": float(series["front"][-1])}
        if self.params.reference is None:
            return out
        T_ref, Z_ref = self._reference(case.base_dir)
        T_ref_in = T_ref[T_ref <= T[-1] + 1e-12]
        if T_ref_in.size == 0:
            return out
        Z_ref = Z_ref[: T_ref_in.size]

        def rel(shift):
            return (np.interp(T_ref_in - shift, T, Z, left=Z[0]) - Z_ref) / Z_ref

        raw = rel(0.0)
        fit = minimize_scalar(lambda s: float(np.sum(rel(s) ** 2)), bounds=(0.0, self.params.max_shift),
                              method="bounded", options={"xatol": 1e-5})
        shifted = rel(fit.x)
        L, rate = self._scales(case.scene)
        out.update({
            "front_error_max": float(np.max(np.abs(raw))),
            "front_error_rms": float(np.sqrt(np.mean(raw**2))),
            "front_shift": float(fit.x),
            "front_shift_seconds": float(fit.x / rate),
            "front_shifted_error_max": float(np.max(np.abs(shifted))),
            "front_points": [{"T": float(t), "Z_data": float(zr), "Z": float(zr * (1 + e)), "error": float(e),
                              "shifted_error": float(es)} for t, zr, e, es in zip(T_ref_in, Z_ref, raw, shifted)],
        })
        return out

    def compare(self, cases):
        """Relative difference of Z(T) between successive resolutions: the largest over every sample
        with T <= max_time (``max_rel_diff``) and over the data points (``data_max_rel_diff``)."""
        rows = []
        for coarse, fine in zip(cases, cases[1:]):
            Tc, Zc = self.dimensionless(coarse["series"], coarse["info"].scene)
            Tf, Zf = self.dimensionless(fine["series"], fine["info"].scene)
            t_end = min(self.params.max_time, Tc[-1], Tf[-1]) + 1e-12
            grid = Tf[Tf <= t_end]
            diff = np.abs(np.interp(grid, Tc, Zc) - np.interp(grid, Tf, Zf)) / np.interp(grid, Tf, Zf)
            row = {"spacing": coarse["spacing"], "finer_spacing": fine["spacing"],
                   "max_rel_diff": float(np.max(diff)) if diff.size else float("nan"),
                   "at_T": float(grid[np.argmax(diff)]) if diff.size else float("nan")}
            if self.params.reference is not None:
                T_ref, _ = self._reference(fine["info"].base_dir)
                T_ref = T_ref[T_ref <= t_end]
                zf = np.interp(T_ref, Tf, Zf)
                row["data_max_rel_diff"] = float(np.max(np.abs(np.interp(T_ref, Tc, Zc) - zf) / zf)) if T_ref.size else float("nan")
            rows.append(row)
        out = {"front_convergence": rows}
        if rows:
            out["front_finest_pair_max_rel_diff"] = rows[-1]["max_rel_diff"]
            if "data_max_rel_diff" in rows[-1]:
                out["front_finest_pair_data_max_rel_diff"] = rows[-1]["data_max_rel_diff"]
        return out

    def plot(self, cases, path):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        tmax = 0.0
        for case in cases:
            T, Z = self.dimensionless(case["series"], case["info"].scene)
            keep = T <= 1.1 * self.params.max_time
            L = case["info"].scene.lengths[self.params.length]
            ax.plot(T[keep], Z[keep], label=f"{case['method']}, L/l0 = {L / case['spacing']:.0f}")
            tmax = max(tmax, float(T[keep][-1]))
        if self.params.reference is not None and cases:
            T_ref, Z_ref = self._reference(cases[0]["info"].base_dir)
            ax.plot(T_ref, Z_ref, "ko", label=Path(self.params.reference).stem.replace("_", " "))
        ax.set_xlabel(r"$T = t\,\sqrt{2g/L}$")
        ax.set_ylabel(r"$Z = z/L$")
        ax.set_xlim(0, tmax)
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_title("Surge front position")
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path


@mpsph.hookimpl
def mpsph_metrics():
    return [FrontPosition]
