//! The slip monitor: the consistency check of the paper's Section 9 made robust for firmware.
//!
//! The residual `r = P m` of the measured wheel speeds is zero for every rigid motion. Its
//! **level** `|r| / max(rms(m), noise_floor)` is relative, so it means the same at any
//! speed; below `noise_floor` m/s of wheel speed encoder quantisation would otherwise look
//! like slip. The flag rises after `debounce_on` samples above `threshold` and falls after
//! `debounce_off` samples below it. With five or more wheels the residual space has at
//! least two dimensions, and the single slipping wheel is the one whose column of `P`
//! explains the residual: then the estimate drops that wheel.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, finite, in_range, positive};
use crate::layout::Layout;
use crate::motion::Twist;
use crate::pinv;
use crate::real::{self, Real};

/// Settings of the [`SlipMonitor`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::SlipConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct SlipConfig<T> {
    /// Wheel speed (rms, m/s) below which the residual is compared with this floor instead.
    pub noise_floor: T,
    /// Level (residual over rms wheel speed) above which a sample counts as slipping.
    pub threshold: T,
    /// Consecutive slipping samples before the flag rises.
    pub debounce_on: u16,
    /// Consecutive clean samples before the flag falls.
    pub debounce_off: u16,
    /// Factor (0..1] applied to the traction limits while slip lasts (traction control).
    pub traction_derate: T,
    /// Time constant (s) of the first-order filter on the residual. Encoder quantisation
    /// errors of successive speed samples cancel (they come from differenced counts), so a
    /// few milliseconds remove most of them at a latency of the same order; 0 disables it.
    pub residual_filter: T,
}

impl<T: Real> SlipConfig<T> {
    /// Validated settings.
    ///
    /// # Errors
    ///
    /// As [`Self::validate`].
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::SlipConfig;
    ///
    /// // 10 cm/s floor, 12 % threshold, 3 samples on, 10 off, 80 % traction, 3 ms filter.
    /// let slip = SlipConfig::new(0.1_f32, 0.12, 3, 10, 0.8, 0.003)?;
    /// assert_eq!(slip, SlipConfig::default());
    /// assert!(SlipConfig::new(0.1_f32, 0.12, 0, 10, 0.8, 0.003).is_err()); // no debounce
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn new(
        noise_floor: T,
        threshold: T,
        debounce_on: u16,
        debounce_off: u16,
        traction_derate: T,
        residual_filter: T,
    ) -> Result<Self, Error> {
        let c = Self { noise_floor, threshold, debounce_on, debounce_off, traction_derate, residual_filter };
        c.validate()?;
        Ok(c)
    }

    /// Checks the settings: positive floor and threshold, debounce counts of at least one
    /// sample, a derate in `(0, 1]`, a non-negative filter time constant.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`], [`Error::NonFinite`] or [`Error::OutOfRange`] naming the first
    /// setting out of range (`"slip.threshold"`).
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.noise_floor, "slip.noise_floor")?;
        positive(self.threshold, "slip.threshold")?;
        for (n, what) in [(self.debounce_on, "slip.debounce_on"), (self.debounce_off, "slip.debounce_off")] {
            if n == 0 {
                return Err(Error::OutOfRange { what, wheel: None, min: 1.0, max: f64::from(u16::MAX) });
            }
        }
        positive(self.traction_derate, "slip.traction_derate")?;
        in_range(self.traction_derate, "slip.traction_derate", 0.0, 1.0)?;
        in_range(self.residual_filter, "slip.residual_filter", 0.0, f64::INFINITY)?;
        Ok(())
    }
}

impl<T: Real> Default for SlipConfig<T> {
    /// 10 cm/s floor, 12 % threshold, 3 samples on, 10 off, traction limits at 80 % on slip,
    /// 3 ms residual filter.
    fn default() -> Self {
        Self {
            noise_floor: nalgebra::convert(0.1),
            threshold: nalgebra::convert(0.12),
            debounce_on: 3,
            debounce_off: 10,
            traction_derate: nalgebra::convert(0.8),
            residual_filter: nalgebra::convert(0.003),
        }
    }
}

/// What the monitor saw in one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SlipStatus<T> {
    /// The debounced slip flag.
    pub slipping: bool,
    /// This sample's level (dimensionless).
    pub level: T,
    /// This sample's residual norm, m/s.
    pub magnitude: T,
    /// The single slipping wheel, when it can be told (N >= 5 and one wheel explains the
    /// residual); `None` otherwise.
    pub wheel: Option<usize>,
}

/// Share of the residual's energy that one wheel must explain to be named the slipping one.
const ISOLATION_SHARE: f64 = 0.9;
/// The runner-up wheel may explain at most this share, or the answer is ambiguous.
const AMBIGUITY_SHARE: f64 = 0.75;

