//! Sixteen f32 lanes as one 512-bit AVX-512 register, for batches of more than eight configurations on CPUs
//! that have AVX-512 F and DQ (chosen at run time; the build assumes neither). Each operation is the AVX-512
//! form of the SSE instruction `wide` uses, with the same IEEE 754 rounding and the same not-a-number rules;
//! comparisons give a mask register, widened to all-ones lanes (`vpmovm2d`), and a select is a bitwise one
//! (`vpternlogd`), which is the same as a blend on such masks. So all lane types give the same bits (tested
//! through the batched checks).
//!
//! Hand-written on `std::arch` because `wide` picks its instructions when it is compiled, not at run time.
//! The intrinsics need AVX-512 F and DQ, so an [`Avx512`] value is only made inside functions compiled with
//! `#[target_feature(enable = "avx512f,avx512dq,avx,popcnt")]`, which are only called where the CPU was found
//! to have them ([`super::checker::Simd::detect`]); the methods are `#[inline(always)]` so that they are
//! compiled there.

#![allow(unsafe_code)]

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Sub};

use super::lanes::{Lane, MAX_LANES};

/// Sixteen f32 lanes in an AVX-512 register.
#[derive(Clone, Copy, Debug)]
pub struct Avx512(__m512);

// SAFETY (every `unsafe` block below): the intrinsics need AVX-512 F and DQ, and `Avx512` values exist only in
// code compiled with them enabled and run after the CPU was found to have them (see the module's doc).

impl Add for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn add(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_add_ps(self.0, o.0) })
    }
}

impl Sub for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn sub(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_sub_ps(self.0, o.0) })
    }
}

impl Mul for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn mul(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_mul_ps(self.0, o.0) })
    }
}

impl Div for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn div(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_div_ps(self.0, o.0) })
    }
}

impl BitOr for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn bitor(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_or_ps(self.0, o.0) })
    }
}

impl BitAnd for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn bitand(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_and_ps(self.0, o.0) })
    }
}

impl BitXor for Avx512 {
    type Output = Avx512;
    #[inline(always)]
    fn bitxor(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_xor_ps(self.0, o.0) })
    }
}

impl Lane for Avx512 {
    const N: usize = 16;
    #[inline(always)]
    fn splat(v: f32) -> Avx512 {
        Avx512(unsafe { _mm512_set1_ps(v) })
    }
    #[inline(always)]
    fn from_array(a: [f32; MAX_LANES]) -> Avx512 {
        Avx512(unsafe { _mm512_loadu_ps(a.as_ptr()) })
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX_LANES] {
        let mut a = [0f32; MAX_LANES];
        unsafe { _mm512_storeu_ps(a.as_mut_ptr(), self.0) };
        a
    }
    #[inline(always)]
    fn sqrt(self) -> Avx512 {
        Avx512(unsafe { _mm512_sqrt_ps(self.0) })
    }
    #[inline(always)]
    fn abs(self) -> Avx512 {
        // Clear the sign bits, as `wide` does.
        Avx512(unsafe { _mm512_andnot_ps(_mm512_set1_ps(-0.0), self.0) })
    }
    #[inline(always)]
    fn fast_max(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_max_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn fast_min(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_min_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn simd_le(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0))) })
    }
    #[inline(always)]
    fn simd_lt(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0))) })
    }
    #[inline(always)]
    fn simd_ge(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(_mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, o.0))) })
    }
    #[inline(always)]
    fn simd_gt(self, o: Avx512) -> Avx512 {
        Avx512(unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0))) })
    }
    #[inline(always)]
    fn select(self, t: Avx512, f: Avx512) -> Avx512 {
        Avx512(unsafe {
            _mm512_castsi512_ps(_mm512_ternarylogic_epi32::<0xCA>(
                _mm512_castps_si512(self.0),
                _mm512_castps_si512(t.0),
                _mm512_castps_si512(f.0),
            ))
        })
    }
    #[inline(always)]
    fn to_bitmask(self) -> u32 {
        unsafe { _mm512_movepi32_mask(_mm512_castps_si512(self.0)) as u32 }
    }
    #[inline(always)]
    fn trunc(self) -> Avx512 {
        Avx512(unsafe { _mm512_roundscale_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(self.0) })
    }
    /// One masked gather. The indices are converted with truncation (whole numbers: exact); a lane whose index
    /// is negative, not a number (both convert to negative integers) or past the table is masked off and
    /// reads `or`, as the scalar form says, so no lane reads outside the table.
    #[inline(always)]
    fn gather_or(self, table: &[f32], lanes: u32, or: f32) -> Avx512 {
        let n = table.len().min(i32::MAX as usize);
        if n == 0 {
            return Avx512::splat(or);
        }
        unsafe {
            // Lanes not below the table's length (or not a number: `cvttps` gives i32::MIN, caught as
            // unsigned) read `or`.
            let idx = _mm512_cvttps_epi32(self.0);
            let inside = _mm512_cmplt_epu32_mask(idx, _mm512_set1_epi32(n as i32));
            let k = (lanes as __mmask16) & inside;
            // SAFETY: only the lanes of `k` are read, each at an index below `table.len()`.
            Avx512(_mm512_mask_i32gather_ps::<4>(_mm512_set1_ps(or), k, idx, table.as_ptr()))
        }
    }
}
