//! The motion (edge) validator: whether a straight joint-space edge is collision-free, proved where the checker
//! gives clearances (by swept samples, batched checks of the robot inflated by how far each link can move
//! around them, halving their reach where gaps are left, and by two-sided conservative advancement for what is
//! left), sampled at fixed spacing where it does not.

use std::cell::{Cell, RefCell};
use std::hash::Hasher;

use rustc_hash::FxHashMap;

use super::{BATCH, JointSpace, ValidityChecker};
use crate::collision::Vec3A;
use crate::collision::checker::{Clearances, MAX_DOF};

/// Checks straight edges: proved free from clearances where the checker gives them (see
/// [`MotionValidator::edge_valid`]), otherwise sampled at a fixed resolution (joint-space length per check) in
/// bisection order, so that a collision in the middle of an edge is found early; where the checker bounds the
/// robot's lever arms, samples are also close enough that no point of the robot moves more than `max_step`
/// metres between two of them, so a thin obstacle cannot slip between samples. Counts edges and checks.
pub struct MotionValidator<'a> {
    pub validity: &'a dyn ValidityChecker,
    pub resolution: f64,
    /// Cartesian spacing of samples where no clearance is known (fixed-spacing mode, m).
    pub max_step: f64,
    edges: Cell<u64>,
    checks: Cell<u64>,
    ends: RefCell<EndCache>,
    scratch: Cell<Clearances>,
    reaches: Cell<Vec<Reach>>,
    pending: Cell<Vec<(f64, usize)>>,
    batch: Cell<Vec<Clearances>>,
    open: Cell<Vec<(f64, f64)>>,
    swept: Cell<SweptScratch>,
}

/// Swept samples' working sets, kept between edges: the samples, the intervals left (pairs of sample indices,
/// in order) and the next level's, and the samples to check.
#[derive(Default)]
struct SweptScratch {
    points: Vec<SweptPoint>,
    spans: Vec<(u32, u32)>,
    next_spans: Vec<(u32, u32)>,
    todo: Vec<u32>,
}

/// A swept sample: its position along the edge and how far it is certified to reach either way (both in
/// units of the last level's reach; 0: not certified).
#[derive(Clone, Copy, Debug)]
struct SweptPoint {
    at: u32,
    reach: u32,
}

/// What swept samples made of an edge.
enum Sweep {
    Proved,
    /// A sample is in collision.
    Collides,
    /// Parts are left to advance.
    Open,
}

/// Clearances of the edge ends a validator has seen, by a hash of the configuration's bits (with the
/// configuration, to tell collisions apart).
type EndCache = FxHashMap<u64, (Box<[f64]>, Clearances)>;

/// Default Cartesian sample spacing along edges (m).
pub const DEFAULT_MAX_STEP: f64 = 0.005;
/// Joint-space spacing (rad) of the boolean pre-checks: a 1 rad edge (RRT-Connect's range) and its end fill
/// one batch of eight. On the MotionBenchMaker set (`bench motion --simplify`, seed 0, quiet), 0.3 rad gave a
/// planning median of 87 us, 0.2 and 0.15 rad 76 to 78 us, 0.1 and 0.07 rad 82 to 85 us. With RRT-Connect's
/// lazy proofs (callgrind, 102 problems), 0.15 and 0.2 were the fewest instructions, 0.1 and 0.12 7 % more,
/// 0.25 12 % and 0.3 37 %; batches of sixteen pre-checks were no better.
const PRECHECK_SPACING: f64 = 0.15;

/// Clearances are computed up to this distance (m): farther obstacles do not limit a step.
const CLEARANCE_CAP: f32 = 0.1;
/// How many of a sample's reaches the next sample is placed on along an edge (2: if it reaches as far).
const STRIDE: f64 = 1.8;
/// A reach (edge parameter) beyond which a tighter bound is not worth computing: two such samples cover an
/// edge.
const ENOUGH: f64 = 0.5;
/// Samples a gap must need (at its ends' reaches) to get a batch of clearances instead of one sample.
const SPECULATE: f64 = 5.0;
/// Fewest samples checked as one batch (fewer are checked one by one).
const MIN_BATCH: usize = 4;
/// Most boolean samples in one batch (the pre-checks: a batch stops at its first contact, so the
/// bisection order's first eight go alone), and clearances speculated at once in an advanced gap. Eight
/// lanes are a batch on every lane type; a half-full batch of sixteen costs more.
const SMALL_BATCH: usize = 8;
/// Edge ends whose clearances a validator keeps.
const END_CACHE: usize = 8192;

/// The first level of swept samples ([`MotionValidator::swept_samples_valid`]) has the fewest intervals in which
/// no point moves more than twice this (m) by the joints' lever arms alone (the swept check's own bounds, from
/// each sample's axes, are smaller). On the MotionBenchMaker subset (callgrind, planning and simplification,
/// eight AVX lanes), 8, 12, 16, 20 and 24 cm were within 5 % of each other, 12 cm the fewest instructions. On
/// sixteen AVX-512 lanes, where a first level of up to sixteen samples is one kernel call, 8 cm planned faster
/// than 12 in the same runs (per-problem median ratio 0.977 to 0.999 over five paired runs on seeds 0 to 2;
/// 16 cm was 3 % slower, 6 and 10 cm no better than 8). Whether a grazing edge (within [`MIN_ADVANCE`] of an
/// obstacle) is proved depends on where the samples fall, so 5 of the 920 `bench motion --simplify` rows of
/// seeds 0 to 2 changed; both proofs are sound.
const INFLATE: f64 = 0.08;
/// Fewer samples than this (ends included) at the first level, or the edge is advanced: edges along which
/// some point may move more than about 15 m (`2 INFLATE INFLATED_SAMPLES`).
const INFLATED_SAMPLES: usize = 96;
/// How many times swept samples' reach is halved where intervals are left (3 to 6 were within 4 %).
const SWEPT_LEVELS: u32 = 4;
/// Swept samples an edge may take before what is left is advanced.
const SWEPT_CHECKS: usize = 192;

