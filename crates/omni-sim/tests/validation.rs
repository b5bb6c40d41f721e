//! The simulator against closed forms, and its determinism and input checking.
// "Exactly at rest" is the claim: exact float comparisons are the point.
#![allow(clippy::float_cmp)]

use approx::assert_relative_eq;
use nalgebra::{Matrix3, SVector};
use omni_core::Twist;
use omni_sim::experiments::default_params;
use omni_sim::plant::{Input, Plant, WheelFaults};
use omni_sim::scenario::{FaultKind, FaultSpec, SegmentSpec};
use omni_sim::{Scenario, run};

mod common;

fn frictionless_motors(p: &mut omni_sim::plant::Params<4>) {
    for d in &mut p.drives {
        d.viscous_friction = 0.0;
        d.coulomb_friction = 0.0;
    }
    p.floor.roller_viscous = 0.0;
    p.floor.roller_coulomb = 0.0;
}

/// The no-slip dynamics with wheel inertia J: `(M + J/r^2 D^T D) a = D^T f`; for J -> 0
/// this is the paper's `a = C f` (and the wheel speeds change by `dt D C f`).
fn no_slip_acceleration(p: &omni_sim::plant::Params<4>, f: &SVector<f64, 4>) -> nalgebra::Vector3<f64> {
    let d = *p.layout.velocity_coupling();
    let m = Matrix3::from_diagonal(&nalgebra::Vector3::new(p.mass, p.mass, p.inertia));
    let j = p.drives[0].inertia / (p.drives[0].wheel_radius * p.drives[0].wheel_radius);
    (m + d.transpose() * d * j).try_inverse().unwrap() * (d.transpose() * f)
}

/// Constant rim forces without slip (tiny wheel inertia): `a = C f`, `dm = dt D C f`.
#[test]
fn constant_forces_give_a_equals_c_f() {
    for (name, f) in [
        ("forward p", [1.0, -1.0, -1.0, 1.0]),
        ("sideways q", [-1.0, -1.0, 1.0, 1.0]),
        ("mixed", [0.7, -0.2, 0.4, 1.0]),
    ] {
        let f = SVector::<f64, 4>::from(f);
        let mut p = default_params().unwrap();
        frictionless_motors(&mut p);
        p.floor.mu = 1.5; // no slip beyond the law's creep of slip_speed * f / (mu N)
        p.com_height = 0.0; // no load transfer
        for d in &mut p.drives {
            d.inertia = 1e-6;
        }
        let robot = omni_core::Robot::with_inertia(p.layout.clone(), p.mass, p.inertia).unwrap();
        let exact = no_slip_acceleration(&p, &f);
        let r = p.drives[0].wheel_radius;
        let mut plant = Plant::new(p);
        let h: f64 = 2e-7;
        let dt = 0.02;
        for _ in 0..(dt / h).round() as usize {
            plant.step(&Input::Torques(f * r), &WheelFaults::default(), h);
        }
        let got = plant.body_twist().to_vector();
        assert_relative_eq!(got, exact * dt, epsilon = 1e-4 * got.norm());
        let paper = robot.accelerations(&f).to_vector() * dt;
        assert_relative_eq!(got, paper, epsilon = 1e-2 * paper.norm()); // J = 1e-6 is not quite 0
        // The wheels roll with the body, up to the creep of the regularised law,
        // slip_speed f / sqrt((mu N)^2 - f^2); and D v is the paper's dm = dt D C f.
        let limit = 1.5 * plant.params.mass * omni_core::traction::GRAVITY / 4.0;
        let creep = f.map(|fi| plant.params.floor.slip_speed * fi / (limit * limit - fi * fi).sqrt());
        let rolling = plant.params.layout.wheel_speeds(&plant.body_twist());
        assert!((plant.rim_speeds() - rolling - creep).norm() < 1e-3 * rolling.norm(), "{name}: wheels do not roll");
        let dm = robot.wheel_speed_increments(&f, dt);
        assert!((rolling - dm).norm() < 1e-2 * dm.norm(), "{name}: {rolling} vs {dm}");
    }
}

