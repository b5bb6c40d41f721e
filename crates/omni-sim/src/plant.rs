//! The plant: a planar rigid body on N Swedish wheels, each driven by a brushed DC motor
//! through a gearbox, with one friction cone per contact, free rollers with bearing
//! friction, load transfer, wheel lift, tip-over, a battery with internal resistance and
//! integer encoders.
//!
//! # The integrator
//!
//! Fixed step `h`, deterministic. The motor currents follow the exact solution of
//! `L di/dt = V - R i - e` over the step with the back-EMF `e` of the wheel speed at the
//! end of the step, so the electrical time constant never limits the step. The mechanics
//! are **backward (implicit) Euler**: the body's velocity, the wheels' speeds and the
//! rollers' spin at the end of the step are the unique minimiser of the strictly convex
//!
//! ```text
//! Phi(x) = 1/2 |x - x_0|^2_M + h sum_i [ mu N_i (|sigma_i|_eps - eps)  (contact i)
//!                                        + B_i(rho_i)                   (roller bearing i)
//!                                        + U_i(w_i) ]                   (motor, gearbox, friction)
//! ```
//!
//! with `sigma_i` the slip velocity of contact i (chassis contact point, minus the rim, plus
//! the roller's spin), `|s|_eps = sqrt(|s|^2 + eps^2)` the regularised Coulomb law of the
//! whole contact (drive and roller forces share one friction cone `|F| <= mu N`), and the
//! potentials whose gradients are the bearing friction and the motor torque through the
//! gearbox. The gearbox's loss is friction in the mesh proportional to the torque it
//! transmits, set-valued at rest like the contacts' and regularised like them (over
//! [`GEAR_SLIP_SHARE`] of `slip_speed`): the wheel gets `eta` of the rotor's torque while
//! the motor drives it, the rotor `eta` of the wheel's while it brakes, anything between at
//! rest, so a wheel near stall passes a torque continuous in its speed. Its
//! stationarity conditions are exactly the implicit Euler equations of motion; Newton's
//! method with a backtracking line search finds it (no step size, friction stiffness or
//! `slip_speed` makes it unstable). The error is first order in `h`.
//!
//! The motors' back-EMF is that of the step's mean wheel speed and the positions advance by
//! the trapezoidal rule, so that for smooth motion the forces are the step's mean forces
//! and positions are second-order accurate; where the friction law is stiff the implicit
//! step is what keeps it stable.
//!
//! Every force acts on both bodies it joins, and the energy balance closes exactly, step by
//! step (see [`Energy`]): the change of kinetic energy equals the motors' shaft work minus
//! the friction in the gearboxes, the contacts and the roller bearings.

use nalgebra::{Matrix2, Matrix3, SVector, Vector2, Vector3};
use omni_core::traction::{GRAVITY, LoadTransferModel, normal_loads_with};
use omni_core::{Acceleration, Layout, Twist};

use crate::scenario::{FloorSpec, PatchSpec};

/// Regularisation speed of the motors' Coulomb friction, rad/s at the motor.
pub const MOTOR_FRICTION_SPEED: f64 = 1.0;

/// The gearbox's friction is regularised over this share of the floor's `slip_speed`
/// (referred to the rim, `slip_speed / r` rad/s at the wheel): a gear mesh is far stiffer than
/// a tyre, so a wheel held by the floor creeps in its tyre, not in its gear, and passes the
/// torque a real gear motor passes at stall, `eta T` (at the creep `u` of a pushing wheel
/// the gear gives about `eta + (1 - eta) share slip_speed / u` of `T`: 0.2 % of `T` more
/// than `eta T` at half the grip, where `u` is about `slip_speed / 2`).
pub const GEAR_SLIP_SHARE: f64 = 1e-2;

/// The largest number of Newton iterations per step (each reduces the error quadratically
/// near the solution; 1 or 2 are typical, a few more at a stick-slip transition).
const MAX_NEWTON: usize = 50;

/// One drive: a brushed DC motor, its gearbox, the wheel it turns and the wheel's encoder.
#[derive(Clone, Debug, PartialEq)]
pub struct Drive {
    /// Terminal resistance, ohm.
    pub resistance: f64,
    /// Terminal inductance, H.
    pub inductance: f64,
    /// Torque constant, N m / A.
    pub torque_constant: f64,
    /// Back-EMF constant, V s / rad.
    pub back_emf_constant: f64,
    /// Motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Gearbox efficiency, by power direction (motoring: the wheel gets `eta` of the motor's
    /// power; braking: the motor gets `eta` of the wheel's).
    pub efficiency: f64,
    /// Viscous friction at the motor shaft, N m s / rad.
    pub viscous_friction: f64,
    /// Coulomb friction at the motor shaft, N m.
    pub coulomb_friction: f64,
    /// Current limit of the driver, A.
    pub current_limit: f64,
    /// Wheel radius, m.
    pub wheel_radius: f64,
    /// Wheel plus rotor inertia seen at the wheel (`J_w + G^2 J_rotor`), kg m^2.
    pub inertia: f64,
    /// Encoder ticks per radian of the wheel.
    pub ticks_per_rad: f64,
}

/// One wheel's geometry in the body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact point, m.
    pub position: Vector2<f64>,
    /// Unit drive direction `d`.
    pub drive: Vector2<f64>,
    /// Unit free direction of the rollers `n` (along which the contact point moves when
    /// only the roller turns): `-sin(gamma) d + cos(gamma) a`.
    pub free: Vector2<f64>,
}

impl Contact {
    /// From a wheel's contact point, drive angle and roller angle (rad).
    pub fn new(x: f64, y: f64, drive_angle: f64, roller_angle: f64) -> Self {
        let d = Vector2::new(drive_angle.cos(), drive_angle.sin());
        let a = Vector2::new(d.y, -d.x);
        let (sg, cg) = roller_angle.sin_cos();
        Self { position: Vector2::new(x, y), drive: d, free: d * (-sg) + a * cg }
    }
}

/// The battery and the supply bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Battery {
    /// Open-circuit voltage, V.
    pub voltage: f64,
    /// Internal resistance (cells, wiring, connectors), ohm.
    pub resistance: f64,
}

/// The fixed physical parameters.
#[derive(Clone, Debug)]
pub struct Params<const N: usize> {
    /// The nominal layout (contact points for the load transfer).
    pub layout: Layout<f64, N>,
    /// The wheels as built (drive angles may differ from the nominal layout).
    pub contacts: [Contact; N],
    /// The drives.
    pub drives: [Drive; N],
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia, kg m^2.
    pub inertia: f64,
    /// Centre of mass height, m.
    pub com_height: f64,
    /// The floor.
    pub floor: FloorSpec,
    /// The battery.
    pub battery: Battery,
}

/// What drives the wheels during a step.
#[derive(Clone, Copy, Debug)]
pub enum Input<const N: usize> {
    /// PWM duty cycles in `[-1, 1]` (our sign convention): each motor gets duty times the
    /// bus voltage, which sags with the battery's internal resistance.
    Duty(SVector<f64, N>),
    /// Terminal voltages, V, clamped to the bus voltage (for experiments).
    Voltages(SVector<f64, N>),
    /// Torques at the wheel axles, N m, bypassing the motors (for validation).
    Torques(SVector<f64, N>),
}

