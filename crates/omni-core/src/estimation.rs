//! A slip-aware pose estimator: an extended Kalman filter over the pose, the body twist and
//! the gyro's bias, fusing wheel speeds (each with a noise raised by its share of the slip
//! residual), a gyro rate and late absolute pose fixes (vision with latency).
//!
//! The paper's consistency check knows every tick how far the wheels disagree with any rigid
//! motion. Odometry and the peers' estimators trust the wheels with a fixed covariance; here
//! a wheel whose speed the residual `P m` says is off counts for less, in proportion, and
//! when the robot slides as a whole (the wheels agree with each other but not with the
//! gyro) all of them do. So a slipping wheel stops corrupting the pose.
//!
//! State `x = (x, y, heading, vx, vy, omega, gyro_bias)`: world position (m), heading (rad),
//! body twist (m/s, m/s, rad/s), bias (rad/s). The motion model holds the twist constant
//! over a tick (the exact SE(2) exponential of [`crate::odometry`], no trigonometry) with
//! white acceleration noise; measurements are applied one scalar at a time (no matrix
//! inverse). A fixed history of the last `H` ticks (inputs, states and covariances) lets a
//! pose fix stamped up to `H` ticks in the past correct the present: the filter goes back to
//! the tick of the stamp, applies the fix there, and replays the ticks since (exact: with
//! noise-free measurements the result equals having had the fix on time).

// The state and covariance are fixed-size nalgebra matrices indexed by constants: every
// index is in bounds by construction, the optimiser removes the checks, and the firmware's
// link-time panic check (firmware/src/bin/panic_check.rs) proves that no panic path is left.
#![allow(clippy::indexing_slicing)]

use nalgebra::{SMatrix, SVector, Vector2};

use crate::error::{Error, finite, in_range, positive};
use crate::layout::Layout;
use crate::motion::Twist;
use crate::odometry::{Heading, Pose, se2_coefficients, wrap_angle};
use crate::real::Real;

/// Size of the state.
const S: usize = 7;
type State<T> = SVector<T, S>;
type Cov<T> = SMatrix<T, S, S>;

/// Noise levels and the slip weighting, as standard deviations.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::EstimatorConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct EstimatorConfig<T> {
    /// Wheel speed noise, m/s (encoder quantisation: one tick per period over sqrt 6).
    pub wheel_speed: T,
    /// Relative wheel speed error (radius tolerance), share of the speed.
    pub wheel_speed_relative: T,
    /// Each wheel's noise grows by this many times the slip the residual attributes to it
    /// (m/s): `r_k / P_kk`, the slip of wheel k alone that would explain the residual,
    /// times the share of the residual it explains, `r_k^2 / (P_kk |r|^2)`. With five or more
    /// wheels this singles out the slipping wheel; with four the residual has one dimension
    /// and every wheel counts for less alike.
    pub slip_gain: T,
    /// Gyro rate noise, rad/s.
    pub gyro: T,
    /// Random walk of the gyro's bias, rad/s per square-root second.
    pub gyro_bias_walk: T,
    /// Initial uncertainty of the gyro's bias, rad/s.
    pub gyro_bias: T,
    /// Translational acceleration the motion model does not know, m/s^2 (white noise
    /// density times the square root of the control rate: what a tick's velocity may change).
    pub acceleration: T,
    /// Angular acceleration it does not know, rad/s^2.
    pub angular_acceleration: T,
    /// Above this many standard deviations of disagreement between the gyro and the wheels'
    /// turn rate the robot slides as a whole, and every wheel counts for
    /// [`Self::slide_derate`] of its weight.
    pub slide_threshold: T,
    /// The factor on the wheels' variance while the robot slides as a whole.
    pub slide_derate: T,
    /// A pose fix whose position innovation's normalised square exceeds this (chi-square, two
    /// degrees of freedom) widens the pose's covariance to match it first.
    pub fix_gate: T,
    /// The wheels' systematic error (radius and angle tolerances, worn treads) as a relative
    /// error of the odometry times the square root of how long it persists, sqrt(s): the
    /// pose's variance grows by `odometry_drift^2 |v|^2` per second at speed `|v|`. A
    /// wheel sample's noise averages out over many samples; this does not, and without it
    /// the filter trusts 1000 biased samples a second over the pose sensor.
    pub odometry_drift: T,
}

