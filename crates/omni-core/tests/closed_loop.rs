//! The controller against a simple rigid-body plant (ideal force actuators, no slip unless
//! a test corrupts a measurement): the twist converges, translation and rotation stay
//! decoupled, slip is flagged only when there is slip, bad input never reaches the motors.
// Failed motors must get exactly zero: exact float comparisons are the point here.
#![allow(clippy::float_cmp)]

use nalgebra::{SVector, Vector2};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{Command, ControlMode, Controller, Faults, Measurements, Robot, Twist};

/// World-frame rigid body driven by wheel forces.
struct Plant {
    robot: Robot<f64, 4>,
    heading: f64,
    velocity: Vector2<f64>, // world frame
    omega: f64,
}

impl Plant {
    fn new(robot: Robot<f64, 4>) -> Self {
        Self { robot, heading: 0.0, velocity: Vector2::zeros(), omega: 0.0 }
    }
    fn body_twist(&self) -> Twist<f64> {
        let (s, c) = self.heading.sin_cos();
        let v = self.velocity;
        Twist::new(c * v.x + s * v.y, -s * v.x + c * v.y, self.omega)
    }
    fn wheel_speeds(&self) -> SVector<f64, 4> {
        self.robot.layout().wheel_speeds(&self.body_twist())
    }
    fn advance(&mut self, forces: &SVector<f64, 4>, dt: f64) {
        let sub = 20;
        let h = dt / sub as f64;
        for _ in 0..sub {
            let a = self.robot.accelerations(forces); // F/m in the body frame
            let (s, c) = self.heading.sin_cos();
            self.velocity += Vector2::new(c * a.ax - s * a.ay, s * a.ax + c * a.ay) * h;
            self.omega += a.omega_dot * h;
            self.heading += self.omega * h;
        }
    }
}

fn setup(mode: ControlMode) -> (Controller<f64, 4>, Plant) {
    let robot = small_size_robot::<f64>().unwrap();
    let mut cfg = small_size_controller(&robot).unwrap();
    cfg.mode = mode;
    cfg.command_timeout = 10.0;
    (Controller::new(robot.clone(), cfg).unwrap(), Plant::new(robot))
}

const DT: f64 = 0.001;

fn run(
    ctl: &mut Controller<f64, 4>,
    plant: &mut Plant,
    cmd: Twist<f64>,
    seconds: f64,
    mut corrupt: impl FnMut(&mut SVector<f64, 4>),
    mut each: impl FnMut(&omni_core::Output<f64, 4>, &Plant),
) {
    let steps = (seconds / DT).round() as usize;
    for k in 0..steps {
        let mut m = plant.wheel_speeds();
        corrupt(&mut m);
        let out =
            ctl.step((k == 0).then(|| Command::body(cmd)), &Measurements { wheel_speeds: m, gyro_rate: None }, DT);
        plant.advance(&out.forces, DT);
        each(&out, plant);
    }
}

#[test]
fn twist_converges_in_both_modes() {
    for mode in [ControlMode::Decoupled, ControlMode::PerWheel] {
        let (mut ctl, mut plant) = setup(mode);
        let cmd = Twist::new(1.0, 0.5, 2.0);
        let mut slip_seen = false;
        run(&mut ctl, &mut plant, cmd, 2.0, |_| {}, |o, _| slip_seen |= o.status.slip.slipping);
        let got = plant.body_twist();
        assert!((got.to_vector() - cmd.to_vector()).norm() < 0.01, "{mode:?}: {got:?}");
        assert!(!slip_seen, "{mode:?}: no slip on a clean run");
    }
}

