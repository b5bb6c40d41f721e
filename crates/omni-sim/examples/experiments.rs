//! Reproduces the paper's experiments on the simulator and writes the figures of
//! docs/EXPERIMENTS.md (`cargo run --release -p omni-sim --example experiments -- docs/figures`).

use omni_sim::experiments::{critical_torque, deviation_from_line, failed_motor_acceleration, fig10, odometry_errors};
use omni_sim::figures::{Series, line_chart};
use omni_sim::{Scenario, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/figures".into()));
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;

    // Fig. 10.
    println!("## Fig. 10: constant torque by adjusting the voltage (V0 = 0.8 V, below the slip limit)");
    let mut curves = Vec::new();
    for (label, interval) in [
        ("never adjusted", None),
        ("every 100 ms", Some(0.1)),
        ("every 20 ms", Some(0.02)),
        ("every 5 ms", Some(0.005)),
        ("every 1 ms", Some(0.001)),
    ] {
        let c = fig10(0.8, interval, 0.6)?;
        println!(
            "{label:>15}: speed after 0.6 s {:7.1} rad/s, deviation from a straight line {:5.1} %",
            c.last().map_or(0.0, |p| p.1),
            100.0 * deviation_from_line(&c)
        );
        curves.push((label, c));
    }
    let xs: Vec<Vec<f64>> = curves.iter().map(|(_, c)| c.iter().map(|p| p.0).collect()).collect();
    let ys: Vec<Vec<f64>> = curves.iter().map(|(_, c)| c.iter().map(|p| p.1).collect()).collect();
    let series: Vec<Series> =
        curves.iter().enumerate().map(|(k, (l, _))| Series { label: (*l).into(), x: &xs[k], y: &ys[k] }).collect();
    line_chart(
        &out.join("fig10.svg"),
        "Fig. 10: motor speed, voltage V0 + E re-computed at intervals",
        "t (s)",
        "motor speed (rad/s)",
        &series,
        false,
    )?;

    // Section 7.
    println!("\n## Section 7: critical torque, phi = 75 deg, pattern (1,-1,-1,1)");
    let ratios: Vec<f64> = (0..=14).map(|k| 0.5 + 0.05 * k as f64).collect();
    let mut slips = Vec::new();
    for r in &ratios {
        let (slip, v) = critical_torque(75.0, *r);
        println!("force {:.2} mu N: largest slip {:.3} m/s, forward speed after 0.3 s {:.3} m/s", r, slip, v);
        slips.push(slip);
    }
    line_chart(
        &out.join("critical_torque.svg"),
        "Section 7: largest wheel slip vs rim force (phi = 75 deg)",
        "rim force / (mu m g / 4)",
        "slip speed (m/s)",
        &[Series { label: "largest slip speed after 0.3 s".into(), x: &ratios, y: &slips }],
        false,
    )?;

    // Section 9.
    println!("\n## Section 9: slip detection and odometry");
    for path in ["scenarios/demo.toml", "scenarios/slip_patch.toml", "scenarios/six_wheels.toml"] {
        let s = Scenario::load(std::path::Path::new(path))?;
        let r = run(&s, &mut |_| {})?;
        let m = &r.summary;
        println!(
            "{path}: {} slip events, {} detected (mean latency {:.1} ms), {} false alarms",
            m.slip_events, m.slip_detected, m.detection_latency_mean_ms, m.false_alarms
        );
        if path.ends_with("slip_patch.toml") {
            omni_sim::figures::run_figures(&r.log, &out.join("slip_patch")).or_else(|_| {
                std::fs::create_dir_all(out.join("slip_patch")).map_err(|e| e.to_string())?;
                omni_sim::figures::run_figures(&r.log, &out.join("slip_patch"))
            })?;
            let (subsets, projected) = odometry_errors::<4>(&s)?;
            println!(
                "odometry final position error: three wheels (wheel 0, 1, 2, 3 left out) {:.3}, {:.3}, {:.3}, {:.3} m; projection D+ m {projected:.3} m",
                subsets[0], subsets[1], subsets[2], subsets[3]
            );
        }
    }
    let mut clean = Scenario::demo();
    clean.floor.patches.clear();
    clean.faults.clear();
    let r = run(&clean, &mut |_| {})?;
    println!(
        "clean square (no patch, no fault): {} slip events, {} false alarms",
        r.summary.slip_events, r.summary.false_alarms
    );

    // Section 8: the no-slip voltage step and wheel lift.
    println!("\n## Section 8: the largest no-slip voltage step, and wheel lift");
    let mut stiff = Scenario::default();
    stiff.floor.slip_speed = 1e-4;
    println!("held robot: {:.3} V", omni_sim::experiments::no_slip_step_held(&stiff, 0.01, 0.3)?);
    for h in [0.04, 0.08, 0.12] {
        stiff.robot.com_height = h;
        let v = omni_sim::experiments::no_slip_step_driving(&stiff, 0.01, 0.5)?;
        println!("driving, centre of mass {h} m high: {v:.3} V");
    }
    for h in [0.04, 0.06, 0.08, 0.10, 0.12] {
        let mut s = Scenario::default();
        s.robot.com_height = h;
        let (a, wheel) = omni_sim::experiments::wheel_lift(&s, 0.0, 1.0, 3.0)?;
        match wheel {
            Some(k) => println!("centre of mass {h} m high: wheel {k} lifts at {a:.3} m/s^2"),
            None => println!("centre of mass {h} m high: no wheel lifts, the grip runs out at {a:.3} m/s^2"),
        }
    }

    // Section 10.
    println!("\n## Section 10: the correction in the loop (split-friction start, mu 0.3 / 0.8, 2 m/s^2)");
    use omni_sim::experiments::{SplitLoop, split_friction_start};
    for control in [
        SplitLoop::Raw,
        SplitLoop::Corrected,
        SplitLoop::Firmware(omni_core::ControlMode::PerWheel),
        SplitLoop::Firmware(omni_core::ControlMode::Decoupled),
    ] {
        let r = split_friction_start(control, 0.3, 2.0)?;
        println!(
            "{control:?}: heading {:.2} deg, {:.1} mm off the line, slip {:.1} mJ, peak slip {:.2} cm/s",
            r.heading_deg,
            r.lateral * 1e3,
            r.slip_energy * 1e3,
            r.peak_slip * 1e2
        );
    }

    // Section 11.
    println!("\n## Section 11: driving on without motor 0 (the paper's motor 1)");
    let (all, without) = failed_motor_acceleration()?;
    println!(
        "forward acceleration at the traction limit: 4 motors {all:.2} m/s^2, motor 0 failed {without:.2} m/s^2 (ratio {:.2})",
        without / all
    );
    let s = Scenario::load(std::path::Path::new("scenarios/motor_failure.toml"))?;
    let r = run(&s, &mut |_| {})?;
    println!(
        "square with motor 0 failing at 1 s: cross-track RMS {:.4} m, max {:.4} m, final position error {:.4} m, {}",
        r.summary.tracking_rms,
        r.summary.tracking_max,
        r.summary.final_position_error_m,
        if r.summary.omnidirectional { "omnidirectional" } else { "degraded" }
    );
    std::fs::create_dir_all(out.join("motor_failure")).map_err(|e| e.to_string())?;
    omni_sim::figures::run_figures(&r.log, &out.join("motor_failure"))?;
    let d = run(&Scenario::demo(), &mut |_| {})?;
    std::fs::create_dir_all(out.join("demo")).map_err(|e| e.to_string())?;
    omni_sim::figures::run_figures(&d.log, &out.join("demo"))?;
    Ok(())
}
