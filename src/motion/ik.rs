//! Inverse kinematics for the TCP: damped least squares with an adaptive damping factor (Levenberg-Marquardt),
//! joint limits enforced by clamping, seeded random restarts, and optionally a collision-free requirement;
//! and straight Cartesian moves as sequences of IK solutions with continuity enforced.

use nalgebra::{Matrix6, Vector6};
use rand_chacha::ChaCha8Rng;

use super::{BATCH, JointSpace, Path, ValidityChecker};
use crate::math::{DQuat, DVec3, Iso, rotation_vector};
use crate::robot::Chain;

/// IK settings.
#[derive(Clone, Debug)]
pub struct IkOptions {
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Orientation tolerance (rad).
    pub rotation_tolerance: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Random restarts after the seeded attempt.
    pub restarts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { position_tolerance: 1e-5, rotation_tolerance: 1e-4, max_iterations: 100, restarts: 60 }
    }
}

/// A converged IK solution.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub position_error: f64,
    pub rotation_error: f64,
    /// Attempts used (1 = converged from the seed).
    pub attempts: usize,
}

/// Why IK failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("no IK solution within {attempts} attempts (best position error {best_position:.2e} m)")]
    NoSolution { attempts: usize, best_position: f64 },
    #[error("IK found solutions, but every one was in collision")]
    InCollision,
    #[error("the Cartesian path breaks at step {step} of {steps}: {reason}")]
    CartesianBroken { step: usize, steps: usize, reason: String },
}

