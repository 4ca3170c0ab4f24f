//! Search-tree nodes for the sampling-based planners: flat storage with parents, removal of subtrees (a lazy
//! planner's edges that fail their proof), nearest-neighbour queries (a linear scan for small trees, a k-d
//! tree for large ones, the same answers, removed nodes never), and steering.

use super::{JointSpace, Path};

/// A tree's nodes, flat, with nearest-neighbour queries: a linear scan while the tree is small, a k-d tree
/// ([`KdIndex`]) once it grows past [`KD_TREE_FROM`] nodes. Both return the same node (the lowest index among
/// the nearest), so the index changes speed, never a plan.
#[derive(Clone, Debug, Default)]
pub(crate) struct Nodes {
    pub dof: usize,
    pub data: Vec<f64>,
    pub parent: Vec<u32>,
    /// The same points in blocks of [`WAYS`], coordinate by coordinate (block `b`, coordinate `j`, point
    /// `4 b + k` at `b * 4 dof + 4 j + k`; the last block's spare places infinite), for the scan; emptied when
    /// the k-d tree is built.
    blocks: Vec<f64>,
    /// Whether the scan may use AVX (four points in one 256-bit register); found once, at [`Nodes::new`].
    avx: bool,
    index: Option<KdIndex>,
    /// Per node, whether it was removed ([`Nodes::remove_subtree`]); empty until one is.
    removed: Vec<bool>,
    removed_count: usize,
}

/// Tree size from which nearest neighbours come from the k-d tree (below, a scan is as fast).
const KD_TREE_FROM: usize = 512;

impl Nodes {
    pub fn new(dof: usize) -> Self {
        #[cfg(target_arch = "x86_64")]
        let avx = std::arch::is_x86_feature_detected!("avx");
        #[cfg(not(target_arch = "x86_64"))]
        let avx = false;
        Nodes { dof, avx, ..Default::default() }
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.dof..(i + 1) * self.dof]
    }

    pub fn push(&mut self, q: &[f64], parent: u32) -> usize {
        // The blocks serve the scan only: none once the k-d tree answers.
        if self.index.is_none() {
            let k = self.parent.len() % WAYS;
            if k == 0 {
                self.blocks.resize(self.blocks.len() + WAYS * self.dof, f64::INFINITY);
            }
            let block = self.blocks.len() - WAYS * self.dof;
            for (j, &x) in q.iter().enumerate().take(self.dof) {
                self.blocks[block + WAYS * j + k] = x;
            }
        }
        self.data.extend_from_slice(q);
        self.parent.push(parent);
        if !self.removed.is_empty() {
            self.removed.push(false);
        }
        let i = self.parent.len() - 1;
        if let Some(index) = &mut self.index {
            index.insert(&self.data, self.dof, i);
        } else if self.len() >= KD_TREE_FROM {
            let mut index = KdIndex::default();
            for j in 0..self.len() {
                index.insert(&self.data, self.dof, j);
            }
            self.index = Some(index);
            self.blocks = Vec::new();
        }
        i
    }

    /// Removes node `i` and every node below it: none is returned by [`Nodes::nearest`] or
    /// [`Nodes::within`], listed by [`Nodes::edges`], or counted by [`Nodes::live`] again. Their storage stays
    /// (indices do not move; a k-d tree keeps them as split points). A root (no parent) stays.
    pub fn remove_subtree(&mut self, i: usize) {
        if i >= self.len() || self.parent[i] == u32::MAX {
            return;
        }
        if self.removed.is_empty() {
            self.removed = vec![false; self.len()];
        }
        if self.removed[i] {
            return;
        }
        self.removed[i] = true;
        self.removed_count += 1;
        // Children come after their parents.
        for j in i + 1..self.len() {
            let p = self.parent[j];
            if p != u32::MAX && !self.removed[j] && self.removed[p as usize] {
                self.removed[j] = true;
                self.removed_count += 1;
            }
        }
    }

    /// Whether node `i` is in the tree (not removed).
    pub fn is_live(&self, i: usize) -> bool {
        self.removed.get(i).is_none_or(|r| !r)
    }

    /// Nodes in the tree (not removed).
    pub fn live(&self) -> usize {
        self.len() - self.removed_count
    }

    /// The lowest-index node nearest to `q` among those not removed.
    pub fn nearest(&self, q: &[f64]) -> usize {
        if !self.removed.is_empty() {
            let live = |i: usize| !self.removed[i];
            return match &self.index {
                Some(index) => index.nearest(&self.data, self.dof, q, live),
                None => self.scan(q, live),
            };
        }
        let all = |_: usize| true;
        match &self.index {
            Some(index) if self.dof == 7 => index.nearest(&self.data, 7, q, all),
            Some(index) => index.nearest(&self.data, self.dof, q, all),
            None => self.scan(q, all),
        }
    }

    /// [`nearest_in`] over the blocks, on AVX where the CPU has it (the same answer: each lane's sums in the
    /// same order), with the arm's 7 joints as a constant (the inlined scan is then unrolled).
    #[inline(always)]
    fn scan(&self, q: &[f64], live: impl Fn(usize) -> bool) -> usize {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only where the CPU has AVX (`Nodes::new`).
            #[allow(unsafe_code)]
            return unsafe { nearest_in_avx(&self.blocks, self.dof, q, live) };
        }
        if self.dof == 7 { nearest_in(&self.blocks, 7, q, live) } else { nearest_in(&self.blocks, self.dof, q, live) }
    }

    /// Every node within `radius` of `q` (squared distance at most `radius^2`), in index order, into `out`:
    /// what a scan returns, from the k-d tree once there is one.
    pub fn within(&self, q: &[f64], radius: f64, out: &mut Vec<usize>) {
        out.clear();
        let r2 = radius * radius;
        match &self.index {
            Some(index) => {
                index.within(&self.data, self.dof, q, r2, out);
                out.sort_unstable();
            }
            None => out.extend(
                self.data.chunks_exact(self.dof).enumerate().filter(|(_, p)| sq_dist(p, q) <= r2).map(|(i, _)| i),
            ),
        }
        if !self.removed.is_empty() {
            out.retain(|&i| !self.removed[i]);
        }
    }

    /// The path from the root to node `i`.
    pub fn path_to(&self, mut i: usize) -> Path {
        let mut out = vec![self.get(i).to_vec()];
        while self.parent[i] != u32::MAX {
            i = self.parent[i] as usize;
            out.push(self.get(i).to_vec());
        }
        out.reverse();
        out
    }

    pub fn edges(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        (0..self.len())
            .filter(|&i| self.parent[i] != u32::MAX && self.is_live(i))
            .map(|i| (self.get(self.parent[i] as usize).to_vec(), self.get(i).to_vec()))
            .collect()
    }
}

