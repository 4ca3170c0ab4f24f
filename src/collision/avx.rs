//! Eight f32 lanes as one 256-bit AVX register, for the batched checks on CPUs that have AVX when the build
//! does not assume it (baseline x86-64 builds, where `wide::f32x8` is two SSE halves). Each operation is the
//! one AVX instruction for the SSE instruction `wide` uses, with the same IEEE 754 rounding and the same
//! not-a-number rules, so both lane types give the same bits (tested through the batched checks).
//!
//! Hand-written on `std::arch` because `wide` picks its instructions when it is compiled, not at run time.
//! The intrinsics need AVX, so an [`Avx`] value is only made inside functions compiled with
//! `#[target_feature(enable = "avx,popcnt")]` (POPCNT for the kernels' lane counts), which are only called
//! where the CPU was found to have both ([`super::checker::Simd::detect`]); the methods are
//! `#[inline(always)]` so that they are compiled there.

#![allow(unsafe_code)]

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Sub};

use super::lanes::{Lane, MAX_LANES};

/// Eight f32 lanes in an AVX register.
#[derive(Clone, Copy, Debug)]
pub struct Avx(__m256);

// SAFETY (every `unsafe` block below): the intrinsics need AVX, and `Avx` values exist only in code compiled
// with AVX enabled and run after the CPU was found to have it (see the module's doc).

impl Add for Avx {
    type Output = Avx;
    #[inline(always)]
    fn add(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_add_ps(self.0, o.0) })
    }
}

impl Sub for Avx {
    type Output = Avx;
    #[inline(always)]
    fn sub(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_sub_ps(self.0, o.0) })
    }
}

impl Mul for Avx {
    type Output = Avx;
    #[inline(always)]
    fn mul(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_mul_ps(self.0, o.0) })
    }
}

impl Div for Avx {
    type Output = Avx;
    #[inline(always)]
    fn div(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_div_ps(self.0, o.0) })
    }
}

impl BitOr for Avx {
    type Output = Avx;
    #[inline(always)]
    fn bitor(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_or_ps(self.0, o.0) })
    }
}

impl BitAnd for Avx {
    type Output = Avx;
    #[inline(always)]
    fn bitand(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_and_ps(self.0, o.0) })
    }
}

impl BitXor for Avx {
    type Output = Avx;
    #[inline(always)]
    fn bitxor(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_xor_ps(self.0, o.0) })
    }
}

impl Lane for Avx {
    const N: usize = 8;
    #[inline(always)]
    fn splat(v: f32) -> Avx {
        Avx(unsafe { _mm256_set1_ps(v) })
    }
    #[inline(always)]
    fn from_array(a: [f32; MAX_LANES]) -> Avx {
        Avx(unsafe { _mm256_loadu_ps(a.as_ptr()) })
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX_LANES] {
        let mut a = [0f32; MAX_LANES];
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
        a
    }
    #[inline(always)]
    fn sqrt(self) -> Avx {
        Avx(unsafe { _mm256_sqrt_ps(self.0) })
    }
    #[inline(always)]
    fn abs(self) -> Avx {
        // Clear the sign bits, as `wide` does.
        Avx(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
    }
    #[inline(always)]
    fn fast_max(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_max_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn fast_min(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_min_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn simd_le(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn simd_lt(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn simd_ge(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn simd_gt(self, o: Avx) -> Avx {
        Avx(unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn select(self, t: Avx, f: Avx) -> Avx {
        Avx(unsafe { _mm256_blendv_ps(f.0, t.0, self.0) })
    }
    #[inline(always)]
    fn to_bitmask(self) -> u32 {
        unsafe { _mm256_movemask_ps(self.0) as u32 }
    }
    #[inline(always)]
    fn trunc(self) -> Avx {
        Avx(unsafe { _mm256_round_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(self.0) })
    }
}