/// Closest approach (m) allowed inside an edge: a sample closer than this to an obstacle or itself is taken
/// for a contact. Only an edge's own ends may be closer (a contact goal): from those, this much motion is
/// allowed unproved.
pub const MIN_ADVANCE: f64 = 0.0005;

impl<'a> MotionValidator<'a> {
    pub fn new(validity: &'a dyn ValidityChecker, resolution: f64) -> Self {
        MotionValidator {
            validity,
            resolution,
            max_step: DEFAULT_MAX_STEP,
            edges: Cell::new(0),
            checks: Cell::new(0),
            ends: RefCell::new(FxHashMap::default()),
            scratch: Cell::new(Clearances::default()),
            reaches: Cell::new(Vec::new()),
            pending: Cell::new(Vec::new()),
            batch: Cell::new(Vec::new()),
            open: Cell::new(Vec::new()),
            swept: Cell::new(SweptScratch::default()),
        }
    }

    /// Number of segments an edge is checked in.
    pub fn segments(&self, a: &[f64], b: &[f64]) -> usize {
        let by_angle = (JointSpace::distance(a, b) / self.resolution).ceil();
        let by_motion = match self.validity.lever_arms() {
            Some(l) if self.max_step > 0.0 => {
                let d: f64 = a.iter().zip(b).zip(l).map(|((x, y), r)| (x - y).abs() * r).sum();
                (d / self.max_step).ceil()
            }
            _ => 0.0,
        };
        by_angle.max(by_motion) as usize
    }

    pub fn is_valid(&self, q: &[f64]) -> bool {
        self.checks.set(self.checks.get() + 1);
        self.validity.is_valid(q)
    }

