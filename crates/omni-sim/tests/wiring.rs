//! The wiring self-test in the loop of the real plant: every single swap of two wheels, swap
//! of two motor cables, swap of two encoder cables, inverted motor, inverted encoder (and
//! both) is found and named in
//! every layout preset (three, four, mecanum and six wheels), and correct wiring is reported
//! as such, with the default sensor noise and with parameter mismatch.

use omni_sim::scenario::{LayoutSpec, MismatchSpec, WiringSpec};
use omni_sim::{Scenario, run};

fn presets() -> Vec<(&'static str, LayoutSpec)> {
    vec![
        ("kiwi", LayoutSpec::Regular { wheels: 3, radius: 0.09, offset_deg: 60.0 }),
        ("symmetric", LayoutSpec::Symmetric4 { phi_deg: 30.0, radius: 0.08 }),
        ("mecanum", LayoutSpec::Mecanum { half_length: 0.12, half_width: 0.1 }),
        ("six", LayoutSpec::Regular { wheels: 6, radius: 0.12, offset_deg: 30.0 }),
    ]
}

fn verdict(layout: &LayoutSpec, wiring: WiringSpec, mismatch: MismatchSpec) -> (String, f64) {
    let mut s = Scenario::default();
    s.robot.layout = layout.clone();
    s.robot.wiring = wiring;
    s.robot.mismatch = mismatch;
    s.command.self_test = true;
    let n = omni_sim::model::wheel_count(layout);
    s.sim.duration = 0.6 * n as f64 + 0.05;
    let r = run(&s, &mut |_| {}).unwrap();
    (r.summary.wiring.expect("the self-test ran"), r.summary.wiring_margin.unwrap())
}

fn faults(n: usize) -> Vec<(WiringSpec, String)> {
    let mut out = Vec::new();
    for k in 0..n {
        out.push((WiringSpec { inverted_motors: vec![k], ..WiringSpec::default() }, format!("InvertedMotor({k})")));
        out.push((WiringSpec { inverted_encoders: vec![k], ..WiringSpec::default() }, format!("InvertedEncoder({k})")));
        out.push((
            WiringSpec { inverted_motors: vec![k], inverted_encoders: vec![k], ..WiringSpec::default() },
            format!("InvertedMotorAndEncoder({k})"),
        ));
        for j in k + 1..n {
            out.push((
                WiringSpec { swapped_wheels: Some([k, j]), ..WiringSpec::default() },
                format!("SwappedWheels({k}, {j})"),
            ));
            out.push((
                WiringSpec { swapped_motors: Some([k, j]), ..WiringSpec::default() },
                format!("SwappedMotors({k}, {j})"),
            ));
            out.push((
                WiringSpec { swapped_encoders: Some([k, j]), ..WiringSpec::default() },
                format!("SwappedEncoders({k}, {j})"),
            ));
        }
    }
    out
}

#[test]
fn every_single_wiring_fault_is_found_and_named() {
    let mut worst_margin = f64::INFINITY;
    let mut cases = 0;
    for (name, layout) in presets() {
        let n = omni_sim::model::wheel_count(&layout);
        for (wiring, want) in faults(n) {
            let (got, margin) = verdict(&layout, wiring, MismatchSpec::default());
            assert!(got.starts_with(&format!("{want} ")), "{name}: {want} reported as {got}");
            worst_margin = worst_margin.min(margin);
            cases += 1;
        }
    }
    eprintln!("{cases} wiring faults, every one named; smallest margin {worst_margin:.3}");
    assert!(worst_margin > 1.9, "{worst_margin}");
}

#[test]
fn correct_wiring_is_reported_consistent_with_noise_and_mismatch() {
    let mismatches = [
        MismatchSpec::default(),
        MismatchSpec { mass: 0.1, motor_constant: -0.05, resistance: 0.1, ..MismatchSpec::default() },
    ];
    for (name, layout) in presets() {
        let n = omni_sim::model::wheel_count(&layout);
        for (i, base) in mismatches.iter().enumerate() {
            let mut m = base.clone();
            if i == 1 {
                m.wheel_radius = (0..n).map(|k| if k % 2 == 0 { 0.03 } else { -0.03 }).collect();
                m.drive_angle_deg = (0..n).map(|k| if k % 3 == 0 { 2.0 } else { -1.0 }).collect();
            }
            let (got, margin) = verdict(&layout, WiringSpec::default(), m);
            assert!(got.starts_with("Consistent "), "{name}, mismatch {i}: {got}");
            eprintln!("{name}, mismatch {i}: {got}, margin {margin:.1}");
        }
    }
}

