//! From a scenario to the two models of one robot: the plant as built (with any mismatch)
//! and the firmware's idea of it (the nominal robot and omni-core's controller settings).
//! This is the one place that turns scenario numbers into physics.

use nalgebra::SVector;
use omni_core::motor::{back_emf_constant, rim_mass};
use omni_core::traction::traction_limits;
use omni_core::{
    Acceleration, ControllerConfig, DcMotor, Layout, MotionLimits, PidConfig, Plausibility, Priority, Robot,
    SlipConfig, Wheel,
};

use crate::error::SimError;
use crate::plant::{Battery, Contact, Drive, Params};
use crate::scenario::{LayoutSpec, Scenario};

/// Both models of the robot of a scenario.
#[derive(Clone, Debug)]
pub struct Model<const N: usize> {
    /// The plant as built.
    pub plant: Params<N>,
    /// The firmware's robot model (nominal, with the wheels' inertia).
    pub robot: Robot<f64, N>,
    /// The firmware's controller settings.
    pub config: ControllerConfig<f64, N>,
}

/// Number of wheels of a layout spec.
pub fn wheel_count(spec: &LayoutSpec) -> usize {
    match spec {
        LayoutSpec::Symmetric4 { .. } | LayoutSpec::Asymmetric4 { .. } | LayoutSpec::Mecanum { .. } => 4,
        LayoutSpec::Regular { wheels, .. } => *wheels,
        LayoutSpec::Wheels { wheel } => wheel.len(),
    }
}

/// Runs `$body` with `N` bound to the scenario's wheel count (3 to 8) as a constant.
#[macro_export]
macro_rules! with_wheel_count {
    ($count:expr, $n:ident => $body:expr) => {
        match $count {
            3 => {
                const $n: usize = 3;
                $body
            }
            4 => {
                const $n: usize = 4;
                $body
            }
            5 => {
                const $n: usize = 5;
                $body
            }
            6 => {
                const $n: usize = 6;
                $body
            }
            7 => {
                const $n: usize = 7;
                $body
            }
            8 => {
                const $n: usize = 8;
                $body
            }
            n => Err($crate::error::SimError::invalid("robot.layout", format!("{n} wheels; omni-sim supports 3 to 8"))),
        }
    };
}

/// The nominal layout with `N` wheels.
///
/// # Errors
///
/// [`SimError::Core`] (field `robot.layout`) when omni-core rejects the layout, or
/// [`SimError::Invalid`] when the layout does not have `N` wheels.
pub fn build_layout<const N: usize>(spec: &LayoutSpec) -> Result<Layout<f64, N>, SimError> {
    let err = SimError::core("robot.layout");
    // The four-wheel presets become generic wheels (same D; D+ by the general path, which
    // the property tests prove equal to the closed forms).
    let four = |l: Layout<f64, 4>| -> Result<Layout<f64, N>, SimError> {
        let wheels: [Wheel<f64>; N] = l
            .wheels()
            .to_vec()
            .try_into()
            .map_err(|_| SimError::invalid("robot.layout", format!("this layout has 4 wheels, not {N}")))?;
        Layout::from_wheels(wheels).map_err(&err)
    };
    let deg = f64::to_radians;
    match spec {
        LayoutSpec::Symmetric4 { phi_deg, radius } => four(Layout::symmetric4(deg(*phi_deg), *radius).map_err(&err)?),
        LayoutSpec::Asymmetric4 { phi_deg, theta_deg, radius } => {
            four(Layout::asymmetric4(deg(*phi_deg), deg(*theta_deg), *radius).map_err(&err)?)
        }
        LayoutSpec::Mecanum { half_length, half_width } => {
            four(Layout::mecanum(*half_length, *half_width).map_err(&err)?)
        }
        LayoutSpec::Regular { radius, offset_deg, .. } => Layout::regular(*radius, deg(*offset_deg)).map_err(&err),
        LayoutSpec::Wheels { wheel } => {
            let wheels: Vec<Wheel<f64>> =
                wheel.iter().map(|w| Wheel::new(w.x, w.y, deg(w.drive_deg), deg(w.roller_deg))).collect();
            let wheels: [Wheel<f64>; N] =
                wheels.try_into().map_err(|_| SimError::invalid("robot.layout", "wheel count"))?;
            Layout::from_wheels(wheels).map_err(&err)
        }
    }
}