    /// Whether the straight edge a -> b is valid (the endpoints are assumed checked).
    ///
    /// With a checker that gives clearances, the whole edge is proved free, not just its samples. First,
    /// boolean checks at the midpoint and a few more points (bisection order, `PRECHECK_SPACING` apart)
    /// reject most edges through obstacles. Then swept samples (`swept_samples_valid`): configurations checked
    /// with each link inflated by how far it can move within some distance of them along the edge, level by
    /// level, the distance halving where the last level left gaps; two neighbours whose distances meet prove
    /// the interval between them. What is left after `SWEPT_LEVELS` halvings (an end touching a contact, a
    /// link within millimetres of an obstacle) is proved by two-sided conservative advancement (`advance`,
    /// after Schwarzer, Saha and Latombe 2005): a sample with clearances keeps every link off the obstacles,
    /// and every close self-collision pair apart, for some distance along the edge either way, its *reach* (the
    /// smaller of a first-order bound, the joint changes times each point's distance to the joint axes, and a
    /// second-order one, the point's speed now plus a bound on its acceleration); an interval between two
    /// samples is proved when, for every link and pair, their reaches meet, and otherwise gets a sample in
    /// between. Edge ends keep their clearances (tree nodes start many edges). Where a clearance is under
    /// [`MIN_ADVANCE`] (an end touching a contact), that much motion is allowed. Without clearances, samples at
    /// the validator's spacing are checked in bisection order.
    pub fn edge_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.edges.set(self.edges.get() + 1);
        if a.len() <= MAX_DOF && self.validity.has_clearance() {
            return self.prechecks_valid(a, b, false) && self.edge_proved_advancing(a, b);
        }
        let n = self.segments(a, b);
        n <= 1 || self.samples_valid(a, b, n, bisection_order(n))
    }

    /// Whether `b` is valid and so is the edge a -> b (`a` assumed checked), as [`MotionValidator::is_valid`]
    /// and [`MotionValidator::edge_valid`] say. With clearances, `b` is checked in the pre-checks' first
    /// batch (a tree's new node and its edge: one batch instead of one check and a batch, or four checks).
    pub fn end_and_edge_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.end_and_edge_prechecked(a, b) && self.edge_proved(a, b)
    }

    /// Whether the configurations `a + i / n (b - a)` are valid for every `i` of `order`, checked in that
    /// order, [`SMALL_BATCH`] at a time where the validity checker batches (runs of fewer than [`MIN_BATCH`] one by
    /// one: a batch costs about that many single checks). `i = n` is `b` itself.
    fn samples_valid(&self, a: &[f64], b: &[f64], n: usize, order: impl Iterator<Item = usize>) -> bool {
        let dof = a.len();
        // Sample `i`'s parameter along the edge (1: `b` itself, as `JointSpace::along` places it).
        let param = |i: usize| if i == n { 1.0 } else { i as f64 / n as f64 };
        if dof > MAX_DOF {
            let mut q = vec![0.0; dof];
            return order.into_iter().all(|i| {
                JointSpace::along(a, b, param(i), &mut q);
                self.is_valid(&q)
            });
        }
        // Batches go to the checker as parameters along the edge (it computes the configurations on its
        // lanes); runs of fewer than MIN_BATCH are checked one by one.
        let mut q = [0.0; MAX_DOF];
        let mut flush = |ts: &[f64]| -> bool {
            if ts.len() < MIN_BATCH {
                return ts.iter().all(|&t| {
                    JointSpace::along(a, b, t, &mut q[..dof]);
                    self.is_valid(&q[..dof])
                });
            }
            self.checks.set(self.checks.get() + ts.len() as u64);
            self.validity.all_valid_along(a, b, ts)
        };
        let mut ts = [0.0; SMALL_BATCH];
        let mut k = 0;
        for i in order {
            ts[k] = param(i);
            k += 1;
            if k == SMALL_BATCH {
                if !flush(&ts[..k]) {
                    return false;
                }
                k = 0;
            }
        }
        k == 0 || flush(&ts[..k])
    }

    /// The first part of [`MotionValidator::end_and_edge_valid`], for planners that prove only the edges they
    /// return (RRT-Connect): with clearances, `b` and the boolean pre-checks along the edge
    /// (`PRECHECK_SPACING` apart), which reject most edges through obstacles; without, the whole check.
    /// [`MotionValidator::edge_proved`] is the rest: the two together say what `end_and_edge_valid` says.
    pub fn end_and_edge_prechecked(&self, a: &[f64], b: &[f64]) -> bool {
        if a.len() <= MAX_DOF && self.validity.has_clearance() {
            self.edges.set(self.edges.get() + 1);
            return self.prechecks_valid(a, b, true);
        }
        self.is_valid(b) && self.edge_valid(a, b)
    }

    /// The rest of [`MotionValidator::end_and_edge_valid`] after [`MotionValidator::end_and_edge_prechecked`]
    /// said yes: with clearances, the proof that the whole edge is free; without, nothing (true).
    pub fn edge_proved(&self, a: &[f64], b: &[f64]) -> bool {
        if a.len() <= MAX_DOF && self.validity.has_clearance() {
            return self.edge_proved_advancing(a, b);
        }
        true
    }

    /// Boolean checks first: the midpoint, then a few more interior points (bisection order) on edges longer
    /// than PRECHECK_SPACING * 2, one more level of bisection per doubling, so that edges through obstacles are
    /// mostly rejected before anything is proved; with `end`, `b` first.
    fn prechecks_valid(&self, a: &[f64], b: &[f64], end: bool) -> bool {
        let n = ((JointSpace::distance(a, b) / PRECHECK_SPACING) as usize + 1).next_power_of_two().clamp(2, 64);
        self.samples_valid(a, b, n, end.then_some(n).into_iter().chain(bisection_order(n)))
    }

    /// The proof that the edge a -> b is free (its ends valid): swept samples, then conservative advancement
    /// of what they leave.
    fn edge_proved_advancing(&self, a: &[f64], b: &[f64]) -> bool {
        let dof = a.len();
        let mut step = [0.0; MAX_DOF];
        for i in 0..dof {
            step[i] = b[i] - a[i];
        }
        let step = &step[..dof];
        let mut open = self.open.take();
        open.clear();
        let mut swept = self.swept.take();
        let answer = self.swept_samples_valid(a, b, step, &mut swept, &mut open);
        self.swept.replace(swept);
        let valid = match answer {
            Sweep::Proved => true,
            Sweep::Collides => false,
            Sweep::Open => open.iter().all(|&(t0, t1)| self.advance(a, b, step, t0, t1)),
        };
        self.open.replace(open);
        valid
    }

    /// Proves the part `t0..t1` of the edge a -> b (joint change `step`) free by two-sided conservative advancement (see
    /// [`MotionValidator::edge_valid`]). The edge's own ends (0 and 1) are assumed valid and may touch a
    /// contact; any other end of the part must be clear by [`MIN_ADVANCE`].
    fn advance(&self, a: &[f64], b: &[f64], step: &[f64], t0: f64, t1: f64) -> bool {
        let dof = a.len();
        let mut q = [0.0; MAX_DOF];
        let q = &mut q[..dof];
        let mut dq = [0.0; MAX_DOF];
        for (d, s) in dq.iter_mut().zip(step) {
            *d = s.abs();
        }
        let dq = &dq[..dof];
        let edge = Edge::new(step, dq, self.validity.lever_arms(), self.validity.self_pairs());
        let mut scratch = self.scratch.take();
        let mut reach = self.reaches.take();
        // Each certified sample t covers [t - back, t + ahead] per link and pair; an interval between two
        // samples is proved once, for every link and pair, the two reaches meet. Samples' reaches live in
        // `reach` (reused across edges), by index.
        let mut used = 0;
        let mut next = |reach: &mut Vec<Reach>| {
            if used == reach.len() {
                reach.push(Reach::default());
            }
            used += 1;
            used - 1
        };
        // The reach at an end of the part: cached at the edge's own ends, else an interior sample's.
        let mut end_of_part = |t: f64, reach: &mut Vec<Reach>, scratch: &mut Clearances, q: &mut [f64]| {
            let i = next(reach);
            if t == 0.0 || t == 1.0 {
                self.end_reach(if t == 0.0 { a } else { b }, &edge, scratch, &mut reach[i]);
                return Some(i);
            }
            JointSpace::interpolate(a, b, t, q);
            self.checks.set(self.checks.get() + 1);
            if !self.validity.link_clearances(q, CLEARANCE_CAP, scratch) || scratch.closest() < MIN_ADVANCE {
                return None;
            }
            reach[i].compute(scratch, &edge);
            Some(i)
        };
        let ends = end_of_part(t0, &mut reach, &mut scratch, q).zip(end_of_part(t1, &mut reach, &mut scratch, q));
        let mut pending = self.pending.take();
        let mut batch = self.batch.take();
        pending.clear();
        let mut valid = ends.is_some();
        let mut left = (t0, ends.map_or(0, |e| e.0));
        if let Some((_, r1)) = ends {
            pending.push((t1, r1));
        }
        while valid && let Some(&(t1, i1)) = pending.last() {
            let (t0, r0, r1) = (left.0, &reach[left.1], &reach[i1]);
            let span = t1 - t0;
            if r0.meets(r1, span) {
                left = pending.pop().expect("non-empty");
                continue;
            }
            // Not yet. A gap that would take SPECULATE or more samples at these reaches gets SMALL_BATCH of
            // them at once, spread over it (computed together, at about the cost of SPECULATE one by one).
            let gap = span - r0.min - r1.min;
            if gap >= SPECULATE * (r0.min + r1.min) {
                const B: usize = SMALL_BATCH;
                let ts: [f64; B] = std::array::from_fn(|i| t0 + r0.min + gap * (i as f64 + 0.5) / B as f64);
                if !ts.iter().all(|&t| t > t0 && t < t1) {
                    valid = false;
                    break;
                }
                let mut qs = [0.0; MAX_DOF * B];
                for (t, q) in ts.iter().zip(qs.chunks_exact_mut(dof)) {
                    JointSpace::interpolate(a, b, *t, q);
                }
                self.checks.set(self.checks.get() + B as u64);
                batch.resize_with(B, Clearances::default);
                let free = self.validity.link_clearances_batch(dof, &qs[..B * dof], CLEARANCE_CAP, &mut batch);
                if free != (1 << B) - 1 || batch.iter().any(|c| c.closest() < MIN_ADVANCE) {
                    valid = false;
                    break;
                }
                // Pushed farthest first: the stack's top stays the nearest sample.
                for (t, c) in ts.iter().zip(&batch).rev() {
                    let i = next(&mut reach);
                    reach[i].compute(c, &edge);
                    pending.push((*t, i));
                }
                continue;
            }
            // Otherwise a sample in the middle of the gap between the two reaches if it closes the gap reaching
            // about as far as they do, or else a little less than two reaches on (clearances vary).
            let t = if gap <= r0.min + r1.min { t0 + r0.min + 0.5 * gap } else { t0 + STRIDE * r0.min };
            if !(t > t0 && t < t1) {
                // No progress possible (a reach of zero or not a number): not proved.
                valid = false;
                break;
            }
            JointSpace::interpolate(a, b, t, q);
            self.checks.set(self.checks.get() + 1);
            // Inside the edge, closer than MIN_ADVANCE counts as a contact: every interior reach is then proved
            // with the clearance itself (only the edge's own ends may touch).
            if !self.validity.link_clearances(q, CLEARANCE_CAP, &mut scratch) || scratch.closest() < MIN_ADVANCE {
                valid = false;
                break;
            }
            let i = next(&mut reach);
            reach[i].compute(&scratch, &edge);
            pending.push((t, i));
        }
        self.scratch.replace(scratch);
        self.reaches.replace(reach);
        self.pending.replace(pending);
        self.batch.replace(batch);
        valid
    }

    /// Proves what it can of the edge a -> b with swept samples, and leaves the rest in `open` (parts of the
    /// edge, in order). A sample that passes the swept check at a reach `r` (in the edge's parameter; every
    /// link inflated by how far it can move within `r` either way, every self-collision pair's gap by how far
    /// the joints between its links can close it: `ValidityChecker::valid_mask_swept`) proves the
    /// configurations within `r` of it free. The edge is cut into the fewest intervals `n` in which no point
    /// moves more than `2 INFLATE` by the joints' lever arms alone (at most [`INFLATED_SAMPLES`] samples, else
    /// it is advanced whole), and its samples are checked at half an interval; an interval is proved when its
    /// two ends' reaches add up to its length. Each further level, the intervals left get a sample in the
    /// middle, and their ends not yet certified that far are checked at half the last reach. After
    /// [`SWEPT_LEVELS`] halvings (or [`SWEPT_CHECKS`] samples), the uncertified samples of the intervals left
    /// are checked as they are: one in collision is the answer. Positions and reaches are integers (units of
    /// the last level's reach), so the sums are exact.
    fn swept_samples_valid(
        &self,
        a: &[f64],
        b: &[f64],
        step: &[f64],
        scratch: &mut SweptScratch,
        open: &mut Vec<(f64, f64)>,
    ) -> Sweep {
        let dof = a.len();
        let Some(levers) = self.validity.lever_arms().filter(|l| l.len() >= dof) else {
            open.push((0.0, 1.0));
            return Sweep::Open;
        };
        let travel: f64 = step.iter().zip(levers).map(|(s, l)| s.abs() * l).sum();
        let n = (travel / (2.0 * INFLATE)).ceil().max(1.0);
        if n.is_nan() || n >= INFLATED_SAMPLES as f64 {
            // Too long (or not a number): advanced.
            open.push((0.0, 1.0));
            return Sweep::Open;
        }
        let n = n as u32;
        // Positions in units of the last level's reach: a level-l sample reaches 2^(SWEPT_LEVELS - l) units,
        // a level-l interval is twice that long.
        let first_len = 2u32 << SWEPT_LEVELS;
        let unit = 1.0 / (n as f64 * first_len as f64);
        let SweptScratch { points, spans, next_spans, todo } = scratch;
        points.clear();
        spans.clear();
        points.extend((0..=n).map(|i| SweptPoint { at: i * first_len, reach: 0 }));
        spans.extend((0..n).map(|i| (i, i + 1)));
        // A sample's parameter along the edge (1: `b` itself), as the checker places it.
        let place = |p: &SweptPoint| if p.at == n * first_len { 1.0 } else { p.at as f64 * unit };
        let mut ts = [0.0; BATCH];
        let mut checked = 0;
        for level in 0..=SWEPT_LEVELS {
            let reach = 1u32 << (SWEPT_LEVELS - level);
            // The ends of the intervals left that are not yet certified this far (neighbours share one).
            todo.clear();
            for &(lo, hi) in spans.iter() {
                for p in [lo, hi] {
                    if points[p as usize].reach < reach && todo.last() != Some(&p) {
                        todo.push(p);
                    }
                }
            }
            for chunk in todo.chunks(BATCH) {
                for (t, &p) in ts.iter_mut().zip(chunk) {
                    *t = place(&points[p as usize]);
                }
                let ts = &ts[..chunk.len()];
                self.checks.set(self.checks.get() + chunk.len() as u64);
                let Some(mask) = self.validity.valid_mask_swept_along(a, b, ts, step, reach as f64 * unit) else {
                    open.push((0.0, 1.0));
                    return Sweep::Open;
                };
                for (k, &p) in chunk.iter().enumerate() {
                    if mask & (1 << k) != 0 {
                        points[p as usize].reach = reach;
                    }
                }
            }
            checked += todo.len();
            let last = level == SWEPT_LEVELS || checked >= SWEPT_CHECKS;
            next_spans.clear();
            for &(lo, hi) in spans.iter() {
                let (p, q) = (points[lo as usize], points[hi as usize]);
                if p.reach + q.reach >= q.at - p.at {
                    continue;
                }
                if last {
                    next_spans.push((lo, hi));
                } else {
                    let m = points.len() as u32;
                    points.push(SweptPoint { at: (p.at + q.at) / 2, reach: 0 });
                    next_spans.push((lo, m));
                    next_spans.push((m, hi));
                }
            }
            std::mem::swap(spans, next_spans);
            if spans.is_empty() {
                return Sweep::Proved;
            }
            if last {
                break;
            }
        }
        // The samples left uncertified, checked as they are (the edge's own ends are assumed valid).
        todo.clear();
        for &(lo, hi) in spans.iter() {
            for p in [lo, hi] {
                let at = points[p as usize].at;
                if points[p as usize].reach == 0 && at != 0 && at != n * first_len && todo.last() != Some(&p) {
                    todo.push(p);
                }
            }
        }
        for chunk in todo.chunks(BATCH) {
            for (t, &p) in ts.iter_mut().zip(chunk) {
                *t = place(&points[p as usize]);
            }
            self.checks.set(self.checks.get() + chunk.len() as u64);
            if !self.validity.all_valid_along(a, b, &ts[..chunk.len()]) {
                return Sweep::Collides;
            }
        }
        // Neighbouring intervals left make one part to advance.
        for &(lo, hi) in spans.iter() {
            let (t0, t1) = (points[lo as usize].at as f64 * unit, points[hi as usize].at as f64 * unit);
            let t1 = if points[hi as usize].at == n * first_len { 1.0 } else { t1 };
            match open.last_mut() {
                Some(last) if last.1 == t0 => last.1 = t1,
                _ => open.push((t0, t1)),
            }
        }
        Sweep::Open
    }

    /// The reach of an edge's end (clearances cached per configuration: tree nodes and waypoints start many
    /// edges).
    fn end_reach(&self, q: &[f64], edge: &Edge<'_>, scratch: &mut Clearances, out: &mut Reach) {
        let mut h = rustc_hash::FxHasher::default();
        for v in q {
            h.write_u64(v.to_bits());
        }
        let key = h.finish();
        let mut cache = self.ends.borrow_mut();
        if let Some((k, c)) = cache.get(&key)
            && **k == *q
        {
            out.compute(c, edge);
            return;
        }
        self.checks.set(self.checks.get() + 1);
        self.validity.link_clearances(q, CLEARANCE_CAP, scratch);
        out.compute(scratch, edge);
        if cache.len() >= END_CACHE {
            cache.clear();
        }
        cache.entry(key).or_insert_with(|| (q.into(), scratch.clone()));
    }

    /// Whether every segment of a path is valid, its waypoints included.
    pub fn path_valid(&self, path: &[Vec<f64>]) -> bool {
        path.iter().all(|q| self.is_valid(q)) && path.windows(2).all(|w| self.edge_valid(&w[0], &w[1]))
    }

    /// (edges checked, configurations checked).
    pub fn counts(&self) -> (u64, u64) {
        (self.edges.get(), self.checks.get())
    }
}

