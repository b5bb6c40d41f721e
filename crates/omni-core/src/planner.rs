//! Near time-optimal motion from a state to a goal, inside the robot's direction-dependent
//! motion envelope ([`crate::envelope`]): the reference pose, twist and acceleration at any
//! time.
//!
//! # The plan
//!
//! The translation runs along the line from the start to the goal (`u`) and, when the start
//! or goal velocity has a component across it, along the perpendicular `w` too; the heading
//! has its own profile. Every profile is made of constant-acceleration segments
//! ([`crate::profile`]): along `u` the time-optimal bang-bang (accelerate, cruise at the
//! speed limit, decelerate) for the capacity the envelope gives, across it and in heading
//! the smallest constant accelerations that finish in the same time.
//!
//! **Capability by direction.** How hard the robot can accelerate along the line depends on
//! where the line points in the body frame, which the heading turns. The heading profile is
//! therefore chosen among a few templates: turning over the whole move, turning early,
//! late, or in the middle (at the top speed, where a short coast costs little), or turning
//! first to the heading that puts the robot's strongest direction along the line and last
//! to the goal heading. For each, the translation's capacity in each phase is the least
//! acceleration the envelope gives along the line over the headings that phase sweeps,
//! times the share the rotation leaves (the rotation's acceleration over the rotation
//! capacity, and the wheels' inertia while the body frame turns under the velocity; a
//! concave capacity over a convex envelope makes these shares safe). The template with the
//! shortest time wins.
//!
//! **What the tests show** (`tests/planner.rs`): without a turn, every plan takes the
//! bang-bang time of a simplex solver's largest acceleration along the line and the top
//! speed the wheel-speed limit allows (to 1e-6; these are the time-optimal straight moves);
//! for 150 random moves with turns and moving, turning starts, every instant's wheel forces
//! (the LP's least peak, with the wheels' inertia) and wheel speeds stay within the limits
//! less the margins, and every plan ends on its goal. With a turn the shares are
//! conservative: 1 m forward with a quarter turn takes 1.137 s on the default robot against
//! 0.880 s without the turn; starts that move and turn fast (`omega |v|` above about 11) are
//! not planned yet ([`PlanError::Infeasible`]).
//!
//! **Bounded work.** A move with no turn whose start and goal velocities lie along the line
//! is the trapezoid in closed form. Otherwise, per template, the time is found by bracketing
//! (at most 41 doublings) and a safeguarded secant iteration on the distance the bang-bang
//! covers (at most [`MAX_ITERATIONS`] steps), twice (the fastest and the slowest profile);
//! everything else is closed form. No allocation, no panic. (The distance a template's
//! profile covers is not always monotone in the duration, so a template cannot be dropped
//! early on one evaluation against the best so far: that made some plans up to 27 % slower.)
//!
//! # Frames and units
//!
//! States and goals are in the world frame (m, m/s, rad, rad/s); the reference twist and
//! acceleration a trajectory gives are in the world frame too, and [`Reference::body`]
//! turns them into the body frame the controller works in.

use nalgebra::{SVector, Vector2};

use crate::envelope::MotionEnvelope;
use crate::motion::{Acceleration, Twist};
use crate::odometry::{Pose, wrap_angle};
use crate::profile::{Profile, two_piece};
use crate::real::{self, Real};

/// The largest magnitude of a start's or goal's number the planner takes (m, m/s, rad, rad/s).
pub const MAX_MAGNITUDE: f64 = 1e6;

/// The most secant steps the time search takes per template.
pub const MAX_ITERATIONS: usize = 24;

/// The across profile's segments: accelerate, decelerate (one spare).
const ACROSS_SEGMENTS: usize = 3;
/// The heading profile's segments: per rotation window (at most two) a hold, the turn's
/// acceleration and its deceleration, then the final hold (one spare).
pub const HEADING_SEGMENTS: usize = 8;

/// Where the robot is and how it moves, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct State<T> {
    /// The pose: world position (m) and heading (rad).
    pub pose: Pose<T>,
    /// World-frame velocity of the centre along x, m/s.
    pub vx: T,
    /// World-frame velocity of the centre along y, m/s.
    pub vy: T,
    /// Turn rate, rad/s.
    pub omega: T,
}

impl<T: Real> State<T> {
    /// At rest at `pose`.
    pub fn at_rest(pose: Pose<T>) -> Self {
        Self { pose, vx: T::zero(), vy: T::zero(), omega: T::zero() }
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.numbers().iter().all(|v| v.is_finite())
    }

    /// The pose, velocity and turn rate as six numbers.
    fn numbers(&self) -> [T; 6] {
        let p = &self.pose;
        [p.x, p.y, p.heading, self.vx, self.vy, self.omega]
    }
}

/// The reference of one instant of a trajectory, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Reference<T> {
    /// The pose.
    pub state: State<T>,
    /// World-frame acceleration of the centre along x, m/s^2.
    pub ax: T,
    /// World-frame acceleration of the centre along y, m/s^2.
    pub ay: T,
    /// Angular acceleration, rad/s^2.
    pub omega_dot: T,
}

impl<T: Real> Reference<T> {
    /// The twist and the rate of the body-frame twist (`d/dt (vx, vy, omega)` as the body
    /// sees it: the world acceleration turned into the body frame, less `omega x v`), for a
    /// controller that works in the body frame.
    pub fn body(&self) -> (Twist<T>, Acceleration<T>) {
        let (s, c) = real::sin_cos(self.state.pose.heading);
        let to_body = |v: &Vector2<T>| Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y);
        let v = to_body(&Vector2::new(self.state.vx, self.state.vy));
        let a = to_body(&Vector2::new(self.ax, self.ay));
        let w = self.state.omega;
        (Twist::new(v.x, v.y, w), Acceleration::new(a.x + w * v.y, a.y - w * v.x, self.omega_dot))
    }
}

/// Why no plan was made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PlanError {
    /// The start or goal has a number that is not finite.
    NonFinite,
    /// The start or goal has a number beyond [`MAX_MAGNITUDE`] (m, m/s, rad, rad/s): no
    /// robot of this kind is there, and the arithmetic would lose its precision.
    OutOfRange,
    /// No template found a time within the search (the envelope leaves no acceleration
    /// along the line, e.g. with too many motors failed).
    Infeasible,
    /// The plan asked for takes a start and goal at rest ([`Planner::single_limit`]).
    Moving,
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            PlanError::NonFinite => "the start or goal of a plan is not finite",
            PlanError::OutOfRange => "the start or goal of a plan has a number beyond 1e6 (m, m/s, rad, rad/s)",
            PlanError::Infeasible => "no plan within the motion envelope reaches the goal",
            PlanError::Moving => "this plan takes a start and goal at rest",
        })
    }
}

impl core::error::Error for PlanError {}

/// A trajectory: the translation along and across the line from the start, and the heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory<T: Real> {
    origin: Vector2<T>,
    along: Vector2<T>,
    translation: Profile<T>,
    across: Profile<T, ACROSS_SEGMENTS>,
    heading: Profile<T, HEADING_SEGMENTS>,
    duration: T,
}

