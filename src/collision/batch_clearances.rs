//! Clearances for up to eight configurations at once, one per SIMD lane (sixteen as two such batches): the
//! conservative-advancement clearances of [`CollisionChecker::link_clearances`] (per-link obstacle
//! clearances, close self-collision pairs, lever arms, bounding spheres and joint axes), with each lane
//! repeating the scalar computation's arithmetic and its order of comparisons, so that every lane's
//! [`Clearances`] is the scalar one bit for bit (tested). A lane's test runs only while that lane needs it; the
//! lanes are computed together while any does.

use std::ops::Sub;

use wide::f32x8;

use super::batch::{LaneScratch, Loaded, Scratched};
use super::checker::{Clearances, ClosePair, CollisionChecker, MAX_LINKS, Simd};
use super::geometry::{Obstacle, Shape, Xf};
use super::lanes::{Lane, MAX_LANES, V3, X8, bits, each_lane, set};
use super::pair_table::LaneCells;
use super::robot::{LinkSpheres, RobotGeometry};

/// Where the scalar clearance switches from a link's bound to its spheres (m); see `link_clearances`.
const REFINE: f32 = 0.03;

#[inline(always)]
fn splat<F: Lane>(v: f32) -> F {
    F::splat(v)
}

/// [`Obstacle::distance`] in every lane.
#[inline(always)]
fn distance<F: Lane>(o: &Obstacle, c: V3<F>) -> F {
    match o.shape {
        Shape::Ball { radius } => c.sub(V3::splat(o.center)).length() - splat(radius),
        Shape::Box { half } => {
            let q = o.in_frame(c).abs().sub(V3::splat(half));
            let out = q.max(V3::zero()).length();
            // The largest component (exact: a maximum of numbers does not round).
            let inside = q.x.fast_max(q.y).fast_max(q.z);
            out.simd_gt(F::zero()).select(out, inside)
        }
        Shape::Cylinder { radius, half_length } => {
            let p = o.in_frame(c);
            let dr = (p.x * p.x + p.y * p.y).sqrt() - splat(radius);
            let dz = p.z.abs() - splat(half_length);
            let (er, ez) = (dr.fast_max(F::zero()), dz.fast_max(F::zero()));
            let outside = dr.simd_gt(F::zero()) | dz.simd_gt(F::zero());
            outside.select((er * er + ez * ez).sqrt(), dr.fast_max(dz))
        }
    }
}

/// The smallest gap between link `k`'s spheres (placed in `sc`) and a ball of radius `pad` at `c`, in every lane
/// (a function, not a closure, so that it is compiled with the lanes' target features where it is inlined).
#[inline(always)]
fn spheres_to_bound<F: Lane>(r: &RobotGeometry, sc: &LinkSpheres<'_, V3<F>>, k: usize, c: V3<F>, pad: f32) -> F {
    let l = &r.links[k];
    let mut gap = splat::<F>(f32::INFINITY);
    for i in l.first..l.first + l.count {
        gap = gap.fast_min(sc.get(i).sub(c).length() - splat(r.spheres[i].r) - splat(pad));
    }
    gap
}

impl CollisionChecker {
    /// [`CollisionChecker::link_clearances`] for up to sixteen ([`MAX_LANES`]) configurations (`qs`: one after
    /// another, `dof` values each), into `outs[i]` for configuration `i`, each as the scalar call writes it.
    /// Returns the configurations whose clearances are all positive (bit `i`). Configurations past the
    /// sixteenth, or past `outs`, are not looked at. Eight lanes at a time on every lane type (on AVX-512, as on
    /// AVX: these batches are of eight).
    pub fn link_clearances_batch(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        match self.simd {
            // SAFETY: `Simd::Avx` and `Simd::Avx512` are only chosen where the CPU has AVX and POPCNT.
            #[cfg(target_arch = "x86_64")]
            #[allow(unsafe_code)]
            Simd::Avx | Simd::Avx512 => unsafe { self.link_clearances_avx(dof, qs, cap, outs) },
            _ => self.link_clearances_chunks::<f32x8>(dof, qs, cap, outs),
        }
    }

