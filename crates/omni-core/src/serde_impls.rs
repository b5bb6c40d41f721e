//! Deserialisation that validates (feature `serde`).
//!
//! A configuration read from flash, a file or a radio packet is input like any other: it is
//! checked on load, so that an out-of-range value (a negative wheel-speed limit, a NaN gain)
//! is a deserialisation error instead of a controller that misbehaves later. Each validated
//! type deserialises into an unchecked twin with the same fields (below), which is turned
//! into the real type by `TryFrom`, calling the type's `validate()`; serialisation is the
//! derived one of the real type, so both sides share one format.
//!
//! [`ControllerConfig`]'s twin holds the unchecked twins of its parts and calls
//! [`ControllerConfig::validate`] once on the whole, so that an error names the field as
//! the configuration does (`"translation.kp"`, the motor's wheel).
//!
//! When a field is added to one of these types, the conversions below stop compiling until
//! it is added to the twin as well.

use nalgebra::SVector;
use serde::Deserialize;

use crate::allocation::AllocationMode;
use crate::controller::{ControlMode, ControllerConfig, LoadTransfer, Plausibility};
use crate::error::Error;
use crate::limits::{MotionLimits, Priority};
use crate::motor::DcMotor;
use crate::motor_monitor::MotorMonitorConfig;
use crate::pid::PidConfig;
use crate::real::Real;
use crate::slip::SlipConfig;

/// An unchecked [`PidConfig`].
#[derive(Deserialize)]
#[serde(rename = "PidConfig")]
pub(crate) struct PidConfigUnchecked<T> {
    kp: T,
    ki: T,
    kd: T,
    derivative_filter: T,
    output_limit: T,
}

impl<T> PidConfigUnchecked<T> {
    fn unchecked(self) -> PidConfig<T> {
        let Self { kp, ki, kd, derivative_filter, output_limit } = self;
        PidConfig { kp, ki, kd, derivative_filter, output_limit }
    }
}

impl<T: Real> TryFrom<PidConfigUnchecked<T>> for PidConfig<T> {
    type Error = Error;
    fn try_from(u: PidConfigUnchecked<T>) -> Result<Self, Error> {
        let c = u.unchecked();
        c.validate()?;
        Ok(c)
    }
}

/// An unchecked [`MotionLimits`].
#[derive(Deserialize)]
#[serde(rename = "MotionLimits")]
pub(crate) struct MotionLimitsUnchecked<T> {
    max_acceleration: T,
    max_angular_acceleration: T,
    max_jerk: Option<T>,
    max_wheel_speed: T,
    priority: Priority,
}

impl<T> MotionLimitsUnchecked<T> {
    fn unchecked(self) -> MotionLimits<T> {
        let Self { max_acceleration, max_angular_acceleration, max_jerk, max_wheel_speed, priority } = self;
        MotionLimits { max_acceleration, max_angular_acceleration, max_jerk, max_wheel_speed, priority }
    }
}

impl<T: Real> TryFrom<MotionLimitsUnchecked<T>> for MotionLimits<T> {
    type Error = Error;
    fn try_from(u: MotionLimitsUnchecked<T>) -> Result<Self, Error> {
        let c = u.unchecked();
        c.validate()?;
        Ok(c)
    }
}

/// An unchecked [`SlipConfig`].
#[derive(Deserialize)]
#[serde(rename = "SlipConfig")]
pub(crate) struct SlipConfigUnchecked<T> {
    noise_floor: T,
    threshold: T,
    debounce_on: u16,
    debounce_off: u16,
    traction_derate: T,
    residual_filter: T,
}

impl<T> SlipConfigUnchecked<T> {
    fn unchecked(self) -> SlipConfig<T> {
        let Self { noise_floor, threshold, debounce_on, debounce_off, traction_derate, residual_filter } = self;
        SlipConfig { noise_floor, threshold, debounce_on, debounce_off, traction_derate, residual_filter }
    }
}

impl<T: Real> TryFrom<SlipConfigUnchecked<T>> for SlipConfig<T> {
    type Error = Error;
    fn try_from(u: SlipConfigUnchecked<T>) -> Result<Self, Error> {
        let c = u.unchecked();
        c.validate()?;
        Ok(c)
    }
}

/// An unchecked [`DcMotor`].
#[derive(Deserialize)]
#[serde(rename = "DcMotor")]
pub(crate) struct DcMotorUnchecked<T> {
    resistance: T,
    torque_constant: T,
    back_emf_constant: T,
    gear_ratio: T,
    efficiency: T,
    supply_voltage: T,
    current_limit: T,
    wheel_radius: T,
    ticks_per_wheel_revolution: T,
    inverted: bool,
}

impl<T> DcMotorUnchecked<T> {
    fn unchecked(self) -> DcMotor<T> {
        let Self {
            resistance,
            torque_constant,
            back_emf_constant,
            gear_ratio,
            efficiency,
            supply_voltage,
            current_limit,
            wheel_radius,
            ticks_per_wheel_revolution,
            inverted,
        } = self;
        DcMotor {
            resistance,
            torque_constant,
            back_emf_constant,
            gear_ratio,
            efficiency,
            supply_voltage,
            current_limit,
            wheel_radius,
            ticks_per_wheel_revolution,
            inverted,
        }
    }
}

