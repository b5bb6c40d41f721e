//! Prints the table of docs/EXPERIMENTS.md's section "Every shipped scenario" from fresh runs
//! of `scenarios/*.toml` (`cargo run --release -p omni-sim --example scenario_table`);
//! `crates/omni-sim/tests/scenarios.rs` checks the document against the same runs.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for path in files {
        let r = omni_sim::run(&omni_sim::Scenario::load(&path)?, &mut |_| {})?;
        let s = &r.summary;
        let latency =
            if s.slip_detected == 0 { "-".to_string() } else { format!("{:.1}", s.detection_latency_mean_ms) };
        println!(
            "| `{}` | {} | {} | {} | {latency} | {:.4} | {:.4} | {:.3} |",
            path.file_name().and_then(|n| n.to_str()).unwrap_or("?"),
            s.slip_events,
            s.slip_detected,
            s.false_alarms,
            s.tracking_rms,
            s.final_position_error_m,
            s.peak_force_over_limit
        );
    }
    Ok(())
}
