//! The scenario parser on arbitrary text, and the models built from what it accepts: never a
//! panic, an error for anything out of range; a short run (at most 0.02 simulated seconds)
//! of an accepted scenario either fails with an error or gives finite results.
#![no_main]

use libfuzzer_sys::fuzz_target;
use omni_sim::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = core::str::from_utf8(data) else { return };
    let Ok(mut s) = Scenario::from_toml(text) else { return };
    s.sim.duration = s.sim.duration.min(0.02);
    if let Ok(r) = omni_sim::run(&s, &mut |_| {}) {
        for name in ["x", "y", "heading"] {
            if let Some(col) = r.log.column(name) {
                assert!(col.iter().all(|v| v.is_finite()), "{name}");
            }
        }
    }
});
