//! Issue 24 item 8: the commanded wheel forces no longer chatter with the encoders' counts.
//! Every shipped scenario runs through the real plant and its quantised encoders twice: as
//! shipped (omni-core's velocity observer on, the default) and with the observer off (the
//! loops on the least-squares twist of the encoder speeds, as before). The observer predicts
//! with the controller's own model, so only the simulated plant, whose masses, friction and
//! motors are not that model, can say whether it helps.

use omni_sim::{Scenario, run};

mod common;

/// (mean chatter, worst chatter, tracking RMS) of a run.
fn figures(s: &Scenario) -> (f64, f64, f64) {
    let r = run(s, &mut |_| {}).unwrap();
    let m = &r.summary;
    (m.force_chatter_n.unwrap_or(f64::NAN), m.force_chatter_max_n.unwrap_or(f64::NAN), m.tracking_rms)
}

/// `motor_failure.toml` (the case): as shipped (observer time constant 10 ms) the
/// forces change by 0.048 N per tick in cruise (at most 0.50 N), against 0.342 N (at most
/// 1.64 N) without the observer; the cross-track error is 0.3 % larger (0.00992 m RMS
/// against 0.00989 m; asserted within 0.5 %: not quite the "same or better"). Fails
/// on the code before the observer (or with it off), whose chatter is above 0.3 N.
#[test]
fn the_observer_stops_the_force_chatter_of_motor_failure_without_losing_tracking() {
    let (_, shipped) = common::shipped_scenarios().into_iter().find(|(n, _)| n == "motor_failure.toml").unwrap();
    let mut before = shipped.clone();
    before.controller.observer_time_constant = 0.0;
    let (mean, worst, tracking) = figures(&shipped);
    let (mean0, worst0, tracking0) = figures(&before);
    eprintln!("motor_failure: chatter {mean:.4} N (max {worst:.3}), tracking {tracking:.5}");
    eprintln!("  without the observer: chatter {mean0:.4} N (max {worst0:.3}), tracking {tracking0:.5}");
    assert!(mean0 > 0.3, "the old loops chatter: {mean0}");
    assert!(mean < 0.1, "chatter in cruise {mean} N");
    assert!(worst < worst0, "worst {worst} N, {worst0} N before");
    assert!(tracking <= tracking0 * 1.005, "tracking {tracking}, {tracking0} before");
}

/// Every shipped scenario: the chatter in cruise is below 0.1 N and below what it was, and
/// the tracking error is no more than 2.5 % above what it was (measured: at most 2.1 % worse,
/// on `demo.toml`, 0.4 % better on `mecanum.toml`; the table in docs/EXPERIMENTS.md, "Force
/// chatter"). `six_wheels.toml` has no tick in cruise (its
/// wheel 1 slips on its strip for the whole run), so it has no chatter figure.
#[test]
fn every_shipped_scenario_chatters_less_and_tracks_as_well() {
    let mut failures = Vec::new();
    let mut no_cruise = Vec::new();
    for (name, shipped) in common::shipped_scenarios() {
        let mut before = shipped.clone();
        before.controller.observer_time_constant = 0.0;
        let (mean, worst, tracking) = figures(&shipped);
        let (mean0, worst0, tracking0) = figures(&before);
        eprintln!(
            "| `{name}` | {mean0:.3} | {worst0:.2} | {mean:.3} | {worst:.2} | {tracking0:.4} | {tracking:.4} | {:+.1} % |",
            100.0 * (tracking / tracking0 - 1.0)
        );
        if mean.is_nan() && mean0.is_nan() {
            no_cruise.push(name.clone());
        } else if !(mean < 0.1 && mean < mean0) {
            failures.push(name.clone());
        }
        if tracking > tracking0 * 1.025 {
            failures.push(name);
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
    assert_eq!(no_cruise, ["six_wheels.toml"]);
}
