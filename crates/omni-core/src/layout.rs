//! Validated wheel layouts and their kinematics: `D`, `D+`, the consistency projector.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, finite, in_range, positive};
use crate::motion::Twist;
use crate::pinv;
use crate::real::{self, Real};
use crate::wheel::{MAX_ROLLER_ANGLE_DEG, Wheel};

pub use crate::pinv::min_reciprocal_condition;

/// A validated layout of `N >= 3` Swedish wheels with its velocity coupling matrix.
///
/// Construction does all the heavy work (validation, `D`, `D+`, the kernel basis); every
/// per-sample method afterwards is a small matrix-vector product without allocation.
///
/// Conventions: body frame x forward, y left; twists `(vx, vy, omega)` in m/s, m/s,
/// rad/s; wheel speeds are rim speeds in m/s, positive along each wheel's drive direction,
/// in the order the wheels were given (presets document theirs).
#[derive(Clone, Debug, PartialEq)]
pub struct Layout<T: Real, const N: usize> {
    wheels: [Wheel<T>; N],
    radius: T,
    d: SMatrix<T, N, 3>,
    d_pinv: SMatrix<T, 3, N>,
    /// Columns `0..N-3`: an orthonormal basis of the kernel of `D^T` (= of `C`).
    kernel: SMatrix<T, N, N>,
}

impl<T: Real, const N: usize> Layout<T, N> {
    /// A layout from arbitrary wheels. The robot radius `R` (used by `alpha` in
    /// [`crate::Robot::with_alpha`] and to scale the rotation column for the conditioning
    /// test) is the mean distance of the contact points from the centre.
    ///
    /// Fails with a typed [`Error`] when a number is not finite, a roller angle exceeds
    /// [`MAX_ROLLER_ANGLE_DEG`], or the wheels cannot produce every planar motion.
    ///
    /// Fewer than three wheels can never drive omnidirectionally, and are rejected at
    /// compile time:
    ///
    /// ```compile_fail
    /// use omni_core::{Layout, Wheel};
    /// let w = Wheel::new(1.0_f64, 0.0, 1.0, 0.0);
    /// let _ = Layout::from_wheels([w, w]); // N = 2: does not compile
    /// ```
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a NaN or infinite position or angle, [`Error::RollerAngle`] for a
    /// roller angle beyond [`MAX_ROLLER_ANGLE_DEG`], [`Error::NonPositive`] when every wheel sits
    /// at the centre, [`Error::OutOfRange`] for a position coordinate beyond
    /// [`MAX_WHEEL_DISTANCE`] or a mean distance from the centre below [`MIN_RADIUS`],
    /// [`Error::RankDeficient`] when the wheels cannot produce every planar motion (or only
    /// through a badly conditioned `D`).
    ///
    /// # Examples
    ///
    /// ```
    /// use core::f64::consts::FRAC_PI_2;
    /// use omni_core::{Error, Layout, Twist, Wheel};
    ///
    /// // Three omni wheels 10 cm from the centre, each driving tangentially (counter-clockwise).
    /// let at = |deg: f64| {
    ///     let a = deg.to_radians();
    ///     Wheel::new(0.1 * a.cos(), 0.1 * a.sin(), a + FRAC_PI_2, 0.0)
    /// };
    /// let layout = Layout::from_wheels([at(90.0), at(210.0), at(330.0)])?;
    /// assert!((layout.radius() - 0.1).abs() < 1e-12);
    /// // Turning on the spot at 1 rad/s: every rim moves at R omega = 0.1 m/s.
    /// let m = layout.wheel_speeds(&Twist::new(0.0, 0.0, 1.0));
    /// assert!(m.iter().all(|s| (s - 0.1).abs() < 1e-12));
    ///
    /// // Three wheels that all drive along x cannot move the robot sideways.
    /// let along_x = |y: f64| Wheel::new(0.0, y, 0.0, 0.0);
    /// let err = Layout::from_wheels([along_x(0.1), along_x(0.0), along_x(-0.1)]);
    /// assert!(matches!(err, Err(Error::RankDeficient)));
    /// # Ok::<(), Error>(())
    /// ```
    pub fn from_wheels(wheels: [Wheel<T>; N]) -> Result<Self, Error> {
        check_wheels(&wheels)?;
        let mean = wheels.iter().fold(T::zero(), |acc, w| acc + real::norm(&w.position))
            / nalgebra::convert::<f64, T>(N as f64);
        let radius = positive(mean, "mean wheel distance from the centre")?;
        Self::build(wheels, radius, None)
    }

