//! The motor monitor: finds a failed motor (open winding, broken driver or cable) from the
//! robot's motion alone, without being told.
//!
//! Every tick the controller knows the voltage it applied to each motor and the wheel's
//! measured speed, so its motor model gives the force each motor should push with,
//! `f_i = (V_i - k_e G s_i / r) / (R r / (G k_t eta))`, and its robot model the acceleration
//! those forces should give, `C f`. A velocity observer (a momentum observer, as robot arms
//! use for collision detection) compares that with the measured twist and estimates the
//! acceleration the model misses, `r`. A motor that gives no torque leaves out its column:
//! `r = -c_k f_k`. A model that is wrong as a whole (a heavier robot, weaker motors, a
//! sagging battery) leaves out a share of everything, `r = -g C f`. So for each motor the
//! monitor regresses `r` (less its slow drift, which friction causes) on both at once over a
//! short window (exponential forgetting), and declares motor `k` failed when, for a few
//! ticks,
//!
//! * motor `k`'s hypothesis explains at least [`MotorMonitorConfig::min_share`] of what the
//!   model-wide error leaves. When the two are too alike to be told apart (a motor that does
//!   nearly all the pushing looks like a model-wide error), motor `k` is fitted alone, and
//!   only if the model-wide error that would explain the residual on its own exceeds
//!   [`MotorMonitorConfig::max_model_error`] and motor `k` alone explains it clearly better
//!   (otherwise the monitor waits: a blocked robot looks like a motor that pushes alone),
//! * the fitted share of motor `k`'s force that is missing lies in `[min_deficit, max_deficit]`,
//! * the acceleration that force should make is large enough to see (its rms over the
//!   window above [`MotorMonitorConfig::min_signal`]), and no wheel slips (the window then
//!   holds still),
//! * and the force exceeds what an error of the back-EMF constant could hide
//!   ([`MotorMonitorConfig::emf_uncertainty`]): at speed most of the voltage is back-EMF,
//!   and a steady deficit could also be a slightly wrong constant; and it is at least
//!   [`MotorMonitorConfig::force_uncertainty`] of the largest motor's force: a few per cent
//!   of error in the big forces (their inertia, the voltages' latency) leaves a residual as
//!   large as a small force (without this rule, hard starts while turning dropped healthy
//!   motors of kiwi and six-wheel robots). The cost: a dead motor that carried less than
//!   that share is found only once it has to carry more (on the default robot driving along
//!   a line at 45 to 50 degrees, where the lost motor carries a fifth to a quarter of the
//!   speed, about 200 to 250 ms instead of 110 to 150, measured once in review).
//!
//! Limits, measured in omni-sim (docs/RELIABILITY.md): with the firmware's parameters right
//! it finds a motor lost under load in 50 to 100 ms and raises no false alarm in any shipped
//! scenario; a motor lost while the robot stands or cruises is found when it next pushes
//! (on the square of `scenarios/motor_failure.toml`, at most 550 ms after the loss);
//! parameter errors of 8 to 15 % (mass, motor constant, resistance) can make it drop a
//! healthy motor in hard manoeuvres.
//!
//! Units: the rotation row is scaled by the robot radius `R`, so all three rows are m/s^2.
//! A motor that is commanded no force cannot be told from a dead one, at cruise a failure
//! shows only when the robot next accelerates.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::error::{Error, in_range, positive};
use crate::real::Real;

/// Settings of the [`MotorMonitor`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::MotorMonitorConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct MotorMonitorConfig<T> {
    /// Time constant of the velocity observer and of the filter after it, s.
    pub filter: T,
    /// Time constant of the slow drift subtracted from the residual, s.
    pub drift: T,
    /// The residual must explain at least this share (0..1) by one motor's column.
    pub min_share: T,
    /// Smallest ratio of missing to commanded force that counts as failed.
    pub min_deficit: T,
    /// Largest such ratio (a motor pushing backwards is not "failed").
    pub max_deficit: T,
    /// Smallest acceleration the missing force must make to be seen, m/s^2.
    pub min_signal: T,
    /// Time constant of the window of the regression, s.
    pub window: T,
    /// The two hypotheses (one motor out, the model wrong as a whole) must differ at least
    /// this much (`1 - correlation^2`, 0..1) to be told apart.
    pub distinct: T,
    /// The largest model-wide error (share of every force missing) that the fit may find
    /// beside a failed motor; beyond it the residual is the model's, not one motor's.
    pub max_model_error: T,
    /// The relative error of the back-EMF constant to allow for: a motor is only judged
    /// while its expected force exceeds this share of its back-EMF's part (at 1 m/s the
    /// default robot's back-EMF is worth 22 N, so 5 % of it is 1.1 N).
    pub emf_uncertainty: T,
    /// The relative error of the model's forces to allow for: a motor is only judged while
    /// its expected force exceeds this share of the largest motor's. When one motor pushes
    /// far less than the others, a few per cent of error in the others' forces (their
    /// inertia, the latency of the voltages) leaves a residual as large as its whole force.
    pub force_uncertainty: T,
    /// Consecutive ticks the evidence must last.
    pub debounce: u16,
}

