//! Lanes of 3-vectors and rigid transforms (structure of arrays over a [`Lane`] type: eight lanes of
//! `wide::f32x8`, or, chosen at run time, eight of `collision::avx::Avx` or sixteen of
//! `collision::avx512::Avx512`), for checking eight or sixteen configurations at once. Every operation
//! repeats, lane by lane, the arithmetic of the scalar types in [`super::geometry`] (glam's `Vec3A`, `Mat3A`
//! and [`Xf`]) in the same order, with no fused multiply-add, so a lane holds the scalar result bit for bit.
//! `wide` compiles to AVX where the build enables it, to two SSE halves on baseline x86-64, and to portable
//! code elsewhere; the bits are the same in each, and in the run-time AVX and AVX-512 lanes.
//!
//! Sines and cosines come from one lane-wise function ([`sin_cos`]) built from the [`Lane`] operations; the
//! scalar forward kinematics calls it too (eight joints to a call), so both paths see the same angles' bits,
//! and, with no fused multiply-add in it, so does a build that enables FMA.

use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Sub};

use wide::f32x8;

use super::geometry::{Form, Vec3A, Xf};

/// Lanes of the widest lane type ([`Lane::N`] of the 16-lane AVX-512 type): lane arrays are this long, and a
/// narrower type uses the first [`Lane::N`].
pub const MAX_LANES: usize = 16;

/// [`Lane::N`] f32 lanes: the operations the batched checks use, each one instruction (or two SSE halves) on
/// x86-64. Implemented by `wide::f32x8` (what the build's target features give), `collision::avx::Avx` (eight
/// lanes of 256-bit AVX) and `collision::avx512::Avx512` (sixteen of AVX-512), the last two chosen at run time
/// where the CPU has them. All round every operation as IEEE 754 does, with no fused multiply-add, so they give
/// the same bits.
pub trait Lane:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + BitOr<Output = Self>
    + BitAnd<Output = Self>
    + BitXor<Output = Self>
{
    /// Lanes in one value (8 or 16).
    const N: usize;
    /// Every lane set.
    const ALL: u32 = (1 << Self::N) - 1;
    fn splat(v: f32) -> Self;
    /// The first [`Lane::N`] values of `a`.
    fn from_array(a: [f32; MAX_LANES]) -> Self;
    /// The lanes, then zeros.
    fn to_array(self) -> [f32; MAX_LANES];
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// SSE's `maxps`: `o` where either is not a number.
    fn fast_max(self, o: Self) -> Self;
    /// SSE's `minps`: `o` where either is not a number.
    fn fast_min(self, o: Self) -> Self;
    /// Ordered comparisons (false where either is not a number), as all-ones or all-zeros lanes.
    fn simd_le(self, o: Self) -> Self;
    fn simd_lt(self, o: Self) -> Self;
    fn simd_ge(self, o: Self) -> Self;
    fn simd_gt(self, o: Self) -> Self;
    /// `t` in the lanes where this mask is set, `f` elsewhere. The mask must be all ones or all zeros in each
    /// lane (a comparison's, or [`mask`]'s): the AVX-512 lanes select bit by bit, the others by sign bit.
    fn select(self, t: Self, f: Self) -> Self;
    /// Bit `i` set where lane `i`'s sign bit is (a mask's set lanes).
    fn to_bitmask(self) -> u32;

    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    /// Each lane rounded toward zero (exact).
    #[inline(always)]
    fn trunc(self) -> Self {
        Self::from_array(self.to_array().map(f32::trunc))
    }
    /// `table[i]` in the lanes of `lanes`, where this lane holds the index `i` (a whole number), and `or` in
    /// the others, which are not read; a lane whose index is negative, not a number or past the table reads
    /// `or` too.
    #[inline(always)]
    fn gather_or(self, table: &[f32], lanes: u32, or: f32) -> Self {
        let idx = self.to_array();
        let mut out = [or; MAX_LANES];
        for (lane, o) in out.iter_mut().enumerate().take(Self::N) {
            if lanes >> lane & 1 == 1 && idx[lane] >= 0.0 {
                *o = table.get(idx[lane] as usize).copied().unwrap_or(or);
            }
        }
        Self::from_array(out)
    }
}