    /// The paper's layout: radial wheels whose motor axes point out at `axis_angles`
    /// (rad, from the body x axis), `distances` m from the centre, with `roller_angles`
    /// (rad, 0 for omni wheels). `D` then has rows `(-sin th, cos th, R)`.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] for a distance that is not strictly positive, and every error of
    /// [`Self::from_wheels`].
    ///
    /// # Examples
    ///
    /// ```
    /// use core::f64::consts::PI;
    /// use omni_core::{Error, Layout};
    ///
    /// // Three omni wheels 9 cm out, motor axes at 60, 180 and 300 degrees.
    /// let layout = Layout::<f64, 3>::radial([PI / 3.0, PI, 5.0 * PI / 3.0], [0.09; 3], [0.0; 3])?;
    /// assert_eq!(layout.n(), 3);
    /// // The paper's rows (-sin th, cos th, R):
    /// let d = layout.velocity_coupling();
    /// assert!((d[(1, 0)] - (-PI.sin())).abs() < 1e-12 && (d[(1, 1)] - PI.cos()).abs() < 1e-12);
    /// assert!((d[(1, 2)] - 0.09).abs() < 1e-12);
    ///
    /// let at_centre = Layout::<f64, 3>::radial([0.0, 2.0, 4.0], [0.09, 0.0, 0.09], [0.0; 3]);
    /// assert!(matches!(at_centre, Err(Error::NonPositive { .. })));
    /// # Ok::<(), Error>(())
    /// ```
    pub fn radial(axis_angles: [T; N], distances: [T; N], roller_angles: [T; N]) -> Result<Self, Error> {
        let mut wheels = [Wheel::new(T::zero(), T::zero(), T::zero(), T::zero()); N];
        for (k, wheel) in wheels.iter_mut().enumerate() {
            let (theta, r, gamma) = (get(&axis_angles, k), get(&distances, k), get(&roller_angles, k));
            positive(r, "wheel distance")?;
            *wheel = Wheel::radial(theta, r, gamma);
        }
        Self::from_wheels(wheels)
    }

    /// `N` radial omni wheels at equal spacing and equal distance `radius` m: wheel `k`'s
    /// contact point lies at the angle `offset + 2 pi k / N` rad from the x axis,
    /// counter-clockwise. `N = 3` is the three-wheel ("kiwi") robot.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `offset`, [`Error::NonPositive`] for a `radius` that
    /// is not strictly positive.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// let kiwi = Layout::<f32, 3>::regular(0.1, 0.0)?;
    /// // Turning on the spot at 2 rad/s: every rim moves at R omega = 0.2 m/s.
    /// let m = kiwi.wheel_speeds(&Twist::new(0.0, 0.0, 2.0));
    /// assert!(m.iter().all(|s| (s - 0.2).abs() < 1e-6));
    /// assert!(Layout::<f32, 3>::regular(-0.1, 0.0).is_err());
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn regular(radius: T, offset: T) -> Result<Self, Error> {
        finite(offset, "offset")?;
        let step = T::two_pi() / nalgebra::convert::<f64, T>(N as f64);
        let mut angles = [T::zero(); N];
        for (k, a) in angles.iter_mut().enumerate() {
            *a = offset + step * nalgebra::convert::<f64, T>(k as f64);
        }
        let mut layout = Self::radial(angles, [radius; N], [T::zero(); N])?;
        layout.radius = radius;
        Ok(layout)
    }