impl<T: Real> Trajectory<T> {
    /// The time it takes, s.
    pub fn duration(&self) -> T {
        self.duration
    }

    /// The reference at time `t` s from the start (before 0 the start, after the end the goal
    /// held, continued at the goal velocity when it has one).
    pub fn sample(&self, t: T) -> Reference<T> {
        let (s, v, a) = self.translation.sample(t);
        let (q, vq, aq) = self.across.sample(t);
        let (h, w, wd) = self.heading.sample(t);
        let across = Vector2::new(-self.along.y, self.along.x);
        Reference {
            state: State {
                pose: Pose {
                    x: self.origin.x + self.along.x * s + across.x * q,
                    y: self.origin.y + self.along.y * s + across.y * q,
                    heading: h,
                },
                vx: self.along.x * v + across.x * vq,
                vy: self.along.y * v + across.y * vq,
                omega: w,
            },
            ax: self.along.x * a + across.x * aq,
            ay: self.along.y * a + across.y * aq,
            omega_dot: wd,
        }
    }

    /// The profile along the line (m from the start), for plots and tests.
    pub fn translation(&self) -> &Profile<T> {
        &self.translation
    }

    /// The heading profile (rad).
    pub fn heading(&self) -> &Profile<T, HEADING_SEGMENTS> {
        &self.heading
    }
}

/// Which heading template a plan used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Template {
    /// No turn (or none worth a phase).
    Straight,
    /// Turning over the whole move.
    Sweep,
    /// Turning in the first part, then holding the goal heading.
    Early,
    /// Holding the start heading, turning in the last part.
    Late,
    /// Holding the start heading, turning around the middle (at the top speed), holding the goal heading.
    Middle,
    /// Turning first to the heading that puts the strongest direction along the line, last to the goal heading.
    Cruise,
}

/// A capacity phase of the translation: its end (a fraction of the duration), its rotation
/// window (for the rotation's acceleration), and the envelope's least acceleration and speed
/// along the line over the headings it sweeps.
#[derive(Clone, Copy, Debug)]
struct Phase<T> {
    end: T,
    /// The rotation window this phase belongs to (index into `Rotation`s), or none.
    rotation: Option<usize>,
    /// Least acceleration along the line over the phase's headings, m/s^2 (no rotation).
    capacity: T,
    /// Least top speed along the line over the phase's headings, m/s (no rotation).
    speed: T,
}

/// A rotation window: from `start` to `end` (fractions of the duration), turning by `delta`
/// from rate `rate` (non-zero only for a window starting at 0).
#[derive(Clone, Copy, Debug)]
struct Rotation<T> {
    start: T,
    end: T,
    delta: T,
    rate: T,
}

/// What a template is made of: up to five phases and two rotation windows.
#[derive(Clone, Copy, Debug)]
struct Shape<T> {
    phases: [Phase<T>; 5],
    count: usize,
    rotations: [Rotation<T>; 2],
    rotation_count: usize,
}

/// The planner of one robot: its envelope, with what every plan needs worked out once.
#[derive(Clone, Debug, PartialEq)]
pub struct Planner<T: Real, const N: usize> {
    envelope: MotionEnvelope<T, N>,
    /// The translational slice's facets (alpha = 0), body frame: `(n_x, n_y) . a <= h`, with
    /// `|n_xy|`; for each generator pair (its opposite facet has the same support).
    slice: [[(Vector2<T>, T, T); N]; N],
    /// The rows of the scaled `D` (translation part) and the rotation column times R.
    rows: [(Vector2<T>, T); N],
    /// The largest angular acceleration at rest without translation, rad/s^2.
    rotation_capacity: T,
    /// The largest turn rate without translation, rad/s.
    rotation_speed: T,
    /// The wheels' inertia's share of the envelope per unit of `omega |v|`, 1/(rad/s m/s).
    turning_share: T,
    /// A cap on the translational acceleration, m/s^2 (the controller's own limit; none by
    /// default).
    acceleration_cap: T,
    /// Body directions (unit vectors) where the translational capacity is locally largest.
    strong: [Vector2<T>; 8],
    strong_count: usize,
}

impl<T: Real, const N: usize> Planner<T, N> {
    /// A planner for the robot of `envelope` (its margins apply to every plan).
    ///
    /// The envelope's force box is taken at the wheel-speed limit: the plans keep every
    /// wheel's force within what the supply leaves at the highest speed they allow, so the
    /// box does not depend on the speed (the default robot's drives lose no force below the
    /// limit; a drive that would is planned conservatively).
    pub fn new(envelope: MotionEnvelope<T, N>) -> Self {
        let limits = Self::static_limits(&envelope);
        let t = envelope.scaled_turning();
        // One pass over the facets (n . a <= h, h their support with the static box): the
        // translational slice's facets; the rotation capacity, the largest R alpha with
        // (0, 0, R alpha) inside, min h / |n_z|; the turning term's share,
        // g((T - I) (omega x v)) <= omega |v| max_j |((T-I)^T n_j)_xy| / h_j.
        let mut slice = [[(Vector2::zeros(), T::zero(), T::zero()); N]; N];
        let mut rot = T::max_value().unwrap_or_else(T::one);
        let mut turning = T::zero();
        for ((n, d), slot) in envelope.facets().zip(slice.iter_mut().flatten()) {
            let h = d.abs().dot(&limits);
            let nxy = Vector2::new(n.x, n.y);
            *slot = (nxy, real::sqrt(nxy.norm_squared()), h);
            if n.z.abs() > T::default_epsilon() {
                rot = real::min(rot, h / n.z.abs());
            }
            let m = t.tr_mul(n);
            if h > T::zero() {
                turning = real::max(turning, real::sqrt(m.x * m.x + m.y * m.y) / h);
            }
        }
        let coupling = envelope.scaled_coupling();
        let rows: [(Vector2<T>, T); N] =
            core::array::from_fn(|i| (Vector2::new(coupling[(i, 0)], coupling[(i, 1)]), coupling[(i, 2)]));
        let radius = envelope.radius();
        let smax = envelope.wheel_speed_limit();
        let spin = rows.iter().fold(T::zero(), |m, (_, z)| real::max(m, z.abs()));
        let mut planner = Self {
            envelope,
            slice,
            rows,
            rotation_capacity: rot / radius,
            rotation_speed: if spin > T::zero() { smax / spin / radius } else { T::zero() },
            turning_share: turning,
            acceleration_cap: T::max_value().unwrap_or_else(T::one),
            strong: [Vector2::zeros(); 8],
            strong_count: 0,
        };
        planner.find_strong_directions();
        planner
    }

