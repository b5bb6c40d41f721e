//! A scenario run: the plant, omni-core's controller (the firmware code itself) at its own
//! rate behind a zero-order hold, encoders with optional delay, faults, the command source,
//! and a log of every signal.

use std::collections::VecDeque;

use nalgebra::{SVector, Vector2};
use omni_core::odometry::{se2_displacement, wrap_angle};
use omni_core::traction::traction_limits;
use omni_core::{
    Acceleration, Command, Controller, ControllerConfig, DcMotor, Layout, Measurements, MotionLimits, PidConfig,
    Priority, Robot, SlipConfig, Twist, Wheel,
};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::log::Log;
use crate::plant::{Drive, Params, Plant, WheelFaults};
use crate::scenario::{FaultKind, LayoutSpec, Scenario};
use crate::summary::{Summary, summarize};

/// A wheel counts as truly slipping above this slip speed, m/s (ground truth for the
/// detection statistics).
pub const SLIP_TRUTH: f64 = 0.05;

/// The outcome of a run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Every logged signal, one row per logged controller tick.
    pub log: Log,
    /// The numbers of the summary table.
    pub summary: Summary,
}

/// Errors of building or running a scenario.
pub type SimError = String;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Number of wheels of a layout spec.
pub fn wheel_count(spec: &LayoutSpec) -> usize {
    match spec {
        LayoutSpec::Symmetric4 { .. } | LayoutSpec::Asymmetric4 { .. } | LayoutSpec::Mecanum { .. } => 4,
        LayoutSpec::Regular { wheels, .. } => *wheels,
        LayoutSpec::Wheels { wheel } => wheel.len(),
    }
}

/// Builds the layout with `N` wheels.
pub fn build_layout<const N: usize>(spec: &LayoutSpec) -> Result<Layout<f64, N>, SimError> {
    let err = |e: omni_core::Error| e.to_string();
    // The four-wheel presets become generic wheels (same D; D+ by the general path, which
    // the property tests prove equal to the closed forms).
    let four = |l: Layout<f64, 4>| -> Result<Layout<f64, N>, SimError> {
        let wheels: [Wheel<f64>; N] =
            l.wheels().to_vec().try_into().map_err(|_| format!("this layout has 4 wheels, not {N}"))?;
        Layout::from_wheels(wheels).map_err(err)
    };
    match spec {
        LayoutSpec::Symmetric4 { phi_deg, radius } => four(Layout::symmetric4(deg(*phi_deg), *radius).map_err(err)?),
        LayoutSpec::Asymmetric4 { phi_deg, theta_deg, radius } => {
            four(Layout::asymmetric4(deg(*phi_deg), deg(*theta_deg), *radius).map_err(err)?)
        }
        LayoutSpec::Mecanum { half_length, half_width } => {
            four(Layout::mecanum(*half_length, *half_width).map_err(err)?)
        }
        LayoutSpec::Regular { radius, offset_deg, .. } => Layout::regular(*radius, deg(*offset_deg)).map_err(err),
        LayoutSpec::Wheels { wheel } => {
            let wheels: Vec<Wheel<f64>> =
                wheel.iter().map(|w| Wheel::new(w.x, w.y, deg(w.drive_deg), deg(w.roller_deg))).collect();
            Layout::from_wheels(wheels.try_into().map_err(|_| "wheel count".to_string())?).map_err(err)
        }
    }
}

/// The firmware's motor description from the scenario's motor.
fn dc_motor(s: &Scenario) -> DcMotor<f64> {
    let m = &s.motor;
    DcMotor {
        resistance: m.resistance,
        torque_constant: m.torque_constant,
        back_emf_constant: 60.0 / (m.speed_constant_rpm_per_v * std::f64::consts::TAU),
        gear_ratio: m.gear_ratio,
        efficiency: m.efficiency,
        supply_voltage: m.supply_voltage,
        current_limit: m.current_limit,
        wheel_radius: s.robot.wheel_radius,
        ticks_per_wheel_revolution: m.encoder_ticks_per_motor_rev * m.gear_ratio,
        inverted: false,
    }
}