    /// Shared tail of every constructor: `D`, its conditioning, `D+` (closed form when the
    /// caller has one), and the kernel basis.
    fn build(wheels: [Wheel<T>; N], radius: T, closed_form: Option<SMatrix<T, 3, N>>) -> Result<Self, Error> {
        const { assert!(N >= 3, "an omnidirectional robot needs at least three wheels") };
        // Every constructor ends here: the presets build their wheels themselves.
        check_wheels(&wheels)?;
        in_range(radius, "robot radius", MIN_RADIUS, MAX_WHEEL_DISTANCE)?;
        let mut d = SMatrix::<T, N, 3>::zeros();
        for (k, wheel) in wheels.iter().enumerate() {
            d.set_row(k, &wheel.coupling_row());
        }
        if !d.iter().all(|x| x.is_finite()) {
            return Err(Error::NonFinite { what: "wheel geometry", wheel: None });
        }
        if !pinv::spans_every_motion(&d, radius) {
            return Err(Error::RankDeficient);
        }
        let d_pinv = match closed_form {
            Some(p) => p,
            None => pinv::general(&d).ok_or(Error::RankDeficient)?,
        };
        let projector = SMatrix::<T, N, N>::identity() - d * d_pinv;
        let kernel = orthonormal_columns(&projector, N - 3);
        Ok(Self { wheels, radius, d, d_pinv, kernel })
    }

    /// The number of wheels, `N`.
    pub const fn n(&self) -> usize {
        N
    }

    /// The wheels, in order.
    pub fn wheels(&self) -> &[Wheel<T>; N] {
        &self.wheels
    }

    /// The robot radius `R` in m: the preset's radius, else the mean wheel distance.
    pub fn radius(&self) -> T {
        self.radius
    }

    /// The velocity coupling matrix `D` (N x 3): wheel speeds `= D (vx, vy, omega)`.
    pub fn velocity_coupling(&self) -> &SMatrix<T, N, 3> {
        &self.d
    }

    /// Its pseudoinverse `D+` (3 x N), `D+ D = I`: twist `= D+ wheel_speeds`.
    pub fn velocity_coupling_pinv(&self) -> &SMatrix<T, 3, N> {
        &self.d_pinv
    }

    /// The projector `P = I - D D+` (N x N) onto wheel speeds that no rigid motion makes.
    #[must_use]
    pub fn projector(&self) -> SMatrix<T, N, N> {
        SMatrix::<T, N, N>::identity() - self.d * self.d_pinv
    }

    /// The dimension of the kernel of `D^T` (= of the force coupling matrix `C`): `N - 3`.
    pub const fn kernel_dim(&self) -> usize {
        N - 3
    }

    /// The `k`-th vector (`k < N - 3`) of an orthonormal basis of the kernel of `D^T`.
    ///
    /// These wheel-space directions are what a rigid motion can never produce (the slip
    /// residual lives in their span) and, as forces, what moves nothing and only wastes
    /// energy. For the symmetric robot the single vector is `(1,-1,1,-1)/2`. Each vector's
    /// first component of magnitude above `1/(2N)` is made positive, so the basis is
    /// reproducible.
    #[must_use]
    pub fn kernel_vector(&self, k: usize) -> Option<SVector<T, N>> {
        (k < N - 3).then(|| real::column(&self.kernel, k))
    }

    /// Wheel speeds (m/s) for a twist: `m = D v`.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// let phi = 30f32.to_radians();
    /// let layout = Layout::<f32, 4>::symmetric4(phi, 0.08)?;
    /// // Sideways (to the left) at 1 m/s: sin(phi) (1, 1, -1, -1).
    /// let m = layout.wheel_speeds(&Twist::new(0.0, 1.0, 0.0));
    /// let s = phi.sin();
    /// for (got, want) in m.iter().zip([s, s, -s, -s]) {
    ///     assert!((got - want).abs() < 1e-6);
    /// }
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn wheel_speeds(&self, twist: &Twist<T>) -> SVector<T, N> {
        self.d * twist.to_vector()
    }