    /// The planner with its accelerations also kept within a controller's limits: at most
    /// `max_acceleration` m/s^2 in translation and `max_angular_acceleration` rad/s^2 in
    /// rotation (omni-core's [`crate::limits::TwistLimiter`] would otherwise clip the plan and
    /// the robot fall behind it). Non-positive or non-finite values are ignored.
    #[must_use]
    pub fn with_acceleration_limits(mut self, max_acceleration: T, max_angular_acceleration: T) -> Self {
        if max_acceleration > T::zero() && max_acceleration.is_finite() {
            self.acceleration_cap = max_acceleration;
        }
        if max_angular_acceleration > T::zero() && max_angular_acceleration.is_finite() {
            self.rotation_capacity = real::min(self.rotation_capacity, max_angular_acceleration);
        }
        self.find_strong_directions();
        self
    }

    /// The envelope.
    pub fn envelope(&self) -> &MotionEnvelope<T, N> {
        &self.envelope
    }

    /// Each wheel's force bound every plan keeps to, N (symmetric, the margin applied): the
    /// envelope's box at the wheel-speed limit (see [`Self::new`]).
    pub fn force_limits(&self) -> SVector<T, N> {
        Self::static_limits(&self.envelope)
    }

    /// The cap on the translational acceleration, m/s^2, when one was set
    /// ([`Self::with_acceleration_limits`]).
    pub fn acceleration_cap(&self) -> Option<T> {
        (self.acceleration_cap < T::max_value().unwrap_or_else(T::one)).then_some(self.acceleration_cap)
    }

    /// The largest angular acceleration the plans use, rad/s^2 (the envelope's without
    /// translation, or the controller's limit when lower).
    pub fn rotation_capacity(&self) -> T {
        self.rotation_capacity
    }

    /// The force limits the plans use: the envelope's box at the wheel-speed limit, the
    /// tighter side of each wheel (symmetric).
    fn static_limits(envelope: &MotionEnvelope<T, N>) -> SVector<T, N> {
        let scale = envelope.scale();
        let smax = envelope.wheel_speed_limit();
        SVector::from_fn(|k, _| {
            let limit = envelope.force_limits().get(k).copied().unwrap_or_else(T::zero);
            let v = envelope.voltage_models().get(k);
            let voltage = v.map_or(limit, |v| (v.supply - v.speed_gain * smax) / v.force_gain);
            real::max(real::min(limit, voltage), T::zero()) * scale
        })
    }

    /// The largest acceleration along the body direction `e` (unit) with no rotation, m/s^2.
    pub fn capacity(&self, e: &Vector2<T>) -> T {
        let mut best = self.acceleration_cap;
        for (n, _, h) in self.slice.iter().flatten() {
            let along = n.dot(e).abs();
            if along > T::zero() {
                best = real::min(best, *h / along);
            }
        }
        best
    }

    /// The least of [`Self::capacity`] over the body directions from `a` to `b` (unit vectors,
    /// counter-clockwise, at most half a turn apart): per facet, its bound is least where the
    /// direction is closest to the facet's normal.
    fn least_capacity(&self, a: &Vector2<T>, b: &Vector2<T>) -> T {
        let mut best = self.acceleration_cap;
        for (n, len, h) in self.slice.iter().flatten() {
            let reach = arc_reach(n, *len, a, b);
            if reach > T::zero() {
                best = real::min(best, *h / reach);
            }
        }
        best
    }

    /// The top speed along the body direction `e` (unit) with no rotation, m/s: the
    /// wheel-speed limit (less its margin) over the fastest wheel's share of that motion.
    pub fn top_speed(&self, e: &Vector2<T>) -> T {
        let smax = self.envelope.wheel_speed_limit();
        let peak = self.rows.iter().fold(T::zero(), |m, (r, _)| real::max(m, r.dot(e).abs()));
        if peak > T::zero() { smax / peak } else { T::max_value().unwrap_or_else(T::one) }
    }

    /// The least top speed over the body directions from `a` to `b`.
    fn least_top_speed(&self, a: &Vector2<T>, b: &Vector2<T>) -> T {
        let smax = self.envelope.wheel_speed_limit();
        let mut peak = T::zero();
        for (r, _) in &self.rows {
            peak = real::max(peak, arc_reach(r, real::sqrt(r.norm_squared()), a, b));
        }
        if peak > T::zero() { smax / peak } else { T::max_value().unwrap_or_else(T::one) }
    }

    /// The body directions where [`Self::capacity`] has a local maximum, sampled once.
    fn find_strong_directions(&mut self) {
        const SAMPLES: usize = 72;
        let dir = |k: usize| {
            let angle = T::two_pi() * nalgebra::convert::<f64, T>(k as f64 / SAMPLES as f64);
            let (s, c) = real::sin_cos(angle);
            Vector2::new(c, s)
        };
        let values: [T; SAMPLES] = core::array::from_fn(|k| self.capacity(&dir(k)));
        let get = |k: usize| values.get(k % SAMPLES).copied().unwrap_or_else(T::zero);
        let mut count = 0;
        for k in 0..SAMPLES {
            let (prev, here, next) = (get(k + SAMPLES - 1), get(k), get(k + 1));
            if here >= prev
                && here > next
                && let Some(slot) = self.strong.get_mut(count)
            {
                *slot = dir(k);
                count += 1;
            }
        }
        self.strong_count = count;
    }

    /// A plan from `start` to `goal` (the goal's velocity is the one to pass it with, zero to
    /// stop there; every plan ends with no turn rate, whatever the goal's).
    ///
    /// # Errors
    ///
    /// [`PlanError::NonFinite`] for a non-finite start or goal, [`PlanError::OutOfRange`] for
    /// one beyond [`MAX_MAGNITUDE`]; [`PlanError::Infeasible`] when the envelope leaves the
    /// robot no way along the line.
    pub fn plan(&self, start: &State<T>, goal: &State<T>) -> Result<Trajectory<T>, PlanError> {
        self.plan_with(start, goal).map(|(t, _)| t)
    }

