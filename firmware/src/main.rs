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
use omni_core::controller::LoadTransfer;
#[cfg(feature = "planner-timing")]
use omni_core::envelope::{DEFAULT_MARGIN, DEFAULT_SPEED_MARGIN, MotionEnvelope};
use omni_core::nalgebra::Vector4;
#[cfg(feature = "planner-timing")]
use omni_core::planner::{PlanError, Planner, State};
use omni_core::presets::{COM_HEIGHT, MU as PRESET_MU, small_size_controller, small_size_robot};
use omni_core::{
    Acceleration, AllocationMode, Command, ControlMode, Controller, Faults, Frame, Layout, Measurements, Robot, Twist,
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

/// A configuration the firmware program times.
struct Timed {
    name: &'static str,
    mode: ControlMode,
    allocation: AllocationMode,
    load_transfer: bool,
    frame: Frame,
    /// Motor 1 failed from the start.
    failed_motor: bool,
    /// Without the motor monitor (to show what it costs).
    no_monitor: bool,
    /// Hard commands instead of the one gentle command: see `HARD_COMMANDS`.
    hard: bool,
    /// Motor 1 stops pushing in the plant at 0.8 s, undeclared: the motor monitor must find it.
    motor_dies: bool,
    /// Issue 8's budget, instructions per step: the largest mean, or the largest maximum
    /// (over every step, the one that declares a motor failed included), this configuration
    /// may take (the program fails above it).
    budget: Option<Budget>,
}

const DEFAULT: Timed = Timed {
    name: "",
    mode: ControlMode::Decoupled,
    allocation: AllocationMode::LeastEnergy,
    load_transfer: false,
    frame: Frame::Body,
    failed_motor: false,
    no_monitor: false,
    hard: false,
    motor_dies: false,
    budget: None,
};

#[derive(Clone, Copy)]
enum Budget {
    Mean(u32),
    Max(u32),
}

/// The hard commands, 0.5 s each (body frame, or turned into the field frame like the gentle
/// one), then the gentle one for the last 0.5 s: beyond the robot's speed and turn limits
/// (desaturated), reversals and fast turns that keep the least-peak allocation and the limits
/// at work.
const HARD_COMMANDS: [Twist<f32>; 5] = [
    Twist { vx: 2.5, vy: -1.0, omega: 6.0 },
    Twist { vx: -2.0, vy: 2.0, omega: -8.0 },
    Twist { vx: 0.0, vy: 3.0, omega: 0.5 },
    Twist { vx: 1.0, vy: 1.0, omega: -10.0 },
    Twist { vx: -3.0, vy: 0.0, omega: 3.0 },
];

/// What one timed loop measured.
struct Timing {
    /// SysTick ticks per step: mean and maximum (the maximum without the step that declared
    /// a motor failed, which is `declaring`).
    mean: f32,
    max: u32,
    declaring: Option<u32>,
    /// Bytes of stack the deepest painted step used.
    stack: u32,
    /// The index of the slowest step (the one `max` measured), and of the step that declared
    /// a motor failed.
    slowest: u32,
    declared_at: Option<u32>,
}

/// Bytes below the stack pointer painted before a step.
const PAINT: usize = 16 * 1024;
const PATTERN: u32 = 0x5AA5_C33C;

/// Paints `PAINT` bytes below the current stack pointer, less 256 bytes for this call and
/// the caller's own use before the step; returns the top of the painted region.
#[inline(never)]
fn paint_stack() -> usize {
    let top = cortex_m::register::msp::read() as usize - 256;
    let mut a = top - PAINT;
    while a < top {
        // SAFETY: the region lies in RAM below the live stack (memory.x gives 4 MiB of RAM;
        // the program uses a few KiB of it); nothing else lives there.
        unsafe { core::ptr::write_volatile(a as *mut u32, PATTERN) };
        a += 4;
    }
    top
}

/// The lowest address below `top` that no longer holds the pattern (`top` if none).
fn deepest_write(top: usize) -> usize {
    let mut a = top - PAINT;
    while a < top {
        // SAFETY: the same region, read back.
        if unsafe { core::ptr::read_volatile(a as *const u32) } != PATTERN {
            return a;
        }
        a += 4;
    }
    top
}

/// Runs the control step at 1 kHz for 3 s against an ideal rigid-body plant, checks that
/// the twist reached the command, and returns the ticks per step (mean and maximum) and the
/// stack of the deepest painted step.
fn control_loop(t: &Timed) -> Result<Timing, &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let mut config = small_size_controller(&robot).map_err(|_| "config")?;
    config.mode = t.mode;
    config.allocation = t.allocation;
    if t.load_transfer {
        config.load_transfer = Some(LoadTransfer { mu: PRESET_MU as f32, com_height: COM_HEIGHT as f32 });
    }
    if t.no_monitor {
        config.motor_monitor = None;
    }
    let mut controller = Controller::new(robot.clone(), config).map_err(|_| "controller")?;
    if t.failed_motor && !controller.set_healthy([true, false, true, true]) {
        return Err("not omnidirectional without motor 1");
    }
    // Within reach of every configuration timed, the failed motor's included (the
    // centripetal force of 1 m/s at 2 rad/s saturates the traction of the unloaded wheels
    // once the load transfer is modelled).
    let gentle = Twist::new(0.5f32, 0.25, 1.0);
    let mut command = gentle;
    let dt = 0.001f32;
    let (mut heading, mut vx, mut vy, mut omega) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let (mut total, mut max, mut stack): (u32, u32, u32) = (0, 0, 0);
    let mut declaring = None;
    let mut declared_at = None;
    let mut slowest = 0;
    let steps = profile_steps().unwrap_or(3000);
    for k in 0..steps {
        if t.hard && k % 500 == 0 {
            command = HARD_COMMANDS.get((k / 500) as usize).copied().unwrap_or(gentle);
        }
        let (s, c) = (libm_sin(heading), libm_cos(heading));
        let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
        let m = Measurements { wheel_speeds: robot.layout().wheel_speeds(&body), gyro_rate: None };
        // A field-frame command is the body command turned by the controller's heading
        // estimate: the same motion, so the convergence check is the same.
        let cmd = (k % 20 == 0).then(|| match t.frame {
            Frame::Body => Command::body(command),
            Frame::Field => {
                let h = controller.pose().heading;
                let (hs, hc) = (libm_sin(h), libm_cos(h));
                Command::field(Twist::new(
                    hc * command.vx - hs * command.vy,
                    hs * command.vx + hc * command.vy,
                    command.omega,
                ))
            }
        });
        // The stack is painted before every 100th step (painting costs more than a step).
        let top = (k % 100 == 0).then(paint_stack);
        // The stack pointer at the call: the step's frames lie below it.
        let sp = cortex_m::register::msp::read() as usize;
        if profile_steps().is_some() {
            step_mark();
        }
        let t0 = SYST::get_current();
        let out = controller.step(core::hint::black_box(cmd), core::hint::black_box(&m), dt);
        let ticks = elapsed(t0, SYST::get_current());
        if profile_steps().is_some() {
            step_end_mark();
        }
        if let Some(top) = top {
            stack = stack.max(sp.saturating_sub(deepest_write(top)) as u32);
        }
        total += ticks;
        let out = core::hint::black_box(out);
        if out.status.faults.contains(Faults::MOTOR_FAILED) {
            declaring = Some(ticks);
            declared_at = Some(k);
        } else if ticks > max {
            (max, slowest) = (ticks, k);
        }
        let bad = Faults::INVALID_SAMPLE | Faults::NON_FINITE_OUTPUT | Faults::COMMAND_TIMEOUT;
        if out.brake || out.status.faults.bits() & bad.bits() != 0 {
            return Err("unexpected fault");
        }
        let mut pushed = out.forces;
        if t.motor_dies && k >= 800 {
            pushed[1] = 0.0;
        }
        let a = robot.accelerations(&pushed);
        vx += (c * a.ax - s * a.ay) * dt;
        vy += (s * a.ax + c * a.ay) * dt;
        omega += a.omega_dot * dt;
        heading += omega * dt;
    }
    let (s, c) = (libm_sin(heading), libm_cos(heading));
    let body = Twist::new(c * vx + s * vy, -s * vx + c * vy, omega);
    let err = (body.to_vector() - command.to_vector()).norm();
    hprintln!("control loop ({}): twist after 3 s ({} {} {}), error {}", t.name, body.vx, body.vy, body.omega, err);
    // (After hard commands the last, gentle one may not be reached in its 0.5 s.)
    if err > 0.02 && profile_steps().is_none() && !t.hard {
        return Err("the twist did not converge to the command");
    }
    Ok(Timing { mean: total as f32 / steps as f32, max, declaring, stack, slowest, declared_at })
}