/// The interior sample indices `1..n` of an edge cut into `n` segments in bisection order (the midpoint, then
/// the quarter points, ...), each once: at each level the odd multiples of its step.
fn bisection_order(n: usize) -> impl Iterator<Item = usize> {
    std::iter::successors(Some(n.next_power_of_two() / 2), |&s| (s > 1).then_some(s / 2))
        .take_while(|&s| s >= 1)
        .flat_map(move |step| (step..n).step_by(2 * step))
}

/// What the reach of a sample depends on besides its clearances: the edge's joint motion `step` (signed;
/// `dq` its magnitudes), the checked self-collision pairs, and for the second-order bound (when the checker
/// bounds each joint's reach L_i, the distance from its origin to anything it moves) prefix sums over the
/// joints (index j: joints 0..j): W_j = sum |s_i| (`total`), sum |s_i| L_i (`reach`),
/// sum_i |s_i| (2 W_i L_i + sum_{l>=i} |s_l| L_l) (`partial`) and the suffix sums sum_{l>=j} |s_l| L_l (`tail`).
struct Edge<'e> {
    step: &'e [f64],
    dq: &'e [f64],
    pairs: &'e [(u16, u16)],
    second_order: bool,
    total: [f64; MAX_DOF + 1],
    reach: [f64; MAX_DOF + 1],
    partial: [f64; MAX_DOF + 1],
    tail: [f64; MAX_DOF + 1],
}

