//! Path simplification: greedy vertex reduction (from each kept waypoint, straight to the farthest later one it
//! sees), random shortcutting between points anywhere on the path (as OMPL's `shortcutPath`), then vertex
//! reduction again if a shortcut was taken. Every new segment is proved by the motion validator; the result is
//! never longer than the input.
//!
//! A proof costs about as much whether the edge saves a millimetre or a metre, so a shortcut is tried only
//! where it would shorten the stretch it replaces by at least [`MIN_GAIN`] of that stretch's length. On the
//! MotionBenchMaker set, a path took about 22 shortcuts, 25 us of proof each, and all but the first three or
//! four saved under half a percent of the path's length each; those are no longer proved.

use std::time::{Duration, Instant};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{JointSpace, MotionValidator, Path};

/// What simplification did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimplifyStats {
    pub time: Duration,
    pub length_before: f64,
    pub length_after: f64,
    pub waypoints_before: usize,
    pub waypoints_after: usize,
}

/// The smallest share of a replaced stretch's length a shortcut must save to be tried.
pub const MIN_GAIN: f64 = 0.05;

/// How many waypoints beyond the next one vertex reduction looks ahead from a kept waypoint: at most this many
/// failed edges per waypoint on long paths (on paths of up to this many waypoints plus two it is the whole
/// greedy search).
const LOOKAHEAD: usize = 32;

/// Greedy vertex reduction: from the first waypoint, straight to the farthest later waypoint it sees (trying
/// from `LOOKAHEAD` waypoints beyond the next one, or the path's end, back), and on from there.
/// The next waypoint is always kept reachable: the input's own edge, which is assumed valid.
pub fn reduce_vertices(path: &mut Path, motion: &MotionValidator<'_>) {
    let n = path.len();
    if n < 3 {
        return;
    }
    let mut keep = vec![0];
    let mut i = 0;
    while i + 1 < n {
        let farthest = (n - 1).min(i + 1 + LOOKAHEAD);
        let j = (i + 2..=farthest).rev().find(|&j| motion.edge_valid(&path[i], &path[j])).unwrap_or(i + 1);
        keep.push(j);
        i = j;
    }
    if keep.len() < n {
        let mut old = std::mem::take(path).into_iter().enumerate();
        *path = keep.iter().filter_map(|&j| old.find(|(k, _)| *k == j).map(|(_, q)| q)).collect();
    }
}

/// A point at parameter `s` in [0, segments) along the path (segment index, fraction).
fn point_at(path: &Path, seg: usize, t: f64) -> Vec<f64> {
    let mut out = vec![0.0; path[0].len()];
    JointSpace::interpolate(&path[seg], &path[seg + 1], t, &mut out);
    out
}

/// Tries `attempts` random shortcuts between points on two different segments, each only where it saves at
/// least [`MIN_GAIN`] of the stretch it replaces. Returns how many were taken.
pub fn shortcut(path: &mut Path, motion: &MotionValidator<'_>, rng: &mut ChaCha8Rng, attempts: usize) -> usize {
    let mut taken = 0;
    for _ in 0..attempts {
        let n = path.len();
        if n < 3 {
            break;
        }
        let mut a = rng.random_range(0..n - 1);
        let mut b = rng.random_range(0..n - 1);
        if a == b {
            continue;
        }
        if a > b {
            std::mem::swap(&mut a, &mut b);
        }
        let (ta, tb) = (rng.random::<f64>(), rng.random::<f64>());
        let pa = point_at(path, a, ta);
        let pb = point_at(path, b, tb);
        // Length of the detour being replaced.
        let mut old = JointSpace::distance(&pa, &path[a + 1]) + JointSpace::distance(&path[b], &pb);
        for k in a + 1..b {
            old += JointSpace::distance(&path[k], &path[k + 1]);
        }
        if JointSpace::distance(&pa, &pb) + 1e-9 >= old * (1.0 - MIN_GAIN) {
            continue;
        }
        if !motion.edge_valid(&pa, &pb) {
            continue;
        }
        let mut next: Path = path[..=a].to_vec();
        next.push(pa);
        next.push(pb);
        next.extend_from_slice(&path[b + 1..]);
        // Drop repeated points (ta = 0 or tb = 1 reproduce a waypoint).
        next.dedup_by(|x, y| JointSpace::distance(x, y) < 1e-12);
        *path = next;
        taken += 1;
    }
    taken
}

/// Vertex reduction, shortcutting (`attempts` tries, by default 20 plus 10 per waypoint left), and vertex
/// reduction again if a shortcut changed the path.
pub fn simplify(
    path: &Path,
    motion: &MotionValidator<'_>,
    rng: &mut ChaCha8Rng,
    attempts: Option<usize>,
) -> (Path, SimplifyStats) {
    let t0 = Instant::now();
    let mut p = path.clone();
    let before = JointSpace::path_length(&p);
    let waypoints_before = p.len();
    reduce_vertices(&mut p, motion);
    let tries = attempts.unwrap_or(20 + 10 * p.len());
    if shortcut(&mut p, motion, rng, tries) > 0 {
        reduce_vertices(&mut p, motion);
    }
    let stats = SimplifyStats {
        time: t0.elapsed(),
        length_before: before,
        length_after: JointSpace::path_length(&p),
        waypoints_before,
        waypoints_after: p.len(),
    };
    (p, stats)
}