/// Per-wheel fault state the plant obeys.
#[derive(Clone, Copy, Debug)]
pub struct WheelFaults<const N: usize> {
    /// The motor gives no torque (open circuit); the wheel still rolls.
    pub motor_failed: [bool; N],
    /// The wheel is off the floor.
    pub lifted: [bool; N],
}

impl<const N: usize> Default for WheelFaults<N> {
    fn default() -> Self {
        Self { motor_failed: [false; N], lifted: [false; N] }
    }
}

/// What happened at the contacts during the last step.
#[derive(Clone, Copy, Debug)]
pub struct Contacts<const N: usize> {
    /// The floor's force on each wheel along its drive direction, N (the rim force).
    pub forces: SVector<f64, N>,
    /// The floor's force on each wheel along the rollers' free direction, N.
    pub roller_forces: SVector<f64, N>,
    /// Normal loads, N.
    pub loads: SVector<f64, N>,
    /// Traction limits of the rim force, `mu N_i cos(gamma_i)`, N.
    pub limits: SVector<f64, N>,
    /// Slip speed of each contact (magnitude of the slip velocity), m/s.
    pub slip: SVector<f64, N>,
    /// Magnitude of each contact's force (drive and roller parts together), N: at most
    /// `mu N_i` (one friction cone per contact).
    pub magnitude: SVector<f64, N>,
}

/// Energies since the start, J. Three balances hold to rounding at every step:
///
/// * mechanical: `kinetic - kinetic_0 = shaft_work - motor_friction - contact - rollers`, each
///   power evaluated at the step's mean velocity `(x_0 + x)/2`: dotting implicit Euler's
///   equations `M (x - x_0) = h F(x)` with it gives the change of kinetic energy exactly, so
///   the integrator's own dissipation is inside these terms (they tend to the physical
///   dissipation as the step shrinks);
/// * electrical: `battery = battery_loss + copper + inductive + conversion + disconnect`;
/// * the motors: `conversion + constant_mismatch = shaft_work + gearbox` (the back-EMF's
///   power plus the difference of the two motor constants is the rotor's work, of which the
///   gearbox passes `shaft_work` to the wheels).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Drawn from the battery's cells.
    pub battery: f64,
    /// Lost in the battery's internal resistance.
    pub battery_loss: f64,
    /// Lost in the motors' windings.
    pub copper: f64,
    /// Stored in the motors' inductance (change since the start).
    pub inductive: f64,
    /// Converted by the back-EMF (`e i`).
    pub conversion: f64,
    /// `(k_t - k_e) G w i`: zero for a motor whose torque and back-EMF constants are equal.
    pub constant_mismatch: f64,
    /// Lost when a failed motor's current stopped (its inductive energy).
    pub disconnect: f64,
    /// Delivered by the gearboxes to the wheels (negative when braking).
    pub shaft_work: f64,
    /// Lost in the gearboxes (efficiency).
    pub gearbox: f64,
    /// Lost to the motors' viscous and Coulomb friction.
    pub motor_friction: f64,
    /// Lost to sliding at the contacts.
    pub contact: f64,
    /// Lost in the rollers' bearings.
    pub rollers: f64,
}

/// The robot standing on one edge of its support polygon, pitched up off its other wheels:
/// the planar model's one extra degree of freedom, entered when the zero-moment point of the
/// acceleration lagged by [`PITCH_LAG`] leaves the robot's footprint (the inertial moment
/// about that edge beats gravity's). The pitch is a rigid
/// rotation about the edge under the two moments, exact in the angle; what it neglects is
/// stated where it is integrated ([`Plant::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pitch {
    /// The edge's two wheels, on which the robot stands while it pitches (one wheel twice
    /// when it pivots about a corner).
    pub edge: (usize, usize),
    /// Pitch angle about the edge, rad (0: every wheel on the floor).
    pub angle: f64,
    /// Its rate, rad/s.
    pub rate: f64,
    /// The edge's outward unit normal, body frame.
    normal: Vector2<f64>,
    /// Distance of the centre of mass's ground point from the edge's line, m.
    lever: f64,
}

/// The time constant of the load's move onto an edge of the footprint, s: the chassis and
/// its tyres are not rigid vertically, so the weight shifts onto the edge (and back) over a
/// few milliseconds, not within one plant step. The pitch starts, and lands, on the plane's
/// acceleration lagged by this (a first-order lag); without it the pitch decided from one
/// step's acceleration switches the lifted wheels' grip off, the next step's acceleration
/// drops, and the robot flips between lifted and loaded every plant step.
pub const PITCH_LAG: f64 = 0.005;

/// A wheel's load reached zero, the robot started to pitch onto an edge, or it tipped over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiftEvent {
    /// When, s.
    pub time: f64,
    /// The wheel whose load reached zero (the first, when several did).
    pub wheel: usize,
}

/// The state that evolves.
#[derive(Clone, Debug)]
pub struct Plant<const N: usize> {
    /// Parameters.
    pub params: Params<N>,
    /// Time, s.
    pub time: f64,
    /// World position, m.
    pub position: Vector2<f64>,
    /// Heading, rad (not wrapped).
    pub heading: f64,
    /// World velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Angular speed, rad/s.
    pub omega: f64,
    /// Wheel angular speeds, rad/s (positive drives along `d_i`).
    pub wheel_speed: SVector<f64, N>,
    /// Spin of each wheel's floor roller (speed of its surface along the free direction), m/s.
    pub roller_speed: SVector<f64, N>,
    /// Wheel angles, rad.
    pub wheel_angle: SVector<f64, N>,
    /// Motor currents at the end of the step, A.
    pub current: SVector<f64, N>,
    /// Mean motor currents over the last step, A.
    pub mean_current: SVector<f64, N>,
    /// Bus voltage during the last step, V.
    pub bus_voltage: f64,
    /// Battery current during the last step, A.
    pub bus_current: f64,
    /// Body-frame acceleration of the centre of mass in the last step (for the load transfer).
    pub acceleration: Acceleration<f64>,
    /// The last step's contacts.
    pub contacts: Contacts<N>,
    /// The energy balance.
    pub energy: Energy,
    /// The first time a wheel's load reached zero (not counting lifted-wheel faults).
    pub first_lift: Option<LiftEvent>,
    /// The first time the robot pitched onto an edge of its support polygon (its zero-moment
    /// point left the polygon); the wheel is the first wheel of the edge's opposite side that
    /// lifted.
    pub first_pitch: Option<LiftEvent>,
    /// The robot pitching on an edge now (`None`: every wheel on the floor).
    pub pitch: Option<Pitch>,
    /// The largest pitch angle so far, rad.
    pub max_pitch: f64,
    /// The acceleration that drives the pitch, body frame, m/s^2: the plane's, lagged by
    /// [`PITCH_LAG`].
    pitch_push: Vector2<f64>,
    /// The robot tipped over: while it pitched, its centre of mass passed over the edge,
    /// after which gravity tips it further. The planar model ends there; the run stops. The
    /// wheel is the edge's first.
    pub tipped: Option<LiftEvent>,
    /// Gradient evaluations of the last step's solve (1 when the guess was already right).
    pub iterations: usize,
    load_model: Option<LoadTransferModel<f64, N>>,
    /// The last step's change of the unknowns and its length, for the next step's guess.
    last_change: Option<(State<N>, f64)>,
    /// `cos(gamma_i)` of each wheel (to turn the load model's limits into loads).
    drive_shares: SVector<f64, N>,
    /// `exp(-h R / L)` of each motor for the step length `.0` (steps mostly repeat).
    decay: (f64, [f64; N]),
}