#[test]
fn translation_and_rotation_are_decoupled() {
    let (mut ctl, mut plant) = setup(ControlMode::Decoupled);
    run(&mut ctl, &mut plant, Twist::new(1.0, 0.0, 0.0), 1.5, |_| {}, |_, _| {});
    // Now start turning at 1.5 rad/s (within traction: the turning term needs 1.5 m/s^2
    // sideways): the body-frame translation must not move.
    let mut worst: f64 = 0.0;
    run(
        &mut ctl,
        &mut plant,
        Twist::new(1.0, 0.0, 1.5),
        1.0,
        |_| {},
        |o, p| {
            assert!(!o.status.faults.contains(Faults::TRACTION_LIMITED));
            let t = p.body_twist();
            worst = worst.max((t.vx - 1.0).abs()).max(t.vy.abs());
        },
    );
    assert!(worst < 0.02, "translation disturbed by {worst} m/s while the rotation changed");
    assert!((plant.body_twist().omega - 1.5).abs() < 0.01);
    // And a translation step leaves the rotation alone.
    let mut worst_w: f64 = 0.0;
    run(
        &mut ctl,
        &mut plant,
        Twist::new(0.2, 0.3, 1.5),
        1.0,
        |_| {},
        |_, p| {
            worst_w = worst_w.max((p.body_twist().omega - 1.5).abs());
        },
    );
    assert!(worst_w < 0.05, "rotation disturbed by {worst_w} rad/s");
}

#[test]
fn slip_flagged_only_when_a_wheel_slips() {
    let (mut ctl, mut plant) = setup(ControlMode::Decoupled);
    run(&mut ctl, &mut plant, Twist::new(1.0, 0.0, 0.0), 1.0, |_| {}, |o, _| assert!(!o.status.slip.slipping));
    // Wheel 2 now reads 0.3 m/s too fast (spinning on the floor).
    let mut flagged = 0;
    run(
        &mut ctl,
        &mut plant,
        Twist::new(1.0, 0.0, 0.0),
        0.1,
        |m| m[1] += 0.3,
        |o, _| flagged += o.status.slip.slipping as usize,
    );
    assert!(flagged >= 90, "slip flagged in {flagged} of 100 samples");
    // Clean again: the flag falls.
    let mut last = true;
    run(&mut ctl, &mut plant, Twist::new(1.0, 0.0, 0.0), 0.1, |_| {}, |o, _| last = o.status.slip.slipping);
    assert!(!last);
}

#[test]
fn invalid_samples_never_reach_the_motors() {
    let (mut ctl, mut plant) = setup(ControlMode::Decoupled);
    run(&mut ctl, &mut plant, Twist::new(1.0, 0.0, 1.0), 0.3, |_| {}, |_, _| {});
    let m = plant.wheel_speeds();
    for (bad, dt) in [(f64::NAN, DT), (f64::INFINITY, DT), (0.0, 0.0), (0.0, -1.0), (0.0, f64::NAN)] {
        let mut mm = m;
        mm[2] += bad;
        let out = ctl.step(None, &Measurements { wheel_speeds: mm, gyro_rate: None }, dt);
        assert!(out.brake && out.status.faults.contains(Faults::INVALID_SAMPLE));
        assert!(out.forces.iter().chain(out.voltages.iter()).all(|x| *x == 0.0));
    }
    let out = ctl.step(None, &Measurements { wheel_speeds: m, gyro_rate: Some(f64::NAN) }, DT);
    assert!(out.brake);
    // A NaN command is ignored; the old one stays.
    let nan_cmd = Command::body(Twist::new(f64::NAN, 0.0, 0.0));
    let out = ctl.step(Some(nan_cmd), &Measurements { wheel_speeds: m, gyro_rate: None }, DT);
    assert!(out.status.faults.contains(Faults::INVALID_COMMAND) && !out.brake);
    assert!(out.voltages.iter().all(|v| v.is_finite()));
}