impl<T: Real> TryFrom<DcMotorUnchecked<T>> for DcMotor<T> {
    type Error = Error;
    fn try_from(u: DcMotorUnchecked<T>) -> Result<Self, Error> {
        u.unchecked().validate()
    }
}

/// An unchecked [`Plausibility`].
#[derive(Deserialize)]
#[serde(rename = "Plausibility")]
pub(crate) struct PlausibilityUnchecked<T> {
    max_wheel_speed: T,
    max_dt: T,
    max_gyro_rate: T,
}

impl<T> PlausibilityUnchecked<T> {
    fn unchecked(self) -> Plausibility<T> {
        let Self { max_wheel_speed, max_dt, max_gyro_rate } = self;
        Plausibility { max_wheel_speed, max_dt, max_gyro_rate }
    }
}

impl<T: Real> TryFrom<PlausibilityUnchecked<T>> for Plausibility<T> {
    type Error = Error;
    fn try_from(u: PlausibilityUnchecked<T>) -> Result<Self, Error> {
        let c = u.unchecked();
        c.validate()?;
        Ok(c)
    }
}

/// An unchecked [`MotorMonitorConfig`].
#[derive(Deserialize)]
#[serde(rename = "MotorMonitorConfig")]
pub(crate) struct MotorMonitorConfigUnchecked<T> {
    filter: T,
    drift: T,
    min_share: T,
    min_deficit: T,
    max_deficit: T,
    min_signal: T,
    window: T,
    distinct: T,
    max_model_error: T,
    emf_uncertainty: T,
    debounce: u16,
}

impl<T> MotorMonitorConfigUnchecked<T> {
    fn unchecked(self) -> MotorMonitorConfig<T> {
        let Self {
            filter,
            drift,
            min_share,
            min_deficit,
            max_deficit,
            min_signal,
            window,
            distinct,
            max_model_error,
            emf_uncertainty,
            debounce,
        } = self;
        MotorMonitorConfig {
            filter,
            drift,
            min_share,
            min_deficit,
            max_deficit,
            min_signal,
            window,
            distinct,
            max_model_error,
            emf_uncertainty,
            debounce,
        }
    }
}

impl<T: Real> TryFrom<MotorMonitorConfigUnchecked<T>> for MotorMonitorConfig<T> {
    type Error = Error;
    fn try_from(u: MotorMonitorConfigUnchecked<T>) -> Result<Self, Error> {
        let c = u.unchecked();
        c.validate()?;
        Ok(c)
    }
}

/// An unchecked [`ControllerConfig`], its parts unchecked too (checked once, as a whole).
#[derive(Deserialize)]
#[serde(rename = "ControllerConfig", bound(deserialize = "T: Real + Deserialize<'de>"))]
pub(crate) struct ControllerConfigUnchecked<T: Real, const N: usize> {
    mode: ControlMode,
    translation: PidConfigUnchecked<T>,
    rotation: PidConfigUnchecked<T>,
    wheel: PidConfigUnchecked<T>,
    translation_every: u16,
    rotation_every: u16,
    limits: MotionLimitsUnchecked<T>,
    traction_limits: SVector<T, N>,
    load_transfer: Option<LoadTransfer<T>>,
    allocation: AllocationMode,
    #[serde(with = "serde_big_array::BigArray")]
    motors: [DcMotorUnchecked<T>; N],
    slip: SlipConfigUnchecked<T>,
    command_timeout: T,
    gyro_weight: T,
    plausibility: PlausibilityUnchecked<T>,
    motor_monitor: Option<MotorMonitorConfigUnchecked<T>>,
}

impl<T: Real, const N: usize> TryFrom<ControllerConfigUnchecked<T, N>> for ControllerConfig<T, N> {
    type Error = Error;
    fn try_from(u: ControllerConfigUnchecked<T, N>) -> Result<Self, Error> {
        let ControllerConfigUnchecked {
            mode,
            translation,
            rotation,
            wheel,
            translation_every,
            rotation_every,
            limits,
            traction_limits,
            load_transfer,
            allocation,
            motors,
            slip,
            command_timeout,
            gyro_weight,
            plausibility,
            motor_monitor,
        } = u;
        let c = ControllerConfig {
            mode,
            translation: translation.unchecked(),
            rotation: rotation.unchecked(),
            wheel: wheel.unchecked(),
            translation_every,
            rotation_every,
            limits: limits.unchecked(),
            traction_limits,
            load_transfer,
            allocation,
            motors: motors.map(DcMotorUnchecked::unchecked),
            slip: slip.unchecked(),
            command_timeout,
            gyro_weight,
            plausibility: plausibility.unchecked(),
            motor_monitor: motor_monitor.map(MotorMonitorConfigUnchecked::unchecked),
        };
        c.validate()?;
        Ok(c)
    }
}