impl<T: Real> Default for EstimatorConfig<T> {
    /// For the default robot: 5 mm/s plus 1 % per wheel, slip gain 3, gyro 0.1 deg/s with a
    /// bias walk of 0.005 deg/s per sqrt(s) and 0.5 deg/s initially, 20 m/s^2 and 300 rad/s^2
    /// of unknown acceleration (the controller changes the twist fast), slide at 4 sigma,
    /// wheels then 100 times less trusted, pose fixes beyond the 99 % chi-square gate (9.21)
    /// widening the covariance, and an odometry drift of 2 % persisting 0.25 s (0.01).
    fn default() -> Self {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        Self {
            wheel_speed: c(0.005),
            wheel_speed_relative: c(0.01),
            slip_gain: c(3.0),
            gyro: c(0.1f64.to_radians()),
            gyro_bias_walk: c(0.005f64.to_radians()),
            gyro_bias: c(0.5f64.to_radians()),
            acceleration: c(20.0),
            angular_acceleration: c(300.0),
            slide_threshold: c(4.0),
            slide_derate: c(100.0),
            fix_gate: c(9.21),
            odometry_drift: c(0.01),
        }
    }
}

impl<T: Real> EstimatorConfig<T> {
    /// Checks that every level is finite and positive (the derate at least 1).
    ///
    /// # Errors
    /// [`Error::OutOfRange`], [`Error::NonFinite`] or [`Error::NonPositive`] naming the first
    /// level that is out of range.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.wheel_speed, "estimator.wheel_speed")?;
        in_range(self.wheel_speed_relative, "estimator.wheel_speed_relative", 0.0, f64::INFINITY)?;
        in_range(self.slip_gain, "estimator.slip_gain", 0.0, f64::INFINITY)?;
        positive(self.gyro, "estimator.gyro")?;
        in_range(self.gyro_bias_walk, "estimator.gyro_bias_walk", 0.0, f64::INFINITY)?;
        in_range(self.gyro_bias, "estimator.gyro_bias", 0.0, f64::INFINITY)?;
        positive(self.acceleration, "estimator.acceleration")?;
        positive(self.angular_acceleration, "estimator.angular_acceleration")?;
        positive(self.slide_threshold, "estimator.slide_threshold")?;
        in_range(self.slide_derate, "estimator.slide_derate", 1.0, f64::INFINITY)?;
        positive(self.fix_gate, "estimator.fix_gate")?;
        in_range(self.odometry_drift, "estimator.odometry_drift", 0.0, f64::INFINITY)?;
        Ok(())
    }
}

/// An absolute pose measurement (a camera's fix) with its standard deviations.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseFix<T> {
    /// The pose seen, world frame.
    pub pose: Pose<T>,
    /// How long ago it was taken, s (its latency).
    pub age: T,
    /// Standard deviation of each position coordinate, m.
    pub position_std: T,
    /// Standard deviation of the heading, rad.
    pub heading_std: T,
}

/// What one tick's update was given (kept for the replay after a late fix).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(serialize = "T: Real + serde::Serialize", deserialize = "T: Real + serde::Deserialize<'de>"))
)]
struct Tick<T: Real, const N: usize> {
    dt: T,
    /// The wheel speeds (NaN for a wheel left out) and their slip residual; `None` when no
    /// wheel was measured.
    wheels: Option<(SVector<T, N>, SVector<T, N>)>,
    gyro: Option<T>,
    /// The state and covariance after this tick's update.
    state: State<T>,
    covariance: Cov<T>,
}

/// The estimate: pose and twist with their uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate<T> {
    /// The pose (heading wrapped to `(-pi, pi]`).
    pub pose: Pose<T>,
    /// The body twist.
    pub twist: Twist<T>,
    /// The gyro's bias, rad/s.
    pub gyro_bias: T,
    /// The covariance of `(x, y, heading)`.
    pub pose_covariance: SMatrix<T, 3, 3>,
    /// True while the robot was judged to slide as a whole this tick.
    pub sliding: bool,
}

/// The largest magnitude a restored snapshot's state may hold (m, rad, m/s, rad/s), and the
/// largest standard deviation of its covariance: beyond them the numbers are corrupt, not
/// a robot's (1e9 m is beyond the Moon).
const SNAPSHOT_BOUND: f64 = 1e9;