    /// [`Self::plan`], and which heading template it chose.
    ///
    /// # Errors
    ///
    /// As [`Self::plan`].
    pub fn plan_with(&self, start: &State<T>, goal: &State<T>) -> Result<(Trajectory<T>, Template), PlanError> {
        let (p0, d, u) = Self::line(start, goal)?;
        let (v_start, v_goal) = (Vector2::new(start.vx, start.vy), Vector2::new(goal.vx, goal.vy));
        let w = Vector2::new(-u.y, u.x);
        let (v0, v1) = (v_start.dot(&u), v_goal.dot(&u));
        let (q0, q1) = (v_start.dot(&w), v_goal.dot(&w));
        let psi0 = start.pose.heading;
        let delta = wrap_angle(goal.pose.heading - psi0);
        let omega0 = start.omega;
        // The across axis's capacity and top speed: the least over every heading the move
        // may pass (the turn and its overshoot when it starts turning).
        let over = omega0 * omega0 / (nalgebra::convert::<f64, T>(2.0) * self.rotation_capacity) * sign(omega0);
        let (lo, hi) = (
            real::min(psi0, real::min(psi0 + delta, psi0 + over)),
            real::max(psi0, real::max(psi0 + delta, psi0 + over)),
        );
        // Across speeds at the rounding level of the along speeds count as none.
        let zero = T::zero();
        let rounding = T::default_epsilon() * nalgebra::convert(64.0) * (T::one() + v0.abs() + v1.abs());
        if delta == zero
            && omega0 == zero
            && q0.abs() <= rounding
            && q1.abs() <= rounding
            && let Some(trajectory) = self.straight(p0, &u, psi0, (d, v0, v1))
        {
            return Ok((trajectory, Template::Straight));
        }
        let across = self.sweep(&w, lo, hi);
        let motion = Motion { d, v0, v1, q0, q1, across, psi0, delta, omega0 };
        let mut best: Option<(T, Shape<T>, Template)> = None;
        for template in
            [Template::Straight, Template::Sweep, Template::Early, Template::Late, Template::Middle, Template::Cruise]
        {
            let Some(shape) = self.shape(template, &u, psi0, delta, omega0) else { continue };
            if let Some(t) = self.solve(&shape, &motion)
                && best.as_ref().is_none_or(|(b, _, _)| t < *b)
            {
                best = Some((t, shape, template));
            }
        }
        let (duration, shape, template) = best.ok_or(PlanError::Infeasible)?;
        let trajectory = self.build(&shape, duration, p0, &u, &motion).ok_or(PlanError::Infeasible)?;
        Ok((trajectory, template))
    }
}

impl<T: Real, const N: usize> Planner<T, N> {
    /// A start and goal checked (finite, within [`MAX_MAGNITUDE`]), and the line between
    /// them: the start's position, the distance (m) and the world direction `u` (the start's
    /// velocity, or else its heading, for a move that stays put).
    fn line(start: &State<T>, goal: &State<T>) -> Result<(Vector2<T>, T, Vector2<T>), PlanError> {
        if !start.is_finite() || !goal.is_finite() {
            return Err(PlanError::NonFinite);
        }
        let limit: T = nalgebra::convert(MAX_MAGNITUDE);
        if start.numbers().iter().chain(goal.numbers().iter()).any(|v| v.abs() > limit) {
            return Err(PlanError::OutOfRange);
        }
        let p0 = Vector2::new(start.pose.x, start.pose.y);
        let p1 = Vector2::new(goal.pose.x, goal.pose.y);
        let d = real::sqrt((p1 - p0).norm_squared());
        let v_start = Vector2::new(start.vx, start.vy);
        let tiny: T = nalgebra::convert(1e-6);
        let u = if d > T::zero() {
            (p1 - p0) / d
        } else if v_start.norm_squared() > tiny * tiny {
            v_start / real::sqrt(v_start.norm_squared())
        } else {
            let (s, c) = real::sin_cos(start.pose.heading);
            Vector2::new(c, s)
        };
        Ok((p0, d, u))
    }

    /// The weakest direction's acceleration (m/s^2) and top speed (m/s) without turning: the
    /// most a planner with one acceleration and one speed for every direction may use. Exact:
    /// the slice's facet nearest the origin (`h / |n|`, or the acceleration cap) and the
    /// longest row of `D` (`s_max / |d_i|`).
    pub fn weakest(&self) -> (T, T) {
        let accel = self
            .slice
            .iter()
            .flatten()
            .filter(|(_, len, _)| *len > T::zero())
            .fold(self.acceleration_cap, |m, (_, len, h)| real::min(m, *h / *len));
        let peak = self.rows.iter().fold(T::zero(), |m, (r, _)| real::max(m, real::sqrt(r.norm_squared())));
        let speed = if peak > T::zero() {
            self.envelope.wheel_speed_limit() / peak
        } else {
            T::max_value().unwrap_or_else(T::one)
        };
        (accel, speed)
    }

    /// The plan a planner with one limit for every direction makes, for comparison (what a
    /// WPILib user configures): the translation along the line a trapezoid with the weakest
    /// direction's acceleration and top speed ([`Self::weakest`]), as WPILib's
    /// `TrapezoidProfile` computes it, and the heading its own trapezoid with the rotation's
    /// capacity and top rate, each finishing in its own time (a `HolonomicDriveController`'s
    /// rotation profile runs beside the translation's). Neither shares the wheels' budget
    /// with the other, so a move that turns may ask for more than the envelope holds.
    ///
    /// # Errors
    ///
    /// [`PlanError::Moving`] unless the start and goal are at rest; otherwise as
    /// [`Self::plan`].
    pub fn single_limit(&self, start: &State<T>, goal: &State<T>) -> Result<Trajectory<T>, PlanError> {
        let (origin, d, u) = Self::line(start, goal)?;
        let zero = T::zero();
        if [start.vx, start.vy, start.omega, goal.vx, goal.vy, goal.omega].iter().any(|v| *v != zero) {
            return Err(PlanError::Moving);
        }
        let (accel, speed) = self.weakest();
        if accel <= zero || self.rotation_capacity <= zero {
            return Err(PlanError::Infeasible);
        }
        let translation = trapezoid(accel, speed, d, zero);
        let turn = wrap_angle(goal.pose.heading - start.pose.heading);
        let heading = trapezoid(self.rotation_capacity, self.rotation_speed, turn, start.pose.heading);
        let duration = real::max(translation.duration(), heading.duration());
        let mut across = Profile::start(zero, zero);
        let _ = across.push_until(zero, duration);
        Ok(Trajectory { origin, along: u, translation, across, heading, duration })
    }

    /// The body direction of the world direction `u` at heading `psi`: `R(-psi) u`.
    fn body_direction(u: &Vector2<T>, psi: T) -> Vector2<T> {
        let (s, c) = real::sin_cos(psi);
        Vector2::new(c * u.x + s * u.y, -s * u.x + c * u.y)
    }

    /// The least capacity and top speed along world direction `u` over the headings from
    /// `psi_a` to `psi_b` (either order); beyond half a turn, over every direction.
    fn sweep(&self, u: &Vector2<T>, psi_a: T, psi_b: T) -> (T, T) {
        let (lo, hi) = (real::min(psi_a, psi_b), real::max(psi_a, psi_b));
        if hi - lo > T::pi() {
            let (a, b) = (Vector2::new(T::one(), T::zero()), Vector2::new(-T::one(), T::zero()));
            let (c1, s1) = (self.least_capacity(&a, &b), self.least_top_speed(&a, &b));
            let (c2, s2) = (self.least_capacity(&b, &a), self.least_top_speed(&b, &a));
            return (real::min(c1, c2), real::min(s1, s2));
        }
        // As the heading grows the body direction turns clockwise: from e(hi) to e(lo) ccw.
        let (a, b) = (Self::body_direction(u, hi), Self::body_direction(u, lo));
        (self.least_capacity(&a, &b), self.least_top_speed(&a, &b))
    }

