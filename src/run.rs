//! The main run. For now: hold the home pose while the scene settles, then a **scripted joint-space sweep**
//! (seeded offsets around home, smooth interpolation within the velocity limits) that shows the motors track,
//! then hold again. The planners replace the sweep once task execution exists.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::record::{Level, Outcome, Recorder};
use crate::sim::Sim;

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Total simulated time (s).
    pub duration: f64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Settling time before the sweep (s).
    pub settle: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { duration: 8.0, seed: 0, settle: 0.5 }
    }
}

/// What a run measured.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub sim_time: f64,
    pub steps: u64,
    pub wall_time: f64,
    pub real_time_factor: f64,
    /// Largest |target - position| over the arm joints at the end of each hold (rad).
    pub hold_error: f64,
    /// Largest |target - position| while sweeping (rad).
    pub sweep_tracking_error: f64,
    pub interrupted: bool,
    pub state_hash: u64,
    pub outcome: Outcome,
}

/// A smooth point-to-point profile: `s(t)` rises from 0 to 1 with zero velocity and acceleration at both ends
/// (quintic), so the feed-forward velocity is exact.
fn quintic(u: f64) -> (f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
    let ds = 30.0 * u * u * (1.0 - u) * (1.0 - u);
    (s, ds)
}

/// The sweep's waypoints: home, three seeded configurations near home (within the joint limits), home.
pub fn sweep_waypoints(sim: &Sim, home: &[f64], seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![home.to_vec()];
    for _ in 0..3 {
        let q: Vec<f64> = sim
            .model()
            .limits()
            .zip(home)
            .map(|(l, h)| (h + rng.random_range(-0.35..0.35)).clamp(l.lower + 0.05, l.upper - 0.05))
            .collect();
        out.push(q);
    }
    out.push(home.to_vec());
    out
}

/// Runs the settle / sweep / hold script. Stops early (and says so) when `cancel` is set.
pub fn run_sweep(
    sim: &mut Sim,
    rec: &mut Recorder,
    opts: &RunOptions,
    cancel: &AtomicBool,
    mut progress: impl FnMut(&str),
) -> RunReport {
    let wall = Instant::now();
    let home = sim.arm_positions();
    let dt = sim.dt();
    let total_steps = (opts.duration / dt).round() as u64;
    let waypoints = sweep_waypoints(sim, &home, opts.seed);
    // Segment durations: the slowest joint at 50 % of its velocity limit (quintic peak speed is 1.875x mean).
    let vmax: Vec<f64> = sim.model().limits().map(|l| l.velocity * 0.5).collect();
    let mut segments = Vec::new();
    for w in waypoints.windows(2) {
        let t = w[0].iter().zip(&w[1]).zip(&vmax).map(|((a, b), v)| 1.875 * (b - a).abs() / v).fold(0.3f64, f64::max);
        segments.push((w[0].clone(), w[1].clone(), t));
    }
    let sweep_start = opts.settle;
    let sweep_len: f64 = segments.iter().map(|s| s.2).sum();
    rec.sample(sim, true);
    rec.log(Level::Info, "holding the home pose while the scene settles");
    progress(&format!("settle: holding home for {:.2} s", opts.settle));
    let mut hold_error = 0.0f64;
    let mut sweep_err = 0.0f64;
    let mut phase = 0;
    let mut interrupted = false;
    let mut q = vec![0.0; home.len()];
    let mut qd = vec![0.0; home.len()];
    for _ in 0..total_steps {
        if cancel.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let t = sim.time();
        if t >= sweep_start && t < sweep_start + sweep_len {
            if phase == 0 {
                hold_error = hold_error.max(max_error(sim));
                phase = 1;
                rec.log(Level::Info, "scripted joint-space sweep (a motor demonstration; planners replace it later)");
                progress(&format!(
                    "sweep: scripted joint-space sweep through {} seeded waypoints, {:.2} s",
                    waypoints.len() - 2,
                    sweep_len
                ));
            }
            let mut tau = t - sweep_start;
            for (a, b, d) in &segments {
                if tau <= *d {
                    let (s, ds) = quintic(tau / d);
                    for j in 0..q.len() {
                        q[j] = a[j] + (b[j] - a[j]) * s;
                        qd[j] = (b[j] - a[j]) * ds / d;
                    }
                    break;
                }
                tau -= d;
            }
            sim.set_arm_trajectory_point(&q, &qd);
            sweep_err = sweep_err.max(max_error(sim));
        } else if phase == 1 && t >= sweep_start + sweep_len {
            phase = 2;
            sim.set_arm_targets(&home);
            rec.log(Level::Info, "sweep done; holding home");
            progress("hold: back at home");
        }
        sim.step();
        rec.sample(sim, false);
    }
    hold_error = hold_error.max(max_error(sim));
    rec.sample(sim, true);
    let wall_time = wall.elapsed().as_secs_f64();
    let sim_time = sim.time();
    let stable = sim.check_stable();
    let (success, reason) = match (&stable, interrupted) {
        (Err(e), _) => (false, e.to_string()),
        (Ok(()), true) => (false, format!("interrupted at t = {sim_time:.3} s")),
        (Ok(()), false) => (true, "the scripted sweep completed".to_string()),
    };
    let summary = vec![
        format!("sim time {sim_time:.3} s, {} steps", sim.steps()),
        format!("wall time {wall_time:.3} s, real-time factor {:.1}x", sim_time / wall_time.max(1e-9)),
        format!("max hold error {hold_error:.2e} rad, max sweep tracking error {sweep_err:.2e} rad"),
    ];
    RunReport {
        sim_time,
        steps: sim.steps(),
        wall_time,
        real_time_factor: sim_time / wall_time.max(1e-9),
        hold_error,
        sweep_tracking_error: sweep_err,
        interrupted,
        state_hash: sim.state_hash(),
        outcome: Outcome { success, reason, summary },
    }
}

fn max_error(sim: &Sim) -> f64 {
    sim.arm_positions().iter().zip(sim.arm_targets()).map(|(q, t)| (q - t).abs()).fold(0.0, f64::max)
}