/// The same with the real wheel and rotor inertia, against its closed form, for the
/// asymmetric robot's (-1,-1,1,1): front and rear wheels speed up differently (Section 6).
#[test]
fn constant_forces_with_wheel_inertia_asymmetric() {
    let mut s = Scenario::default();
    s.robot.layout = omni_sim::scenario::LayoutSpec::Asymmetric4 { phi_deg: 30.0, theta_deg: 50.0, radius: 0.08 };
    let mut p = omni_sim::model::build::<4>(&s).unwrap().plant;
    frictionless_motors(&mut p);
    p.floor.mu = 5.0;
    p.com_height = 0.0;
    let a = no_slip_acceleration(&p, &SVector::<f64, 4>::new(-1.0, -1.0, 1.0, 1.0));
    let d = *p.layout.velocity_coupling();
    let r = p.drives[0].wheel_radius;
    let f = SVector::<f64, 4>::new(-1.0, -1.0, 1.0, 1.0);
    let mut plant = Plant::new(p);
    let (h, dt): (f64, f64) = (2e-6, 0.1);
    for _ in 0..(dt / h).round() as usize {
        plant.step(&Input::Torques(f * r), &WheelFaults::default(), h);
    }
    // (With wheel inertia the asymmetric robot also turns a little: D^T D is not diagonal.)
    assert_relative_eq!(plant.body_twist().to_vector(), a * dt, epsilon = 1e-2 * (a * dt).norm());
    let dm = d * a * dt;
    assert!((plant.rim_speeds() - dm).norm() < 2e-2 * dm.norm(), "{} vs {}", plant.rim_speeds(), dm);
    // Front wheels alike, rear wheels alike, front != rear.
    let s = plant.rim_speeds();
    assert_relative_eq!(s[0], s[1], epsilon = 1e-2 * s.amax());
    assert_relative_eq!(s[2], s[3], epsilon = 1e-2 * s.amax());
    assert!((s[0].abs() - s[2].abs()).abs() > 0.05 * s.amax());
    // Sideways (our -y).
    let t = plant.body_twist();
    assert!(t.vy < 0.0 && t.vx.abs() < 1e-2 * t.vy.abs());
}

/// Pure rotation from (1,1,1,1): omega grows, the centre stays put.
#[test]
fn pure_rotation() {
    let mut p = default_params().unwrap();
    frictionless_motors(&mut p);
    p.floor.mu = 5.0;
    let mut plant = Plant::new(p);
    let f = SVector::<f64, 4>::repeat(0.5);
    for _ in 0..4000 {
        plant.step(&Input::Torques(f * 0.025), &WheelFaults::default(), 5e-5);
    }
    assert!(plant.omega > 1.0);
    assert!(plant.position.norm() < 1e-9 && plant.velocity.norm() < 1e-9, "{:?}", plant.position);
}

/// A free (lifted) wheel's motor step response is first order with the mechanical time
/// constant `tau = J R / (eta G^2 k_t k_e)` and final speed `V / k_e` at the motor.
#[test]
fn free_motor_step_response() {
    let mut p = default_params().unwrap();
    frictionless_motors(&mut p);
    let d = &p.drives[0];
    let ke = d.back_emf_constant;
    let (g, kt, eta, res) = (d.gear_ratio, d.torque_constant, d.efficiency, d.resistance);
    let tau = d.inertia * res / (eta * g * g * kt * ke);
    let mut plant = Plant::new(p);
    let lifted = WheelFaults { motor_failed: [false; 4], lifted: [true; 4] };
    let volts = SVector::<f64, 4>::repeat(6.0);
    let h = 1e-5;
    let mut t = 0.0;
    let mut at_tau = None;
    while t < 6.0 * tau {
        plant.step(&Input::Voltages(volts), &lifted, h);
        t += h;
        if at_tau.is_none() && t >= tau {
            at_tau = Some(plant.wheel_speed[0] * g);
        }
    }
    let final_speed = 6.0 / ke;
    let reached = at_tau.unwrap() / final_speed;
    // 1 - 1/e, less a little for the electrical lag (L/R is 2 % of tau here).
    assert!((reached - (1.0 - (-1.0f64).exp())).abs() < 0.02, "w(tau)/w_inf = {reached}, tau = {tau} s");
    assert_relative_eq!(plant.wheel_speed[0] * g, final_speed * (1.0 - (-6.0f64).exp()), epsilon = 0.01 * final_speed);
}

