//! The wiring self-test: a few seconds of planned pushes that find a swapped pair of wheels,
//! a swapped pair of motor cables, an inverted motor or an inverted encoder, and name them.
//!
//! The test energises one motor at a time with a constant voltage (small enough that no
//! wheel slips) while every other motor is braked (0 V: its back-EMF shorted), for
//! [`WiringTestConfig::push`] s, then brakes all for [`WiringTestConfig::rest`] s. Braking
//! is the same whatever the polarity of a motor, so the physics does not depend on the
//! wiring being right: each braked motor is a damper `b_j = k_e G / r` over `R r / (G k_t
//! eta)` (N s/m at the rim), and within a few tens of milliseconds the robot reaches the
//! steady twist where the pushing motor's force balances the dampers,
//! `v = (D^T B D)^-1 D^T e_w f`. Its wheels then turn at `D v` and the gyro reads `omega`;
//! the pose sensor, when the robot has one, sees it move by `(vx, vy)`. Miswiring permutes
//! and flips this pattern: channel `k` drives another wheel or backwards, an encoder channel
//! reads another wheel or backwards. Every single fault (and the correct wiring) is scored by
//! how well its predicted patterns, each with its own positive scale, explain the
//! measurements; the report names the best and the margin to the runner-up.
//!
//! Without the pose sensor a symmetric robot can hide a swap: for the paper's symmetric
//! four-wheel robot, swapping wheels 0 and 3 gives exactly the wheel speeds and gyro readings
//! of swapping 1 and 2 (the test then reports the ambiguity through a margin near 1); the
//! robot's own motion, seen from outside, tells them apart.

use nalgebra::{Matrix3, SMatrix, SVector};

use crate::dynamics::Robot;
use crate::error::{Error, positive};
use crate::motor::VoltageModel;
use crate::real::Real;

/// Settings of the self-test.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::WiringTestConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct WiringTestConfig<T> {
    /// The pushing motor's voltage, V.
    pub voltage: T,
    /// How long each push lasts, s (the measurement is the mean of its second half).
    pub push: T,
    /// The pause (motors braked) after each push, s.
    pub rest: T,
    /// The weight of the gyro's rate against the wheels' speeds, m (the robot radius).
    pub gyro_weight: T,
}

impl<T: Real> WiringTestConfig<T> {
    /// Pushes whose stall force is half the smallest traction limit (`limits`, N) for 0.3 s,
    /// 0.3 s of rest, the gyro weighed by the robot's radius.
    pub fn for_robot<const N: usize>(
        robot: &Robot<T, N>,
        motors: &[VoltageModel<T>; N],
        limits: &SVector<T, N>,
    ) -> Self {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        let gain = motors.iter().fold(T::zero(), |m, v| m.max(v.force_gain));
        Self { voltage: limits.min() * c(0.5) * gain, push: c(0.3), rest: c(0.3), gyro_weight: robot.layout().radius() }
    }

