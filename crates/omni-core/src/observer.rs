//! A model-based observer of the body twist, for the velocity loops.
//!
//! Why: an encoder measures position in whole counts, so a speed taken from the counts of
//! one tick jumps by one count per tick (with the small-size robot's encoders at 1 kHz,
//! 11.5 mm/s at the rim) while the true speed does not change. The velocity loops multiply
//! that by their gain (about 62 N per m/s for the translation loop), and the commanded
//! wheel forces chattered by about 0.55 N per tick in cruise around a mean of 1.6 N.
//!
//! The observer predicts the twist from what the controller commanded (the forces the
//! motor model expects from the voltages it sent, through the robot's force coupling
//! `C = M_eff^-1 D^T`, and the turning term), and corrects the prediction toward the
//! least-squares twist `D+ m` of the wheel speeds. A second state, an acceleration
//! `d` (m/s^2, rad/s^2), takes up what the model does not know (friction, a mass error, a
//! motor that has failed but is still allocated), so the estimate has no steady-state bias:
//!
//! ```text
//! predicted = v + dt (C f - turning + d)
//! r         = D+ m - predicted
//! v         = predicted + 2 x r,   d = d + (x^2 / dt) r,   x = min(dt / time_constant, 1/2)
//! ```
//!
//! This is an alpha-beta filter with `alpha = 2x` and `beta = x^2`, critically damped with
//! both poles at `1 / time_constant` (for `dt` well below it); the clamp of `x` keeps it
//! stable for any `dt` (`alpha <= 1`, `beta <= 1/4`). Only the correction is filtered: a
//! change of speed the model predicts (the loops' own accelerations) appears in the
//! estimate at once, so the loops keep their bandwidth while the count noise reaching them
//! is scaled down by about `2 dt / time_constant` (a fifth for the default 10 ms at 1 kHz).
//!
//! Which consumer gets which signal (see [`crate::Controller::step`]): the velocity loops,
//! the turning feedforward, the per-wheel loops and [`crate::controller::Status::estimate`]
//! get the observer's twist; the slip monitor's consistency check, the motor monitor, the
//! back-EMF feedforward and the odometry keep the raw measurements. The motor monitor
//! compares what the motors did with what the model says they should do, and the observer
//! leans on that same model, so it would hide the very deficit the monitor looks for; the
//! odometry integrates the counts exactly when it integrates the raw twist; the back-EMF is
//! the wheel's own speed, slip included. While the slip monitor reports slip the forces are
//! not what the model assumes, and the observer follows the raw twist (its `d` is held).

use nalgebra::Vector3;

use crate::error::{Error, in_range, positive};
use crate::real::{self, Real};

/// Settings of the [`VelocityObserver`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::VelocityObserverConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct VelocityObserverConfig<T> {
    /// Time constant of the correction toward the measured twist, s (both poles of the
    /// observer's error at `1 / time_constant`). Longer filters more of the encoders'
    /// quantisation (the count noise reaching the loops scales as `2 dt / time_constant`)
    /// but takes longer to notice what the model does not predict (friction, a push, a
    /// failed motor). Between 0.1 ms and 1 s.
    pub time_constant: T,
}

impl<T: Real> Default for VelocityObserverConfig<T> {
    /// 10 ms: the count noise reaching the loops is a fifth at 1 kHz (in omni-sim's
    /// scenarios the force chatter in cruise drops by a factor 5 to 11), and a disturbance
    /// the model misses is taken up within about 30 ms, faster than the translation loop's
    /// 40 ms. 20 ms filters twice as much, but the loops then follow the model's prediction
    /// long enough to slip more near the grip's edge (omni-sim's planned square: 15 slip
    /// events against 11 at 10 ms and 6 without the observer).
    fn default() -> Self {
        Self { time_constant: nalgebra::convert(0.01) }
    }
}