/// `x` must be finite and strictly positive.
fn positive(x: f64, field: &str) -> Result<f64, SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(SimError::invalid(field, format!("must be a finite positive number, got {x}")))
    }
}

/// `x` must be finite and at least 0.
fn non_negative(x: f64, field: &str) -> Result<f64, SimError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(SimError::invalid(field, format!("must be a finite number >= 0, got {x}")))
    }
}

/// Per-wheel values of a mismatch list: empty means zeros, else exactly one per wheel.
fn per_wheel<const N: usize>(v: &[f64], field: &str) -> Result<[f64; N], SimError> {
    if v.is_empty() {
        return Ok([0.0; N]);
    }
    let out: [f64; N] = v
        .to_vec()
        .try_into()
        .map_err(|_| SimError::invalid(field, format!("expected {N} values (one per wheel), got {}", v.len())))?;
    for x in out {
        if !x.is_finite() {
            return Err(SimError::invalid(field, "values must be finite"));
        }
    }
    Ok(out)
}

/// The firmware's description of a drive (nominal values).
pub fn dc_motor(s: &Scenario) -> DcMotor<f64> {
    let m = &s.motor;
    DcMotor {
        resistance: m.resistance,
        torque_constant: m.torque_constant,
        back_emf_constant: back_emf_constant(m.speed_constant_rpm_per_v),
        gear_ratio: m.gear_ratio,
        efficiency: m.efficiency,
        supply_voltage: m.supply_voltage,
        current_limit: m.current_limit,
        wheel_radius: s.robot.wheel_radius,
        ticks_per_wheel_revolution: m.encoder_ticks_per_motor_rev * m.gear_ratio,
        inverted: false,
    }
}