/// A k-d tree over the points of a [`Nodes`] set, one point per tree node, built by insertion (RRT nodes
/// arrive in random order, so it stays shallow without rebalancing). Points equal to a split value go right,
/// so any number of equal coordinates is fine (a bucketed tree such as kiddo's cannot split more equal
/// coordinates than its bucket holds, which straight-line extensions produce). Queries prune a subtree only
/// when it is strictly farther than the best found, and break ties towards the lower index: exactly what a
/// linear scan returns.
#[derive(Clone, Debug, Default)]
struct KdIndex {
    /// Per point: (left child, right child, split axis); `u32::MAX`: none.
    nodes: Vec<(u32, u32, u8)>,
}

impl KdIndex {
    /// Adds point `i` (points `0..i` are in already).
    fn insert(&mut self, data: &[f64], dof: usize, i: usize) {
        let p = &data[i * dof..(i + 1) * dof];
        if self.nodes.is_empty() {
            self.nodes.push((u32::MAX, u32::MAX, 0));
            return;
        }
        let mut cur = 0usize;
        let axis = loop {
            let (left, right, axis) = self.nodes[cur];
            let go_right = p[axis as usize] >= data[cur * dof + axis as usize];
            let next = if go_right { right } else { left };
            if next == u32::MAX {
                let node = &mut self.nodes[cur];
                if go_right {
                    node.1 = i as u32
                } else {
                    node.0 = i as u32
                }
                break (axis as usize + 1) % dof;
            }
            cur = next as usize;
        };
        self.nodes.push((u32::MAX, u32::MAX, axis as u8));
    }

