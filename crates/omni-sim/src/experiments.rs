//! The paper's experiments, reproduced on the plant (used by the tests and by
//! `cargo run -p omni-sim --example experiments`, which writes docs/EXPERIMENTS.md's figures).

use nalgebra::SVector;
use omni_core::{Layout, Twist};

use crate::error::SimError;
use crate::model::build;
use crate::plant::{Input, Params, Plant, WheelFaults};
use crate::scenario::Scenario;

/// The default robot's plant parameters (symmetric, phi = 30 deg).
///
/// # Errors
///
/// The [`SimError`] of building the default scenario's model (none for the shipped
/// defaults).
pub fn default_params() -> Result<Params<4>, SimError> {
    build::<4>(&Scenario::default()).map(|m| m.plant)
}

/// Fig. 10: the robot drives forward with the pattern (1,-1,-1,1) from rest, each motor at
/// voltage `V0 + E`, the back-EMF `E` re-measured every `interval` s (`None`: never, the
/// plain constant-voltage start). Returns (time, motor speed rad/s) samples every ms.
///
/// # Errors
///
/// The [`SimError`] of building the default robot's model.
pub fn fig10(v0: f64, interval: Option<f64>, duration: f64) -> Result<Vec<(f64, f64)>, SimError> {
    let mut plant = Plant::new(default_params()?);
    let pattern = SVector::<f64, 4>::new(1.0, -1.0, -1.0, 1.0);
    let h = 5e-5;
    let ke = plant.params.drives[0].back_emf_constant;
    let g = plant.params.drives[0].gear_ratio;
    let mut emf = 0.0;
    let mut next = 0.0;
    let mut out = Vec::new();
    let steps = (duration / h).round() as usize;
    for k in 0..steps {
        let t = k as f64 * h;
        if let Some(dt) = interval
            && t + 1e-12 >= next
        {
            emf = ke * g * plant.wheel_speed[0];
            next += dt;
        }
        plant.step(&Input::Voltages(pattern * (v0 + emf)), &WheelFaults::default(), h);
        if k % 20 == 0 {
            out.push((t, g * plant.wheel_speed[0]));
        }
    }
    Ok(out)
}

/// Largest deviation of a speed curve from the straight line through its first and last
/// point, relative to its final value (0 for a straight line).
pub fn deviation_from_line(curve: &[(f64, f64)]) -> f64 {
    let (Some(&(t0, w0)), Some(&(t1, w1))) = (curve.first(), curve.last()) else { return f64::NAN };
    let slope = (w1 - w0) / (t1 - t0);
    curve.iter().map(|(t, w)| (w - (w0 + slope * (t - t0))).abs()).fold(0.0, f64::max) / w1.abs().max(1e-12)
}

/// Section 7, the critical torque: a robot with motor axes at `phi_deg` pushes with rim
/// forces `ratio * mu N` in the pattern (1,-1,-1,1) for 0.3 s from rest. Returns the largest
/// slip speed (m/s) of any wheel and the forward speed reached.
pub fn critical_torque(phi_deg: f64, ratio: f64) -> (f64, f64) {
    let mut s = Scenario::default();
    s.robot.layout = crate::scenario::LayoutSpec::Symmetric4 { phi_deg, radius: 0.08 };
    let Ok(model) = build::<4>(&s) else { return (f64::NAN, f64::NAN) };
    let mut plant = Plant::new(model.plant);
    let mu_n = s.floor.mu * s.robot.mass * omni_core::traction::GRAVITY / 4.0;
    let torque = SVector::<f64, 4>::new(1.0, -1.0, -1.0, 1.0) * (ratio * mu_n * s.robot.wheel_radius);
    let h = 2e-5;
    let mut max_slip: f64 = 0.0;
    for _ in 0..(0.3 / h) as usize {
        plant.step(&Input::Torques(torque), &WheelFaults::default(), h);
        max_slip = max_slip.max(plant.contacts.slip.amax());
    }
    (max_slip, plant.body_twist().vx)
}

