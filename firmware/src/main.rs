//! omni-core on a Cortex-M4F: wheel speeds, the twist back, and the slip residual for the
//! paper's symmetric robot, in f32 (the FPU's precision) and f64 (soft float). Every result
//! is checked; the program exits through semihosting with status 0 only when all are right.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use omni_core::nalgebra::{RealField, Vector4};
use omni_core::{Acceleration, Layout, Robot, Twist};

/// Runs the checks in scalar `T`; returns the number of failed checks.
fn check<T: RealField + Copy>(name: &str, tol: f64) -> u32 {
    let c = |x: f64| omni_core::nalgebra::convert::<f64, T>(x);
    let mut failures = 0;
    let mut expect = |what: &str, got: T, want: T| {
        let ok = (got - want).abs() <= c(tol) * (T::one() + want.abs());
        if !ok {
            failures += 1;
            hprintln!("  FAIL {}: {} {} (want {})", name, what, got, want);
        }
    };
    let phi = T::pi() / c(6.0);
    let layout = match Layout::<T, 4>::symmetric4(phi, c(0.08)) {
        Ok(l) => l,
        Err(e) => {
            hprintln!("  FAIL {}: {}", name, e);
            return 1;
        }
    };
    // Forward 1 m/s, left 0.5 m/s, turning 2 rad/s.
    let twist = Twist::new(c(1.0), c(0.5), c(2.0));
    let m = layout.wheel_speeds(&twist);
    let (cp, sp) = (phi.cos(), phi.sin());
    let (half, rw) = (c(0.5), c(0.16));
    let want = [cp + half * sp + rw, -cp + half * sp + rw, -cp - half * sp + rw, cp - half * sp + rw];
    for (k, w) in want.iter().enumerate() {
        expect("wheel speed", m[k], *w);
    }
    let back = layout.twist(&m);
    expect("vx", back.vx, c(1.0));
    expect("vy", back.vy, c(0.5));
    expect("omega", back.omega, c(2.0));
    expect("residual of consistent speeds", layout.slip_residual(&m).norm(), T::zero());
    // Wheel 1 slips by 0.2 m/s: residual (v1 - v2 + v3 - v4)/4 (1,-1,1,-1) = 0.05 (1,-1,1,-1).
    let slipping = m + Vector4::new(c(0.2), c(0.0), c(0.0), c(0.0));
    let r = layout.slip_residual(&slipping);
    for (k, w) in [0.05, -0.05, 0.05, -0.05].iter().enumerate() {
        expect("slip residual", r[k], c(*w));
    }
    expect("corrected speeds consistent", layout.slip_residual(&layout.make_consistent(&slipping)).norm(), T::zero());
    // Least-energy forces for 1 m/s^2 forward on the 2.5 kg robot: (M / 4 cos phi)(1,-1,-1,1).
    if let Ok(robot) = Robot::with_alpha(layout, c(2.5), c(0.5)) {
        let f = robot.forces(&Acceleration::new(c(1.0), c(0.0), c(0.0)));
        for (k, s) in [1.0, -1.0, -1.0, 1.0].iter().enumerate() {
            expect("force", f[k], c(*s) * c(2.5) / (c(4.0) * cp));
        }
    } else {
        failures += 1;
    }
    hprintln!(
        "{}: wheel speeds [{} {} {} {}] m/s, twist back ({} {} {}), slip residual of wheel 1 +0.2 m/s: {}",
        name,
        m[0],
        m[1],
        m[2],
        m[3],
        back.vx,
        back.vy,
        back.omega,
        r[0]
    );
    failures
}

#[entry]
fn main() -> ! {
    hprintln!("omni-core on Cortex-M4F (qemu mps2-an386): symmetric robot, phi = 30 deg, R = 0.08 m");
    let failures = check::<f32>("f32", 1e-5) + check::<f64>("f64", 1e-12);
    if failures == 0 {
        hprintln!("all checks passed");
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("{} checks FAILED", failures);
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        core::hint::spin_loop();
    }
}