/// Without friction or input: rest stays rest exactly; straight-line motion keeps its kinetic
/// energy and direction exactly; a spin keeps its energy.
#[test]
fn no_drift_and_energy_conserved() {
    let mut p = default_params().unwrap();
    frictionless_motors(&mut p);
    let mut plant = Plant::new(p.clone());
    for _ in 0..10_000 {
        plant.step(&Input::Torques(SVector::zeros()), &WheelFaults::default(), 5e-5);
    }
    assert_eq!(plant.position.norm(), 0.0);
    assert_eq!(plant.heading, 0.0);
    for twist in [Twist::new(1.2, -0.4, 0.0), Twist::new(0.0, 0.0, 5.0)] {
        let mut plant = Plant::new(p.clone());
        plant.set_body_twist(&twist);
        let e0 = plant.kinetic_energy();
        for _ in 0..20_000 {
            plant.step(&Input::Torques(SVector::zeros()), &WheelFaults::default(), 5e-5);
        }
        assert_relative_eq!(plant.kinetic_energy(), e0, epsilon = 1e-9 * e0);
        if twist.omega == 0.0 {
            assert_relative_eq!(plant.position.x, 1.2, epsilon = 1e-9);
            assert_relative_eq!(plant.position.y, -0.4, epsilon = 1e-9);
        }
    }
}

/// Halving the step converges (first order): successive differences shrink by about 2.
#[test]
fn converges_as_the_step_is_halved() {
    let run_with = |h: f64| {
        let mut plant = Plant::new(default_params().unwrap());
        let v = SVector::<f64, 4>::new(8.0, -8.0, -8.0, 8.0);
        for _ in 0..(0.2 / h).round() as usize {
            plant.step(&Input::Voltages(v), &WheelFaults::default(), h);
        }
        plant.position.x
    };
    let (a, b, c) = (run_with(1e-4), run_with(5e-5), run_with(2.5e-5));
    let (d1, d2) = ((a - b).abs(), (b - c).abs());
    assert!(d2 < d1 && d1 / d2 > 1.5 && d1 / d2 < 3.0, "differences {d1:e}, {d2:e}");
    assert!(d2 < 1e-3 * c.abs());
}

fn short(mut s: Scenario, seconds: f64) -> Scenario {
    s.sim.duration = seconds;
    s
}

/// The same scenario gives bit-identical results.
#[test]
fn deterministic() {
    let mut s = short(Scenario::demo(), 1.0);
    s.faults.push(FaultSpec {
        kind: FaultKind::EncoderNoise,
        wheel: 2,
        start: 0.2,
        end: Some(0.6),
        ticks: 3,
        announce_after: None,
    });
    let a = run(&s, &mut |_| {}).unwrap();
    let b = run(&s, &mut |_| {}).unwrap();
    for ((na, ca), (_, cb)) in a.log.columns().zip(b.log.columns()) {
        assert!(ca.iter().zip(cb).all(|(x, y)| x.to_bits() == y.to_bits()), "column {na} differs");
    }
    assert_eq!(format!("{:?}", a.summary), format!("{:?}", b.summary)); // NaN-aware
}

/// Scenario files: unknown keys rejected with their line; every shipped scenario parses.
#[test]
fn scenario_files() {
    let err = Scenario::from_toml("name = \"x\"\n[robot]\nmass = 2.0\nmas = 3.0\n").unwrap_err().to_string();
    assert!(err.contains("line 4") && err.contains("mas"), "{err}");
    let err = Scenario::from_toml("[robot.layout]\nkind = \"triangle\"\n").unwrap_err().to_string();
    assert!(err.contains("line"), "{err}");
    let n = common::shipped_scenarios().len();
    assert!(n >= 4, "shipped scenarios: {n}");
    // The demo round-trips through TOML.
    let text = toml::to_string(&Scenario::demo()).unwrap();
    assert_eq!(Scenario::from_toml(&text).unwrap(), Scenario::demo());
    // Bad values are errors, not panics.
    let mut s = Scenario::default();
    s.sim.step = 0.0;
    assert!(run(&s, &mut |_| {}).unwrap_err().to_string().contains("sim.step"));
    // Values that would run for ever or ask for the impossible are refused before any step.
    for (set, what) in [
        ((|s: &mut Scenario| s.sim.step = 1e-300) as fn(&mut Scenario), "sim.step"),
        (|s| s.sim.step = 0.5, "sim.step"),
        (|s| s.sim.duration = 1e9, "sim.duration"),
        (|s| s.controller.rate_hz = 1e9, "controller.rate_hz"),
        (|s| s.controller.command_rate_hz = 1e6, "controller.command_rate_hz"),
        (|s| s.sensors.pose.latency = 0.6, "sensors.pose.latency"),
    ] {
        let mut s = Scenario::default();
        set(&mut s);
        let err = run(&s, &mut |_| {}).unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    }
    let mut s = Scenario::default();
    s.faults.push(FaultSpec {
        kind: FaultKind::LiftedWheel,
        wheel: 7,
        start: 0.0,
        end: None,
        ticks: 0,
        announce_after: None,
    });
    assert!(run(&s, &mut |_| {}).unwrap_err().to_string().contains("wheel 7"));
}