/// Section 7's limit example, the top speed as the motor axes turn towards 90 degrees, driven
/// as Section 8 says to drive without slipping: the symmetric robot with motor axes at
/// `phi_deg` drives forward in the pattern (1,-1,-1,1) from rest, each motor at
/// `V = min(volts, step + E)` with `E` its back-EMF (re-measured every 1 ms) and `step` the
/// voltage step (Section 8's `V0`: [`no_slip_voltage`]; `volts` for a plain start at full
/// voltage), on an ideal supply (no battery
/// resistance) and a stiff friction law (`slip_speed` 0.1 mm/s), for `duration` s. Returns
/// the forward speed reached (m/s) and each wheel's rim speed (m/s).
///
/// The paper: a wheel rolls at `v cos(phi)` when the robot drives forward at `v`, so a motor
/// whose wheel can reach `v_max` drives the robot up to `v_max / cos(phi)`, "infinitely fast"
/// at 90 degrees, were it not for the rollers' bearing friction, which grows with their spin
/// `v sin(phi)` and which the wheels must overcome with `tan(phi)` times its force: near 90
/// degrees the grip runs out first, and the top speed falls again. (Started at full voltage
/// instead, a robot at 85 degrees slips its wheels for good: measured in the tests.)
///
/// # Errors
///
/// The [`SimError`] of building the robot (a `phi_deg` outside the layout's range).
pub fn top_speed(phi_deg: f64, volts: f64, step: f64, duration: f64) -> Result<(f64, SVector<f64, 4>), SimError> {
    let mut s = Scenario::default();
    s.robot.layout = crate::scenario::LayoutSpec::Symmetric4 { phi_deg, radius: 0.08 };
    // A stiff friction law (creep 0.1 mm/s at the limit), so that the rims roll at the
    // kinematic speed to within 0.2 mm/s.
    s.floor.slip_speed = 1e-4;
    let mut plant = ideal_supply_plant::<4>(&s)?;
    let pattern = SVector::<f64, 4>::new(1.0, -1.0, -1.0, 1.0);
    let h = 1e-3;
    for _ in 0..(duration / h).round() as usize {
        let v = step_plus_emf(&plant, &pattern, step, volts);
        plant.step(&Input::Voltages(v), &WheelFaults::default(), h);
    }
    Ok((plant.body_twist().vx, plant.rim_speeds()))
}

/// Section 8's "largest voltage the wheels do not slip at" (the paper finds it by holding the
/// robot and raising the voltage): the stall voltage whose motor force at the rim is `share`
/// of the static traction limit `mu m g / N`, `V0 = share mu N R r / (G k_t eta)` for the
/// scenario's motor (the wheels then grip with `1 - share` to spare).
///
/// # Errors
///
/// The [`SimError`] of building the scenario's model.
pub fn no_slip_voltage(s: &Scenario, share: f64) -> Result<f64, SimError> {
    let model = build::<4>(s)?;
    let d = &model.plant.drives[0];
    let traction = s.floor.mu * s.robot.mass * omni_core::traction::GRAVITY / 4.0;
    Ok(share * traction * d.resistance * d.wheel_radius / (d.gear_ratio * d.torque_constant * d.efficiency))
}

/// Odometry from logged wheel speeds by exact SE(2) integration of a twist estimator.
pub fn odometry<const N: usize>(
    dt: f64,
    speeds: &[SVector<f64, N>],
    estimator: impl Fn(&SVector<f64, N>) -> Twist<f64>,
) -> (f64, f64, f64) {
    let mut odo = omni_core::Odometry::at_origin(0.0);
    for m in speeds {
        if m.iter().all(|x| x.is_finite()) {
            odo.update(&estimator(m), dt, None);
        }
    }
    let p = odo.pose();
    (p.x, p.y, p.heading)
}

/// The twist from three wheels only, leaving out wheel `skip` (the square inverse a naive
/// firmware uses), which takes their slip at face value; the projection `D+ m` spreads it
/// instead. Uses the first three wheels other than `skip`; a zero twist when they cannot
/// produce every motion.
pub fn three_wheel_twist<const N: usize>(layout: &Layout<f64, N>, m: &SVector<f64, N>, skip: usize) -> Twist<f64> {
    let rows: Vec<usize> = (0..N).filter(|&k| k != skip).take(3).collect();
    let d = layout.velocity_coupling();
    let d3 = nalgebra::Matrix3::from_fn(|i, j| d[(rows[i], j)]);
    let m3 = nalgebra::Vector3::from_fn(|i, _| m[rows[i]]);
    d3.try_inverse().map_or(Twist::zero(), |inv| Twist::from_vector(&(inv * m3)))
}

/// Runs a scenario that must be valid (the experiments' own), turning errors into a message.
fn run_ok(s: &Scenario) -> Result<crate::RunResult, SimError> {
    crate::run(s, &mut |_| {})
}

