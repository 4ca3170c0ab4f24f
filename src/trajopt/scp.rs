//! Collision-aware trajectory optimization by sequential convex programming, in the style of TrajOpt (Schulman
//! et al.): at each iteration the signed distances between the robot's primitives and the obstacles are
//! linearized at every waypoint, hinge penalties with slack variables keep them above a safety distance, and a
//! QP (clarabel) is solved inside an L-infinity trust region. A step is accepted or the region shrunk by the
//! ratio of the actual to the predicted improvement of the exact merit
//! `sum |q_{i+1} - q_i|^2 + w * sum |q_{i+1} - 2 q_i + q_{i-1}|^2 + mu * sum max(0, d_safe - d)`; the penalty
//! `mu` grows until the trajectory keeps the safety distance. Continuous-time safety: the converged trajectory is checked between the waypoints by the
//! conservative-advancement motion validator; where a segment touches, distance samples are added inside it
//! (where it first touches and either side) and the optimization resumes.

use super::distance::{Distance, DistanceModel};
use super::qp::{Qp, QpError};
use super::{TrajoptError, TrajoptOptions, TrajoptResult};
use crate::collision::CollisionChecker;
use crate::motion::{JointSpace, MotionValidator};
use crate::robot::chain::Chain;

/// Sum of squared differences between neighbouring waypoints.
fn smoothness(x: &[Vec<f64>]) -> f64 {
    x.windows(2).map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (b - a) * (b - a)).sum::<f64>()).sum()
}

/// The configurations whose distances are constrained at first: every waypoint but the (fixed) ends, as
/// (first waypoint, weight on it, second waypoint, weight on it); points inside segments are added later.
fn samples(n: usize) -> Vec<(usize, f64, usize, f64)> {
    (1..n - 1).map(|i| (i, 1.0, i, 0.0)).collect()
}

fn at(x: &[Vec<f64>], s: &(usize, f64, usize, f64)) -> Vec<f64> {
    x[s.0].iter().zip(&x[s.2]).map(|(a, b)| s.1 * a + s.3 * b).collect()
}

struct Scp<'a> {
    checker: &'a CollisionChecker,
    chain: &'a Chain,
    model: DistanceModel,
    opts: &'a TrajoptOptions,
    space: JointSpace,
    samples: Vec<(usize, f64, usize, f64)>,
    /// Distances below this are linearized and penalized.
    within: f64,
}

/// The linearized distances at one trajectory, per sample, with their total hinge violation and minimum:
/// computed once per iterate and used both for its merit and for the QP linearized around it.
struct Eval {
    /// (sample index, distance).
    distances: Vec<(usize, Distance)>,
    violation: f64,
    min_distance: f64,
}

