//! One-dimensional motion profiles made of constant-acceleration segments, the pieces a
//! [`crate::planner::Trajectory`] is built from: where the robot is along its line, how far
//! it has turned.
//!
//! A profile is a fixed array of at most `S` segments ([`MAX_SEGMENTS`] unless told; no allocation); the
//! value at any time is a quadratic in closed form.

use crate::real::{self, Real};

/// The most segments a profile holds.
pub const MAX_SEGMENTS: usize = 32;

/// One constant-acceleration piece: from time `t` on the profile is at `x` with rate `v` and
/// changes at `a` (per second squared), until the next segment starts.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Segment<T> {
    /// Start time, s.
    pub t: T,
    /// Value at the start (m or rad).
    pub x: T,
    /// Rate at the start (m/s or rad/s).
    pub v: T,
    /// Constant rate of change of the rate over the segment (m/s^2 or rad/s^2).
    pub a: T,
}

/// A profile of at most `S` segments, in order of time, from time 0 to `duration` (the
/// trajectory's own profiles are as small as their shapes allow: a trajectory is copied
/// where it is returned and stored, and on a microcontroller a copy costs instructions in
/// proportion to its size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile<T, const S: usize = MAX_SEGMENTS> {
    segments: [Segment<T>; S],
    len: usize,
    duration: T,
}

impl<T: Real, const S: usize> Profile<T, S> {
    /// A profile that holds `x` at rate 0 (of zero duration; sampling it gives `x` at any time).
    pub fn hold(x: T) -> Self {
        let zero = Segment { t: T::zero(), x: T::zero(), v: T::zero(), a: T::zero() };
        let mut p = Self { segments: [zero; S], len: 1, duration: T::zero() };
        if let Some(s) = p.segments.first_mut() {
            *s = Segment { t: T::zero(), x, v: T::zero(), a: T::zero() };
        }
        p
    }

    /// A profile starting at `x` with rate `v` (no segment yet: add them with [`Self::push`]).
    pub(crate) fn start(x: T, v: T) -> Self {
        let mut p = Self::hold(x);
        p.len = 0;
        if let Some(s) = p.segments.first_mut() {
            s.v = v;
        }
        p
    }

    /// Appends a segment of acceleration `a` lasting `dt` s (continuing from the end of the
    /// last one); segments of zero length are merged away. Returns false when the profile is
    /// full (the segment is then not added).
    pub(crate) fn push(&mut self, a: T, dt: T) -> bool {
        if !dt.is_finite() || dt <= T::zero() {
            return true;
        }
        let (x, v) = self.end_state();
        if let Some(last) = self.len.checked_sub(1).and_then(|k| self.segments.get_mut(k))
            && last.a == a
        {
            self.duration += dt;
            return true;
        }
        let Some(slot) = self.segments.get_mut(self.len) else { return false };
        *slot = Segment { t: self.duration, x, v, a };
        self.len += 1;
        self.duration += dt;
        true
    }

    /// Appends a segment of acceleration `a` up to the time `end` s (so that profiles built
    /// side by side share their boundaries exactly, without the rounding of summed lengths).
    pub(crate) fn push_until(&mut self, a: T, end: T) -> bool {
        if !end.is_finite() || end <= self.duration {
            return true;
        }
        let pushed = self.push(a, end - self.duration);
        if pushed {
            self.duration = end;
        }
        pushed
    }

    /// The value and rate at the end.
    pub fn end_state(&self) -> (T, T) {
        match self.len.checked_sub(1).and_then(|k| self.segments.get(k)) {
            Some(s) => {
                let dt = self.duration - s.t;
                (s.x + s.v * dt + s.a * dt * dt * half(), s.v + s.a * dt)
            }
            None => self.segments.first().map_or((T::zero(), T::zero()), |s| (s.x, s.v)),
        }
    }

    /// The duration, s.
    pub fn duration(&self) -> T {
        self.duration
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment<T>] {
        self.segments.get(..self.len).unwrap_or(&[])
    }

    /// Value, rate and acceleration at time `t` s (before 0: the start; after the end: the
    /// end's value continued at the end's rate, with no acceleration).
    pub fn sample(&self, t: T) -> (T, T, T) {
        let segments = self.segments();
        let Some(first) = segments.first() else {
            let (x, v) = self.end_state();
            return (x, v, T::zero());
        };
        if t <= T::zero() {
            return (first.x, first.v, first.a);
        }
        if t >= self.duration {
            let (x, v) = self.end_state();
            return (x + v * (t - self.duration), v, T::zero());
        }
        // The last segment that starts at or before t (at most S: a linear scan).
        let s = segments.iter().rev().find(|s| s.t <= t).unwrap_or(first);
        let dt = t - s.t;
        (s.x + s.v * dt + s.a * dt * dt * half(), s.v + s.a * dt, s.a)
    }
}

fn half<T: Real>() -> T {
    nalgebra::convert(0.5)
}

/// The two-piece (`+-A` then `-+A`) profile of least `|A|` from rate `v0` to rate `v1` that
/// moves by `delta` in exactly `w` s: `(A, t1, t2)` with `A` the first piece's signed
/// acceleration. With `k = v0 - v1`, `A^2 w^2 + A (2 (v0 + v1) w - 4 delta) - k^2 = 0`
/// (first piece towards `+x`), its mirror image otherwise.
pub fn two_piece<T: Real>(delta: T, v0: T, v1: T, w: T) -> Option<(T, T, T)> {
    if !w.is_finite() || w <= T::zero() {
        return None;
    }
    let half: T = nalgebra::convert(0.5);
    let two: T = nalgebra::convert(2.0);
    let four: T = nalgebra::convert(4.0);
    for s in [T::one(), -T::one()] {
        let (d, a0, a1) = (delta * s, v0 * s, v1 * s);
        let k = a0 - a1;
        let b = two * (a0 + a1) * w - four * d;
        let disc = b * b + four * w * w * k * k;
        let a = (-b + real::sqrt(disc)) / (two * w * w);
        if a > T::zero() {
            let t1 = (w - k / a) * half;
            if t1 >= T::zero() && t1 <= w {
                return Some((a * s, t1, w - t1));
            }
        } else if k == T::zero() && (a0 * w - d).abs() <= T::default_epsilon() * (d.abs() + T::one()) {
            return Some((T::zero(), w, T::zero()));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_piece_lands_exactly() {
        for (delta, v0, v1, w) in [
            (1.0, 0.0, 0.0, 2.0),
            (1.0, 1.0, 0.0, 2.0),
            (-0.5, 2.0, 0.0, 1.0),
            (0.3, -1.0, 0.0, 1.5),
            (0.0, 1.0, 0.0, 1.0),
            (0.0, 0.5, -0.5, 1.0),
            (2.0, 1.0, 1.5, 1.2),
            (0.0, 0.0, 0.0, 0.7),
        ] {
            let (a, t1, t2) = two_piece(delta, v0, v1, w).unwrap();
            let mut p: Profile<f64> = Profile::start(0.0f64, v0);
            assert!(p.push(a, t1) && p.push(-a, t2));
            let (x, v) = p.end_state();
            assert!((x - delta).abs() < 1e-12 && (v - v1).abs() < 1e-12, "{delta} {v0} {v1} {w}: {x} {v}");
            assert!((p.duration() - w).abs() < 1e-12);
        }
    }
}
