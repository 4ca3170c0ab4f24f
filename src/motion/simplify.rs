//! Path simplification: vertex reduction (drop a waypoint when its neighbours see each other) and random
//! shortcutting between points anywhere on the path (as OMPL's `shortcutPath`), then vertex reduction again.
//! Every new segment is checked by the motion validator; the result is never longer than the input.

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

/// Removes waypoints whose neighbours are joined by a valid straight edge.
pub fn reduce_vertices(path: &mut Path, motion: &MotionValidator<'_>) {
    let mut i = 0;
    while i + 2 < path.len() {
        if motion.edge_valid(&path[i], &path[i + 2]) {
            path.remove(i + 1);
        } else {
            i += 1;
        }
    }
}

/// A point at parameter `s` in [0, segments) along the path (segment index, fraction).
fn point_at(path: &Path, seg: usize, t: f64) -> Vec<f64> {
    let mut out = vec![0.0; path[0].len()];
    JointSpace::interpolate(&path[seg], &path[seg + 1], t, &mut out);
    out
}

/// Tries `attempts` random shortcuts between points on two different segments.
pub fn shortcut(path: &mut Path, motion: &MotionValidator<'_>, rng: &mut ChaCha8Rng, attempts: usize) {
    for _ in 0..attempts {
        let n = path.len();
        if n < 3 {
            return;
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
        if JointSpace::distance(&pa, &pb) + 1e-9 >= old {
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
    }
}

/// Vertex reduction, shortcutting (`attempts` tries, default a few per waypoint), vertex reduction.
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
    shortcut(&mut p, motion, rng, tries);
    reduce_vertices(&mut p, motion);
    let stats = SimplifyStats {
        time: t0.elapsed(),
        length_before: before,
        length_after: JointSpace::path_length(&p),
        waypoints_before,
        waypoints_after: p.len(),
    };
    (p, stats)
}