impl Lane for f32x8 {
    const N: usize = 8;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        f32x8::splat(v)
    }
    #[inline(always)]
    fn from_array(a: [f32; MAX_LANES]) -> Self {
        f32x8::from_array(std::array::from_fn(|i| a[i]))
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX_LANES] {
        let a = f32x8::to_array(self);
        std::array::from_fn(|i| if i < 8 { a[i] } else { 0.0 })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32x8::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32x8::abs(self)
    }
    #[inline(always)]
    fn fast_max(self, o: Self) -> Self {
        f32x8::fast_max(self, o)
    }
    #[inline(always)]
    fn fast_min(self, o: Self) -> Self {
        f32x8::fast_min(self, o)
    }
    #[inline(always)]
    fn simd_le(self, o: Self) -> Self {
        f32x8::simd_le(self, o)
    }
    #[inline(always)]
    fn simd_lt(self, o: Self) -> Self {
        f32x8::simd_lt(self, o)
    }
    #[inline(always)]
    fn simd_ge(self, o: Self) -> Self {
        f32x8::simd_ge(self, o)
    }
    #[inline(always)]
    fn simd_gt(self, o: Self) -> Self {
        f32x8::simd_gt(self, o)
    }
    #[inline(always)]
    fn select(self, t: Self, f: Self) -> Self {
        f32x8::select(self, t, f)
    }
    #[inline(always)]
    fn to_bitmask(self) -> u32 {
        f32x8::to_bitmask(self)
    }
}

/// Eight 3-vectors.
#[derive(Clone, Copy, Debug)]
pub struct V3<F = f32x8> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Lane> V3<F> {
    #[inline(always)]
    pub fn zero() -> V3<F> {
        V3 { x: F::zero(), y: F::zero(), z: F::zero() }
    }

    #[inline(always)]
    pub fn splat(v: Vec3A) -> V3<F> {
        V3 { x: F::splat(v.x), y: F::splat(v.y), z: F::splat(v.z) }
    }

    /// Lane `i` as a scalar vector.
    pub fn lane(&self, i: usize) -> Vec3A {
        Vec3A::new(self.x.to_array()[i], self.y.to_array()[i], self.z.to_array()[i])
    }

    #[inline(always)]
    pub fn scale(self, s: F) -> V3<F> {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }

    /// `Vec3A::length_squared`: (x x + y y) + z z.
    #[inline(always)]
    pub fn length_squared(self) -> F {
        self.x * self.x + self.y * self.y + self.z * self.z
    }

    /// `Vec3A::length`.
    #[inline(always)]
    pub fn length(self) -> F {
        self.length_squared().sqrt()
    }

    /// `Vec3A::abs`.
    #[inline(always)]
    pub fn abs(self) -> V3<F> {
        V3 { x: self.x.abs(), y: self.y.abs(), z: self.z.abs() }
    }

    /// `Vec3A::max` (SSE's `maxps`: the second operand where either is not a number).
    #[inline(always)]
    pub fn max(self, o: V3<F>) -> V3<F> {
        V3 { x: self.x.fast_max(o.x), y: self.y.fast_max(o.y), z: self.z.fast_max(o.z) }
    }
}

impl<F: Lane> Default for V3<F> {
    fn default() -> V3<F> {
        V3::zero()
    }
}

