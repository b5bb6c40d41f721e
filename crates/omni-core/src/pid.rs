//! A dt-aware PID controller on a K-dimensional signal.
//!
//! Velocity loops output accelerations: `kp` is in 1/s (the inverse closed-loop time
//! constant), `ki` in 1/s^2, `kd` dimensionless. The derivative acts on the measurement
//! (no kick when the setpoint jumps) through a first-order filter. The output is limited
//! in Euclidean norm, so a vector output keeps its direction when it saturates, and the
//! integrator stops while saturation would make it grow (conditional integration, the
//! anti-windup that never lets the integral run away).

use nalgebra::SVector;

use crate::error::{Error, finite, positive};
use crate::real::Real;

/// Gains and limits of a [`Pid`]; validated by [`PidConfig::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PidConfig<T> {
    /// Proportional gain.
    pub kp: T,
    /// Integral gain (per second).
    pub ki: T,
    /// Derivative gain (seconds).
    pub kd: T,
    /// Time constant of the derivative's low-pass filter, s (0: unfiltered).
    pub derivative_filter: T,
    /// Largest output norm; `T::max_value()` for none.
    pub output_limit: T,
}

impl<T: Real> PidConfig<T> {
    /// Validated gains: finite, non-negative, `output_limit > 0`.
    pub fn new(kp: T, ki: T, kd: T, derivative_filter: T, output_limit: T) -> Result<Self, Error> {
        for (x, what) in [(kp, "kp"), (ki, "ki"), (kd, "kd"), (derivative_filter, "derivative_filter")] {
            if finite(x, what)? < T::zero() {
                return Err(Error::NonPositive { what });
            }
        }
        positive(output_limit, "output_limit")?;
        Ok(Self { kp, ki, kd, derivative_filter, output_limit })
    }

    /// A proportional-integral loop with time constant `tau` s: `kp = 1/tau`,
    /// `ki = 1/(4 tau^2)` (critically damped with a first-order plant), no derivative.
    pub fn pi_with_time_constant(tau: T, output_limit: T) -> Result<Self, Error> {
        let tau = positive(tau, "time constant")?;
        let four: T = nalgebra::convert(4.0);
        Self::new(tau.recip(), (four * tau * tau).recip(), T::zero(), T::zero(), output_limit)
    }
}

/// The state of a K-dimensional PID loop. Allocation-free; `update` is a few dozen flops.
#[derive(Clone, Debug, PartialEq)]
pub struct Pid<T: Real, const K: usize> {
    config: PidConfig<T>,
    integral: SVector<T, K>,
    derivative: SVector<T, K>,
    last_measurement: Option<SVector<T, K>>,
}

impl<T: Real, const K: usize> Pid<T, K> {
    /// A loop at rest.
    pub fn new(config: PidConfig<T>) -> Self {
        Self { config, integral: SVector::zeros(), derivative: SVector::zeros(), last_measurement: None }
    }

    /// The gains.
    pub fn config(&self) -> &PidConfig<T> {
        &self.config
    }

    /// Forgets the integral and the derivative's history (e.g. after a fault or a mode change).
    pub fn reset(&mut self) {
        self.integral = SVector::zeros();
        self.derivative = SVector::zeros();
        self.last_measurement = None;
    }

    /// One update after `dt > 0` seconds; returns the output, of norm at most
    /// `output_limit`. The caller guarantees finite inputs (the controller checks them).
    pub fn update(&mut self, setpoint: &SVector<T, K>, measurement: &SVector<T, K>, dt: T) -> SVector<T, K> {
        let c = self.config;
        let error = setpoint - measurement;
        if let Some(last) = self.last_measurement {
            let raw = (last - measurement) / dt;
            let blend = dt / (c.derivative_filter + dt);
            self.derivative += (raw - self.derivative) * blend;
        }
        self.last_measurement = Some(*measurement);
        let without_integral = error * c.kp + self.derivative * c.kd;
        let candidate = self.integral + error * (c.ki * dt);
        let unsaturated = without_integral + candidate;
        let norm = unsaturated.norm();
        // Integrate unless the output saturates and the integral would push it further.
        if norm <= c.output_limit || candidate.norm() < self.integral.norm() {
            self.integral = candidate;
        }
        // The integral alone never needs more than the whole output range.
        let i_norm = self.integral.norm();
        if i_norm > c.output_limit {
            self.integral *= c.output_limit / i_norm;
        }
        let out = without_integral + self.integral;
        let n = out.norm();
        if n > c.output_limit { out * (c.output_limit / n) } else { out }
    }
}