    /// The phases and rotation windows of `template` for a move along `u` turning by `delta`
    /// from heading `psi0` at rate `omega0`; `None` when the template does not apply.
    fn shape(&self, template: Template, u: &Vector2<T>, psi0: T, delta: T, omega0: T) -> Option<Shape<T>> {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        let (zero, one, half) = (T::zero(), T::one(), c(0.5));
        // Only a move without any turn goes without a rotation window: a small turn still
        // needs its share of the envelope (a heading step of 1e-4 rad in no time does not).
        let small_turn = delta == zero && omega0 == zero;
        let at_rest = omega0 == zero;
        let psi1 = psi0 + delta;
        let mut shape = Shape {
            phases: [Phase { end: one, rotation: None, capacity: zero, speed: zero }; 5],
            count: 0,
            rotations: [Rotation { start: zero, end: one, delta: zero, rate: zero }; 2],
            rotation_count: 0,
        };
        let hold = |shape: &mut Shape<T>, end: T, psi: T| {
            let e = Self::body_direction(u, psi);
            push_phase(shape, Phase { end, rotation: None, capacity: self.capacity(&e), speed: self.top_speed(&e) });
        };
        // A rotation window from `start` to `end` turning from `from` by `by` at `rate`: two
        // phases (the halves sweep half the turn each when it starts at rest; one covering
        // the whole sweep and its overshoot when it does not).
        let turn = |shape: &mut Shape<T>, start: T, end: T, from: T, by: T, rate: T| {
            let k = shape.rotation_count;
            if let Some(r) = shape.rotations.get_mut(k) {
                *r = Rotation { start, end, delta: by, rate };
                shape.rotation_count += 1;
            }
            if rate == zero {
                let mid = from + by * half;
                let (ca, sa) = self.sweep(u, from, mid);
                let (cb, sb) = self.sweep(u, mid, from + by);
                push_phase(shape, Phase { end: (start + end) * half, rotation: Some(k), capacity: ca, speed: sa });
                push_phase(shape, Phase { end, rotation: Some(k), capacity: cb, speed: sb });
            } else {
                // The turn may first run on past where it starts: at the rotation capacity it
                // stops within rate^2 / (2 capacity); the sweep covers that too.
                let over = rate * rate / (c(2.0) * self.rotation_capacity) * sign(rate);
                let (lo, hi) = (
                    real::min(from, real::min(from + by, from + over)),
                    real::max(from, real::max(from + by, from + over)),
                );
                let (ca, sa) = self.sweep(u, lo, hi);
                push_phase(shape, Phase { end, rotation: Some(k), capacity: ca, speed: sa });
            }
        };
        let f = c(0.3);
        match template {
            Template::Straight if small_turn => hold(&mut shape, one, psi0),
            Template::Sweep if !small_turn => turn(&mut shape, zero, one, psi0, delta, omega0),
            Template::Early if !small_turn => {
                turn(&mut shape, zero, f, psi0, delta, omega0);
                hold(&mut shape, one, psi1);
            }
            Template::Late if !small_turn && at_rest => {
                hold(&mut shape, one - f, psi0);
                turn(&mut shape, one - f, one, psi0, delta, zero);
            }
            Template::Middle if !small_turn && at_rest => {
                hold(&mut shape, half - f * half, psi0);
                turn(&mut shape, half - f * half, half + f * half, psi0, delta, zero);
                hold(&mut shape, one, psi1);
            }
            Template::Cruise if !small_turn => {
                // The heading between psi0 and psi1 that puts a strong direction along u.
                let psic = self.cruise_heading(u, psi0, psi1)?;
                turn(&mut shape, zero, f, psi0, psic - psi0, omega0);
                hold(&mut shape, one - f, psic);
                turn(&mut shape, one - f, one, psic, psi1 - psic, zero);
            }
            _ => return None,
        }
        Some(shape)
    }

    /// The plan of a move along its line with no turn and no motion across the line, in
    /// closed form: the trapezoid (accelerate at the direction's capacity, cruise at its top
    /// speed, decelerate) that the general search converges to, when that trapezoid does not
    /// overshoot the goal (`None` otherwise, and for a start or goal speed beyond the top
    /// speed: the general search decides those).
    /// The move is `d` m along `u` from speed `v0` to `v1` at the heading `psi`.
    fn straight(&self, origin: Vector2<T>, u: &Vector2<T>, psi: T, (d, v0, v1): (T, T, T)) -> Option<Trajectory<T>> {
        let e = Self::body_direction(u, psi);
        let a = self.capacity(&e);
        let top = self.top_speed(&e);
        // A start faster than the top speed, or a goal speed beyond it: the general search
        // decides (the trapezoid holds only from within the limit).
        if !a.is_finite() || a <= T::zero() || !top.is_finite() || v0.abs() > top || v1.abs() > top {
            return None;
        }
        let (fast, peak) = bang_bang(a, top, v0, v1, d);
        // The slowest profile must reach back to the goal at the same time: the distances a
        // duration allows run from the slowest profile's to the fastest's, and neither is
        // monotone in the duration when the speeds point away from the goal.
        let slack: T = nalgebra::convert::<f64, T>(1e-9) * (T::one() + d.abs());
        let back = trapezoid_reach(a, top, -v0, -v1, fast).is_some_and(|r| r + d >= -slack);
        if !back || !fast.is_finite() {
            return None;
        }
        let mut translation = Profile::start(T::zero(), v0);
        let (rise, fall) = ((peak - v0) / a, (peak - v1) / a);
        let _ = translation.push_until(a, rise)
            && translation.push_until(T::zero(), fast - fall)
            && translation.push_until(-a, fast);
        let mut across = Profile::start(T::zero(), T::zero());
        let _ = across.push_until(T::zero(), fast);
        let mut heading = Profile::start(psi, T::zero());
        let _ = heading.push_until(T::zero(), fast);
        Some(Trajectory { origin, along: *u, translation, across, heading, duration: fast })
    }

    /// Of the headings strictly between `psi0` and `psi1` that turn a strong body direction
    /// (or its opposite) onto `u`, the one with the largest capacity.
    fn cruise_heading(&self, u: &Vector2<T>, psi0: T, psi1: T) -> Option<T> {
        let (lo, hi) = (real::min(psi0, psi1), real::max(psi0, psi1));
        let margin: T = nalgebra::convert(0.05);
        let angle_u = real::atan2(u.y, u.x);
        let mut best: Option<(T, T)> = None;
        for s in self.strong.iter().take(self.strong_count) {
            // R(-psi) u = s  <=>  psi = angle(u) - angle(s), modulo a turn (and +pi for -s).
            let base = angle_u - real::atan2(s.y, s.x);
            for offset in [T::zero(), T::pi()] {
                let mut psi = base + offset;
                // Into [lo - pi, lo + pi), then the one in (lo, hi).
                while psi < lo {
                    psi += T::two_pi();
                }
                while psi >= lo + T::two_pi() {
                    psi -= T::two_pi();
                }
                if psi > lo + margin && psi < hi - margin {
                    let cap = self.capacity(s);
                    if best.is_none_or(|(_, b)| cap > b) {
                        best = Some((psi, cap));
                    }
                }
            }
        }
        best.map(|(psi, _)| psi)
    }
}

