//! A fixed computation whose result bits are hashed, to show that omni-core computes the
//! same numbers, bit for bit, on the host (x86-64, with `std` and nalgebra's `std` feature,
//! as the simulator builds it) and on no_std targets (the Cortex-M4F with its FPU's square
//! root, the Cortex-M0 in software floating point).
//!
//! It runs omni-core's elementary functions ([`omni_core::Real`]: its own f32 sine and
//! cosine, the rest from libm), builds layouts by the closed-form and the general
//! pseudoinverse, and closes the loop of the preset controller in three configurations
//! around an ideal rigid-body plant, with a slipping wheel, a field-relative command, a gyro
//! and a failed motor, hashing every output.
//!
//! The same file is compiled into the firmware programs (`firmware/`, `firmware/m0/`), which
//! print `checksum f32 0x...` and `checksum f64 0x...`, and into the host example
//! `examples/firmware_checksum.rs`, which prints the same lines; `scripts/test-all` compares
//! them. No expected value is written down, so a change of the controller changes all
//! of them alike and needs no update here.

use omni_core::nalgebra::{self, SVector, Vector4};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{AllocationMode, Command, ControlMode, Controller, Layout, Measurements, Real, Twist, Wheel};

/// FNV-1a (32 bit) over the IEEE bits of the values, widened to f64 (exact for f32). Every
/// NaN hashes alike: x86-64 and ARM make NaNs with different sign bits (`0.0 / 0.0` is
/// `0xffc00000` on one, `0x7fc00000` on the other), which is no difference of a result.
struct Fnv(u32);

impl Fnv {
    fn add<T: Real>(&mut self, x: T) {
        let bits = match nalgebra::try_convert::<T, f64>(x) {
            Some(v) if v.is_nan() => f64::NAN.to_bits(),
            Some(v) => v.to_bits(),
            None => u64::MAX,
        };
        for b in bits.to_le_bytes() {
            self.0 ^= u32::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0193);
        }
    }

    fn add_all<T: Real, const N: usize>(&mut self, v: &SVector<T, N>) {
        for x in v.iter() {
            self.add(*x);
        }
    }

    fn add_twist<T: Real>(&mut self, t: &Twist<T>) {
        self.add(t.vx);
        self.add(t.vy);
        self.add(t.omega);
    }
}

/// The checksum of the whole computation in scalar `T`.
pub fn checksum<T: Real>() -> u32 {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let mut h = Fnv(0x811c_9dc5);
    // The elementary functions in T's own precision, and the square root.
    for k in 0..96 {
        let x = c(f64::from(k) * 0.37 - 17.0);
        h.add(x.real_sin());
        h.add(x.real_cos());
        h.add(x.real_tan());
        h.add(x.real_atan2(c(1.3)));
        h.add((x / c(20.0)).real_acos());
        h.add(x.abs().real_sqrt());
    }
    // Layouts: closed-form D+ (asymmetric four wheels), the general 3x3 inverse (mecanum,
    // five radial wheels, arbitrary wheels) and the kernel basis.
    if let Ok(l) = Layout::<T, 4>::asymmetric4(c(0.5), c(0.8), c(0.09)) {
        l.velocity_coupling_pinv().iter().for_each(|x| h.add(*x));
    }
    if let Ok(l) = Layout::<T, 4>::mecanum(c(0.2), c(0.15)) {
        l.velocity_coupling_pinv().iter().for_each(|x| h.add(*x));
    }
    if let Ok(l) = Layout::<T, 5>::regular(c(0.1), c(0.3)) {
        l.velocity_coupling_pinv().iter().for_each(|x| h.add(*x));
        if let Some(k) = l.kernel_vector(1) {
            h.add_all(&k);
        }
    }
    let w = |x: f64, y: f64, a: f64, g: f64| Wheel::new(c(x), c(y), c(a), c(g));
    if let Ok(l) = Layout::from_wheels([w(0.1, 0.0, 1.6, 0.1), w(-0.05, 0.09, 3.7, 0.0), w(-0.05, -0.08, 5.8, -0.2)]) {
        l.velocity_coupling_pinv().iter().for_each(|x| h.add(*x));
    }
    // The control step, closed around a rigid-body plant.
    for (mode, allocation) in [
        (ControlMode::Decoupled, AllocationMode::LeastEnergy),
        (ControlMode::Decoupled, AllocationMode::LeastPeak),
        (ControlMode::PerWheel, AllocationMode::LeastEnergy),
    ] {
        match control_loop::<T>(mode, allocation, &mut h) {
            Ok(()) => {}
            Err(()) => h.add(c(-1.0)),
        }
    }
    h.0
}

/// 600 steps at 1 kHz with a gyro: body commands, field commands from step 300, none from
/// step 480 (the timeout stops the robot), a slipping wheel from step 200, motor 3 failed
/// from step 400.
fn control_loop<T: Real>(mode: ControlMode, allocation: AllocationMode, h: &mut Fnv) -> Result<(), ()> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let robot = small_size_robot::<T>().map_err(|_| ())?;
    let mut config = small_size_controller(&robot).map_err(|_| ())?;
    config.mode = mode;
    config.allocation = allocation;
    config.gyro_weight = c(0.5);
    let mut controller = Controller::new(robot.clone(), config).map_err(|_| ())?;
    let dt = c(0.001);
    let (mut heading, mut vx, mut vy, mut omega) = (T::zero(), T::zero(), T::zero(), T::zero());
    for k in 0..600u32 {
        let (s, co) = (heading.real_sin(), heading.real_cos());
        let body = Twist::new(co * vx + s * vy, -s * vx + co * vy, omega);
        let mut speeds = robot.layout().wheel_speeds(&body);
        if k >= 200 {
            speeds += Vector4::new(c(0.08), T::zero(), T::zero(), T::zero());
        }
        let m = Measurements { wheel_speeds: speeds, gyro_rate: Some(omega) };
        let cmd = if k % 20 != 0 || k >= 480 {
            None
        } else if k < 300 {
            Some(Command::body(Twist::new(c(1.0), c(0.5), c(2.0))))
        } else {
            Some(Command::field(Twist::new(c(-0.5), c(0.8), c(-1.0))))
        };
        if k == 400 {
            h.add(if controller.set_healthy([true, true, false, true]) { T::one() } else { T::zero() });
        }
        let out = controller.step(cmd, &m, dt);
        h.add_all(&out.forces);
        h.add_all(&out.voltages);
        h.add_all(&out.duty);
        h.add_twist(&out.status.estimate);
        h.add_twist(&out.status.reference);
        h.add(out.status.pose.x);
        h.add(out.status.pose.y);
        h.add(out.status.pose.heading);
        h.add(out.status.slip.level);
        h.add(c(f64::from(out.status.faults.bits())));
        let a = robot.accelerations(&out.forces);
        vx += (co * a.ax - s * a.ay) * dt;
        vy += (s * a.ax + co * a.ay) * dt;
        omega += a.omega_dot * dt;
        heading += omega * dt;
    }
    Ok(())
}

/// Prints both checksums (firmware only); always succeeds: the comparison with the host is
/// made by `scripts/test-all`. Returns the number of failed checks (0).
#[cfg(target_os = "none")]
pub fn run() -> u32 {
    cortex_m_semihosting::hprintln!("checksum f32 {:#010x}", checksum::<f32>());
    cortex_m_semihosting::hprintln!("checksum f64 {:#010x}", checksum::<f64>());
    0
}
