//! The controller finds a failed motor on its own, and never drops a healthy one in the
//! shipped scenarios (omni-core's `MotorMonitor` in the loop of the real plant).

use omni_sim::scenario::FaultKind;
use omni_sim::{Scenario, run};

mod common;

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
    for (name, s) in common::shipped_scenarios() {
        let r = run(&s, &mut |_| {}).unwrap();
        assert!(healthy_dropped(&r, r.summary.wheels).is_empty(), "{name}: a healthy motor was dropped");
    }
}

/// Motor lost while driving the square, never announced: each of the four motors, lost at
/// each of eight moments of the run (accelerating, cruising, in a corner), is found and
/// named by the controller itself, no other motor is dropped, and the robot still reaches
/// the end of the square. Measured (ms, motors 0 to 3 by row, loss at 0.5, 1, 1.5, 2, 2.5,
/// 3, 4, 5 s by column):
///
/// ```text
/// 112  56  94 380 125  86 102 550
/// 130 152  71 313  88 103  52 292
/// 128  62  96 386 123  74 103 509
/// 136 147  86 320  91  88  52 292
/// ```
///
/// 13 of 32 within 100 ms, 10 more within 150 ms, median 108 ms, worst 550 ms (with the
/// velocity observer of issue 24 item 8; without it 14 and 10 more, median 107.5 ms). The monitor gets the
/// raw measured twist, not the observer's, which leans on the same model the monitor checks. The slow
/// ones are losses while the robot cruises: the motor is then asked for a fraction of a
/// newton, within what a 5 % error of the back-EMF constant hides, and an encoder cannot
/// tell an idle motor from a dead one; it is found once it has to push, and when it pushes
/// nearly alone only once the others' share of the motion shows (a blocked robot would look
/// the same).
#[test]
fn a_lost_motor_is_found_without_being_told() {
    let (_, base) = common::shipped_scenarios().into_iter().find(|(n, _)| n == "motor_failure.toml").unwrap();
    let starts = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0];
    let mut latencies = Vec::new();
    for wheel in 0..4 {
        for start in starts {
            let mut s = base.clone();
            for f in &mut s.faults {
                if f.kind == FaultKind::MotorFailure {
                    f.announce_after = None;
                    f.wheel = wheel;
                    f.start = start;
                }
            }
            let r = run(&s, &mut |_| {}).unwrap();
            let after = r.summary.motor_failure_detected_after_ms.unwrap_or(f64::INFINITY);
            latencies.push(after);
            let case = format!("motor {wheel} lost at {start} s, found after {after} ms");
            assert!(after <= 560.0, "{case}");
            assert!(healthy_dropped(&r, 4).is_empty(), "{case}: another motor was dropped");
            let healthy = r.log.column(&format!("healthy_{wheel}")).unwrap();
            assert!(*healthy.last().unwrap() < 0.5, "{case}: not marked failed at the end");
            assert!(r.summary.final_position_error_m < 0.02, "{case}: {:?}", r.summary);
        }
    }
    let within = latencies.iter().filter(|&&t| t <= 100.0).count();
    let within_150 = latencies.iter().filter(|&&t| t <= 150.0).count();
    let mut sorted = latencies.clone();
    sorted.sort_by(f64::total_cmp);
    let median = 0.5 * (sorted[15] + sorted[16]);
    let worst = sorted[31];
    eprintln!(
        "motor loss found after (ms): {latencies:?}; {within} of 32 within 100 ms, {within_150} within 150, median {median}, worst {worst}"
    );
    assert!(within >= 13 && within_150 >= 23, "{within} of 32 within 100 ms, {within_150} within 150 ms");
    assert!(median <= 108.0, "median {median} ms");
}

/// An encoder counter 16 bits wide wraps every 65,536 ticks (16 motor revolutions, 0.75 m of
/// the default wheel): the firmware's modular difference hides it completely, so a run with
/// 16-bit counters is bit-identical to one with counters that never wrap. An 8-bit counter
/// aliases once more than 127 ticks pass in a period (above 1.47 m/s at 1 kHz), and the run
/// then differs: the model does wrap.
#[test]
fn an_encoder_counter_wrapping_around_changes_nothing() {
    let mut s = Scenario::default();
    s.sim.duration = 3.0;
    s.faults.clear();
    s.floor.patches.clear();
    s.command.waypoints.clear();
    s.command.segments = vec![omni_sim::scenario::SegmentSpec {
        duration: 3.0,
        vx: 2.0,
        vy: 0.0,
        omega: 0.0,
        frame: omni_core::Frame::Body,
    }];
    let with_bits = |bits: u32| {
        let mut s = s.clone();
        s.motor.encoder_counter_bits = bits;
        run(&s, &mut |_| {}).unwrap()
    };
    let (wide, narrow, tiny) = (with_bits(64), with_bits(16), with_bits(8));
    let bits = |c: &[f64]| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (name, col) in wide.log.columns() {
        let other = narrow.log.column(name).unwrap();
        assert_eq!(bits(col), bits(other), "column {name} differs with 16-bit counters");
    }
    let (a, b) = (wide.log.column("x").unwrap(), tiny.log.column("x").unwrap());
    assert!(a.iter().zip(b).any(|(p, q)| (p - q).abs() > 1e-3), "8-bit counters should alias at 2 m/s");
    assert!(wide.log.column("vx").unwrap().iter().any(|v| *v > 1.9), "the run should reach 2 m/s");
}