/// The plant parameters and the firmware's robot model and controller configuration.
pub fn build<const N: usize>(s: &Scenario) -> Result<(Params<N>, Robot<f64, N>, ControllerConfig<f64, N>), SimError> {
    let err = |e: omni_core::Error| e.to_string();
    let layout = build_layout::<N>(&s.robot.layout)?;
    let robot = match s.robot.inertia {
        Some(i) => Robot::with_inertia(layout.clone(), s.robot.mass, i),
        None => Robot::with_alpha(layout.clone(), s.robot.mass, s.robot.alpha),
    }
    .map_err(err)?;
    let m = &s.motor;
    // The firmware knows its wheels' inertia (from the datasheet), seen at the rim.
    let rim_mass = (s.robot.wheel_inertia + m.gear_ratio * m.gear_ratio * m.rotor_inertia)
        / (s.robot.wheel_radius * s.robot.wheel_radius);
    let robot = robot.with_wheel_mass(rim_mass).map_err(err)?;
    for (x, what) in [
        (m.inductance, "motor.inductance"),
        (s.robot.wheel_radius, "robot.wheel_radius"),
        (s.robot.wheel_inertia + m.rotor_inertia, "robot.wheel_inertia"),
        (s.sim.step, "sim.step"),
        (s.sim.duration, "sim.duration"),
        (s.controller.rate_hz, "controller.rate_hz"),
        (s.controller.command_rate_hz, "controller.command_rate_hz"),
        (s.floor.slip_speed, "floor.slip_speed"),
    ] {
        if !(x.is_finite() && x > 0.0) {
            return Err(format!("{what} must be a finite positive number"));
        }
    }
    let params = Params {
        layout: layout.clone(),
        mass: s.robot.mass,
        inertia: robot.inertia(),
        com_height: s.robot.com_height,
        wheel_radius: s.robot.wheel_radius,
        wheel_inertia: s.robot.wheel_inertia + m.gear_ratio * m.gear_ratio * m.rotor_inertia,
        motor: s.motor.clone(),
        floor: s.floor.clone(),
    };
    let c = &s.controller;
    let limits = MotionLimits::new(
        c.max_acceleration,
        c.max_angular_acceleration,
        c.max_jerk,
        c.max_wheel_speed,
        Priority::Uniform,
    )
    .map_err(err)?;
    let config = ControllerConfig {
        mode: c.mode,
        translation: PidConfig::pi_with_time_constant(c.translation_tau, 2.0 * c.max_acceleration).map_err(err)?,
        rotation: PidConfig::pi_with_time_constant(c.rotation_tau, 2.0 * c.max_angular_acceleration).map_err(err)?,
        wheel: PidConfig::new(30.0, 300.0, 0.0, 0.0, 20.0).map_err(err)?,
        translation_every: 1,
        rotation_every: 1,
        limits,
        traction_limits: traction_limits(&layout, s.robot.mass, s.robot.com_height, c.mu, &Acceleration::zero())
            .map_err(err)?,
        load_transfer: c
            .load_transfer
            .then_some(omni_core::controller::LoadTransfer { mu: c.mu, com_height: s.robot.com_height }),
        allocation: c.allocation,
        motors: [dc_motor(s); N],
        slip: SlipConfig { threshold: c.slip_threshold, ..SlipConfig::default() },
        command_timeout: c.command_timeout,
        gyro_weight: 0.0,
        plausibility: omni_core::controller::Plausibility::for_limits(&limits),
    };
    Ok((params, robot, config))
}

/// The command source: twist segments, or a waypoint follower on the true pose.
struct CommandSource<'a> {
    s: &'a Scenario,
    waypoint: usize,
}

impl CommandSource<'_> {
    /// The command at time `t` for a robot at `pos`, `heading`.
    fn at(&mut self, t: f64, pos: Vector2<f64>, heading: f64) -> Command<f64> {
        let c = &self.s.command;
        if !c.segments.is_empty() {
            let mut start = 0.0;
            for seg in &c.segments {
                if t < start + seg.duration {
                    let tw = Twist::new(seg.vx, seg.vy, seg.omega);
                    return Command { twist: tw, frame: seg.frame, center_of_rotation: Vector2::zeros() };
                }
                start += seg.duration;
            }
            return Command::body(Twist::zero());
        }
        let Some(wp) = c.waypoints.get(self.waypoint) else { return Command::field(Twist::zero()) };
        let target = Vector2::new(wp.x, wp.y);
        let to_go = target - pos;
        if to_go.norm() < c.tolerance && self.waypoint + 1 < c.waypoints.len() {
            self.waypoint += 1;
            return self.at(t, pos, heading);
        }
        // Proportional approach at the cruise speed, slowing within 0.25 m of the target.
        let speed = (to_go.norm() / 0.25).min(1.0) * c.speed;
        let v = if to_go.norm() > 1e-9 { to_go.normalize() * speed } else { Vector2::zeros() };
        let turn = (wrap_angle(deg(wp.heading_deg) - heading) * 4.0).clamp(-c.turn_rate, c.turn_rate);
        Command::field(Twist::new(v.x, v.y, turn))
    }

    /// The path segment being followed (previous waypoint or start, current waypoint).
    fn leg(&self) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let w = &self.s.command.waypoints;
        let end = w.get(self.waypoint)?;
        let start = if self.waypoint == 0 {
            Vector2::zeros()
        } else {
            w.get(self.waypoint - 1).map(|p| Vector2::new(p.x, p.y))?
        };
        Some((start, Vector2::new(end.x, end.y)))
    }
}

