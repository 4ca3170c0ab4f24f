//! The batched configuration check: up to sixteen configurations at once, one per SIMD lane
//! ([`super::lanes`]). Forward kinematics, the links' bounding spheres against each obstacle, their spheres
//! where a bound overlaps, and the self-collision pairs run for all lanes together; a test is skipped only when
//! no lane still needs it. Each lane repeats the scalar check's arithmetic ([`CollisionChecker::is_free`]), so
//! its answer is the scalar answer bit for bit (tested), and the batch is only faster. Hand-written (not a
//! general SIMD collision library) because that identity is what lets the planners mix the two freely.
//!
//! The kernels are generic over the lane type ([`Lane`]) and compiled three times: on `wide::f32x8` as the
//! build targets it, and, on x86-64, inside functions compiled with AVX enabled, on eight 256-bit AVX lanes
//! (`collision::avx`), and with AVX-512 F and DQ, on sixteen lanes (`collision::avx512`); the checker calls
//! the one [`Simd::detect`] chose, on as many kernel calls as a batch needs. All give the same bits (tested).

use std::cell::RefCell;
use std::ops::{Add, Sub};

use wide::f32x8;

use super::checker::{CollisionChecker, MAX_DOF, MAX_LINKS, Simd};
use super::geometry::{Obstacle, Shape, Xf};
use super::lanes::{Lane, MAX_LANES, V3, X8, le, not_gt, sin_cos};
use super::pair_table::LaneCells;
use super::robot::{JointOrigin, LinkSpheres, RobotGeometry};
use super::sweep::{Sweep, SweepBounds};

/// What a batch computes, kept in the checker between batches (sized to the robot once).
#[derive(Clone, Debug)]
pub struct LaneScratch<F = f32x8> {
    pub(super) frames: Vec<X8<F>>,
    pub(super) centers: Vec<V3<F>>,
    pub(super) spheres: Vec<V3<F>>,
    /// A swept check's lever rates (links by joints), angular velocity and moment sums (joints).
    pub(super) rates: Vec<F>,
    pub(super) omega: Vec<V3<F>>,
    pub(super) moment: Vec<V3<F>>,
    /// A swept check's link margins (the checker's plus each link's motion).
    pub(super) margins: Vec<F>,
}

impl<F> Default for LaneScratch<F> {
    fn default() -> Self {
        LaneScratch {
            frames: Vec::new(),
            centers: Vec::new(),
            spheres: Vec::new(),
            rates: Vec::new(),
            omega: Vec::new(),
            moment: Vec::new(),
            margins: Vec::new(),
        }
    }
}

/// A lane type whose batch scratch the checker keeps.
pub(super) trait Scratched: Lane {
    fn cell(c: &CollisionChecker) -> &RefCell<LaneScratch<Self>>;
}

impl Scratched for f32x8 {
    fn cell(c: &CollisionChecker) -> &RefCell<LaneScratch<f32x8>> {
        &c.lanes
    }
}

#[cfg(target_arch = "x86_64")]
impl Scratched for super::avx::Avx {
    fn cell(c: &CollisionChecker) -> &RefCell<LaneScratch<super::avx::Avx>> {
        &c.lanes_avx
    }
}

#[cfg(target_arch = "x86_64")]
impl Scratched for super::avx512::Avx512 {
    fn cell(c: &CollisionChecker) -> &RefCell<LaneScratch<super::avx512::Avx512>> {
        &c.lanes_avx512
    }
}

impl Obstacle {
    /// Points of every lane in this obstacle's frame: its inverse pose applied, as the scalar check applies it
    /// (`(x_axis p.x + y_axis p.y) + z_axis p.z`, then the translation). For an upright obstacle (turned about
    /// z alone, its other rotation entries exactly 0 and 1) the products by those are left out: each term left
    /// out is a zero added, or a product by one, so a coordinate differs from the full product's at most in the
    /// sign of a zero, which the overlap and distance tests (absolute values and squares) cannot see. The
    /// answers are the scalar check's, bit for bit (tested).
    #[inline(always)]
    pub(super) fn in_frame<F: Lane>(&self, c: V3<F>) -> V3<F> {
        if !self.upright {
            return X8::splat(&self.inv).apply(c);
        }
        let (r, t) = (&self.inv.r, self.inv.t);
        V3 {
            x: (F::splat(r.x_axis.x) * c.x + F::splat(r.y_axis.x) * c.y) + F::splat(t.x),
            y: (F::splat(r.x_axis.y) * c.x + F::splat(r.y_axis.y) * c.y) + F::splat(t.y),
            z: c.z + F::splat(t.z),
        }
    }
}

