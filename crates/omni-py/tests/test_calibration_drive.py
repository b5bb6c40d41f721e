"""The wheel calibration says when it cannot be trusted, and the shipped calibration drive
calibrates: scenarios/radius_mismatch.toml's 7 s square gives 1 usable window of 6 and
radius uncertainties of about 0.5, so calibrate warns (omnidrive.CalibrationWarning);
scenarios/calibration_drive.toml (the same robot, the 80 s drive of the calibration tests)
recovers its radius and angle errors without a warning."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od
from drives import calibration_drive

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def test_calibrate_warns_on_the_radius_mismatch_square() -> None:
    r = od.simulate(SCENARIOS / "radius_mismatch.toml")
    with pytest.warns(od.CalibrationWarning, match=r"1 of 6 windows used .*radius uncertainty of wheel\(s\) 0") as w:
        fit = od.calibrate(r)
    assert (fit.used, fit.windows) == (1, 6)
    assert np.all(fit.radius_std > 0.1)  # measured: 0.49 to 0.54
    assert "calibration_drive.toml" in str(w[0].message)


def test_the_shipped_calibration_drive_recovers_the_radius_errors() -> None:
    s = od.load_scenario(SCENARIOS / "calibration_drive.toml")
    assert s["command"]["segment"] == [dict(g, frame="body") for g in calibration_drive()]
    assert s["sim"]["duration"] == 80.0 and s["sim"]["log_every"] == 1 and s["sensors"]["pose"]["enabled"]
    mismatch = od.load_scenario(SCENARIOS / "radius_mismatch.toml")["robot"]["mismatch"]
    assert s["robot"]["mismatch"] == mismatch  # the same robot
    with warnings.catch_warnings():
        warnings.simplefilter("error", od.CalibrationWarning)
        fit = od.calibrate(od.simulate(s))
    want = 1.0 + np.asarray(mismatch["wheel_radius"])
    # Measured: within 0.0007 of the planted scales (+3, -2, +1, -3 %), angles within 0.09 deg.
    np.testing.assert_allclose(fit.radius_scales, want, atol=0.001)
    np.testing.assert_allclose(np.degrees(fit.angle_offsets), mismatch["drive_angle_deg"], atol=0.15)
    assert fit.used >= 40 and np.all(fit.radius_std < 0.002)
