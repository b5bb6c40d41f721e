//! The robot's hardware as the firmware sees it, through embedded-hal traits: four
//! quadrature counters read over SPI (an LS7366R per wheel: command `0x60`, then the
//! 32-bit count, big-endian) and four sign-magnitude H-bridges (a PWM channel for the
//! magnitude, a GPIO for the direction). The drivers (`Ls7366`, `HBridge`) are generic over
//! the traits, as on a real board; the implementations here (`MockCounter`, `MockPwm`,
//! `MockDirection`) stand in for the emulated board's missing peripherals and drive a
//! simulated robot: the four DC motors of the preset (back-EMF and current limit) on the
//! preset's rigid body, advanced to the present each time a counter is read.

use core::cell::RefCell;
use core::convert::Infallible;

use critical_section::Mutex;
use embassy_time::Instant;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::pwm::{self, SetDutyCycle};
use embedded_hal::spi::{self, Operation, SpiDevice};
use omni_core::nalgebra::Vector4;
use omni_core::{DcMotor, Robot, Twist};

/// The LS7366R's "read CNTR" instruction.
const READ_CNTR: u8 = 0x60;

/// A quadrature counter on SPI (LS7366R, 4-byte counter mode).
pub struct Ls7366<S> {
    spi: S,
}

impl<S: SpiDevice> Ls7366<S> {
    /// The counter on `spi`.
    pub fn new(spi: S) -> Self {
        Self { spi }
    }

    /// The signed count (it wraps; differences of two readings are what matter).
    pub fn count(&mut self) -> Result<i32, S::Error> {
        let mut bytes = [0u8; 4];
        self.spi.transaction(&mut [Operation::Write(&[READ_CNTR]), Operation::Read(&mut bytes)])?;
        Ok(i32::from_be_bytes(bytes))
    }
}

/// A sign-magnitude H-bridge: PWM duty for the magnitude, a pin for the direction.
pub struct HBridge<P, D> {
    pwm: P,
    direction: D,
}

/// An error of either half of the bridge.
#[derive(Debug)]
pub enum BridgeError<P, D> {
    /// The PWM channel failed.
    Pwm(P),
    /// The direction pin failed.
    Direction(D),
}

impl<P: SetDutyCycle, D: OutputPin> HBridge<P, D> {
    /// The bridge on a PWM channel and a direction pin.
    pub fn new(pwm: P, direction: D) -> Self {
        Self { pwm, direction }
    }

    /// Applies a duty cycle in `[-1, 1]` (omni-core's `Output::duty`, polarity applied).
    pub fn set(&mut self, duty: f32) -> Result<(), BridgeError<P::Error, D::Error>> {
        if duty < 0.0 {
            self.direction.set_low().map_err(BridgeError::Direction)?;
        } else {
            self.direction.set_high().map_err(BridgeError::Direction)?;
        }
        let max = self.pwm.max_duty_cycle();
        let magnitude = (duty.abs().min(1.0) * f32::from(max)) as u16;
        self.pwm.set_duty_cycle(magnitude).map_err(BridgeError::Pwm)
    }
}

/// The simulated robot behind the mock peripherals.
struct Plant {
    robot: Robot<f32, 4>,
    motors: [DcMotor<f32>; 4],
    /// Body-frame twist.
    twist: Twist<f32>,
    /// Encoder counts, kept fractional; the counters report them rounded down.
    counts: [f32; 4],
    /// What the bridges apply: duty magnitude (0..=PWM_MAX) and direction.
    duty: [u16; 4],
    forward: [bool; 4],
    /// The plant's time, ms.
    time_ms: u64,
}

/// The PWM timer's top count (e.g. 20 kHz from a 20 MHz timer clock).
pub const PWM_MAX: u16 = 1000;

static PLANT: Mutex<RefCell<Option<Plant>>> = Mutex::new(RefCell::new(None));

/// Integration substeps per millisecond.
const SUBSTEPS: u32 = 4;

