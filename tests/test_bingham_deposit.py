"""The Bingham long run (studies/bingham_deposit.yaml) against the deposit of Coussot et al. 1996.

Issue 3 asks for the final runout within 5% of the analytical 2.785 m. Measured with classic MPS
(implicit step, harmonic mean, mirrored walls): 2.536 m at l0 = 0.01 m at t = 4 s (-8.9%), the
front still creeping at about 1 cm/s (arithmetic mean: -10.9% at 0.01 m, -8.2% at 0.005 m);
converging from below, slowly.
The bound is not met: the test states it and is expected to fail until it is.
"""
from __future__ import annotations

import pytest

from conftest import load, with_resolutions
from mpsph.runner import run_study


@pytest.mark.slow
@pytest.mark.xfail(reason="measured -8.9% (l0 = 0.01 m) at 4 s against the 5% bound", strict=False)
def test_bingham_deposit_runout(registry, tmp_path):
    study = with_resolutions(load("bingham_deposit.yaml", registry), [0.01])
    row = run_study(study, tmp_path, quiet=True).rows[0]
    assert row["status"] == "finished", row["diagnosis"]
    print(f"\nrunout {row['runout']:.3f} m (exact {row['runout_exact']:.3f}), error {row['runout_error']:+.3f}, "
          f"stopped at {row['stop_time']} s, {row['wall_seconds']:.0f} s")
    assert row["runout_exact"] == pytest.approx(2.785, abs=1e-3)
    assert abs(row["runout_error"]) < 0.05