/// Whether `p` can be a covariance: finite, symmetric (to rounding), variances within
/// `[0, SNAPSHOT_BOUND^2]`, and every correlation within `[-1, 1]` (to rounding; a necessary
/// condition of positive semi-definiteness, what a restore can check without a factorisation).
fn covariance_ok<T: Real>(p: &Cov<T>) -> bool {
    let tol = nalgebra::convert::<f64, T>(1e-4);
    let bound = nalgebra::convert::<f64, T>(SNAPSHOT_BOUND * SNAPSHOT_BOUND);
    (0..S).all(|i| {
        let pii = p[(i, i)];
        pii.is_finite()
            && pii >= T::zero()
            && pii <= bound
            && (0..S).all(|j| {
                let (pij, pji, pjj) = (p[(i, j)], p[(j, i)], p[(j, j)]);
                let scale = crate::real::sqrt(pii * pjj);
                pij.is_finite() && (pij - pji).abs() <= tol * scale && pij * pij <= (T::one() + tol) * pii * pjj
            })
    })
}

/// What a [`PoseEstimator`] holds beyond its layout and configuration: the state (pose,
/// twist, gyro bias), its covariance, the heading's unit vector and the history of ticks for
/// late fixes. From [`PoseEstimator::snapshot`], for [`PoseEstimator::restore`]; with the
/// `serde` feature it serialises (a validated restore: a snapshot read back is checked there).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(serialize = "T: Real + serde::Serialize", deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct EstimatorSnapshot<T: Real, const N: usize, const H: usize> {
    x: State<T>,
    p: Cov<T>,
    heading: Heading<T>,
    /// What the position's sum holds below the last bits of `x[0]` and `x[1]` (Kahan), m.
    residual: Vector2<T>,
    #[cfg_attr(
        feature = "serde",
        serde(
            serialize_with = "crate::serde_impls::serialize_array",
            deserialize_with = "crate::serde_impls::deserialize_array"
        )
    )]
    history: [Option<Tick<T, N>>; H],
    newest: usize,
    sliding: bool,
}

/// The pose estimator of an `N`-wheel robot, with a history of `H` ticks for late fixes
/// (48 ms at 1 kHz by default: SSL-Vision's latency is about 30 ms). Each tick of history
/// holds about `2N + 60` scalars (about 270 bytes at f32, N = 4), so firmware sizes `H` to its
/// camera's latency; omni-sim's simulated firmware and omnidrive use 512 (0.51 s).
#[derive(Clone, Debug, PartialEq)]
pub struct PoseEstimator<T: Real, const N: usize, const H: usize = 48> {
    config: EstimatorConfig<T>,
    d: SMatrix<T, N, 3>,
    /// The diagonal of the projector `P = I - D D+`.
    p_diag: SVector<T, N>,
    /// The wheels' least-squares turn rate per wheel speed, the third row of `D+`, and that
    /// turn rate's variance per (m/s)^2 of wheel noise, `(D^T D)^-1` at (2, 2): the layout's
    /// own numbers, computed once (the tick used to invert `D^T D` twice).
    omega_row: SVector<T, N>,
    omega_gain: T,
    x: State<T>,
    p: Cov<T>,
    heading: Heading<T>,
    /// What the position's sum holds below the last bits of `x[0]` and `x[1]` (Kahan), m.
    residual: Vector2<T>,
    history: [Option<Tick<T, N>>; H],
    /// Index of the newest entry of the history ring.
    newest: usize,
    sliding: bool,
}

impl<T: Real, const N: usize, const H: usize> PoseEstimator<T, N, H> {
    /// An estimator for `layout` starting at `pose` (known to `position_std` m and
    /// `heading_std` rad), at rest.
    ///
    /// # Errors
    /// The configuration's error ([`EstimatorConfig::validate`]), or
    /// [`Error::OutOfRange`] if a standard deviation is negative or not finite,
    /// [`Error::NonFinite`] if a coordinate of the pose is.
    pub fn new(
        layout: &Layout<T, N>,
        config: EstimatorConfig<T>,
        pose: Pose<T>,
        position_std: T,
        heading_std: T,
    ) -> Result<Self, Error> {
        config.validate()?;
        in_range(position_std, "position_std", 0.0, f64::INFINITY)?;
        in_range(heading_std, "heading_std", 0.0, f64::INFINITY)?;
        finite(pose.x, "pose.x")?;
        finite(pose.y, "pose.y")?;
        finite(pose.heading, "pose.heading")?;
        let mut x = State::zeros();
        x[0] = pose.x;
        x[1] = pose.y;
        x[2] = wrap_angle(pose.heading);
        let small: T = nalgebra::convert(1e-6);
        let diag = SVector::<T, S>::from([
            position_std * position_std,
            position_std * position_std,
            heading_std * heading_std,
            small,
            small,
            small,
            config.gyro_bias * config.gyro_bias,
        ]);
        Ok(Self {
            config,
            d: *layout.velocity_coupling(),
            p_diag: layout.projector().diagonal(),
            omega_row: layout.velocity_coupling_pinv().row(2).transpose(),
            omega_gain: (layout.velocity_coupling().transpose() * layout.velocity_coupling())
                .try_inverse()
                .map_or(T::zero(), |inv| inv[(2, 2)]),
            x,
            p: Cov::from_diagonal(&diag),
            heading: Heading::from_angle(pose.heading),
            residual: Vector2::zeros(),
            history: [None; H],
            newest: 0,
            sliding: false,
        })
    }