/// Checks the scenario's own numbers (omni-core checks what it is given).
fn check(s: &Scenario) -> Result<(), SimError> {
    let m = &s.motor;
    for (x, what) in [
        (m.inductance, "motor.inductance"),
        (m.speed_constant_rpm_per_v, "motor.speed_constant_rpm_per_v"),
        (m.encoder_ticks_per_motor_rev, "motor.encoder_ticks_per_motor_rev"),
        (s.robot.wheel_radius, "robot.wheel_radius"),
        (s.robot.mass, "robot.mass"),
        (s.sim.step, "sim.step"),
        (s.sim.duration, "sim.duration"),
        (s.controller.rate_hz, "controller.rate_hz"),
        (s.controller.command_rate_hz, "controller.command_rate_hz"),
        (s.floor.slip_speed, "floor.slip_speed"),
        (s.floor.mu, "floor.mu"),
    ] {
        positive(x, what)?;
    }
    for (x, what) in [
        (s.robot.wheel_inertia, "robot.wheel_inertia"),
        (m.rotor_inertia, "motor.rotor_inertia"),
        (m.viscous_friction, "motor.viscous_friction"),
        (m.coulomb_friction, "motor.coulomb_friction"),
        (m.battery_resistance, "motor.battery_resistance"),
        (s.floor.roller_viscous, "floor.roller_viscous"),
        (s.floor.roller_coulomb, "floor.roller_coulomb"),
        (s.controller.sensor_delay, "controller.sensor_delay"),
        (s.controller.compute_latency, "controller.compute_latency"),
        (s.robot.com_height, "robot.com_height"),
    ] {
        non_negative(x, what)?;
    }
    // The wheel and rotor seen at the wheel: without inertia the drive's dynamics are
    // infinitely fast (and a rim mass of zero is no robot).
    let rim_inertia = s.robot.wheel_inertia + m.gear_ratio * m.gear_ratio * m.rotor_inertia;
    if rim_inertia.is_nan() || rim_inertia < MIN_RIM_INERTIA {
        return Err(SimError::invalid(
            "robot.wheel_inertia",
            format!(
                "the wheel's inertia with the rotor's seen through the gear, {rim_inertia:e} kg m^2, must be at \
                 least {MIN_RIM_INERTIA:e}"
            ),
        ));
    }
    // A step outside [1 us, 10 ms] is a typo (the contact solve is stable at any step, but
    // the motor's electrical time constant and the controller's period need steps of this
    // order), and a run of more than 10^8 steps takes longer than anyone waits for.
    let step = s.sim.step;
    if !(1e-6..=1e-2).contains(&step) {
        return Err(SimError::invalid("sim.step", format!("must lie in [1e-6, 0.01] s, got {step}")));
    }
    if s.sim.duration / step > 1e8 {
        return Err(SimError::invalid(
            "sim.duration",
            format!("{:e} s at steps of {step} s is more than 10^8 steps", s.sim.duration),
        ));
    }
    // Rates are realised on the simulator's steps: none can be faster than one per step.
    for (rate, what) in [
        (s.controller.rate_hz, "controller.rate_hz"),
        (s.controller.command_rate_hz, "controller.command_rate_hz"),
        (s.sensors.pose.rate_hz, "sensors.pose.rate_hz"),
    ] {
        if rate * step > 1.0 + 1e-9 && (what != "sensors.pose.rate_hz" || s.sensors.pose.enabled) {
            return Err(SimError::invalid(
                what,
                format!("{rate} Hz is faster than the simulator's steps ({} Hz)", 1.0 / step),
            ));
        }
    }
    if s.controller.compute_latency >= 1.0 / s.controller.rate_hz {
        return Err(SimError::invalid("controller.compute_latency", "must be shorter than the control period"));
    }
    if !(8..=64).contains(&m.encoder_counter_bits) {
        return Err(SimError::invalid(
            "motor.encoder_counter_bits",
            format!("must lie in [8, 64], got {}", m.encoder_counter_bits),
        ));
    }
    if s.sim.log_every == 0 {
        return Err(SimError::invalid("sim.log_every", "must be at least 1"));
    }
    for (k, p) in s.floor.patches.iter().enumerate() {
        non_negative(p.mu, &format!("floor.patch[{k}].mu"))?;
        for (v, name) in [(p.x_min, "x_min"), (p.x_max, "x_max"), (p.y_min, "y_min"), (p.y_max, "y_max")] {
            if v.is_nan() {
                return Err(SimError::invalid(format!("floor.patch[{k}].{name}"), "must be a number"));
            }
        }
        for (lo, hi, name) in [(p.x_min, p.x_max, "x"), (p.y_min, p.y_max, "y")] {
            if lo >= hi {
                return Err(SimError::invalid(
                    format!("floor.patch[{k}].{name}_max"),
                    format!("must be greater than {name}_min ({lo}), got {hi}"),
                ));
            }
        }
    }
    check_command(&s.command)?;
    let g = &s.sensors.gyro;
    for (x, what) in [
        (g.noise_deg_s, "sensors.gyro.noise_deg_s"),
        (g.bias_drift_deg_s, "sensors.gyro.bias_drift_deg_s"),
        (s.sensors.pose.noise_m, "sensors.pose.noise_m"),
        (s.sensors.pose.noise_deg, "sensors.pose.noise_deg"),
        (s.sensors.pose.latency, "sensors.pose.latency"),
    ] {
        non_negative(x, what)?;
    }
    if !g.bias_deg_s.is_finite() {
        return Err(SimError::invalid("sensors.gyro.bias_deg_s", "must be finite"));
    }
    if s.sensors.pose.enabled {
        positive(s.sensors.pose.rate_hz, "sensors.pose.rate_hz")?;
    }
    // A fix older than the estimator's history would be refused, every one of them, silently.
    let history = (crate::run::ESTIMATOR_HISTORY - 2) as f64 / s.controller.rate_hz;
    if s.sensors.pose.enabled && s.sensors.estimator.enabled && s.sensors.pose.latency > history {
        return Err(SimError::invalid(
            "sensors.pose.latency",
            format!(
                "{} s is more than the estimator's history of {} ticks ({history} s at {} Hz) can replay",
                s.sensors.pose.latency,
                crate::run::ESTIMATOR_HISTORY,
                s.controller.rate_hz
            ),
        ));
    }
    let d = s.sensors.pose.dropout;
    if !(0.0..1.0).contains(&d) {
        return Err(SimError::invalid("sensors.pose.dropout", format!("must lie in [0, 1), got {d}")));
    }
    if !s.command.waypoints.is_empty() && s.command.segments.is_empty() && !s.sensors.pose.enabled {
        return Err(SimError::invalid(
            "command.waypoint",
            "the waypoint follower needs a pose sensor ([sensors.pose])",
        ));
    }
    Ok(())
}