impl<'e> Edge<'e> {
    fn new(step: &'e [f64], dq: &'e [f64], joint_reach: Option<&[f64]>, pairs: &'e [(u16, u16)]) -> Self {
        let n = dq.len().min(MAX_DOF);
        let mut e = Edge {
            step,
            dq,
            pairs,
            second_order: false,
            total: [0.0; MAX_DOF + 1],
            reach: [0.0; MAX_DOF + 1],
            partial: [0.0; MAX_DOF + 1],
            tail: [0.0; MAX_DOF + 1],
        };
        for i in 0..n {
            e.total[i + 1] = e.total[i] + dq[i];
        }
        if let Some(l) = joint_reach.filter(|l| l.len() >= n) {
            e.second_order = true;
            for i in (0..n).rev() {
                e.tail[i] = e.tail[i + 1] + dq[i] * l[i];
            }
            for i in 0..n {
                e.partial[i + 1] = e.partial[i] + dq[i] * (2.0 * e.total[i] * l[i] + e.tail[i]);
                e.reach[i + 1] = e.reach[i] + dq[i] * l[i];
            }
        }
        e
    }

    /// How far (in the edge parameter) a ball (centre `c`, radius `rho`) moved by joints `from..to` alone
    /// stays within `allowed` of where it is, given the angular velocity sums `omega` (sum s_i z_i) and moment
    /// sums `moment` (sum s_i z_i x o_i) at the sample: its points move at V = |c'| + |w| rho now, with
    /// w = omega_to - omega_from and c' = w x c - (moment_to - moment_from); over tau
    /// |c''| <= A = sum_{from<=i<to} |s_i| (2 (W_i - W_from) L_i + sum_{i<=l<to} |s_l| L_l) and
    /// |w'| <= (W_to - W_from)^2 / 2, so they move at most V tau + B tau^2 / 2, B = A + (W_to - W_from)^2 rho / 2.
    #[allow(clippy::too_many_arguments)]
    fn second_order_reach(
        &self,
        omega: &[Vec3A],
        moment: &[Vec3A],
        from: usize,
        to: usize,
        c: Vec3A,
        rho: f64,
        allowed: f64,
    ) -> f64 {
        let w = omega[to] - omega[from];
        let v = w.cross(c) - (moment[to] - moment[from]);
        let speed = v.length() as f64 + w.length() as f64 * rho;
        let turn = self.total[to] - self.total[from];
        let accel = self.partial[to]
            - self.partial[from]
            - 2.0 * self.total[from] * (self.reach[to] - self.reach[from])
            - self.tail[to] * turn;
        let b = accel + turn * turn * rho / 2.0;
        // V tau + B tau^2 / 2 = allowed, solved without cancellation.
        2.0 * allowed / (speed + (speed * speed + 2.0 * b * allowed).sqrt())
    }
}

