//! Precomputed self-collision gaps for link pairs whose relative pose depends on two joints only (on the Panda:
//! link5 against link7, the hand and the fingers, joints 6 and 7; link3 against link5, joints 4 and 5). These
//! pairs' bounding spheres overlap in most configurations, so the checker would otherwise compare their spheres
//! one by one at every check. A table over the two joints' ranges holds, per cell, the sphere-level gap at the
//! cell's centre minus how far any sphere can move within the cell, so one lookup is a proven lower bound on
//! the gap anywhere in the cell.
//!
//! The bound: relative to the proximal link, the distal link's points move only through the two joints. A
//! point's distance to the second joint's axis is fixed (`L_y`); its distance to the first joint's axis is at
//! most its value at the centre plus `h L_y` within the cell (the second joint turns it by at most `h`), so
//! from the centre any configuration in the cell (both joints within `h`) moves it by at most
//! `h (D_x + h L_y) + h L_y`.

use super::geometry::{Vec3A, Xf};
use super::lanes::{Lane, MAX_LANES};
use super::robot::RobotGeometry;

/// Grid spacing over each joint (rad).
const CELL: f32 = 0.03;

/// The tables of the pairs that depend on the same two joints, interleaved: a cell's bounds for every pair of
/// the group lie together, so the pairs one check looks up after another share a cache line.
#[derive(Clone, Debug)]
struct Group {
    /// The two joints (indices) the pairs' relative poses depend on.
    joints: [usize; 2],
    lo: [f32; 2],
    dims: [usize; 2],
    /// Pairs in the group (the stride of `gap`).
    members: usize,
    /// Lower bounds on the gap (no margin) per cell and pair: `gap[cell * members + member]`, cells row-major
    /// over (first joint, second joint).
    gap: Vec<f32>,
}

impl Group {
    /// The cell of joint values `x` and `y` (the first and second joint), if on the grid.
    #[inline(always)]
    fn cell(&self, x: f32, y: f32) -> Option<usize> {
        let x = (x - self.lo[0]) / CELL;
        let y = (y - self.lo[1]) / CELL;
        // Also false for NaN.
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        self.cell_of(x, y)
    }

    /// The cell of grid coordinates `x` and `y` (not negative), if on the grid.
    #[inline(always)]
    fn cell_of(&self, x: f32, y: f32) -> Option<usize> {
        let (ix, iy) = (x as usize, y as usize);
        if ix >= self.dims[0] || iy >= self.dims[1] {
            return None;
        }
        Some(self.index(ix, iy))
    }

    /// The cell at grid indices `ix`, `iy` (on the grid).
    #[inline(always)]
    fn index(&self, ix: usize, iy: usize) -> usize {
        ix * self.dims[1] + iy
    }
}

/// Where one pair's bounds are.
#[derive(Clone, Copy, Debug)]
struct Slot {
    group: usize,
    member: usize,
    /// Whether a finger (whose offset depends on the opening) is in the pair.
    uses_opening: bool,
}

/// Tables for the first self-collision pairs of a robot (the arm's; pairs added later, with attached objects,
/// have none), built at one finger opening.
#[derive(Clone, Debug, Default)]
pub struct PairTables {
    /// Per self-collision pair, where its table is.
    tables: Vec<Option<Slot>>,
    groups: Vec<Group>,
    opening: f64,
}

