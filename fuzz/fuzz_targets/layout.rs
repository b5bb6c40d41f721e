//! Layout construction from arbitrary numbers (any of the constructors, 3, 4 and 6 wheels):
//! never a panic; a layout that is built has finite matrices, and its per-sample functions
//! give finite results for finite, bounded inputs.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use omni_core::nalgebra::SVector;
use omni_core::{Layout, Robot, Twist, Wheel};

#[derive(Arbitrary, Debug)]
struct Input {
    kind: u8,
    numbers: [f64; 24],
    twist: [f32; 3],
}

/// The per-sample functions of a layout that was accepted.
fn check<const N: usize>(layout: Layout<f64, N>, numbers: &[f64; 24], twist: [f32; 3]) {
    assert!(layout.velocity_coupling().iter().all(|x| x.is_finite()));
    assert!(layout.velocity_coupling_pinv().iter().all(|x| x.is_finite()));
    // Bounded inputs: |v| up to 100 m/s, wheel speeds up to 100 m/s.
    let bounded = |x: f32| if x.is_finite() { f64::from(x).clamp(-100.0, 100.0) } else { 0.0 };
    let t = Twist::new(bounded(twist[0]), bounded(twist[1]), bounded(twist[2]));
    let m = layout.wheel_speeds(&t);
    assert!(m.iter().all(|x| x.is_finite()), "{layout:?} {t:?} -> {m:?}");
    let back = layout.twist(&m);
    assert!(back.vx.is_finite() && back.vy.is_finite() && back.omega.is_finite());
    let speeds = SVector::<f64, N>::from_fn(|k, _| bounded(numbers[k % 24] as f32));
    assert!(layout.slip_residual(&speeds).iter().all(|x| x.is_finite()));
    assert!(layout.make_consistent(&speeds).iter().all(|x| x.is_finite()));
    if let Ok(robot) = Robot::with_alpha(layout, numbers[20], numbers[21]) {
        let f = robot.forces(&omni_core::Acceleration::new(t.vx, t.vy, t.omega));
        assert!(f.iter().all(|x| x.is_finite()), "{f:?}");
    }
}

fn radial<const N: usize>(n: &[f64; 24], twist: [f32; 3]) {
    let a: [f64; N] = core::array::from_fn(|k| n[k]);
    let d: [f64; N] = core::array::from_fn(|k| n[6 + k]);
    let r: [f64; N] = core::array::from_fn(|k| n[12 + k]);
    if let Ok(l) = Layout::<f64, N>::radial(a, d, r) {
        check(l, n, twist);
    }
    let wheels: [Wheel<f64>; N] = core::array::from_fn(|k| Wheel::new(n[k], n[6 + k], n[12 + k], n[18 + k % 6]));
    if let Ok(l) = Layout::<f64, N>::from_wheels(wheels) {
        check(l, n, twist);
    }
}

fuzz_target!(|input: Input| {
    let n = &input.numbers;
    match input.kind % 6 {
        0 => radial::<3>(n, input.twist),
        1 => radial::<4>(n, input.twist),
        2 => radial::<6>(n, input.twist),
        3 => {
            if let Ok(l) = Layout::<f64, 4>::symmetric4(n[0], n[1]) {
                check(l, n, input.twist);
            }
            if let Ok(l) = Layout::<f64, 4>::asymmetric4(n[0], n[2], n[1]) {
                check(l, n, input.twist);
            }
        }
        4 => {
            if let Ok(l) = Layout::<f64, 4>::mecanum(n[0], n[1]) {
                check(l, n, input.twist);
            }
        }
        _ => {
            if let Ok(l) = Layout::<f64, 3>::regular(n[0], n[1]) {
                check(l, n, input.twist);
            }
            if let Ok(l) = Layout::<f64, 6>::regular(n[0], n[1]) {
                check(l, n, input.twist);
            }
        }
    }
});
