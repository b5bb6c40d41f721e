//! Rigid-body dynamics of the robot: the force coupling matrix `C` and its pseudoinverse.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::error::{Error, finite, in_range, positive};
use crate::layout::Layout;
use crate::motion::Acceleration;
use crate::real::Real;

/// A robot: a wheel layout with a mass and a moment of inertia about its centre.
///
/// By virtual work the wheel forces `f` (N, along each drive direction) give the
/// generalised force `D^T f = (Fx, Fy, tau)`, so the accelerations are `a = C f` with the
/// **force coupling matrix** `C = M^-1 D^T`, `M = diag(m, m, I)`. The least-norm (least
/// energy) forces for an acceleration are `f = C+ a = (D+)^T M a`: the same 3x3 inverse
/// serves kinematics and dynamics. The centre of mass is taken at the layout's origin.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot<T: Real, const N: usize> {
    layout: Layout<T, N>,
    mass: T,
    inertia: T,
    wheel_mass: T,
    c: SMatrix<T, 3, N>,
    c_pinv: SMatrix<T, N, 3>,
    turning: Matrix3<T>,
}

impl<T: Real, const N: usize> Robot<T, N> {
    /// A robot of `mass` kg with moment of inertia `I = alpha m R^2`, `R` the layout's
    /// radius. `alpha = 1/2` is a homogeneous disc, `1` a ring at the wheels. Any
    /// `alpha > 0` is accepted: mass outside the wheel circle (bumpers, a kicker) gives
    /// `alpha > 1`, as the paper itself remarks.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] when `mass` or `alpha` is not a strictly
    /// positive number, [`Error::OutOfRange`] when `mass` lies outside `[1e-3, 1e6]` kg or
    /// `alpha` outside `[1e-3, 1e3]`.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Error, Layout, Robot};
    ///
    /// let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08)?;
    /// let robot = Robot::with_alpha(layout.clone(), 2.5, 0.5)?; // a 2.5 kg disc
    /// assert!((robot.inertia() - 0.5 * 2.5 * 0.08 * 0.08).abs() < 1e-15);
    /// let err = Robot::with_alpha(layout, -2.5, 0.5);
    /// assert!(matches!(err, Err(Error::NonPositive { what: "mass", .. })));
    /// # Ok::<(), Error>(())
    /// ```
    pub fn with_alpha(layout: Layout<T, N>, mass: T, alpha: T) -> Result<Self, Error> {
        let alpha = positive(alpha, "alpha")?;
        in_range(alpha, "alpha", 1e-3, 1e3)?;
        let mass = positive(mass, "mass")?;
        let r = layout.radius();
        Self::with_inertia(layout, mass, alpha * mass * r * r)
    }