impl PairTables {
    /// Tables for every pair of `g.self_pairs` whose relative pose depends on exactly two joints.
    pub fn build(g: &RobotGeometry) -> PairTables {
        let n = g.dof();
        let mut tables: Vec<Option<Slot>> = vec![None; g.self_pairs.len()];
        // Pairs grouped by their two joints: one forward kinematics per cell serves the group.
        let mut by_joints: Vec<(usize, Vec<usize>)> = Vec::new();
        for (i, &(a, b)) in g.self_pairs.iter().enumerate() {
            let (la, lb) = (&g.links[a as usize], &g.links[b as usize]);
            let (Some(ja), Some(jb)) = (la.joint, lb.joint) else { continue };
            if la.attached || lb.attached || ja.abs_diff(jb) != 2 || ja.max(jb) >= n {
                continue;
            }
            let x = ja.min(jb) + 1;
            match by_joints.iter_mut().find(|(gx, _)| *gx == x) {
                Some((_, v)) => v.push(i),
                None => by_joints.push((x, vec![i])),
            }
        }
        let mut frames = vec![Xf::IDENTITY; n];
        let mut q = vec![0f32; n];
        let mut proximal: Vec<(Vec3A, f32)> = Vec::new();
        let mut groups = Vec::new();
        for (x, pairs) in by_joints {
            let y = x + 1;
            let lo = [g.limits[x].0 as f32, g.limits[y].0 as f32];
            let dims = [
                (((g.limits[x].1 - g.limits[x].0) as f32 / CELL).ceil() as usize).max(1),
                (((g.limits[y].1 - g.limits[y].0) as f32 / CELL).ceil() as usize).max(1),
            ];
            let h = CELL / 2.0;
            let members = pairs.len();
            let mut gaps = vec![0.0; dims[0] * dims[1] * members];
            for ix in 0..dims[0] {
                for iy in 0..dims[1] {
                    q[x] = lo[0] + (ix as f32 + 0.5) * CELL;
                    q[y] = lo[1] + (iy as f32 + 0.5) * CELL;
                    g.joint_frames(&q, &mut frames);
                    let (ax, ay) = ((frames[x].t, frames[x].r.z_axis), (frames[y].t, frames[y].r.z_axis));
                    for (member, &i) in pairs.iter().enumerate() {
                        let (a, b) = g.self_pairs[i];
                        let (a, b) = (a as usize, b as usize);
                        // `d` is the distal link (moved by both joints).
                        let (p, d) = if g.links[a].joint < g.links[b].joint { (a, b) } else { (b, a) };
                        let (fp, fd) = (g.link_frame(p, &frames), g.link_frame(d, &frames));
                        let (lp, ld) = (&g.links[p], &g.links[d]);
                        proximal.clear();
                        proximal
                            .extend(g.spheres[lp.first..lp.first + lp.count].iter().map(|sp| (fp.apply(sp.c), sp.r)));
                        let mut gap = f32::INFINITY;
                        let (mut dx, mut ly) = (0f32, 0f32);
                        for sd in &g.spheres[ld.first..ld.first + ld.count] {
                            let c = fd.apply(sd.c);
                            dx = dx.max(axis_distance(c, ax) + sd.r);
                            ly = ly.max(axis_distance(c, ay) + sd.r);
                            for &(p, r) in &proximal {
                                gap = gap.min((c - p).length() - sd.r - r);
                            }
                        }
                        // (1e-5: room for f32 rounding.)
                        gaps[(ix * dims[1] + iy) * members + member] = gap - h * (dx + h * ly) - h * ly - 1e-5;
                    }
                }
            }
            for (member, &i) in pairs.iter().enumerate() {
                let (a, b) = g.self_pairs[i];
                let uses_opening = g.links[a as usize].slide.is_some() || g.links[b as usize].slide.is_some();
                tables[i] = Some(Slot { group: groups.len(), member, uses_opening });
            }
            groups.push(Group { joints: [x, y], lo, dims, members, gap: gaps });
        }
        PairTables { tables, groups, opening: g.opening }
    }

    /// Pair `i`'s group and slot, where it has a table at this opening.
    #[inline(always)]
    fn slot(&self, i: usize, opening: f64) -> Option<(&Group, Slot)> {
        let s = (*self.tables.get(i)?)?;
        if s.uses_opening && opening != self.opening {
            return None;
        }
        Some((&self.groups[s.group], s))
    }

    /// A proven lower bound on the gap (no margin) of self-collision pair `i` at `q`, where a table covers it
    /// (at the opening it was built for).
    #[inline]
    pub fn lower_bound(&self, i: usize, q: &[f32], opening: f64) -> Option<f32> {
        let (t, s) = self.slot(i, opening)?;
        let cell = t.cell(*q.get(t.joints[0])?, *q.get(t.joints[1])?)?;
        Some(t.gap[cell * t.members + s.member])
    }

    /// [`PairTables::lower_bound`] for the lanes `lanes` of [`Lane::N`] configurations (`q8[j]`: joint `j` in
    /// every lane): `None` where pair `i` has no table at this opening, else each lane's bound (the scalar
    /// lookup's, bit for bit: the cell comes from the same f32 division) and the lanes that have one (on the
    /// grid). The lanes' cells in pair `i`'s table are found once per batch and kept in `cells` (the pairs of
    /// a group share them): `cells` must be new for each batch.
    #[inline(always)]
    pub fn lower_bounds<F: Lane>(
        &self,
        i: usize,
        q8: &[F],
        opening: f64,
        lanes: u32,
        cells: &mut LaneCells,
    ) -> Option<(F, u32)> {
        let (t, s) = self.slot(i, opening)?;
        let (cell, on) = match cells.groups.get(s.group) {
            Some(Some(found)) => *found,
            _ => {
                let found = t.lane_cells(q8)?;
                if let Some(slot) = cells.groups.get_mut(s.group) {
                    *slot = Some(found);
                }
                found
            }
        };
        let have = lanes & on;
        // The lanes' entries (whole numbers in f32, exact: a table has far fewer than 2^24 entries).
        let idx = F::from_array(cell) * F::splat(t.members as f32) + F::splat(s.member as f32);
        Some((idx.gather_or(&t.gap, have, f32::NEG_INFINITY), have))
    }
}

/// Groups a batch looks up at most (one per joint: a group is named by its first joint).
const MAX_GROUPS: usize = super::checker::MAX_DOF;

