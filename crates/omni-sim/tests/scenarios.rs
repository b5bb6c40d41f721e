//! Every shipped scenario's figures as docs/EXPERIMENTS.md states them ("Every shipped
//! scenario"): the table is read from the document and each row checked against a fresh run,
//! so the document cannot drift from the code. Counts exactly, the rest within 1 %
//! (plus half a unit of the last printed digit).

use omni_sim::{Scenario, run};

mod common;

fn close(got: f64, text: &str) -> bool {
    let want: f64 = text.parse().unwrap();
    let decimals = text.split('.').nth(1).map_or(0, str::len) as i32;
    (got - want).abs() <= 0.01 * want.abs() + 0.5 * 10f64.powi(-decimals)
}

#[test]
fn every_shipped_scenario_gives_the_documented_figures() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(root.join("docs/EXPERIMENTS.md")).unwrap();
    let section = doc.split("## Every shipped scenario").nth(1).expect("the section").split("\n## ").next().unwrap();
    let rows: Vec<Vec<&str>> = section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), common::shipped_scenarios().len(), "one row per shipped scenario");
    for row in rows {
        let file = row[0].trim_matches('`');
        let r = run(&Scenario::load(&root.join("scenarios").join(file)).unwrap(), &mut |_| {}).unwrap();
        let s = &r.summary;
        let got = format!(
            "{} slip events, {} detected, {} false alarms, latency {:?}, tracking {}, final {}, peak {}",
            s.slip_events,
            s.slip_detected,
            s.false_alarms,
            s.detection_latency_mean_ms,
            s.tracking_rms,
            s.final_position_error_m,
            s.peak_force_over_limit
        );
        assert_eq!(s.slip_events.to_string(), row[1], "{file}: {got}");
        assert_eq!(s.slip_detected.to_string(), row[2], "{file}: {got}");
        assert_eq!(s.false_alarms.to_string(), row[3], "{file}: {got}");
        if row[4] == "-" {
            assert_eq!(s.slip_detected, 0, "{file}: {got}");
        } else {
            assert!(close(s.detection_latency_mean_ms, row[4]), "{file}: {got}");
        }
        assert!(close(s.tracking_rms, row[5]), "{file}: {got}");
        assert!(close(s.final_position_error_m, row[6]), "{file}: {got}");
        assert!(close(s.peak_force_over_limit, row[7]), "{file}: {got}");
    }
}