    /// The least-squares twist for measured wheel speeds: `v = D+ m`. For consistent speeds
    /// it is exact; otherwise it is the twist whose wheel speeds are nearest to `m`.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// let layout = Layout::<f32, 4>::symmetric4(30f32.to_radians(), 0.08)?;
    /// let driven = Twist::new(1.0, 0.5, 2.0);
    /// let measured = layout.wheel_speeds(&driven); // what the encoders report, m/s
    /// let back = layout.twist(&measured);
    /// assert!((back.to_vector() - driven.to_vector()).norm() < 1e-5);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn twist(&self, wheel_speeds: &SVector<T, N>) -> Twist<T> {
        Twist::from_vector(&(self.d_pinv * wheel_speeds))
    }

    /// The slip residual `P m = m - D D+ m` (m/s): zero for wheel speeds that a rigid motion
    /// produces, the inconsistent part otherwise. For the symmetric robot it is
    /// `(v1 - v2 + v3 - v4)/4 * (1,-1,1,-1)`.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Layout, Twist};
    ///
    /// let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08)?;
    /// let mut m = layout.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
    /// assert!(layout.slip_residual(&m).norm() < 1e-12); // a rigid motion: consistent
    /// m[0] += 0.2; // wheel 1 spins 0.2 m/s too fast
    /// // (v1 - v2 + v3 - v4)/4 (1, -1, 1, -1) = 0.05 (1, -1, 1, -1)
    /// let r = layout.slip_residual(&m);
    /// assert!((r - Vector4::new(0.05, -0.05, 0.05, -0.05)).norm() < 1e-12);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn slip_residual(&self, wheel_speeds: &SVector<T, N>) -> SVector<T, N> {
        wheel_speeds - self.make_consistent(wheel_speeds)
    }

    /// The nearest consistent wheel speeds `D D+ m` (orthogonal projection; the paper's
    /// Section 10 correction).
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08)?;
    /// let mut m = layout.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
    /// m[0] += 0.2; // wheel 1 slips
    /// let fixed = layout.make_consistent(&m);
    /// assert!(layout.slip_residual(&fixed).norm() < 1e-12); // consistent now
    /// assert!((fixed - (m - layout.slip_residual(&m))).norm() < 1e-12); // the residual removed
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn make_consistent(&self, wheel_speeds: &SVector<T, N>) -> SVector<T, N> {
        self.d * (self.d_pinv * wheel_speeds)
    }

    /// True when the slip residual's Euclidean norm is at most `tolerance` m/s. Non-finite
    /// speeds are never consistent.
    #[must_use]
    pub fn is_consistent(&self, wheel_speeds: &SVector<T, N>, tolerance: T) -> bool {
        let r = real::norm(&self.slip_residual(wheel_speeds));
        r.is_finite() && r <= tolerance
    }
}