    /// Checks that every setting is finite and positive.
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::NonPositive`] naming the first setting that is not
    /// finite and positive.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.voltage, "wiring.voltage")?;
        positive(self.push, "wiring.push")?;
        positive(self.rest, "wiring.rest")?;
        positive(self.gyro_weight, "wiring.gyro_weight")?;
        Ok(())
    }
}

/// A wiring fault (wheels numbered as the layout lists them, from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Wiring {
    /// Everything as configured.
    Consistent,
    /// Motor `k` turns its wheel backwards for a positive voltage.
    InvertedMotor(usize),
    /// Encoder `k` counts backwards.
    InvertedEncoder(usize),
    /// Both the motor and the encoder of wheel `k` are inverted.
    InvertedMotorAndEncoder(usize),
    /// Wheels `i` and `j` are swapped (their motor and encoder channels both).
    SwappedWheels(usize, usize),
    /// The motor cables of wheels `i` and `j` are swapped (channel `i` drives wheel `j`).
    SwappedMotors(usize, usize),
    /// The encoder cables of wheels `i` and `j` are swapped (channel `i` reads wheel `j`).
    SwappedEncoders(usize, usize),
}

impl Wiring {
    /// For motor channel `k`: the wheel it drives and whether forwards.
    fn motor(&self, k: usize) -> (usize, bool) {
        match *self {
            Wiring::InvertedMotor(m) | Wiring::InvertedMotorAndEncoder(m) if m == k => (k, false),
            Wiring::SwappedWheels(i, j) | Wiring::SwappedMotors(i, j) if k == i => (j, true),
            Wiring::SwappedWheels(i, j) | Wiring::SwappedMotors(i, j) if k == j => (i, true),
            _ => (k, true),
        }
    }

    /// For encoder channel `k`: the wheel it reads and whether forwards.
    fn encoder(&self, k: usize) -> (usize, bool) {
        match *self {
            Wiring::InvertedEncoder(m) | Wiring::InvertedMotorAndEncoder(m) if m == k => (k, false),
            Wiring::SwappedWheels(i, j) | Wiring::SwappedEncoders(i, j) if k == i => (j, true),
            Wiring::SwappedWheels(i, j) | Wiring::SwappedEncoders(i, j) if k == j => (i, true),
            _ => (k, true),
        }
    }
}

/// The test's conclusion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WiringReport<T> {
    /// The wiring that best explains the measurements.
    pub verdict: Wiring,
    /// Its unexplained share of the measurements (0 is a perfect fit).
    pub misfit: T,
    /// The runner-up's misfit over the verdict's: how sure the verdict is (above 3 is clear,
    /// near 1 means the two cannot be told apart).
    pub margin: T,
    /// The runner-up.
    pub runner_up: Wiring,
}

/// What one push measured: the mean wheel speeds (m/s) and gyro rate (rad/s, NaN without a
/// gyro) of its second half, and the body-frame displacement (m) over the push that the pose
/// sensor saw (NaN without one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushResponse<T, const N: usize> {
    /// Mean wheel speeds, m/s.
    pub wheel_speeds: SVector<T, N>,
    /// Mean gyro rate, rad/s.
    pub gyro: T,
    /// Body-frame displacement `(dx, dy)` over the push, m.
    pub displacement: (T, T),
    /// The push's duration, s.
    pub duration: T,
}

/// The self-test's state: which push, how far into it, what it saw.
#[derive(Clone, Debug, PartialEq)]
pub struct WiringTest<T: Real, const N: usize> {
    config: WiringTestConfig<T>,
    elapsed: T,
    push: usize,
    /// Sums over the push's second half: speeds, gyro, samples; and the pose at its start.
    sums: (SVector<T, N>, T, T),
    start_pose: Option<(T, T, T)>,
    last_pose: Option<(T, T, T)>,
    responses: [Option<PushResponse<T, N>>; N],
    done: bool,
}

impl<T: Real, const N: usize> WiringTest<T, N> {
    /// A test starting now.
    ///
    /// # Errors
    /// The configuration's error ([`WiringTestConfig::validate`]).
    pub fn new(config: WiringTestConfig<T>) -> Result<Self, Error> {
        config.validate()?;
        Ok(Self {
            config,
            elapsed: T::zero(),
            push: 0,
            sums: (SVector::zeros(), T::zero(), T::zero()),
            start_pose: None,
            last_pose: None,
            responses: [None; N],
            done: false,
        })
    }

    /// The total duration of the test, s.
    pub fn duration(&self) -> T {
        (self.config.push + self.config.rest) * nalgebra::convert::<f64, T>(N as f64)
    }

    /// True once every push is done.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// What each push measured.
    pub fn responses(&self) -> &[Option<PushResponse<T, N>>; N] {
        &self.responses
    }

    /// One tick after `dt` s with the measured wheel speeds (m/s), gyro rate (rad/s) and the
    /// newest pose-sensor fix `(x, y, heading)` (m, rad): the voltages to apply (V, our sign
    /// convention; the drivers apply the configured polarity as always, so a miswired motor
    /// shows).
    pub fn step(
        &mut self,
        wheel_speeds: &SVector<T, N>,
        gyro: Option<T>,
        pose: Option<(T, T, T)>,
        dt: T,
    ) -> SVector<T, N> {
        let mut volts = SVector::<T, N>::zeros();
        if self.done || !dt.is_finite() || dt <= T::zero() || !wheel_speeds.iter().all(|v| v.is_finite()) {
            return volts;
        }
        let c = self.config;
        let half: T = nalgebra::convert(0.5);
        if let Some(p) = pose.filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite()) {
            self.last_pose = Some(p);
        }
        if self.elapsed < c.push {
            if self.start_pose.is_none() {
                self.start_pose = self.last_pose.or(Some((T::zero() / T::zero(), T::zero(), T::zero())));
            }
            if let Some(v) = volts.get_mut(self.push) {
                *v = c.voltage;
            }
            if self.elapsed >= c.push * half {
                let g = gyro.filter(|g| g.is_finite());
                self.sums.0 += wheel_speeds;
                self.sums.1 += g.unwrap_or_else(|| T::zero() / T::zero());
                self.sums.2 += T::one();
            }
        } else if self.sums.2 > T::zero() {
            let n = self.sums.2;
            let displacement = match (self.start_pose, self.last_pose) {
                (Some((x0, y0, h0)), Some((x1, y1, _))) if x0.is_finite() => {
                    let (s, co) = crate::real::sin_cos(h0);
                    let (dx, dy) = (x1 - x0, y1 - y0);
                    (co * dx + s * dy, -s * dx + co * dy)
                }
                _ => (T::zero() / T::zero(), T::zero() / T::zero()),
            };
            if let Some(r) = self.responses.get_mut(self.push) {
                *r = Some(PushResponse {
                    wheel_speeds: self.sums.0 / n,
                    gyro: self.sums.1 / n,
                    displacement,
                    duration: c.push,
                });
            }
            self.sums = (SVector::zeros(), T::zero(), T::zero());
            self.start_pose = None;
        }
        self.elapsed += dt;
        if self.elapsed >= c.push + c.rest {
            self.elapsed = T::zero();
            self.push += 1;
            self.done = self.push >= N;
        }
        volts
    }

    /// The verdict, once the test is done (`None` before, or when a push measured nothing).
    pub fn report(&self, robot: &Robot<T, N>, motors: &[VoltageModel<T>; N]) -> Option<WiringReport<T>> {
        if !self.done {
            return None;
        }
        let mut responses = [PushResponse {
            wheel_speeds: SVector::zeros(),
            gyro: T::zero(),
            displacement: (T::zero(), T::zero()),
            duration: T::one(),
        }; N];
        for (r, m) in responses.iter_mut().zip(self.responses.iter()) {
            *r = (*m)?;
        }
        Some(analyse(robot, motors, &responses, self.config.gyro_weight))
    }
}

/// Scores every wiring against the measured push responses (also usable on logged data).
///
/// Pushing wheel `w` with every other motor braked, the steady twist is
/// `v_w = (D^T B D)^-1 D^T e_w` times the push's force (the damping `b_j` of each motor from
/// its voltage model: `speed_gain / force_gain`). A wiring predicts, for the push on channel
/// `k`, the wheel it drives `w` with a sign `s`, the encoder readings
/// `m_e = s_e s (D v_w)_{wheel(e)}`, the gyro's `s omega_w` and the displacement `s (vx, vy)_w`,
/// each up to one positive scale per push; the misfit is the share of all measurements the
/// best scales leave unexplained.
pub fn analyse<T: Real, const N: usize>(
    robot: &Robot<T, N>,
    motors: &[VoltageModel<T>; N],
    responses: &[PushResponse<T, N>; N],
    gyro_weight: T,
) -> WiringReport<T> {
    let d = robot.layout().velocity_coupling();
    let b = SVector::<T, N>::from_fn(|k, _| motors.get(k).map_or(T::one(), |m| m.speed_gain / m.force_gain));
    let dbd: Matrix3<T> = d.transpose() * SMatrix::<T, N, N>::from_diagonal(&b) * d;
    let twist_per_push: SMatrix<T, 3, N> = dbd.try_inverse().unwrap_or_else(Matrix3::zeros) * d.transpose();
    let speeds_per_push: SMatrix<T, N, N> = d * twist_per_push;
    // Each response as one vector: wheel speeds, gyro times the radius, displacement over
    // the push's duration (a speed); missing parts are left out of both sides.
    let measured = |r: &PushResponse<T, N>| -> (SVector<T, N>, Option<T>, Option<(T, T)>) {
        let g = r.gyro.is_finite().then_some(r.gyro * gyro_weight);
        let (dx, dy) = r.displacement;
        let disp = (dx.is_finite() && dy.is_finite()).then(|| (dx / r.duration, dy / r.duration));
        (r.wheel_speeds, g, disp)
    };
    let total: T = responses
        .iter()
        .map(|r| {
            let (m, g, disp) = measured(r);
            m.norm_squared() + g.map_or(T::zero(), |g| g * g) + disp.map_or(T::zero(), |(x, y)| x * x + y * y)
        })
        .fold(T::zero(), |a, b| a + b);
    let misfit = |w: &Wiring| -> T {
        let mut left = T::zero();
        for (k, r) in responses.iter().enumerate() {
            let (m, g, disp) = measured(r);
            let (wheel, forward) = w.motor(k);
            let sign = if forward { T::one() } else { -T::one() };
            let mut p = SVector::<T, N>::zeros();
            for (e, pe) in p.iter_mut().enumerate() {
                let (read, ok) = w.encoder(e);
                let value = speeds_per_push.get((read, wheel)).copied().unwrap_or_else(T::zero) * sign;
                *pe = if ok { value } else { -value };
            }
            let v = crate::real::column(&twist_per_push, wheel) * sign;
            let (mut pp, mut py, mut yy) = (p.norm_squared(), p.dot(&m), m.norm_squared());
            if let Some(g) = g {
                let pg = v.z * gyro_weight;
                pp += pg * pg;
                py += pg * g;
                yy += g * g;
            }
            if let Some((x, y)) = disp {
                pp += v.x * v.x + v.y * v.y;
                py += v.x * x + v.y * y;
                yy += x * x + y * y;
            }
            // The best positive scale; a pattern pointing the wrong way explains nothing.
            let explained = if pp > T::zero() && py > T::zero() { py * py / pp } else { T::zero() };
            left += yy - explained;
        }
        if total > T::zero() { left / total } else { T::zero() }
    };
    let mut best = (Wiring::Consistent, misfit(&Wiring::Consistent));
    let mut second = (Wiring::Consistent, T::max_value().unwrap_or_else(T::one));
    let mut consider = |w: Wiring| {
        let m = misfit(&w);
        if m < best.1 {
            second = best;
            best = (w, m);
        } else if m < second.1 {
            second = (w, m);
        }
    };
    for k in 0..N {
        consider(Wiring::InvertedMotor(k));
        consider(Wiring::InvertedEncoder(k));
        consider(Wiring::InvertedMotorAndEncoder(k));
        for j in k + 1..N {
            consider(Wiring::SwappedWheels(k, j));
            consider(Wiring::SwappedMotors(k, j));
            consider(Wiring::SwappedEncoders(k, j));
        }
    }
    let tiny: T = nalgebra::convert(1e-12);
    WiringReport { verdict: best.0, misfit: best.1, margin: second.1 / best.1.max(tiny), runner_up: second.0 }
}