#[test]
fn stale_command_brings_a_controlled_stop() {
    let robot = small_size_robot::<f64>().unwrap();
    let cfg = small_size_controller(&robot).unwrap(); // 100 ms timeout
    let mut ctl = Controller::new(robot.clone(), cfg).unwrap();
    let mut plant = Plant::new(robot);
    let mut timed_out = false;
    let mut peak_decel: f64 = 0.0;
    let mut last = 0.0;
    run(
        &mut ctl,
        &mut plant,
        Twist::new(1.5, 0.0, 0.0),
        1.5,
        |_| {},
        |o, p| {
            timed_out |= o.status.faults.contains(Faults::COMMAND_TIMEOUT);
            let v = p.body_twist().vx;
            peak_decel = peak_decel.max((last - v) / DT);
            last = v;
        },
    );
    assert!(timed_out);
    assert!(plant.body_twist().to_vector().norm() < 1e-3, "stopped: {:?}", plant.body_twist());
    assert!(peak_decel < 4.0 * 1.2, "controlled: deceleration {peak_decel} m/s^2 near the 4 m/s^2 limit");
}

#[test]
fn drives_on_without_motor_1() {
    let (mut ctl, mut plant) = setup(ControlMode::Decoupled);
    assert!(ctl.set_healthy([false, true, true, true]));
    let cmd = Twist::new(0.8, -0.4, 1.0);
    run(
        &mut ctl,
        &mut plant,
        cmd,
        2.0,
        |_| {},
        |o, _| {
            assert_eq!(o.forces[0], 0.0);
            assert_eq!(o.voltages[0], 0.0);
            assert!(o.status.omnidirectional);
        },
    );
    assert!((plant.body_twist().to_vector() - cmd.to_vector()).norm() < 0.01);
    // Two motors gone: degraded, and said so.
    assert!(!ctl.set_healthy([false, true, false, true]));
    let out =
        ctl.step(Some(Command::body(cmd)), &Measurements { wheel_speeds: plant.wheel_speeds(), gyro_rate: None }, DT);
    assert!(out.status.faults.contains(Faults::DEGRADED) && !out.status.omnidirectional);
}

#[test]
fn field_relative_command() {
    let (mut ctl, mut plant) = setup(ControlMode::Decoupled);
    // Drive "up the field" (world +x) while spinning: the world velocity stays on +x.
    let steps = 3000;
    for k in 0..steps {
        let cmd = Command::field(Twist::new(0.5, 0.0, 2.0));
        let m = Measurements { wheel_speeds: plant.wheel_speeds(), gyro_rate: None };
        let out = ctl.step((k % 10 == 0).then_some(cmd), &m, DT);
        plant.advance(&out.forces, DT);
    }
    assert!((plant.velocity - Vector2::new(0.5, 0.0)).norm() < 0.02, "world velocity {:?}", plant.velocity);
    let pose = ctl.pose();
    assert!((omni_core::odometry::wrap_angle(pose.heading - plant.heading)).abs() < 1e-2);
}

/// With six wheels the monitor names the slipping wheel and estimates without it.
#[test]
fn six_wheels_isolate_the_slipping_wheel() {
    use omni_core::{Layout, SlipConfig, SlipMonitor};
    let layout = Layout::<f64, 6>::regular(0.1, 0.2).unwrap();
    let truth = Twist::new(0.7, -0.2, 1.5);
    for k in 0..6 {
        let mut mon = SlipMonitor::new(&layout, SlipConfig::default());
        let mut m = layout.wheel_speeds(&truth);
        m[k] += 0.4;
        let mut last = None;
        for _ in 0..10 {
            last = Some(mon.update(&layout, &m, 0.001));
        }
        let (status, estimate) = last.unwrap();
        assert!(status.slipping);
        assert_eq!(status.wheel, Some(k));
        assert!((estimate.to_vector() - truth.to_vector()).norm() < 1e-12, "estimate without wheel {k}");
        // The plain least-squares estimate is pulled off by the slip.
        assert!((layout.twist(&m).to_vector() - truth.to_vector()).norm() > 0.05);
    }
    // Four wheels: flagged, but the residual space is one-dimensional: no wheel named.
    let layout = Layout::<f64, 4>::symmetric4(0.5, 0.08).unwrap();
    let mut mon = SlipMonitor::new(&layout, SlipConfig::default());
    let mut m = layout.wheel_speeds(&truth);
    m[0] += 0.4;
    let mut status = None;
    for _ in 0..10 {
        status = Some(mon.update(&layout, &m, 0.001).0);
    }
    assert!(status.unwrap().slipping && status.unwrap().wheel.is_none());
    // Quantisation-sized noise at standstill stays under the noise floor.
    let mut mon = SlipMonitor::new(&layout, SlipConfig::default());
    let noise = SVector::<f64, 4>::new(0.002, -0.001, 0.0, 0.0015);
    for _ in 0..100 {
        assert!(!mon.update(&layout, &noise, 0.001).0.slipping);
    }
}