impl<F: Lane> Add for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn add(self, o: V3<F>) -> V3<F> {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

impl<F: Lane> Sub for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn sub(self, o: V3<F>) -> V3<F> {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

/// Eight rigid transforms: rotation columns and translation.
#[derive(Clone, Copy, Debug)]
pub struct X8<F = f32x8> {
    pub cols: [V3<F>; 3],
    pub t: V3<F>,
}

impl<F: Lane> X8<F> {
    #[inline(always)]
    pub fn splat(x: &Xf) -> X8<F> {
        X8 { cols: [V3::splat(x.r.x_axis), V3::splat(x.r.y_axis), V3::splat(x.r.z_axis)], t: V3::splat(x.t) }
    }

    /// `Mat3A * Vec3A`: (x_axis v.x + y_axis v.y) + z_axis v.z.
    #[inline(always)]
    pub fn rotate(&self, v: V3<F>) -> V3<F> {
        self.cols[0].scale(v.x).add(self.cols[1].scale(v.y)).add(self.cols[2].scale(v.z))
    }

    /// The rotation applied to a vector that is the same in every lane.
    #[inline(always)]
    pub fn rotate_const(&self, v: Vec3A) -> V3<F> {
        let s = |c: f32| F::splat(c);
        self.cols[0].scale(s(v.x)).add(self.cols[1].scale(s(v.y))).add(self.cols[2].scale(s(v.z)))
    }

    /// [`Xf::apply`] to a point that is the same in every lane.
    #[inline(always)]
    pub fn apply_const(&self, p: Vec3A) -> V3<F> {
        self.rotate_const(p).add(self.t)
    }

    /// [`Xf::apply`].
    #[inline(always)]
    pub fn apply(&self, p: V3<F>) -> V3<F> {
        self.rotate(p).add(self.t)
    }

    /// Distance from `c` to this frame's z axis through its origin (a joint's axis, for lever arms).
    #[inline(always)]
    pub fn axis_distance(&self, c: V3<F>) -> F {
        let v = c.sub(self.t);
        let z = self.cols[2];
        let along = v.x * z.x + v.y * z.y + v.z * z.z;
        v.sub(z.scale(along)).length()
    }

    /// [`Xf::mul`] by a transform that is the same in every lane.
    #[inline(always)]
    pub fn mul_const(&self, o: &Xf) -> X8<F> {
        X8 {
            cols: [self.rotate_const(o.r.x_axis), self.rotate_const(o.r.y_axis), self.rotate_const(o.r.z_axis)],
            t: self.rotate_const(o.t).add(self.t),
        }
    }

    /// [`Xf::mul_form`] in every lane.
    #[inline(always)]
    pub fn mul_form(&self, o: &Xf, form: Form) -> X8<F> {
        let [c0, c1, c2] = self.cols;
        let minus = F::splat(-1.0);
        let cols = match form {
            Form::Identity => self.cols,
            Form::QuarterX => [c0, c2, c1.scale(minus)],
            Form::MinusQuarterX => [c0, c2.scale(minus), c1],
            Form::General => return self.mul_const(o),
        };
        X8 { cols, t: self.rotate_const(o.t).add(self.t) }
    }
}

/// A lane mask (all ones or all zeros per lane) as bits: bit `i` for lane `i`.
#[inline(always)]
pub fn bits<F: Lane>(m: F) -> u32 {
    m.to_bitmask()
}

/// The lanes of `bits` as a select mask.
#[inline(always)]
pub fn mask<F: Lane>(bits: u32) -> F {
    F::from_array(std::array::from_fn(|i| if bits >> i & 1 == 1 { f32::from_bits(u32::MAX) } else { 0.0 }))
}

/// `value` in the lanes of `lanes`, `old` elsewhere.
#[inline(always)]
pub fn set<F: Lane>(lanes: u32, value: F, old: F) -> F {
    mask::<F>(lanes).select(value, old)
}

/// Lanes where `a <= b` (false for not-a-number, as the scalar `<=`).
#[inline(always)]
pub fn le<F: Lane>(a: F, b: F) -> u32 {
    bits(a.simd_le(b))
}

/// Lanes where `!(a > b)` (true for not-a-number, as a scalar check's negated `>`).
#[inline(always)]
pub fn not_gt<F: Lane>(a: F, b: F) -> u32 {
    !bits(a.simd_gt(b)) & F::ALL
}

/// The lanes set in `bits`, lowest first.
#[inline(always)]
pub fn each_lane(mut bits: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let lane = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            lane
        })
    })
}

