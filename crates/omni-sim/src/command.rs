//! The commands the robot receives by radio: a twist profile, or the off-board waypoint
//! follower, which sees the robot only through the pose sensor.

use nalgebra::Vector2;
use omni_core::odometry::wrap_angle;
use omni_core::{Command, Twist};

use crate::scenario::CommandSpec;
use crate::sensors::PoseFrame;

/// The command source of a run.
#[derive(Clone, Debug)]
pub struct CommandSource<'a> {
    spec: &'a CommandSpec,
    waypoint: usize,
}

impl<'a> CommandSource<'a> {
    /// A source for `spec`, at its first waypoint.
    pub fn new(spec: &'a CommandSpec) -> Self {
        Self { spec, waypoint: 0 }
    }

    /// True when the command is a waypoint follower (it needs the pose sensor).
    pub fn follows_waypoints(&self) -> bool {
        self.spec.segments.is_empty() && !self.spec.waypoints.is_empty()
    }

    /// The command at time `t`, the robot last seen at `seen` (the newest pose-sensor frame;
    /// `None` before the first arrives, when the follower asks the robot to stand still).
    pub fn at(&mut self, t: f64, seen: Option<&PoseFrame>) -> Command<f64> {
        let c = self.spec;
        if !c.segments.is_empty() {
            let mut start = 0.0;
            for seg in &c.segments {
                if t < start + seg.duration {
                    let tw = Twist::new(seg.vx, seg.vy, seg.omega);
                    return Command { twist: tw, frame: seg.frame, center_of_rotation: Vector2::zeros() };
                }
                start += seg.duration;
            }
            return Command::body(Twist::zero());
        }
        let Some(pose) = seen else { return Command::field(Twist::zero()) };
        loop {
            let Some(wp) = c.waypoints.get(self.waypoint) else { return Command::field(Twist::zero()) };
            let to_go = Vector2::new(wp.x, wp.y) - Vector2::new(pose.x, pose.y);
            if to_go.norm() < c.tolerance && self.waypoint + 1 < c.waypoints.len() {
                self.waypoint += 1;
                continue;
            }
            // Proportional approach at the cruise speed, slowing within 0.25 m of the target.
            let speed = (to_go.norm() / 0.25).min(1.0) * c.speed;
            let v = if to_go.norm() > 1e-9 { to_go.normalize() * speed } else { Vector2::zeros() };
            let turn = (wrap_angle(wp.heading_deg.to_radians() - pose.heading) * 4.0).clamp(-c.turn_rate, c.turn_rate);
            return Command::field(Twist::new(v.x, v.y, turn));
        }
    }

    /// The path segment being followed (previous waypoint or start, current waypoint).
    pub fn leg(&self) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let w = &self.spec.waypoints;
        let end = w.get(self.waypoint)?;
        let start = if self.waypoint == 0 {
            Vector2::zeros()
        } else {
            w.get(self.waypoint - 1).map(|p| Vector2::new(p.x, p.y))?
        };
        Some((start, Vector2::new(end.x, end.y)))
    }
}
