//! Waypoint sequences (issue 21 item 4): one trajectory through a list of poses, stopping
//! where asked and passing the others at the speed that makes the whole sequence quickest.
//!
//! Each leg is omni-core's plan from the previous waypoint's state to the next one's
//! ([`Planner::plan`], so every leg keeps to the envelope); a waypoint passed without
//! stopping is crossed along the bisector of its two legs (`u_in + u_out`, the direction a
//! smooth path through a corner takes), at a speed between 0 and the top speed in that
//! direction at its heading. The speeds are chosen by coordinate descent: each in turn,
//! over the two legs it touches, by a scan of [`SCAN`] speeds refined by a golden-section
//! search, for [`SWEEPS`] sweeps; a speed whose legs cannot be planned counts as infinitely
//! slow, so the descent never leaves the plans it can make, and the sequence is never slower
//! than stopping at every waypoint (where it starts). Bounded work: at most
//! `waypoints x SWEEPS x (SCAN + GOLDEN) x 2` plans.
//!
//! Every waypoint is crossed with no turn rate (omni-core's plans end without one), so a
//! waypoint whose heading differs from the next one's is crossed while the heading holds;
//! and a waypoint that coincides with the one before (within 1e-9 m) has no direction to be
//! passed along, so the robot stops there.
//!
//! Frames: world poses (m, rad); the pass-through velocities are world-frame.

use nalgebra::Vector2;
use omni_core::Pose;
use omni_core::planner::{PlanError, Planner, Reference, State, Trajectory};

/// Coordinate-descent sweeps over the pass-through speeds.
pub const SWEEPS: usize = 3;
/// Speeds scanned per waypoint and sweep before the golden-section refinement.
pub const SCAN: usize = 9;
/// Golden-section steps after the scan.
pub const GOLDEN: usize = 12;

/// One waypoint of a sequence: a pose, and whether the robot stops there (the last always
/// does).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// World pose, m and rad.
    pub pose: Pose<f64>,
    /// Stop at it (else pass it at the speed the sequence chooses).
    pub stop: bool,
}

/// A planned sequence: its legs, each with its start time, s.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    legs: Vec<(f64, Trajectory<f64>)>,
    /// The speed each waypoint is passed at, m/s (0 where it stops).
    pub speeds: Vec<f64>,
}

impl Sequence {
    /// The time the whole sequence takes, s.
    pub fn duration(&self) -> f64 {
        self.legs.last().map_or(0.0, |(t0, leg)| t0 + leg.duration())
    }

    /// The legs, with their start times.
    pub fn legs(&self) -> &[(f64, Trajectory<f64>)] {
        &self.legs
    }

    /// The reference at time `t` s from the start (before 0 the start, after the end the
    /// last goal held).
    pub fn sample(&self, t: f64) -> Reference<f64> {
        let k = self.legs.partition_point(|(t0, _)| *t0 <= t).saturating_sub(1);
        match self.legs.get(k) {
            Some((t0, leg)) => leg.sample(t - t0),
            None => Reference::default(),
        }
    }
}

/// The pass-through direction at waypoint `k` of `points` (the start first), or None where
/// the path turns back on itself (the robot must stop there).
fn bisector(points: &[Vector2<f64>], k: usize) -> Option<Vector2<f64>> {
    let (a, b, c) = (points.get(k)?, points.get(k + 1)?, points.get(k + 2)?);
    let unit = |v: Vector2<f64>| (v.norm() > 1e-9).then(|| v.normalize());
    let sum = unit(b - a)? + unit(c - b)?;
    (sum.norm() > 1e-6).then(|| sum.normalize())
}

/// The world state at waypoint `w` passed at `speed` along `direction`.
fn state_at(w: &Waypoint, direction: Option<Vector2<f64>>, speed: f64) -> State<f64> {
    let v = direction.map_or(Vector2::zeros(), |d| d * speed);
    State { pose: w.pose, vx: v.x, vy: v.y, omega: 0.0 }
}

/// Plans `waypoints` from `start` (see the module documentation).
///
/// # Errors
///
/// [`PlanError::Infeasible`] for an empty list; otherwise the planner's error for a leg it
/// cannot plan even stopping at every waypoint.
pub fn plan_sequence<const N: usize>(
    planner: &Planner<f64, N>,
    start: &State<f64>,
    waypoints: &[Waypoint],
) -> Result<Sequence, PlanError> {
    if waypoints.is_empty() {
        return Err(PlanError::Infeasible);
    }
    let points: Vec<Vector2<f64>> = std::iter::once(Vector2::new(start.pose.x, start.pose.y))
        .chain(waypoints.iter().map(|w| Vector2::new(w.pose.x, w.pose.y)))
        .collect();
    let last = waypoints.len() - 1;
    let directions: Vec<Option<Vector2<f64>>> = (0..waypoints.len())
        .map(|k| if k == last || waypoints[k].stop { None } else { bisector(&points, k) })
        .collect();
    let tops: Vec<f64> = waypoints
        .iter()
        .zip(&directions)
        .map(|(w, d)| {
            d.map_or(0.0, |d| {
                let (s, c) = w.pose.heading.sin_cos();
                planner.top_speed(&Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y))
            })
        })
        .collect();
    let state = |k: usize, speeds: &[f64]| state_at(&waypoints[k], directions[k], speeds[k]);
    // The time of leg k (into waypoint k), infinite when it cannot be planned.
    let leg = |k: usize, speeds: &[f64]| -> f64 {
        let from = if k == 0 { *start } else { state(k - 1, speeds) };
        planner.plan(&from, &state(k, speeds)).map_or(f64::INFINITY, |t| t.duration())
    };
    let mut speeds = vec![0.0; waypoints.len()];
    for _ in 0..SWEEPS {
        for k in (0..waypoints.len()).filter(|k| directions[*k].is_some()) {
            let mut trial = speeds.clone();
            let mut cost = |v: f64| {
                trial[k] = v;
                leg(k, &trial) + leg(k + 1, &trial)
            };
            let top = tops[k];
            let (mut best_v, mut best) = (speeds[k], cost(speeds[k]));
            for j in 0..=SCAN {
                let v = top * j as f64 / SCAN as f64;
                let c = cost(v);
                if c < best {
                    (best_v, best) = (v, c);
                }
            }
            // Golden section around the best scanned speed.
            let step = top / SCAN as f64;
            let (mut a, mut b) = ((best_v - step).max(0.0), (best_v + step).min(top));
            let g = (5f64.sqrt() - 1.0) / 2.0;
            for _ in 0..GOLDEN {
                let (x1, x2) = (b - g * (b - a), a + g * (b - a));
                let (c1, c2) = (cost(x1), cost(x2));
                if c1 < best {
                    (best_v, best) = (x1, c1);
                }
                if c2 < best {
                    (best_v, best) = (x2, c2);
                }
                if c1 <= c2 { b = x2 } else { a = x1 }
            }
            speeds[k] = best_v;
        }
    }
    let mut legs = Vec::with_capacity(waypoints.len());
    let mut t0 = 0.0;
    for k in 0..waypoints.len() {
        let from = if k == 0 { *start } else { state(k - 1, &speeds) };
        let trajectory = planner.plan(&from, &state(k, &speeds))?;
        let d = trajectory.duration();
        legs.push((t0, trajectory));
        t0 += d;
    }
    Ok(Sequence { legs, speeds })
}
