//! What the robot's software sees: encoder counts, a rate gyro, and an overhead pose sensor
//! with its frame rate, noise, latency and lost frames. The truth is only logged.

use std::collections::VecDeque;

use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use crate::scenario::{GyroSpec, PoseSpec};

/// A MEMS rate gyro: the true rate plus a bias that wanders (a random walk) plus white noise.
#[derive(Clone, Debug)]
pub struct Gyro {
    spec: GyroSpec,
    /// The current bias, rad/s.
    pub bias: f64,
}

impl Gyro {
    /// A gyro with its constant bias.
    pub fn new(spec: &GyroSpec) -> Self {
        Self { spec: spec.clone(), bias: spec.bias_deg_s.to_radians() }
    }

    /// One reading (rad/s) of the true rate `omega` after `dt` s since the last.
    pub fn read(&mut self, omega: f64, dt: f64, rng: &mut impl Rng) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        let walk: f64 = StandardNormal.sample(rng);
        self.bias += self.spec.bias_drift_deg_s.to_radians() * dt.sqrt() * walk;
        omega + self.bias + self.spec.noise_deg_s.to_radians() * n
    }
}

/// One frame of the pose sensor: the pose (world, m and rad) seen at `captured` s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseFrame {
    /// When the picture was taken, s.
    pub captured: f64,
    /// World x, m.
    pub x: f64,
    /// World y, m.
    pub y: f64,
    /// Heading, rad.
    pub heading: f64,
}

/// An overhead camera system: frames at a fixed rate, each with noise, delivered after the
/// latency unless lost.
#[derive(Clone, Debug)]
pub struct PoseSensor {
    spec: PoseSpec,
    next_capture: f64,
    in_flight: VecDeque<(f64, PoseFrame)>,
}

impl PoseSensor {
    /// A sensor whose first frame is taken at time 0.
    pub fn new(spec: &PoseSpec) -> Self {
        Self { spec: spec.clone(), next_capture: 0.0, in_flight: VecDeque::new() }
    }

    /// Takes the frames due by time `t` (the robot at `pose`), and returns the newest frame
    /// delivered by `t`, if any arrived since the last call.
    pub fn poll(&mut self, t: f64, pose: (f64, f64, f64), rng: &mut impl Rng) -> Option<PoseFrame> {
        if !self.spec.enabled {
            return None;
        }
        let period = 1.0 / self.spec.rate_hz;
        while self.next_capture <= t + 1e-12 {
            // Taken at the tick nearest after its schedule (within one control period).
            let captured = t;
            self.next_capture += period;
            let lost = rng.random::<f64>() < self.spec.dropout;
            let (nx, ny, nh): (f64, f64, f64) =
                (StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng));
            if !lost {
                let frame = PoseFrame {
                    captured,
                    x: pose.0 + self.spec.noise_m * nx,
                    y: pose.1 + self.spec.noise_m * ny,
                    heading: pose.2 + self.spec.noise_deg.to_radians() * nh,
                };
                self.in_flight.push_back((captured + self.spec.latency, frame));
            }
        }
        let mut newest = None;
        while let Some(&(arrives, frame)) = self.in_flight.front() {
            if arrives > t + 1e-12 {
                break;
            }
            newest = Some(frame);
            self.in_flight.pop_front();
        }
        newest
    }
}