    /// The lowest-index point nearest to `q` among those `live` says are.
    #[inline(always)]
    fn nearest(&self, data: &[f64], dof: usize, q: &[f64], live: impl Fn(usize) -> bool) -> usize {
        let (mut best, mut bd) = (usize::MAX, f64::INFINITY);
        self.visit(data, dof, q, |i, d| {
            if (d < bd || (d == bd && i < best)) && live(i) {
                (best, bd) = (i, d);
            }
            bd
        });
        best
    }

    /// Every point with squared distance at most `r2` from `q`, in visiting order.
    fn within(&self, data: &[f64], dof: usize, q: &[f64], r2: f64, out: &mut Vec<usize>) {
        self.visit(data, dof, q, |i, d| {
            if d <= r2 {
                out.push(i);
            }
            r2
        });
    }

    /// Visits the points that may lie within a squared distance of `q`, giving each to `point` with its
    /// squared distance; `point` returns the distance that still matters (the best so far, or a radius).
    /// Subtrees are visited nearer side first, each with a lower bound on its squared distance from the
    /// offsets of `q` to the splitting planes on the way down, one per axis (Arya and Mount's incremental
    /// distance); a subtree is skipped only when its bound is beyond that distance by more than rounding could
    /// explain, so points at exactly that distance are still found.
    #[inline(always)]
    fn visit(&self, data: &[f64], dof: usize, q: &[f64], mut point: impl FnMut(usize, f64) -> f64) {
        let mut limit = f64::INFINITY;
        // Subtrees to visit with their bound; their per-axis offsets side by side in `offsets`.
        let mut stack: Vec<(u32, f64)> = Vec::with_capacity(64);
        let mut offsets: Vec<f64> = Vec::with_capacity(64 * dof);
        let mut off = vec![0.0; dof];
        stack.push((0, 0.0));
        offsets.extend_from_slice(&off);
        // The bound is a sum of squares updated one term at a time; it may exceed the same distance computed
        // directly by a few ulps, never by this much.
        let beyond = |bound: f64, limit: f64| bound * (1.0 - 1e-9) > limit;
        while let Some((n, bound)) = stack.pop() {
            let top = offsets.len() - dof;
            off.copy_from_slice(&offsets[top..]);
            offsets.truncate(top);
            if beyond(bound, limit) {
                continue;
            }
            let i = n as usize;
            let p = &data[i * dof..(i + 1) * dof];
            limit = point(i, sq_dist(p, q));
            let (left, right, axis) = self.nodes[i];
            let a = axis as usize;
            let diff = q[a] - p[a];
            let (near, far) = if diff < 0.0 { (left, right) } else { (right, left) };
            if far != u32::MAX {
                // The far side lies beyond this plane: its offset on this axis is at least |diff|.
                let far_bound = bound - off[a] * off[a] + diff * diff;
                if !beyond(far_bound, limit) {
                    stack.push((far, far_bound));
                    offsets.extend_from_slice(&off);
                    let top = offsets.len() - dof;
                    offsets[top + a] = diff.abs();
                }
            }
            if near != u32::MAX {
                stack.push((near, bound));
                offsets.extend_from_slice(&off);
            }
        }
    }
}

