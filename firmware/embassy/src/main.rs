//! omni-core's control step in a periodic task of the embassy executor, on an emulated
//! Cortex-M4F (QEMU mps2-an386): an embassy-time `Ticker` wakes the task every millisecond;
//! it reads the four wheel encoders (quadrature counters on SPI) and writes the four PWM
//! duty cycles (sign-magnitude H-bridges) through embedded-hal traits, with mock
//! peripherals that drive a simulated robot (`board.rs`). A second task plays the radio and
//! sends a command every 20 ms. After 1.5 s the program checks that the robot's true twist
//! reached the command, prints what it saw and exits through semihosting (status 0 only
//! when every check passed).
#![no_std]
#![no_main]

mod board;
mod time_driver;

use core::cell::Cell;
use core::panic::PanicInfo;

use cortex_m_semihosting::{debug, hprintln};
use critical_section::Mutex;
use embassy_executor::Spawner;
use embassy_time::{Duration, Instant, Ticker, Timer};
use embedded_hal::digital::OutputPin;
use embedded_hal::pwm::SetDutyCycle;
use embedded_hal::spi::SpiDevice;
use omni_core::nalgebra::Vector4;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{Command, Controller, Faults, Measurements, Twist};

use crate::board::{HBridge, Ls7366};

/// The commanded twist: forward 1 m/s, left 0.5 m/s, turning 2 rad/s.
const COMMAND: Twist<f32> = Twist::new(1.0, 0.5, 2.0);
/// Control ticks to run (1 kHz).
const TICKS: u32 = 1500;

/// The latest command from the radio task, taken by the control task.
static RADIO: Mutex<Cell<Option<Command<f32>>>> = Mutex::new(Cell::new(None));

#[embassy_executor::main]
async fn main(spawner: Spawner) {
    hprintln!("omni-core in an embassy task (qemu mps2-an386): 1 kHz Ticker, SPI encoders, PWM H-bridges");
    let Some(p) = cortex_m::Peripherals::take() else { return finish(1) };
    time_driver::init(p.SYST);
    let Ok(robot) = small_size_robot::<f32>() else { return finish(1) };
    let Ok(config) = small_size_controller(&robot) else { return finish(1) };
    let Ok(controller) = Controller::new(robot.clone(), config) else { return finish(1) };
    let (counters, bridges) = board::init(robot, config.motors);
    let encoders = counters.map(Ls7366::new);
    let drives = bridges.map(|(pwm, dir)| HBridge::new(pwm, dir));
    match (radio(), control(controller, encoders, drives)) {
        (Ok(r), Ok(c)) => {
            spawner.spawn(r);
            spawner.spawn(c);
        }
        _ => finish(1),
    }
}

/// The radio: a new command every 20 ms.
#[embassy_executor::task]
async fn radio() {
    loop {
        critical_section::with(|cs| RADIO.borrow(cs).set(Some(Command::body(COMMAND))));
        Timer::after(Duration::from_millis(20)).await;
    }
}

/// The control loop: every millisecond, encoders in, omni-core's step, duty cycles out.
#[embassy_executor::task]
async fn control(
    mut controller: Controller<f32, 4>,
    mut encoders: [Ls7366<board::MockCounter>; 4],
    mut drives: [HBridge<board::MockPwm, board::MockDirection>; 4],
) {
    finish(run(&mut controller, &mut encoders, &mut drives).await);
}

/// Runs the loop for [`TICKS`] ticks; returns the number of failed checks.
async fn run<S: SpiDevice, P: SetDutyCycle, D: OutputPin>(
    controller: &mut Controller<f32, 4>,
    encoders: &mut [Ls7366<S>; 4],
    drives: &mut [HBridge<P, D>; 4],
) -> u32 {
    let motors = controller.config().motors;
    let mut last = [0i32; 4];
    for (l, e) in last.iter_mut().zip(encoders.iter_mut()) {
        match e.count() {
            Ok(c) => *l = c,
            Err(_) => return 1,
        }
    }
    let mut ticker = Ticker::every(Duration::from_millis(1));
    let mut previous = Instant::now();
    let (mut late, mut faulted) = (0u32, 0u32);
    for _ in 0..TICKS {
        ticker.next().await;
        let now = Instant::now();
        let dt = (now - previous).as_micros() as f32 * 1e-6;
        previous = now;
        if dt > 0.0015 || dt <= 0.0 {
            // A tick that came late, or the ticker catching up in the same millisecond:
            // counted as a failure of the example (never happens under -icount).
            late += 1;
            if dt <= 0.0 {
                continue;
            }
        }
        let mut speeds = Vector4::zeros();
        for (k, e) in encoders.iter_mut().enumerate() {
            let Ok(count) = e.count() else { return 1 };
            speeds[k] = motors[k].wheel_speed_from_ticks(count.wrapping_sub(last[k]), dt);
            last[k] = count;
        }
        let command = critical_section::with(|cs| RADIO.borrow(cs).take());
        let out = controller.step(command, &Measurements { wheel_speeds: speeds, gyro_rate: None }, dt);
        if out.brake || out.status.faults.contains(Faults::COMMAND_TIMEOUT) {
            faulted += 1;
        }
        for (drive, duty) in drives.iter_mut().zip(out.duty.iter()) {
            if drive.set(*duty).is_err() {
                return 1;
            }
        }
    }
    for drive in drives.iter_mut() {
        let _stopped = drive.set(0.0);
    }
    let estimate = controller.pose();
    let Some(truth) = board::true_twist() else { return 1 };
    let err = (truth.to_vector() - COMMAND.to_vector()).norm();
    hprintln!(
        "after {} ticks ({} ms): true twist ({} {} {}), error {}; odometry ({} {} {}); {} late ticks, {} faulted",
        TICKS,
        Instant::now().as_millis(),
        truth.vx,
        truth.vy,
        truth.omega,
        err,
        estimate.x,
        estimate.y,
        estimate.heading,
        late,
        faulted
    );
    let mut failures = 0;
    if err > 0.05 {
        hprintln!("  FAIL the twist did not reach the command");
        failures += 1;
    }
    if late > 0 || faulted > 0 {
        hprintln!("  FAIL late or faulted ticks");
        failures += 1;
    }
    failures
}

/// Exits QEMU: status 0 when `failures` is zero.
fn finish(failures: u32) {
    if failures == 0 {
        hprintln!("all checks passed");
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("{} checks FAILED", failures);
        debug::exit(debug::EXIT_FAILURE);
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