impl<T: Real> Default for MotorMonitorConfig<T> {
    /// 15 ms filters, 0.5 s drift, 40 ms window, 80 % share, deficit 0.6 to 1.4,
    /// 0.3 m/s^2, hypotheses 30 % apart, model-wide error up to 30 %, back-EMF 5 %, forces
    /// 35 % of the largest, 5 ticks.
    fn default() -> Self {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        Self {
            filter: c(0.015),
            drift: c(0.5),
            min_share: c(0.8),
            min_deficit: c(0.6),
            max_deficit: c(1.4),
            min_signal: c(0.3),
            window: c(0.04),
            distinct: c(0.3),
            max_model_error: c(0.3),
            emf_uncertainty: c(0.05),
            force_uncertainty: c(0.35),
            debounce: 5,
        }
    }
}

impl<T: Real> MotorMonitorConfig<T> {
    /// Checks the settings.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`], [`Error::NonFinite`] or [`Error::OutOfRange`] naming the first
    /// setting out of range (`"motor_monitor.window"`).
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.filter, "motor_monitor.filter")?;
        positive(self.drift, "motor_monitor.drift")?;
        in_range(self.min_share, "motor_monitor.min_share", 0.0, 1.0)?;
        positive(self.min_deficit, "motor_monitor.min_deficit")?;
        in_range(self.max_deficit, "motor_monitor.max_deficit", 0.0, f64::INFINITY)?;
        if self.max_deficit < self.min_deficit {
            return Err(Error::OutOfRange {
                what: "motor_monitor.max_deficit",
                wheel: None,
                min: 0.0,
                max: f64::INFINITY,
            });
        }
        in_range(self.min_signal, "motor_monitor.min_signal", 0.0, f64::INFINITY)?;
        positive(self.window, "motor_monitor.window")?;
        in_range(self.distinct, "motor_monitor.distinct", 0.0, 1.0)?;
        in_range(self.max_model_error, "motor_monitor.max_model_error", 0.0, f64::INFINITY)?;
        in_range(self.emf_uncertainty, "motor_monitor.emf_uncertainty", 0.0, f64::INFINITY)?;
        in_range(self.force_uncertainty, "motor_monitor.force_uncertainty", 0.0, 1.0)?;
        if self.debounce == 0 {
            return Err(Error::OutOfRange {
                what: "motor_monitor.debounce",
                wheel: None,
                min: 1.0,
                max: f64::from(u16::MAX),
            });
        }
        Ok(())
    }
}

/// What the monitor concluded this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: nalgebra::Scalar + serde::Serialize",
        deserialize = "T: nalgebra::Scalar + serde::Deserialize<'de>"
    ))
)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotorStatus<T> {
    /// The acceleration the model misses (filtered, drift removed), m/s^2 (rotation times R).
    pub residual: Vector3<T>,
    /// The motor that best explains it and its deficit ratio (1: its whole force is missing).
    pub suspect: Option<(usize, T)>,
    /// The motor declared failed this tick, if one was.
    pub failed: Option<usize>,
}

/// The motor monitor's state.
#[derive(Clone, Debug, PartialEq)]
pub struct MotorMonitor<T: Real, const N: usize> {
    config: MotorMonitorConfig<T>,
    /// `C` with its rotation row times R (m/s^2 per N).
    columns: SMatrix<T, 3, N>,
    /// `|c_k|^2` of each column of `columns`.
    column_norms: SVector<T, N>,
    radius: T,
    /// The observer's velocity and its disturbance estimate; the filtered residual; its drift.
    velocity: Option<Vector3<T>>,
    disturbance: Vector3<T>,
    residual: Vector3<T>,
    drift: Vector3<T>,
    /// Each motor's expected force, and its back-EMF part, through the same dynamics
    /// (observer lag, then filter): `[observed; filtered]`.
    force: [SVector<T, N>; 2],
    emf: [SVector<T, N>; 2],
    /// The regression's window-filtered sums. The model-wide hypothesis `a = -C f` (every
    /// force short by a share), the residual `r`: aa, ar, rr. Per motor, with
    /// `h_k = -c_k f_k`: ah, hh, hr.
    common: [T; 3],
    own: [SVector<T, N>; 3],
    counters: [u16; N],
}