/// What one duration gives: per rotation window its acceleration, first piece and peak rate;
/// the across axis's acceleration and first piece; the shares they take from the line.
#[derive(Clone, Copy, Debug)]
struct Loads<T> {
    rotation: [(T, T, T); 2],
    across: (T, T),
    /// The across axis's share of the acceleration envelope and of the speed limit.
    across_share: (T, T),
    /// The across axis's peak speed, m/s.
    across_peak: T,
}

/// The line's profile over one duration: speeds at the phase boundaries of the forward
/// (accelerating) and backward (decelerating) passes and their accelerations per phase.
#[derive(Clone, Copy, Debug)]
struct Passes<T> {
    forward: [T; 6],
    backward: [T; 6],
    forward_rate: [T; 5],
    backward_rate: [T; 5],
    caps: [T; 5],
}

impl<T: Real, const N: usize> Planner<T, N> {
    /// The loads of the rotation windows and of the across axis for `duration`; `None` when
    /// a rotation exceeds the rotation capacity or speed, or the across axis its capacity.
    fn loads(&self, shape: &Shape<T>, duration: T, q0: T, q1: T, across: (T, T)) -> Option<Loads<T>> {
        let mut rotation = [(T::zero(), T::zero(), T::zero()); 2];
        for (r, slot) in shape.rotations.iter().take(shape.rotation_count).zip(rotation.iter_mut()) {
            let w = (r.end - r.start) * duration;
            let (a, t1, _) = two_piece(r.delta, r.rate, T::zero(), w)?;
            let peak = real::max(r.rate.abs(), (r.rate + a * t1).abs());
            if a.abs() > self.rotation_capacity || peak > self.rotation_speed {
                return None;
            }
            *slot = (a, t1, peak);
        }
        let (a, t1, _) = two_piece(T::zero(), q0, q1, duration)?;
        let peak = real::max(q0.abs(), real::max(q1.abs(), (q0 + a * t1).abs()));
        let share = (a.abs() / across.0, peak / across.1);
        if share.0 > T::one() || share.1 > T::one() {
            return None;
        }
        Some(Loads { rotation, across: (a, t1), across_share: share, across_peak: peak })
    }

    /// The line's capacity in phase `k` given a bound `speed` on its speed there, and the
    /// speed cap there (both less the shares of the rotation and the across axis); `None`
    /// when nothing is left.
    fn phase_limits(&self, phase: &Phase<T>, loads: &Loads<T>, speed: T) -> Option<(T, T)> {
        let (accel, peak) = match phase.rotation.and_then(|k| loads.rotation.get(k)) {
            Some((a, _, peak)) => (a.abs() / self.rotation_capacity, *peak),
            None => (T::zero(), T::zero()),
        };
        let left = T::one() - accel - loads.across_share.0;
        let speed_share = T::one() - peak / self.rotation_speed - loads.across_share.1;
        // The wheels' inertia takes `turning_share omega |v|`, |v| at most the line's speed
        // plus the across axis's: the speed is capped where that would take more than half
        // of what the rotation and the across axis leave.
        let per_speed = self.turning_share * peak;
        let mut cap = phase.speed * speed_share;
        if per_speed > T::zero() {
            let half: T = nalgebra::convert(0.5);
            cap = real::min(cap, half * left / per_speed - loads.across_peak);
        }
        let share = left - per_speed * (speed + loads.across_peak);
        if share < T::zero() || speed_share <= T::zero() || cap <= T::zero() {
            return None;
        }
        Some((phase.capacity * share, cap))
    }

    /// The forward and backward passes of the line for `duration` from speed `v0` to `v1`.
    fn passes(&self, shape: &Shape<T>, loads: &Loads<T>, duration: T, v0: T, v1: T) -> Option<Passes<T>> {
        let zero = T::zero();
        let mut p = Passes {
            forward: [zero; 6],
            backward: [zero; 6],
            forward_rate: [zero; 5],
            backward_rate: [zero; 5],
            caps: [zero; 5],
        };
        let phases = shape.phases.get(..shape.count)?;
        let bound =
            |k: usize| -> T { if k == 0 { zero } else { phases.get(k - 1).map_or(T::one(), |ph| ph.end) * duration } };
        // The speed caps, and the capacity with no turning share (a bound on the speeds).
        p.forward[0] = v0;
        for (k, phase) in phases.iter().enumerate() {
            let dt = bound(k + 1) - bound(k);
            let (c_top, cap) = self.phase_limits(phase, loads, zero)?;
            // A start faster than the cap keeps its speed as a cap in the first phase (the
            // profile cannot jump down). Known: one moving away that fast may turn round up
            // to that speed; capping it at the phase's own cap instead made some plans up to
            // 6.9 times slower (review), so the general search keeps the old rule.
            let cap = if k == 0 { real::max(cap, v0.abs()) } else { cap };
            let start = *p.forward.get(k)?;
            let (c, _) = self.phase_limits(phase, loads, real::min(cap, start.abs() + c_top * dt))?;
            *p.caps.get_mut(k)? = cap;
            *p.forward_rate.get_mut(k)? = c;
            *p.forward.get_mut(k + 1)? = real::min(cap, start + c * dt);
        }
        let last = shape.count;
        *p.backward.get_mut(last)? = v1;
        for (k, phase) in phases.iter().enumerate().rev() {
            let dt = bound(k + 1) - bound(k);
            let (c_top, _) = self.phase_limits(phase, loads, zero)?;
            let cap = *p.caps.get(k)?;
            let end = *p.backward.get(k + 1)?;
            let (c, _) = self.phase_limits(phase, loads, real::min(cap, end.abs() + c_top * dt))?;
            *p.backward_rate.get_mut(k)? = c;
            *p.backward.get_mut(k)? = real::min(cap, end + c * dt);
        }
        let tol: T = nalgebra::convert(1e-9);
        let slack = tol * (T::one() + v0.abs() + v1.abs());
        (*p.forward.get(last)? >= v1 - slack && *p.backward.first()? >= v0 - slack).then_some(p)
    }

    /// The distance the fastest profile of `m` covers in `duration` along `sign` times the
    /// line (`-1`: the mirrored move, whose fastest profile is the original's slowest);
    /// `None` when the duration is too short for the turn, the across axis or the speeds.
    fn reach(&self, shape: &Shape<T>, m: &Motion<T>, sign: T, duration: T) -> Option<T> {
        let loads = self.loads(shape, duration, m.q0, m.q1, m.across)?;
        let p = self.passes(shape, &loads, duration, m.v0 * sign, m.v1 * sign)?;
        Self::covered(shape, &p, duration)
    }

