"""Pose estimation measured in omni-sim against the peers (docs/ESTIMATION.md).

Every estimator gets the same data of one simulated run: the firmware's encoder samples
(1 kHz), the gyro's readings (bias 0.2 deg/s, drifting) and the pose sensor's frames
(SSL-Vision: 60 Hz, 2 mm and 0.5 deg of noise, 30 ms late, 2 % lost), each stamped with
its capture time. The estimators:

- ``omni-core``: omni-core's ``PoseEstimator`` as the simulated firmware runs it (the log's
  ``est_*`` columns): wheels weighted by the slip each explains, gyro with its bias, late
  pose fixes replayed;
- ``no slip weighting``: the same filter in a second run of the same scenario with
  ``sensors.estimator.slip_weighting = false`` (the filter then sees no slip residual; its
  slide derate stays on). Where the commands are field-frame or waypoints the estimate feeds
  the control, so that run's true path differs a little (up to 29 mm on mecanum_patch);
  its errors are taken against its own truth;
- ``wheel odometry``: omni-core's ``Odometry`` on the wheels alone (``odo_*``);
- ``WPILib``: robotpy-wpimath's ``MecanumDrivePoseEstimator`` (2026.2.2) updated every tick
  with the wheel distances (integrated encoder samples) and the integrated gyro, and given
  every pose frame with its capture time and the sensor's own standard deviations. Its state
  standard deviations are WPILib's defaults (0.1 m, 0.1 m, 0.1 rad) for ``WPILib``, the
  single value of a sweep that is best over all scenarios for ``WPILib tuned`` (what a user
  tuning on these runs would pick), and the best per scenario, chosen in hindsight (which no
  real user can do). The sweep reaches far enough that its optimum lies inside it. Omni layouts have no WPILib kinematics: the
  same estimator is fed a virtual mecanum drive whose wheel distances reproduce our wheel
  odometry exactly (WPILib's forward kinematics inverts its inverse kinematics), so it is
  wheel odometry plus WPILib's own vision fusion and gyro handling.

Errors are against the truth at the time each estimate refers to (the start of its tick),
over the whole run: RMS and final position error (m) and heading error (rad).

Run ``python benches/estimation_compare.py`` to print the tables of docs/ESTIMATION.md and
draw ``docs/figures/estimation.png``; ``crates/omni-py/tests/test_estimation.py`` asserts
the targets from the same functions.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import omnidrive as od

ROOT = Path(__file__).resolve().parents[1]

#: Scenarios of the comparison: (file stem, what it tests, whether its wheels slip).
SCENARIOS: list[tuple[str, str, bool]] = [
    ("demo", "omni, square with a patch and a failed motor", True),
    ("slip_patch", "omni, low-friction patch", True),
    ("hard_start", "omni, hard accelerations that slip", True),
    ("six_wheels", "six omni wheels, one slipping", True),
    ("radius_mismatch", "omni, wheel radius and angle mismatch", False),
    ("mecanum", "mecanum, strafe and turn", False),
    ("mecanum_patch", "mecanum, low-friction patch", True),
    ("mecanum_hard_start", "mecanum, hard accelerations that slip", True),
    ("mecanum_mismatch", "mecanum, wheel radius and angle mismatch", False),
]

#: WPILib's state standard deviations tried for "WPILib tuned" (the same for x, y, heading).
STATE_STD_SWEEP = (0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)
WPILIB_DEFAULT_STATE_STD = 0.1


@dataclass(frozen=True)
class Errors:
    """Pose errors of one estimator over one run."""

    rms_position: float
    final_position: float
    max_position: float
    rms_heading: float
    final_heading: float

    def row(self) -> str:
        return (
            f"{1000 * self.rms_position:.1f} | {1000 * self.max_position:.1f} | {1000 * self.final_position:.1f} | "
            f"{math.degrees(self.rms_heading):.2f} | {math.degrees(self.final_heading):.2f}"
        )


def run(stem: str, slip_weighting: bool = True, seed: int | None = None) -> od.SimResult:
    """One run of a shipped scenario (with its own noise seed unless ``seed`` is given)."""
    scenario = od.load_scenario(ROOT / "scenarios" / f"{stem}.toml")
    scenario["sensors"]["estimator"]["slip_weighting"] = slip_weighting
    if seed is not None:
        scenario["sim"]["seed"] = seed
    return od.simulate(scenario)


def _truth(result: od.SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The truth at the start of each row's tick (the time its estimate refers to)."""
    log = result.log
    out = []
    for name in ("x", "y", "heading"):
        v = np.asarray(log[name], dtype=float)
        out.append(np.concatenate([[0.0], v[:-1]]))
    return out[0], out[1], out[2]