/// [`Obstacle::overlaps_sphere`] in every lane.
#[inline(always)]
fn overlaps<F: Lane>(o: &Obstacle, c: V3<F>, r: F) -> u32 {
    match o.shape {
        Shape::Ball { radius } => {
            let rr = r + F::splat(radius);
            le(c.sub(V3::splat(o.center)).length_squared(), rr * rr)
        }
        Shape::Box { half } => {
            let p = o.in_frame(c);
            let d = p.abs().sub(V3::splat(half)).max(V3::zero());
            le(d.length_squared(), r * r)
        }
        Shape::Cylinder { radius, half_length } => {
            let p = o.in_frame(c);
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            let dr = (rho - F::splat(radius)).fast_max(F::zero());
            let dz = (p.z.abs() - F::splat(half_length)).fast_max(F::zero());
            le(dr * dr + dz * dz, r * r)
        }
    }
}

impl RobotGeometry {
    /// [`RobotGeometry::joint_frames`] for a lane type's configurations (`q[i]`: joint `i` in every lane).
    #[inline(always)]
    pub fn joint_frames_x8<F: Lane>(&self, q: &[F], frames: &mut [X8<F>]) {
        let mut cur = X8::splat(&Xf::IDENTITY);
        for (i, JointOrigin { xf: o, sign, form }) in self.origins.iter().enumerate() {
            let m = if i == 0 { X8::splat(o) } else { cur.mul_form(o, *form) };
            let (s, c) = sin_cos(F::splat(*sign) * q[i]);
            let (x, y) = (m.cols[0], m.cols[1]);
            cur = X8 { cols: [x.scale(c).add(y.scale(s)), y.scale(c).sub(x.scale(s)), m.cols[2]], t: m.t };
            frames[i] = cur;
        }
    }

    /// Every link's bounding-sphere centre in every lane into `centers`: its carried centre in its carrier
    /// frame ([`RobotGeometry::carrier`]; `root`, the identity, for a link on no joint).
    #[inline(always)]
    pub fn link_centers_x8<F: Lane>(&self, frames: &[X8<F>], root: &X8<F>, centers: &mut [V3<F>]) {
        for (k, c) in centers.iter_mut().enumerate() {
            *c = self.carrier(k, frames, root).apply_const(self.links[k].bound_carried);
        }
    }

    /// [`RobotGeometry::link_frame`] in every lane (for the tests: the checks place spheres by carrier frames).
    #[cfg(test)]
    pub fn link_frame_x8<F: Lane>(&self, k: usize, frames: &[X8<F>]) -> X8<F> {
        let l = &self.links[k];
        match (self.on_joint_frame(k), l.joint) {
            (Some(j), _) => frames[j],
            (None, Some(j)) => frames[j].mul_const(&l.offset),
            (None, None) => X8::splat(&l.offset),
        }
    }
}

impl CollisionChecker {
    /// The checker's batch scratch, borrowed for one batch and sized for `joints` joints (borrowed, not
    /// taken out: moving its eight vectors out and back cost more than a small batch's forward kinematics).
    #[inline(always)]
    pub(super) fn lane_scratch<F: Scratched>(&self, joints: usize) -> std::cell::RefMut<'_, LaneScratch<F>> {
        let r = &self.robot;
        let nl = r.links.len().min(MAX_LINKS);
        let mut s = F::cell(self).borrow_mut();
        if s.frames.len() != joints || s.centers.len() != nl {
            let one = X8::splat(&Xf::IDENTITY);
            s.frames.resize(joints, one);
            s.centers.resize(nl, V3::zero());
        }
        s
    }
}

/// Up to [`Lane::N`] configurations on lanes: lane `i` holds configuration `i`; the spare lanes repeat the
/// last and are never reported.
pub(super) struct Loaded<F> {
    pub count: usize,
    /// Joints per configuration used (at most [`MAX_DOF`]).
    pub joints: usize,
    /// Per joint, its value in every lane.
    pub q8: [F; MAX_DOF],
}

/// A batch's configurations: one after another (`dof` values each), or points along the edge `a -> b` at
/// parameters `ts` (each as [`crate::motion::JointSpace::along`] places it: `a + (b - a) t` in f64, and `b`
/// itself where `t` is 1), computed on the lanes.
#[derive(Clone, Copy, Debug)]
pub enum Configs<'a> {
    Listed(&'a [f64]),
    Along { a: &'a [f64], b: &'a [f64], ts: &'a [f64] },
}

impl<'a> Configs<'a> {
    /// How many configurations (of `dof` values) there are.
    #[inline(always)]
    pub fn count(&self, dof: usize) -> usize {
        match self {
            Configs::Listed(qs) => qs.len().checked_div(dof).unwrap_or(0),
            Configs::Along { a, b, ts } => {
                if a.len() >= dof && b.len() >= dof {
                    ts.len()
                } else {
                    0
                }
            }
        }
    }

    /// Configurations `from..from + n`.
    #[inline(always)]
    pub fn range(&self, dof: usize, from: usize, n: usize) -> Configs<'a> {
        match *self {
            Configs::Listed(qs) => Configs::Listed(&qs[from * dof..(from + n) * dof]),
            Configs::Along { a, b, ts } => Configs::Along { a, b, ts: &ts[from..from + n] },
        }
    }
}