/// Dropped and NaN samples never reach the motors, and the run goes on.
#[test]
fn dropped_and_nan_samples() {
    let mut s = short(Scenario::default(), 1.0);
    s.command.segments =
        vec![SegmentSpec { duration: 1.0, vx: 1.0, vy: 0.0, omega: 0.0, frame: omni_core::Frame::Body }];
    s.faults.push(FaultSpec {
        kind: FaultKind::DroppedSample,
        wheel: 0,
        start: 0.3,
        end: Some(0.303),
        ticks: 0,
        announce_after: None,
    });
    s.faults.push(FaultSpec {
        kind: FaultKind::NanSample,
        wheel: 1,
        start: 0.4,
        end: Some(0.402),
        ticks: 0,
        announce_after: None,
    });
    let r = run(&s, &mut |_| {}).unwrap();
    let faults = r.log.column("faults").unwrap();
    let rejected = faults.iter().filter(|f| (**f as u8) & omni_core::Faults::INVALID_SAMPLE.bits() != 0).count();
    assert_eq!(rejected, 5);
    // Only the logged samples themselves hold the NaN.
    for (n, c) in r.log.columns() {
        let may_be_nan = n == "cross_track"
            || n.starts_with("measured_")
            || n.starts_with("pose_meas_")
            || n == "motor_deficit"
            || n == "motor_residual";
        assert!(may_be_nan || c.iter().all(|x| x.is_finite()), "{n}");
    }
    let vx = *r.log.column("vx").unwrap().last().unwrap();
    assert!((vx - 1.0).abs() < 0.02, "vx = {vx}");
}

/// A sensor delay shifts the encoder samples by the delay (they match the true rim speeds of
/// 3 ms earlier, not of now), and the loop stays stable.
#[test]
fn sensor_delay() {
    let mut s = short(Scenario::default(), 1.0);
    s.command.segments =
        vec![SegmentSpec { duration: 1.0, vx: 0.5, vy: 0.0, omega: 0.5, frame: omni_core::Frame::Body }];
    s.controller.sensor_delay = 0.003;
    let late = run(&s, &mut |_| {}).unwrap();
    let end = |r: &omni_sim::RunResult, n: &str| *r.log.column(n).unwrap().last().unwrap();
    assert!((end(&late, "vx") - 0.5).abs() < 0.01 && (end(&late, "omega") - 0.5).abs() < 0.02);
    // During the first 0.2 s (the wheels accelerate): the sample taken at tick k is the
    // mean rim speed of the period that ended `delay` before it, i.e. the period of tick
    // k - 4 (rim speeds are logged at the end of each period, samples at its start).
    let (m, rim) = (late.log.column("measured_0").unwrap(), late.log.column("rim_0").unwrap());
    let mismatch = |shift: usize| -> f64 {
        let n = 200;
        ((shift + 1)..n).map(|k| (m[k] - 0.5 * (rim[k - shift] + rim[k - shift - 1])).powi(2)).sum::<f64>().sqrt()
    };
    // What is left at the right shift is the encoders' quantisation (11.5 mm/s per tick).
    let errors: Vec<f64> = (0..8).map(mismatch).collect();
    let best = (0..8).min_by(|a, b| errors[*a].total_cmp(&errors[*b])).unwrap();
    assert_eq!(best, 4, "{errors:?}");
    assert!(errors[4] < 0.5 * errors[0], "{errors:?}");
}