/// A regularised Coulomb friction `c sign(x)`: the force `c x / (|x| + e)` and its slope
/// `c e / (|x| + e)^2` (the gradient and curvature of the convex potential
/// `c (|x| - e ln(1 + |x|/e))`; no square root).
#[inline]
fn coulomb(c: f64, e: f64, x: f64) -> (f64, f64) {
    let d = x.abs() + e;
    (c * x / d, c * e / (d * d))
}

/// The gearbox as Coulomb friction in the mesh, proportional to the torque it transmits: the
/// torque `W` it passes to the wheel from the rotor's torque `t` (both at the wheel, N m) at
/// wheel speed `w` (rad/s), and `dW/dw` given `dt = dt/dw`. `loss = 1 - eta`; the friction's
/// sign follows `w` through the regularised `|s| = |w| / (|w| + e)`, `q = 1 - loss |s|`:
///
/// * the rotor drives the wheel (`t w >= 0`): the wheel gets `W = q t`, `eta t` in motion;
/// * the wheel drives the rotor (`t w < 0`, braking): the rotor gets `q` of the wheel's
///   torque, `W = t / q`, `t / eta` in motion.
///
/// That is a friction torque `t - W` of at most `loss max(|t|, |W|)` against the motion: the
/// set-valued law (any `W` between `eta t` and `t / eta` at rest) regularised like the
/// contacts'. `W` is continuous in `w` and in `t` (both branches give `W = t` at `w = 0` and
/// `W = 0` at `t = 0`), as is `dW/dw` at `w = 0`; and `dW/dw < 0` wherever `dt/dw <= 0`, so the
/// wheel's potential stays convex and the step's minimiser unique. The friction's power
/// `(t - W) w` is never negative.
#[inline]
fn gearbox(t: f64, dt: f64, loss: f64, e: f64, w: f64) -> (f64, f64) {
    let d = w.abs() + e;
    let q = 1.0 - loss * w.abs() / d;
    // d|s|/d|w|, and t sign(w) = |t| when the rotor drives, -|t| when the wheel does.
    let slope = loss * t.abs() * e / (d * d);
    if t * w >= 0.0 { (t * q, dt * q - slope) } else { (t / q, dt / q - slope / (q * q)) }
}

/// Per-wheel data of one step: the motor's current as an affine function of the new wheel
/// speed, `i(w) = clamp(alpha - beta w, -limit, limit)`, and the rest.
#[derive(Clone, Copy, Debug, Default)]
struct WheelStep {
    /// The rotor's torque at the wheel per amp, `G k_t`, N m/A (before the gearbox's loss).
    torque_per_amp: f64,
    /// The gearbox's loss share `1 - eta` and its friction's regularisation speed, rad/s at
    /// the wheel (see [`gearbox`]).
    gear_loss: f64,
    gear_speed: f64,
    alpha: f64,
    beta: f64,
    limit: f64,
    /// An external axle torque (validation), N m.
    torque: f64,
    /// Motor in use (not failed, not torque-driven).
    powered: bool,
    viscous: f64,
    coulomb: f64,
    coulomb_speed: f64,
    /// Contact: friction limit `mu N` (0 off the floor), roller bearing friction.
    traction: f64,
    roller_viscous: f64,
    roller_coulomb: f64,
    /// World-frame geometry at the start of the step.
    p: Vector2<f64>,
    d: Vector2<f64>,
    n: Vector2<f64>,
}

impl WheelStep {
    fn current(&self, w: f64) -> f64 {
        (self.alpha - self.beta * w).clamp(-self.limit, self.limit)
    }

    /// The gradient and curvature of the wheel's potential `U(w)`: the torque the gearbox
    /// passes from the motor (its negative), an external torque (its negative), and the
    /// motor's viscous and Coulomb friction. Also returns the friction torque, and the
    /// gearbox's torque on the wheel with its slope `dW/dw` (N m, N m s/rad).
    #[inline]
    fn potential(&self, w: f64) -> (f64, f64, f64, (f64, f64)) {
        let mut shaft = (0.0, 0.0);
        if self.powered {
            let raw = self.alpha - self.beta * w;
            let k = self.torque_per_amp;
            let (t, dt) =
                if raw.abs() <= self.limit { (k * raw, -k * self.beta) } else { (k * raw.signum() * self.limit, 0.0) };
            shaft = gearbox(t, dt, self.gear_loss, self.gear_speed, w);
        }
        let (cf, cc) = coulomb(self.coulomb, self.coulomb_speed, w);
        let friction = self.viscous * w + cf;
        (friction - shaft.0 - self.torque, self.viscous + cc - shaft.1, friction, shaft)
    }

    /// The roller bearing's friction force at spin `rho` (gradient of its potential) and slope.
    #[inline]
    fn bearing(&self, rho: f64) -> (f64, f64) {
        let (g, c) = coulomb(self.roller_coulomb, 1e-3, rho);
        (g + self.roller_viscous * rho, c + self.roller_viscous)
    }
}

/// The unknowns of a step: body velocity (world), angular speed, wheel speeds, roller spins.
#[derive(Clone, Copy, Debug)]
struct State<const N: usize> {
    v: Vector2<f64>,
    omega: f64,
    w: SVector<f64, N>,
    rho: SVector<f64, N>,
}

impl<const N: usize> State<N> {
    fn add(&self, d: &State<N>, t: f64) -> State<N> {
        State { v: self.v + d.v * t, omega: self.omega + d.omega * t, w: self.w + d.w * t, rho: self.rho + d.rho * t }
    }
}

/// One wheel's part of the step's gradient and Hessian, and the forces at that point.
#[derive(Clone, Copy, Debug, Default)]
struct WheelBlock {
    /// The 2x2 Hessian block of (wheel speed, roller spin).
    a: Matrix2<f64>,
    /// The coupling of the body's velocity with it (3x2).
    coupling: nalgebra::Matrix3x2<f64>,
    /// The gradient in (wheel speed, roller spin).
    gw: Vector2<f64>,
    radius: f64,
    /// The contact's slip velocity (world frame), m/s.
    sigma: Vector2<f64>,
    /// `L sigma / |sigma|_eps`: the negative of the floor's force on the wheel, N.
    contact: Vector2<f64>,
    /// The roller bearing's friction force, N.
    bearing: f64,
    /// The motor's friction torque at the wheel, N m.
    friction: f64,
    /// The gearbox's torque on the wheel, N m, and its slope with the wheel speed, N m s/rad.
    shaft: f64,
    shaft_slope: f64,
    /// Slopes of the floor's force with the slip, `dF/dsigma = -K` (K symmetric: k11, k12,
    /// k22), N s/m; of the bearing force with the spin; of the friction torque with the speed.
    k: (f64, f64, f64),
    bearing_slope: f64,
    friction_slope: f64,
    /// The scales on which those slopes change: `|sigma|_eps`, `|rho| + e`, `|w| + e`, and
    /// the motor current's distance from its limit and from zero (A; the gearbox's law
    /// bends at zero torque).
    scales: (f64, f64, f64, f64),
    /// The wheel speed's scale of the gearbox's law, `|w| + e` (rad/s; infinite when the
    /// gearbox passes no torque): see [`GEAR_RESOLUTION`].
    gear_scale: f64,
    /// The current's slope with the wheel speed (A s/rad) in the affine region.
    current_slope: f64,
    /// The slip's derivatives: contact point (for the turn rate), `-r d` (wheel), `n` (roller).
    p: Vector2<f64>,
    ud: Vector2<f64>,
    un: Vector2<f64>,
}