/// The least inertia (kg m^2) of a wheel with its rotor seen through the gear: a 1 g ring of
/// 1 mm radius.
pub const MIN_RIM_INERTIA: f64 = 1e-9;

/// Checks the command's numbers: every segment's duration finite and positive and its twist
/// finite, every waypoint finite, the follower's speed, turn rate and tolerance positive.
fn check_command(c: &crate::scenario::CommandSpec) -> Result<(), SimError> {
    for (k, seg) in c.segments.iter().enumerate() {
        positive(seg.duration, &format!("command.segment[{k}].duration"))?;
        for (v, name) in [(seg.vx, "vx"), (seg.vy, "vy"), (seg.omega, "omega")] {
            if !v.is_finite() {
                return Err(SimError::invalid(
                    format!("command.segment[{k}].{name}"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
    }
    for (k, w) in c.waypoints.iter().enumerate() {
        for (v, name) in [(w.x, "x"), (w.y, "y"), (w.heading_deg, "heading_deg")] {
            if !v.is_finite() {
                return Err(SimError::invalid(
                    format!("command.waypoint[{k}].{name}"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
    }
    positive(c.speed, "command.speed")?;
    positive(c.turn_rate, "command.turn_rate")?;
    positive(c.tolerance, "command.tolerance")?;
    positive(c.pose_gain, "command.pose_gain")?;
    if !(c.lead.is_finite() && (0.0..=1.0).contains(&c.lead)) {
        return Err(SimError::invalid("command.lead", "must be between 0 and 1 s"));
    }
    Ok(())
}

/// Builds both models of the scenario's robot.
///
/// # Errors
///
/// [`SimError::Invalid`] for a scenario value out of range or inconsistent (naming the
/// field), [`SimError::Core`] when omni-core rejects the layout, the robot or the
/// controller's configuration built from it.
pub fn build<const N: usize>(s: &Scenario) -> Result<Model<N>, SimError> {
    check(s)?;
    let layout = build_layout::<N>(&s.robot.layout)?;
    let robot = match s.robot.inertia {
        Some(i) => Robot::with_inertia(layout.clone(), s.robot.mass, i),
        None => Robot::with_alpha(layout.clone(), s.robot.mass, s.robot.alpha),
    }
    .map_err(SimError::core("robot"))?;
    let m = &s.motor;
    // The firmware knows its wheels' inertia (from the datasheet), seen at the rim.
    let rim = rim_mass(s.robot.wheel_inertia, m.rotor_inertia, m.gear_ratio, s.robot.wheel_radius);
    let robot = robot.with_wheel_mass(rim).map_err(SimError::core("robot.wheel_inertia"))?;

    // The plant as built.
    let mm = &s.robot.mismatch;
    let radius_error = per_wheel::<N>(&mm.wheel_radius, "robot.mismatch.wheel_radius")?;
    let angle_error = per_wheel::<N>(&mm.drive_angle_deg, "robot.mismatch.drive_angle_deg")?;
    for (x, what) in [
        (mm.motor_constant, "robot.mismatch.motor_constant"),
        (mm.resistance, "robot.mismatch.resistance"),
        (mm.mass, "robot.mismatch.mass"),
        (mm.inertia, "robot.mismatch.inertia"),
    ] {
        if !(x.is_finite() && x > -0.9) {
            return Err(SimError::invalid(what, format!("a relative error must be finite and above -0.9, got {x}")));
        }
    }
    for (k, e) in radius_error.iter().enumerate() {
        if *e <= -0.9 {
            return Err(SimError::invalid("robot.mismatch.wheel_radius", format!("wheel {k}: {e} leaves no wheel")));
        }
    }
    let ke = back_emf_constant(m.speed_constant_rpm_per_v);
    let mut contacts = [Contact::new(0.0, 0.0, 0.0, 0.0); N];
    let mut drives: [Drive; N] = core::array::from_fn(|_| Drive {
        resistance: 0.0,
        inductance: 0.0,
        torque_constant: 0.0,
        back_emf_constant: 0.0,
        gear_ratio: 0.0,
        efficiency: 0.0,
        viscous_friction: 0.0,
        coulomb_friction: 0.0,
        current_limit: 0.0,
        wheel_radius: 0.0,
        inertia: 0.0,
        ticks_per_rad: 0.0,
    });
    for (k, w) in layout.wheels().iter().enumerate() {
        let drive_angle = w.drive_angle + angle_error[k].to_radians();
        contacts[k] = Contact::new(w.position.x, w.position.y, drive_angle, w.roller_angle);
        drives[k] = Drive {
            resistance: m.resistance * (1.0 + mm.resistance),
            inductance: m.inductance,
            torque_constant: m.torque_constant * (1.0 + mm.motor_constant),
            back_emf_constant: ke * (1.0 + mm.motor_constant),
            gear_ratio: m.gear_ratio,
            efficiency: m.efficiency,
            viscous_friction: m.viscous_friction,
            coulomb_friction: m.coulomb_friction,
            current_limit: m.current_limit,
            wheel_radius: s.robot.wheel_radius * (1.0 + radius_error[k]),
            inertia: s.robot.wheel_inertia + m.gear_ratio * m.gear_ratio * m.rotor_inertia,
            ticks_per_rad: m.encoder_ticks_per_motor_rev * m.gear_ratio / std::f64::consts::TAU,
        };
    }
    let plant = Params {
        layout: layout.clone(),
        contacts,
        drives,
        mass: s.robot.mass * (1.0 + mm.mass),
        inertia: robot.inertia() * (1.0 + mm.inertia),
        com_height: s.robot.com_height,
        floor: s.floor.clone(),
        battery: Battery { voltage: m.supply_voltage, resistance: m.battery_resistance },
    };

    // The firmware's settings.
    let c = &s.controller;
    let cfg_err = SimError::core("controller");
    let limits = MotionLimits::new(
        c.max_acceleration,
        c.max_angular_acceleration,
        c.max_jerk,
        c.max_wheel_speed,
        Priority::Uniform,
    )
    .map_err(&cfg_err)?;
    let traction: SVector<f64, N> =
        traction_limits(&layout, s.robot.mass, s.robot.com_height, c.mu, &Acceleration::zero()).map_err(&cfg_err)?;
    let config = ControllerConfig {
        mode: c.mode,
        translation: PidConfig::pi_with_time_constant(c.translation_tau, 2.0 * c.max_acceleration).map_err(&cfg_err)?,
        rotation: PidConfig::pi_with_time_constant(c.rotation_tau, 2.0 * c.max_angular_acceleration)
            .map_err(&cfg_err)?,
        wheel: PidConfig::new(30.0, 300.0, 0.0, 0.0, 20.0).map_err(&cfg_err)?,
        translation_every: 1,
        rotation_every: 1,
        limits,
        traction_limits: traction,
        load_transfer: c
            .load_transfer
            .then_some(omni_core::controller::LoadTransfer { mu: c.mu, com_height: s.robot.com_height }),
        allocation: c.allocation,
        motors: [dc_motor(s); N],
        slip: SlipConfig { threshold: c.slip_threshold, ..SlipConfig::default() },
        command_timeout: c.command_timeout,
        gyro_weight: c.gyro_weight,
        plausibility: Plausibility::for_limits(&limits),
        motor_monitor: c.motor_monitor.then(omni_core::MotorMonitorConfig::default),
        velocity_observer: (c.observer_time_constant != 0.0)
            .then_some(omni_core::VelocityObserverConfig { time_constant: c.observer_time_constant }),
    };
    config.validate().map_err(&cfg_err)?;
    for (k, f) in s.faults.iter().enumerate() {
        if f.wheel >= N {
            return Err(SimError::invalid(
                format!("fault[{k}].wheel"),
                format!("wheel {} does not exist (0..{})", f.wheel, N - 1),
            ));
        }
        if !f.start.is_finite()
            || f.end.is_some_and(|e| e.is_nan())
            || f.announce_after.is_some_and(|a| a.is_nan() || a < 0.0)
        {
            return Err(SimError::invalid(format!("fault[{k}]"), "start, end and announce_after must be numbers"));
        }
    }
    Ok(Model { plant, robot, config })
}