/// The implicit contact is stable at any friction stiffness: a steady 1 m/s cruise needs
/// only the small forces that overcome rolling friction, at `slip_speed` down to 1e-4 m/s
/// and at the default step as at a step of the controller's period (the explicit contact of
/// 0.1 chattered at 4 N there).
#[test]
fn stiff_friction_is_stable() {
    for (slip_speed, step) in [(1e-4, omni_sim::scenario::DEFAULT_STEP), (1e-4, 1e-3), (1e-2, 1e-3), (1e-3, 1e-3)] {
        let mut s = short(Scenario::default(), 2.0);
        s.floor.slip_speed = slip_speed;
        s.sim.step = step;
        s.command.segments =
            vec![SegmentSpec { duration: 2.0, vx: 1.0, vy: 0.0, omega: 0.0, frame: omni_core::Frame::Body }];
        let r = run(&s, &mut |_| {}).unwrap();
        let t = r.log.column("t").unwrap();
        let cruise: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= 1.0).collect();
        let mut sum = 0.0;
        for k in 0..4 {
            let f = r.log.column(&format!("force_contact_{k}")).unwrap();
            sum += cruise.iter().map(|&i| f[i].abs()).sum::<f64>();
        }
        let mean = sum / (4 * cruise.len()) as f64;
        let vx = r.log.column("vx").unwrap();
        eprintln!(
            "slip_speed {slip_speed:e}, step {step:e}: mean |contact force| {mean:.3} N, vx {:.4}",
            vx[t.len() - 1]
        );
        assert!(mean < 0.2, "slip_speed {slip_speed}, step {step}: mean |force| {mean} N");
        assert!((vx[t.len() - 1] - 1.0).abs() < 0.01);
    }
}

/// The waypoint follower sees the robot only through the pose sensor: its tracking error
/// grows with the sensor's noise and latency (averaged over four seeds of the noise).
#[test]
fn tracking_depends_on_the_pose_sensor() {
    let mut s =
        Scenario::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/motor_failure.toml"))
            .unwrap();
    s.faults.clear();
    s.sim.duration = 6.0;
    let rms = |noise: f64, latency: f64| {
        let mut total = 0.0;
        for seed in 1..=4 {
            let mut s = s.clone();
            s.sim.seed = seed;
            s.sensors.pose.noise_m = noise;
            s.sensors.pose.noise_deg = noise * 250.0;
            s.sensors.pose.latency = latency;
            total += run(&s, &mut |_| {}).unwrap().summary.tracking_rms;
        }
        total / 4.0
    };
    let by_noise: Vec<f64> = [0.0, 0.02, 0.05, 0.1].iter().map(|n| rms(*n, 0.0)).collect();
    let by_latency: Vec<f64> = [0.0, 0.2, 0.3].iter().map(|l| rms(0.0, *l)).collect();
    eprintln!("cross-track RMS by pose noise 0/20/50/100 mm: {by_noise:.4?}; by latency 0/0.2/0.3 s: {by_latency:.4?}");
    assert!(by_noise.windows(2).all(|w| w[1] > w[0]), "{by_noise:?}");
    assert!(by_latency.windows(2).all(|w| w[1] > w[0]), "{by_latency:?}");
    assert!(by_noise[3] > 1.5 * by_noise[0] && by_latency[2] > 2.0 * by_latency[0]);
}

/// A camera 100 ms late (beyond the 48 ticks omni-core's estimator keeps by default) is still
/// fused: the simulated firmware keeps 512 ticks of history, and the scenario is refused when
/// its latency exceeds them. Over the slippery patch the estimate stays within a tenth of
/// wheel odometry's RMS error.
#[test]
fn a_late_camera_is_still_fused() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut s = Scenario::load(&dir.join("slip_patch.toml")).unwrap();
    s.sensors.pose.latency = 0.1;
    let r = run(&s, &mut |_| {}).unwrap();
    let col = |n: &str| r.log.column(n).unwrap();
    let rms = |px: &[f64], py: &[f64]| {
        let (x, y) = (col("x"), col("y"));
        let sum: f64 = (1..x.len()).map(|i| (px[i] - x[i - 1]).powi(2) + (py[i] - y[i - 1]).powi(2)).sum();
        (sum / (x.len() - 1) as f64).sqrt()
    };
    let (est, odo) = (rms(col("est_x"), col("est_y")), rms(col("odo_x"), col("odo_y")));
    assert!(est < 0.1 * odo, "estimate {est} m RMS against wheel odometry {odo} m");
}

