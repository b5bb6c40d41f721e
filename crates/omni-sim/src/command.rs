//! The commands the robot receives by radio: a twist profile, or the off-board waypoint
//! follower, which sees the robot only through the pose sensor: proportional, or along
//! omni-core's planned trajectories.

use nalgebra::Vector2;
use omni_core::odometry::wrap_angle;
use omni_core::planner::{Planner, State, Trajectory};
use omni_core::{Command, Pose, Twist};

use crate::scenario::{CommandSpec, FollowerKind};
use crate::sensors::PoseFrame;

/// The command source of a run.
#[derive(Clone, Debug)]
pub struct CommandSource<'a, const N: usize> {
    spec: &'a CommandSpec,
    waypoint: usize,
    /// The planner, for the planned follower.
    planner: Option<Planner<f64, N>>,
    /// The trajectory to the current waypoint and the time it started, s.
    plan: Option<(Trajectory<f64>, f64)>,
}

impl<'a, const N: usize> CommandSource<'a, N> {
    /// A source for `spec`, at its first waypoint; `planner` is the robot's, used when the
    /// spec asks for the planned follower.
    pub fn new(spec: &'a CommandSpec, planner: Option<Planner<f64, N>>) -> Self {
        let planner = planner.filter(|_| spec.follower != FollowerKind::Proportional);
        Self { spec, waypoint: 0, planner, plan: None }
    }

    /// The trajectory being followed and when it started (planned follower only).
    pub fn plan(&self) -> Option<&(Trajectory<f64>, f64)> {
        self.plan.as_ref()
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
        if self.planner.is_some() {
            return self.planned(t, pose);
        }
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

    /// The planned follower (and the single-limit one, with its plans): each waypoint is
    /// reached at rest along a trajectory planned from the previous waypoint (the first from where the camera sees the robot); the command is
    /// the trajectory's twist `lead` s ahead plus `pose_gain` times the pose error against the
    /// reference at the frame's capture time (so the camera's latency does not read as an
    /// error). The next waypoint is planned when the trajectory is over and the robot within
    /// the tolerance.
    fn planned(&mut self, t: f64, pose: &PoseFrame) -> Command<f64> {
        let c = self.spec;
        let Some(planner) = self.planner.as_ref() else { return Command::field(Twist::zero()) };
        let goal_of = |k: usize| {
            c.waypoints.get(k).map(|w| State::at_rest(Pose { x: w.x, y: w.y, heading: w.heading_deg.to_radians() }))
        };
        loop {
            let Some(goal) = goal_of(self.waypoint) else { return Command::field(Twist::zero()) };
            if self.plan.is_none() {
                let start = match self.waypoint.checked_sub(1).and_then(goal_of) {
                    Some(previous) => previous,
                    None => State::at_rest(Pose { x: pose.x, y: pose.y, heading: pose.heading }),
                };
                let planned = match c.follower {
                    FollowerKind::SingleLimit => planner.single_limit(&start, &goal),
                    _ => planner.plan(&start, &goal),
                };
                match planned {
                    Ok(trajectory) => self.plan = Some((trajectory, t)),
                    // No way there within the envelope: stand still.
                    Err(_) => return Command::field(Twist::zero()),
                }
            }
            let Some((trajectory, t0)) = self.plan.as_ref() else { return Command::field(Twist::zero()) };
            let to_go = Vector2::new(goal.pose.x - pose.x, goal.pose.y - pose.y).norm();
            if t - t0 >= trajectory.duration() && to_go < c.tolerance && self.waypoint + 1 < c.waypoints.len() {
                self.waypoint += 1;
                self.plan = None;
                continue;
            }
            let ahead = trajectory.sample(t - t0 + c.lead).state;
            let then = trajectory.sample(pose.captured - t0).state.pose;
            let k = c.pose_gain;
            return Command::field(Twist::new(
                ahead.vx + k * (then.x - pose.x),
                ahead.vy + k * (then.y - pose.y),
                ahead.omega + k * wrap_angle(then.heading - pose.heading),
            ));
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