/// A batch's cells in each group's table, found at the group's first lookup ([`PairTables::lower_bounds`]):
/// per lane its cell (a whole number in f32; 0 off the grid) and the lanes on the grid.
#[derive(Clone, Copy, Debug, Default)]
pub struct LaneCells {
    groups: [Option<([f32; MAX_LANES], u32)>; MAX_GROUPS],
}

impl Group {
    /// Every lane's cell (0 off the grid) and the lanes on the grid, for `q8` (joint `j` in every lane).
    #[inline(always)]
    fn lane_cells<F: Lane>(&self, q8: &[F]) -> Option<([f32; MAX_LANES], u32)> {
        let (qx, qy) = (q8.get(self.joints[0])?, q8.get(self.joints[1])?);
        let x = (*qx - F::splat(self.lo[0])) / F::splat(CELL);
        let y = (*qy - F::splat(self.lo[1])) / F::splat(CELL);
        // Lanes on the grid (false for NaN, as the scalar test): `x as usize < dims` is `x < dims` for x >= 0.
        let on = |v: F, dim: usize| v.simd_ge(F::zero()).to_bitmask() & v.simd_lt(F::splat(dim as f32)).to_bitmask();
        let have = on(x, self.dims[0]) & on(y, self.dims[1]) & F::ALL;
        // `index(x as usize, y as usize)` on the lanes, in f32: whole numbers below 2^24, so exact.
        let cell = x.trunc() * F::splat(self.dims[1] as f32) + y.trunc();
        Some((super::lanes::mask::<F>(have).select(cell, F::zero()).to_array(), have))
    }
}

/// Distance from `c` to the line through `axis.0` along the unit vector `axis.1`.
fn axis_distance(c: Vec3A, axis: (Vec3A, Vec3A)) -> f32 {
    let v = c - axis.0;
    (v - axis.1 * v.dot(axis.1)).length()
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::robot::RobotModel;

    /// Every table entry is a lower bound on the exact sphere-level gap anywhere in its cell: checked at random
    /// configurations, including the cells' corners, and the bounds are tight enough to be of use.
    #[test]
    fn table_bounds_never_exceed_the_exact_gap() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/franka_panda/panda.urdf");
        let model = RobotModel::load(&path).unwrap();
        let g = RobotGeometry::new(&model, 0.04, None).unwrap();
        let covered: Vec<usize> = (0..g.self_pairs.len()).filter(|&i| g.pair_tables.tables[i].is_some()).collect();
        assert!(covered.len() >= 4, "tables for {} pairs", covered.len());
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = g.dof();
        let mut frames = vec![Xf::IDENTITY; n];
        let (mut slack, mut samples) = (0f64, 0u32);
        for k in 0..20_000 {
            let mut q: Vec<f32> = g.limits.iter().map(|(lo, hi)| rng.random_range(*lo as f32..=*hi as f32)).collect();
            if k % 4 == 0 {
                // Snap the table joints to cell corners, the farthest points from a centre.
                for j in 0..n {
                    let lo = g.limits[j].0 as f32;
                    q[j] = (lo + ((q[j] - lo) / CELL).floor() * CELL + 1e-4).min(g.limits[j].1 as f32);
                }
            }
            g.joint_frames(&q, &mut frames);
            for &i in &covered {
                let (a, b) = g.self_pairs[i];
                let (a, b) = (a as usize, b as usize);
                let (fa, fb) = (g.link_frame(a, &frames), g.link_frame(b, &frames));
                let (la, lb) = (&g.links[a], &g.links[b]);
                let mut exact = f32::INFINITY;
                for sa in &g.spheres[la.first..la.first + la.count] {
                    for sb in &g.spheres[lb.first..lb.first + lb.count] {
                        exact = exact.min((fa.apply(sa.c) - fb.apply(sb.c)).length() - sa.r - sb.r);
                    }
                }
                let Some(bound) = g.pair_tables.lower_bound(i, &q, g.opening) else { continue };
                assert!(
                    bound <= exact,
                    "pair {} {}: bound {bound} above the exact gap {exact} at {q:?}",
                    la.name,
                    lb.name
                );
                slack += (exact - bound) as f64;
                samples += 1;
            }
        }
        let mean = slack / samples as f64;
        assert!(samples > 50_000 && mean < 0.02, "{samples} samples, mean slack {mean:.4} m");
        // Another opening: the finger pairs' tables no longer apply.
        let finger = covered.iter().copied().find(|&i| {
            let (a, b) = g.self_pairs[i];
            g.links[a as usize].slide.is_some() || g.links[b as usize].slide.is_some()
        });
        if let Some(i) = finger {
            let q = vec![0.0f32; n];
            assert!(g.pair_tables.lower_bound(i, &q, g.opening + 0.01).is_none());
        }
    }
}