impl<T: Real, const N: usize> MotorMonitor<T, N> {
    /// A monitor for the force coupling `c` (3 x N, the robot's `C`) of a robot of radius `radius` m.
    pub fn new(c: &SMatrix<T, 3, N>, radius: T, config: MotorMonitorConfig<T>) -> Self {
        let mut columns = *c;
        columns.row_mut(2).scale_mut(radius);
        let zero = SVector::zeros();
        Self {
            config,
            columns,
            column_norms: columns.map(|x| x * x).row_sum().transpose(),
            radius,
            velocity: None,
            disturbance: Vector3::zeros(),
            residual: Vector3::zeros(),
            drift: Vector3::zeros(),
            force: [zero; 2],
            emf: [zero; 2],
            common: [T::zero(); 3],
            own: [zero; 3],
            counters: [0; N],
        }
    }

    /// Forgets the filters (after a fault or a change of the healthy motors).
    pub fn reset(&mut self) {
        let zero = SVector::zeros();
        self.velocity = None;
        self.disturbance = Vector3::zeros();
        self.residual = Vector3::zeros();
        self.drift = Vector3::zeros();
        self.force = [zero; 2];
        self.emf = [zero; 2];
        self.common = [T::zero(); 3];
        self.own = [zero; 3];
        self.counters = [0; N];
    }