impl Plant {
    /// Advances to `now_ms` at the voltages the bridges apply.
    fn advance_to(&mut self, now_ms: u64) {
        let h = 0.001 / SUBSTEPS as f32;
        while self.time_ms < now_ms {
            for _ in 0..SUBSTEPS {
                let speeds = self.robot.layout().wheel_speeds(&self.twist);
                let mut forces = Vector4::zeros();
                for k in 0..4 {
                    let m = &self.motors[k];
                    let sign = if self.forward[k] { 1.0 } else { -1.0 };
                    let volts = m.to_hardware(sign * f32::from(self.duty[k]) / f32::from(PWM_MAX) * m.supply_voltage);
                    let current =
                        ((volts - m.back_emf(speeds[k])) / m.resistance).clamp(-m.current_limit, m.current_limit);
                    forces[k] = current / m.current_for(1.0);
                    self.counts[k] += m.to_hardware(speeds[k]) * h / (core::f32::consts::TAU * m.wheel_radius)
                        * m.ticks_per_wheel_revolution;
                }
                // Body-frame dynamics: d/dt (vx, vy) = a + (omega vy, -omega vx).
                let a = self.robot.accelerations(&forces);
                let t = self.twist;
                self.twist = Twist::new(
                    t.vx + (a.ax + t.omega * t.vy) * h,
                    t.vy + (a.ay - t.omega * t.vx) * h,
                    t.omega + a.omega_dot * h,
                );
            }
            self.time_ms += 1;
        }
    }
}

/// Puts the simulated robot at rest and returns the peripherals.
pub fn init(robot: Robot<f32, 4>, motors: [DcMotor<f32>; 4]) -> ([MockCounter; 4], [(MockPwm, MockDirection); 4]) {
    let plant = Plant {
        robot,
        motors,
        twist: Twist::zero(),
        counts: [0.0; 4],
        duty: [0; 4],
        forward: [true; 4],
        time_ms: Instant::now().as_millis(),
    };
    critical_section::with(|cs| PLANT.replace(cs, Some(plant)));
    (
        core::array::from_fn(|wheel| MockCounter { wheel }),
        core::array::from_fn(|wheel| (MockPwm { wheel }, MockDirection { wheel })),
    )
}

/// The simulated robot's true body twist (for the example's final check only).
pub fn true_twist() -> Option<Twist<f32>> {
    critical_section::with(|cs| PLANT.borrow_ref(cs).as_ref().map(|p| p.twist))
}

/// A wheel's LS7366R, answering on the (mock) SPI bus.
pub struct MockCounter {
    wheel: usize,
}

impl spi::ErrorType for MockCounter {
    type Error = Infallible;
}

impl SpiDevice for MockCounter {
    fn transaction(&mut self, operations: &mut [Operation<'_, u8>]) -> Result<(), Infallible> {
        let now = Instant::now().as_millis();
        let count = critical_section::with(|cs| {
            let mut plant = PLANT.borrow_ref_mut(cs);
            plant.as_mut().map_or(0, |p| {
                p.advance_to(now);
                p.counts.get(self.wheel).map_or(0, |c| floor(*c) as i32)
            })
        });
        let mut command = None;
        for op in operations.iter_mut() {
            match op {
                Operation::Write(bytes) => command = bytes.first().copied(),
                Operation::Read(buf) if command == Some(READ_CNTR) => {
                    for (b, v) in buf.iter_mut().zip(count.to_be_bytes()) {
                        *b = v;
                    }
                }
                Operation::Read(buf) => buf.fill(0),
                Operation::Transfer(read, _) => read.fill(0),
                Operation::TransferInPlace(buf) => buf.fill(0),
                Operation::DelayNs(_) => {}
            }
        }
        Ok(())
    }
}

/// `x` rounded down (no libm here).
fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// A wheel's PWM channel.
pub struct MockPwm {
    wheel: usize,
}

impl pwm::ErrorType for MockPwm {
    type Error = Infallible;
}

impl SetDutyCycle for MockPwm {
    fn max_duty_cycle(&self) -> u16 {
        PWM_MAX
    }

    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
        critical_section::with(|cs| {
            if let Some(d) = PLANT.borrow_ref_mut(cs).as_mut().and_then(|p| p.duty.get_mut(self.wheel)) {
                *d = duty.min(PWM_MAX);
            }
        });
        Ok(())
    }
}

/// A wheel's direction pin (high: forward).
pub struct MockDirection {
    wheel: usize,
}

impl digital::ErrorType for MockDirection {
    type Error = Infallible;
}

impl OutputPin for MockDirection {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.set(false);
        Ok(())
    }

    fn set_high(&mut self) -> Result<(), Infallible> {
        self.set(true);
        Ok(())
    }
}

impl MockDirection {
    fn set(&self, forward: bool) {
        critical_section::with(|cs| {
            if let Some(f) = PLANT.borrow_ref_mut(cs).as_mut().and_then(|p| p.forward.get_mut(self.wheel)) {
                *f = forward;
            }
        });
    }
}