/// Traction control: while slip lasts the traction limits drop by the derate factor.
#[test]
fn traction_limits_drop_on_slip() {
    let robot = small_size_robot::<f64>().unwrap();
    let mut cfg = small_size_controller(&robot).unwrap();
    cfg.command_timeout = 10.0;
    let mut ctl = Controller::new(robot.clone(), cfg).unwrap();
    // The robot is held still while commanded to 3 m/s: the loops saturate at the traction limit.
    let held = Measurements { wheel_speeds: SVector::<f64, 4>::zeros(), gyro_rate: None };
    let mut out = ctl.step(Some(Command::body(Twist::new(3.0, 0.0, 0.0))), &held, DT);
    for _ in 0..200 {
        out = ctl.step(None, &held, DT);
    }
    let limit = cfg.traction_limits[0];
    assert!(out.status.faults.contains(Faults::TRACTION_LIMITED) && !out.status.slip.slipping);
    assert!((out.forces.amax() - limit).abs() < 1e-9, "at the limit: {} vs {limit}", out.forces.amax());
    // Now wheel 1 spins (0.5 m/s it cannot have): after the debounce the limits are derated.
    let spinning = Measurements { wheel_speeds: SVector::<f64, 4>::new(0.5, 0.0, 0.0, 0.0), gyro_rate: None };
    for _ in 0..10 {
        out = ctl.step(None, &spinning, DT);
    }
    assert!(out.status.slip.slipping);
    let derated = limit * cfg.slip.traction_derate;
    assert!((out.forces.amax() - derated).abs() < 1e-9, "derated on slip: {} vs {derated}", out.forces.amax());
}

/// The load-transfer estimate: weight shared, forward acceleration loads the rear wheels,
/// and enough of it lifts the front ones.
#[test]
fn load_transfer() {
    use omni_core::traction::{GRAVITY, normal_loads};
    let robot = small_size_robot::<f64>().unwrap();
    let l = robot.layout();
    let still = normal_loads(l, 2.5, 0.04, &omni_core::Acceleration::zero()).unwrap();
    assert!((still.sum() - 2.5 * GRAVITY).abs() < 1e-9);
    assert!(still.iter().all(|n| (n - 2.5 * GRAVITY / 4.0).abs() < 1e-9));
    let fwd = normal_loads(l, 2.5, 0.04, &omni_core::Acceleration::new(3.0, 0.0, 0.0)).unwrap();
    assert!((fwd.sum() - 2.5 * GRAVITY).abs() < 1e-9);
    assert!(fwd[2] > still[2] && fwd[3] > still[3] && fwd[0] < still[0] && fwd[1] < still[1]);
    // Pitch moment balance: sum N_i x_i = -m h ax.
    let moment: f64 = fwd.iter().zip(l.wheels()).map(|(n, w)| n * w.position.x).sum();
    assert!((moment + 2.5 * 0.04 * 3.0).abs() < 1e-9);
    let hard = normal_loads(l, 2.5, 0.04, &omni_core::Acceleration::new(30.0, 0.0, 0.0)).unwrap();
    assert!(hard[0] == 0.0 && hard[1] == 0.0, "front wheels lift: {hard:?}");
    assert!((hard.sum() - 2.5 * GRAVITY).abs() < 1e-9);
}