impl WheelBlock {
    /// The change of the slip for the change `d` of the unknowns (wheel `k`).
    fn dsigma<const N: usize>(&self, d: &State<N>, k: usize) -> Vector2<f64> {
        Vector2::new(d.v.x - d.omega * self.p.y, d.v.y + d.omega * self.p.x) + self.ud * d.w[k] + self.un * d.rho[k]
    }
}

/// A Newton step is used as it stands, without another evaluation, when the next Newton
/// step could move no slip, roller spin or rim speed by more than this (m/s). A force law
/// that bends on the scale `s` (the contact's `|sigma|_eps`, a Coulomb law's regularisation)
/// changes its slope by the share `|d|/s` over a step `d`; the correction it leaves is about
/// `d^2 / (2 s)` in the same variable. The step's equations hold exactly for the linearised
/// forces, so the energy balance stays exact.
const LINEAR_TOLERANCE: f64 = 1e-5;

/// The gearbox's law bends over a band of wheel speeds far narrower than
/// [`LINEAR_TOLERANCE`] and [`SOLVER_TOLERANCE`] resolve (a hundredth of the tyre's, see
/// [`GEAR_SLIP_SHARE`]), so its wheel speed is resolved relative to its scale `|w| + e`: a
/// step is linearised, or the solution accepted, only when the next Newton step changes the
/// wheel speed by less than this share of it. The torque the linearised law then leaves off
/// is below `(1 - eta) |T| share^2`, 1e-5 of the torque.
const GEAR_RESOLUTION: f64 = 1e-2;

/// The step's gradient and Hessian at one point.
#[derive(Clone, Copy, Debug)]
struct Assembly<const N: usize> {
    gb: Vector3<f64>,
    hb: Matrix3<f64>,
    wheels: [WheelBlock; N],
    /// The largest contact distance from the centre, m (to express omega as a speed).
    reach: f64,
}

/// Newton's method stops when the point is within this much of the solution, in speed at
/// the contacts, m/s (estimated per unknown as gradient over curvature).
const SOLVER_TOLERANCE: f64 = 1e-8;

impl<const N: usize> Assembly<N> {
    /// True when the Newton step `d` moves no contact by more than [`SOLVER_TOLERANCE`] and
    /// no wheel by more than [`GEAR_RESOLUTION`] of its gearbox's scale: the point is then
    /// that close to the solution (convergence is quadratic).
    fn negligible(&self, d: &State<N>) -> bool {
        let body = d.v.amax().max(d.omega.abs() * self.reach);
        let wheels = self
            .wheels
            .iter()
            .enumerate()
            .fold(0.0f64, |m, (k, b)| m.max((d.w[k] * b.radius).abs()).max(d.rho[k].abs()));
        let gears = self.wheels.iter().enumerate().all(|(k, b)| d.w[k].abs() <= GEAR_RESOLUTION * b.gear_scale);
        body.max(wheels) <= SOLVER_TOLERANCE && gears
    }

    /// The Newton step, by the Schur complement onto the body's three unknowns.
    fn newton_step(&self) -> State<N> {
        let mut schur = self.hb;
        let mut rhs = -self.gb;
        let mut inverses = [Matrix2::zeros(); N];
        for (b, inv) in self.wheels.iter().zip(inverses.iter_mut()) {
            *inv = b.a.try_inverse().unwrap_or_else(Matrix2::zeros);
            let ci = b.coupling * *inv;
            schur -= ci * b.coupling.transpose();
            rhs += ci * b.gw;
        }
        let db = schur.cholesky().map_or_else(Vector3::zeros, |c| c.solve(&rhs));
        let mut dx = State { v: Vector2::new(db.x, db.y), omega: db.z, w: SVector::zeros(), rho: SVector::zeros() };
        for (k, (b, inv)) in self.wheels.iter().zip(inverses.iter()).enumerate() {
            let d = inv * (-b.gw - b.coupling.transpose() * db);
            dx.w[k] = d.x;
            dx.rho[k] = d.y;
        }
        dx
    }

    /// The assembly moved by the Newton step `d` with every force law linearised, when each
    /// moves by less than [`LINEAR_SHARE`] of its bending scale (else `None`). Its forces
    /// make the step's equations hold exactly for the linearised laws.
    /// With `check` false the laws are linearised whatever the step (for a last step too
    /// small to matter, [`Assembly::negligible`]).
    fn linearised(&self, d: &State<N>, check: bool) -> Option<Assembly<N>> {
        let mut out = *self;
        let bent = |change: f64, scale: f64| check && 0.5 * change * change / scale > LINEAR_TOLERANCE;
        for (k, b) in out.wheels.iter_mut().enumerate() {
            let (dw, drho) = (d.w[k], d.rho[k]);
            let (root, spin, speed, margin) = b.scales;
            let ok_motor =
                !check || ((b.current_slope * dw).abs() < margin && dw.abs() <= GEAR_RESOLUTION * b.gear_scale);
            if !ok_motor || bent(drho, spin) || bent(dw * b.radius, speed * b.radius) {
                return None;
            }
            if root.is_finite() {
                let ds = b.dsigma(d, k);
                if bent(ds.norm(), root) {
                    return None;
                }
                let (k11, k12, k22) = b.k;
                b.contact += Vector2::new(k11 * ds.x + k12 * ds.y, k12 * ds.x + k22 * ds.y);
                b.sigma += ds;
            }
            b.bearing += b.bearing_slope * drho;
            b.friction += b.friction_slope * dw;
            b.shaft += b.shaft_slope * dw;
        }
        Some(out)
    }

    /// The directional derivative of the objective along `d`.
    fn directional(&self, d: &State<N>) -> f64 {
        let mut s = self.gb.x * d.v.x + self.gb.y * d.v.y + self.gb.z * d.omega;
        for (k, b) in self.wheels.iter().enumerate() {
            s += b.gw.x * d.w[k] + b.gw.y * d.rho[k];
        }
        s
    }
}

impl<const N: usize> Plant<N> {
    /// At rest at the origin, heading 0.
    pub fn new(params: Params<N>) -> Self {
        let zero = SVector::<f64, N>::zeros();
        let load_model = LoadTransferModel::new(&params.layout, params.mass, params.com_height, 1.0).ok();
        let drive_shares = omni_core::traction::drive_shares(&params.layout);
        let battery = params.battery.voltage;
        Self {
            params,
            time: 0.0,
            position: Vector2::zeros(),
            heading: 0.0,
            velocity: Vector2::zeros(),
            omega: 0.0,
            wheel_speed: zero,
            roller_speed: zero,
            wheel_angle: zero,
            current: zero,
            mean_current: zero,
            bus_voltage: battery,
            bus_current: 0.0,
            acceleration: Acceleration::zero(),
            contacts: Contacts {
                forces: zero,
                roller_forces: zero,
                loads: zero,
                limits: zero,
                slip: zero,
                magnitude: zero,
            },
            energy: Energy::default(),
            first_lift: None,
            first_pitch: None,
            pitch: None,
            max_pitch: 0.0,
            pitch_push: Vector2::zeros(),
            tipped: None,
            iterations: 0,
            load_model,
            last_change: None,
            drive_shares,
            decay: (f64::NAN, [0.0; N]),
        }
    }

