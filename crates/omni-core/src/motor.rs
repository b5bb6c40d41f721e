//! The brushed DC motor at each wheel: the voltage that gives a wanted force at the
//! measured speed (back-EMF feedforward), and the hardware edge (polarity, encoder ticks).
//!
//! `V = R i + k_e w_m` with current `i = f r_w / (G k_t eta)` and motor speed
//! `w_m = G s / r_w`; the inductance is ignored at control rates (`L/R` is well under a
//! millisecond). Re-computing `V` every tick is the paper's Section 8 (`V1 = V0 + E`) taken
//! to its limit: the torque stays constant as the wheel speeds up.

use crate::error::{Error, in_range, positive};
use crate::real::Real;

/// Parameters of one drive: motor, gearbox, wheel and encoder.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::DcMotorUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct DcMotor<T> {
    /// Terminal resistance, ohm.
    pub resistance: T,
    /// Torque constant, N m / A.
    pub torque_constant: T,
    /// Back-EMF constant, V s / rad (equal to the torque constant in SI units).
    pub back_emf_constant: T,
    /// Gear ratio `G`: motor turns per wheel turn.
    pub gear_ratio: T,
    /// Gearbox efficiency (0, 1].
    pub efficiency: T,
    /// Supply voltage, V: the largest magnitude the driver can apply.
    pub supply_voltage: T,
    /// Current limit, A.
    pub current_limit: T,
    /// Wheel radius, m.
    pub wheel_radius: T,
    /// Encoder ticks per wheel revolution (after the gear).
    pub ticks_per_wheel_revolution: T,
    /// True when the motor is wired so that a positive voltage drives the wheel against its
    /// drive direction. Applied only here, at the edge.
    pub inverted: bool,
}

impl<T: Real> DcMotor<T> {
    /// Checks that every parameter is finite and positive, the efficiency in `(0, 1]`, and
    /// each of a magnitude a drive can have, so that the derived gains stay finite and normal
    /// in `f32` (a wheel radius of 1e-30 m put infinities into the controller's state):
    /// resistance 1e-4 to 1e3 ohm, torque and back-EMF constants 1e-5 to 10, gear ratio 0.01
    /// to 1e4, supply 0.1 to 1e4 V, current limit 1e-3 to 1e4 A, wheel radius 1 mm to 10 m,
    /// 1 to 1e9 encoder ticks per wheel revolution.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`], [`Error::NonFinite`] or [`Error::OutOfRange`] naming the first
    /// parameter out of range (`"motor.efficiency"`).
    pub fn validate(self) -> Result<Self, Error> {
        for (x, what, min, max) in [
            (self.resistance, "motor.resistance", 1e-4, 1e3),
            (self.torque_constant, "motor.torque_constant", 1e-5, 10.0),
            (self.back_emf_constant, "motor.back_emf_constant", 1e-5, 10.0),
            (self.gear_ratio, "motor.gear_ratio", 1e-2, 1e4),
            (self.efficiency, "motor.efficiency", 0.0, 1.0),
            (self.supply_voltage, "motor.supply_voltage", 0.1, 1e4),
            (self.current_limit, "motor.current_limit", 1e-3, 1e4),
            (self.wheel_radius, "motor.wheel_radius", 1e-3, 10.0),
            (self.ticks_per_wheel_revolution, "motor.ticks_per_wheel_revolution", 1.0, 1e9),
        ] {
            positive(x, what)?;
            in_range(x, what, min, max)?;
        }
        Ok(self)
    }

    /// Motor current (A) for a traction force `force` N.
    #[must_use]
    pub fn current_for(&self, force: T) -> T {
        force * self.wheel_radius / (self.gear_ratio * self.torque_constant * self.efficiency)
    }

    /// The voltage equation with its constants folded, for the control loop.
    #[must_use]
    pub fn voltage_model(&self) -> VoltageModel<T> {
        VoltageModel {
            force_gain: self.resistance * self.current_for(T::one()),
            speed_gain: self.back_emf(T::one()),
            supply: self.supply_voltage,
            inverted: self.inverted,
        }
    }

    /// The largest traction force (N) the current limit allows.
    #[must_use]
    pub fn force_limit(&self) -> T {
        self.current_limit * self.gear_ratio * self.torque_constant * self.efficiency / self.wheel_radius
    }

    /// Back-EMF (V) at rim speed `wheel_speed` m/s.
    #[must_use]
    pub fn back_emf(&self, wheel_speed: T) -> T {
        self.back_emf_constant * self.gear_ratio * wheel_speed / self.wheel_radius
    }

    /// The voltage (V, our sign convention) that gives `force` N at `wheel_speed` m/s, clamped
    /// to the supply; the flag says whether the clamp acted.
    #[must_use]
    pub fn voltage_for(&self, force: T, wheel_speed: T) -> (T, bool) {
        self.voltage_model().voltage_for(force, wheel_speed)
    }

    /// Our-convention voltage turned into the voltage for the driver (polarity applied).
    #[must_use]
    pub fn to_hardware(&self, voltage: T) -> T {
        if self.inverted { -voltage } else { voltage }
    }

    /// Rim speed (m/s, our convention) from an encoder count change over `dt` s.
    #[must_use]
    pub fn wheel_speed_from_ticks(&self, delta_ticks: i32, dt: T) -> T {
        let ticks: T = nalgebra::convert(f64::from(delta_ticks));
        let s = ticks / self.ticks_per_wheel_revolution * T::two_pi() * self.wheel_radius / dt;
        if self.inverted { -s } else { s }
    }
}

/// [`DcMotor::voltage_for`] with the constants folded: `V = force_gain f + speed_gain s`,
/// clamped to `[-supply, supply]` (what the control loop evaluates per wheel and tick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoltageModel<T> {
    /// `R r_w / (G k_t eta)`, V/N.
    pub force_gain: T,
    /// `k_e G / r_w`, V s/m.
    pub speed_gain: T,
    /// Supply voltage, V.
    pub supply: T,
    /// The motor's polarity (see [`DcMotor::inverted`]).
    pub inverted: bool,
}

impl<T: Real> VoltageModel<T> {
    /// The voltage (V, our sign convention) for `force` N at `wheel_speed` m/s, clamped to the
    /// supply, and whether the clamp acted.
    #[inline]
    #[must_use]
    pub fn voltage_for(&self, force: T, wheel_speed: T) -> (T, bool) {
        let v = self.force_gain * force + self.speed_gain * wheel_speed;
        let s = self.supply;
        if v > s {
            (s, true)
        } else if v < -s {
            (-s, true)
        } else {
            (v, false)
        }
    }
}

/// The back-EMF constant (V s/rad) of a motor with speed constant `rpm_per_volt` (rpm/V, as
/// datasheets give it): its reciprocal in SI units, `60 / (2 pi K_n)`.
pub fn back_emf_constant(rpm_per_volt: f64) -> f64 {
    60.0 / (rpm_per_volt * core::f64::consts::TAU)
}

/// The inertia (kg) a wheel presents at its rim: wheel plus rotor seen through the gear,
/// `(J_wheel + G^2 J_rotor) / r^2`.
pub fn rim_mass<T: Real>(wheel_inertia: T, rotor_inertia: T, gear_ratio: T, wheel_radius: T) -> T {
    (wheel_inertia + gear_ratio * gear_ratio * rotor_inertia) / (wheel_radius * wheel_radius)
}