    /// The least duration whose fastest profile (of `m` along `sign` times the line) covers
    /// at least `sign d`, found by bracketing and a safeguarded secant (Illinois) iteration;
    /// `None` when none is found.
    fn least_duration(&self, shape: &Shape<T>, m: &Motion<T>, sign: T, guess: T) -> Option<T> {
        let f = |t: T| self.reach(shape, m, sign, t).map(|x| x - m.d * sign);
        let two: T = nalgebra::convert(2.0);
        let (mut lo, mut f_lo): (T, Option<T>) = (T::zero(), None);
        let mut hi = real::max(guess, nalgebra::convert(1e-3));
        let mut f_hi = f(hi);
        let mut grow = 0;
        while f_hi.is_none_or(|v| v < T::zero()) {
            (lo, f_lo) = (hi, f_hi);
            hi *= two;
            f_hi = f(hi);
            grow += 1;
            if grow > 40 {
                return None;
            }
        }
        let tol = real::max(T::default_epsilon() * nalgebra::convert(256.0), nalgebra::convert(1e-9));
        let mut side = 0i8;
        for _ in 0..MAX_ITERATIONS {
            if hi - lo <= tol * hi {
                break;
            }
            let fh = f_hi.unwrap_or_else(T::zero);
            let t = match f_lo {
                Some(fl) if fl < T::zero() && fh > fl => {
                    let x = hi - fh * (hi - lo) / (fh - fl);
                    // Keep it strictly inside; fall back to bisection near the ends.
                    let margin = (hi - lo) * nalgebra::convert(0.01);
                    real::min(real::max(x, lo + margin), hi - margin)
                }
                _ => (lo + hi) / two,
            };
            match f(t) {
                Some(v) if v >= T::zero() => {
                    (hi, f_hi) = (t, Some(v));
                    if side == 1 {
                        f_lo = f_lo.map(|x| x / two);
                    }
                    side = 1;
                }
                other => {
                    (lo, f_lo) = (t, other);
                    if side == -1 {
                        f_hi = f_hi.map(|x| x / two);
                    }
                    side = -1;
                }
            }
        }
        Some(hi)
    }
}

/// A move in the terms of its line: the distance `d` along `u`, the speeds along (`v0`,
/// `v1`) and across (`q0`, `q1`) it at the start and goal, the across axis's capacity and
/// top speed, the start heading, the turn and the start's turn rate.
#[derive(Clone, Copy, Debug)]
struct Motion<T> {
    d: T,
    v0: T,
    v1: T,
    q0: T,
    q1: T,
    across: (T, T),
    psi0: T,
    delta: T,
    omega0: T,
}

impl<T: Real, const N: usize> Planner<T, N> {
    /// The least duration of `shape` for `m`: the feasible distances in a time form an
    /// interval from the slowest profile's (the mirrored fastest) to the fastest's; the least
    /// time whose interval holds `d`.
    fn solve(&self, shape: &Shape<T>, m: &Motion<T>) -> Option<T> {
        let cap = shape.phases.first()?.capacity;
        if !cap.is_finite() || cap <= T::zero() {
            return None;
        }
        let two: T = nalgebra::convert(2.0);
        let turn = if self.rotation_capacity > T::zero() {
            two * real::sqrt(m.delta.abs() / self.rotation_capacity)
        } else {
            T::zero()
        };
        let guess = two * real::sqrt(m.d.abs() / cap) + (m.v0.abs() + m.v1.abs()) / cap + turn;
        let fast = self.least_duration(shape, m, T::one(), guess)?;
        // Most moves' slowest profile reaches back to the goal at the fastest's time already;
        // that time is then the answer (the slowest profile's own search may land on a later
        // crossing: its distance is not monotone in the duration).
        if self.reach(shape, m, -T::one(), fast).is_some_and(|x| x + m.d >= T::zero()) {
            return Some(fast);
        }
        let slow = self.least_duration(shape, m, -T::one(), guess)?;
        Some(real::max(fast, slow))
    }

    /// The distance a pass's profile covers.
    fn covered(shape: &Shape<T>, p: &Passes<T>, duration: T) -> Option<T> {
        let mut total = T::zero();
        let mut t0 = T::zero();
        for k in 0..shape.count {
            let t1 = shape.phases.get(k)?.end * duration;
            let (f0, cf, g1, cb, cap) = p.curve(k)?;
            total += capped_min_integral(t1 - t0, f0, cf, g1, cb, cap);
            t0 = t1;
        }
        Some(total)
    }

    /// The trajectory of `shape` over `duration` for `m` from `origin` along `u`: the line's
    /// profile is the blend of the fastest and the slowest profile that covers exactly `d`
    /// (both keep every phase's bounds, and so does a blend, the bounds being convex); the
    /// across axis and the rotation windows take their two-piece profiles.
    fn build(
        &self,
        shape: &Shape<T>,
        duration: T,
        origin: Vector2<T>,
        u: &Vector2<T>,
        m: &Motion<T>,
    ) -> Option<Trajectory<T>> {
        let loads = self.loads(shape, duration, m.q0, m.q1, m.across)?;
        let fast = self.passes(shape, &loads, duration, m.v0, m.v1)?;
        let slow = self.passes(shape, &loads, duration, -m.v0, -m.v1)?;
        let most = Self::covered(shape, &fast, duration)?;
        let least = -Self::covered(shape, &slow, duration)?;
        let tiny: T = nalgebra::convert(1e-12);
        let s = if most - least > tiny {
            real::min(real::max((m.d - least) / (most - least), T::zero()), T::one())
        } else {
            T::one()
        };
        let mut translation = Profile::start(T::zero(), m.v0);
        let mut t0 = T::zero();
        for k in 0..shape.count {
            let t1 = shape.phases.get(k)?.end * duration;
            let len = t1 - t0;
            let (a, b) = (fast.curve(k)?, slow.curve(k)?);
            let mut points = [T::zero(); 10];
            let na = kinks(len, a, points.get_mut(..5)?);
            let nb = kinks(len, b, points.get_mut(5..)?);
            // Both lists hold 0 and len; sort the union and step through it.
            let (head, tail) = points.split_at_mut(5);
            let mut all = [T::zero(); 10];
            let mut n = 0;
            for t in head.iter().take(na).chain(tail.iter().take(nb)) {
                if let Some(slot) = all.get_mut(n) {
                    *slot = *t;
                    n += 1;
                }
            }
            let all = all.get_mut(..n)?;
            all.sort_unstable_by(|x, y| x.partial_cmp(y).unwrap_or(core::cmp::Ordering::Equal));
            let v = |t: T| s * capped_min(a, len, t) - (T::one() - s) * capped_min(b, len, t);
            for w in all.windows(2) {
                if let [x, y] = w
                    && *y > *x
                    && !translation.push_until((v(*y) - v(*x)) / (*y - *x), t0 + *y)
                {
                    return None;
                }
            }
            t0 = t1;
        }
        let mut across = Profile::start(T::zero(), m.q0);
        let (aq, tq) = loads.across;
        let _ = across.push_until(aq, tq) && across.push_until(-aq, duration);
        let mut heading = Profile::start(m.psi0, m.omega0);
        if shape.rotation_count == 0 {
            match two_piece(m.delta, m.omega0, T::zero(), duration) {
                Some((a, t1, t2)) => {
                    let _ = heading.push(a, t1) && heading.push(-a, t2);
                }
                None => heading = Profile::hold(m.psi0),
            }
        } else {
            for (r, (a, t1, _)) in shape.rotations.iter().zip(loads.rotation.iter()).take(shape.rotation_count) {
                let (start, end) = (r.start * duration, r.end * duration);
                let _ = heading.push_until(T::zero(), start)
                    && heading.push_until(*a, start + *t1)
                    && heading.push_until(-*a, end);
            }
            let _ = heading.push_until(T::zero(), duration);
        }
        Some(Trajectory { origin, along: *u, translation, across, heading, duration })
    }
}

