//! The numbers of the lane kernels: one f64, SSE2's two f64 of one register on x86-64, or AVX's
//! four where the build targets AVX (see `src/dem/lanes.rs`), with the operations of the contact
//! kernel, each lane the same IEEE operations as on a number.

use std::ops::{Add, Div, Mul, Sub};

#[cfg(target_arch = "x86_64")]
use safe_arch::*;

/// A number or a set of lanes of numbers, with the operations of the contact kernel.
pub(crate) trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Per-lane truth values.
    type Mask: Copy;
    /// Lanes: 1 for a number.
    const LANES: usize;
    /// Lane l from `f(l)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane l.
    fn get(self, l: usize) -> f64;
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// self > other, per lane (false for NaN); `ge`, `le` and `eq` likewise.
    fn gt(self, other: Self) -> Self::Mask;
    fn ge(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    /// `m ? a : b`, per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `self > 0 ? self : +0`, per lane (+0 for NaN and −0).
    fn positive(self) -> Self;
    /// Whether any lane is true.
    fn any(m: Self::Mask) -> bool;
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn get(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
    #[inline(always)]
    fn positive(self) -> Self {
        if self > 0.0 { self } else { 0.0 }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
}

/// `Real` for a register type of `safe_arch`: its lane count, its functions and its comparisons
/// (each false for NaN, as on numbers).
macro_rules! real_lanes {
    ($t:ty, $lanes:literal, [$splat:path, $sqrt:path, $and:path, $andnot:path, $max:path, $mask:path],
     [$gt:expr, $ge:expr, $le:expr, $eq:expr]) => {
        impl Real for $t {
            type Mask = $t;
            const LANES: usize = $lanes;
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
                <$t>::from_array(std::array::from_fn(f))
            }
            #[inline(always)]
            fn get(self, l: usize) -> f64 {
                self.to_array()[l]
            }
            #[inline(always)]
            fn splat(x: f64) -> Self {
                $splat(x)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $andnot(Self::splat(-0.0), self)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> Self {
                $gt(self, other)
            }
            #[inline(always)]
            fn ge(self, other: Self) -> Self {
                $ge(self, other)
            }
            #[inline(always)]
            fn le(self, other: Self) -> Self {
                $le(self, other)
            }
            #[inline(always)]
            fn eq(self, other: Self) -> Self {
                $eq(self, other)
            }
            #[inline(always)]
            fn select(m: Self, a: Self, b: Self) -> Self {
                $and(m, a) | $andnot(m, b)
            }
            #[inline(always)]
            fn positive(self) -> Self {
                // MAXPD gives its second operand unless the first is greater: +0 for NaN and −0.
                $max(self, Self::splat(0.0))
            }
            #[inline(always)]
            fn any(m: Self) -> bool {
                $mask(m) != 0
            }
        }
    };
}

/// Two lanes: SSE2's register of two f64.
#[cfg(target_arch = "x86_64")]
pub(crate) use safe_arch::m128d as F2;

#[cfg(target_arch = "x86_64")]
real_lanes!(
    F2,
    2,
    [set_splat_m128d, sqrt_m128d, bitand_m128d, bitandnot_m128d, max_m128d, move_mask_m128d],
    [cmp_gt_mask_m128d, cmp_ge_mask_m128d, cmp_le_mask_m128d, cmp_eq_mask_m128d]
);

/// Four lanes: AVX's register of four f64, where the build targets AVX (`.cargo/config.toml`).
#[cfg(target_feature = "avx")]
pub(crate) use safe_arch::m256d as F4;

#[cfg(target_feature = "avx")]
real_lanes!(
    F4,
    4,
    [set_splat_m256d, sqrt_m256d, bitand_m256d, bitandnot_m256d, max_m256d, move_mask_m256d],
    [
        cmp_op_mask_m256d::<{ safe_arch::cmp_op!(GreaterThanOrdered) }>,
        cmp_op_mask_m256d::<{ safe_arch::cmp_op!(GreaterEqualOrdered) }>,
        cmp_op_mask_m256d::<{ safe_arch::cmp_op!(LessEqualOrdered) }>,
        cmp_op_mask_m256d::<{ safe_arch::cmp_op!(EqualOrdered) }>
    ]
);