/// The debounced slip detector and the estimator that switches to consistent speeds.
#[derive(Clone, Debug, PartialEq)]
pub struct SlipMonitor<T: Real, const N: usize> {
    config: SlipConfig<T>,
    projector: SMatrix<T, N, N>,
    /// `D+` of the layout without wheel k (column k zero), when that still has rank 3.
    without: [Option<SMatrix<T, 3, N>>; N],
    above: u16,
    below: u16,
    slipping: bool,
    wheel: Option<usize>,
    /// The filtered residual and the filtered rms wheel speed.
    residual: SVector<T, N>,
    rms: T,
}

impl<T: Real, const N: usize> SlipMonitor<T, N> {
    /// A monitor for `layout` (does the heavy work: `P` and the N leave-one-out `D+`).
    pub fn new(layout: &Layout<T, N>, config: SlipConfig<T>) -> Self {
        let mut without = [None; N];
        if N >= 5 {
            for (k, slot) in without.iter_mut().enumerate() {
                let mut d = *layout.velocity_coupling();
                d.row_mut(k).fill(T::zero());
                *slot = if pinv::spans_every_motion(&d, layout.radius()) { pinv::general(&d) } else { None };
            }
        }
        Self {
            config,
            projector: layout.projector(),
            without,
            above: 0,
            below: 0,
            slipping: false,
            wheel: None,
            residual: SVector::zeros(),
            rms: T::zero(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &SlipConfig<T> {
        &self.config
    }

    /// The filtered slip residual `P m` of the last sample, m/s per wheel.
    pub fn residual(&self) -> &SVector<T, N> {
        &self.residual
    }

    /// Clears the flag and the debounce counters.
    pub fn reset(&mut self) {
        self.above = 0;
        self.below = 0;
        self.slipping = false;
        self.wheel = None;
        self.residual = SVector::zeros();
        self.rms = T::zero();
    }

    /// Checks one sample of measured wheel speeds (m/s) and returns the status and the twist
    /// estimate: `D+ m` normally (least squares, i.e. of the corrected speeds `D D+ m`),
    /// and without the slipping wheel while one is identified. `dt` (s) is the time since the
    /// last sample, for the residual filter.
    pub fn update(&mut self, layout: &Layout<T, N>, wheel_speeds: &SVector<T, N>, dt: T) -> (SlipStatus<T>, Twist<T>) {
        let blend = dt / (self.config.residual_filter + dt);
        let rms_now = real::sqrt(wheel_speeds.norm_squared() / nalgebra::convert::<f64, T>(N as f64));
        self.residual += (self.projector * wheel_speeds - self.residual) * blend;
        self.rms += (rms_now - self.rms) * blend;
        let r = self.residual;
        let magnitude = real::norm(&r);
        let level = magnitude / real::max(self.rms, self.config.noise_floor);
        if level > self.config.threshold {
            self.above = self.above.saturating_add(1);
            self.below = 0;
        } else {
            self.below = self.below.saturating_add(1);
            self.above = 0;
        }
        if !self.slipping && self.above >= self.config.debounce_on.max(1) {
            self.slipping = true;
        } else if self.slipping && self.below >= self.config.debounce_off.max(1) {
            self.slipping = false;
            self.wheel = None;
        }
        if self.slipping && level > self.config.threshold {
            self.wheel = self.isolate(&r);
        }
        let estimate = match self.wheel.and_then(|k| self.without.get(k).copied().flatten()) {
            Some(pinv_without) if self.slipping => Twist::from_vector(&(pinv_without * wheel_speeds)),
            _ => layout.twist(wheel_speeds),
        };
        let status = SlipStatus { slipping: self.slipping, level, magnitude, wheel: self.wheel };
        (status, estimate)
    }

    /// The wheel whose column of `P` explains the residual, if one does unambiguously.
    fn isolate(&self, r: &SVector<T, N>) -> Option<usize> {
        if N < 5 {
            return None;
        }
        let energy = r.norm_squared();
        if energy <= T::zero() || !energy.is_finite() {
            return None;
        }
        let mut shares = [T::zero(); N];
        for (share, column) in shares.iter_mut().zip(self.projector.column_iter()) {
            let cc = column.norm_squared();
            if cc > T::zero() {
                let rc = column.dot(r);
                *share = rc * rc / (cc * energy);
            }
        }
        let (best, best_share) =
            shares.iter().enumerate().fold((0, T::zero()), |acc, (k, s)| if *s > acc.1 { (k, *s) } else { acc });
        let runner_up =
            shares.iter().enumerate().filter(|(k, _)| *k != best).fold(T::zero(), |m, (_, s)| real::max(m, *s));
        let confident =
            best_share >= nalgebra::convert(ISOLATION_SHARE) && runner_up <= nalgebra::convert(AMBIGUITY_SHARE);
        (confident && finite(best_share, "share").is_ok()).then_some(best)
    }
}
