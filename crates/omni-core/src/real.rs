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
//! * sine, cosine, tangent and the arc functions always come from the `libm` crate in the
//!   scalar's own precision (`sinf` for `f32`: never a double-precision kernel on an `f32`
//!   build), so results are bit-identical on every target.
//!
//! The control step ([`crate::Controller::step`]) uses only [`sqrt`] (and [`max`] and [`min`],
//! which are comparisons): no trigonometry runs per tick (see [`crate::odometry`]).

use nalgebra::{RealField, SMatrix, SVector};

/// A scalar omni-core computes in: `f32` or `f64`.
///
/// It is nalgebra's [`RealField`] (so every matrix operation works) plus the elementary
/// functions of this module, implemented for `f32` and `f64` only.
pub trait Real: RealField + Copy {
    /// Correctly rounded square root (the FPU's where there is one).
    fn real_sqrt(self) -> Self;
    /// Sine, from libm in this precision.
    fn real_sin(self) -> Self;
    /// Cosine, from libm in this precision.
    fn real_cos(self) -> Self;
    /// Tangent, from libm in this precision.
    fn real_tan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`, from libm in this precision.
    fn real_atan2(self, x: Self) -> Self;
    /// Arc cosine, from libm in this precision.
    fn real_acos(self) -> Self;
}

impl Real for f32 {
    #[inline]
    fn real_sqrt(self) -> f32 {
        sqrtf(self)
    }
    fn real_sin(self) -> f32 {
        libm::sinf(self)
    }
    fn real_cos(self) -> f32 {
        libm::cosf(self)
    }
    fn real_tan(self) -> f32 {
        libm::tanf(self)
    }
    fn real_atan2(self, x: f32) -> f32 {
        libm::atan2f(self, x)
    }
    fn real_acos(self) -> f32 {
        libm::acosf(self)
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
    (x.real_sin(), x.real_cos())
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