/// How far along an edge (in its parameter, either way) a certified sample keeps each link off the obstacles
/// and each self-collision pair apart: a link may move its clearance, a close pair its gap (its far link seen
/// from the near one, moved by the joints between them), any other pair as long as both its links stay within
/// their clearances. At a possible contact (an edge's end touching), everything gets [`MIN_ADVANCE`].
///
/// Each reach is the larger of two bounds. First order: a point's speed under joint i is |s_i| times its
/// distance to the joint's axis, which only later joints change, so by at most the link's own motion: the
/// rate is sum_i |s_i| (lever_i + allowed). Second order: [`Edge::second_order_reach`].
#[derive(Clone, Debug, Default)]
struct Reach {
    links: Vec<f64>,
    pairs: Vec<f64>,
    min: f64,
}

impl Reach {
    /// The reach of a sample with clearances `c` on `edge`.
    fn compute(&mut self, c: &Clearances, edge: &Edge<'_>) {
        let (step, dq, total) = (edge.step, edge.dq, &edge.total);
        let moved = |k: usize| c.moved_by[k] as usize;
        let n = dq.len().min(MAX_DOF);
        let lever_rate = |k: usize, from: usize, to: usize| -> f64 {
            c.lever(k)[from..to].iter().zip(&dq[from..to]).map(|(l, d)| d * *l as f64).sum()
        };
        self.links.clear();
        self.pairs.clear();
        if !c.free {
            let fastest =
                (0..c.links).map(|k| lever_rate(k, 0, moved(k)) + MIN_ADVANCE * total[moved(k)]).fold(1e-9, f64::max);
            let m = MIN_ADVANCE / fastest;
            self.links.resize(c.links, m);
            self.pairs.resize(edge.pairs.len(), m);
            self.min = m;
            return;
        }
        let second = edge.second_order && c.axes.len() >= n;
        let (mut omega, mut moment) = ([Vec3A::ZERO; MAX_DOF + 1], [Vec3A::ZERO; MAX_DOF + 1]);
        if second {
            for i in 0..n {
                let (z, o) = c.axes[i];
                let w = z * step[i] as f32;
                omega[i + 1] = omega[i] + w;
                moment[i + 1] = moment[i] + w.cross(o);
            }
        }
        // The reach of link k's ball moved by joints from..to alone within `allowed`: first order, and second
        // order where the checker bounds the joints' reach.
        let reach = |k: usize, from: usize, to: usize, allowed: f64| -> f64 {
            let rate = lever_rate(k, from, to) + allowed * (total[to] - total[from]);
            let r = if rate > 1e-12 { allowed / rate } else { f64::INFINITY };
            if second && to > from {
                r.max(edge.second_order_reach(&omega, &moment, from, to, c.centers[k], c.radii[k] as f64, allowed))
            } else {
                r
            }
        };
        let mut min = f64::INFINITY;
        for k in 0..c.links {
            let r = reach(k, 0, moved(k), (c.clear[k] as f64).max(MIN_ADVANCE));
            min = min.min(r);
            self.links.push(r);
        }
        let links = &self.links[..];
        self.pairs.extend(edge.pairs.iter().map(|&(x, y)| {
            let (a, b) = (links.get(x as usize), links.get(y as usize));
            a.zip(b).map_or(0.0, |(a, b)| a.min(*b))
        }));
        for p in &c.pairs {
            // The far link (moved by more joints) seen from the near one moves through the joints between.
            let (x, y) = (p.a as usize, p.b as usize);
            let (near, far) = if moved(x) <= moved(y) { (x, y) } else { (y, x) };
            let (from, to, allowed) = (moved(near), moved(far), (p.gap as f64).max(MIN_ADVANCE));
            // A cheap bound first (each joint between moves the far link's points at most its reach per
            // radian); the link-specific one only where that one could matter.
            let rate = edge.reach[to] - edge.reach[from];
            let coarse = if edge.second_order && rate > 1e-12 { allowed / rate } else { 0.0 };
            let r = if coarse >= ENOUGH { coarse } else { coarse.max(reach(far, from, to, allowed)) };
            min = min.min(r);
            if let Some(slot) = self.pairs.get_mut(p.index as usize) {
                *slot = r;
            }
        }
        self.min = min;
    }

