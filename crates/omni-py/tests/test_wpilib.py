"""Layout.mecanum against robotpy-wpimath (WPILib) as an independent oracle, and the Python
benchmark script run at a tiny size (its figures come from the full run, never from here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od

ROOT = Path(__file__).resolve().parents[3]


def test_mecanum_equals_wpilib_mecanum_drive_kinematics() -> None:
    pytest.importorskip("wpimath")
    from wpimath.geometry import Translation2d
    from wpimath.kinematics import ChassisSpeeds, MecanumDriveKinematics, MecanumDriveWheelSpeeds

    rng = np.random.default_rng(7)
    for l, w in [(0.3, 0.25), (0.2, 0.4), (1.0, 1.0)]:
        kin = MecanumDriveKinematics(Translation2d(l, w), Translation2d(l, -w), Translation2d(-l, w), Translation2d(-l, -w))
        layout = od.Layout.mecanum(l, w)
        twists = rng.normal(size=(20, 3))
        ours = layout.to_wheel_speeds(twists)
        for t, o in zip(twists, ours):
            s = kin.toWheelSpeeds(ChassisSpeeds(*t))
            np.testing.assert_allclose(o, [s.frontLeft, s.frontRight, s.rearLeft, s.rearRight], atol=1e-12)
            back = kin.toChassisSpeeds(MecanumDriveWheelSpeeds(*o))
            np.testing.assert_allclose(layout.to_twist(o), [back.vx, back.vy, back.omega], atol=1e-12)


def test_the_benchmark_script_runs() -> None:
    out = subprocess.run([sys.executable, str(ROOT / "benches" / "python_bench.py"), "--small", "--repeats", "3"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    for part in ("1. one twist", "2. 10,000 twists", "3. 4 variants", "numpy V @ D.T / omnidrive", "loop / batch"):
        assert part in out.stdout, out.stdout