    /// A robot of `mass` kg with moment of inertia `inertia` kg m^2 about its centre.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] when `mass` or `inertia` is not a strictly
    /// positive number, [`Error::OutOfRange`] when `mass` lies outside `[1e-3, 1e6]` kg or
    /// `inertia` outside `[1e-15, 1e12]` kg m^2.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{Layout, Robot};
    ///
    /// let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08)?;
    /// let robot = Robot::with_inertia(layout, 2.5, 0.012)?; // measured on a torsion pendulum
    /// assert!((robot.alpha() - 0.012 / (2.5 * 0.08 * 0.08)).abs() < 1e-12);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn with_inertia(layout: Layout<T, N>, mass: T, inertia: T) -> Result<Self, Error> {
        // Beyond these a robot is a typo (a gram to a thousand tonnes), and the accelerations
        // of bounded forces would overflow.
        let mass = positive(mass, "mass")?;
        in_range(mass, "mass", 1e-3, 1e6)?;
        let inertia = positive(inertia, "inertia")?;
        in_range(inertia, "inertia", 1e-15, 1e12)?;
        let mut robot = Self {
            layout,
            mass,
            inertia,
            wheel_mass: T::zero(),
            c: SMatrix::zeros(),
            c_pinv: SMatrix::zeros(),
            turning: Matrix3::identity(),
        };
        robot.couple()?;
        Ok(robot)
    }

    /// The same robot with spinning wheels: `wheel_mass` (kg) is each wheel's inertia seen at
    /// its rim, `(J_wheel + G^2 J_rotor) / r^2` (for geared motors often a third of the
    /// robot's mass or more). Without slip the wheels add `wheel_mass D^T D` to the mass
    /// matrix, so `C = (M + wheel_mass D^T D)^-1 D^T` with `f` the motors' rim forces
    /// (torque / wheel radius); the paper's `C` is the case `wheel_mass = 0`. Feeding forward
    /// with this model removes the lag that the wheels' inertia otherwise causes. (Traction
    /// limits are then compared with these motor forces, which include the wheels' own
    /// inertial share: on the safe side.)
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `wheel_mass`, [`Error::NonPositive`] for a negative one.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Layout, Robot};
    ///
    /// let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08)?;
    /// let plain = Robot::with_alpha(layout, 2.5, 0.5)?;
    /// let geared = plain.clone().with_wheel_mass(0.4)?;
    /// // The same motor forces accelerate the robot less when its wheels must spin up too.
    /// let f = Vector4::new(1.0, -1.0, -1.0, 1.0);
    /// assert!(geared.accelerations(&f).ax < plain.accelerations(&f).ax);
    /// assert!(plain.with_wheel_mass(-0.4).is_err());
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn with_wheel_mass(mut self, wheel_mass: T) -> Result<Self, Error> {
        if finite(wheel_mass, "wheel_mass")? < T::zero() {
            return Err(Error::NonPositive { what: "wheel_mass", wheel: None });
        }
        self.wheel_mass = wheel_mass;
        self.couple()?;
        Ok(self)
    }

    /// `C = M_eff^-1 D^T` and `C+ = (D+)^T M_eff` with `M_eff = diag(m, m, I) + wheel_mass D^T D`
    /// (symmetric positive definite, so one closed-form 3x3 inverse), and the turning
    /// coupling `M_eff^-1 M`.
    fn couple(&mut self) -> Result<(), Error> {
        let d = self.layout.velocity_coupling();
        let body = Matrix3::from_diagonal(&nalgebra::Vector3::new(self.mass, self.mass, self.inertia));
        let m = body + d.transpose() * d * self.wheel_mass;
        let m_inv = m.try_inverse().ok_or(Error::RankDeficient)?;
        self.c = m_inv * d.transpose();
        self.c_pinv = self.layout.velocity_coupling_pinv().transpose() * m;
        self.turning = m_inv * body;
        Ok(())
    }

    /// The turning coupling `M_eff^-1 M` (3 x 3; the identity without wheel mass).
    ///
    /// A robot that turns at `omega` while moving at `v` (body frame) needs the generalised
    /// force `D^T f = M_eff dv/dt + M (omega x v)`: the body's mass needs the centripetal
    /// force, the wheels do not (steady turning does not change their speeds, `s = D v`).
    /// In the terms of `C` the forces are therefore `f = C+ (dv/dt + M_eff^-1 M (omega x v))`.
    pub fn turning_coupling(&self) -> &Matrix3<T> {
        &self.turning
    }

    /// The acceleration, in the terms of `C` (so that `f = C+ a`), that gives the body-frame
    /// velocity derivative `dv_dt` while the robot moves with `twist`: `dv_dt` plus
    /// [`Self::turning_coupling`] times `omega x v = (-omega vy, omega vx, 0)`.
    #[must_use]
    pub fn acceleration_for(&self, dv_dt: &Acceleration<T>, twist: &crate::motion::Twist<T>) -> Acceleration<T> {
        Acceleration::from_vector(&(dv_dt.to_vector() + self.turning_acceleration(twist)))
    }

    /// [`Self::turning_coupling`] times `omega x v = (-omega vy, omega vx, 0)` for the body
    /// twist `twist`: what steady turning adds to the acceleration in the terms of `C`
    /// (m/s^2, rad/s^2). The third component of `omega x v` is zero, so two columns suffice.
    #[must_use]
    pub fn turning_acceleration(&self, twist: &crate::motion::Twist<T>) -> Vector3<T> {
        let turn = nalgebra::Vector2::new(-twist.omega * twist.vy, twist.omega * twist.vx);
        self.turning.fixed_columns::<2>(0) * turn
    }

    /// Each wheel's inertia seen at its rim, kg (0 unless [`Self::with_wheel_mass`]).
    pub fn wheel_mass(&self) -> T {
        self.wheel_mass
    }

    /// The wheel layout.
    pub fn layout(&self) -> &Layout<T, N> {
        &self.layout
    }

    /// Mass, kg.
    pub fn mass(&self) -> T {
        self.mass
    }

    /// Moment of inertia about the centre, kg m^2.
    pub fn inertia(&self) -> T {
        self.inertia
    }

    /// `alpha = I / (m R^2)`.
    pub fn alpha(&self) -> T {
        let r = self.layout.radius();
        self.inertia / (self.mass * r * r)
    }

    /// The force coupling matrix `C` (3 x N): accelerations `= C f`.
    pub fn force_coupling(&self) -> &SMatrix<T, 3, N> {
        &self.c
    }

    /// Its pseudoinverse `C+ = (D+)^T M` (N x 3): least-norm forces `= C+ a`.
    pub fn force_coupling_pinv(&self) -> &SMatrix<T, N, 3> {
        &self.c_pinv
    }

    /// The accelerations `a = C f` (m/s^2, m/s^2, rad/s^2) that wheel forces `f` (N)
    /// give, without slip.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Layout, Robot};
    ///
    /// let phi = 30f64.to_radians();
    /// let robot = Robot::with_alpha(Layout::<f64, 4>::symmetric4(phi, 0.08)?, 2.5, 0.5)?;
    /// // Forces (1, -1, -1, 1) N push the paper's robot straight forward: 4 cos(phi) / m.
    /// let a = robot.accelerations(&Vector4::new(1.0, -1.0, -1.0, 1.0));
    /// assert!((a.ax - 4.0 * phi.cos() / 2.5).abs() < 1e-12);
    /// assert!(a.ay.abs() < 1e-12 && a.omega_dot.abs() < 1e-12);
    /// // Forces in the kernel (1, -1, 1, -1) move nothing.
    /// let a = robot.accelerations(&Vector4::new(1.0, -1.0, 1.0, -1.0));
    /// assert!(a.to_vector().norm() < 1e-12);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn accelerations(&self, forces: &SVector<T, N>) -> Acceleration<T> {
        Acceleration::from_vector(&(self.c * forces))
    }

    /// The least-norm wheel forces (N) for an acceleration: `f = C+ a`. They contain no
    /// component in the kernel of `C`, so no energy is spent on wheels working against
    /// each other; every other solution is `f + g` with `g` in the kernel, and longer.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Acceleration, Layout, Robot};
    ///
    /// let phi = 30f64.to_radians();
    /// let robot = Robot::with_alpha(Layout::<f64, 4>::symmetric4(phi, 0.08)?, 2.5, 0.5)?;
    /// let f = robot.forces(&Acceleration::new(1.0, 0.0, 0.0)); // 1 m/s^2 forward
    /// // Least energy: (m / 4 cos phi) (1, -1, -1, 1), nothing in the kernel (1, -1, 1, -1).
    /// let k = 2.5 / (4.0 * phi.cos());
    /// assert!((f - Vector4::new(k, -k, -k, k)).norm() < 1e-12);
    /// assert!((robot.accelerations(&f).ax - 1.0).abs() < 1e-12);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn forces(&self, acceleration: &Acceleration<T>) -> SVector<T, N> {
        self.c_pinv * acceleration.to_vector()
    }

    /// Wheel-speed increments (m/s) when forces `f` (N) act for `dt` s without slip:
    /// `dm = dt D C f` (the paper's `dt D C_alpha f`).
    #[must_use]
    pub fn wheel_speed_increments(&self, forces: &SVector<T, N>, dt: T) -> SVector<T, N> {
        self.layout.velocity_coupling() * (self.c * forces) * dt
    }
}