fn pose_error(tip: &Iso, target: &Iso) -> Vector6<f64> {
    let dp = target.translation - tip.translation;
    let dr = rotation_vector(target.rotation * tip.rotation.conjugate());
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// One damped-least-squares descent from `q`; returns the final errors.
fn descend(chain: &Chain, target: &Iso, q: &mut [f64], opts: &IkOptions) -> (f64, f64) {
    let n = chain.dof();
    let mut frames = vec![Iso::IDENTITY; n];
    let mut jac = vec![[0.0; 6]; n];
    let mut lambda = 1e-2;
    chain.joint_frames(q, &mut frames);
    let mut tip = chain.tip_from_frames(&frames);
    let mut e = pose_error(&tip, target);
    let mut err = e.norm_squared();
    let mut trial = q.to_vec();
    for _ in 0..opts.max_iterations {
        let (pe, re) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if pe < opts.position_tolerance && re < opts.rotation_tolerance {
            return (pe, re);
        }
        chain.jacobian_from_frames(&frames, &tip, &mut jac);
        // (J J^T + lambda^2 I) y = e, dq = J^T y.
        let mut jjt = Matrix6::<f64>::zeros();
        for col in &jac {
            for r in 0..6 {
                for c in 0..6 {
                    jjt[(r, c)] += col[r] * col[c];
                }
            }
        }
        for d in 0..6 {
            jjt[(d, d)] += lambda * lambda;
        }
        let Some(chol) = jjt.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let y = chol.solve(&e);
        let mut dq: Vec<f64> = jac.iter().map(|col| (0..6).map(|r| col[r] * y[r]).sum()).collect();
        let m = dq.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if m > 0.4 {
            for v in &mut dq {
                *v *= 0.4 / m;
            }
        }
        for i in 0..n {
            let l = &chain.joints[i].limits;
            trial[i] = (q[i] + dq[i]).clamp(l.lower, l.upper);
        }
        chain.joint_frames(&trial, &mut frames);
        let t_tip = chain.tip_from_frames(&frames);
        let t_e = pose_error(&t_tip, target);
        let t_err = t_e.norm_squared();
        if t_err < err {
            q.copy_from_slice(&trial);
            tip = t_tip;
            e = t_e;
            err = t_err;
            lambda = (lambda * 0.5).max(1e-5);
        } else {
            lambda *= 4.0;
            chain.joint_frames(q, &mut frames);
            if lambda > 1e3 {
                break;
            }
        }
    }
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

/// Solves for a configuration whose TCP (the chain's tip, in the chain's root frame) is at `target`.
/// The first attempt starts at `seed`; restarts start at random configurations drawn from `rng`.
pub fn solve_ik(
    chain: &Chain,
    target: &Iso,
    seed: &[f64],
    opts: &IkOptions,
    rng: &mut ChaCha8Rng,
    validity: Option<&dyn ValidityChecker>,
) -> Result<IkSolution, IkError> {
    let space = JointSpace::new(&chain.joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect::<Vec<_>>());
    let mut q: Vec<f64> = seed.iter().zip(&space.lower).zip(&space.upper).map(|((v, l), u)| v.clamp(*l, *u)).collect();
    let mut best = f64::INFINITY;
    let mut collided = false;
    for attempt in 0..=opts.restarts {
        if attempt > 0 {
            space.sample(rng, &mut q);
        }
        let (pe, re) = descend(chain, target, &mut q, opts);
        best = best.min(pe);
        if pe < opts.position_tolerance && re < opts.rotation_tolerance {
            if let Some(v) = validity
                && !v.is_valid(&q)
            {
                collided = true;
                continue;
            }
            return Ok(IkSolution { q, position_error: pe, rotation_error: re, attempts: attempt + 1 });
        }
    }
    if collided {
        Err(IkError::InCollision)
    } else {
        Err(IkError::NoSolution { attempts: opts.restarts + 1, best_position: best })
    }
}

/// Options of a straight-line Cartesian move.
#[derive(Clone, Debug)]
pub struct CartesianOptions {
    /// Distance between waypoints (m).
    pub step: f64,
    /// Rotation between waypoints (rad).
    pub rotation_step: f64,
    /// Largest joint change allowed between consecutive waypoints (rad): larger means a branch switch.
    pub max_joint_jump: f64,
}

impl Default for CartesianOptions {
    fn default() -> Self {
        CartesianOptions { step: 0.01, rotation_step: 0.05, max_joint_jump: 0.2 }
    }
}

/// A straight-line TCP move from the pose at `start` to `target` (position interpolated linearly, orientation
/// by slerp), as joint waypoints each solved from the previous one; fails where continuity or validity breaks.
pub fn cartesian_path(
    chain: &Chain,
    start: &[f64],
    target: &Iso,
    opts: &CartesianOptions,
    validity: Option<&dyn ValidityChecker>,
) -> Result<Path, IkError> {
    let from = chain.tip_pose(start);
    let dist = (target.translation - from.translation).length();
    let ang = crate::math::angle_between(from.rotation, target.rotation);
    let steps = ((dist / opts.step).ceil() as usize).max((ang / opts.rotation_step).ceil() as usize).max(1);
    let ik = IkOptions { restarts: 0, max_iterations: 60, ..Default::default() };
    let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut path = vec![start.to_vec()];
    let mut q = start.to_vec();
    // Waypoints are checked for collision BATCH at a time (the first colliding one is reported, before any
    // later failure to solve).
    let mut checked = 1;
    let check = |path: &Path, checked: &mut usize| -> Result<(), IkError> {
        let Some(v) = validity else { return Ok(()) };
        let dof = start.len();
        while *checked < path.len() {
            let batch = &path[*checked..path.len().min(*checked + BATCH)];
            let flat: Vec<f64> = batch.concat();
            let free = v.valid_mask(dof, &flat);
            if let Some(i) = (0..batch.len()).find(|i| free >> i & 1 == 0) {
                return Err(IkError::CartesianBroken {
                    step: *checked + i,
                    steps,
                    reason: "the waypoint is in collision".into(),
                });
            }
            *checked += batch.len();
        }
        Ok(())
    };
    for k in 1..=steps {
        let t = k as f64 / steps as f64;
        let p: DVec3 = from.translation.lerp(target.translation, t);
        let r: DQuat = from.rotation.slerp(target.rotation, t);
        let goal = Iso::new(p, r);
        let broken = match solve_ik(chain, &goal, &q, &ik, &mut rng, None) {
            Err(e) => Some(e.to_string()),
            Ok(s) => {
                let jump = s.q.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                q = s.q;
                (jump > opts.max_joint_jump).then(|| format!("a joint jumps {jump:.3} rad"))
            }
        };
        if let Some(reason) = broken {
            check(&path, &mut checked)?;
            return Err(IkError::CartesianBroken { step: k, steps, reason });
        }
        path.push(q.clone());
        if path.len() - checked == BATCH {
            check(&path, &mut checked)?;
        }
    }
    check(&path, &mut checked)?;
    Ok(path)
}