    /// Whether this sample and one `span` further along (`other`) together cover the interval between them.
    fn meets(&self, other: &Reach, span: f64) -> bool {
        self.min + other.min >= span
            || (self.links.iter().zip(&other.links).all(|(a, b)| a + b >= span)
                && self.pairs.iter().zip(&other.pairs).all(|(a, b)| a + b >= span))
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::{Edge, Reach, bisection_order};
    use crate::collision::checker::{Clearances, ClosePair};
    use crate::collision::{CollisionChecker, Environment, RobotGeometry};
    use crate::motion::{JointSpace, ValidityChecker};
    use crate::robot::RobotModel;

    /// The reach of a sample bounds how far any point of each link moves: sampled along random edges, with
    /// random clearances and gaps, every sphere's surface points (six per sphere, fixed in the link) stay
    /// within the link's allowed motion for the link's reach, and within a pair's gap relative to the pair's
    /// other link for the pair's reach, forwards and backwards.
    #[test]
    fn a_samples_reach_bounds_every_links_motion() {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let g = RobotGeometry::new(&model, 0.04, None).unwrap();
        let checker = CollisionChecker::new(g.clone(), Environment::default(), 0.0);
        let space = JointSpace::new(&g.limits);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut c, mut reach) = (Clearances::default(), Reach::default());
        // Link k's sphere surface points at q, in the frame of link `seen_from` (None: the root).
        let points = |q: &[f64], k: usize, seen_from: Option<usize>| g.surface_points(0.0, q, k, seen_from);
        // The largest motion of link k's points (seen from `seen_from`) within `r` either way along `step`.
        let moved = |q: &[f64], step: &[f64], k: usize, seen_from: Option<usize>, r: f64| -> f64 {
            let start = points(q, k, seen_from);
            let mut worst = 0.0f64;
            for sign in [1.0, -1.0] {
                for i in 1..=64 {
                    let t = sign * r * i as f64 / 64.0;
                    let qt: Vec<f64> = q.iter().zip(step).map(|(x, d)| x + t * d).collect();
                    for (p, p0) in points(&qt, k, seen_from).iter().zip(&start) {
                        worst = worst.max((*p - *p0).length() as f64);
                    }
                }
            }
            worst
        };
        let (mut tight, mut tight_pairs) = (0usize, 0usize);
        for _ in 0..300 {
            let mut q = vec![0.0; 7];
            space.sample(&mut rng, &mut q);
            let len = rng.random_range(0.05..2.0);
            let dir: Vec<f64> = (0..7).map(|_| rng.random_range(-1.0..1.0)).collect();
            let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
            let step: Vec<f64> = dir.iter().map(|d| d * len / norm).collect();
            let dq: Vec<f64> = step.iter().map(|d| d.abs()).collect();
            checker.link_clearances(&q, 0.2, &mut c);
            for k in 0..c.links {
                c.clear[k] = rng.random_range(0.001..0.2);
            }
            c.pairs.clear();
            for (index, &(a, b)) in g.self_pairs.iter().enumerate() {
                let gap = rng.random_range(0.001..0.2);
                c.pairs.push(ClosePair { index: index as u16, a, b, gap });
            }
            let edge = Edge::new(&step, &dq, checker.lever_arms(), &g.self_pairs);
            reach.compute(&c, &edge);
            for k in 0..c.links {
                let (r, allowed) = (reach.links[k], c.clear[k] as f64);
                if r.is_finite() {
                    let worst = moved(&q, &step, k, None, r);
                    assert!(worst <= allowed * 1.001 + 1e-6, "link {k}: moved {worst} within {r}, allowed {allowed}");
                    tight += (worst > 0.5 * allowed) as usize;
                }
            }
            for p in &c.pairs {
                // The link moved by more joints moves relative to the other one.
                let (a, b) = (p.a as usize, p.b as usize);
                let (near, far) = if c.moved_by[a] <= c.moved_by[b] { (a, b) } else { (b, a) };
                let r = reach.pairs[p.index as usize];
                if r.is_finite() {
                    let worst = moved(&q, &step, far, Some(near), r);
                    let gap = p.gap as f64;
                    assert!(worst <= gap * 1.001 + 1e-6, "pair {a}-{b}: moved {worst} within {r}, gap {gap}");
                    tight_pairs += (worst > 0.5 * gap) as usize;
                }
            }
        }
        // Not vacuous: the bound is often within a factor of two of the motion it bounds.
        assert!(tight > 300 && tight_pairs > 300, "{tight} tight link cases, {tight_pairs} pair cases");
    }