impl<T: Real> VelocityObserverConfig<T> {
    /// Checks the time constant.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`], [`Error::NonFinite`] or [`Error::OutOfRange`] (outside
    /// `[1e-4, 1]` s) for `velocity_observer.time_constant`.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.time_constant, "velocity_observer.time_constant")?;
        in_range(self.time_constant, "velocity_observer.time_constant", 1e-4, 1.0)?;
        Ok(())
    }
}

/// The observer's state: the estimated twist and the acceleration the model misses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityObserver<T: Real> {
    inverse_time_constant: T,
    twist: Vector3<T>,
    disturbance: Vector3<T>,
    primed: bool,
}

impl<T: Real> VelocityObserver<T> {
    /// An observer that starts from its first measurement (`config` validated by the caller).
    pub fn new(config: VelocityObserverConfig<T>) -> Self {
        Self {
            inverse_time_constant: config.time_constant.recip(),
            twist: Vector3::zeros(),
            disturbance: Vector3::zeros(),
            primed: false,
        }
    }

    /// Forgets the state: the next update starts from its measurement.
    pub fn reset(&mut self) {
        self.primed = false;
        self.disturbance = Vector3::zeros();
    }

    /// The acceleration (m/s^2, m/s^2, rad/s^2) the model misses, as estimated.
    pub fn disturbance(&self) -> &Vector3<T> {
        &self.disturbance
    }

    /// One update after `dt` s (`dt > 0`): `measured` is the least-squares twist of the
    /// wheel speeds, `acceleration` the rate of the body twist the last step's forces
    /// should give (zero when nothing was applied); `follow` takes the measurement as it is
    /// (while slipping), holding the disturbance. Returns the estimated twist.
    pub fn update(&mut self, measured: &Vector3<T>, acceleration: &Vector3<T>, dt: T, follow: bool) -> Vector3<T> {
        if !self.primed || follow {
            self.twist = *measured;
            self.primed = true;
            return self.twist;
        }
        let half: T = nalgebra::convert(0.5);
        let x = real::min(dt * self.inverse_time_constant, half);
        let predicted = self.twist + (acceleration + self.disturbance) * dt;
        let r = measured - predicted;
        self.twist = predicted + r * (x + x);
        self.disturbance += r * (x * x / dt);
        self.twist
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    #[test]
    fn a_constant_speed_with_an_unmodelled_force_is_tracked_without_bias() {
        let mut o = VelocityObserver::new(VelocityObserverConfig { time_constant: 0.02 });
        let truth = Vector3::new(0.8, -0.2, 1.0);
        // The model believes the robot accelerates at 1 m/s^2 (friction it does not know).
        let a = Vector3::new(1.0, 0.0, -2.0);
        let mut v = Vector3::zeros();
        for _ in 0..2000 {
            v = o.update(&truth, &a, 0.001, false);
        }
        assert!((v - truth).norm() < 1e-9, "{v:?}");
        assert!((o.disturbance() + a).norm() < 1e-9);
    }

    #[test]
    fn it_is_stable_for_any_dt_and_follows_while_slipping() {
        let mut o = VelocityObserver::new(VelocityObserverConfig { time_constant: 0.001 });
        let m = Vector3::new(1.0, 2.0, 3.0);
        let mut v = Vector3::zeros();
        for k in 0..200 {
            let dt = if k % 2 == 0 { 0.1 } else { 1e-5 };
            v = o.update(&m, &Vector3::new(5.0, 0.0, 0.0), dt, false);
        }
        assert!(v.iter().all(|x| f64::is_finite(*x)) && (v - m).norm() < 1.0, "{v:?}");
        assert_eq!(o.update(&Vector3::zeros(), &Vector3::zeros(), 0.001, true), Vector3::zeros());
    }

    #[test]
    fn the_time_constant_is_validated() {
        assert!(VelocityObserverConfig::<f64>::default().validate().is_ok());
        for bad in [0.0, -1.0, f64::NAN, 1e-5, 2.0] {
            let err = VelocityObserverConfig { time_constant: bad }.validate().unwrap_err();
            assert!(err.to_string().contains("velocity_observer.time_constant"), "{err}");
        }
    }
}