/// `tracking_rms` of a twist-profile run is what its label says: the speed error to the
/// controller's limited reference (`ref_vx`, `ref_vy`), not to the raw command, which the
/// acceleration limit only reaches after a ramp. A clean 1 m/s cruise tracks its reference
/// within a few mm/s (0.168 m/s when it was computed against the command); the error to the
/// command is reported beside it. Both recomputed here from the log's columns.
#[test]
fn tracking_is_measured_against_the_limited_reference() {
    let mut s = Scenario::default();
    s.sim.duration = 2.0;
    s.command.segments = vec![omni_sim::scenario::SegmentSpec {
        duration: 2.0,
        vx: 1.0,
        vy: 0.0,
        omega: 0.0,
        frame: omni_core::Frame::Body,
    }];
    let r = run(&s, &mut |_| {}).unwrap();
    let col = |n: &str| r.log.column(n).unwrap();
    let error = |x: &str, y: &str| {
        let (vx, vy, rx, ry) = (col("vx"), col("vy"), col(x), col(y));
        ((0..vx.len()).map(|k| (vx[k] - rx[k]).powi(2) + (vy[k] - ry[k]).powi(2)).sum::<f64>() / vx.len() as f64).sqrt()
    };
    let (to_reference, to_command) = (error("ref_vx", "ref_vy"), error("cmd_vx", "cmd_vy"));
    let summary = &r.summary;
    assert!((summary.tracking_rms - to_reference).abs() < 1e-12, "{} vs {to_reference}", summary.tracking_rms);
    assert!(summary.tracking_rms < 0.01, "{}", summary.tracking_rms);
    let command = summary.command_error_rms.unwrap();
    assert!((command - to_command).abs() < 1e-12 && command > 0.1, "{command} vs {to_command}");
}

/// Values a review found accepted silently are refused, and a scenario file's error says
/// where, as a syntax error does: the line and column of the value, and the dotted field.
#[test]
fn bad_values_are_refused_with_their_line_and_column() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "[command]\nsegment = [{ duration = nan, vx = 1.0 }]\n",
            "line 2, column 25: command.segment[0].duration",
            "NaN",
        ),
        (
            "[command]\nsegment = [\n  { duration = 1.0 },\n  { duration = -1.0 },\n]\n",
            "line 4, column 16: command.segment[1].duration",
            "-1",
        ),
        ("[command]\nsegment = [{ duration = 1.0, vx = nan }]\n", "line 2, column 35: command.segment[0].vx", "NaN"),
        ("[command]\nwaypoint = [{ x = nan, y = 0.0 }]\n", "line 2, column 19: command.waypoint[0].x", "NaN"),
        ("[command]\nwaypoint = [{ x = 1.0, y = 0.0 }]\nspeed = -1.0\n", "line 3, column 9: command.speed", "-1"),
        (
            "[floor]\n[[floor.patch]]\nx_min = 0.7\nx_max = 0.4\ny_min = -0.2\ny_max = 0.2\nmu = 0.1\n",
            "line 4, column 9: floor.patch[0].x_max",
            "x_min",
        ),
        (
            "[robot]\nwheel_inertia = 0.0\n[motor]\nrotor_inertia = 0.0\n",
            "line 2, column 17: robot.wheel_inertia",
            "1e-9",
        ),
        // Errors that named a dotted field but no line now have the line too.
        ("[sim]\nduration = 1.0\nstep = 0.5\n", "line 3, column 8: sim.step", "0.01"),
        (
            "[[fault]]\nkind = \"lifted_wheel\"\nwheel = 0\nstart = 1.0\n\n[[fault]]\nkind = \"motor_failure\"\nwheel = 9\nstart = 2.0\n",
            "line 8, column 9: fault[1].wheel",
            "wheel",
        ),
    ];
    for (text, place, detail) in cases {
        let err = Scenario::from_toml(text).unwrap_err().to_string();
        assert!(err.contains(place) && err.contains(detail), "{text:?}: {err:?} does not say {place:?} and {detail:?}");
    }
    // The same scenario built in code (no text) is refused too, naming the field.
    let mut s = Scenario::default();
    s.command.speed = -1.0;
    s.command.waypoints = vec![omni_sim::scenario::WaypointSpec { x: 1.0, y: 0.0, heading_deg: 0.0 }];
    assert!(run(&s, &mut |_| {}).unwrap_err().to_string().contains("command.speed"));
    // Every shipped scenario still loads.
    assert!(!common::shipped_scenarios().is_empty());
}