/// Section 11: the forward acceleration (m/s^2, mean over the first 0.15 s of a step to
/// 3 m/s with generous controller limits) with all motors and with motor 0 (the paper's motor 1) failed from the
/// start, the traction limits binding. The paper: "only half as fast".
///
/// # Errors
///
/// The [`SimError`] of building or running the two scenarios.
pub fn failed_motor_acceleration() -> Result<(f64, f64), SimError> {
    let accel = |failed: bool| -> Result<f64, SimError> {
        let mut s = Scenario::default();
        s.controller.max_acceleration = 30.0;
        s.command.segments = vec![crate::scenario::SegmentSpec {
            duration: 0.3,
            vx: 3.0,
            vy: 0.0,
            omega: 0.0,
            frame: omni_core::Frame::Body,
        }];
        s.sim.duration = 0.3;
        if failed {
            s.faults.push(crate::scenario::FaultSpec {
                kind: crate::scenario::FaultKind::MotorFailure,
                wheel: 0,
                start: 0.0,
                end: None,
                ticks: 0,
                announce_after: Some(0.0),
            });
        }
        let r = run_ok(&s)?;
        let (t, vx) = (r.log.column("t").unwrap_or(&[]), r.log.column("vx").unwrap_or(&[]));
        let k = t.iter().position(|x| *x >= 0.15).ok_or_else(|| SimError::invalid("sim.duration", "short log"))?;
        Ok(vx[k] / t[k])
    };
    Ok((accel(false)?, accel(true)?))
}

/// Section 9: odometry from the logged (measured) wheel speeds of a run against the true
/// final pose: the error of each three-wheel subset (index `k`: wheel `k` left out) and the
/// error of the projection `D+ m` over all wheels. Errors are position distances, m.
///
/// # Errors
///
/// The [`SimError`] of running `s` ([`crate::run()`]), or [`SimError::Invalid`] when `s`
/// has no `N` wheels.
pub fn odometry_errors<const N: usize>(s: &Scenario) -> Result<([f64; N], f64), SimError> {
    let r = run_ok(s)?;
    let layout = crate::model::build_layout::<N>(&s.robot.layout)?;
    let dt = 1.0 / s.controller.rate_hz;
    let cols: Vec<&[f64]> = (0..N).map(|k| r.log.column(&format!("measured_{k}")).unwrap_or(&[])).collect();
    let speeds: Vec<SVector<f64, N>> = (0..r.log.len()).map(|i| SVector::from_fn(|k, _| cols[k][i])).collect();
    let last = |n: &str| r.log.column(n).and_then(|c| c.last().copied()).unwrap_or(f64::NAN);
    let truth = nalgebra::Vector2::new(last("x"), last("y"));
    let err = |(x, y, _): (f64, f64, f64)| (nalgebra::Vector2::new(x, y) - truth).norm();
    let subsets = core::array::from_fn(|skip| err(odometry(dt, &speeds, |m| three_wheel_twist(&layout, m, skip))));
    let projected = err(odometry(dt, &speeds, |m| layout.twist(m)));
    Ok((subsets, projected))
}

/// The largest `x` in `[lo, hi]` for which `ok(x)` holds, to within `tol`, by bisection
/// (`ok` must hold at `lo` and turn false once above the answer).
fn largest_where(ok: impl Fn(f64) -> bool, lo: f64, hi: f64, tol: f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if ok(mid) { lo = mid } else { hi = mid }
    }
    lo
}

/// The plant of scenario `s` on an ideal supply (no battery resistance), so that a voltage
/// step is the step the motors get.
fn ideal_supply_plant<const N: usize>(s: &Scenario) -> Result<Plant<N>, SimError> {
    let mut params = build::<N>(s)?.plant;
    params.battery.resistance = 0.0;
    Ok(Plant::new(params))
}

/// Section 8's drive: each motor in `pattern` at `V = min(cap, step + E)`, with `E` its
/// back-EMF at the wheel's speed now (towards the pattern's sense; none against it).
fn step_plus_emf(plant: &Plant<4>, pattern: &SVector<f64, 4>, step: f64, cap: f64) -> SVector<f64, 4> {
    SVector::from_fn(|k, _| {
        let d = &plant.params.drives[k];
        let emf = d.back_emf_constant * d.gear_ratio * plant.wheel_speed[k] * pattern[k];
        pattern[k] * cap.min(step + emf.max(0.0))
    })
}

/// Each wheel's share of a force on the body along `direction` (rad, body frame) without
/// torque: the velocity coupling's column of that direction, `D (cos, sin, 0)`, normalised
/// to a largest entry of 1 (for a symmetric layout the least-norm pattern, e.g.
/// `(1,-1,-1,1)` forward).
fn push_pattern<const N: usize>(layout: &Layout<f64, N>, direction: f64) -> SVector<f64, N> {
    let m = layout.wheel_speeds(&Twist::new(direction.cos(), direction.sin(), 0.0));
    m / m.amax()
}