fn libm_sin(x: f32) -> f32 {
    <f32 as omni_core::nalgebra::ComplexField>::sin(x)
}

fn libm_cos(x: f32) -> f32 {
    <f32 as omni_core::nalgebra::ComplexField>::cos(x)
}

/// Steps of one loop to run alone, set at build time by `scripts/profile-m4f` for an
/// execution trace (the other configurations and checks are skipped); `None` normally.
fn profile_steps() -> Option<u32> {
    option_env!("OMNI_PROFILE_STEPS").and_then(|s| s.parse().ok())
}

/// Called before every step of a profile build, and `step_end_mark` after it: the trace's
/// step boundaries (the script finds their addresses with `llvm-nm` and counts only what
/// runs between them, so the loop around the step is left out).
#[inline(never)]
fn step_mark() {
    core::hint::black_box(1);
}

#[inline(never)]
fn step_end_mark() {
    core::hint::black_box(2);
}

/// The configurations the firmware program times, the default first.
fn timed() -> [Timed; 11] {
    [
        Timed { name: "decoupled, least energy", budget: Some(Budget::Mean(2_000)), ..DEFAULT },
        Timed { name: "decoupled, least peak", allocation: AllocationMode::LeastPeak, ..DEFAULT },
        Timed { name: "per-wheel PIDs", mode: ControlMode::PerWheel, ..DEFAULT },
        Timed { name: "load transfer", load_transfer: true, ..DEFAULT },
        Timed {
            name: "least peak, load transfer, field frame",
            allocation: AllocationMode::LeastPeak,
            load_transfer: true,
            frame: Frame::Field,
            budget: Some(Budget::Max(5_000)),
            ..DEFAULT
        },
        Timed { name: "motor 1 failed", failed_motor: true, ..DEFAULT },
        Timed { name: "the default without the motor monitor", no_monitor: true, ..DEFAULT },
        Timed { name: "decoupled, least energy, hard commands", hard: true, ..DEFAULT },
        Timed {
            name: "least peak, load transfer, field frame, hard commands",
            allocation: AllocationMode::LeastPeak,
            load_transfer: true,
            frame: Frame::Field,
            hard: true,
            budget: Some(Budget::Max(5_000)),
            ..DEFAULT
        },
        Timed { name: "decoupled, least energy, motor 1 dies at 0.8 s", motor_dies: true, ..DEFAULT },
        Timed {
            name: "least peak, load transfer, field frame, motor 1 dies at 0.8 s",
            allocation: AllocationMode::LeastPeak,
            load_transfer: true,
            frame: Frame::Field,
            motor_dies: true,
            budget: Some(Budget::Max(5_000)),
            ..DEFAULT
        },
    ]
}