/// Without the pose sensor the symmetric robot's own sensors cannot tell swapping wheels 0
/// and 3 from swapping 1 and 2 (their wheel speeds and gyro readings are identical): the test
/// says so with a margin near 1 rather than guessing with confidence. Every inversion is
/// still found.
#[test]
fn without_the_pose_sensor_a_symmetric_swap_is_reported_ambiguous() {
    let layout = LayoutSpec::Symmetric4 { phi_deg: 30.0, radius: 0.08 };
    let blind = |wiring: WiringSpec| {
        let mut s = Scenario::default();
        s.robot.layout = layout.clone();
        s.robot.wiring = wiring;
        s.sensors.pose.enabled = false;
        s.command.self_test = true;
        s.sim.duration = 2.45;
        let r = run(&s, &mut |_| {}).unwrap();
        (r.summary.wiring.unwrap(), r.summary.wiring_margin.unwrap())
    };
    let (got, margin) = blind(WiringSpec { swapped_wheels: Some([0, 3]), ..WiringSpec::default() });
    assert!(got.contains("SwappedWheels(0, 3)") && got.contains("SwappedWheels(1, 2)"), "{got}");
    assert!(margin < 1.2, "{got}: margin {margin}");
    for k in 0..4 {
        let (got, margin) = blind(WiringSpec { inverted_motors: vec![k], ..WiringSpec::default() });
        assert!(got.starts_with(&format!("InvertedMotor({k}) ")) && margin > 1.5, "{got} {margin}");
        let (got, margin) = blind(WiringSpec { inverted_encoders: vec![k], ..WiringSpec::default() });
        assert!(got.starts_with(&format!("InvertedEncoder({k}) ")) && margin > 1.5, "{got} {margin}");
    }
}

/// The self-test's analysis from the log (the logged measurements replayed through a fresh
/// `WiringTest`) gives exactly the verdict, misfit and margin the firmware gave in the loop,
/// for correct wiring and a planted fault of every kind, on two layouts.
#[test]
fn the_analysis_of_a_self_test_log_gives_the_firmwares_verdict() {
    let cases = |n: usize| {
        vec![
            WiringSpec::default(),
            WiringSpec { swapped_wheels: Some([0, n - 1]), ..WiringSpec::default() },
            WiringSpec { swapped_motors: Some([1, 2]), ..WiringSpec::default() },
            WiringSpec { swapped_encoders: Some([0, 1]), ..WiringSpec::default() },
            WiringSpec { inverted_motors: vec![n - 1], ..WiringSpec::default() },
            WiringSpec { inverted_encoders: vec![1], ..WiringSpec::default() },
        ]
    };
    let layouts = [presets()[1].clone(), presets()[0].clone()];
    let mut named = 0;
    for (name, layout) in layouts {
        let n = omni_sim::model::wheel_count(&layout);
        for wiring in cases(n) {
            let mut s = Scenario::default();
            s.robot.layout = layout.clone();
            s.robot.wiring = wiring.clone();
            s.command.self_test = true;
            s.sim.duration = 0.6 * n as f64 + 0.05;
            let r = run(&s, &mut |_| {}).unwrap();
            let report = omni_sim::with_wheel_count!(n, N => omni_sim::wiring::analyse_log::<N>(&s, &r.log)).unwrap();
            let (fault, wheels) = omni_sim::wiring::fault_parts(report.verdict);
            let (runner_up, runner_up_wheels) = omni_sim::wiring::fault_parts(report.runner_up);
            let summary = &r.summary;
            assert_eq!(
                summary.wiring.as_deref(),
                Some(omni_sim::wiring::describe(&report).as_str()),
                "{name} {wiring:?}"
            );
            assert_eq!(summary.wiring_fault.as_deref(), Some(fault), "{name} {wiring:?}");
            assert_eq!(summary.wiring_wheels.as_ref(), Some(&wheels), "{name} {wiring:?}");
            assert_eq!(summary.wiring_runner_up.as_deref(), Some(runner_up), "{name} {wiring:?}");
            assert_eq!(summary.wiring_runner_up_wheels.as_ref(), Some(&runner_up_wheels), "{name} {wiring:?}");
            assert_eq!(summary.wiring_misfit, Some(report.misfit), "{name} {wiring:?}");
            assert_eq!(summary.wiring_margin, Some(report.margin), "{name} {wiring:?}");
            named += usize::from(fault != "Consistent");
        }
    }
    assert_eq!(named, 10, "every planted fault is named");
}

/// A log that is not a self-test run, one too short for the test, and one that skips ticks
/// are refused with the field named, never analysed.
#[test]
fn the_analysis_refuses_a_log_that_is_not_a_whole_self_test_run() {
    let demo = Scenario::default();
    let r = run(&demo, &mut |_| {}).unwrap();
    let e = omni_sim::wiring::analyse_log::<4>(&demo, &r.log).unwrap_err();
    assert!(matches!(&e, omni_sim::SimError::Invalid { field, .. } if field == "command.self_test"), "{e}");
    let mut short = Scenario::default();
    short.command.self_test = true;
    short.sim.duration = 1.0;
    let r = run(&short, &mut |_| {}).unwrap();
    assert!(r.summary.wiring.is_none());
    let e = omni_sim::wiring::analyse_log::<4>(&short, &r.log).unwrap_err();
    assert!(e.to_string().contains("ends before the wiring self-test is done"), "{e}");
    let mut sparse = short.clone();
    sparse.sim.log_every = 2;
    sparse.sim.duration = 2.45;
    let r = run(&sparse, &mut |_| {}).unwrap();
    let e = omni_sim::wiring::analyse_log::<4>(&sparse, &r.log).unwrap_err();
    assert!(matches!(&e, omni_sim::SimError::Invalid { field, .. } if field == "sim.log_every"), "{e}");
}
