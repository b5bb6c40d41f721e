//! omni-core's control step on a Cortex-M0 without FPU (QEMU `microbit`: nRF51822, 16 KiB
//! RAM), f32 in software floating point. It closes the loop of the default controller
//! around an ideal rigid-body plant in three configurations, checks that the twist reaches
//! the command, and prints the instructions per step, read with SysTick under
//! `qemu-system-arm -icount shift=0` (deterministic; instructions per tick calibrated on a
//! counted loop, as in `firmware/src/main.rs`). It also prints the checksum of
//! `firmware/src/checksum.rs` in f32, which `scripts/test-all` compares with the host's and
//! the Cortex-M4F's. Exits through semihosting with status 0 only when every check passes.
#![no_std]
#![no_main]

// `checksum::run` prints f64 as well, which does not fit; main prints the f32 line itself.
#[allow(dead_code)]
#[path = "../../src/checksum.rs"]
mod checksum;

use core::panic::PanicInfo;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{AllocationMode, Command, ControlMode, Controller, Faults, Measurements, Real, Twist};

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
/// the twist reached the command, and returns the mean and the largest SysTick ticks per step.
fn control_loop(mode: ControlMode, allocation: AllocationMode) -> Result<(f32, u32), &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let mut config = small_size_controller(&robot).map_err(|_| "config")?;
    config.mode = mode;
    config.allocation = allocation;
    let mut controller = Controller::new(robot.clone(), config).map_err(|_| "controller")?;
    let command = Twist::new(1.0f32, 0.5, 2.0);
    let dt = 0.001f32;
    let (mut heading, mut vx, mut vy, mut omega) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let (mut ticks, mut worst): (u32, u32) = (0, 0);
    let steps = 3000;
    for k in 0..steps {
        let (s, c) = (heading.real_sin(), heading.real_cos());
        let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
        let m = Measurements { wheel_speeds: robot.layout().wheel_speeds(&body), gyro_rate: None };
        let cmd = (k % 20 == 0).then(|| Command::body(command));
        let t0 = SYST::get_current();
        let out = controller.step(core::hint::black_box(cmd), core::hint::black_box(&m), dt);
        let t = elapsed(t0, SYST::get_current());
        ticks += t;
        worst = worst.max(t);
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
    let (s, c) = (heading.real_sin(), heading.real_cos());
    let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
    let err = (body.to_vector() - command.to_vector()).norm();
    hprintln!("control loop: twist after 3 s ({} {} {}), error {}", body.vx, body.vy, body.omega, err);
    if err > 0.02 {
        return Err("the twist did not converge to the command");
    }
    Ok((ticks as f32 / steps as f32, worst))
}

#[entry]
fn main() -> ! {
    hprintln!("omni-core on Cortex-M0 (qemu microbit, nRF51822, no FPU): the default robot, f32 in software");
    let mut failures = 0;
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
                Ok((mean, worst)) => hprintln!(
                    "control step (f32 soft float, N = 4, {}): {} instructions per step, at most {}",
                    name,
                    ((mean - overhead) * per_tick) as u32,
                    ((worst as f32 - overhead) * per_tick) as u32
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
    // f32 only: an f64 controller does not fit beside it in 16 KiB of RAM.
    hprintln!("checksum f32 {:#010x}", checksum::checksum::<f32>());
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