#[cfg(feature = "planner-timing")]
/// What timing the planner measured: SysTick ticks per plan (mean, maximum) without a turn
/// and with the quarter turn, plans made, plans refused (`Infeasible` from a moving start),
/// and the stack of the deepest plan.
struct PlanTiming {
    /// Per kind (from rest without a turn, with the quarter turn; from 1 m/s without, with):
    /// total ticks, the most, plans.
    kinds: [(u64, u32, u32); 4],
    refused: u32,
    stack: u32,
}

#[cfg(feature = "planner-timing")]
/// Issue 21's re-plan on the MCU: `Planner::plan` in f32 for the default robot (its preset
/// controller's motors, traction and wheel-speed limits, the default margins), to goals in
/// 24 directions at 0.2, 1 and 3 m, each without a turn and with a quarter turn, from rest
/// and from 1 m/s forward: 288 plans.
fn planner_timing() -> Result<PlanTiming, &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let config = small_size_controller(&robot).map_err(|_| "config")?;
    let envelope = MotionEnvelope::new(
        &robot,
        &config.motors,
        &config.traction_limits,
        config.limits.max_wheel_speed,
        DEFAULT_MARGIN as f32,
        DEFAULT_SPEED_MARGIN as f32,
    )
    .map_err(|_| "envelope")?;
    let planner = Planner::new(envelope);
    let mut timing = PlanTiming { kinds: [(0, 0, 0); 4], refused: 0, stack: 0 };
    for (moving, start_speed) in [0.0f32, 1.0].into_iter().enumerate() {
        let start = State { vx: start_speed, ..State::at_rest(omni_core::Pose::default()) };
        for k in 0..24 {
            let (s, c) = omni_core::nalgebra::ComplexField::sin_cos(k as f32 * core::f32::consts::PI / 12.0);
            for distance in [0.2f32, 1.0, 3.0] {
                for (kind, turn) in [0.0f32, core::f32::consts::FRAC_PI_2].into_iter().enumerate() {
                    let goal = State::at_rest(omni_core::Pose { x: distance * c, y: distance * s, heading: turn });
                    let top = paint_stack();
                    let t0 = SYST::get_current();
                    let planned = core::hint::black_box(planner.plan(&start, core::hint::black_box(&goal)));
                    let ticks = elapsed(t0, SYST::get_current());
                    timing.stack = timing.stack.max((top - deepest_write(top)) as u32);
                    match planned {
                        Ok(_) => {
                            let slot = timing.kinds.get_mut(2 * moving + kind).ok_or("kind")?;
                            *slot = (slot.0 + u64::from(ticks), slot.1.max(ticks), slot.2 + 1);
                        }
                        Err(PlanError::Infeasible) if start_speed > 0.0 => timing.refused += 1,
                        Err(_) => return Err("a plan from rest failed"),
                    }
                }
            }
        }
    }
    if timing.kinds.iter().any(|k| k.2 == 0) {
        return Err("no plan");
    }
    Ok(timing)
}

