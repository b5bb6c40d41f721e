//! What a layout can do in each direction: effective motors (the paper's Fig. 4), the
//! share of the motion its rollers provide (Fig. 9), and the velocity envelope.
//!
//! Directions are headings of a pure translation in the body frame: rad from the x axis
//! (forward), counter-clockwise (`pi/2` is to the left).

use nalgebra::{Vector2, Vector3};

use crate::error::{Error, finite, positive};
use crate::layout::Layout;
use crate::real::{self, Real};

impl<T: Real, const N: usize> Layout<T, N> {
    /// The paper's "effective motors" along `heading`: the largest traction force along the
    /// heading, with zero sideways force and zero torque, that the wheels can give when every
    /// `|f_i| <= 1`, in units of one motor's force. For the symmetric robot it is
    /// `4 cos(phi)` forward and `4 sin(phi)` sideways.
    ///
    /// The reachable generalised forces `D^T f`, `|f_i| <= 1`, form a zonotope `Z` with the
    /// rows of `D` as generators; the answer is where the ray `F (u, 0)` leaves `Z`, i.e. the
    /// minimum over the facet normals `n` of `h_Z(n) / (n . (u, 0))` with the support
    /// function `h_Z(n) = sum_i |n . g_i|`. A 3-D zonotope's facet normals are cross products
    /// of generator pairs, so the minimum runs over all pairs: exact, `O(N^3)`, no iteration.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `heading`.
    pub fn effective_motors(&self, heading: T) -> Result<T, Error> {
        self.effective_motors_with(heading, &[true; N])
    }

    /// [`Self::effective_motors`] when only the wheels with `healthy[i] == true` give force
    /// (the paper's Section 11: driving without a motor). When the healthy wheels no longer
    /// span every planar motion the same formula, with the in-plane normals
    /// `(g_i x g_j) x g_k` added, still gives the exact answer, and 0 where the heading
    /// cannot be driven at all.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `heading`.
    pub fn effective_motors_with(&self, heading: T, healthy: &[bool; N]) -> Result<T, Error> {
        let heading = finite(heading, "heading")?;
        // Generators: the healthy rows of D, rotation column divided by R (m/s units).
        let mut gens = [None; N];
        for ((g, row), &ok) in gens.iter_mut().zip(self.velocity_coupling().row_iter()).zip(healthy) {
            if ok {
                let mut v = row.transpose();
                v.z /= self.radius();
                *g = Some(v);
            }
        }
        let live = || gens.iter().flatten();
        let (s, c) = real::sin_cos(heading);
        let w = Vector3::new(c, s, T::zero());
        let eps: T = nalgebra::convert(1e-9);
        // Every normal n gives the valid bound h(n) / (n . w); the facet normals make it tight.
        let bound = |n: Vector3<T>| {
            let nw = n.dot(&w);
            (real::norm(&n) > eps && nw > eps * real::norm(&n)).then(|| {
                let support = live().fold(T::zero(), |acc, g| acc + n.dot(g).abs());
                support / nw
            })
        };
        let mut best: Option<T> = None;
        let mut keep = |b: Option<T>| {
            if let Some(b) = b {
                best = Some(best.map_or(b, |x: T| x.min(b)));
            }
        };
        for (i, gi) in live().enumerate() {
            for gj in live().skip(i + 1) {
                let n = gi.cross(gj);
                keep(bound(n));
                keep(bound(-n));
                for gk in live() {
                    let m = n.cross(gk);
                    keep(bound(m));
                    keep(bound(-m));
                }
            }
        }
        Ok(best.unwrap_or_else(T::zero).max(T::zero()))
    }

    /// The share (0..1) of the motion along `heading` that the free rollers provide,
    /// the quantity of the paper's Fig. 9: `1 - rms_i(|s_i|) / |v|`, where `s_i` is
    /// wheel `i`'s rim speed for a translation of speed `|v|` along `heading`.
    ///
    /// Each contact point moves at `|v|`; the wheel's rim supplies `|s_i|` of it and the
    /// rollers the rest. This is the one definition that matches every value the paper
    /// quotes: 1 - 1/sqrt(2) = 29 % in every direction at `phi = 45` degrees,
    /// `1 - cos 30 = 13 %` forward and `1 - sin 30 = 50 %` sideways at 30 degrees, and
    /// `1 - sin 9 = 84 %` sideways at 9 degrees (tests/paper.rs). For mecanum wheels the
    /// rim speed can exceed the contact speed (rim and rollers then move against each
    /// other); the share is clamped to 0 there.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `heading`.
    pub fn roller_share(&self, heading: T) -> Result<T, Error> {
        let s = self.translation_speeds(finite(heading, "heading")?);
        let rms = real::sqrt(s.norm_squared() / nalgebra::convert::<f64, T>(N as f64));
        Ok((T::one() - rms).max(T::zero()).min(T::one()))
    }

    /// The velocity envelope: the top speed (m/s) of a pure translation along `heading`
    /// when no wheel may exceed `max_wheel_speed` m/s: `max_wheel_speed / max_i |s_i|` for
    /// the unit translation. Finite for every valid layout (rank 3 means some wheel
    /// always turns).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `heading`, [`Error::NonPositive`] (or
    /// [`Error::NonFinite`]) for a `max_wheel_speed` that is not a strictly positive number.
    pub fn top_speed(&self, heading: T, max_wheel_speed: T) -> Result<T, Error> {
        let limit = positive(max_wheel_speed, "max_wheel_speed")?;
        let s = self.translation_speeds(finite(heading, "heading")?);
        Ok(limit / s.amax())
    }

    /// Wheel speeds of a unit translation along `heading`.
    fn translation_speeds(&self, heading: T) -> nalgebra::SVector<T, N> {
        let (s, c) = real::sin_cos(heading);
        let u = Vector2::new(c, s);
        self.velocity_coupling().fixed_columns::<2>(0) * u
    }
}