impl Scp<'_> {
    fn evaluate(&self, x: &[Vec<f64>]) -> Eval {
        let mut distances = Vec::new();
        let (mut violation, mut min_distance) = (0.0, self.within);
        for (k, s) in self.samples.iter().enumerate() {
            for d in self.model.distances(self.checker, self.chain, &at(x, s), self.within) {
                violation += (self.opts.safety - d.dist).max(0.0);
                min_distance = min_distance.min(d.dist);
                distances.push((k, d));
            }
        }
        Eval { distances, violation, min_distance }
    }

    /// The objective: squared first differences and weighted squared second differences.
    fn objective(&self, x: &[Vec<f64>]) -> f64 {
        let w = self.opts.acceleration_weight;
        let acc = if w > 0.0 {
            x.windows(3)
                .map(|t| (0..t[0].len()).map(|j| (t[2][j] - 2.0 * t[1][j] + t[0][j]).powi(2)).sum::<f64>())
                .sum()
        } else {
            0.0
        };
        smoothness(x) + w * acc
    }

    fn merit(&self, x: &[Vec<f64>], e: &Eval, mu: f64) -> f64 {
        self.objective(x) + mu * e.violation
    }

    /// The convexified problem around `xb` (its distances `eb`): returns the new waypoints and the model's
    /// merit.
    fn step(&self, xb: &[Vec<f64>], eb: &Eval, mu: f64, trust: f64) -> Result<(Vec<Vec<f64>>, f64), QpError> {
        let n = xb.len();
        let d = xb[0].len();
        let var = |i: usize, j: usize| i * d + j;
        let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::with_capacity(eb.distances.len());
        for (k, dist) in &eb.distances {
            let s = &self.samples[*k];
            // dist + g . (q - qb) >= safety - t   <=>   -g . q - t <= dist - g . qb - safety
            let mut row = Vec::with_capacity(2 * d + 1);
            let mut rhs = dist.dist - self.opts.safety;
            for (w, i) in [(s.1, s.0), (s.3, s.2)] {
                if w == 0.0 {
                    continue;
                }
                for j in 0..d {
                    let g = w * dist.grad[j];
                    row.push((var(i, j), -g));
                    rhs -= g * xb[i][j];
                }
            }
            rows.push((row, rhs));
        }
        let slacks = rows.len();
        // Each QP is only a step of the outer iteration: 1e-5 is ample (and about a fifth faster than 1e-7).
        let mut qp = Qp::new(n * d + slacks).with_tolerance(1e-5);
        for i in 0..n - 1 {
            for j in 0..d {
                qp.add_square_difference(var(i, j), var(i + 1, j), 1.0);
            }
        }
        if self.opts.acceleration_weight > 0.0 {
            for i in 1..n - 1 {
                for j in 0..d {
                    let terms = [(var(i - 1, j), 1.0), (var(i, j), -2.0), (var(i + 1, j), 1.0)];
                    qp.add_square(&terms, self.opts.acceleration_weight);
                }
            }
        }
        for j in 0..d {
            qp.eq(vec![(var(0, j), 1.0)], xb[0][j]);
            qp.eq(vec![(var(n - 1, j), 1.0)], xb[n - 1][j]);
        }
        for i in 1..n - 1 {
            for j in 0..d {
                let lo = (xb[i][j] - trust).max(self.space.lower[j]);
                let hi = (xb[i][j] + trust).min(self.space.upper[j]);
                qp.bounds(var(i, j), lo, hi);
            }
        }
        if let Some(m) = self.opts.max_step {
            for i in 0..n - 1 {
                for j in 0..d {
                    qp.le(vec![(var(i + 1, j), 1.0), (var(i, j), -1.0)], m);
                    qp.le(vec![(var(i, j), 1.0), (var(i + 1, j), -1.0)], m);
                }
            }
        }
        for (k, (mut row, rhs)) in rows.into_iter().enumerate() {
            let t = n * d + k;
            row.push((t, -1.0));
            qp.le(row, rhs);
            qp.le(vec![(t, -1.0)], 0.0);
            qp.add_q(t, mu);
        }
        let sol = qp.solve()?;
        // The ends are fixed by equality rows: keep them bit for bit; keep the rest inside the limits the
        // interior-point solution meets only to its tolerance.
        let x: Vec<Vec<f64>> = (0..n)
            .map(|i| match i {
                0 => xb[0].clone(),
                i if i == n - 1 => xb[n - 1].clone(),
                _ => self.space.clamp(&sol.x[i * d..(i + 1) * d]),
            })
            .collect();
        let model = self.objective(&x) + mu * sol.x[n * d..].iter().map(|t| t.max(0.0)).sum::<f64>();
        Ok((x, model))
    }
}

/// Where a segment first leaves the free space, as a fraction of it, at the validator's resolution.
fn first_contact(motion: &MotionValidator<'_>, a: &[f64], b: &[f64]) -> Option<f64> {
    let steps = motion.segments(a, b).max(1);
    let mut q = vec![0.0; a.len()];
    (1..=steps).map(|k| k as f64 / steps as f64).find(|&u| {
        JointSpace::interpolate(a, b, u, &mut q);
        !motion.is_valid(&q)
    })
}