#[entry]
fn main() -> ! {
    hprintln!("omni-core on Cortex-M4F (qemu mps2-an386): symmetric robot, phi = 30 deg, R = 0.08 m");
    let mut failures = 0;
    if let Some(mut p) = cortex_m::Peripherals::take() {
        p.SYST.set_clock_source(SystClkSource::Core);
        p.SYST.set_reload(0x00FF_FFFF);
        p.SYST.clear_current();
        p.SYST.enable_counter();
        if let Some(steps) = profile_steps() {
            // `OMNI_PROFILE_CONFIG` names the configuration (the default when unset).
            let name = option_env!("OMNI_PROFILE_CONFIG").unwrap_or("decoupled, least energy");
            let all = timed();
            let Some(t) = all.iter().find(|t| t.name == name) else {
                hprintln!("profile build: no configuration named \"{}\"", name);
                debug::exit(debug::EXIT_FAILURE);
                loop {
                    core::hint::spin_loop();
                }
            };
            let ok = match control_loop(t) {
                Ok(m) => {
                    hprintln!("profile build: {} steps of ({}), slowest step {}", steps, name, m.slowest);
                    if let Some(k) = m.declared_at {
                        hprintln!("profile build: declaring step {}", k);
                    }
                    true
                }
                Err(e) => {
                    hprintln!("profile build: ({}) failed: {}", name, e);
                    false
                }
            };
            debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
        }
        failures += check::<f32>("f32", 1e-5) + check::<f64>("f64", 1e-12);
        let per_tick = instructions_per_tick();
        // The cost of reading SysTick twice, to subtract from every timed step.
        let t0 = SYST::get_current();
        let overhead = elapsed(t0, SYST::get_current()) as f32;
        #[cfg(feature = "planner-timing")]
        {
            match planner_timing() {
                Ok(p) => {
                    let per_plan = |(total, max, plans): (u64, u32, u32)| {
                        (((total as f32 / plans as f32) - overhead) * per_tick, (max as f32 - overhead) * per_tick)
                    };
                    let [rest, rest_turn, moving, moving_turn] = p.kinds.map(per_plan);
                    hprintln!(
                        "re-plan (f32, N = 4, Planner::plan), instructions per plan, mean / max: from rest {} / {} without a turn, {} / {} with a quarter turn; from 1 m/s {} / {} and {} / {}; {} plans ({} refused from 1 m/s), stack {} bytes; Planner<f32, 4> is {} bytes; issue 21's target of 5,000 is enforced on straight plans from rest, recorded for the others",
                        rest.0 as u32,
                        rest.1 as u32,
                        rest_turn.0 as u32,
                        rest_turn.1 as u32,
                        moving.0 as u32,
                        moving.1 as u32,
                        moving_turn.0 as u32,
                        moving_turn.1 as u32,
                        p.kinds.iter().map(|k| k.2).sum::<u32>(),
                        p.refused,
                        p.stack,
                        core::mem::size_of::<Planner<f32, 4>>()
                    );
                    if rest.1 > 5_000.0 {
                        hprintln!(
                            "  FAIL planner: a straight plan from rest took {} instructions (budget 5,000)",
                            rest.1 as u32
                        );
                        failures += 1;
                    }
                }
                Err(e) => {
                    hprintln!("  FAIL planner: {}", e);
                    failures += 1;
                }
            }
            debug::exit(if failures == 0 { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
        }
        hprintln!(
            "SysTick: {} instructions per tick; Controller<f32, 4> is {} bytes",
            per_tick,
            core::mem::size_of::<Controller<f32, 4>>()
        );
        for t in &timed() {
            match control_loop(t) {
                Ok(m) => {
                    let mean = (m.mean - overhead) * per_tick;
                    let max = (m.max as f32 - overhead) * per_tick;
                    hprintln!(
                        "control step (f32, N = 4, {}): {} instructions per step (mean), max {}, stack {} bytes",
                        t.name,
                        mean as u32,
                        max as u32,
                        m.stack
                    );
                    let declaring = m.declaring.map(|d| (d as f32 - overhead) * per_tick);
                    if let Some(d) = declaring {
                        hprintln!(
                            "  the step that declared the motor failed (and rebuilt the allocation): {} instructions",
                            d as u32
                        );
                    }
                    // A maximum budget holds for every step, the declaring one included.
                    let worst = declaring.map_or(max, |d| max.max(d));
                    let over = match t.budget {
                        Some(Budget::Mean(b)) => (mean > b as f32).then_some(("mean", b)),
                        Some(Budget::Max(b)) => (worst > b as f32).then_some(("max", b)),
                        None => None,
                    };
                    if let Some((what, b)) = over {
                        hprintln!("  FAIL control step ({}): {} above its budget of {} instructions", t.name, what, b);
                        failures += 1;
                    }
                }
                Err(e) => {
                    hprintln!("  FAIL control loop ({}): {}", t.name, e);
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