    /// What the estimator has learnt, to store it and [`Self::restore`] it later (omnidrive's
    /// pickle): its size is fixed by `N` and `H`, whatever the estimator has seen.
    pub fn snapshot(&self) -> EstimatorSnapshot<T, N, H> {
        EstimatorSnapshot {
            x: self.x,
            p: self.p,
            heading: self.heading,
            residual: self.residual,
            history: self.history,
            newest: self.newest,
            sliding: self.sliding,
        }
    }

    /// Takes up a [`Self::snapshot`] taken of an estimator of the same layout and
    /// configuration (this one's are kept: the layout's numbers are not in a snapshot).
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming the part of a snapshot that holds a NaN or an infinity
    /// where none can be (`"snapshot.state"`, `"snapshot.covariance"`, `"snapshot.heading"`,
    /// `"snapshot.history"`), [`Error::OutOfRange`] for a heading that is not a unit vector
    /// (or whose compensated sum holds more than 1e-6 rad below the angle's last bit)
    /// or a history index beyond `H`. The estimator is unchanged then.
    pub fn restore(&mut self, snapshot: &EstimatorSnapshot<T, N, H>) -> Result<(), Error> {
        let s = snapshot;
        let all_finite = |v: &[T]| v.iter().all(|x| x.is_finite());
        let check = |ok: bool, what| if ok { Ok(()) } else { Err(Error::NonFinite { what, wheel: None }) };
        let out_of_range = |what| Error::OutOfRange { what, wheel: None, min: -SNAPSHOT_BOUND, max: SNAPSHOT_BOUND };
        let bounded = |x: &State<T>| {
            all_finite(x.as_slice()) && x.iter().all(|v| v.abs() <= nalgebra::convert::<f64, T>(SNAPSHOT_BOUND))
        };
        check(all_finite(s.x.as_slice()), "snapshot.state")?;
        if !bounded(&s.x) {
            return Err(out_of_range("snapshot.state"));
        }
        check(all_finite(s.p.as_slice()), "snapshot.covariance")?;
        if !covariance_ok(&s.p) {
            return Err(out_of_range("snapshot.covariance"));
        }
        let (cos, sin) = (s.heading.cos(), s.heading.sin());
        check(s.heading.is_finite(), "snapshot.heading")?;
        // The compensated sums' residuals are below a unit of their values (2.4e-7 rad of the
        // heading in f32; 1e-6 of the position, or a micrometre near the origin).
        in_range(s.heading.residual(), "snapshot.heading", -1e-6, 1e-6)?;
        for k in 0..2 {
            let bound = s.x[k].abs() * nalgebra::convert::<f64, T>(1e-6) + nalgebra::convert::<f64, T>(1e-6);
            check(s.residual[k].is_finite(), "snapshot.residual")?;
            if s.residual[k].abs() > bound {
                return Err(Error::OutOfRange { what: "snapshot.residual", wheel: None, min: -1e-6, max: 1e-6 });
            }
        }
        in_range(cos * cos + sin * sin, "snapshot.heading", 1.0 - 1e-4, 1.0 + 1e-4)?;
        // The angle and its unit vector tell the same heading (within 2.8e-6 rad in f32 since
        // the unit vector is taken from the angle every 64 turns; 2e-2 before 0.3): a pickle
        // that disagrees by more than 1e-3 rad is corrupt.
        in_range(wrap_angle(s.heading.angle() - crate::real::atan2(sin, cos)), "snapshot.heading", -1e-3, 1e-3)?;
        if s.newest >= H.max(1) {
            return Err(Error::OutOfRange {
                what: "snapshot.newest",
                wheel: None,
                min: 0.0,
                max: (H.max(1) - 1) as f64,
            });
        }
        // Wheel speeds may be NaN (a wheel left out that tick), nothing else may.
        let tick_ok = |t: &Tick<T, N>| {
            t.dt.is_finite()
                && t.dt > T::zero()
                && t.wheels
                    .is_none_or(|(m, r)| m.iter().chain(r.iter()).all(|x| x.is_finite() || x.partial_cmp(x).is_none()))
                && t.gyro.is_none_or(|g| g.is_finite())
                && bounded(&t.state)
                && covariance_ok(&t.covariance)
        };
        check(s.history.iter().flatten().all(tick_ok), "snapshot.history")?;
        self.x = s.x;
        self.p = s.p;
        self.heading = s.heading;
        self.residual = s.residual;
        self.history = s.history;
        self.newest = s.newest;
        self.sliding = s.sliding;
        Ok(())
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate<T> {
        Estimate {
            pose: Pose { x: self.x[0], y: self.x[1], heading: self.heading.angle() },
            twist: Twist::new(self.x[3], self.x[4], self.x[5]),
            gyro_bias: self.x[6],
            pose_covariance: self.p.fixed_view::<3, 3>(0, 0).into_owned(),
            sliding: self.sliding,
        }
    }

    /// The heading with its unit vector (for field-relative commands, without trigonometry).
    pub fn heading(&self) -> &Heading<T> {
        &self.heading
    }

    /// The state `(x, y, heading, vx, vy, omega, bias)` and its covariance.
    pub fn state(&self) -> (&SVector<T, 7>, &SMatrix<T, 7, 7>) {
        (&self.x, &self.p)
    }

    /// One tick of `dt` s: predict, then fuse the measured wheel speeds (m/s), their slip
    /// residual (`P m`, filtered, e.g. [`crate::Controller::slip_residual`]; zeros to trust
    /// every wheel alike) and a gyro rate (rad/s).
    ///
    /// A measurement that is not finite is left out and the rest still used: a wheel whose
    /// speed is not finite is left out and the other wheels fused (a dropped sample, every
    /// speed NaN, leaves the prediction and the gyro), a residual that is not finite weights
    /// every wheel alike, a non-finite gyro rate leaves the wheels, and with nothing the state
    /// is predicted through the tick (time passes; the covariance grows). Returns `true` when every
    /// measurement given was used, `false` when one was left out; `dt` not finite and
    /// positive changes nothing and returns `false`.
    pub fn update(&mut self, wheel_speeds: &SVector<T, N>, residual: &SVector<T, N>, gyro: Option<T>, dt: T) -> bool {
        if !(dt.is_finite() && dt > T::zero()) {
            return false;
        }
        let finite = |v: &SVector<T, N>| v.iter().all(|x| x.is_finite());
        // A wheel whose speed is not finite is left out and the others fused; a residual
        // that is not finite weights every wheel alike.
        let (all_wheels, residual_ok) = (finite(wheel_speeds), finite(residual));
        let wheels = wheel_speeds
            .iter()
            .any(|x| x.is_finite())
            .then(|| (*wheel_speeds, if residual_ok { *residual } else { SVector::zeros() }));
        let gyro_used = gyro.filter(|g| g.is_finite());
        let complete = all_wheels && residual_ok && gyro_used.is_some() == gyro.is_some();
        self.tick(dt, wheels.as_ref(), gyro_used);
        let state_ok = self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite());
        if !state_ok {
            // Unreachable for finite inputs; never let a NaN stay in the state.
            self.recover();
            return false;
        }
        self.newest = (self.newest + 1) % H.max(1);
        if let Some(slot) = self.history.get_mut(self.newest) {
            *slot = Some(Tick { dt, wheels, gyro: gyro_used, state: self.x, covariance: self.p });
        }
        complete
    }