/// Runs a scenario; `progress` is called with the fraction done now and then.
pub fn run(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<RunResult, SimError> {
    match wheel_count(&s.robot.layout) {
        3 => run_n::<3>(s, progress),
        4 => run_n::<4>(s, progress),
        5 => run_n::<5>(s, progress),
        6 => run_n::<6>(s, progress),
        7 => run_n::<7>(s, progress),
        8 => run_n::<8>(s, progress),
        n => Err(format!("robot.layout: {n} wheels; omni-sim supports 3 to 8")),
    }
}

fn run_n<const N: usize>(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<RunResult, SimError> {
    let (params, robot, config) = build::<N>(s)?;
    let motor = config.motors[0];
    let mut controller = Controller::new(robot.clone(), config).map_err(|e| e.to_string())?;
    let mut plant = Plant::new(params);
    let h = s.sim.step;
    let period = 1.0 / s.controller.rate_hz;
    let substeps = ((period / h).round() as usize).max(1);
    let dt = substeps as f64 * h;
    let ticks_total = (s.sim.duration / dt).round() as usize;
    let command_every = ((s.controller.rate_hz / s.controller.command_rate_hz).round() as usize).max(1);
    let delay = (s.controller.sensor_delay / h).round() as usize;
    for f in &s.faults {
        if f.wheel >= N {
            return Err(format!("fault {:?}: wheel {} does not exist (0..{})", f.kind, f.wheel, N - 1));
        }
    }
    let mut rng = Pcg64::seed_from_u64(s.sim.seed);
    let mut source = CommandSource { s, waypoint: 0 };
    let mut log = Log::with_capacity::<N>(ticks_total / s.sim.log_every.max(1) as usize + 1);
    let mut readings: VecDeque<[i64; N]> = VecDeque::with_capacity(delay + 2);
    let mut last_ticks = plant.encoder_ticks();
    let mut voltages = SVector::<f64, N>::zeros();
    let mut healthy_known = [true; N];
    let mut ideal = (Vector2::<f64>::zeros(), 0.0f64);
    let mut cmd = Command::body(Twist::zero());
    let mut max_slip = SVector::<f64, N>::zeros();
    for tick in 0..ticks_total {
        let t = plant.time;
        // Faults active now.
        let active = |kind: FaultKind| {
            s.faults.iter().filter(move |f| f.kind == kind && t >= f.start && f.end.is_none_or(|e| t < e))
        };
        let mut wf = WheelFaults::<N> { motor_failed: [false; N], lifted: [false; N] };
        for f in active(FaultKind::MotorFailure) {
            wf.motor_failed[f.wheel] = true;
            if s.controller.detect_motor_failure && t >= f.start + f.detect_after {
                healthy_known[f.wheel] = false;
            }
        }
        for f in active(FaultKind::LiftedWheel) {
            wf.lifted[f.wheel] = true;
        }
        let mut healthy = [true; N];
        healthy.iter_mut().zip(healthy_known).for_each(|(h, k)| *h = k);
        if controller.healthy() != &healthy {
            // Whether it is still omnidirectional is logged from every step's status.
            let _omnidirectional = controller.set_healthy(healthy);
        }

        // The sample: encoder counts (optionally delayed) differenced over the period.
        // The oldest reading kept is `delay` integration steps old.
        let now = readings.front().copied().unwrap_or_else(|| plant.encoder_ticks());
        let mut sample = SVector::<f64, N>::zeros();
        for k in 0..N {
            let delta = (now[k] - last_ticks[k]).clamp(i32::MIN as i64, i32::MAX as i64) as i32;
            sample[k] = motor.wheel_speed_from_ticks(delta, dt);
        }
        last_ticks = now;
        for f in active(FaultKind::EncoderNoise) {
            let n = f.ticks as i32;
            let jitter = rng.random_range(-n..=n);
            sample[f.wheel] += motor.wheel_speed_from_ticks(jitter, dt);
        }
        for f in active(FaultKind::NanSample) {
            sample[f.wheel] = f64::NAN;
        }
        if active(FaultKind::DroppedSample).next().is_some() {
            sample = SVector::repeat(f64::NAN);
        }

        // Command (at the radio rate) and the control step.
        let fresh = tick % command_every == 0;
        if fresh {
            cmd = source.at(t, plant.position, plant.heading);
        }
        let out = controller.step(fresh.then_some(cmd), &Measurements { wheel_speeds: sample, gyro_rate: None }, dt);
        voltages.copy_from(&out.voltages);

        // The plant between two ticks, the controller's voltages held.
        let truth_before = plant.body_twist();
        max_slip.fill(0.0);
        for _ in 0..substeps {
            plant.step(&Drive::Voltages(voltages), &wf, h);
            for (m, sl) in max_slip.iter_mut().zip(plant.contacts.slip.iter()) {
                *m = m.max(sl.abs());
            }
            readings.push_back(plant.encoder_ticks());
            while readings.len() > delay + 1 {
                readings.pop_front();
            }
        }
        // The pose that following the commanded twist exactly would give.
        let body_cmd = match cmd.frame {
            omni_core::Frame::Body => cmd.twist,
            omni_core::Frame::Field => {
                omni_core::odometry::field_to_body(&cmd.twist, &omni_core::odometry::Heading::from_angle(ideal.1))
            }
        };
        let (dx, dy, dth) = se2_displacement(&body_cmd, dt);
        let (sn, cs) = ideal.1.sin_cos();
        ideal.0 += Vector2::new(cs * dx - sn * dy, sn * dx + cs * dy);
        ideal.1 += dth;

        if tick % s.sim.log_every.max(1) as usize == 0 {
            let cmd_body = match cmd.frame {
                omni_core::Frame::Body => cmd.twist,
                omni_core::Frame::Field => omni_core::odometry::field_to_body(
                    &cmd.twist,
                    &omni_core::odometry::Heading::from_angle(plant.heading),
                ),
            };
            let cross_track = source.leg().map_or(f64::NAN, |(a, b)| {
                let ab = b - a;
                let ap = plant.position - a;
                if ab.norm() > 1e-9 { (ab.x * ap.y - ab.y * ap.x).abs() / ab.norm() } else { ap.norm() }
            });
            log.push(crate::log::Row {
                t: plant.time,
                position: plant.position,
                heading: plant.heading,
                truth: plant.body_twist(),
                truth_before,
                estimate: out.status.estimate,
                reference: out.status.reference,
                command: cmd_body,
                ideal_position: ideal.0,
                ideal_heading: ideal.1,
                cross_track,
                rim: plant.rim_speeds().as_slice(),
                measured: sample.as_slice(),
                slip: max_slip.as_slice(),
                force_cmd: out.forces.as_slice(),
                force_contact: plant.contacts.forces.as_slice(),
                traction_limit: plant.contacts.limits.as_slice(),
                firmware_limit: controller.config().traction_limits.as_slice(),
                load: plant.contacts.loads.as_slice(),
                voltage: out.voltages.as_slice(),
                current: plant.current.as_slice(),
                slip_level: out.status.slip.level,
                slip_flag: out.status.slip.slipping,
                slip_wheel: out.status.slip.wheel.map_or(-1.0, |w| w as f64),
                slip_truth: max_slip.amax() > SLIP_TRUTH,
                acceleration_scale: out.status.acceleration_scale,
                faults: out.status.faults.bits(),
                omnidirectional: out.status.omnidirectional,
                energy: plant.energy,
            });
        }
        if tick % 1000 == 0 {
            progress(tick as f64 / ticks_total as f64);
        }
    }
    progress(1.0);
    let summary = summarize(s, &log, &plant, &source.s.command);
    Ok(RunResult { log, summary })
}