/// Section 8's search for the largest voltage step at which the wheels do not slip, done
/// as the paper does it: the robot is held (its body kept at rest) and all motors get the
/// same step `V` in the forward pattern (1,-1,-1,1) for `duration` s; the wheels count as
/// slipping when a rim spins faster than `threshold` m/s at the end. Returns the largest
/// such step that does not slip, to 1 mV, on the scenario's floor and motors (ideal
/// supply). The held robot's loads stay `m g / N` and no back-EMF compensation is applied,
/// so a step above the grip spins the wheels up until the back-EMF brings the force back to
/// `mu N`.
///
/// # Errors
///
/// The [`SimError`] of building the scenario's four-wheel model.
pub fn no_slip_step_held(s: &Scenario, threshold: f64, duration: f64) -> Result<f64, SimError> {
    let plant = ideal_supply_plant::<4>(s)?;
    let pattern = push_pattern(&plant.params.layout, 0.0);
    let h = 1e-4;
    let spins = |volts: f64| {
        let mut p = plant.clone();
        let (position, heading) = (p.position, p.heading);
        for _ in 0..(duration / h).round() as usize {
            p.step(&Input::Voltages(pattern * volts), &WheelFaults::default(), h);
            p.velocity = nalgebra::Vector2::zeros();
            p.omega = 0.0;
            p.acceleration = omni_core::Acceleration::zero();
            p.position = position;
            p.heading = heading;
        }
        p.rim_speeds().amax() > threshold
    };
    Ok(largest_where(|v| !spins(v), 0.0, plant.params.battery.voltage, 1e-3))
}

/// Section 8's drive without slip, searched for while driving: the robot starts from rest
/// in the forward pattern, each motor at `V = step + E` with `E` its back-EMF re-measured
/// every plant step (0.1 ms: Fig. 10's limit of constant torque), for `duration` s; it
/// slips when any contact's slip speed exceeds `threshold` m/s. Returns the largest step
/// that does not slip, to 1 mV. Accelerating moves load from the front wheels to the rear
/// (the paper: "acceleration can lift the front or side wheels from the floor, or at least
/// diminish the pressure they exert"), so this step is smaller than the held robot's.
///
/// # Errors
///
/// The [`SimError`] of building the scenario's four-wheel model.
pub fn no_slip_step_driving(s: &Scenario, threshold: f64, duration: f64) -> Result<f64, SimError> {
    let plant = ideal_supply_plant::<4>(s)?;
    let pattern = push_pattern(&plant.params.layout, 0.0);
    let supply = plant.params.battery.voltage;
    let h = 1e-4;
    let slips = |step: f64| {
        let mut p = plant.clone();
        for _ in 0..(duration / h).round() as usize {
            let v = step_plus_emf(&p, &pattern, step, supply);
            p.step(&Input::Voltages(v), &WheelFaults::default(), h);
            if p.contacts.slip.amax() > threshold {
                return true;
            }
        }
        false
    };
    Ok(largest_where(|v| !slips(v), 0.0, supply, 1e-3))
}

/// Where acceleration lifts a wheel (Section 8: "acceleration can lift sometimes the front
/// or side wheels from the floor"): the robot of scenario `s` pushed from rest along
/// `direction` (rad, body frame) by wheel torques in the pattern `D (cos, sin, 0)` (largest
/// entry 1) that grow at `ramp` N m/s, for at most `duration` s. Returns the body's acceleration along
/// `direction` when a wheel's load first reached zero and that wheel, or `None` and the
/// largest acceleration reached when no wheel lifted (the grip ran out first).
///
/// # Errors
///
/// The [`SimError`] of building the scenario's four-wheel model.
pub fn wheel_lift(s: &Scenario, direction: f64, ramp: f64, duration: f64) -> Result<(f64, Option<usize>), SimError> {
    let mut plant = ideal_supply_plant::<4>(s)?;
    let pattern = push_pattern(&plant.params.layout, direction);
    let along = |a: &omni_core::Acceleration<f64>| a.ax * direction.cos() + a.ay * direction.sin();
    let h = 1e-4;
    let mut largest: f64 = 0.0;
    for k in 0..(duration / h).round() as usize {
        // The loads of this step come from the acceleration of the last one.
        let a = along(&plant.acceleration);
        plant.step(&Input::Torques(pattern * (ramp * k as f64 * h)), &WheelFaults::default(), h);
        if let Some(lift) = plant.first_lift {
            return Ok((a, Some(lift.wheel)));
        }
        largest = largest.max(a);
    }
    Ok((largest, None))
}

