//! Simulated seconds per wall-clock second of a scenario (default: the demo), logging
//! included, best of five runs on one core: `cargo run --release -p omni-sim --example speed [SCENARIO]`.

use std::time::Instant;

fn main() -> Result<(), omni_sim::SimError> {
    let s = match std::env::args().nth(1) {
        Some(p) => omni_sim::Scenario::load(std::path::Path::new(&p))?,
        None => omni_sim::Scenario::demo(),
    };
    let mut best = f64::INFINITY;
    let mut rows = 0;
    for _ in 0..5 {
        let t0 = Instant::now();
        let r = omni_sim::run(&s, &mut |_| {})?;
        best = best.min(t0.elapsed().as_secs_f64());
        rows = r.log.len();
    }
    println!(
        "{}: {:.1} s simulated in {:.4} s: {:.0} simulated seconds per wall-clock second ({rows} log rows)",
        s.name,
        s.sim.duration,
        best,
        s.sim.duration / best
    );
    Ok(())
}