impl<T: Real> Layout<T, 4> {
    /// The paper's symmetric four-wheel robot (Fig. 3): omni wheels at distance `radius` m,
    /// motor axes at `phi` rad from the paper's horizontal. Wheel order is the paper's:
    /// 1 front-right, 2 front-left, 3 rear-left, 4 rear-right. In our frame the motor axes
    /// lie at `phi - pi/2, pi/2 - phi, pi/2 + phi, -pi/2 - phi`, and driving forward
    /// (`vx = 1`) gives wheel speeds `cos(phi) (1,-1,-1,1)`. `D+` is the closed form
    /// [`pinv::symmetric4`].
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `phi`, [`Error::NonPositive`] for a `radius` that is
    /// not strictly positive, [`Error::RankDeficient`] when `phi` puts all motor axes on one line
    /// (`phi = 0` or `pi/2`, or too close to it).
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Error, Layout, Twist};
    ///
    /// let phi = 30f64.to_radians();
    /// let robot = Layout::<f64, 4>::symmetric4(phi, 0.08)?;
    /// // Forward at 1 m/s: the paper's pattern (1, -1, -1, 1), times cos(phi).
    /// let m = robot.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
    /// let c = phi.cos();
    /// assert!((m - Vector4::new(c, -c, -c, c)).norm() < 1e-12);
    /// // At phi = 0 every motor axis lies on the y axis: the robot cannot drive sideways.
    /// assert!(matches!(Layout::<f64, 4>::symmetric4(0.0, 0.08), Err(Error::RankDeficient)));
    /// # Ok::<(), Error>(())
    /// ```
    pub fn symmetric4(phi: T, radius: T) -> Result<Self, Error> {
        Self::asymmetric4_with(phi, phi, radius, pinv::symmetric4(phi, radius))
    }

    /// The paper's asymmetric four-wheel robot (Section 6, Fig. 8): front motor axes at
    /// `phi`, rear at `theta` rad from the paper's horizontal, same wheel order as
    /// [`Self::symmetric4`]. `D+` is the (corrected) closed form [`pinv::asymmetric4`].
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite angle, [`Error::NonPositive`] for a `radius` that is
    /// not strictly positive, [`Error::RankDeficient`] when the angles leave the robot unable to
    /// produce every planar motion.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// // Front motor axes at 30 degrees, rear ones at 45 degrees (the paper's Fig. 8).
    /// let robot = Layout::<f64, 4>::asymmetric4(30f64.to_radians(), 45f64.to_radians(), 0.08)?;
    /// let speeds = robot.wheel_speeds(&Twist::new(0.5, -0.2, 1.0));
    /// let back = robot.twist(&speeds); // the closed-form D+ inverts D exactly
    /// assert!((back.vx - 0.5).abs() < 1e-12 && (back.vy + 0.2).abs() < 1e-12 && (back.omega - 1.0).abs() < 1e-12);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn asymmetric4(phi: T, theta: T, radius: T) -> Result<Self, Error> {
        Self::asymmetric4_with(phi, theta, radius, pinv::asymmetric4(phi, theta, radius))
    }

    fn asymmetric4_with(phi: T, theta: T, radius: T, closed_form: SMatrix<T, 3, 4>) -> Result<Self, Error> {
        finite(phi, "phi")?;
        finite(theta, "theta")?;
        positive(radius, "robot radius")?;
        let h = T::frac_pi_2();
        let wheels = [
            Wheel::radial(phi - h, radius, T::zero()),
            Wheel::radial(h - phi, radius, T::zero()),
            Wheel::radial(h + theta, radius, T::zero()),
            Wheel::radial(-h - theta, radius, T::zero()),
        ];
        check_wheels(&wheels)?;
        Self::build(wheels, radius, Some(closed_form))
    }

    /// A mecanum robot with wheels at `(+-half_length, +-half_width)` m, order FL, FR, RL,
    /// RR, all driving forward, rollers in the standard X arrangement (seen from above the
    /// rollers touching the floor form an X): `gamma = +45` degrees for FL and RR, `-45` for FR
    /// and RL. Wheel speeds then equal WPILib's `MecanumDriveKinematics` for the same
    /// wheel positions: FL `vx - vy - (l+w) omega`, FR `vx + vy + (l+w) omega`,
    /// RL `vx + vy - (l+w) omega`, RR `vx - vy + (l+w) omega`.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] (or [`Error::NonFinite`]) for a half length or width that is not a
    /// strictly positive number.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Twist};
    ///
    /// let (l, w) = (0.2, 0.15);
    /// let robot = Layout::<f64, 4>::mecanum(l, w)?;
    /// let (vx, vy, omega) = (1.0, 0.5, 0.3);
    /// let m = robot.wheel_speeds(&Twist::new(vx, vy, omega));
    /// // WPILib's MecanumDriveKinematics, wheel order FL, FR, RL, RR:
    /// let k = l + w;
    /// let wpilib = [vx - vy - k * omega, vx + vy + k * omega, vx + vy - k * omega, vx - vy + k * omega];
    /// for (ours, theirs) in m.iter().zip(wpilib) {
    ///     assert!((ours - theirs).abs() < 1e-12);
    /// }
    /// assert!(Layout::<f64, 4>::mecanum(-0.2, 0.15).is_err());
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn mecanum(half_length: T, half_width: T) -> Result<Self, Error> {
        let (l, w) = (positive(half_length, "half_length")?, positive(half_width, "half_width")?);
        let q = T::frac_pi_4();
        Self::from_wheels([
            Wheel::new(l, w, T::zero(), q),
            Wheel::new(l, -w, T::zero(), -q),
            Wheel::new(-l, w, T::zero(), -q),
            Wheel::new(-l, -w, T::zero(), q),
        ])
    }
}