    /// The body twist.
    pub fn body_twist(&self) -> Twist<f64> {
        let (s, c) = self.heading.sin_cos();
        let v = self.velocity;
        Twist::new(c * v.x + s * v.y, -s * v.x + c * v.y, self.omega)
    }

    /// Sets the body twist and rolls every wheel with it (no slip).
    pub fn set_body_twist(&mut self, twist: &Twist<f64>) {
        let (s, c) = self.heading.sin_cos();
        self.velocity = Vector2::new(c * twist.vx - s * twist.vy, s * twist.vx + c * twist.vy);
        self.omega = twist.omega;
        for (k, contact) in self.params.contacts.iter().enumerate() {
            let p = contact.position;
            let vc = Vector2::new(twist.vx - twist.omega * p.y, twist.vy + twist.omega * p.x);
            // No slip: the rim supplies the part along d that the rollers cannot (sigma = 0
            // with vc = s d - rho n, solved for s and rho).
            let det = contact.drive.x * contact.free.y - contact.drive.y * contact.free.x;
            let s = (vc.x * contact.free.y - vc.y * contact.free.x) / det;
            let rho = -(contact.drive.x * vc.y - contact.drive.y * vc.x) / det;
            self.wheel_speed[k] = s / self.params.drives[k].wheel_radius;
            self.roller_speed[k] = rho;
        }
    }

    /// Rim speeds, m/s.
    pub fn rim_speeds(&self) -> SVector<f64, N> {
        SVector::from_fn(|k, _| self.wheel_speed[k] * self.params.drives[k].wheel_radius)
    }