/// The squared distance between two points.
#[inline(always)]
fn sq_dist(p: &[f64], q: &[f64]) -> f64 {
    p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// Points to a block of the scan ([`Nodes`]' `blocks`).
const WAYS: usize = 4;

/// `data` (points of `dof` coordinates each, one after another) in the scan's blocks of [`WAYS`].
#[cfg(test)]
fn to_blocks(data: &[f64], dof: usize) -> Vec<f64> {
    let count = data.len() / dof.max(1);
    let mut blocks = vec![f64::INFINITY; count.div_ceil(WAYS) * WAYS * dof];
    for (i, p) in data.chunks_exact(dof.max(1)).enumerate() {
        for (j, &x) in p.iter().enumerate() {
            blocks[i / WAYS * WAYS * dof + WAYS * j + i % WAYS] = x;
        }
    }
    blocks
}

/// The index of the point nearest to `q` among those `live` says are (the lowest such index), from points in
/// blocks of [`WAYS`] coordinate by coordinate (as [`Nodes`] keeps them; spare places infinite, so never
/// nearest).
///
/// A block's four distances are summed side by side, each point's sum in [`sq_dist`]'s order (so the same
/// bits as one point at a time), in one vector register where the target has one that wide; a block none of
/// whose distances beats the best so far is passed over, else its points are compared in index order.
#[inline(always)]
fn nearest_in(blocks: &[f64], dof: usize, q: &[f64], live: impl Fn(usize) -> bool) -> usize {
    let mut best = 0;
    let mut bd = f64::INFINITY;
    if dof == 0 {
        return best;
    }
    for (b, block) in blocks.chunks_exact(WAYS * dof).enumerate() {
        let mut d = [0.0f64; WAYS];
        for (j, &x) in q.iter().enumerate().take(dof) {
            let row = &block[WAYS * j..WAYS * j + WAYS];
            for (d, &p) in d.iter_mut().zip(row) {
                let t = p - x;
                *d += t * t;
            }
        }
        if !d.iter().any(|&d| d < bd) {
            continue;
        }
        for (k, &d) in d.iter().enumerate() {
            if d < bd && live(b * WAYS + k) {
                bd = d;
                best = b * WAYS + k;
            }
        }
    }
    best
}

/// [`nearest_in`] compiled for AVX.
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(unsafe_code)]
unsafe fn nearest_in_avx(blocks: &[f64], dof: usize, q: &[f64], live: impl Fn(usize) -> bool) -> usize {
    if dof == 7 { nearest_in(blocks, 7, q, live) } else { nearest_in(blocks, dof, q, live) }
}