    /// A new node and its edge checked together say what the node's check and the edge's say, one after the
    /// other, on random edges among obstacles (ends free and not, edges free and not).
    #[test]
    fn an_end_checked_with_its_edge_answers_as_checked_alone_or_in_two_parts() {
        let mut seen = [0; 4];
        for seed in 0..4 {
            let c = crate::collision::batch::tests::cluttered(seed);
            let space = JointSpace::new(&c.robot().limits);
            let dof = c.robot().dof();
            let mut rng = ChaCha8Rng::seed_from_u64(500 + seed);
            let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
            for _ in 0..300 {
                space.sample(&mut rng, &mut a);
                if !c.is_free(&a) {
                    continue;
                }
                space.sample(&mut rng, &mut b);
                let d = JointSpace::distance(&a, &b);
                let len = rng.random_range(0.05..3.0);
                for (y, x) in b.iter_mut().zip(&a) {
                    *y = x + (*y - x) * (len / d).min(1.0);
                }
                let together = super::MotionValidator::new(&c, 0.03).end_and_edge_valid(&a, &b);
                let alone = super::MotionValidator::new(&c, 0.03);
                let (end, edge) = (alone.is_valid(&b), alone.edge_valid(&a, &b));
                assert_eq!(together, end && edge, "seed {seed}: end {end}, edge {edge}");
                // In two parts, as the lazy planner asks: the cheap part, then the proof.
                let parts = super::MotionValidator::new(&c, 0.03);
                let pre = parts.end_and_edge_prechecked(&a, &b);
                assert_eq!(pre && parts.edge_proved(&a, &b), together, "seed {seed}: in two parts");
                seen[3] += (pre && !together) as usize;
                seen[if !end {
                    0
                } else if edge {
                    1
                } else {
                    2
                }] += 1;
            }
        }
        assert!(seen[..3].iter().all(|&n| n > 10), "{seen:?}: invalid ends, valid edges and invalid edges all tested");
        assert!(seen[3] > 0, "{seen:?}: edges that pass the pre-checks and fail the proof tested");
    }

    #[test]
    fn bisection_order_visits_every_interior_sample_once_midpoint_first() {
        assert_eq!(bisection_order(1).count(), 0);
        assert_eq!(bisection_order(8).collect::<Vec<_>>(), [4, 2, 6, 1, 3, 5, 7]);
        assert_eq!(bisection_order(5).collect::<Vec<_>>(), [4, 2, 1, 3]);
        for n in 1..300 {
            let mut v: Vec<usize> = bisection_order(n).collect();
            v.sort_unstable();
            assert_eq!(v, (1..n).collect::<Vec<_>>(), "n = {n}");
        }
    }
}