    /// [`CollisionChecker::link_clearances_chunks`] on 256-bit AVX lanes.
    ///
    /// # Safety
    /// The CPU must have AVX and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,popcnt")]
    #[allow(unsafe_code)]
    unsafe fn link_clearances_avx(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        self.link_clearances_chunks::<super::avx::Avx>(dof, qs, cap, outs)
    }

    /// Up to [`MAX_LANES`] configurations, [`Lane::N`] to a call of
    /// [`CollisionChecker::link_clearances_lanes`].
    #[inline(always)]
    fn link_clearances_chunks<F: Scratched>(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        let n = qs.len().checked_div(dof).unwrap_or(0).min(outs.len()).min(MAX_LANES);
        let mut mask = 0;
        let mut at = 0;
        while at < n {
            let k = (n - at).min(F::N);
            mask |=
                self.link_clearances_lanes::<F>(dof, &qs[at * dof..(at + k) * dof], cap, &mut outs[at..at + k]) << at;
            at += k;
        }
        mask
    }

    /// [`CollisionChecker::link_clearances_batch`] on lanes of type `F`.
    #[inline(always)]
    fn link_clearances_lanes<F: Scratched>(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        let Some(loaded) = Loaded::<F>::new(dof, qs, outs.len()) else { return 0 };
        let live = loaded.live();
        let Loaded { count, joints: n, q8 } = loaded;
        self.add_configurations(count as u64);
        let r = &self.robot;
        let m = self.margin;
        let nl = r.links.len().min(MAX_LINKS);
        let mut scratch = self.lane_scratch::<F>(n);
        let LaneScratch { frames, centers, spheres, .. } = &mut *scratch;
        r.joint_frames_x8(&q8[..n], frames);
        // Spheres are placed by their links' carrier frames (the identity for links on no joint).
        let root = X8::splat(&Xf::IDENTITY);
        let outs = &mut outs[..count];
        for out in outs.iter_mut() {
            out.reset(nl, n, cap);
        }
        for i in 0..n {
            let (z, t) = (frames[i].cols[2].scale(splat::<F>(r.origins[i].sign)), frames[i].t);
            for (lane, out) in outs.iter_mut().enumerate() {
                out.axes[i] = (z.lane(lane), t.lane(lane));
            }
        }
        for k in 0..nl {
            let l = &r.links[k];
            centers[k] = r.carrier(k, frames, &root).apply_const(l.bound_carried);
            let moved_by = r.moved_by(k, n);
            for (lane, out) in outs.iter_mut().enumerate() {
                out.moved_by[k] = moved_by as u8;
                out.centers[k] = centers[k].lane(lane);
                out.radii[k] = l.bound_r + m;
            }
            for i in 0..moved_by {
                // Distance from the bound's centre to joint i's axis, plus the bound.
                let lever = (frames[i].axis_distance(centers[k]) + splat(l.bound_r) + splat(m)).to_array();
                for (lane, out) in outs.iter_mut().enumerate() {
                    out.lever[k * n + i] = lever[lane];
                }
            }
        }
        let mut sc = LinkSpheres::new(spheres, r);
        let mut clear = [splat::<F>(cap); MAX_LINKS];
        // Lanes with no contact found yet (a contact ends a lane's work, as it ends the scalar call).
        let mut free = live;
        for k in 0..nl {
            let l = &r.links[k];
            if l.joint.is_none() && !l.attached {
                continue;
            }
            let (br, bm) = (splat::<F>(l.bound_r), splat::<F>(m));
            for o in &self.env.obstacles {
                if free == 0 {
                    break;
                }
                let best = clear[k];
                let reach = best + splat(o.bound) + br + bm;
                let mut todo =
                    free & !bits(centers[k].sub(V3::splat(o.center)).length_squared().simd_ge(reach * reach));
                if todo == 0 {
                    continue;
                }
                let d = distance(o, centers[k]) - br - bm;
                todo &= !bits(d.simd_ge(best));
                if todo == 0 {
                    continue;
                }
                let coarse = todo & bits(d.simd_gt(splat(REFINE)));
                clear[k] = set(coarse, d, clear[k]);
                let mut open = todo & !coarse;
                if open == 0 {
                    continue;
                }
                sc.link(r, k, |c| r.carrier(k, frames, &root).apply_const(c));
                for si in l.first..l.first + l.count {
                    let ds = distance(o, sc.get(si)) - splat(r.spheres[si].r) - bm;
                    let lower = open & bits(ds.simd_lt(clear[k]));
                    clear[k] = set(lower, ds, clear[k]);
                    let contact = lower & bits(ds.simd_le(F::zero()));
                    free &= !contact;
                    open &= !contact;
                    if open == 0 {
                        break;
                    }
                }
            }
        }
        let mut clear_by_lane = [[0f32; MAX_LANES]; MAX_LINKS];
        for (by_lane, c) in clear_by_lane.iter_mut().zip(&clear[..nl]) {
            *by_lane = c.to_array();
        }
        for (lane, out) in outs.iter_mut().enumerate() {
            for (c, v) in out.clear.iter_mut().zip(&clear_by_lane) {
                *c = v[lane];
            }
        }
        if self.self_collision {
            let two_m = 2.0 * m;
            let mut cells = LaneCells::default();
            for (pi, &(a, b)) in r.self_pairs.iter().enumerate() {
                if free == 0 {
                    break;
                }
                let (a, b) = (a as usize, b as usize);
                let (la, lb) = (&r.links[a], &r.links[b]);
                let (ra, rb) = (splat::<F>(la.bound_r), splat::<F>(lb.bound_r));
                // While each link moves less than its clearance, a gap of at least their sum cannot close.
                let far = clear[a] + clear[b];
                let reach = far + ra + rb + splat(two_m);
                let d2 = centers[a].sub(centers[b]).length_squared();
                let mut todo = free & !bits(d2.simd_ge(reach * reach));
                if todo == 0 {
                    continue;
                }
                let mut best = (d2.sqrt() - ra - rb - splat(two_m)).to_array();
                let fars = far.to_array();
                if let Some((bounds, have)) = r.pair_tables.lower_bounds(pi, &q8[..n], r.opening, todo, &mut cells) {
                    let bounds = bounds.to_array();
                    for lane in each_lane(have) {
                        best[lane] = best[lane].max(bounds[lane] - two_m);
                        if best[lane] >= fars[lane] {
                            todo &= !(1 << lane);
                        }
                    }
                }
                if todo == 0 {
                    continue;
                }
                let mut best = F::from_array(best);
                let close = todo & bits(best.simd_le(splat(2.0 * REFINE)));
                if close != 0 {
                    // Each link's spheres against the other's bound.
                    sc.link(r, a, |c| r.carrier(a, frames, &root).apply_const(c));
                    sc.link(r, b, |c| r.carrier(b, frames, &root).apply_const(c));
                    let (ga, gb) = (
                        spheres_to_bound(r, &sc, a, centers[b], lb.bound_r + two_m),
                        spheres_to_bound(r, &sc, b, centers[a], la.bound_r + two_m),
                    );
                    best = set(close, best.fast_max(ga.fast_max(gb)), best);
                    let tight = close & bits(best.simd_le(splat(REFINE)));
                    if tight != 0 {
                        // Every sphere pair, squared before any square root.
                        let mut b2 = set(tight, far, best);
                        for ia in la.first..la.first + la.count {
                            let (p, sra) = (sc.get(ia), splat::<F>(r.spheres[ia].r));
                            for ib in lb.first..lb.first + lb.count {
                                let (o, srb) = (sc.get(ib), splat::<F>(r.spheres[ib].r));
                                let reach = b2 + sra + srb + splat(two_m);
                                let d2 = p.sub(o).length_squared();
                                let skip = bits(reach.simd_gt(F::zero())) & bits(d2.simd_ge(reach * reach));
                                let update = tight & !skip;
                                if update != 0 {
                                    b2 = set(update, b2.fast_min(d2.sqrt() - sra - srb - splat(two_m)), b2);
                                }
                            }
                        }
                        best = set(tight, b2, best);
                    }
                    let contact = close & bits(best.simd_le(F::zero()));
                    free &= !contact;
                    todo &= !contact;
                }
                let gaps = best.to_array();
                for lane in each_lane(todo & bits(best.simd_lt(far))) {
                    let gap = gaps[lane];
                    outs[lane].pairs.push(ClosePair { index: pi as u16, a: a as u16, b: b as u16, gap });
                }
            }
        }
        for (lane, out) in outs.iter_mut().enumerate() {
            out.free = free >> lane & 1 == 1;
        }
        free
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::collision::batch::tests::{cluttered, lane_types};
    use crate::motion::JointSpace;

    fn same(a: &Clearances, b: &Clearances) -> bool {
        let f = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let v3 = |v: &[crate::collision::Vec3A]| v.iter().map(|x| x.to_array().map(f32::to_bits)).collect::<Vec<_>>();
        let pairs = |c: &Clearances| c.pairs.iter().map(|p| (p.index, p.a, p.b, p.gap.to_bits())).collect::<Vec<_>>();
        let axes = |c: &Clearances| {
            c.axes
                .iter()
                .map(|(z, o)| (z.to_array().map(f32::to_bits), o.to_array().map(f32::to_bits)))
                .collect::<Vec<_>>()
        };
        a.free == b.free
            && a.links == b.links
            && a.dof == b.dof
            && f(&a.clear) == f(&b.clear)
            && f(&a.lever) == f(&b.lever)
            && a.moved_by == b.moved_by
            && pairs(a) == pairs(b)
            && v3(&a.centers) == v3(&b.centers)
            && f(&a.radii) == f(&b.radii)
            && axes(a) == axes(b)
    }

    /// Every lane's clearances are the scalar call's bit for bit (free lanes and lanes with a contact, close
    /// pairs included), over random cluttered scenes and rakes of configurations along random edges.
    #[test]
    fn batched_clearances_are_the_scalar_ones_bit_for_bit() {
        let (mut free, mut blocked, mut with_pairs) = (0, 0, 0);
        for (seed, simd) in (0..8).flat_map(|s| lane_types().into_iter().map(move |l| (s, l))) {
            let mut c = cluttered(seed);
            assert!(c.set_simd(simd));
            c.self_collision = seed % 4 != 3;
            let space = JointSpace::new(&c.robot.limits);
            let dof = c.robot.dof();
            let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
            let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
            let mut outs = vec![Clearances::default(); MAX_LANES];
            let mut scalar = Clearances::default();
            for round in 0..150 {
                let count = 1 + round % MAX_LANES;
                space.sample(&mut rng, &mut a);
                space.sample(&mut rng, &mut b);
                let len = rng.random_range(0.05..1.5) / JointSpace::distance(&a, &b).max(1e-9);
                let mut qs = vec![0.0; count * dof];
                for (i, q) in qs.chunks_mut(dof).enumerate() {
                    JointSpace::interpolate(&a, &b, len.min(1.0) * i as f64 / MAX_LANES as f64, q);
                }
                let cap = if round % 3 == 0 { 0.2 } else { 0.1 };
                let mask = c.link_clearances_batch(dof, &qs, cap, &mut outs);
                for (i, q) in qs.chunks(dof).enumerate() {
                    let f = c.link_clearances(q, cap, &mut scalar);
                    assert_eq!(mask >> i & 1 == 1, f, "{simd:?}, seed {seed}, round {round}, lane {i}");
                    assert!(
                        same(&outs[i], &scalar),
                        "{simd:?}, seed {seed}, round {round}, lane {i}:\n{:?}\n{:?}",
                        outs[i],
                        scalar
                    );
                    if f {
                        free += 1
                    } else {
                        blocked += 1
                    }
                    with_pairs += !scalar.pairs.is_empty() as usize;
                }
                assert_eq!(mask >> count, 0);
            }
        }
        assert!(
            free > 1000 && blocked > 300 && with_pairs > 300,
            "{free} free, {blocked} blocked, {with_pairs} with close pairs"
        );
    }
}