    /// Kinetic energy of body and wheels, J.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.params;
        let wheels: f64 = (0..N).map(|k| 0.5 * p.drives[k].inertia * self.wheel_speed[k].powi(2)).sum();
        0.5 * p.mass * self.velocity.norm_squared() + 0.5 * p.inertia * self.omega * self.omega + wheels
    }

    /// Energy stored in the motors' inductances, J.
    pub fn inductive_energy(&self) -> f64 {
        (0..N).map(|k| 0.5 * self.params.drives[k].inductance * self.current[k].powi(2)).sum()
    }

    /// The friction coefficient under a world point.
    fn mu_at(floor: &FloorSpec, point: Vector2<f64>) -> f64 {
        let inside =
            |p: &&PatchSpec| point.x >= p.x_min && point.x <= p.x_max && point.y >= p.y_min && point.y <= p.y_max;
        floor.patches.iter().rev().find(inside).map_or(floor.mu, |p| p.mu)
    }

    /// Normal loads for the last acceleration (shared among the wheels on the floor), and
    /// whether its zero-moment point lies outside the robot's footprint (the robot starts to
    /// pitch).
    fn normal_loads(&self, on_floor: &[bool; N]) -> (SVector<f64, N>, bool) {
        let p = &self.params;
        let a = &self.acceleration;
        if on_floor.iter().all(|x| *x)
            && let Some(model) = &self.load_model
        {
            // The linear model (mu = 1, no roller share): N = limits / cos(gamma); faster to
            // take the cos from the layout's drive shares once, but they are 1 for omni
            // wheels, so divide them out exactly.
            let loads = model.limits(&p.layout, a).component_div(&self.drive_shares);
            if loads.iter().all(|n| *n > 0.0) {
                return (loads, false);
            }
        }
        let loads =
            normal_loads_with(&p.layout, p.mass, p.com_height, a, on_floor).unwrap_or_else(|_| SVector::zeros());
        // Outside: the zero-moment point (where the floor's total force must act) of the
        // pitch's lagged acceleration lies outside every triangle of the footprint's wheels.
        let zmp = -self.pitch_push * (p.com_height / GRAVITY);
        // The robot's footprint: every wheel, a fault-lifted one too (see `pitch_edge`).
        let pts: Vec<Vector2<f64>> = p.layout.wheels().iter().map(|w| w.position).collect();
        let mut inside = false;
        'outer: for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                for k in j + 1..pts.len() {
                    if in_triangle(&zmp, &pts[i], &pts[j], &pts[k]) {
                        inside = true;
                        break 'outer;
                    }
                }
            }
        }
        (loads, !inside && pts.len() >= 3)
    }

    /// Advances by `h` s.
    pub fn step(&mut self, input: &Input<N>, faults: &WheelFaults<N>, h: f64) {
        let p = &self.params;
        let mut on_floor = faults.lifted.map(|l| !l);
        let (mut loads, outside) = match self.pitch {
            Some(_) => (SVector::zeros(), false),
            None => self.normal_loads(&on_floor),
        };
        if outside && self.pitch.is_none() {
            self.pitch = self.pitch_edge();
            if let (Some(pitch), None) = (self.pitch, self.first_pitch) {
                let wheel = (0..N)
                    .find(|&k| on_floor[k] && k != pitch.edge.0 && k != pitch.edge.1 && loads[k] <= 0.0)
                    .or((0..N).find(|&k| on_floor[k] && k != pitch.edge.0 && k != pitch.edge.1))
                    .unwrap_or(pitch.edge.0);
                self.first_pitch = Some(LiftEvent { time: self.time, wheel });
            }
        }
        if self.first_lift.is_none()
            && let Some(k) = (0..N).find(|&k| on_floor[k] && loads[k] <= 0.0)
        {
            self.first_lift = Some(LiftEvent { time: self.time, wheel: k });
        }
        if let Some(pitch) = self.pitch {
            for (k, on) in on_floor.iter_mut().enumerate() {
                *on &= k == pitch.edge.0 || k == pitch.edge.1;
            }
            loads = self.edge_loads(&pitch, &faults.lifted);
        }
        let eps = p.floor.slip_speed;
        // The wheels' directions in the world at the step's middle (heading advanced by half
        // a step at the current turn rate): second order in h.
        let (sh, ch) = (self.heading + 0.5 * h * self.omega).sin_cos();
        let rot = |v: &Vector2<f64>| Vector2::new(ch * v.x - sh * v.y, sh * v.x + ch * v.y);
        let bus = p.battery.voltage - p.battery.resistance * self.bus_current;

        // Per wheel: geometry in the world, the floor, and the motor's current as a function
        // of the new wheel speed (exact exponential with the back-EMF of that speed).
        if self.decay.0.to_bits() != h.to_bits() {
            self.decay = (h, core::array::from_fn(|k| (-h * p.drives[k].resistance / p.drives[k].inductance).exp()));
        }
        let decay = self.decay.1;
        let mut ws = [WheelStep::default(); N];
        let mut volts = [0.0; N];
        for k in 0..N {
            let (c, d) = (&p.contacts[k], &p.drives[k]);
            let world = self.position + rot(&c.position);
            let load = if on_floor[k] { loads[k].max(0.0) } else { 0.0 };
            let mu = Self::mu_at(&p.floor, world);
            let g = d.gear_ratio;
            let tau_e = d.inductance / d.resistance;
            // phi = tau (1 - e^{-h/tau}) / h: the mean of the exponential's transient.
            let phi = tau_e * (1.0 - decay[k]) / h;
            let mut step = WheelStep {
                viscous: g * g * d.viscous_friction,
                coulomb: g * d.coulomb_friction,
                coulomb_speed: MOTOR_FRICTION_SPEED / g,
                traction: mu * load,
                roller_viscous: if load > 0.0 { p.floor.roller_viscous } else { 0.0 },
                roller_coulomb: p.floor.roller_coulomb * load,
                p: rot(&c.position),
                d: rot(&c.drive),
                n: rot(&c.free),
                ..WheelStep::default()
            };
            match input {
                Input::Torques(t) => step.torque = t[k],
                Input::Duty(_) | Input::Voltages(_) if faults.motor_failed[k] => {}
                Input::Duty(_) | Input::Voltages(_) => {
                    let v = match input {
                        Input::Duty(duty) => duty[k].clamp(-1.0, 1.0) * bus,
                        Input::Voltages(v) => v[k].clamp(-bus, bus),
                        Input::Torques(_) => 0.0,
                    };
                    volts[k] = v;
                    let i0 = self.current[k];
                    // The gearbox's loss is friction in the implicit step (see `gearbox`).
                    step.powered = true;
                    step.torque_per_amp = g * d.torque_constant;
                    step.gear_loss = 1.0 - d.efficiency;
                    step.gear_speed = GEAR_SLIP_SHARE * eps / d.wheel_radius;
                    // The back-EMF of the step's mean wheel speed (w0 + w)/2: second order.
                    let ke_g = d.back_emf_constant * g;
                    step.alpha = (1.0 - phi) * (v - 0.5 * ke_g * self.wheel_speed[k]) / d.resistance + phi * i0;
                    step.beta = (1.0 - phi) * 0.5 * ke_g / d.resistance;
                    step.limit = d.current_limit;
                }
            }
            ws[k] = step;
        }

        // The implicit step: minimise Phi by Newton's method.
        let x0 = State { v: self.velocity, omega: self.omega, w: self.wheel_speed, rho: self.roller_speed };
        // Newton starts from the last step's change continued (velocities change smoothly
        // between steps of one size), which usually leaves one iteration to do.
        let guess = match self.last_change {
            Some((dx, dh)) if (dh - h).abs() <= 1e-12 * h => x0.add(&dx, 1.0),
            _ => x0,
        };
        let (x, at, iterations) = self.solve(&ws, &x0, guess, eps, h);
        self.iterations = iterations;
        self.last_change = Some((x.add(&x0, -1.0), h));

        // Forces, slips and the energy balance of the step.
        let mut contacts = Contacts {
            forces: SVector::zeros(),
            roller_forces: SVector::zeros(),
            loads,
            limits: SVector::zeros(),
            slip: SVector::zeros(),
            magnitude: SVector::zeros(),
        };
        let en = &mut self.energy;
        let mut bus_power = 0.0;
        for k in 0..N {
            let (s, d, b) = (&ws[k], &p.drives[k], &at.wheels[k]);
            let (sigma, grad) = (b.sigma, b.contact);
            let f_world = -grad; // the floor's force on the wheel
            contacts.forces[k] = f_world.dot(&s.d);
            contacts.roller_forces[k] = f_world.dot(&s.n);
            // The rim force's share of the friction cone: cos(gamma) = n . a.
            let c = &p.contacts[k];
            contacts.limits[k] = s.traction * c.free.dot(&Vector2::new(c.drive.y, -c.drive.x));
            contacts.slip[k] = sigma.norm();
            contacts.magnitude[k] = grad.norm();
            // The tally at the step's mean velocity, where implicit Euler's equations give the
            // change of kinetic energy exactly (see `Energy`).
            let sigma_mid = (sigma + slip(&x0, s, k, d.wheel_radius)) * 0.5;
            en.contact += h * grad.dot(&sigma_mid);
            en.rollers += h * b.bearing * 0.5 * (x.rho[k] + x0.rho[k]);
            let (w, w_mid) = (x.w[k], 0.5 * (x.w[k] + x0.w[k]));
            en.motor_friction += h * b.friction * w_mid;
            if s.powered {
                let i_mean = s.current(w);
                let raw = s.alpha - s.beta * w;
                let g = d.gear_ratio;
                let emf = d.back_emf_constant * g * w_mid;
                let v = volts[k];
                let i0 = self.current[k];
                let (i_end, copper) = if raw.abs() <= s.limit {
                    // The exact exponential towards i_ss = (v - e)/R.
                    let i_ss = (v - emf) / d.resistance;
                    let delta = i0 - i_ss;
                    let tau = d.inductance / d.resistance;
                    let e = decay[k];
                    let int_sq = i_ss * i_ss * h
                        + 2.0 * i_ss * delta * tau * (1.0 - e)
                        + delta * delta * 0.5 * tau * (1.0 - e * e);
                    (i_ss + delta * e, d.resistance * int_sq)
                } else {
                    (i_mean, d.resistance * i_mean * i_mean * h)
                };
                let inductive = 0.5 * d.inductance * (i_end * i_end - i0 * i0);
                let conversion = emf * i_mean * h;
                // The driver supplies what the winding needs: for the exponential this is
                // exactly v times the mean current; at the current limit it lowers its duty.
                bus_power += (copper + inductive + conversion) / h;
                en.copper += copper;
                en.inductive += inductive;
                en.conversion += conversion;
                let rotor_work = g * d.torque_constant * i_mean * w_mid * h;
                en.constant_mismatch += rotor_work - conversion;
                let shaft = b.shaft * w_mid * h;
                en.shaft_work += shaft;
                en.gearbox += rotor_work - shaft;
                self.mean_current[k] = i_mean;
                self.current[k] = i_end;
            } else {
                if !matches!(input, Input::Torques(_)) {
                    en.disconnect += 0.5 * d.inductance * self.current[k].powi(2);
                    en.inductive -= 0.5 * d.inductance * self.current[k].powi(2);
                }
                self.current[k] = 0.0;
                self.mean_current[k] = 0.0;
                if let Input::Torques(t) = input {
                    en.shaft_work += h * t[k] * w_mid;
                }
            }
        }
        // The battery delivers what the H-bridges draw.
        let i_bus = if bus > 0.0 { bus_power / bus } else { 0.0 };
        let en = &mut self.energy;
        en.battery += p.battery.voltage * i_bus * h;
        en.battery_loss += (p.battery.voltage - bus) * i_bus * h;
        self.bus_voltage = bus;
        self.bus_current = i_bus;

        // Positions and the encoders' angles by the trapezoidal rule (second order: the
        // encoders see the mean speed of the step, as a real encoder sees that of its period).
        let a_world = (x.v - self.velocity) / h;
        let omega_dot = (x.omega - self.omega) / h;
        self.position += (self.velocity + x.v) * (0.5 * h);
        self.heading += (self.omega + x.omega) * (0.5 * h);
        self.wheel_angle += (self.wheel_speed + x.w) * (0.5 * h);
        self.velocity = x.v;
        self.omega = x.omega;
        self.wheel_speed = x.w;
        self.roller_speed = x.rho;
        // The centre of mass's inertial acceleration in the body frame (load transfer).
        self.acceleration =
            Acceleration::new(ch * a_world.x + sh * a_world.y, -sh * a_world.x + ch * a_world.y, omega_dot);
        self.time += h;
        self.contacts = contacts;
        self.advance_pitch(h);
    }

    /// The edge (or corner) of the robot's footprint that the zero-moment point is furthest
    /// beyond, as the axis to pitch about: the one whose inertial moment beats gravity's by the
    /// most. The footprint is the polygon of all the wheels, a wheel lifted by a fault
    /// included: such a fault takes the wheel's grip away, it does not tilt the chassis (a
    /// four-wheel robot with a wheel off the floor would otherwise stand on a triangle whose
    /// diagonal passes through its centre, with no lever against tipping). When the
    /// zero-moment point lies beyond an edge's end, the robot pivots about that corner wheel,
    /// about the horizontal axis across the push (`normal` along the zero-moment point).
    fn pitch_edge(&self) -> Option<Pitch> {
        let p = &self.params;
        let a = self.pitch_push;
        let zmp = -a * (p.com_height / GRAVITY);
        let wheels = p.layout.wheels();
        let mut best: Option<(f64, Pitch)> = None;
        for i in 0..N {
            for j in i + 1..N {
                let (pi, pj) = (wheels[i].position, wheels[j].position);
                let t = pj - pi;
                if t.norm() <= 0.0 {
                    continue;
                }
                let mut normal = Vector2::new(t.y, -t.x) / t.norm();
                if pi.dot(&normal) < 0.0 {
                    normal = -normal;
                }
                // A hull edge: every other wheel on the centre's side of it.
                if (0..N).any(|k| (wheels[k].position - pi).dot(&normal) > 1e-12) {
                    continue;
                }
                let lever = pi.dot(&normal);
                // The moment at zero pitch per unit mass: inertial outward push at the centre
                // of mass's height, less gravity's at its lever.
                let excess = -a.dot(&normal) * p.com_height - GRAVITY * lever;
                if best.is_none_or(|(e, _)| excess > e) {
                    best = Some((excess, Pitch { edge: (i, j), angle: 0.0, rate: 0.0, normal, lever }));
                }
            }
        }
        // Beyond the edge's end, the pivot is the corner: the footprint's wheel furthest along
        // the zero-moment point's direction.
        if let Some((_, pitch)) = best.as_mut() {
            let (pi, pj) = (wheels[pitch.edge.0].position, wheels[pitch.edge.1].position);
            let t = pj - pi;
            let share = (zmp - pi).dot(&t) / t.norm_squared();
            if let (false, Some(n)) = ((0.0..=1.0).contains(&share), zmp.try_normalize(1e-12)) {
                let corner = (0..N).max_by(|&u, &v| wheels[u].position.dot(&n).total_cmp(&wheels[v].position.dot(&n)));
                if let Some(c) = corner {
                    *pitch =
                        Pitch { edge: (c, c), angle: 0.0, rate: 0.0, normal: n, lever: wheels[c].position.dot(&n) };
                }
            }
        }
        best.map(|(_, pitch)| pitch)
    }

    /// The edge's wheels carry the weight while the robot pitches on it, shared by where the
    /// zero-moment point falls along the edge (the moment balance about the edge's normal);
    /// a corner's wheel carries it alone, and a wheel lifted by a fault carries nothing (its
    /// share goes to the other).
    fn edge_loads(&self, pitch: &Pitch, lifted: &[bool; N]) -> SVector<f64, N> {
        let p = &self.params;
        let zmp = -self.pitch_push * (p.com_height / GRAVITY);
        let wheels = p.layout.wheels();
        let (i, j) = pitch.edge;
        let (pi, pj) = (wheels[i].position, wheels[j].position);
        let t = pj - pi;
        let share = match (lifted[i], lifted[j]) {
            _ if i == j => 0.0,
            (true, false) => 1.0,
            (false, true) => 0.0,
            _ => ((zmp - pi).dot(&t) / t.norm_squared()).clamp(0.0, 1.0),
        };
        let mut loads = SVector::zeros();
        let weight = p.mass * GRAVITY;
        if !(lifted[i] && lifted[j]) {
            loads[i] += weight * (1.0 - share);
            loads[j] += weight * share;
        }
        loads
    }

    /// One step of the pitch about its edge, semi-implicit Euler on
    /// `I_e theta'' = m a_out (h cos theta + l sin theta) - m g (l cos theta - h sin theta)`:
    /// `a_out = -a . n` the inertial push toward the edge's outside (`a` the plane's
    /// acceleration, `n` the edge's outward normal: accelerating forward pitches the robot
    /// back onto its rear edge), `h` the centre of mass's height, `l` its lever inside the edge, `I_e` the
    /// body's pitch inertia about the edge (that of a flat disc, half its yaw inertia, plus
    /// `m (l^2 + h^2)`). The plane's motion stays planar: the centre of mass's own horizontal
    /// motion from the pitch, the vertical share of the loads and the wheels' inertia in pitch
    /// are neglected (they are second order in the angle's rate). The robot lands when the
    /// angle returns to zero (a plastic impact: the pitch's energy is lost, outside the planar
    /// energy balance), and has tipped over when its centre of mass passes over the edge,
    /// `tan theta = l / h`.
    fn advance_pitch(&mut self, h: f64) {
        let a = Vector2::new(self.acceleration.ax, self.acceleration.ay);
        self.pitch_push += (a - self.pitch_push) * (h / PITCH_LAG).min(1.0);
        let Some(mut pitch) = self.pitch else { return };
        let p = &self.params;
        let out = -self.pitch_push.dot(&pitch.normal);
        let (height, lever) = (p.com_height, pitch.lever);
        let (s, c) = pitch.angle.sin_cos();
        let moment = p.mass * out * (height * c + lever * s) - p.mass * GRAVITY * (lever * c - height * s);
        let inertia = 0.5 * p.inertia + p.mass * (lever * lever + height * height);
        pitch.rate += h * moment / inertia;
        pitch.angle += h * pitch.rate;
        if pitch.angle <= 0.0 {
            // Down on the floor again: it lands, unless the moment still holds the weight on
            // the edge (then it stays there at zero angle, the other wheels unloaded).
            if moment <= 0.0 {
                self.pitch = None;
                return;
            }
            pitch.angle = 0.0;
            pitch.rate = 0.0;
        }
        self.max_pitch = self.max_pitch.max(pitch.angle);
        if self.tipped.is_none() && pitch.angle >= lever.atan2(height) {
            self.tipped = Some(LiftEvent { time: self.time, wheel: pitch.edge.0 });
        }
        self.pitch = Some(pitch);
    }

    /// Newton's method on the step's convex objective, with a line search on its directional
    /// derivative (the gradient at the trial point is needed for the next iteration anyway,
    /// so an accepted full step costs nothing extra). Returns the solution and the number of
    /// gradient evaluations.
    fn solve(
        &self,
        ws: &[WheelStep; N],
        x0: &State<N>,
        guess: State<N>,
        eps: f64,
        h: f64,
    ) -> (State<N>, Assembly<N>, usize) {
        let mut x = guess;
        let mut at = self.assemble(ws, x0, &x, eps, h);
        let mut evaluations = 1;
        for _ in 0..MAX_NEWTON {
            let dx = at.newton_step();
            // A step small enough that the force laws are straight over it is taken with them
            // linearised: the step's equations then hold exactly (to rounding).
            if let Some(linear) = at.linearised(&dx, true) {
                return (x.add(&dx, 1.0), linear, evaluations);
            }
            // The last Newton step is taken with the laws linearised too: it is too small for
            // their bending to matter, and the step's equations then hold to rounding (the
            // energy balance with them), where the point before it would leave the residual
            // gradient, large where a law is stiff (the gearbox's at rest).
            if at.negligible(&dx) {
                if let Some(linear) = at.linearised(&dx, false) {
                    return (x.add(&dx, 1.0), linear, evaluations);
                }
                break;
            }
            let slope0 = at.directional(&dx);
            if slope0.is_nan() || slope0 >= 0.0 {
                break; // no descent left (rounding)
            }
            // phi(t) = Phi(x + t dx) is convex: accept t = 1 while phi'(1) <= 0, else find the
            // root of phi' in (0, 1) by regula falsi.
            let (mut lo, mut slope_lo, mut hi) = (0.0f64, slope0, 1.0f64);
            let mut t = 1.0;
            let mut trial;
            let mut trial_at;
            loop {
                trial = x.add(&dx, t);
                trial_at = self.assemble(ws, x0, &trial, eps, h);
                evaluations += 1;
                let slope = trial_at.directional(&dx);
                if slope <= 0.5 * slope0.abs() || hi - lo < 1e-6 {
                    break;
                }
                // phi'(t) > 0: the minimum lies in (lo, t).
                hi = t;
                let next = lo + (hi - lo) * slope_lo.abs() / (slope_lo.abs() + slope);
                t = next.clamp(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo));
                if slope < 0.0 {
                    lo = t;
                    slope_lo = slope;
                }
            }
            x = trial;
            at = trial_at;
        }
        (x, at, evaluations)
    }

    /// Gradient and Hessian of the step's objective at `x`, the Hessian kept as the body's
    /// 3x3 block, each wheel's 2x2 block (wheel speed, roller spin) and their coupling.
    fn assemble(&self, ws: &[WheelStep; N], x0: &State<N>, x: &State<N>, eps: f64, h: f64) -> Assembly<N> {
        let p = &self.params;
        let mut out = Assembly {
            gb: Vector3::new(p.mass * (x.v.x - x0.v.x), p.mass * (x.v.y - x0.v.y), p.inertia * (x.omega - x0.omega)),
            hb: Matrix3::from_diagonal(&Vector3::new(p.mass, p.mass, p.inertia)),
            wheels: [WheelBlock::default(); N],
            reach: 0.0,
        };
        for (k, (s, block)) in ws.iter().zip(out.wheels.iter_mut()).enumerate() {
            let r = p.drives[k].wheel_radius;
            let j = p.drives[k].inertia;
            let (w, rho) = (x.w[k], x.rho[k]);
            let (ug, uc, friction, (shaft, shaft_slope)) = s.potential(w);
            let (bg, bc) = s.bearing(rho);
            let (_, cfc) = coulomb(s.coulomb, s.coulomb_speed, w);
            let friction_slope = s.viscous + cfc;
            let raw = s.alpha - s.beta * w;
            let clamp_margin = if s.powered { (s.limit - raw.abs()).min(raw.abs()) } else { f64::INFINITY };
            let gear_scale =
                if s.powered && s.gear_loss > 0.0 && shaft != 0.0 { w.abs() + s.gear_speed } else { f64::INFINITY };
            let mut a = Matrix2::new(j + h * uc, 0.0, 0.0, h * bc);
            let mut gw = Vector2::new(j * (w - x0.w[k]) + h * ug, h * bg);
            let mut coupling = nalgebra::Matrix3x2::zeros();
            let sigma = slip(x, s, k, r);
            let mut contact = Vector2::zeros();
            let mut kstore = (0.0, 0.0, 0.0);
            let mut root = f64::INFINITY;
            out.reach = out.reach.max(s.p.norm());
            if s.traction > 0.0 {
                // sigma = v + omega (-p_y, p_x) - r w d + rho n.
                let n2 = sigma.norm_squared();
                root = (n2 + eps * eps).sqrt();
                let scale = s.traction / root;
                contact = sigma * scale;
                let g = contact * h; // h L sigma / root
                // h K = h L/root^3 (root^2 I - sigma sigma^T)
                let kk = h * scale / (root * root);
                let (k11, k12, k22) = (
                    kk * (root * root - sigma.x * sigma.x),
                    -kk * sigma.x * sigma.y,
                    kk * (root * root - sigma.y * sigma.y),
                );
                kstore = (k11 / h, k12 / h, k22 / h);
                let (px, py) = (s.p.x, s.p.y);
                out.gb += Vector3::new(g.x, g.y, -py * g.x + px * g.y);
                let ud = -s.d * r;
                let un = s.n;
                gw += Vector2::new(ud.dot(&g), un.dot(&g));
                // Body block: J_b^T K J_b with J_b = [[1, 0, -p_y], [0, 1, p_x]].
                let (c13, c23) = (-k11 * py + k12 * px, -k12 * py + k22 * px);
                out.hb += Matrix3::new(
                    k11,
                    k12,
                    c13, //
                    k12,
                    k22,
                    c23, //
                    c13,
                    c23,
                    -py * c13 + px * c23,
                );
                let ku = |u: &Vector2<f64>| Vector2::new(k11 * u.x + k12 * u.y, k12 * u.x + k22 * u.y);
                let (kd, kn) = (ku(&ud), ku(&un));
                a += Matrix2::new(ud.dot(&kd), ud.dot(&kn), un.dot(&kd), un.dot(&kn));
                coupling =
                    nalgebra::Matrix3x2::new(kd.x, kn.x, kd.y, kn.y, -py * kd.x + px * kd.y, -py * kn.x + px * kn.y);
            }
            if a.m22 <= 0.0 {
                // A roller off the floor without bearing friction: its spin is undetermined; keep it.
                a.m22 = 1.0;
                gw.y = 0.0;
            }
            *block = WheelBlock {
                a,
                coupling,
                gw,
                radius: r,
                sigma,
                contact,
                bearing: bg,
                friction,
                shaft,
                shaft_slope,
                k: kstore,
                bearing_slope: bc,
                friction_slope,
                scales: (root, rho.abs() + 1e-3, w.abs() + s.coulomb_speed, clamp_margin),
                gear_scale,
                current_slope: s.beta,
                p: s.p,
                ud: -s.d * r,
                un: s.n,
            };
        }
        out
    }

    /// Encoder counts (integer ticks) of every wheel.
    pub fn encoder_ticks(&self) -> [i64; N] {
        let mut out = [0i64; N];
        for (k, o) in out.iter_mut().enumerate() {
            *o = (self.wheel_angle[k] * self.params.drives[k].ticks_per_rad).floor() as i64;
        }
        out
    }
}

/// The slip velocity of contact `k`: chassis contact point, minus the rim, plus the roller.
#[inline]
fn slip<const N: usize>(x: &State<N>, s: &WheelStep, k: usize, r: f64) -> Vector2<f64> {
    let vc = Vector2::new(x.v.x - x.omega * s.p.y, x.v.y + x.omega * s.p.x);
    vc - s.d * (r * x.w[k]) + s.n * x.rho[k]
}

fn in_triangle(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> bool {
    let cross =
        |o: &Vector2<f64>, u: &Vector2<f64>, v: &Vector2<f64>| (u.x - o.x) * (v.y - o.y) - (u.y - o.y) * (v.x - o.x);
    let (d1, d2, d3) = (cross(a, b, p), cross(b, c, p), cross(c, a, p));
    let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    !(neg && pos)
}