    /// Fuses a pose fix taken `fix.age` s ago: applied at the tick it was taken, the ticks
    /// since replayed. Returns `false` (and changes nothing) for a non-finite fix, a negative
    /// age, or one older than the history.
    pub fn fuse_pose(&mut self, fix: &PoseFix<T>) -> bool {
        let p = &fix.pose;
        let ok = [p.x, p.y, p.heading, fix.age, fix.position_std, fix.heading_std].iter().all(|v| v.is_finite())
            && fix.age >= T::zero()
            && fix.position_std > T::zero()
            && fix.heading_std > T::zero();
        if !ok {
            return false;
        }
        // Walk back through the history until the ticks' durations cover the age.
        let mut back = 0usize;
        let mut elapsed = T::zero();
        let half_tick = |t: &Tick<T, N>| t.dt / nalgebra::convert::<f64, T>(2.0);
        loop {
            let idx = (self.newest + H - back) % H;
            let Some(Some(t)) = self.history.get(idx) else { return back == 0 && self.fix_now(fix) };
            if elapsed + half_tick(t) >= fix.age {
                break;
            }
            elapsed += t.dt;
            back += 1;
            if back >= H {
                return false;
            }
        }
        if back == 0 {
            return self.fix_now(fix);
        }
        // The state after the tick of the stamp; apply the fix there; replay the rest.
        let idx = (self.newest + H - back) % H;
        let Some(Some(at)) = self.history.get(idx).copied() else { return false };
        let (saved_x, saved_p, saved_heading, saved_residual) = (self.x, self.p, self.heading, self.residual);
        self.x = at.state;
        self.p = at.covariance;
        self.heading = Heading::from_angle(self.x[2]);
        // The fix moves the pose by far more than the bits the sums kept.
        self.residual = Vector2::zeros();
        self.apply_fix(fix);
        for step in (0..back).rev() {
            let i = (self.newest + H - step) % H;
            let Some(Some(t)) = self.history.get(i).copied() else { break };
            self.tick(t.dt, t.wheels.as_ref(), t.gyro);
            if let Some(Some(slot)) = self.history.get_mut(i) {
                slot.state = self.x;
                slot.covariance = self.p;
            }
        }
        if !(self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())) {
            (self.x, self.p, self.heading, self.residual) = (saved_x, saved_p, saved_heading, saved_residual);
            return false;
        }
        true
    }

    fn fix_now(&mut self, fix: &PoseFix<T>) -> bool {
        // A finite but absurd fix (1e308 m) can overflow the innovation: refused, the state
        // kept, as in the replay path.
        let (saved_x, saved_p, saved_heading) = (self.x, self.p, self.heading);
        self.apply_fix(fix);
        if !(self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())) {
            (self.x, self.p, self.heading) = (saved_x, saved_p, saved_heading);
            return false;
        }
        if let Some(Some(slot)) = self.history.get_mut(self.newest) {
            slot.state = self.x;
            slot.covariance = self.p;
        }
        true
    }

    /// Back to a valid state after a numerical failure: the pose kept where finite, the rest
    /// reset, the covariance wide.
    fn recover(&mut self) {
        let c = &self.config;
        for v in self.x.iter_mut() {
            if !v.is_finite() {
                *v = T::zero();
            }
        }
        let big: T = nalgebra::convert(1.0);
        self.p = Cov::from_diagonal(&SVector::<T, S>::from([big, big, big, big, big, big, c.gyro_bias * c.gyro_bias]));
        self.heading = Heading::from_angle(self.x[2]);
        self.residual = Vector2::zeros();
        self.history = [None; H];
    }

    /// Predict over `dt`, then the wheel and gyro updates.
    /// Predict over `dt`, then fuse what was measured: the wheels `(m, residual)` and the gyro.
    fn tick(&mut self, dt: T, wheels: Option<&(SVector<T, N>, SVector<T, N>)>, gyro: Option<T>) {
        self.predict(dt);
        match wheels {
            Some((m, residual)) => self.fuse_wheels(m, residual, gyro),
            // No wheels: nothing tells the robot slides as a whole.
            None => self.sliding = false,
        }
        if let Some(g) = gyro {
            let mut h = SVector::<T, S>::zeros();
            h[5] = T::one();
            h[6] = T::one();
            let predicted = self.x[5] + self.x[6];
            self.scalar_update(&h, g - predicted, self.config.gyro * self.config.gyro);
        }
        self.settle();
    }

    /// The wheel speeds' scalar updates, each wheel's noise raised by its slip, all of them
    /// by the slide derate when the gyro and the wheels disagree on the turn rate.
    fn fuse_wheels(&mut self, m: &SVector<T, N>, residual: &SVector<T, N>, gyro: Option<T>) {
        let c = self.config;
        // The robot slides as a whole when the gyro and the wheels' least-squares turn rate
        // disagree beyond their noise (with every wheel: the least squares need them all).
        let wheel_omega = self.wheel_turn_rate(m);
        let all_wheels = m.iter().all(|s| s.is_finite());
        self.sliding = match gyro {
            Some(g) if all_wheels => {
                let bias_var = self.p[(6, 6)];
                let sigma2 = c.gyro * c.gyro + bias_var + self.omega_variance_of_wheels(m);
                let gap = g - self.x[6] - wheel_omega;
                gap * gap > c.slide_threshold * c.slide_threshold * sigma2
            }
            _ => false,
        };
        let derate = if self.sliding { c.slide_derate } else { T::one() };
        let d = self.d;
        let energy = residual.norm_squared();
        let tiny: T = nalgebra::convert(1e-9);
        let p_diag = self.p_diag;
        for (((row, s), r), pkk) in d.row_iter().zip(m.iter()).zip(residual.iter()).zip(p_diag.iter()) {
            if !s.is_finite() {
                continue;
            }
            let base = c.wheel_speed + c.wheel_speed_relative * s.abs();
            // The slip of this wheel alone that explains the residual, times its share of it.
            let slip = if *pkk > tiny && energy > T::zero() {
                let share = *r * *r / (*pkk * energy);
                (*r / *pkk).abs() * share
            } else {
                T::zero()
            };
            let sigma = base + c.slip_gain * slip;
            let mut h = SVector::<T, S>::zeros();
            h[3] = row[0];
            h[4] = row[1];
            h[5] = row[2];
            let predicted = h.dot(&self.x);
            self.scalar_update(&h, *s - predicted, sigma * sigma * derate);
        }
    }

    /// The wheels' least-squares turn rate, `(D+ m)_omega`.
    fn wheel_turn_rate(&self, m: &SVector<T, N>) -> T {
        self.omega_row.dot(m)
    }

    /// The variance of that turn rate for the sample's wheel noise.
    fn omega_variance_of_wheels(&self, m: &SVector<T, N>) -> T {
        let c = &self.config;
        let base = c.wheel_speed + c.wheel_speed_relative * m.amax();
        self.omega_gain * base * base
    }

    /// The motion model: constant body twist over `dt` (the SE(2) exponential), white
    /// acceleration noise, a random walk of the bias.
    fn predict(&mut self, dt: T) {
        let (vx, vy, w) = (self.x[3], self.x[4], self.x[5]);
        let th = w * dt;
        let (a, b) = se2_coefficients(th);
        let (c, s) = (self.heading.cos(), self.heading.sin());
        // Body displacement and its derivatives.
        let (dx, dy) = ((a * vx - b * vy) * dt, (b * vx + a * vy) * dt);
        // The position as a compensated sum (Kahan), as the odometry's: in f32 the plain sum
        // lost 5.8e-3 of ten minutes at 0.1 m/s without fixes (59.654 m for 60.000).
        let step = Vector2::new(c * dx - s * dy, s * dx + c * dy) + self.residual;
        let before = Vector2::new(self.x[0], self.x[1]);
        let sum = before + step;
        self.residual = step - (sum - before);
        (self.x[0], self.x[1]) = (sum.x, sum.y);
        self.heading.turn_with(th, (a, b));
        self.x[2] = self.heading.angle();
        // The Jacobian is I + E with E nonzero only in rows 0..3, columns 2..6 (the SE(2)
        // coefficients' own dependence on omega is second order): P' = F P F^T + Q without
        // the full 7x7 products.
        let half: T = nalgebra::convert(0.5);
        let (ddx_dvx, ddy_dvx) = (a * dt, b * dt);
        let (ddx_dvy, ddy_dvy) = (-b * dt, a * dt);
        let (ddx_dw, ddy_dw) = (-vy * dt * dt * half, vx * dt * dt * half);
        let e = SMatrix::<T, 3, 4>::new(
            -(s * dx + c * dy),
            c * ddx_dvx - s * ddy_dvx,
            c * ddx_dvy - s * ddy_dvy,
            c * ddx_dw - s * ddy_dw, //
            c * dx - s * dy,
            s * ddx_dvx + c * ddy_dvx,
            s * ddx_dvy + c * ddy_dvy,
            s * ddx_dw + c * ddy_dw, //
            T::zero(),
            T::zero(),
            T::zero(),
            dt,
        );
        // G = E P (3 x 7): rows 0..3 of F P - P.
        let g: SMatrix<T, 3, S> = e * self.p.fixed_view::<4, S>(2, 0);
        // F P F^T = P + [G; 0] + [G; 0]^T + [G E^T (3x3) in the corner].
        let gee = g.fixed_view::<3, 4>(0, 2) * e.transpose();
        for i in 0..3 {
            for j in 0..S {
                let v = g[(i, j)];
                self.p[(i, j)] += v;
                self.p[(j, i)] += v;
            }
            for j in 0..3 {
                self.p[(i, j)] += gee[(i, j)];
            }
        }
        let cfg = &self.config;
        let qa = cfg.acceleration * cfg.acceleration * dt * dt;
        let qw = cfg.angular_acceleration * cfg.angular_acceleration * dt * dt;
        let qb = cfg.gyro_bias_walk * cfg.gyro_bias_walk * dt;
        // The wheels' systematic error (radii, angles) moves the pose by a share of the
        // distance that no number of wheel samples averages out.
        let qd = cfg.odometry_drift * cfg.odometry_drift * (vx * vx + vy * vy) * dt;
        self.p[(0, 0)] += qd;
        self.p[(1, 1)] += qd;
        self.p[(3, 3)] += qa;
        self.p[(4, 4)] += qa;
        self.p[(5, 5)] += qw;
        self.p[(6, 6)] += qb;
    }

    /// The pose fix as three scalar updates (heading innovation wrapped).
    fn apply_fix(&mut self, fix: &PoseFix<T>) {
        let (sp, sh) = (fix.position_std * fix.position_std, fix.heading_std * fix.heading_std);
        self.inflate_for(fix, sp);
        for (k, z, r) in [(0usize, fix.pose.x, sp), (1, fix.pose.y, sp), (2, fix.pose.heading, sh)] {
            let mut h = SVector::<T, S>::zeros();
            h[k] = T::one();
            let innovation = if k == 2 { wrap_angle(z - self.x[2]) } else { z - self.x[k] };
            self.scalar_update(&h, innovation, r);
        }
        self.settle();
    }

    /// Covariance matching: a fix whose position innovation is improbable under the
    /// filter's covariance (its normalised square beyond the gate) shows that the wheels have
    /// misled it more than it believed (slip that the residual cannot see: every wheel of a
    /// four-wheel robot spinning together). The pose's standard deviations are scaled by
    /// `sqrt(nis / gate)` (and its correlations with the twist and bias kept: `P' = D P D`),
    /// so that the fix is taken as far as the evidence says.
    fn inflate_for(&mut self, fix: &PoseFix<T>, sp: T) {
        let gate = self.config.fix_gate;
        let (a, b, d) = (self.p[(0, 0)] + sp, self.p[(0, 1)], self.p[(1, 1)] + sp);
        let det = a * d - b * b;
        if det <= T::zero() || !det.is_finite() {
            return;
        }
        let (ex, ey) = (fix.pose.x - self.x[0], fix.pose.y - self.x[1]);
        let nis = (d * ex * ex - (b + b) * ex * ey + a * ey * ey) / det;
        if nis <= gate || !nis.is_finite() {
            return;
        }
        let f = crate::real::sqrt(nis / gate);
        let mut scale = SVector::<T, S>::repeat(T::one());
        scale[0] = f;
        scale[1] = f;
        for i in 0..S {
            for j in 0..S {
                self.p[(i, j)] = self.p[(i, j)] * scale[i] * scale[j];
            }
        }
    }

    /// A scalar Kalman update with measurement row `h` (nonzero in `rows` only), innovation
    /// `nu`, variance `r`. The heading's unit vector follows in [`Self::settle`].
    fn scalar_update(&mut self, h: &SVector<T, S>, nu: T, r: T) {
        let mut ph = SVector::<T, S>::zeros();
        for (j, hj) in h.iter().enumerate() {
            if *hj != T::zero() {
                ph += crate::real::column(&self.p, j) * *hj;
            }
        }
        let s = h.dot(&ph) + r;
        if !s.is_finite() || s <= T::zero() {
            return;
        }
        let k = ph / s;
        self.x += k * nu;
        // P - K h P = P - (P h)(P h)^T / s: symmetric by construction.
        self.p -= k * ph.transpose();
    }

    /// After a tick's updates: the heading's unit vector turned by the updates' correction of
    /// the angle, and the covariance symmetrised against rounding.
    fn settle(&mut self) {
        let turn = wrap_angle(self.x[2] - self.heading.angle());
        if turn.abs() > T::zero() {
            self.heading.turn(turn);
        }
        self.x[2] = self.heading.angle();
        self.p = (self.p + self.p.transpose()) * nalgebra::convert::<f64, T>(0.5);
    }
}