/// The slip monitor's false alarms under encoder noise on every wheel (uniform, up to `n`
/// ticks per sample on top of the quantisation), on the demo's square without its patch and
/// its motor failure. Measured: 0, 0, 37, 102 and 14 false alarms at 0, 1, 2, 4 and 8 ticks
/// (at 8 the flag stays on, so there are fewer separate alarms), and no healthy motor
/// dropped at any level. The default slip settings are tuned for at most one tick of noise
/// beyond the quantisation; noisier encoders need a higher `slip.noise_floor`.
#[test]
fn encoder_noise_gives_no_false_slip_alarms_up_to_one_tick() {
    let mut base = Scenario::demo();
    base.floor.patches.clear();
    base.faults.clear();
    let mut printed = Vec::new();
    for n in [0u32, 1, 2, 4, 8] {
        let mut s = base.clone();
        for wheel in 0..4 {
            s.faults.push(omni_sim::scenario::FaultSpec {
                kind: FaultKind::EncoderNoise,
                wheel,
                start: 0.0,
                end: None,
                ticks: n,
                announce_after: None,
            });
        }
        let r = run(&s, &mut |_| {}).unwrap();
        printed.push((n, r.summary.false_alarms, healthy_dropped(&r, 4).len()));
        assert!(healthy_dropped(&r, 4).is_empty(), "{n} ticks of noise dropped a healthy motor");
        if n <= 1 {
            assert_eq!(r.summary.false_alarms, 0, "{n} ticks of noise: {} false alarms", r.summary.false_alarms);
        }
    }
    eprintln!("encoder noise (ticks): false slip alarms, healthy motors dropped: {printed:?}");
}

/// The motor monitor keeps every healthy motor through hard starts and stops while turning:
/// three rounds of eight directions 45 degrees apart (2.5 s each with a turn alternating in
/// sense, 0.5 s stops between, each round turned by 0.4 rad), at four speed and turn pairs, two starting directions, with
/// the firmware's model exact and 3 % and 2 degrees off per wheel, on the kiwi, the
/// six-wheel and the paper's robot (48 runs). With the monitor's `force_uncertainty` at
/// 0.3 one six-wheel run (0.6 m/s, 2 rad/s, the model off) dropped a healthy motor; the
/// default is 0.35.
#[test]
fn hard_starts_while_turning_drop_no_healthy_motor() {
    use omni_sim::scenario::{LayoutSpec, MismatchSpec, SegmentSpec};
    const RADIUS: [f64; 6] = [0.03, -0.02, 0.01, -0.03, 0.02, -0.01];
    const ANGLE: [f64; 6] = [2.0, -1.5, 0.5, -2.0, 1.0, -0.5];
    let layouts = [
        (LayoutSpec::Regular { wheels: 3, radius: 0.09, offset_deg: 60.0 }, 3),
        (LayoutSpec::Regular { wheels: 6, radius: 0.12, offset_deg: 30.0 }, 6),
        (Scenario::default().robot.layout, 4),
    ];
    let mut dropped = Vec::new();
    for (layout, n) in &layouts {
        for (speed, turn) in [(0.8, 1.0), (1.0, 1.5), (0.6, 2.0), (1.2, 0.5)] {
            for phase in [0.0, 0.2] {
                for mismatch in [false, true] {
                    let mut s = Scenario::default();
                    s.robot.layout = layout.clone();
                    if mismatch {
                        s.robot.mismatch = MismatchSpec {
                            wheel_radius: RADIUS[..*n].to_vec(),
                            drive_angle_deg: ANGLE[..*n].to_vec(),
                            ..MismatchSpec::default()
                        };
                    }
                    s.command.waypoints.clear();
                    s.command.segments = (0..24)
                        .flat_map(|k| {
                            let round = k / 8;
                            let a = f64::from(k) * std::f64::consts::FRAC_PI_4 + f64::from(round) * 0.4 + phase;
                            let sense = if k % 2 == round % 2 { 1.0 } else { -1.0 };
                            let frame = omni_core::Frame::Body;
                            [
                                SegmentSpec {
                                    duration: 2.5,
                                    vx: speed * a.cos(),
                                    vy: speed * a.sin(),
                                    omega: turn * sense,
                                    frame,
                                },
                                SegmentSpec { duration: 0.5, vx: 0.0, vy: 0.0, omega: 0.0, frame },
                            ]
                        })
                        .collect();
                    s.sim.duration = 72.0;
                    s.faults.clear();
                    s.floor.patches.clear();
                    let r = run(&s, &mut |_| {}).unwrap();
                    for k in healthy_dropped(&r, *n) {
                        dropped.push((*n, speed, turn, phase, mismatch, k));
                    }
                }
            }
        }
    }
    assert!(dropped.is_empty(), "healthy motors dropped (wheels, speed, turn, phase, mismatch, motor): {dropped:?}");
}