/// What the batched checks run on with `simd`, and what else the CPU offers (for benchmark output).
pub fn describe_simd(simd: super::checker::Simd) -> String {
    let build = if cfg!(target_feature = "avx") {
        "f32x8 on AVX (256-bit)"
    } else if cfg!(target_feature = "sse2") {
        "f32x8 as two SSE halves (128-bit)"
    } else if cfg!(target_feature = "neon") {
        "f32x8 as two NEON halves (128-bit)"
    } else {
        "f32x8 in portable scalar code"
    };
    let lanes = match simd {
        super::checker::Simd::Build => build.to_string(),
        super::checker::Simd::Avx => format!("AVX (256-bit), chosen at run time (the build's own lanes: {build})"),
        super::checker::Simd::Avx512 => format!(
            "AVX-512 F and DQ (16 lanes, 512-bit) for batches of more than 8 and AVX (8 lanes, 256-bit) for the \
             rest, chosen at run time (the build's own lanes: {build})"
        ),
    };
    // No lane operation fuses a multiply and an add, whatever the build enables.
    let fma = "no fused multiply-add";
    #[cfg(target_arch = "x86_64")]
    let cpu = {
        let mut f = Vec::new();
        if !cfg!(target_feature = "avx2") && std::arch::is_x86_feature_detected!("avx2") {
            f.push("avx2");
        }
        if std::arch::is_x86_feature_detected!("fma") {
            f.push("fma");
        }
        if simd != super::checker::Simd::Avx512
            && !cfg!(target_feature = "avx512f")
            && std::arch::is_x86_feature_detected!("avx512f")
        {
            f.push("avx512f");
        }
        if f.is_empty() { String::new() } else { format!("; this CPU also has {}, unused", f.join(", ")) }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let cpu = String::new();
    format!("{lanes}, {fma}{cpu}")
}

/// Sine and cosine of a lane type's angles, lane by lane: the one trigonometry of the checker's forward kinematics,
/// on either lane type. Hand-written so that it is built from the [`Lane`] operations alone (one AVX
/// instruction each on the run-time lanes, with no trip through memory) and rounds the same on every lane
/// type and build, fused multiply-add or not.
///
/// The angle is reduced by the nearest multiple `k` of pi/2 (Cody and Waite: pi/2 in three parts, the first
/// two with 12 significant bits so that their products with `k` are exact for angles below about 6,400 rad),
/// then the Taylor series of sine (to the 9th power) and cosine (to the 10th) at the remainder, whose
/// truncation errors are below 2e-9 on [-pi/4, pi/4], and the quadrant `k mod 4` swaps and negates them.
/// Within 2e-7 of the true values over the joints' ranges (tested). Larger angles lose accuracy but stay
/// bounded (the remainder is clamped to [-1, 1]); an infinite or not-a-number angle gives not-a-number.
#[inline(always)]
pub fn sin_cos<F: Lane>(a: F) -> (F, F) {
    // Rounds to the nearest integer (ties to even) for magnitudes below 2^22: adding 1.5 * 2^23 leaves no
    // fraction bits.
    const ROUND: f32 = 12_582_912.0;
    const TWO_OVER_PI: f32 = 0.636_619_75;
    const P1: f32 = 1.570_800_8;
    const P2: f32 = -4.453_584_6e-6;
    const P3: f32 = -8.705_516_3e-10;
    // The quadrant, clamped so that the rounding stays exact (`fast_max`/`fast_min` give the bound for a
    // not-a-number angle, whose remainder is still not a number).
    let kr =
        (a * F::splat(TWO_OVER_PI)).fast_max(F::splat(-1_048_576.0)).fast_min(F::splat(1_048_576.0)) + F::splat(ROUND);
    let k = kr - F::splat(ROUND);
    // (`a * 0`: zero, or not a number for an infinite angle, whose remainder is infinite.)
    let r = ((a - k * F::splat(P1)) - k * F::splat(P2)) - k * F::splat(P3) + a * F::zero();
    // Bounded for angles beyond the exact reduction (the constants first, so that a not-a-number remainder
    // passes through). Not at pi/4: near a quadrant's edge the rounded product can pick the other quadrant,
    // leaving a remainder a little beyond it, where the series are still accurate.
    let r = F::splat(1.0).fast_min(F::splat(-1.0).fast_max(r));
    let z = r * r;
    let s = r + r
        * z
        * (F::splat(-1.0 / 6.0)
            + z * (F::splat(1.0 / 120.0) + z * (F::splat(-1.0 / 5040.0) + z * F::splat(1.0 / 362_880.0))));
    let c = (F::splat(1.0) - z * F::splat(0.5))
        + z * z
            * (F::splat(1.0 / 24.0)
                + z * (F::splat(-1.0 / 720.0) + z * (F::splat(1.0 / 40_320.0) + z * F::splat(-1.0 / 3_628_800.0))));
    // The quadrant k mod 4 from the low bits of `kr`, whose last mantissa bits are those of 2^22 + k (its
    // exponent's unit is 1): bit 0 (odd quadrants swap sine and cosine), bit 1 (the sine is negative in
    // quadrants 2 and 3), and bit 0 xor bit 1 (the cosine is negative in quadrants 1 and 2). A bit tested as
    // the denormal it leaves (positive, not zero: Rust never sets the flag that reads denormals as zero), and a
    // sign flipped by its sign bit: the same values as multiplying by -1, for every number.
    let bit = |b: u32| (kr & F::splat(f32::from_bits(b))).simd_gt(F::zero());
    let (odd, high) = (bit(1), bit(2));
    let (s, c) = (odd.select(c, s), odd.select(s, c));
    let sign = F::splat(-0.0);
    (s ^ (high & sign), c ^ ((high ^ odd) & sign))
}

/// Sines and cosines of up to any number of angles, eight to a call of [`sin_cos`].
#[inline]
pub fn sin_cos_each(a: &[f32], sin: &mut [f32], cos: &mut [f32]) {
    for ((a, s), c) in a.chunks(8).zip(sin.chunks_mut(8)).zip(cos.chunks_mut(8)) {
        let mut v = [0f32; 8];
        v[..a.len()].copy_from_slice(a);
        let (vs, vc) = sin_cos(f32x8::from_array(v));
        s.copy_from_slice(&vs.as_array()[..a.len()]);
        c.copy_from_slice(&vc.as_array()[..a.len()]);
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use std::f64::consts::FRAC_PI_2;

    use crate::collision::geometry::{Form, Mat3A};

    fn random_xf(rng: &mut ChaCha8Rng) -> Xf {
        let mut v =
            || Vec3A::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        Xf { r: Mat3A::from_cols(v(), v(), v()), t: v() }
    }

    /// Eight transforms on lanes (lane `i` holds `xs[i]`).
    fn lanes_of(xs: &[Xf]) -> X8 {
        let lanes = |f: &dyn Fn(&Xf) -> f32| f32x8::from_array(std::array::from_fn(|i| f(&xs[i])));
        X8 {
            cols: [0, 1, 2].map(|c| V3 {
                x: lanes(&|x| x.r.col(c).x),
                y: lanes(&|x| x.r.col(c).y),
                z: lanes(&|x| x.r.col(c).z),
            }),
            t: V3 { x: lanes(&|x| x.t.x), y: lanes(&|x| x.t.y), z: lanes(&|x| x.t.z) },
        }
    }

    /// Each lane's transform products and applications are the scalar ones bit for bit.
    #[test]
    fn lanes_repeat_the_scalar_arithmetic_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200 {
            let xs: Vec<Xf> = (0..8).map(|_| random_xf(&mut rng)).collect();
            let o = random_xf(&mut rng);
            let p = Vec3A::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), 0.37);
            let x8 = lanes_of(&xs);
            let m = x8.mul_const(&o);
            let a = x8.apply_const(p);
            for (i, x) in xs.iter().enumerate() {
                let s = x.mul(&o);
                for c in 0..3 {
                    assert_eq!(m.cols[c].lane(i).to_array().map(f32::to_bits), s.r.col(c).to_array().map(f32::to_bits));
                }
                assert_eq!(m.t.lane(i).to_array().map(f32::to_bits), s.t.to_array().map(f32::to_bits));
                assert_eq!(a.lane(i).to_array().map(f32::to_bits), x.apply(p).to_array().map(f32::to_bits));
                let d = x.apply(p) - x.t;
                assert_eq!(a.sub(x8.t).length_squared().as_array()[i].to_bits(), d.length_squared().to_bits());
            }
        }
    }

    /// Joint origins that are quarter turns about x (or no turn) are found so once snapped, and their products
    /// skipping the zeros and ones are the full products (a zero's sign aside), in every lane bit for bit as
    /// in the scalar product; other rotations take the full product.
    #[test]
    fn quarter_turn_products_are_the_full_products() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let cases = [
            (0.0, Form::Identity),
            (FRAC_PI_2, Form::QuarterX),
            (-FRAC_PI_2, Form::MinusQuarterX),
            (0.3, Form::General),
        ];
        for _ in 0..100 {
            for (roll, form) in cases {
                let t = [rng.random_range(-0.5..0.5), 0.0, rng.random_range(-0.5..0.5)];
                let o = Xf::from_iso(&crate::math::Iso::from_xyz_rpy(t, [roll, 0.0, 0.0])).snapped();
                assert_eq!(Form::of(&o), form, "roll {roll}");
                let xs: Vec<Xf> = (0..8).map(|_| random_xf(&mut rng)).collect();
                let x8 = lanes_of(&xs);
                let m = x8.mul_form(&o, form);
                for (i, x) in xs.iter().enumerate() {
                    let (fast, full) = (x.mul_form(&o, form), x.mul(&o));
                    assert_eq!((fast.r, fast.t), (full.r, full.t), "roll {roll}");
                    for c in 0..3 {
                        let lane = m.cols[c].lane(i).to_array().map(f32::to_bits);
                        assert_eq!(lane, fast.r.col(c).to_array().map(f32::to_bits));
                    }
                    assert_eq!(m.t.lane(i).to_array().map(f32::to_bits), fast.t.to_array().map(f32::to_bits));
                }
            }
        }
        // The Panda's origins are all quarter turns or none.
        let model =
            crate::robot::RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda_mbm.urdf"))
                .unwrap();
        let g = crate::collision::RobotGeometry::new(&model, 0.065, None).unwrap();
        assert!(g.origins.iter().all(|o| o.form != Form::General), "{:?}", g.origins);
    }

    /// The lane-wise sine and cosine are within 2e-7 of the correctly rounded ones over several turns.
    #[test]
    fn sin_cos_is_accurate_over_joint_ranges() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let a: Vec<f32> = (0..4096).map(|_| rng.random_range(-13.0f32..13.0)).collect();
        let (mut s, mut c) = (vec![0.0; a.len()], vec![0.0; a.len()]);
        sin_cos_each(&a, &mut s, &mut c);
        for ((a, s), c) in a.iter().zip(&s).zip(&c) {
            let (es, ec) = (*a as f64).sin_cos();
            assert!((*s as f64 - es).abs() < 2e-7 && (*c as f64 - ec).abs() < 2e-7, "{a}: {s} {c}");
        }
    }

    /// At the quadrants' edges (multiples of pi/4, and a few ulps either side) as inside them; angles beyond the
    /// reduction's exact range still give a sine and a cosine within [-1, 1]; infinity and not-a-number give not
    /// a number.
    #[test]
    fn sin_cos_holds_at_quadrant_edges_and_stays_bounded_beyond_them() {
        let mut a: Vec<f32> = Vec::new();
        for k in -40..=40 {
            let e = k as f32 * std::f32::consts::FRAC_PI_4;
            let mut v = e;
            for _ in 0..4 {
                v = v.next_up();
            }
            let mut w = e;
            for _ in 0..4 {
                w = w.next_down();
            }
            a.extend([e, v, w]);
        }
        let (mut s, mut c) = (vec![0.0; a.len()], vec![0.0; a.len()]);
        sin_cos_each(&a, &mut s, &mut c);
        for ((a, s), c) in a.iter().zip(&s).zip(&c) {
            let (es, ec) = (*a as f64).sin_cos();
            assert!((*s as f64 - es).abs() < 2e-7 && (*c as f64 - ec).abs() < 2e-7, "{a}: {s} {c}");
        }
        let big = [1e4f32, -3.3e5, 1e6, 4e7, -1e20, f32::MAX];
        let (mut s, mut c) = ([0.0; 6], [0.0; 6]);
        sin_cos_each(&big, &mut s, &mut c);
        for ((a, s), c) in big.iter().zip(&s).zip(&c) {
            assert!(s.abs() <= 1.0 && c.abs() <= 1.0 && (s * s + c * c - 1.0).abs() < 1e-5, "{a}: {s} {c}");
        }
        let odd = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        let (mut s, mut c) = ([0.0; 3], [0.0; 3]);
        sin_cos_each(&odd, &mut s, &mut c);
        assert!(s.iter().chain(&c).all(|v| v.is_nan()), "{s:?} {c:?}");
    }

    /// The run-time AVX and AVX-512 lanes give the same sine and cosine bits as the build's lanes.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sin_cos_is_the_same_on_avx_lanes() {
        use crate::collision::checker::Simd;
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..2000 {
            let a: [f32; MAX_LANES] = std::array::from_fn(|_| rng.random_range(-20.0f32..20.0));
            let (mut s, mut c) = ([0.0; MAX_LANES], [0.0; MAX_LANES]);
            sin_cos_each(&a, &mut s, &mut c);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            if Simd::Avx.available() {
                // SAFETY: the CPU has AVX (checked).
                #[allow(unsafe_code)]
                let (sa, ca) = unsafe { avx_sin_cos(a) };
                assert_eq!(bits(&s[..8]), bits(&sa[..8]));
                assert_eq!(bits(&c[..8]), bits(&ca[..8]));
            }
            if Simd::Avx512.available() {
                // SAFETY: the CPU has AVX-512 F and DQ (checked).
                #[allow(unsafe_code)]
                let (sa, ca) = unsafe { avx512_sin_cos(a) };
                assert_eq!(bits(&s), bits(&sa));
                assert_eq!(bits(&c), bits(&ca));
            }
        }
    }

    /// Truncation and the table reads ([`Lane::trunc`], [`Lane::gather_or`]) give the same bits on every lane
    /// type: whole-number indices inside the table, past it and not numbers, in lanes on and off.
    #[test]
    fn truncation_and_table_reads_are_the_same_on_every_lane_type() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let table: Vec<f32> = (0..1000).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let (mut inside, mut past) = (0, 0);
        for round in 0..3000 {
            let x: [f32; MAX_LANES] = std::array::from_fn(|_| rng.random_range(-5.0f32..1200.0));
            let mut idx: [f32; MAX_LANES] = x.map(f32::trunc);
            if round % 7 == 0 {
                idx[round % MAX_LANES] = f32::NAN;
            }
            let lanes = rng.random::<u32>() & 0xffff;
            let table = if round % 11 == 0 { &table[..0] } else { &table[..] };
            // The rule itself, lane by lane.
            let expected: [f32; MAX_LANES] = std::array::from_fn(|l| {
                let read = lanes >> l & 1 == 1 && idx[l] >= 0.0 && (idx[l] as usize) < table.len();
                if read { table[idx[l] as usize] } else { f32::NEG_INFINITY }
            });
            inside += (0..MAX_LANES).filter(|&l| expected[l] != f32::NEG_INFINITY).count();
            past += (0..MAX_LANES).filter(|&l| lanes >> l & 1 == 1 && idx[l] >= table.len() as f32).count();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let t = <f32x8 as Lane>::from_array(x).trunc().to_array();
            assert_eq!(bits(&t[..8]), bits(&x.map(f32::trunc)[..8]));
            let g = <f32x8 as Lane>::from_array(idx).gather_or(table, lanes, f32::NEG_INFINITY).to_array();
            assert_eq!(bits(&g[..8]), bits(&expected[..8]));
            #[cfg(target_arch = "x86_64")]
            {
                use crate::collision::checker::Simd;
                if Simd::Avx.available() {
                    // SAFETY: the CPU has AVX (checked).
                    #[allow(unsafe_code)]
                    let (t, g) = unsafe { avx_trunc_gather(x, idx, table, lanes) };
                    assert_eq!(bits(&t[..8]), bits(&x.map(f32::trunc)[..8]));
                    assert_eq!(bits(&g[..8]), bits(&expected[..8]));
                }
                if Simd::Avx512.available() {
                    // SAFETY: the CPU has AVX-512 F and DQ (checked).
                    #[allow(unsafe_code)]
                    let (t, g) = unsafe { avx512_trunc_gather(x, idx, table, lanes) };
                    assert_eq!(bits(&t), bits(&x.map(f32::trunc)));
                    assert_eq!(bits(&g), bits(&expected));
                }
            }
        }
        assert!(inside > 10_000 && past > 1_000, "{inside} read, {past} past the table");
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[allow(unsafe_code)]
    unsafe fn avx_trunc_gather(
        x: [f32; MAX_LANES],
        idx: [f32; MAX_LANES],
        table: &[f32],
        lanes: u32,
    ) -> ([f32; MAX_LANES], [f32; MAX_LANES]) {
        use crate::collision::avx::Avx;
        let g = Avx::from_array(idx).gather_or(table, lanes & 0xff, f32::NEG_INFINITY);
        (Avx::from_array(x).trunc().to_array(), g.to_array())
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    #[allow(unsafe_code)]
    unsafe fn avx512_trunc_gather(
        x: [f32; MAX_LANES],
        idx: [f32; MAX_LANES],
        table: &[f32],
        lanes: u32,
    ) -> ([f32; MAX_LANES], [f32; MAX_LANES]) {
        use crate::collision::avx512::Avx512;
        let g = Avx512::from_array(idx).gather_or(table, lanes, f32::NEG_INFINITY);
        (Avx512::from_array(x).trunc().to_array(), g.to_array())
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[allow(unsafe_code)]
    unsafe fn avx_sin_cos(a: [f32; MAX_LANES]) -> ([f32; MAX_LANES], [f32; MAX_LANES]) {
        let (s, c) = sin_cos(crate::collision::avx::Avx::from_array(a));
        (s.to_array(), c.to_array())
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    #[allow(unsafe_code)]
    unsafe fn avx512_sin_cos(a: [f32; MAX_LANES]) -> ([f32; MAX_LANES], [f32; MAX_LANES]) {
        let (s, c) = sin_cos(crate::collision::avx512::Avx512::from_array(a));
        (s.to_array(), c.to_array())
    }
}