impl<F: Lane> Loaded<F> {
    /// [`Loaded::new`] for either form of [`Configs`]. Along an edge, each joint's lanes come from f64 products
    /// and sums over the lanes (vectorized, without a buffer of interleaved configurations), the values a
    /// listed configuration would hold (tested).
    #[inline(always)]
    pub fn from_configs(dof: usize, qs: Configs<'_>, limit: usize) -> Option<Loaded<F>> {
        let (a, b, ts) = match qs {
            Configs::Listed(qs) => return Loaded::new(dof, qs, limit),
            Configs::Along { a, b, ts } => (a, b, ts),
        };
        let count = ts.len().min(F::N).min(limit);
        if count == 0 || a.len() < dof || b.len() < dof {
            return None;
        }
        let joints = dof.min(MAX_DOF);
        // The spare lanes repeat the last.
        let mut t = [ts[count - 1]; MAX_LANES];
        t[..count].copy_from_slice(&ts[..count]);
        let ends = super::lanes::mask::<F>(
            t.iter().take(F::N).enumerate().fold(0, |m, (l, t)| if *t == 1.0 { m | 1 << l } else { m }),
        );
        let mut q8 = [F::zero(); MAX_DOF];
        for (j, v) in q8.iter_mut().enumerate().take(joints) {
            let (x, y) = (a[j], b[j]);
            let d = y - x;
            let mut o = [0f32; MAX_LANES];
            for (o, t) in o.iter_mut().zip(&t).take(F::N) {
                *o = (x + d * t) as f32;
            }
            *v = ends.select(F::splat(y as f32), F::from_array(o));
        }
        Some(Loaded { count, joints, q8 })
    }

    /// The first `limit` (at most [`Lane::N`]) configurations of `qs` (`dof` values each), or `None` if there
    /// are none.
    #[inline(always)]
    pub fn new(dof: usize, qs: &[f64], limit: usize) -> Option<Loaded<F>> {
        let count = qs.len().checked_div(dof).unwrap_or(0).min(F::N).min(limit);
        if count == 0 {
            return None;
        }
        let joints = dof.min(MAX_DOF);
        // Where each lane's configuration starts (the spare lanes repeat the last).
        let start: [usize; MAX_LANES] = std::array::from_fn(|lane| lane.min(count - 1) * dof);
        // Transposed lane by lane (one bounds check per configuration).
        let mut t = [[0f32; MAX_LANES]; MAX_DOF];
        for (lane, s) in start.into_iter().enumerate().take(F::N) {
            for (j, v) in qs[s..s + joints].iter().enumerate() {
                t[j][lane] = *v as f32;
            }
        }
        let mut q8 = [F::zero(); MAX_DOF];
        for (v, t) in q8.iter_mut().zip(&t).take(joints) {
            *v = F::from_array(*t);
        }
        Some(Loaded { count, joints, q8 })
    }

    /// The lanes holding configurations.
    pub fn live(&self) -> u32 {
        (1 << self.count) - 1
    }
}

