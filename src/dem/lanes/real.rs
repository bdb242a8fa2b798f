//! The numbers of the lane kernels: one f64, or SSE2's two f64 of one register on x86-64 (see
//! `src/dem/lanes.rs`), with the operations of the contact kernel, each lane the same IEEE
//! operations as on a number.

use std::ops::{Add, Div, Mul, Sub};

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

#[cfg(target_arch = "x86_64")]
pub(crate) use safe_arch::m128d as F2;

#[cfg(target_arch = "x86_64")]
impl Real for F2 {
    type Mask = F2;
    const LANES: usize = 2;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        F2::from_array([f(0), f(1)])
    }
    #[inline(always)]
    fn get(self, l: usize) -> f64 {
        self.to_array()[l]
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        safe_arch::set_splat_m128d(x)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        safe_arch::sqrt_m128d(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        safe_arch::bitandnot_m128d(safe_arch::set_splat_m128d(-0.0), self)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> F2 {
        safe_arch::cmp_gt_mask_m128d(self, other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> F2 {
        safe_arch::cmp_ge_mask_m128d(self, other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> F2 {
        safe_arch::cmp_le_mask_m128d(self, other)
    }
    #[inline(always)]
    fn eq(self, other: Self) -> F2 {
        safe_arch::cmp_eq_mask_m128d(self, other)
    }
    #[inline(always)]
    fn select(m: F2, a: Self, b: Self) -> Self {
        safe_arch::bitand_m128d(m, a) | safe_arch::bitandnot_m128d(m, b)
    }
    #[inline(always)]
    fn positive(self) -> Self {
        // MAXPD gives its second operand unless the first is greater: +0 for NaN and −0.
        safe_arch::max_m128d(self, safe_arch::zeroed_m128d())
    }
    #[inline(always)]
    fn any(m: F2) -> bool {
        safe_arch::move_mask_m128d(m) != 0
    }
}