impl<T: Real> Passes<T> {
    /// Phase `k`'s curves: forward start and rate, backward end and rate, and the cap.
    fn curve(&self, k: usize) -> Option<(T, T, T, T, T)> {
        Some((
            *self.forward.get(k)?,
            *self.forward_rate.get(k)?,
            *self.backward.get(k + 1)?,
            *self.backward_rate.get(k)?,
            *self.caps.get(k)?,
        ))
    }
}

/// `min(V, f0 + cf t, g1 + cb (L - t))` of a phase curve `(f0, cf, g1, cb, V)` at `t`.
fn capped_min<T: Real>((f0, cf, g1, cb, cap): (T, T, T, T, T), len: T, t: T) -> T {
    real::min(cap, real::min(f0 + cf * t, g1 + cb * (len - t)))
}

/// The times in `[0, len]` where a phase curve can bend (where two of its three lines meet),
/// with 0 and `len`, unsorted, into `out` (five slots); how many.
fn kinks<T: Real>(len: T, (f0, cf, g1, cb, cap): (T, T, T, T, T), out: &mut [T]) -> usize {
    let mut n = 0;
    let mut add = |t: T| {
        if let Some(slot) = out.get_mut(n) {
            *slot = t;
            n += 1;
        }
    };
    add(T::zero());
    add(len);
    let inside = |t: T| t > T::zero() && t < len;
    for t in [
        if cf > T::zero() { (cap - f0) / cf } else { -T::one() },
        if cb > T::zero() { len - (cap - g1) / cb } else { -T::one() },
        if cf + cb > T::zero() { (g1 + cb * len - f0) / (cf + cb) } else { -T::one() },
    ] {
        if inside(t) {
            add(t);
        }
    }
    n
}

/// `int_0^L min(V, f0 + cf t, g1 + cb (L - t)) dt` exactly: the integrand is piecewise linear
/// with kinks where two of the three lines meet.
fn capped_min_integral<T: Real>(len: T, f0: T, cf: T, g1: T, cb: T, cap: T) -> T {
    if !len.is_finite() || len <= T::zero() {
        return T::zero();
    }
    let curve = (f0, cf, g1, cb, cap);
    let mut points = [T::zero(); 5];
    let n = kinks(len, curve, &mut points);
    let pts = points.get_mut(..n).unwrap_or(&mut []);
    pts.sort_unstable_by(|a, b| a.partial_cmp(b).unwrap_or(core::cmp::Ordering::Equal));
    let half: T = nalgebra::convert(0.5);
    pts.windows(2).fold(T::zero(), |acc, w| match w {
        [a, b] => acc + (capped_min(curve, len, *a) + capped_min(curve, len, *b)) * half * (*b - *a),
        _ => acc,
    })
}

/// The least time to cover `d` from speed `v0` to `v1` accelerating and braking at `a` with
/// the speed at most `top` (`|v0|, |v1| <= top`), and the peak speed on the way: the
/// trapezoid's closed form (no shorter time reaches `v1` when the distance needs no more).
fn bang_bang<T: Real>(a: T, top: T, v0: T, v1: T, d: T) -> (T, T) {
    let two: T = nalgebra::convert(2.0);
    let ends = v0 * v0 + v1 * v1;
    let shortest = (v1 - v0).abs() / a;
    let low = real::max(v0, v1);
    if d <= (two * low * low - ends) / (two * a) {
        return (shortest, low);
    }
    let peak = real::sqrt((two * a * d + ends) / two);
    if peak <= top {
        return (real::max(shortest, (two * peak - v0 - v1) / a), peak);
    }
    let rise_fall = (two * top - v0 - v1) / a;
    let covered = (two * top * top - ends) / (two * a);
    (rise_fall + (d - covered) / top, top)
}

/// The rest-to-rest trapezoid from `start` over `distance` (either sign) with acceleration
/// `a` and top speed `top` (both positive): accelerate, cruise, decelerate.
fn trapezoid<T: Real, const S: usize>(a: T, top: T, distance: T, start: T) -> Profile<T, S> {
    let zero = T::zero();
    let (time, peak) = bang_bang(a, top, zero, zero, distance.abs());
    let rise = peak / a;
    let a = a * sign(distance);
    let mut p = Profile::start(start, zero);
    let _ = p.push_until(a, rise) && p.push_until(zero, time - rise) && p.push_until(-a, time);
    p
}

/// The distance the fastest profile from `v0` to `v1` (accelerating and braking at `a`,
/// at most `top`; `v0 <= top`, `|v1| <= top`) covers in `duration` s: accelerate, cruise,
/// decelerate; `None` when the duration cannot change the speed from `v0` to `v1`.
fn trapezoid_reach<T: Real>(a: T, top: T, v0: T, v1: T, duration: T) -> Option<T> {
    let two: T = nalgebra::convert(2.0);
    if duration < (v1 - v0).abs() / a {
        return None;
    }
    let ends = v0 * v0 + v1 * v1;
    let peak = (v0 + v1 + a * duration) / two;
    if peak <= top {
        return Some((two * peak * peak - ends) / (two * a));
    }
    let cruise = duration - (two * top - v0 - v1) / a;
    Some((two * top * top - ends) / (two * a) + top * cruise)
}

/// Appends a phase (at most five).
fn push_phase<T: Real>(shape: &mut Shape<T>, phase: Phase<T>) {
    if let Some(slot) = shape.phases.get_mut(shape.count) {
        *slot = phase;
        shape.count += 1;
    }
}

/// +1 or -1.
fn sign<T: Real>(x: T) -> T {
    if x < T::zero() { -T::one() } else { T::one() }
}

/// The largest `|n . e|` over the unit directions `e` from `a` to `b` (counter-clockwise, at
/// most half a turn apart): `|n|` when `n` or `-n` lies on the arc, else the larger end.
fn arc_reach<T: Real>(n: &Vector2<T>, len: T, a: &Vector2<T>, b: &Vector2<T>) -> T {
    let within = |m: &Vector2<T>| cross(a, m) >= T::zero() && cross(m, b) >= T::zero();
    if within(n) || within(&-*n) { len } else { real::max(n.dot(a).abs(), n.dot(b).abs()) }
}

/// The z component of the cross product of two plane vectors.
fn cross<T: Real>(a: &Vector2<T>, b: &Vector2<T>) -> T {
    a.x * b.y - a.y * b.x
}