/// The loop of [`split_friction_start`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitLoop {
    /// Four per-wheel speed PIs, each on its own wheel's measured speed (a naive per-wheel
    /// firmware).
    Raw,
    /// The same PIs with Section 10's correction on top: each sees the consistent part of
    /// the measured speeds, `m' = D D+ m` (the slip that no rigid motion explains removed).
    Corrected,
    /// omni-core's controller in this mode, as the scenarios configure it.
    Firmware(omni_core::ControlMode),
}

/// What a split-friction start did after 1 s (the robot starts at the origin, heading 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitStart {
    /// Distance travelled along the commanded direction, m.
    pub forward: f64,
    /// Distance off the commanded line, m.
    pub lateral: f64,
    /// Heading error, degrees.
    pub heading_deg: f64,
    /// Energy the contacts dissipated (slip), J.
    pub slip_energy: f64,
    /// Largest slip speed of any wheel, m/s.
    pub peak_slip: f64,
}

/// A split-friction floor: `mu` for `y < 0` (under the default robot's wheels 0 and 3 at
/// the start), the scenario's own `mu` elsewhere.
pub fn split_floor(s: &mut Scenario, mu: f64) {
    s.floor.patches = vec![crate::scenario::PatchSpec { x_min: -10.0, x_max: 10.0, y_min: -10.0, y_max: 0.0, mu }];
}

/// Section 10 in the loop: the default robot starts from rest on a split-friction floor
/// ([`split_floor`]: its right wheels on `mu`, its left wheels on the carpet's 0.8) and
/// drives forward, the reference ramping at `acceleration` m/s^2 to 1 m/s, for 1 s at 1 kHz, under
/// `control`. The per-wheel PIs have the firmware's gains, and their forces become voltages
/// through the firmware's motor model with the back-EMF of the measured speed. Wheel speeds
/// are the plant's rims (no encoder quantisation); the firmware's controller gets the same
/// command (1 m/s, its acceleration limit set to `acceleration`).
///
/// # Errors
///
/// The [`SimError`] of building the default robot's model or its controller.
pub fn split_friction_start(control: SplitLoop, mu: f64, acceleration: f64) -> Result<SplitStart, SimError> {
    let mut s = Scenario::default();
    split_floor(&mut s, mu);
    let mut model = build::<4>(&s)?;
    model.config.limits.max_acceleration = acceleration;
    let layout = model.plant.layout.clone();
    let config = model.config;
    let mut firmware = match control {
        SplitLoop::Firmware(mode) => Some(
            omni_core::Controller::new(model.robot.clone(), omni_core::ControllerConfig { mode, ..config })
                .map_err(SimError::core("controller"))?,
        ),
        SplitLoop::Raw | SplitLoop::Corrected => None,
    };
    let mut plant = Plant::new(model.plant);
    let mut pids: [omni_core::Pid<f64, 1>; 4] = core::array::from_fn(|_| omni_core::Pid::new(config.wheel));
    let dt = 1e-3;
    let command = omni_core::Command::body(Twist::new(1.0, 0.0, 0.0));
    let mut peak_slip: f64 = 0.0;
    let mut volts = SVector::<f64, 4>::zeros();
    for k in 0..1000 {
        let measured = plant.rim_speeds();
        if let Some(c) = firmware.as_mut() {
            let m = omni_core::Measurements { wheel_speeds: measured, gyro_rate: None };
            volts = c.step(Some(command), &m, dt).voltages;
        } else {
            let reference = Twist::new((acceleration * k as f64 * dt).min(1.0), 0.0, 0.0);
            let setpoints = layout.wheel_speeds(&reference);
            let seen = if control == SplitLoop::Corrected { layout.make_consistent(&measured) } else { measured };
            for (i, pid) in pids.iter_mut().enumerate() {
                let force = pid.update(&nalgebra::Vector1::new(setpoints[i]), &nalgebra::Vector1::new(seen[i]), dt).x;
                volts[i] = config.motors[i].voltage_for(force, measured[i]).0;
            }
        }
        plant.step(&Input::Voltages(volts), &WheelFaults::default(), dt);
        peak_slip = peak_slip.max(plant.contacts.slip.amax());
    }
    Ok(SplitStart {
        forward: plant.position.x,
        lateral: plant.position.y,
        heading_deg: plant.heading.to_degrees(),
        slip_energy: plant.energy.contact,
        peak_slip,
    })
}
