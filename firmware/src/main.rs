//! omni-core on a Cortex-M4F: wheel speeds, the twist back, and the slip residual for the
//! paper's symmetric robot, in f32 (the FPU's precision) and f64 (soft float); then the full
//! control step in f32 closing the loop around a small rigid-body plant, timed in
//! instructions with SysTick under `qemu-system-arm -icount shift=0` (deterministic).
//! Every result is checked; the program exits through semihosting with status 0 only when
//! all are right.
#![no_std]
#![no_main]

mod checksum;
mod stored_config;

use core::panic::PanicInfo;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use omni_core::Real;
use omni_core::nalgebra::Vector4;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{
    Acceleration, AllocationMode, Command, ControlMode, Controller, Faults, Layout, Measurements, Robot, Twist,
};

/// Runs the checks in scalar `T`; returns the number of failed checks.
fn check<T: Real>(name: &str, tol: f64) -> u32 {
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

/// SysTick counts down from 2^24 - 1; the ticks elapsed between two readings.
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & 0x00FF_FFFF
}

/// Instructions per SysTick tick, measured on a loop of known length (2 instructions per
/// iteration: `subs` and `bne`), so the result does not depend on QEMU's clock settings.
fn instructions_per_tick() -> f32 {
    const LOOPS: u32 = 200_000;
    let start = SYST::get_current();
    // SAFETY: a register-only countdown loop; touches no memory.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) LOOPS => _, options(nomem, nostack));
    }
    let ticks = elapsed(start, SYST::get_current());
    (2 * LOOPS) as f32 / ticks as f32
}

/// Runs the control step at 1 kHz for 3 s against an ideal rigid-body plant, checks that
/// the twist reached the command, and returns the mean SysTick ticks per step.
fn control_loop(mode: ControlMode, allocation: AllocationMode) -> Result<f32, &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let mut config = small_size_controller(&robot).map_err(|_| "config")?;
    config.mode = mode;
    config.allocation = allocation;
    let mut controller = Controller::new(robot.clone(), config).map_err(|_| "controller")?;
    let command = Twist::new(1.0f32, 0.5, 2.0);
    let dt = 0.001f32;
    let (mut heading, mut vx, mut vy, mut omega) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let mut ticks: u32 = 0;
    let steps = 3000;
    for k in 0..steps {
        let (s, c) = (libm_sin(heading), libm_cos(heading));
        let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
        let m = Measurements { wheel_speeds: robot.layout().wheel_speeds(&body), gyro_rate: None };
        let cmd = (k % 20 == 0).then(|| Command::body(command));
        let t0 = SYST::get_current();
        let out = controller.step(core::hint::black_box(cmd), core::hint::black_box(&m), dt);
        ticks += elapsed(t0, SYST::get_current());
        let out = core::hint::black_box(out);
        let bad = Faults::INVALID_SAMPLE | Faults::NON_FINITE_OUTPUT | Faults::COMMAND_TIMEOUT;
        if out.brake || out.status.faults.bits() & bad.bits() != 0 {
            return Err("unexpected fault");
        }
        let a = robot.accelerations(&out.forces);
        vx += (c * a.ax - s * a.ay) * dt;
        vy += (s * a.ax + c * a.ay) * dt;
        omega += a.omega_dot * dt;
        heading += omega * dt;
    }
    let (s, c) = (libm_sin(heading), libm_cos(heading));
    let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
    let err = (body.to_vector() - command.to_vector()).norm();
    hprintln!("control loop: twist after 3 s ({} {} {}), error {}", body.vx, body.vy, body.omega, err);
    if err > 0.02 {
        return Err("the twist did not converge to the command");
    }
    Ok(ticks as f32 / steps as f32)
}

fn libm_sin(x: f32) -> f32 {
    <f32 as omni_core::nalgebra::ComplexField>::sin(x)
}

fn libm_cos(x: f32) -> f32 {
    <f32 as omni_core::nalgebra::ComplexField>::cos(x)
}

#[entry]
fn main() -> ! {
    hprintln!("omni-core on Cortex-M4F (qemu mps2-an386): symmetric robot, phi = 30 deg, R = 0.08 m");
    let mut failures = check::<f32>("f32", 1e-5) + check::<f64>("f64", 1e-12);
    if let Some(mut p) = cortex_m::Peripherals::take() {
        p.SYST.set_clock_source(SystClkSource::Core);
        p.SYST.set_reload(0x00FF_FFFF);
        p.SYST.clear_current();
        p.SYST.enable_counter();
        let per_tick = instructions_per_tick();
        // The cost of reading SysTick twice, to subtract from every timed step.
        let t0 = SYST::get_current();
        let overhead = elapsed(t0, SYST::get_current()) as f32;
        hprintln!(
            "SysTick: {} instructions per tick; Controller<f32, 4> is {} bytes",
            per_tick,
            core::mem::size_of::<Controller<f32, 4>>()
        );
        for (name, mode, allocation) in [
            ("decoupled, least energy", ControlMode::Decoupled, AllocationMode::LeastEnergy),
            ("decoupled, least peak", ControlMode::Decoupled, AllocationMode::LeastPeak),
            ("per-wheel PIDs", ControlMode::PerWheel, AllocationMode::LeastEnergy),
        ] {
            match control_loop(mode, allocation) {
                Ok(ticks) => hprintln!(
                    "control step (f32, N = 4, {}): {} instructions per step",
                    name,
                    ((ticks - overhead) * per_tick) as u32
                ),
                Err(e) => {
                    hprintln!("  FAIL control loop ({}): {}", name, e);
                    failures += 1;
                }
            }
        }
    } else {
        failures += 1;
    }
    failures += checksum::run() + stored_config::run();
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