    /// One tick. `measured`: the body twist `(vx, vy, omega)`; `acceleration`: what the model
    /// says the motors' forces give over the last `dt` s, the rate of the body-frame twist
    /// `(ax, ay, omega_dot)`; `forces`: each motor's expected force, N (0 for motors known to
    /// be failed); `emf`: the part of it its back-EMF takes away, N (`k_e G s / r` over the
    /// voltage per newton); `quiet`: no wheel slips, so the model should hold; `healthy`: the
    /// motors in use.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        measured: &Vector3<T>,
        acceleration: &Vector3<T>,
        forces: &SVector<T, N>,
        emf: &SVector<T, N>,
        quiet: bool,
        healthy: &[bool; N],
        dt: T,
    ) -> MotorStatus<T> {
        let scale = Vector3::new(T::one(), T::one(), self.radius);
        let y = measured.component_mul(&scale);
        let a = acceleration.component_mul(&scale);
        let c = &self.config;
        let k_obs = dt / c.filter;
        let k_filter = dt / (c.filter + dt);
        let k_drift = dt / (c.drift + dt);
        // Momentum observer: v_hat' = a + d, d = (y - v_hat) / filter.
        let v_hat = self.velocity.get_or_insert(y);
        *v_hat += (a + self.disturbance) * dt;
        self.disturbance = (y - *v_hat) * (k_obs / dt);
        self.residual += (self.disturbance - self.residual) * k_filter;
        self.drift += (self.residual - self.drift) * k_drift;
        // The forces through the same dynamics: the observer's discrete first-order lag, then
        // the filter (so that a dead motor's residual is exactly -c_k times this).
        for (state, input) in [(&mut self.force, forces), (&mut self.emf, emf)] {
            let [observed, filtered] = state;
            *observed += (input - *observed) * k_obs;
            *filtered += (*observed - *filtered) * k_filter;
        }
        let change = self.residual - self.drift;
        // Motor k alone must leave at most this share of what the model-wide error alone
        // leaves, to be preferred to it when the two are alike.
        let clearly: T = nalgebra::convert(0.8);
        let mut failed = None;
        let mut suspect: Option<(usize, T, T)> = None;
        if quiet {
            // The window holds still while a wheel slips (the model does not hold then).
            let w = dt / (c.window + dt);
            let filtered = &self.force[1];
            let ga = -(self.columns * filtered);
            let now = [ga.norm_squared(), ga.dot(&change), change.norm_squared()];
            for (s, x) in self.common.iter_mut().zip(now) {
                *s += (x - *s) * w;
            }
            let [saa, sar, srr] = self.common;
            // Motor k's hypothesis h_k = -c_k f_k in Gram form: ga.h_k = -f_k (c_k.ga),
            // |h_k|^2 = f_k^2 |c_k|^2, h_k.r = -f_k (c_k.r): two 3 x N products per tick, not
            // three 3-vector dot products per motor.
            let along_ga = self.columns.tr_mul(&ga);
            let along_change = self.columns.tr_mul(&change);
            // The best suspect so far (a flag and a triple: an Option's test costs more per motor).
            let (mut found, mut best) = (false, (0, T::zero(), T::zero()));
            let [ah, hh, hr] = &mut self.own;
            let sums = ah.as_mut_slice().iter_mut().zip(hh.as_mut_slice().iter_mut()).zip(hr.as_mut_slice().iter_mut());
            let inputs = healthy
                .iter()
                .zip(filtered.as_slice())
                .zip(along_ga.as_slice().iter().zip(self.column_norms.as_slice()).zip(along_change.as_slice()));
            for (k, (((ah, hh), hr), ((ok, f), ((p, n), q)))) in sums.zip(inputs).enumerate() {
                let (ok, f) = (*ok, *f);
                let x = if ok { [-f * *p, f * f * *n, -f * *q] } else { [T::zero(); 3] };
                *ah += (x[0] - *ah) * w;
                *hh += (x[1] - *hh) * w;
                *hr += (x[2] - *hr) * w;
                let (sah, shh, shr) = (*ah, *hh, *hr);
                if !ok || shh <= T::zero() || srr <= T::zero() {
                    continue;
                }
                let det = saa * shh - sah * sah;
                let (deficit, gain) = if det > c.distinct * saa * shh {
                    // Told apart: fit both at once.
                    ((saa * shr - sah * sar) / det, (shh * sar - sah * shr) / det)
                } else if saa > T::zero()
                    && (sar / saa).abs() > c.max_model_error
                    && srr - shr * shr / shh < clearly * (srr - sar * sar / saa)
                {
                    // h_k is nearly parallel to the model-wide hypothesis (motor k does most of
                    // the pushing). It is this motor's when the model-wide error that would
                    // explain the residual on its own is too large to be the model's, and motor
                    // k alone leaves at most 80 % of what that error leaves unexplained: the
                    // other motors' small share moved the robot as it should. A blocked robot
                    // (against a wall) or one far heavier than its model leaves the opposite,
                    // the model-wide pattern exactly; when the other motors push nothing at
                    // all the two cannot be told apart and the monitor waits.
                    (shr / shh, T::zero())
                } else {
                    continue;
                };
                // The fit must explain the residual, by this motor and not by the model as a
                // whole (then its model-wide coefficient would be large).
                let share = (gain * sar + deficit * shr) / srr;
                let own = gain.abs() <= c.max_model_error;
                if own && (!found || share > best.1) {
                    (found, best) = (true, (k, share, deficit));
                }
            }
            suspect = found.then_some(best);
            // The suspect's evidence, judged once (the counters of the others reset).
            let evident = suspect.and_then(|(j, share, deficit)| {
                let signal2 = self.own[1].get(j).copied().unwrap_or_else(T::zero);
                // The missing force must exceed what an error of the back-EMF constant could
                // hide (at speed most of the voltage is back-EMF) and what a few per cent of
                // error in the largest force could.
                let f = self.force[1].get(j).copied().unwrap_or_else(T::zero).abs();
                let e = self.emf[1].get(j).copied().unwrap_or_else(T::zero).abs();
                let ok = share >= c.min_share
                    && deficit >= c.min_deficit
                    && deficit <= c.max_deficit
                    && signal2 >= c.min_signal * c.min_signal
                    && f >= c.emf_uncertainty * e
                    && self.force[1].iter().all(|x| f >= c.force_uncertainty * x.abs());
                ok.then_some(j)
            });
            for (k, n) in self.counters.iter_mut().enumerate() {
                *n = if evident == Some(k) { n.saturating_add(1) } else { 0 };
                if *n >= c.debounce {
                    failed = Some(k);
                }
            }
            if failed.is_some() {
                self.counters = [0; N];
            }
        }
        MotorStatus { residual: change, suspect: suspect.map(|(k, _, d)| (k, d)), failed }
    }
}
