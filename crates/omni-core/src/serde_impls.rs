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
//!
//! `[DcMotor<T>; N]` for any `N` (serde implements arrays up to 32 elements only) goes
//! through [`serialize_array`] and [`deserialize_array`] below, a tuple of `N` elements as
//! serde writes arrays. They are written here rather than taken from serde-big-array,
//! whose deserialiser unwraps an `Option` and uses `unsafe`: these have neither, so a
//! firmware that loads its configuration keeps no panic path from them.

use core::fmt;
use core::marker::PhantomData;

use nalgebra::SVector;
use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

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
#[derive(Deserialize, Clone, Copy)]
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
    #[serde(deserialize_with = "deserialize_array")]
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

/// Serialises an array of any length as a tuple (as serde does up to 32 elements).
pub(crate) fn serialize_array<S: Serializer, X: Serialize, const N: usize>(
    array: &[X; N],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut tuple = serializer.serialize_tuple(N)?;
    for x in array {
        tuple.serialize_element(x)?;
    }
    tuple.end()
}

/// Deserialises what [`serialize_array`] wrote: exactly `N` elements.
pub(crate) fn deserialize_array<'de, D: Deserializer<'de>, X: Deserialize<'de> + Copy, const N: usize>(
    deserializer: D,
) -> Result<[X; N], D::Error> {
    struct ArrayVisitor<X, const N: usize>(PhantomData<X>);

    impl<'de, X: Deserialize<'de> + Copy, const N: usize> Visitor<'de> for ArrayVisitor<X, N> {
        type Value = [X; N];

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "an array of {N} elements")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[X; N], A::Error> {
            let mut read = [None; N];
            for (k, slot) in read.iter_mut().enumerate() {
                *slot = Some(seq.next_element()?.ok_or_else(|| de::Error::invalid_length(k, &self))?);
            }
            // Every slot is filled now (the loop returned otherwise).
            let Some(Some(first)) = read.first().copied() else {
                return Err(de::Error::invalid_length(0, &self));
            };
            let mut array = [first; N];
            for (x, r) in array.iter_mut().zip(read) {
                if let Some(r) = r {
                    *x = r;
                }
            }
            Ok(array)
        }
    }

    deserializer.deserialize_tuple(N, ArrayVisitor::<X, N>(PhantomData))
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct Long {
        #[serde(serialize_with = "serialize_array", deserialize_with = "deserialize_array")]
        values: [u16; 40],
    }

    #[test]
    fn arrays_longer_than_32_round_trip_and_a_wrong_length_is_refused() {
        let long = Long { values: core::array::from_fn(|k| k as u16 * 3) };
        let json = serde_json::to_string(&long).unwrap();
        assert_eq!(serde_json::from_str::<Long>(&json).unwrap(), long);
        let bytes = postcard::to_allocvec(&long).unwrap();
        assert_eq!(postcard::from_bytes::<Long>(&bytes).unwrap(), long);
        let short = json.replace(",117]", "]");
        let err = serde_json::from_str::<Long>(&short).unwrap_err().to_string();
        assert!(err.contains("invalid length 39, expected an array of 40 elements"), "{err}");
    }
}
