//! The scalars omni-core computes in (`f32` for firmware, `f64` for analysis) and the few
//! elementary functions it needs, all taken from one place.
//!
//! Why not nalgebra's `ComplexField::sqrt`, `sin`, ...: nalgebra takes them from `std` when
//! any crate in the build enables its `std` feature, and from `libm` otherwise, so the same
//! code would give different results (and speeds) on the host and on the robot. Here:
//!
//! * the square root is correctly rounded everywhere (IEEE 754 requires it of both the FPU
//!   instruction and libm), and on hard-float ARM targets (`thumbv7em-none-eabihf`, the
//!   Cortex-M4F/M7, `thumbv8m.main-none-eabihf`) it is the FPU's `vsqrt.f32`, 14 cycles,
//!   instead of about 70 instructions of integer arithmetic;
//! * sine, cosine and tangent of an `f32` are computed here in single precision
//!   ([`Real::real_sin_cos`]): libm's `sinf`, `cosf` and `tanf` reduce the argument and run
//!   their kernels in double precision, which a single-precision FPU (the Cortex-M4F's)
//!   emulates in software, about 1,200 instructions a call. The arc functions come from the
//!   `libm` crate (`acosf` and `atan2f` compute in `f32`), and `f64` takes all of them from
//!   libm. Every target runs the same code, so results are bit-identical on all of them.
//!
//! The control step ([`crate::Controller::step`]) uses only [`sqrt`] (and [`max`] and [`min`],
//! which are comparisons): no trigonometry runs per tick (see [`crate::odometry`]), except
//! in the one tick that declares a motor failed, whose rebuilt allocation takes the
//! eigenvalues of a 3x3 matrix (an arc cosine and two cosines).

use nalgebra::{RealField, SMatrix, SVector};