def errors(result: od.SimResult, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> Errors:
    tx, ty, th = _truth(result)
    position = np.hypot(x - tx, y - ty)
    dh = np.abs(np.angle(np.exp(1j * (heading - th))))
    return Errors(
        rms_position=float(np.sqrt(np.mean(position**2))),
        final_position=float(position[-1]),
        max_position=float(position.max()),
        rms_heading=float(np.sqrt(np.mean(dh**2))),
        final_heading=float(dh[-1]),
    )


def _columns(result: od.SimResult, prefix: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    log = result.log
    return (np.asarray(log[f"{prefix}x"]), np.asarray(log[f"{prefix}y"]), np.asarray(log[f"{prefix}heading"]))


def _mecanum_geometry(scenario: dict[str, Any]) -> tuple[float, float] | None:
    layout = scenario["robot"]["layout"]
    if layout.get("kind") != "mecanum":
        return None
    return float(layout["half_length"]), float(layout["half_width"])


def wpilib(
    result: od.SimResult, state_std: float, vision_std_scale: float = 1.0, heading: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """WPILib's MecanumDrivePoseEstimator over the run (see the module's doc), with the pose
    sensor's standard deviations times ``vision_std_scale``; ``heading`` replaces the
    integrated gyro as its gyro angle (one per log row, after the row's tick)."""
    from wpimath.estimator import MecanumDrivePoseEstimator
    from wpimath.geometry import Pose2d, Rotation2d, Translation2d
    from wpimath.kinematics import ChassisSpeeds, MecanumDriveKinematics, MecanumDriveWheelPositions

    log = result.log
    t = np.asarray(log["t"])
    dt = float(t[1] - t[0])
    geometry = _mecanum_geometry(result.scenario)
    l, w = geometry if geometry is not None else (0.1, 0.1)
    kinematics = MecanumDriveKinematics(Translation2d(l, w), Translation2d(l, -w), Translation2d(-l, w), Translation2d(-l, -w))
    if geometry is not None:
        # Our wheel order is WPILib's (FL, FR, RL, RR), rim speeds in m/s.
        rim = np.stack([np.asarray(log[f"measured_{k}"]) for k in range(4)], axis=1)
        increments = np.where(np.isfinite(rim), rim, 0.0) * dt
    else:
        # A virtual mecanum drive reproducing our wheel odometry's body displacement.
        ox, oy, oh = _columns(result, "odo_")
        px, py, ph = np.concatenate([[0.0], ox[:-1]]), np.concatenate([[0.0], oy[:-1]]), np.concatenate([[0.0], oh[:-1]])
        c, s = np.cos(ph), np.sin(ph)
        dx, dy = ox - px, oy - py
        bx, by = c * dx + s * dy, -s * dx + c * dy
        dth = np.angle(np.exp(1j * (oh - ph)))
        increments = np.zeros((len(t), 4))
        for k in range(len(t)):
            s_ = kinematics.toWheelSpeeds(ChassisSpeeds(bx[k], by[k], dth[k]))
            increments[k] = (s_.frontLeft, s_.frontRight, s_.rearLeft, s_.rearRight)
    distance = np.cumsum(increments, axis=0)
    gyro = np.asarray(log["gyro"])
    gyro_angle = np.cumsum(np.where(np.isfinite(gyro), gyro, 0.0) * dt) - np.where(np.isfinite(gyro), gyro, 0.0) * dt
    if heading is not None:
        gyro_angle = np.asarray(heading)
    sensors = result.scenario["sensors"]["pose"]
    vision_std = tuple(
        vision_std_scale * v for v in (float(sensors["noise_m"]), float(sensors["noise_m"]), math.radians(float(sensors["noise_deg"])))
    )
    estimator = MecanumDrivePoseEstimator(
        kinematics,
        Rotation2d(0.0),
        MecanumDriveWheelPositions(),
        Pose2d(),
        (state_std, state_std, state_std),
        vision_std,
    )
    mx, my, mh, age = (np.asarray(log[n]) for n in ("pose_meas_x", "pose_meas_y", "pose_meas_heading", "pose_meas_age"))
    out = np.zeros((len(t), 3))
    for k in range(len(t)):
        start = t[k] - dt
        positions = MecanumDriveWheelPositions()
        positions.frontLeft, positions.frontRight, positions.rearLeft, positions.rearRight = distance[k]
        estimator.updateWithTime(start, Rotation2d(gyro_angle[k]), positions)
        if np.isfinite(mx[k]):
            estimator.addVisionMeasurement(Pose2d(mx[k], my[k], Rotation2d(mh[k])), start - age[k])
        p = estimator.getEstimatedPosition()
        out[k] = (p.X(), p.Y(), p.rotation().radians())
    return out[:, 0], out[:, 1], out[:, 2]


def compare(stem: str, seed: int | None = None) -> tuple[dict[str, Errors], dict[str, Any]]:
    """Every estimator's errors on one scenario, and the paths for the figure."""
    result = run(stem, seed=seed)
    unweighted = run(stem, slip_weighting=False, seed=seed)
    out = {
        "omni-core": errors(result, *_columns(result, "est_")),
        "no slip weighting": errors(unweighted, *_columns(unweighted, "est_")),
        "wheel odometry": errors(result, *_columns(result, "odo_")),
    }
    paths: dict[str, Any] = {"truth": _truth(result), "omni-core": _columns(result, "est_"), "wheel odometry": _columns(result, "odo_")}
    sweep = {}
    for std in STATE_STD_SWEEP:
        path = wpilib(result, std)
        sweep[std] = (errors(result, *path), path)
    out["WPILib"] = sweep[WPILIB_DEFAULT_STATE_STD][0]
    paths["WPILib"] = sweep[WPILIB_DEFAULT_STATE_STD][1]
    best = min(sweep, key=lambda s: sweep[s][0].rms_position)
    out["WPILib, best per scenario"] = sweep[best][0]
    paths["best per scenario"] = best
    paths["sweep"] = {std: e for std, (e, _) in sweep.items()}
    paths["std"] = (np.asarray(result.log["est_std_x"]), np.asarray(result.log["est_std_y"]))
    return out, paths


def best_single_state_std(sweeps: dict[str, dict[float, Errors]]) -> float:
    """The one WPILib state standard deviation a user would pick knowing every scenario:
    the least geometric mean of the RMS position errors over them."""
    return min(STATE_STD_SWEEP, key=lambda std: sum(math.log(sw[std].rms_position) for sw in sweeps.values()))


def table(results: dict[str, tuple[dict[str, Errors], dict[str, Any]]]) -> str:
    single = best_single_state_std({stem: r[1]["sweep"] for stem, r in results.items()})
    lines = [
        f"WPILib: state std {WPILIB_DEFAULT_STATE_STD:g} (its default); WPILib tuned: {single:g} (the best single value "
        f"over all scenarios, of {', '.join(f'{s:g}' for s in STATE_STD_SWEEP)}); best per scenario: chosen in hindsight."
    ]
    for stem, what, _ in SCENARIOS:
        if stem not in results:
            continue
        errs, paths = results[stem]
        rows = dict(errs)
        rows["WPILib tuned"] = paths["sweep"][single]
        lines.append(f"\n**{stem}** ({what}; best per scenario: state std {paths['best per scenario']:g})\n")
        lines.append("| estimator | position RMS (mm) | max (mm) | final (mm) | heading RMS (deg) | final (deg) |")
        lines.append("|---|---:|---:|---:|---:|---:|")
        for name in ("omni-core", "no slip weighting", "wheel odometry", "WPILib", "WPILib tuned", "WPILib, best per scenario"):
            lines.append(f"| {name} | {rows[name].row()} |")
    return "\n".join(lines)


def figure(paths: dict[str, dict[str, Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    stems = [s for s in ("demo", "hard_start", "mecanum_patch", "mecanum_hard_start") if s in paths]
    fig, axes = plt.subplots(1, len(stems), figsize=(4.2 * len(stems), 4.2))
    for ax, stem in zip(np.atleast_1d(axes), stems):
        p = paths[stem]
        ax.plot(*p["truth"][:2], color="black", lw=2.5, label="truth")
        ax.plot(*p["wheel odometry"][:2], color="tab:gray", lw=1, label="wheel odometry")
        ax.plot(*p["WPILib"][:2], color="tab:orange", lw=1, label="WPILib (default std)")
        ax.plot(*p["omni-core"][:2], color="tab:blue", lw=1, label="omni-core PoseEstimator")
        ex, ey, _ = p["omni-core"]
        sx, sy = p["std"]
        for k in range(0, len(ex), max(1, len(ex) // 12)):
            # Three standard deviations (x and y; the filter's covariance is nearly round).
            ax.add_patch(Ellipse((ex[k], ey[k]), 6 * sx[k], 6 * sy[k], fill=False, color="tab:blue", lw=0.6))
        ax.set_title(stem)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="best")
    fig.suptitle("Estimated against true path (ellipses: 3 standard deviations of omni-core's estimate)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> int:
    results = {stem: compare(stem) for stem, _, _ in SCENARIOS}
    print(table(results))
    figure({stem: r[1] for stem, r in results.items()}, ROOT / "docs" / "figures" / "estimation.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