/// A square robot (wheels at +-0.15 m, 2.5 kg, centre of mass 0.06 m up) at 30 m/s^2
/// forward, in closed form: the pitch balance would need -2.75 N on each front wheel, so
/// they lift, and the rear two (which cannot balance the moment: the robot tips) carry the
/// weight, 12.26 N each, traction limit 0.8 of it, 9.81 N. In f32 as in f64: before the
/// Gram matrix's test was tied to the precision, f32 took the singular balances of two wheels
/// for solvable and gave loads of 32 N and a limit of 12.8 N.
fn square_robot_tipping_forward<T: omni_core::Real>() {
    use omni_core::traction::{GRAVITY, LoadTransferModel, normal_loads};
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let wide = |x: T| nalgebra::try_convert::<T, f64>(x).unwrap();
    let d = 0.15;
    let wheels = [(d, d, 90.0), (-d, d, 180.0), (-d, -d, 270.0), (d, -d, 0.0)]
        .map(|(x, y, a): (f64, f64, f64)| omni_core::Wheel::new(c(x), c(y), c(a.to_radians()), T::zero()));
    let l = omni_core::Layout::from_wheels(wheels).unwrap();
    let a = omni_core::Acceleration::new(c(30.0), T::zero(), T::zero());
    let weight = 2.5 * GRAVITY;
    let loads = normal_loads(&l, c(2.5), c(0.06), &a).unwrap();
    let limits = LoadTransferModel::new(&l, c(2.5), c(0.06), c(0.8)).unwrap().limits(&l, &a);
    for (k, (n, f)) in loads.iter().zip(limits.iter()).enumerate() {
        let (want_n, want_f) = if k == 0 || k == 3 { (0.0, 0.0) } else { (weight / 2.0, 0.8 * weight / 2.0) };
        assert!((wide(*n) - want_n).abs() <= 1e-5 * weight, "wheel {k}: load {n}, want {want_n}");
        assert!((wide(*f) - want_f).abs() <= 1e-5 * weight, "wheel {k}: limit {f}, want {want_f}");
    }
}

#[test]
fn square_robot_tipping_forward_f32_and_f64() {
    square_robot_tipping_forward::<f32>();
    square_robot_tipping_forward::<f64>();
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Whatever the command and the measurements, the step never exceeds a limit and never
    /// outputs a non-finite number: forces within the traction limits, voltages within the
    /// supply, the reference within the wheel-speed limit.
    #[test]
    fn step_respects_every_limit(
        cmd in proptest::array::uniform3(-20.0f64..20.0),
        speeds in proptest::array::uniform4(-5.0f64..5.0),
        dt in 1e-4f64..1e-2,
        steps in 1usize..40,
        least_peak in proptest::bool::ANY,
        per_wheel in proptest::bool::ANY,
    ) {
        let robot = small_size_robot::<f64>().unwrap();
        let mut cfg = small_size_controller(&robot).unwrap();
        if least_peak { cfg.allocation = omni_core::AllocationMode::LeastPeak; }
        if per_wheel { cfg.mode = ControlMode::PerWheel; }
        let mut ctl = Controller::new(robot.clone(), cfg).unwrap();
        let m = Measurements { wheel_speeds: SVector::<f64, 4>::from(speeds), gyro_rate: None };
        for k in 0..steps {
            let command = (k == 0).then(|| Command::body(Twist::new(cmd[0], cmd[1], cmd[2])));
            let out = ctl.step(command, &m, dt);
            for i in 0..4 {
                proptest::prop_assert!(out.forces[i].abs() <= cfg.traction_limits[i] * (1.0 + 1e-9));
                proptest::prop_assert!(out.voltages[i].abs() <= cfg.motors[i].supply_voltage);
                proptest::prop_assert!(out.duty[i].abs() <= 1.0);
            }
            let s = robot.layout().wheel_speeds(&out.status.reference);
            proptest::prop_assert!(s.amax() <= cfg.limits.max_wheel_speed * (1.0 + 1e-9));
            proptest::prop_assert!(out.status.estimate.is_finite() && out.status.pose.x.is_finite());
        }
    }
}