/// Moves from `from` towards `to` by at most `range`.
pub(crate) fn steer(from: &[f64], to: &[f64], range: f64, out: &mut [f64]) -> bool {
    let d = JointSpace::distance(from, to);
    if d <= range {
        out.copy_from_slice(to);
        true
    } else {
        JointSpace::interpolate(from, to, range / d, out);
        false
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The k-d tree returns what a linear scan does (the lowest index among the nearest; every node within a
    /// radius, in index order), on random points
    /// and on points along straight lines (many equal coordinates), in 7 and in 3 dimensions.
    #[test]
    fn the_kd_tree_finds_the_same_nearest_node_as_a_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for dof in [7, 3] {
            let mut nodes = super::Nodes::new(dof);
            let mut q = vec![0.0; dof];
            let mut within = Vec::new();
            nodes.push(&vec![0.0; dof], u32::MAX);
            for i in 0..3000 {
                if i % 3 == 0 {
                    // On a line through an earlier point along which only the first coordinate changes.
                    let mut p = nodes.get(rng.random_range(0..nodes.len())).to_vec();
                    p[0] += rng.random_range(-0.5..0.5);
                    nodes.push(&p, 0);
                } else {
                    let p: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.0..3.0)).collect();
                    nodes.push(&p, 0);
                }
                if i % 7 == 0 {
                    if nodes.index.is_none() {
                        assert_eq!(nodes.blocks, super::to_blocks(&nodes.data, dof), "the blocks are the points");
                    }
                    for v in q.iter_mut() {
                        *v = rng.random_range(-3.5..3.5);
                    }
                    assert_eq!(
                        nodes.nearest(&q),
                        super::nearest_in(&super::to_blocks(&nodes.data, dof), dof, &q, |_| true),
                        "{dof} joints, {i} nodes"
                    );
                    // A node itself (distance zero, maybe duplicated).
                    let k = rng.random_range(0..nodes.len());
                    let at = nodes.get(k).to_vec();
                    assert_eq!(
                        nodes.nearest(&at),
                        super::nearest_in(&super::to_blocks(&nodes.data, dof), dof, &at, |_| true)
                    );
                    // Radius queries: the scan's set, in index order (a radius through a node included).
                    for r in [0.3, 1.5, super::sq_dist(nodes.get(k), &q).sqrt()] {
                        let scan: Vec<usize> =
                            (0..nodes.len()).filter(|&j| super::sq_dist(nodes.get(j), &q) <= r * r).collect();
                        nodes.within(&q, r, &mut within);
                        assert_eq!(within, scan, "{dof} joints, {i} nodes, radius {r}");
                    }
                }
            }
            assert!(nodes.index.is_some(), "the index was built");
            assert!(nodes.blocks.is_empty(), "no blocks beside the index");
        }
    }

    /// The block scan returns what a scan one point at a time does (the lowest index among the nearest, only
    /// among the live), for every count of points around its blocks of four, in 1 to 9 dimensions, with
    /// duplicated points (ties) and points left out, compiled for the target and for AVX.
    #[test]
    fn the_block_scan_is_the_one_by_one_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut ties = 0;
        for dof in 1..=9 {
            for count in 0..41 {
                let mut data: Vec<f64> = (0..count * dof).map(|_| rng.random_range(-1.0..1.0)).collect();
                // Some points twice.
                for i in (3..count).step_by(4) {
                    let j = rng.random_range(0..i);
                    data.copy_within(j * dof..(j + 1) * dof, i * dof);
                }
                let gone: Vec<bool> = (0..count).map(|_| rng.random_range(0..5) == 0).collect();
                for _ in 0..20 {
                    let q: Vec<f64> = if count > 0 && rng.random_range(0..3) == 0 {
                        let k = rng.random_range(0..count);
                        data[k * dof..(k + 1) * dof].to_vec()
                    } else {
                        (0..dof).map(|_| rng.random_range(-1.2..1.2)).collect()
                    };
                    for live in [&(|_: usize| true) as &dyn Fn(usize) -> bool, &|i: usize| !gone[i]] {
                        let (mut best, mut bd) = (0, f64::INFINITY);
                        for (i, p) in data.chunks_exact(dof).enumerate() {
                            let d = super::sq_dist(p, &q);
                            ties += (d == bd) as usize;
                            if d < bd && live(i) {
                                (best, bd) = (i, d);
                            }
                        }
                        let blocks = super::to_blocks(&data, dof);
                        assert_eq!(super::nearest_in(&blocks, dof, &q, live), best, "{dof} joints, {count} points");
                        #[cfg(target_arch = "x86_64")]
                        if std::arch::is_x86_feature_detected!("avx") {
                            // SAFETY: the CPU has AVX.
                            #[allow(unsafe_code)]
                            let avx = unsafe { super::nearest_in_avx(&blocks, dof, &q, live) };
                            assert_eq!(avx, best, "AVX, {dof} joints, {count} points");
                        }
                    }
                }
            }
        }
        assert!(ties > 100, "{ties} ties");
    }

    /// A removed subtree is gone from every query (nearest, within, edges, live), with and without the k-d
    /// tree: each answers as a scan over the nodes left; roots cannot be removed.
    #[test]
    fn removed_subtrees_are_never_returned() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for size in [60, 1500] {
            let dof = 7;
            let mut nodes = super::Nodes::new(dof);
            nodes.push(&vec![0.0; dof], u32::MAX);
            for _ in 1..size {
                let parent = rng.random_range(0..nodes.len()) as u32;
                let p: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.0..3.0)).collect();
                nodes.push(&p, parent);
            }
            nodes.remove_subtree(0);
            assert_eq!(nodes.live(), size, "a root stays");
            let mut gone = vec![false; size];
            for _ in 0..5 {
                let v = rng.random_range(1..size);
                nodes.remove_subtree(v);
                gone[v] = true;
                for j in 1..size {
                    if gone[nodes.parent[j] as usize] {
                        gone[j] = true;
                    }
                }
            }
            // Nodes added after a removal are in the tree (unless below a removed one: not added here).
            let p: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.0..3.0)).collect();
            let added = nodes.push(&p, 0);
            gone.push(false);
            let left = gone.iter().filter(|g| !**g).count();
            assert!(left < size && left > 1, "{left} of {size} left");
            assert_eq!(nodes.live(), left);
            assert!(nodes.is_live(added) && !nodes.is_live(gone.iter().position(|g| *g).unwrap()));
            assert_eq!(nodes.edges().len(), left - 1);
            let mut within = Vec::new();
            for _ in 0..200 {
                let q: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.5..3.5)).collect();
                let scan = super::nearest_in(&super::to_blocks(&nodes.data, dof), dof, &q, |i| !gone[i]);
                assert!(!gone[scan]);
                assert_eq!(nodes.nearest(&q), scan, "{size} nodes");
                nodes.within(&q, 2.0, &mut within);
                let expected: Vec<usize> =
                    (0..nodes.len()).filter(|&j| !gone[j] && super::sq_dist(nodes.get(j), &q) <= 4.0).collect();
                assert_eq!(within, expected);
            }
        }
    }
}
