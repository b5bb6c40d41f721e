//! Self-calibration of the wheel geometry from driving data: each wheel's effective radius
//! (as a scale of the nominal one) and the offset of its drive direction.
//!
//! A wheel whose radius is `k` times the nominal one reports `1/k` of its rim speed, and one
//! whose drive direction is turned by `delta` has its coupling row turned too: for the row
//! `D_i = [e, p x e]` and `G_i = [e_perp, p . e]` (the row of the direction turned by a
//! quarter turn), the turned row is exactly `cos(delta) D_i + sin(delta) G_i`. Given the
//! robot's twist `v` from a reference that does not depend on the wheels (the pose sensor's
//! motion), the measured speed is
//!
//! ```text
//! s_i = (cos(delta_i) / k_i) (D_i v) + (sin(delta_i) / k_i) (G_i v)
//! ```
//!
//! linear in the two unknowns `(cos(delta)/k, sin(delta)/k)` with no approximation: one small
//! recursive least squares per wheel. It is slow on purpose (a long memory), bounded (the
//! estimates are held within 10 % and 5 degrees of nominal) and fed only while no wheel slips
//! and the wheel moves fast enough for its rim speed to mean something.
//!
//! What is observable (docs/ESTIMATION.md): with a reference twist from the pose sensor,
//! every wheel's radius and angle (given motion in enough directions: a wheel's angle needs
//! motion across its drive direction or a turn when its direction passes off the centre).
//! From the wheels alone only the subspace the consistent wheel speeds lie in (the range of
//! `D`) is known: at most `3(N - 3)` of the `2N` parameters (none for three wheels, three
//! of eight for four), a gyro adds three (the rotation's place in that subspace), and only an
//! external reference determines them all (tests/test_observability.py in the Python
//! package computes the ranks). [`ReferenceWindow`] forms the samples from a pose sensor.

use nalgebra::{Matrix2, SVector, Vector2};

use crate::error::{Error, in_range, positive};
use crate::layout::Layout;
use crate::motion::Twist;
use crate::odometry::{Pose, wrap_angle};
use crate::real::Real;
use crate::wheel::Wheel;

/// Settings of the calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::CalibrationConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct CalibrationConfig<T> {
    /// The memory of the least squares, samples (forgetting factor `1 - 1/memory`).
    pub memory: T,
    /// Speed of a wheel's contact point below which its sample says too little, m/s.
    pub min_speed: T,
    /// The assumed noise of one sample's rim speed against the reference, m/s: it weighs the
    /// data against the prior (the nominal geometry, one standard deviation of 1 in each
    /// parameter). The standard deviations reported come from the residuals, not from this.
    pub noise: T,
}

impl<T: Real> Default for CalibrationConfig<T> {
    /// A memory of 20,000 samples (20 s at 1 kHz), 0.1 m/s, 0.02 m/s.
    fn default() -> Self {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        Self { memory: c(20_000.0), min_speed: c(0.1), noise: c(0.02) }
    }
}