/// The largest coordinate of a wheel's position, m: a robot is smaller than a kilometre, and
/// this bound keeps every per-sample result finite for inputs up to 1e30 (f64) or 1e15 (f32).
pub const MAX_WHEEL_DISTANCE: f64 = 1e3;
/// The smallest mean distance of the wheels from the centre, m (0.1 mm): below it the
/// rotation row of `D+`, of order `1 / R`, turns rounding into angular speed.
pub const MIN_RADIUS: f64 = 1e-4;

/// Finite numbers and roller angles in range.
fn check_wheels<T: Real, const N: usize>(wheels: &[Wheel<T>; N]) -> Result<(), Error> {
    let limit: T = nalgebra::convert(MAX_ROLLER_ANGLE_DEG.to_radians());
    for (k, w) in wheels.iter().enumerate() {
        // A wheel a kilometre from the centre is a typo, and its coupling rows would overflow
        // the products of the per-sample functions long before f64 does.
        finite(w.position.x, "wheel position")?;
        finite(w.position.y, "wheel position")?;
        in_range(w.position.x, "wheel position", -MAX_WHEEL_DISTANCE, MAX_WHEEL_DISTANCE).map_err(|e| e.at_wheel(k))?;
        in_range(w.position.y, "wheel position", -MAX_WHEEL_DISTANCE, MAX_WHEEL_DISTANCE).map_err(|e| e.at_wheel(k))?;
        finite(w.drive_angle, "drive angle")?;
        if finite(w.roller_angle, "roller angle")?.abs() > limit {
            return Err(Error::RollerAngle { wheel: k });
        }
    }
    Ok(())
}

/// Element `k` of an array, or zero; `k < N` at every call site, this only keeps the
/// crate free of panicking index operations.
fn get<T: Real, const N: usize>(a: &[T; N], k: usize) -> T {
    a.get(k).copied().unwrap_or_else(T::zero)
}

/// An orthonormal basis of the column space of the projector `p` (rank `count`), by
/// greedy modified Gram-Schmidt: each round takes the remaining column of largest norm.
/// The result holds the basis in columns `0..count` and zeros elsewhere.
fn orthonormal_columns<T: Real, const N: usize>(p: &SMatrix<T, N, N>, count: usize) -> SMatrix<T, N, N> {
    let mut rest = *p;
    let mut basis = SMatrix::<T, N, N>::zeros();
    for k in 0..count {
        let (best, norm) = (0..N)
            .map(|j| (j, real::sqrt(real::column(&rest, j).norm_squared())))
            .fold((0, T::zero()), |acc, c| if c.1 > acc.1 { c } else { acc });
        if norm <= T::zero() {
            break;
        }
        let mut v = real::column(&rest, best) / norm;
        let tiny = nalgebra::convert::<f64, T>(0.5 / N as f64);
        if let Some(first) = v.iter().copied().find(|x| x.abs() > tiny)
            && first < T::zero()
        {
            v.neg_mut();
        }
        for mut col in rest.column_iter_mut() {
            let c = v.dot(&col);
            col.axpy(-c, &v, T::one());
        }
        if let Some(mut b) = basis.column_iter_mut().nth(k) {
            b.copy_from(&v);
        }
    }
    basis
}
