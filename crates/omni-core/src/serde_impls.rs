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
use crate::calibration::CalibrationConfig;
use crate::controller::{ControlMode, ControllerConfig, LoadTransfer, Plausibility};
use crate::error::Error;
use crate::estimation::EstimatorConfig;
use crate::limits::{MotionLimits, Priority};
use crate::motor::DcMotor;
use crate::motor_monitor::MotorMonitorConfig;
use crate::observer::VelocityObserverConfig;
use crate::pid::PidConfig;
use crate::real::Real;
use crate::slip::SlipConfig;
use crate::wiring::WiringTestConfig;

/// Defines the unchecked twin `$twin` of the configuration `$ty` (the same fields, plain
/// `Deserialize`), its field-by-field conversion `unchecked()` and the `TryFrom` that calls
/// `$ty::validate`.
macro_rules! unchecked_twin {
    ($ty:ident, $twin:ident, $name:literal { $($field:ident: $fty:ty),* $(,)? }) => {
        #[doc = concat!("An unchecked [`", stringify!($ty), "`].")]
        #[derive(Deserialize, Clone, Copy)]
        #[serde(rename = $name)]
        pub(crate) struct $twin<T> {
            $($field: $fty),*
        }

        impl<T> $twin<T> {
            #[allow(dead_code)] // used by the twins that contain this one
            fn unchecked(self) -> $ty<T> {
                let Self { $($field),* } = self;
                $ty { $($field),* }
            }
        }

        impl<T: Real> TryFrom<$twin<T>> for $ty<T> {
            type Error = Error;
            fn try_from(u: $twin<T>) -> Result<Self, Error> {
                let c = u.unchecked();
                c.validate()?;
                Ok(c)
            }
        }
    };
}

unchecked_twin!(PidConfig, PidConfigUnchecked, "PidConfig" {
    kp: T,
    ki: T,
    kd: T,
    derivative_filter: T,
    output_limit: T,
});

unchecked_twin!(MotionLimits, MotionLimitsUnchecked, "MotionLimits" {
    max_acceleration: T,
    max_angular_acceleration: T,
    max_jerk: Option<T>,
    max_wheel_speed: T,
    priority: Priority,
});

unchecked_twin!(SlipConfig, SlipConfigUnchecked, "SlipConfig" {
    noise_floor: T,
    threshold: T,
    debounce_on: u16,
    debounce_off: u16,
    traction_derate: T,
    residual_filter: T,
});

unchecked_twin!(EstimatorConfig, EstimatorConfigUnchecked, "EstimatorConfig" {
    wheel_speed: T,
    wheel_speed_relative: T,
    slip_gain: T,
    gyro: T,
    gyro_bias_walk: T,
    gyro_bias: T,
    acceleration: T,
    angular_acceleration: T,
    slide_threshold: T,
    slide_derate: T,
    fix_gate: T,
    odometry_drift: T,
});

unchecked_twin!(CalibrationConfig, CalibrationConfigUnchecked, "CalibrationConfig" {
    memory: T,
    min_speed: T,
    noise: T,
});

unchecked_twin!(WiringTestConfig, WiringTestConfigUnchecked, "WiringTestConfig" {
    voltage: T,
    push: T,
    rest: T,
    gyro_weight: T,
});

unchecked_twin!(DcMotor, DcMotorUnchecked, "DcMotor" {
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
});

unchecked_twin!(Plausibility, PlausibilityUnchecked, "Plausibility" {
    max_wheel_speed: T,
    max_dt: T,
    max_gyro_rate: T,
});

unchecked_twin!(MotorMonitorConfig, MotorMonitorConfigUnchecked, "MotorMonitorConfig" {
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
    force_uncertainty: T,
    debounce: u16,
});

unchecked_twin!(VelocityObserverConfig, VelocityObserverConfigUnchecked, "VelocityObserverConfig" {
    time_constant: T,
});

/// A [`ControllerConfig`] as stored, not yet validated: the same format, every part
/// unchecked. Deserialising a `ControllerConfig` validates it, but formats whose errors
/// carry no message (postcard: "Serde Deserialization Error") then cannot say which field is
/// out of range; deserialise this instead and call [`Self::validate`], whose error names
/// the field and wheel as [`ControllerConfig::validate`] does.
///
/// ```
/// # use omni_core::presets::{small_size_controller, small_size_robot};
/// use omni_core::{ControllerConfig, UncheckedConfig};
/// # let mut config = small_size_controller(&small_size_robot::<f32>()?)?;
/// config.limits.max_wheel_speed = -4.0; // as a corrupted flash page might hold it
/// let bytes = postcard::to_allocvec(&config).unwrap();
/// assert!(postcard::from_bytes::<ControllerConfig<f32, 4>>(&bytes).is_err()); // no field named
/// let stored: UncheckedConfig<f32, 4> = postcard::from_bytes(&bytes).unwrap();
/// let err = stored.validate().unwrap_err();
/// assert_eq!(err.to_string(), "limits.max_wheel_speed must be strictly positive");
/// # Ok::<(), omni_core::Error>(())
/// ```
#[derive(Deserialize)]
#[serde(rename = "ControllerConfig", bound(deserialize = "T: Real + Deserialize<'de>"))]
pub struct UncheckedConfig<T: Real, const N: usize> {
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
    velocity_observer: Option<VelocityObserverConfigUnchecked<T>>,
}

impl<T: Real, const N: usize> UncheckedConfig<T, N> {
    /// The configuration, validated.
    ///
    /// # Errors
    ///
    /// The first error of [`ControllerConfig::validate`], naming the field and wheel.
    pub fn validate(self) -> Result<ControllerConfig<T, N>, Error> {
        ControllerConfig::try_from(self)
    }
}

impl<T: Real, const N: usize> TryFrom<UncheckedConfig<T, N>> for ControllerConfig<T, N> {
    type Error = Error;
    fn try_from(u: UncheckedConfig<T, N>) -> Result<Self, Error> {
        let UncheckedConfig {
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
            velocity_observer,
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
            velocity_observer: velocity_observer.map(VelocityObserverConfigUnchecked::unchecked),
        };
        c.validate()?;
        Ok(c)
    }
}

/// Serialises an optional number, refusing a non-finite one: formats without NaN (JSON)
/// would write it as `null`, which reads back as `None`, a different setting.
pub(crate) fn serialize_finite_option<S: Serializer, T: Real + Serialize>(
    x: &Option<T>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match x {
        Some(v) if !v.is_finite() => {
            Err(serde::ser::Error::custom("a non-finite value cannot be stored (it would read back as none)"))
        }
        _ => x.serialize(serializer),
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