impl<T: Real> CalibrationConfig<T> {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::OutOfRange`], [`Error::NonFinite`] or [`Error::NonPositive`] naming the first setting
    /// that is out of range
    /// (`calibration.memory` below 1, a speed or noise not positive).
    pub fn validate(&self) -> Result<(), Error> {
        in_range(self.memory, "calibration.memory", 1.0, f64::INFINITY)?;
        positive(self.min_speed, "calibration.min_speed")?;
        positive(self.noise, "calibration.noise")?;
        Ok(())
    }
}

/// The calibration's estimate of one wheel.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelEstimate<T> {
    /// The effective radius over the nominal one.
    pub radius_scale: T,
    /// The drive direction's offset, rad (counter-clockwise).
    pub angle_offset: T,
    /// Standard deviation of the radius scale, from the fit's residuals.
    pub radius_std: T,
    /// Standard deviation of the angle, rad, from the fit's residuals.
    pub angle_std: T,
    /// RMS of the fit's residuals, m/s.
    pub residual_rms: T,
    /// Samples used.
    pub samples: u32,
}

/// The online calibration of an `N`-wheel layout.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelCalibration<T: Real, const N: usize> {
    config: CalibrationConfig<T>,
    /// Each wheel's effective direction `e_i`, its derivative with the drive angle, and its
    /// contact point: the rows of `D` and `dD/d(delta)` for any twist.
    wheels: [Wheel<T>; N],
    /// Per wheel `(cos(delta)/k, sin(delta)/k)` and its covariance (for residuals of
    /// variance `noise^2`).
    theta: [Vector2<T>; N],
    p: [Matrix2<T>; N],
    samples: [u32; N],
    /// Forgetting-weighted sum of squared residuals and of weights, per wheel.
    residual: [T; N],
    weight: [T; N],
}

/// A drive angle offset is held within this many degrees, a radius scale within 10 %.
const MAX_ANGLE_DEG: f64 = 5.0;
const MAX_SCALE_ERROR: f64 = 0.1;

/// The radius scale `1/|theta|` and angle offset of a wheel's parameters.
fn polar<T: Real>(theta: &Vector2<T>) -> (T, T) {
    (T::one() / crate::real::sqrt(theta.norm_squared()), crate::real::atan2(theta.y, theta.x))
}

/// The parameters held within the bounds (and away from zero).
fn bounded<T: Real>(theta: Vector2<T>) -> Vector2<T> {
    let (mut scale, mut angle) = polar(&theta);
    let (max_e, max_d): (T, T) = (nalgebra::convert(MAX_SCALE_ERROR), nalgebra::convert(MAX_ANGLE_DEG.to_radians()));
    if !(scale.is_finite() && angle.is_finite()) {
        (scale, angle) = (T::one(), T::zero());
    }
    scale = scale.max(T::one() - max_e).min(T::one() + max_e);
    angle = angle.max(-max_d).min(max_d);
    let (s, c) = crate::real::sin_cos(angle);
    Vector2::new(c, s) / scale
}

impl<T: Real, const N: usize> WheelCalibration<T, N> {
    /// A calibration of `layout`'s wheels, starting from the nominal geometry.
    ///
    /// # Errors
    /// The configuration's error if it does not validate ([`CalibrationConfig::validate`]).
    pub fn new(layout: &Layout<T, N>, config: CalibrationConfig<T>) -> Result<Self, Error> {
        config.validate()?;
        let big: T = nalgebra::convert(1.0);
        Ok(Self {
            config,
            wheels: *layout.wheels(),
            theta: [Vector2::new(T::one(), T::zero()); N],
            p: [Matrix2::identity() * big; N],
            samples: [0; N],
            residual: [T::zero(); N],
            weight: [T::zero(); N],
        })
    }

    /// The regressors of wheel `k` for the twist `v`: `(D_k v, G_k v)`.
    fn regressors(&self, k: usize, v: &Twist<T>) -> Option<(T, T)> {
        let w = self.wheels.get(k)?;
        let row = w.coupling_row();
        let dv = row.x * v.vx + row.y * v.vy + row.z * v.omega;
        // The row of the direction turned by a quarter turn: [e_perp, p x e_perp] with
        // p x e_perp = p . e.
        let e = w.effective_direction();
        let p = w.position;
        let gv = -e.y * v.vx + e.x * v.vy + (p.x * e.x + p.y * e.y) * v.omega;
        Some((dv, gv))
    }

    /// One sample: the measured rim speeds (m/s) and the robot's twist from a reference
    /// independent of the wheels' errors. `slipping`: the slip monitor's flag (such a sample
    /// is not used). Returns whether it was used.
    pub fn update(&mut self, wheel_speeds: &SVector<T, N>, reference: &Twist<T>, slipping: bool) -> bool {
        if slipping || !reference.is_finite() || !wheel_speeds.iter().all(|s| s.is_finite()) {
            return false;
        }
        let c = self.config;
        let lambda = T::one() - T::one() / c.memory;
        let r2 = c.noise * c.noise;
        let mut used = false;
        for k in 0..N {
            let Some((dv, gv)) = self.regressors(k, reference) else { continue };
            let Some(&s) = wheel_speeds.get(k) else { continue };
            // The contact point's speed (along and across the drive direction).
            if dv * dv + gv * gv < c.min_speed * c.min_speed {
                continue;
            }
            let h = Vector2::new(dv, gv);
            let y = s;
            let (Some(theta), Some(p), Some(n), Some(sq), Some(wt)) = (
                self.theta.get_mut(k),
                self.p.get_mut(k),
                self.samples.get_mut(k),
                self.residual.get_mut(k),
                self.weight.get_mut(k),
            ) else {
                continue;
            };
            let ph = *p * h;
            let denominator = lambda * r2 + h.dot(&ph);
            if !denominator.is_finite() || denominator <= T::zero() {
                continue;
            }
            let gain = ph / denominator;
            // Joseph's form, `(I - g h^T) P (I - g h^T)^T + g (lambda r^2) g^T`, over lambda:
            // positive semi-definite by construction. The short form `P - g (P h)^T` cancels
            // in f32 once `r^2` is below a few epsilon times `h^T P h`; the covariance then
            // loses its positive diagonal and every later sample is refused.
            let keep = Matrix2::identity() - gain * h.transpose();
            let next_p = (keep * *p * keep.transpose() + gain * gain.transpose() * (lambda * r2)) / lambda;
            // Bounded: a calibration never runs away.
            let next_theta = bounded(*theta + gain * (y - h.dot(theta)));
            let e = y - h.dot(&next_theta);
            let next_sq = lambda * *sq + e * e;
            // A sample so large that the arithmetic overflows changes nothing.
            if !(next_sq.is_finite()
                && next_p.iter().all(|x| x.is_finite())
                && next_p.m11 > T::zero()
                && next_p.m22 > T::zero())
            {
                continue;
            }
            (*theta, *p, *sq) = (next_theta, next_p, next_sq);
            *wt = lambda * *wt + T::one();
            *n = n.saturating_add(1);
            used = true;
        }
        used
    }

    /// The estimate of wheel `k`.
    pub fn wheel(&self, k: usize) -> Option<WheelEstimate<T>> {
        let (theta, p, n) = (self.theta.get(k)?, self.p.get(k)?, self.samples.get(k)?);
        let (sq, wt) = (*self.residual.get(k)?, *self.weight.get(k)?);
        let r2 = self.config.noise * self.config.noise;
        // P is the covariance for residuals of variance `noise^2`; scaled to the residuals'
        // own variance (two parameters fitted), or to `noise^2` until there are enough.
        let two = T::one() + T::one();
        let variance = if wt > two + T::one() { sq / (wt - two) } else { r2 };
        let scale = variance / r2;
        // k = 1/|theta|, delta = atan2(theta_y, theta_x), and their first-order spread.
        let (scale_of, angle_of) = polar(theta);
        let m2 = theta.norm_squared();
        let j_scale = -*theta * (scale_of * scale_of * scale_of);
        let j_angle = Vector2::new(-theta.y, theta.x) / m2;
        let covariance = *p * scale;
        Some(WheelEstimate {
            radius_scale: scale_of,
            angle_offset: angle_of,
            radius_std: crate::real::sqrt(j_scale.dot(&(covariance * j_scale)).max(T::zero())),
            angle_std: crate::real::sqrt(j_angle.dot(&(covariance * j_angle)).max(T::zero())),
            residual_rms: crate::real::sqrt(if wt > T::zero() { sq / wt } else { T::zero() }),
            samples: *n,
        })
    }

    /// The radius scales (multiply each motor's wheel radius by them).
    pub fn radius_scales(&self) -> SVector<T, N> {
        SVector::from_fn(|k, _| self.wheel(k).map_or(T::one(), |w| w.radius_scale))
    }

    /// The layout with the drive directions corrected by the estimated offsets (the radius
    /// scales belong to the motors' wheel radius, see [`Self::radius_scales`]).
    ///
    /// # Errors
    /// [`Error::RankDeficient`] if the corrected drive directions cannot produce every motion.
    pub fn corrected_layout(&self, layout: &Layout<T, N>) -> Result<Layout<T, N>, Error> {
        let mut wheels = *layout.wheels();
        for (k, w) in wheels.iter_mut().enumerate() {
            w.drive_angle += self.wheel(k).map_or(T::zero(), |e| e.angle_offset);
        }
        Layout::from_wheels(wheels)
    }
}

/// One sample for the calibration: the mean rim speeds over a window and the robot's mean
/// body twist over the same window from an independent reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationSample<T: Real, const N: usize> {
    /// Mean measured rim speeds, m/s.
    pub wheel_speeds: SVector<T, N>,
    /// Mean body twist of the reference (m/s, rad/s).
    pub reference: Twist<T>,
    /// Whether the slip monitor flagged any tick of the window.
    pub slipping: bool,
}

/// Forms [`CalibrationSample`]s from a pose sensor: the body-frame path between its frames
/// (each step turned by the mean of its two headings) and the heading's change over a window
/// of about `window` seconds, against the mean rim speeds over exactly the same time.
///
/// Why windows: one frame's noise (SSL-Vision: 2 mm) over one frame's motion (13 mm at
/// 0.8 m/s and 60 Hz) is a 20 % error in the reference twist, and an error in a regressor
/// biases least squares by its square (errors in variables); over a window the noise stays at
/// the two ends while the motion grows. A 1 s window keeps the bias near 1e-5.
///
/// Frames arrive late (latency): rim distances are kept as cumulative integrals for the last
/// `H` wheel samples, so a frame stamped with its capture time is matched to the wheels at
/// that time (linear interpolation). A frame older than the history, or a non-finite input,
/// restarts the window.
#[derive(Clone, Debug)]
pub struct ReferenceWindow<T: Real, const N: usize, const H: usize> {
    window: T,
    /// Ring of (end time of a sample, cumulative rim distance, cumulative slipping samples).
    ring: [(T, SVector<T, N>, u32); H],
    head: usize,
    len: usize,
    total: SVector<T, N>,
    slips: u32,
    /// The window's first frame: capture time, pose, rim distances and slips at that time.
    start: Option<(T, Pose<T>, SVector<T, N>, u32)>,
    last: Option<Pose<T>>,
    /// Body-frame path and heading change since the window's first frame.
    path: (T, T, T),
}

impl<T: Real, const N: usize, const H: usize> ReferenceWindow<T, N, H> {
    /// Windows of at least `window` seconds; `H` wheel samples of history (at least the
    /// pose sensor's latency plus one frame period; 2 or more).
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::NonPositive`] (`calibration.window`) if `window` is not finite and
    /// positive, [`Error::OutOfRange`] (`calibration.history`) if `H` is below 2.
    pub fn new(window: T) -> Result<Self, Error> {
        positive(window, "calibration.window")?;
        in_range(nalgebra::convert::<f64, T>(H as f64), "calibration.history", 2.0, f64::INFINITY)?;
        Ok(Self {
            window,
            ring: [(T::zero(), SVector::zeros(), 0); H],
            head: 0,
            len: 0,
            total: SVector::zeros(),
            slips: 0,
            start: None,
            last: None,
            path: (T::zero(), T::zero(), T::zero()),
        })
    }

    fn push(&mut self, entry: (T, SVector<T, N>, u32)) {
        if let Some(slot) = self.ring.get_mut(self.head) {
            *slot = entry;
        }
        self.head = (self.head + 1) % H;
        self.len = (self.len + 1).min(H);
    }

    /// Restarts the window (a gap in the data).
    pub fn reset(&mut self) {
        self.start = None;
        self.last = None;
        self.path = (T::zero(), T::zero(), T::zero());
    }

    /// One wheel sample: the measured rim speeds (m/s), the mean over the `dt` seconds ending
    /// at `t`, and whether the slip monitor flagged the tick.
    pub fn add_wheel_sample(&mut self, t: T, dt: T, wheel_speeds: &SVector<T, N>, slipping: bool) {
        let newest = if self.len == 0 { None } else { self.ring.get((self.head + H - 1) % H).map(|e| e.0) };
        if !(t.is_finite() && dt.is_finite() && dt > T::zero() && wheel_speeds.iter().all(|s| s.is_finite())) {
            self.len = 0;
            self.reset();
            return;
        }
        // Follows the newest sample within a thousandth of a tick, or within the time
        // stamps' own rounding (an f32 second count is 1.9 us coarse at 16 s, more than a
        // thousandth of a 1 kHz tick).
        // (Capped at a quarter tick: past that a lost tick would pass as continuous; an f32
        // clock in seconds gets there after 35 minutes, so firmware counts ticks.)
        let rounding = (T::default_epsilon() * nalgebra::convert(4.0) * t.abs()).min(dt * nalgebra::convert(0.25));
        let follows = newest.is_some_and(|n| (t - dt - n).abs() <= dt * nalgebra::convert(1e-3) + rounding);
        if !follows {
            // The first sample, or one after a gap: a new history (the gap's motion is unknown).
            if newest.is_some() {
                self.len = 0;
                self.reset();
            }
            self.push((t - dt, self.total, self.slips));
        }
        self.total += wheel_speeds * dt;
        self.slips = self.slips.saturating_add(u32::from(slipping));
        self.push((t, self.total, self.slips));
        // Also while no window closes (no frames, or none usable), so that the running sum
        // never grows past a metre.
        if self.total.amax() > T::one() {
            self.rebase();
        }
    }

    /// The rim distances and slip count at time `t`, if within the history.
    fn integral_at(&self, t: T) -> Option<(SVector<T, N>, u32)> {
        let at = |i: usize| self.ring.get((self.head + H - 1 - i) % H);
        let mut later = *at(0)?;
        if self.len == 0 || t > later.0 {
            return None;
        }
        for i in 1..self.len {
            let earlier = *at(i)?;
            if t >= earlier.0 {
                let span = later.0 - earlier.0;
                let f = if span > T::zero() { (t - earlier.0) / span } else { T::one() };
                return Some((earlier.1 + (later.1 - earlier.1) * f, later.2));
            }
            later = earlier;
        }
        None
    }

    /// One pose-sensor frame (world pose, m and rad) taken at `captured` s (its arrival time
    /// less its latency). Returns a sample when it closes a window.
    pub fn add_frame(&mut self, captured: T, pose: Pose<T>) -> Option<CalibrationSample<T, N>> {
        if !(captured.is_finite() && pose.x.is_finite() && pose.y.is_finite() && pose.heading.is_finite()) {
            self.reset();
            return None;
        }
        let Some((distance, slips)) = self.integral_at(captured) else {
            self.reset();
            return None;
        };
        let (Some((t0, _, d0, s0)), Some(last)) = (self.start, self.last) else {
            self.start = Some((captured, pose, distance, slips));
            self.last = Some(pose);
            self.path = (T::zero(), T::zero(), T::zero());
            return None;
        };
        if captured <= t0 {
            self.reset();
            return None;
        }
        let turn = wrap_angle(pose.heading - last.heading);
        let half: T = nalgebra::convert(0.5);
        let (s, c) = crate::real::sin_cos(last.heading + turn * half);
        let (dx, dy) = (pose.x - last.x, pose.y - last.y);
        self.path = (self.path.0 + c * dx + s * dy, self.path.1 - s * dx + c * dy, self.path.2 + turn);
        self.last = Some(pose);
        let span = captured - t0;
        if span < self.window {
            return None;
        }
        let sample = CalibrationSample {
            wheel_speeds: (distance - d0) / span,
            reference: Twist::new(self.path.0 / span, self.path.1 / span, self.path.2 / span),
            slipping: slips != s0,
        };
        self.start = Some((captured, pose, distance, slips));
        self.path = (T::zero(), T::zero(), T::zero());
        self.rebase();
        Some(sample)
    }

    /// Moves the origin of the rim distances to the present (once per window, and whenever
    /// they pass a metre): a running sum
    /// that grew without bound would round each tick's increment to its own spacing (in f32,
    /// 1.3 % of a 0.3 m/s wheel's after 100 m of rim travel). Differences, which are all that
    /// is used, keep their value up to one rounding per window.
    fn rebase(&mut self) {
        let origin = self.total;
        for entry in &mut self.ring {
            entry.1 -= origin;
        }
        if let Some(start) = &mut self.start {
            start.2 -= origin;
        }
        self.total = SVector::zeros();
    }
}
