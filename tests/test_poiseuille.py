"""Plane Poiseuille flow of a Newtonian fluid: the MPS viscous term, explicit and implicit.

Bound: the steady velocity profile within 2% of u = G (h y - y^2/2)/mu (RMS over the channel,
relative to the centreline speed), with 20 particles across the gap (issue 3's bound for the
Newtonian case). Measured here: 1.3% explicit, 1.7% implicit (MPS Laplacian error near the walls).
"""
from __future__ import annotations

from conftest import load
from mpsph.runner import run_study


def test_newtonian_poiseuille_profile(registry, tmp_path):
    result = run_study(load("poiseuille.yaml", registry), tmp_path, quiet=True)
    rows = {r["method"]: r for r in result.rows}
    assert set(rows) == {"mps_explicit", "mps_implicit"}
    for method, row in rows.items():
        assert row["status"] == "finished", row["diagnosis"]
        print(f"\n{method}: RMS error {row['profile_error_rms']:.4f}, centreline {row['profile_speed_max']:.5f} "
              f"m/s (exact {row['profile_speed_exact']:.5f})")
        assert row["profile_error_rms"] < 0.02
        assert abs(row["profile_speed_max"] / row["profile_speed_exact"] - 1) < 0.03  # the plug speed itself
    stages = result.rows[0]
    import json

    case = json.loads((tmp_path / stages["case"] / "case.json").read_text())
    assert "free_surface" not in case["stages"]  # a closed channel needs no free-surface detection