/// A scalar omni-core computes in: `f32` or `f64`.
///
/// It is nalgebra's [`RealField`] (so every matrix operation works) plus the elementary
/// functions of this module, implemented for `f32` and `f64` only.
pub trait Real: RealField + Copy {
    /// Correctly rounded square root (the FPU's where there is one).
    fn real_sqrt(self) -> Self;
    /// Sine, in this precision (see [`Real::real_sin_cos`]).
    fn real_sin(self) -> Self;
    /// Cosine, in this precision (see [`Real::real_sin_cos`]).
    fn real_cos(self) -> Self;
    /// Sine and cosine, in this precision: for `f32` in single-precision arithmetic, within
    /// one unit in the last place of 1 (2^-23, 1.2e-7) of the exact values for |x| up to
    /// 8,192 rad, and the sine within two units of its own magnitude for |x| <= pi/4
    /// (`tests/properties.rs` checks both against libm's `f64` functions); libm's `sinf` and
    /// `cosf` beyond 8,192 rad. For `f64` libm's.
    fn real_sin_cos(self) -> (Self, Self) {
        (self.real_sin(), self.real_cos())
    }
    /// Tangent, in this precision (for `f32` the quotient of [`Real::real_sin_cos`]).
    fn real_tan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`, from libm in this precision.
    fn real_atan2(self, x: Self) -> Self;
    /// Arc cosine, from libm in this precision.
    fn real_acos(self) -> Self;
    /// The remainder of `self / m` with the sign of `self`, exact (libm's `fmod`).
    fn real_fmod(self, m: Self) -> Self;
}

impl Real for f32 {
    #[inline]
    fn real_sqrt(self) -> f32 {
        sqrtf(self)
    }
    fn real_sin(self) -> f32 {
        sin_cos_f32(self).0
    }
    fn real_cos(self) -> f32 {
        sin_cos_f32(self).1
    }
    fn real_sin_cos(self) -> (f32, f32) {
        sin_cos_f32(self)
    }
    fn real_tan(self) -> f32 {
        let (s, c) = sin_cos_f32(self);
        s / c
    }
    fn real_atan2(self, x: f32) -> f32 {
        libm::atan2f(self, x)
    }
    fn real_acos(self) -> f32 {
        libm::acosf(self)
    }
    fn real_fmod(self, m: f32) -> f32 {
        libm::fmodf(self, m)
    }
}

impl Real for f64 {
    #[inline]
    fn real_sqrt(self) -> f64 {
        libm::sqrt(self)
    }
    fn real_sin(self) -> f64 {
        libm::sin(self)
    }
    fn real_cos(self) -> f64 {
        libm::cos(self)
    }
    fn real_tan(self) -> f64 {
        libm::tan(self)
    }
    fn real_atan2(self, x: f64) -> f64 {
        libm::atan2(self, x)
    }
    fn real_acos(self) -> f64 {
        libm::acos(self)
    }
    fn real_fmod(self, m: f64) -> f64 {
        libm::fmod(self, m)
    }
}

// `vsqrt.f32`: the FPU of every hard-float ARM core has it. A function of its own in the
// hard-float calling convention (argument and result in `s0`), because rustc's inline
// assembly only names FPU registers on cores with a double-precision FPU, which the
// Cortex-M4F does not have.
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[allow(unsafe_code)]
mod fpu {
    core::arch::global_asm!(
        ".section .text.omni_core_vsqrtf,\"ax\",%progbits",
        ".global omni_core_vsqrtf",
        ".type omni_core_vsqrtf,%function",
        ".thumb_func",
        ".fpu fpv4-sp-d16",
        "omni_core_vsqrtf:",
        "vsqrt.f32 s0, s0",
        "bx lr",
        ".size omni_core_vsqrtf, . - omni_core_vsqrtf",
    );

    // SAFETY: the function above reads s0 and writes s0 (the return register), touches no
    // memory and no other register, as the hard-float calling convention allows.
    unsafe extern "C" {
        pub safe fn omni_core_vsqrtf(x: f32) -> f32;
    }
}

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline]
fn sqrtf(x: f32) -> f32 {
    fpu::omni_core_vsqrtf(x)
}

/// libm's (which uses the SSE or NEON instruction on x86 and AArch64).
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline]
fn sqrtf(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Square root (see [`Real::real_sqrt`]).
#[inline]
pub fn sqrt<T: Real>(x: T) -> T {
    x.real_sqrt()
}

/// `(sin x, cos x)`.
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    x.real_sin_cos()
}

/// Beyond this |x| (rad) the three-part reduction below would lose bits of `x - k pi/2`;
/// libm's reduction is exact for every `x`.
const SIN_COS_F32_RANGE: f32 = 8192.0;

/// `(sin x, cos x)` in single precision: `x = k pi/2 + r` with `|r| <= pi/4`, `k` the
/// nearest integer to `x 2/pi`, reduced in three parts (Cody and Waite): `pi/2` split into
/// `P1 + P2 + P3` where `P1` and `P2` have 8 and 11 significant bits, so that `k P1` and
/// `k P2` are exact for `|k| < 2^13`. Then the minimax polynomials of Cephes' `sinf`/`cosf`
/// on `[-pi/4, pi/4]` (relative error about 1e-7), and the quadrant from `k mod 4`. NaN
/// and the infinities give NaN (through libm); `sin(-0.0)` is `-0.0`.
#[allow(clippy::excessive_precision)] // the coefficients as published, rounded to f32 here
fn sin_cos_f32(x: f32) -> (f32, f32) {
    // 1.5703125, 4.8375129699707031e-4 (exactly) and 7.5497901e-8 (rounded).
    const P1: f32 = f32::from_bits(0x3FC9_0000);
    const P2: f32 = f32::from_bits(0x39FD_A000);
    const P3: f32 = f32::from_bits(0x33A2_2169);
    if x.is_nan() || x.abs() > SIN_COS_F32_RANGE {
        return sin_cos_libm(x);
    }
    // Below 2^-12, sin x rounds to x and cos x to 1 (the next terms, x^3/6 and x^2/2, are
    // below half a unit); this also keeps the sign of -0.0, which `r + r z p` would lose.
    if x.abs() < f32::from_bits(0x3980_0000) {
        return (x, 1.0);
    }
    let half = if x < 0.0 { -0.5 } else { 0.5 };
    // The nearest integer to x 2/pi (x 2/pi +- 1/2 truncated); |x 2/pi| < 5,216 fits.
    #[allow(clippy::cast_possible_truncation)]
    let k = (x * core::f32::consts::FRAC_2_PI + half) as i32;
    #[allow(clippy::cast_precision_loss)]
    let kf = k as f32;
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let z = r * r;
    let sin = r + r * z * (-1.666_665_461_1e-1 + z * (8.332_160_873_6e-3 + z * -1.951_529_589_1e-4));
    let cos = 1.0 - 0.5 * z
        + z * z * (4.166_664_568_298_827e-2 + z * (-1.388_731_625_493_765e-3 + z * 2.443_315_711_809_948e-5));
    match k & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

/// libm's `sinf` and `cosf`, out of line: the rare arguments beyond the reduction's range
/// (and NaN, the infinities) should not put libm's large-argument reduction into every
/// function that takes a sine.
#[cold]
#[inline(never)]
fn sin_cos_libm(x: f32) -> (f32, f32) {
    (libm::sinf(x), libm::cosf(x))
}

/// Tangent.
pub fn tan<T: Real>(x: T) -> T {
    x.real_tan()
}

/// Four-quadrant arc tangent of `y / x`, rad in `[-pi, pi]`.
pub fn atan2<T: Real>(y: T, x: T) -> T {
    y.real_atan2(x)
}

/// Arc cosine, rad in `[0, pi]`.
pub fn acos<T: Real>(x: T) -> T {
    x.real_acos()
}

/// The larger of `a` and `b`; a NaN operand is ignored (IEEE 754 `maxNum`, what `f32::max`
/// gives). `f32::max` is a call to libm's `fmaxf` on FPUs without `vmaxnm` (the Cortex-M4F's
/// FPv4-SP), about 20 instructions; this is a compare and a select.
#[inline]
#[allow(clippy::eq_op)] // `a != a`: NaN (RealField has no is_nan)
pub fn max<T: Real>(a: T, b: T) -> T {
    if b > a || a != a { b } else { a }
}

/// The smaller of `a` and `b`; a NaN operand is ignored (IEEE 754 `minNum`, as `f32::min`).
/// See [`max`] for why not `f32::min`.
#[inline]
#[allow(clippy::eq_op)] // `a != a`: NaN
pub fn min<T: Real>(a: T, b: T) -> T {
    if b < a || a != a { b } else { a }
}

/// Whether every value is finite, in one pass without early exit: `x - x` is 0 for a finite
/// `x` and NaN for an infinity or a NaN, and the sum of those is 0 exactly when all are
/// finite (two instructions per value, against a compare and a branch for `is_finite`).
#[inline]
#[allow(clippy::eq_op)] // `x - x`: 0 or NaN
pub fn all_finite<'a, T: Real>(values: impl IntoIterator<Item = &'a T>) -> bool {
    values.into_iter().fold(T::zero(), |acc, x| acc + (*x - *x)) == T::zero()
}

/// Euclidean norm.
#[inline]
pub fn norm<T: Real, const K: usize>(v: &SVector<T, K>) -> T {
    sqrt(v.norm_squared())
}

/// Euclidean norm without overflow: for vectors whose squared norm would not be finite
/// (components beyond about `1e19` in `f32`) it scales by the largest component first, so
/// that any finite vector has a finite norm. The common case costs one comparison more
/// than [`norm`].
#[inline]
pub fn norm_robust<T: Real, const K: usize>(v: &SVector<T, K>) -> T {
    let sq = v.norm_squared();
    if sq.is_finite() {
        sqrt(sq)
    } else {
        let big = v.amax();
        if big.is_finite() && big > T::zero() { big * norm(&(v / big)) } else { big }
    }
}

/// Column `k` of `m`, zero when `k` is out of range. nalgebra's `column(k)` asserts the
/// index (a panic path the optimiser cannot always remove, even where the index comes from
/// iterating over the columns); this never panics, and the firmware's link-time check
/// (firmware/nopanic) relies on it.
pub(crate) fn column<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, k: usize) -> SVector<T, R> {
    SVector::from_fn(|r, _| m.get((r, k)).copied().unwrap_or_else(T::zero))
}