/// Optimizes a path between its fixed first and last waypoints.
///
/// The distances are constrained at the waypoints; when the independent check then
/// still finds a segment in collision, samples are added where it first touches and the optimization goes on
/// (up to `opts.refinements` times). If no collision-free trajectory comes out but the initial path was free,
/// the initial path is returned (`kept_initial`).
pub fn optimize(
    checker: &CollisionChecker,
    chain: &Chain,
    init: Vec<Vec<f64>>,
    opts: &TrajoptOptions,
) -> Result<TrajoptResult, TrajoptError> {
    let t0 = std::time::Instant::now();
    let n = init.len();
    let space = JointSpace::new(&checker.robot().limits);
    let mut scp = Scp {
        checker,
        chain,
        model: DistanceModel::new(checker),
        opts,
        space,
        samples: samples(n),
        within: opts.safety + opts.check_distance,
    };
    let motion = MotionValidator::new(checker, opts.check_resolution);
    let mut x = init.clone();
    let mut mu = opts.penalty;
    let mut trust = opts.trust_region;
    let (mut iterations, mut qp_solves) = (0usize, 0usize);
    let mut budget = opts.max_iterations;
    let mut refinements = 0;
    let mut ex = scp.evaluate(&x);
    let collision_free = loop {
        let mut merit = scp.merit(&x, &ex, mu);
        'outer: loop {
            // Inner loop: improve the merit at this penalty.
            loop {
                if iterations >= budget {
                    break 'outer;
                }
                iterations += 1;
                let (cand, model) = match scp.step(&x, &ex, mu, trust) {
                    Ok(r) => r,
                    Err(QpError::Infeasible) => {
                        return Err(TrajoptError::Infeasible("the convexified problem has no solution".into()));
                    }
                    Err(QpError::Solver(m)) => return Err(TrajoptError::Solver(m)),
                };
                qp_solves += 1;
                let ec = scp.evaluate(&cand);
                let new_merit = scp.merit(&cand, &ec, mu);
                let predicted = merit - model;
                let actual = merit - new_merit;
                let ratio = if predicted.abs() < 1e-12 { 0.0 } else { actual / predicted };
                if actual > 0.0 && ratio > 0.1 {
                    x = cand;
                    ex = ec;
                    let converged = actual < opts.tolerance * merit.max(1e-9) + 1e-9;
                    merit = new_merit;
                    if ratio > 0.75 {
                        trust = (trust * 1.5).min(opts.trust_region * 4.0);
                    } else if ratio < 0.25 {
                        trust *= 0.5;
                    }
                    if converged {
                        break;
                    }
                } else {
                    trust *= 0.5;
                    if trust < 1e-4 || predicted < 1e-9 {
                        break;
                    }
                }
            }
            if ex.violation <= opts.violation_tolerance || mu >= opts.max_penalty {
                break;
            }
            mu *= 10.0;
            trust = trust.max(opts.trust_region * 0.5);
            merit = scp.merit(&x, &ex, mu);
        }
        // Independently: the whole trajectory, between the waypoints too, against the collision checker.
        let touching: Vec<(usize, f64)> = (0..n - 1)
            .filter(|&i| !motion.edge_valid(&x[i], &x[i + 1]))
            .map(|i| (i, first_contact(&motion, &x[i], &x[i + 1]).unwrap_or(0.5)))
            .collect();
        if touching.is_empty() {
            break true;
        }
        if refinements >= opts.refinements {
            break false;
        }
        refinements += 1;
        for (i, u) in touching {
            for v in [u - 0.1, u, u + 0.1] {
                let v = v.clamp(0.0, 1.0);
                scp.samples.push((i, 1.0 - v, i + 1, v));
            }
        }
        budget = iterations + opts.max_iterations / 2;
        trust = trust.max(opts.trust_region * 0.5);
        ex = scp.evaluate(&x);
    };
    let kept_initial = !collision_free && motion.path_valid(&init);
    if kept_initial {
        x = init;
        ex = scp.evaluate(&x);
    }
    let (violation, min_distance) = (ex.violation, ex.min_distance);
    Ok(TrajoptResult {
        smoothness: smoothness(&x),
        length: JointSpace::path_length(&x),
        path: x,
        iterations,
        qp_solves,
        refinements,
        kept_initial,
        violation,
        min_distance,
        collision_free: collision_free || kept_initial,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