impl CollisionChecker {
    /// Which of up to sixteen ([`MAX_LANES`]) configurations are collision-free: `qs` holds them one after
    /// another, `dof` values each; bit `i` of the result is set when configuration `i` is free, exactly when
    /// [`CollisionChecker::is_free`] says so. Configurations past the sixteenth are not looked at.
    pub fn free_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        self.free_mask_dispatch::<false>(dof, Configs::Listed(qs), None)
    }

    /// Whether all of up to sixteen configurations (as [`CollisionChecker::free_mask`]) are collision-free:
    /// its answer to that question, sooner where one is not (the batch stops at its first contact).
    pub fn all_free(&self, dof: usize, qs: &[f64]) -> bool {
        let n = qs.len().checked_div(dof).unwrap_or(0).min(MAX_LANES);
        self.free_mask_dispatch::<true>(dof, Configs::Listed(qs), None) == (1 << n) - 1
    }

    /// [`CollisionChecker::all_free`] of the configurations along `a -> b` at `ts` ([`Configs::Along`]).
    pub fn all_free_along(&self, a: &[f64], b: &[f64], ts: &[f64]) -> bool {
        let dof = a.len();
        let n = ts.len().min(MAX_LANES);
        self.free_mask_dispatch::<true>(dof, Configs::Along { a, b, ts: &ts[..n] }, None) == (1 << n) - 1
    }

    /// Which of up to sixteen configurations stay collision-free while the robot moves `reach` either way
    /// (in the edge's parameter) along an edge whose joint change is `step`: each link inflated by how far it
    /// can move, and each self-collision pair needing as much more gap as the joints between its links can
    /// close, by the bounds of [`super::sweep`] at each configuration. A set bit proves every configuration
    /// within `reach` of that sample free; a clear one proves nothing.
    pub fn free_mask_swept(&self, dof: usize, qs: &[f64], step: &[f64], reach: f64) -> u32 {
        self.free_mask_swept_configs(dof, Configs::Listed(qs), step, reach)
    }

    /// [`CollisionChecker::free_mask_swept`] of the configurations along `a -> b` at `ts` ([`Configs::Along`]).
    pub fn free_mask_swept_along(&self, a: &[f64], b: &[f64], ts: &[f64], step: &[f64], reach: f64) -> u32 {
        let ts = &ts[..ts.len().min(MAX_LANES)];
        self.free_mask_swept_configs(a.len(), Configs::Along { a, b, ts }, step, reach)
    }

    /// The swept check of either form of configurations (nothing proved for a step or reach that is not
    /// finite and non-negative).
    fn free_mask_swept_configs(&self, dof: usize, qs: Configs<'_>, step: &[f64], reach: f64) -> u32 {
        if step.len() < dof.min(MAX_DOF) || reach.is_nan() || reach < 0.0 || step.iter().any(|s| !s.is_finite()) {
            return 0;
        }
        self.free_mask_dispatch::<false>(dof, qs, Some(Sweep { step, reach }))
    }

    /// With `FIRST`, the batch stops at its first contact: the mask is then only right as "all free or not".
    /// (A constant, so that the plain check pays nothing for it.)
    fn free_mask_dispatch<const FIRST: bool>(&self, dof: usize, qs: Configs<'_>, sweep: Option<Sweep<'_>>) -> u32 {
        let n = qs.count(dof).min(MAX_LANES);
        match self.simd {
            // SAFETY: `Simd::Avx512` is only chosen where the CPU has AVX-512 F and DQ, AVX and POPCNT.
            #[cfg(target_arch = "x86_64")]
            #[allow(unsafe_code)]
            Simd::Avx512 if n > 8 => unsafe { self.free_mask_avx512::<FIRST>(dof, qs, sweep) },
            // SAFETY: `Simd::Avx` and `Simd::Avx512` are only chosen where the CPU has AVX and POPCNT.
            #[cfg(target_arch = "x86_64")]
            #[allow(unsafe_code)]
            Simd::Avx | Simd::Avx512 => unsafe { self.free_mask_avx::<FIRST>(dof, qs, sweep) },
            _ => self.free_mask_chunks::<f32x8, FIRST>(dof, qs, sweep),
        }
    }

    /// [`CollisionChecker::free_mask_chunks`] on 256-bit AVX lanes.
    ///
    /// # Safety
    /// The CPU must have AVX and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,popcnt")]
    #[allow(unsafe_code)]
    unsafe fn free_mask_avx<const FIRST: bool>(&self, dof: usize, qs: Configs<'_>, sweep: Option<Sweep<'_>>) -> u32 {
        self.free_mask_chunks::<super::avx::Avx, FIRST>(dof, qs, sweep)
    }

    /// [`CollisionChecker::free_mask_chunks`] on sixteen AVX-512 lanes.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ, AVX and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx,popcnt")]
    #[allow(unsafe_code)]
    unsafe fn free_mask_avx512<const FIRST: bool>(&self, dof: usize, qs: Configs<'_>, sweep: Option<Sweep<'_>>) -> u32 {
        self.free_mask_chunks::<super::avx512::Avx512, FIRST>(dof, qs, sweep)
    }

    /// Up to [`MAX_LANES`] configurations, [`Lane::N`] to a kernel call ([`CollisionChecker::free_mask_lanes`]);
    /// with `FIRST`, none after a call that found a contact.
    #[inline(always)]
    fn free_mask_chunks<F: Scratched, const FIRST: bool>(
        &self,
        dof: usize,
        qs: Configs<'_>,
        sweep: Option<Sweep<'_>>,
    ) -> u32 {
        let n = qs.count(dof).min(MAX_LANES);
        let mut mask = 0;
        let mut at = 0;
        while at < n {
            let k = (n - at).min(F::N);
            let m = self.free_mask_lanes::<F, FIRST>(dof, qs.range(dof, at, k), sweep);
            mask |= m << at;
            if FIRST && m != (1 << k) - 1 {
                break;
            }
            at += k;
        }
        mask
    }

    /// [`CollisionChecker::free_mask`] (or, with a sweep, [`CollisionChecker::free_mask_swept`]) on lanes of
    /// type `F`; with `FIRST`, only until the first contact.
    #[inline(always)]
    fn free_mask_lanes<F: Scratched, const FIRST: bool>(
        &self,
        dof: usize,
        qs: Configs<'_>,
        sweep: Option<Sweep<'_>>,
    ) -> u32 {
        let Some(loaded) = Loaded::<F>::from_configs(dof, qs, F::N) else { return 0 };
        let live = loaded.live();
        // The lanes still to check: none after a contact when stopping at the first.
        let open_of = |hit: u32| if FIRST && hit != 0 { 0 } else { live & !hit };
        let Loaded { count: n, joints: dof, q8 } = loaded;
        self.add_configurations(n as u64);
        let r = &self.robot;
        // Frames and centres live in the checker between calls: as stack arrays their 20 KB would be filled
        // on every call.
        let nl = r.links.len().min(MAX_LINKS);
        let mut scratch = self.lane_scratch::<F>(dof);
        let LaneScratch { frames, centers, spheres, rates, omega, moment, margins, .. } = &mut *scratch;
        r.joint_frames_x8(&q8[..dof], frames);
        // Each link's bounding-sphere centre, once for the obstacles and every pair it is in, placed by its
        // carrier frame (no link frame is computed).
        let root = X8::splat(&Xf::IDENTITY);
        r.link_centers_x8(frames, &root, &mut centers[..nl]);
        // With a sweep, each link's margin grows by how far it moves (lanes; the plain check fills none).
        let bounds =
            sweep.map(|sw| SweepBounds::new(&sw, &frames[..dof], |i| r.origins[i].sign, &r.lever_arms, omega, moment));
        if let Some(sb) = &bounds {
            margins.clear();
            margins.resize(nl, F::splat(self.margin));
            sb.add_link_motions(r, self.margin, &frames[..dof], &centers[..nl], rates, margins);
        }
        let mut hit = 0u32;
        // The lanes still open (`open_of(hit)`) and how many, kept as `hit` changes rather than found again for
        // every test.
        let (mut open, mut open_lanes) = (live, live.count_ones() as u64);
        let mut tests = 0u64;
        let mut sc = LinkSpheres::new(spheres, r);
        'links: for k in (0..nl).rev() {
            let l = &r.links[k];
            if l.joint.is_none() && !l.attached {
                continue;
            }
            let m8 = if bounds.is_some() { margins[k] } else { F::splat(self.margin) };
            let bc = centers[k];
            let br = F::splat(l.bound_r) + m8;
            for &oi in self.reachable.of(k) {
                let o = &self.env.obstacles[oi as usize];
                if open == 0 {
                    break 'links;
                }
                tests += open_lanes;
                let reach = br + F::splat(o.bound);
                let near = not_gt(bc.sub(V3::splat(o.center)).length_squared(), reach * reach) & open;
                if near == 0 {
                    continue;
                }
                let mask = near & overlaps(o, bc, br);
                if mask == 0 {
                    continue;
                }
                let f = r.carrier(k, frames, &root);
                sc.link(r, k, |c| f.apply_const(c));
                for si in l.first..l.first + l.count {
                    let s = &r.spheres[si];
                    let c = sc.get(si);
                    let sr = F::splat(s.r) + m8;
                    let reach = sr + F::splat(o.bound);
                    let todo = mask & !hit;
                    tests += todo.count_ones() as u64;
                    let h = le(c.sub(V3::splat(o.center)).length_squared(), reach * reach) & todo;
                    if h != 0 {
                        hit |= h & overlaps(o, c, sr);
                        open = open_of(hit);
                        open_lanes = open.count_ones() as u64;
                        if mask & open == 0 {
                            break;
                        }
                    }
                }
            }
        }
        if self.self_collision {
            let two_margins = 2.0 * self.margin;
            let mut cells = LaneCells::default();
            for (i, &(a, b)) in r.self_pairs.iter().enumerate() {
                if open == 0 {
                    break;
                }
                let (a, b) = (a as usize, b as usize);
                let (la, lb) = (&r.links[a], &r.links[b]);
                let (ca, cb) = (centers[a], centers[b]);
                let d2 = ca.sub(cb).length_squared();
                tests += open_lanes;
                let bound_rs = F::splat(la.bound_r) + F::splat(lb.bound_r);
                let two_m = match &bounds {
                    Some(sb) => {
                        // Neither link moves farther than its own swept margin says, so the gap closes by at
                        // most their sum: a pair apart by that needs no pair bound.
                        let loose = margins[a] + margins[b];
                        let rr = bound_rs + loose;
                        if not_gt(d2, rr * rr) & open == 0 {
                            continue;
                        }
                        let pair = F::splat(two_margins) + sb.pair_motion(r, self.margin, &centers[..nl], rates, a, b);
                        pair.fast_min(loose)
                    }
                    None => F::splat(two_margins),
                };
                let rr = bound_rs + two_m;
                let mut mask = not_gt(d2, rr * rr) & open;
                // The pair's gap table (a lookup on two joints; lanes without a bound hold minus infinity).
                if mask != 0
                    && let Some((bounds, _)) = r.pair_tables.lower_bounds(i, &q8[..dof], r.opening, mask, &mut cells)
                {
                    mask &= !bounds.simd_gt(two_m).to_bitmask();
                }
                if mask == 0 {
                    continue;
                }
                let rb = F::splat(lb.bound_r);
                let (fa, fb) = (r.carrier(a, frames, &root), r.carrier(b, frames, &root));
                sc.link(r, a, |c| fa.apply_const(c));
                sc.link(r, b, |c| fb.apply_const(c));
                for ia in la.first..la.first + la.count {
                    let sa = &r.spheres[ia];
                    let pa = sc.get(ia);
                    let ra = F::splat(sa.r) + rb + two_m;
                    let ma = not_gt(pa.sub(cb).length_squared(), ra * ra) & mask & open;
                    if ma == 0 {
                        continue;
                    }
                    let sra = F::splat(sa.r);
                    for ib in lb.first..lb.first + lb.count {
                        let sb = &r.spheres[ib];
                        let todo = ma & open;
                        if todo == 0 {
                            break;
                        }
                        tests += todo.count_ones() as u64;
                        let pb = sc.get(ib);
                        let rs = sra + F::splat(sb.r) + two_m;
                        let h = le(pa.sub(pb).length_squared(), rs * rs) & todo;
                        if h != 0 {
                            hit |= h;
                            open = open_of(hit);
                            open_lanes = open.count_ones() as u64;
                        }
                    }
                }
            }
        }
        self.add_tests(tests);
        live & !hit
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::collision::geometry::Vec3A;
    use crate::collision::{Environment, Obstacle, Shape};
    use crate::motion::JointSpace;
    use crate::robot::RobotModel;

    /// The Panda with a chassis and a box in its hand among twelve random boxes, cylinders and balls.
    pub(crate) fn cluttered(seed: u64) -> CollisionChecker {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let chassis = crate::math::Iso::from_xyz_rpy([0.0, 0.0, -0.2], [0.0, 0.0, 0.0]);
        let mut g = RobotGeometry::new(&model, 0.04, Some((chassis, [0.6, 0.5, 0.3]))).unwrap();
        let hand = g.links.iter().find(|l| l.name == "panda_hand").map(|l| l.name.clone()).unwrap();
        let grasp = crate::math::Iso::from_xyz_rpy([0.0, 0.0, 0.12], [0.0, 0.0, 0.3]);
        g.attach_box("box", &hand, &grasp, [0.08, 0.05, 0.1]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut env = Environment::default();
        for i in 0..12 {
            let r = rng.random_range(-3.0..3.0f64);
            let pose = crate::math::Iso::from_xyz_rpy(
                [rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(-0.2..1.2)],
                [r, 0.5 * r, -r],
            );
            let xf = Xf::from_iso(&pose);
            let shape = match i % 3 {
                0 => Shape::Box {
                    half: Vec3A::new(
                        rng.random_range(0.02..0.3),
                        rng.random_range(0.02..0.3),
                        rng.random_range(0.01..0.2),
                    ),
                },
                1 => Shape::Cylinder { radius: rng.random_range(0.02..0.15), half_length: rng.random_range(0.05..0.4) },
                _ => Shape::Ball { radius: rng.random_range(0.02..0.2) },
            };
            env.push(format!("o{i}"), Obstacle::new(shape, xf));
        }
        // Upright ones (turned about z alone, the rest of the rotation exactly 0 and 1, as MotionBenchMaker's):
        // the batched checks' shorter products.
        for i in 0..4 {
            let (s, c) = rng.random_range(-3.0..3.0f32).sin_cos();
            let r = crate::collision::geometry::Mat3A::from_cols(
                Vec3A::new(c, s, 0.0),
                Vec3A::new(-s, c, 0.0),
                Vec3A::new(0.0, 0.0, 1.0),
            );
            let t = Vec3A::new(rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(-0.2..1.2));
            let shape = if i % 2 == 0 {
                Shape::Box { half: Vec3A::new(rng.random_range(0.02..0.3), rng.random_range(0.02..0.3), 0.05) }
            } else {
                Shape::Cylinder { radius: rng.random_range(0.02..0.1), half_length: rng.random_range(0.05..0.3) }
            };
            let o = Obstacle::new(shape, Xf { r, t });
            assert!(o.upright);
            env.push(format!("upright {i}"), o);
        }
        CollisionChecker::new(g, env, 0.01)
    }

    /// The lane types this CPU runs (the build's own, and AVX and AVX-512 where the CPU has them).
    pub(in crate::collision) fn lane_types() -> Vec<Simd> {
        use clap::ValueEnum;
        Simd::value_variants().iter().copied().filter(|s| s.available()).collect()
    }

    /// The checker runs its batches on AVX-512 or AVX where the CPU has them and the build does not already use
    /// AVX.
    #[test]
    fn avx_lanes_are_chosen_where_the_cpu_has_them() {
        let c = cluttered(0);
        #[cfg(target_arch = "x86_64")]
        let expected = if cfg!(target_feature = "avx") || !std::arch::is_x86_feature_detected!("avx") {
            Simd::Build
        } else if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
            Simd::Avx512
        } else {
            Simd::Avx
        };
        #[cfg(not(target_arch = "x86_64"))]
        let expected = Simd::Build;
        assert_eq!(c.simd(), expected);
        let mut c = c;
        assert!(c.set_simd(Simd::Build));
        assert_eq!(c.simd(), Simd::Build);
    }

    /// Every lane's answer is the scalar check's, on each lane type, over random cluttered scenes, random
    /// configurations (free ones and colliding ones, with and without self-collision) and batches of every
    /// size, and the sphere centres the lanes compute are the scalar ones bit for bit.
    #[test]
    fn batches_answer_as_the_scalar_check_bit_for_bit() {
        let (mut free, mut blocked) = (0, 0);
        for (seed, simd) in (0..12).flat_map(|s| lane_types().into_iter().map(move |l| (s, l))) {
            let mut c = cluttered(seed);
            assert!(c.set_simd(simd));
            c.self_collision = seed % 4 != 3;
            let space = JointSpace::new(&c.robot.limits);
            let dof = c.robot.dof();
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            for round in 0..300 {
                let n = 1 + round % MAX_LANES;
                let mut qs = vec![0.0; n * dof];
                for q in qs.chunks_mut(dof) {
                    space.sample(&mut rng, q);
                }
                let mask = c.free_mask(dof, &qs);
                for (i, q) in qs.chunks(dof).enumerate() {
                    let scalar = c.is_free(q);
                    assert_eq!(mask >> i & 1 == 1, scalar, "{simd:?}, seed {seed}, round {round}, lane {i}");
                    if scalar { free += 1 } else { blocked += 1 }
                }
                assert_eq!(mask >> n, 0, "a lane past the batch is reported");
            }
        }
        assert!(free > 2000 && blocked > 2000, "{free} free, {blocked} blocked: both kinds tested");
    }

    /// Cluttered scene `seed` checked on lanes `simd`, its joint space and dof, and a generator seeded `rng`.
    fn scene_on(seed: u64, simd: Simd, rng: u64) -> (CollisionChecker, JointSpace, usize, ChaCha8Rng) {
        let mut c = cluttered(seed);
        assert!(c.set_simd(simd));
        let space = JointSpace::new(&c.robot.limits);
        let dof = c.robot.dof();
        (c, space, dof, ChaCha8Rng::seed_from_u64(rng))
    }

    /// Configurations given as parameters along an edge (placed on the lanes) answer as the same
    /// configurations listed (placed by `JointSpace::interpolate`, and `b` itself at 1), plain and swept, on
    /// every lane type and batch size.
    #[test]
    fn configurations_along_an_edge_answer_as_listed() {
        let (mut all, mut not_all, mut swept_some) = (0, 0, 0);
        for (seed, simd) in (0..6).flat_map(|s| lane_types().into_iter().map(move |l| (s, l))) {
            let (c, space, dof, mut rng) = scene_on(seed, simd, 300 + seed);
            let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
            for round in 0..200 {
                space.sample(&mut rng, &mut a);
                space.sample(&mut rng, &mut b);
                let n = 1 + round % MAX_LANES;
                let ts: Vec<f64> =
                    (0..n).map(|i| if i == round % 5 { 1.0 } else { rng.random_range(0.0..1.0) }).collect();
                let qs = crate::motion::configurations_along(&a, &b, &ts);
                // The lanes hold the listed configurations' f32 values, bit for bit.
                let along = Loaded::<f32x8>::from_configs(dof, Configs::Along { a: &a, b: &b, ts: &ts }, 8).unwrap();
                let listed = Loaded::<f32x8>::new(dof, &qs, 8).unwrap();
                for j in 0..dof {
                    let bits = |l: &Loaded<f32x8>| l.q8[j].to_array().map(f32::to_bits);
                    assert_eq!(bits(&along), bits(&listed), "joint {j}, round {round}");
                }
                let free = c.all_free_along(&a, &b, &ts);
                assert_eq!(free, c.all_free(dof, &qs), "{simd:?}, seed {seed}, round {round}");
                if free {
                    all += 1
                } else {
                    not_all += 1
                }
                let step: Vec<f64> = a.iter().zip(&b).map(|(x, y)| y - x).collect();
                let reach = rng.random_range(0.0..0.05);
                let mask = c.free_mask_swept_along(&a, &b, &ts, &step, reach);
                assert_eq!(mask, c.free_mask_swept(dof, &qs, &step, reach), "{simd:?}, seed {seed}, round {round}");
                if mask != 0 && mask != (1 << n) - 1 {
                    swept_some += 1;
                }
            }
        }
        assert!(all > 50 && not_all > 50 && swept_some > 50, "{all} all free, {not_all} not, {swept_some} mixed");
    }

    #[test]
    fn batched_forward_kinematics_is_the_scalar_one_bit_for_bit() {
        let c = cluttered(0);
        let (r, dof) = (&c.robot, c.robot.dof());
        let space = JointSpace::new(&r.limits);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100 {
            let mut qs = vec![[0f32; 8]; dof];
            let mut q = vec![0.0; dof];
            for lane in 0..8 {
                space.sample(&mut rng, &mut q);
                for j in 0..dof {
                    qs[j][lane] = q[j] as f32;
                }
            }
            let q8: Vec<f32x8> = qs.iter().map(|l| f32x8::from_array(*l)).collect();
            let mut f8 = vec![X8::splat(&Xf::IDENTITY); dof];
            r.joint_frames_x8(&q8, &mut f8);
            for lane in 0..8 {
                let ql: Vec<f32> = qs.iter().map(|l| l[lane]).collect();
                let mut f = vec![Xf::IDENTITY; dof];
                r.joint_frames(&ql, &mut f);
                for k in 0..r.links.len() {
                    let (s, v) = (r.link_frame(k, &f), r.link_frame_x8(k, &f8));
                    for sp in &r.spheres[r.links[k].first..r.links[k].first + r.links[k].count] {
                        let (a, b) = (s.apply(sp.c), v.apply_const(sp.c).lane(lane));
                        assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "link {k}");
                    }
                }
            }
        }
    }

    /// `all_free` says what `free_mask` says of the whole batch, stopping at the first contact: on batches
    /// with one, it runs fewer primitive tests.
    #[test]
    fn stopping_at_the_first_contact_answers_all_or_not_with_fewer_tests() {
        let (mut all, mut some) = (0, 0);
        for (seed, simd) in (0..6).flat_map(|s| lane_types().into_iter().map(move |l| (s, l))) {
            let (c, space, dof, mut rng) = scene_on(seed, simd, 300 + seed);
            let (mut full_tests, mut first_tests) = (0, 0);
            for round in 0..300 {
                let n = 1 + round % MAX_LANES;
                let mut qs = vec![0.0; n * dof];
                // Neighbours along an edge, as the validator checks them.
                let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
                space.sample(&mut rng, &mut a);
                space.sample(&mut rng, &mut b);
                for (i, q) in qs.chunks_mut(dof).enumerate() {
                    JointSpace::interpolate(&a, &b, (i as f64 + 0.5) / 8.0 * 0.3, q);
                }
                let t0 = c.counts().primitive_tests;
                let mask = c.free_mask(dof, &qs);
                let t1 = c.counts().primitive_tests;
                let every = c.all_free(dof, &qs);
                let t2 = c.counts().primitive_tests;
                assert_eq!(every, mask == (1 << n) - 1, "{simd:?}, seed {seed}, round {round}");
                assert!(t2 - t1 <= t1 - t0, "never more tests");
                if every {
                    all += 1
                } else {
                    some += 1
                }
                if !every {
                    full_tests += t1 - t0;
                    first_tests += t2 - t1;
                }
            }
            assert!(
                first_tests < full_tests,
                "{simd:?}, seed {seed}: {first_tests} tests, not fewer than {full_tests}"
            );
        }
        assert!(all > 100 && some > 100, "{all} all free, {some} not: both kinds tested");
    }

    #[test]
    fn an_empty_batch_is_answered_without_looking() {
        let c = cluttered(1);
        assert_eq!(c.free_mask(7, &[]), 0);
        assert_eq!(c.free_mask(0, &[0.0; 7]), 0);
        assert!(c.all_free(7, &[]), "nothing to check: all of it free");
        assert_eq!(c.counts().configurations, 0);
    }
}
