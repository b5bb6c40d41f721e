//! The controller finds a failed motor on its own, and never drops a healthy one in the
//! shipped scenarios (omni-core's `MotorMonitor` in the loop of the real plant).

use omni_sim::scenario::FaultKind;
use omni_sim::{Scenario, run};

fn scenarios() -> Vec<(String, Scenario)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut out: Vec<(String, Scenario)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), Scenario::load(&p).unwrap()))
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// The wheels the firmware dropped although their motors worked.
fn healthy_dropped(r: &omni_sim::RunResult, n: usize) -> Vec<usize> {
    (0..n)
        .filter(|&k| {
            let (ok, healthy) =
                (r.log.column(&format!("motor_ok_{k}")).unwrap(), r.log.column(&format!("healthy_{k}")).unwrap());
            ok.iter().zip(healthy).any(|(o, h)| *o > 0.5 && *h < 0.5)
        })
        .collect()
}

#[test]
fn no_healthy_motor_is_dropped_in_any_shipped_scenario() {
    for (name, s) in scenarios() {
        let r = run(&s, &mut |_| {}).unwrap();
        assert!(healthy_dropped(&r, r.summary.wheels).is_empty(), "{name}: a healthy motor was dropped");
    }
}

/// Motor lost while driving the square, never announced: each of the four motors is found
/// and named by the controller itself (measured: 58, 150, 61 and 146 ms for wheels 0 to 3).
#[test]
fn a_lost_motor_is_found_without_being_told() {
    let (_, base) = scenarios().into_iter().find(|(n, _)| n == "motor_failure.toml").unwrap();
    for wheel in 0..4 {
        let mut s = base.clone();
        for f in &mut s.faults {
            if f.kind == FaultKind::MotorFailure {
                f.announce_after = None;
                f.wheel = wheel;
            }
        }
        let r = run(&s, &mut |_| {}).unwrap();
        let after = r.summary.motor_failure_detected_after_ms.unwrap_or(f64::INFINITY);
        eprintln!("motor {wheel} lost at 1 s, found after {after} ms");
        assert!(after <= 160.0, "motor {wheel}: found after {after} ms");
        assert!(healthy_dropped(&r, 4).is_empty(), "motor {wheel}: another was dropped");
        let healthy = r.log.column(&format!("healthy_{wheel}")).unwrap();
        assert!(*healthy.last().unwrap() < 0.5, "motor {wheel} is not marked failed at the end");
        assert!(r.summary.omnidirectional && r.summary.final_position_error_m < 0.02, "{:?}", r.summary);
    }
}
