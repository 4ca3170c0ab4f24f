//! `kitchen-sim bench trajopt [FILES...]`: trajectory optimization on MotionBenchMaker problem sets and on the
//! joint-space queries the kitchen run poses. Per problem: the seed's QP (N = 50) time; RRT-Connect +
//! simplification (time, length, smoothness); collision-aware SCP from RRT-Connect's simplified path (as the
//! kitchen's `--motion trajopt` runs it) and, where that does not come back free, from the straight line (time
//! including RRT-Connect's); SCP from the line alone (12 QPs at most) for its own column. Every returned path
//! is re-checked here by sampling at fine resolution without margin. Smoothness is the sum of squared second differences
//! of the path resampled by arc length to 50 waypoints (lower is smoother), the same measure for both.

use std::time::Instant;

use super::bench_problems::{Problem, ProblemArgs};
use super::stats::{groups, median, print_json_lines};
use clap::Args;

use kitchen_sim::motion::{Budget, JointSpace, MotionValidator, PlannerKind, Query, SampledOnly, simplify};
use kitchen_sim::robot::RobotModel;
use kitchen_sim::trajopt::{self, TrajoptOptions};

#[derive(Args, Debug)]
pub struct BenchTrajoptArgs {
    #[command(flatten)]
    problems: ProblemArgs,
    /// Waypoints of the optimized trajectories.
    #[arg(long, default_value_t = 50)]
    waypoints: usize,
    /// Safety distance the optimizer keeps (m).
    #[arg(long, default_value_t = 0.02)]
    safety: f64,
    /// Only the first N problems of each file.
    #[arg(long)]
    limit: Option<usize>,
    /// One JSON object per problem, then one per scene and one overall.
    #[arg(long)]
    json: bool,
}

/// Resolution of every independent re-check (rad).
const FINE: f64 = 0.005;
/// QPs allowed when starting from the straight line (the default budget from RRT-Connect's path).
const LINE_ITERATIONS: usize = 12;
/// Waypoints paths are resampled to for the smoothness measure.
const SMOOTHNESS_N: usize = 50;

#[derive(Clone, Debug, Default, serde::Serialize)]
struct Row {
    scene: String,
    id: String,
    valid: bool,
    invalid_reason: Option<String>,
    seed_qp_us: f64,
    seed_qp_line_free: bool,
    rrt_solved: bool,
    rrt_us: f64,
    rrt_length: f64,
    rrt_smoothness: f64,
    line_free: bool,
    line_us: f64,
    line_iterations: usize,
    solved: bool,
    /// Which initialization gave the result: "line" or "rrt-connect".
    init: String,
    total_us: f64,
    iterations: usize,
    length: f64,
    smoothness: f64,
    min_distance: f64,
    /// The optimizer found nothing better than its (free) initial path and returned it.
    kept_initial: bool,
    /// Why SCP gave nothing usable, from either initialization.
    failure: Option<String>,
}

/// Sum of squared second differences of the path resampled by arc length.
fn second_difference_cost(path: &[Vec<f64>]) -> f64 {
    let r = trajopt::resample(path, SMOOTHNESS_N);
    r.windows(3).map(|w| (0..w[0].len()).map(|j| (w[2][j] - 2.0 * w[1][j] + w[0][j]).powi(2)).sum::<f64>()).sum()
}

/// Benchmarks problem number `index` (which also picks its random stream).
fn bench_one(index: usize, p: &Problem, model: &RobotModel, a: &BenchTrajoptArgs) -> Row {
    let space = JointSpace::new(&p.checker.robot().limits);
    let mut row = Row { scene: p.scene.clone(), id: p.id.clone(), ..Default::default() };
    let reason = if !space.contains(&p.start) {
        Some("start outside the joint limits of the robot (--urdf)".to_string())
    } else if !space.contains(&p.goal) {
        Some("goal outside the joint limits of the robot (--urdf)".to_string())
    } else if let Some(c) = p.checker.contact(&p.start) {
        Some(format!("start in collision: {c}"))
    } else {
        p.checker.contact(&p.goal).map(|c| format!("goal in collision: {c}"))
    };
    if let Some(r) = reason {
        row.invalid_reason = Some(r);
        return row;
    }
    row.valid = true;
    // Sampled, not advanced by clearances: independent of the validator inside the optimizer.
    let sampled = SampledOnly(&p.checker);
    let fine = MotionValidator::new(&sampled, FINE);
    let keeps_ends = |path: &[Vec<f64>]| path.first() == Some(&p.start) && path.last() == Some(&p.goal);
    let checked =
        |path: &[Vec<f64>]| keeps_ends(path) && path.iter().all(|q| space.contains(q)) && fine.path_valid(path);

    // The seed's program: what it would execute, with no idea of the obstacles.
    let t = Instant::now();
    let seed_qp = trajopt::seed_program(&p.checker.robot().limits, &p.start, &p.goal, 50, 0.01);
    row.seed_qp_us = t.elapsed().as_secs_f64() * 1e6;
    row.seed_qp_line_free = seed_qp.is_ok_and(|(path, _)| fine.path_valid(&path));

    // RRT-Connect + simplification, the sampling-based baseline (and the fallback initialization).
    let motion = MotionValidator::new(&p.checker, 0.03);
    let mut rng = a.problems.rng(index);
    let goals = vec![p.goal.clone()];
    let query = Query { start: &p.start, goals: &goals, budget: Budget::default(), record_tree: false, cancel: None };
    let mut planner = PlannerKind::RrtConnect.build(&space);
    let t = Instant::now();
    let rrt = planner
        .solve(&space, &motion, &query, &mut rng)
        .ok()
        .map(|(path, _)| simplify::simplify(&path, &motion, &mut rng, None).0);
    row.rrt_us = t.elapsed().as_secs_f64() * 1e6;
    if let Some(path) = rrt.as_ref().filter(|path| checked(path)) {
        row.rrt_solved = true;
        row.rrt_length = JointSpace::path_length(path);
        row.rrt_smoothness = second_difference_cost(path);
    }

    let opts = TrajoptOptions { waypoints: a.waypoints, safety: a.safety, ..Default::default() };
    let describe = |r: &Result<trajopt::TrajoptResult, trajopt::TrajoptError>| match r {
        Err(e) => e.to_string(),
        Ok(r) if !r.collision_free => format!("not collision-free (min distance {:.4} m)", r.min_distance),
        Ok(_) => "fails the fine re-check".to_string(),
    };
    // From the straight line, for the "line free" column and as the fallback initialization. It gets a
    // smaller budget: where it runs through obstacles it rarely comes free late.
    let line = vec![p.start.clone(), p.goal.clone()];
    let line_opts = TrajoptOptions { max_iterations: LINE_ITERATIONS, refinements: 1, ..opts.clone() };
    let t = Instant::now();
    let from_line = trajopt::optimize(&p.checker, &model.chain, &line, &line_opts);
    row.line_us = t.elapsed().as_secs_f64() * 1e6;
    let line_result = match &from_line {
        Ok(r) => {
            row.line_iterations = r.iterations;
            row.line_free = r.collision_free && checked(&r.path);
            row.line_free.then(|| r.clone())
        }
        Err(_) => None,
    };
    // The pipeline: RRT-Connect's simplified path first (what the kitchen's `--motion trajopt` optimizes; it
    // starts SCP in the right homotopy class, so it converges in fewer QPs than the line), the line where that
    // gives nothing. Its time includes RRT-Connect's.
    let mut result = None;
    let mut failures = Vec::new();
    // Time spent so far on the way to a result: RRT-Connect, then SCP from its path.
    row.total_us = row.rrt_us;
    match rrt.as_ref() {
        Some(init) => {
            let t = Instant::now();
            let from_rrt = trajopt::optimize(&p.checker, &model.chain, init, &opts);
            row.total_us += t.elapsed().as_secs_f64() * 1e6;
            match from_rrt {
                Ok(r) if r.collision_free && checked(&r.path) => {
                    row.init = "rrt-connect".into();
                    result = Some(r);
                }
                other => failures.push(format!("from RRT-Connect's path: {}", describe(&other))),
            }
        }
        None => failures.push("RRT-Connect found no path".into()),
    }
    if result.is_none() {
        match line_result {
            Some(r) => {
                row.init = "line".into();
                row.total_us += row.line_us;
                result = Some(r);
            }
            None => failures.push(format!("from the line: {}", describe(&from_line))),
        }
    }
    if result.is_none() {
        row.failure = Some(failures.join("; "));
    }
    if let Some(r) = result {
        row.solved = true;
        row.iterations = r.iterations;
        row.length = r.length;
        row.smoothness = second_difference_cost(&r.path);
        row.min_distance = r.min_distance;
        row.kept_initial = r.kept_initial;
    }
    row
}

pub fn run(a: &BenchTrajoptArgs) -> anyhow::Result<std::process::ExitCode> {
    if a.waypoints < 3 {
        anyhow::bail!("--waypoints must be 3 or more (got {})", a.waypoints);
    }
    if !(a.safety >= 0.0 && a.safety.is_finite()) {
        anyhow::bail!("--safety must be a finite distance of 0 or more (got {})", a.safety);
    }
    let (model, problems) = a.problems.load(0.0, a.limit)?;
    if !a.json {
        outln!(
            "bench trajopt: {} problems, {} waypoints, safety {} m, re-checked by sampling at {FINE} rad and 5 mm without margin, seed {}",
            problems.len(),
            a.waypoints,
            a.safety,
            a.problems.seed
        );
        outln!("{}", a.problems.describe_robot());
    }
    let bar =
        if a.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(problems.len() as u64) };
    let rows: Vec<Row> = problems
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let r = bench_one(i, p, &model, a);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let scenes = groups(rows.iter().map(|r| r.scene.as_str()));
    if a.json {
        print_json_lines(&rows)?;
    } else {
        outln!(
            "{:<16} {:>5} {:>8} {:>6} {:>6} {:>9} {:>6} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}",
            "scene",
            "valid",
            "seedQP",
            "line",
            "SCP",
            "SCP",
            "SCP",
            "RRTC+s",
            "RRTC+s",
            "length",
            "length",
            "smooth",
            "smooth",
            "shorter"
        );
        outln!(
            "{:<16} {:>5} {:>8} {:>6} {:>6} {:>9} {:>6} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}",
            "",
            "",
            "med us",
            "free",
            "solved",
            "med ms",
            "iters",
            "solved",
            "med ms",
            "SCP",
            "RRTC+s",
            "SCP",
            "RRTC+s",
            "smoother"
        );
    }
    let mut overall = (f64::NAN, f64::NAN);
    for sc in &scenes {
        let sel: Vec<&Row> = rows.iter().filter(|r| r.valid && (sc == "overall" || &r.scene == sc)).collect();
        let med =
            |f: &dyn Fn(&Row) -> f64, keep: &dyn Fn(&Row) -> bool| median(sel.iter().filter(|r| keep(r)).map(|r| f(r)));
        let solved = sel.iter().filter(|r| r.solved).count();
        let line = sel.iter().filter(|r| r.line_free).count();
        let rrt = sel.iter().filter(|r| r.rrt_solved).count();
        let both: Vec<&&Row> = sel.iter().filter(|r| r.solved && r.rrt_solved).collect();
        let shorter = both.iter().filter(|r| r.length <= r.rrt_length + 1e-9).count();
        let smoother = both.iter().filter(|r| r.smoothness <= r.rrt_smoothness + 1e-12).count();
        let seed_med = med(&|r| r.seed_qp_us, &|_| true);
        let scp_med = med(&|r| r.total_us / 1e3, &|r| r.solved);
        if sc == "overall" {
            overall = (seed_med, scp_med);
        }
        let both_med = |f: &dyn Fn(&Row) -> f64| median(both.iter().map(|r| f(r)));
        if a.json {
            outln!(
                "{}",
                serde_json::json!({"scene": sc, "valid": sel.len(), "seed_qp_median_us": seed_med,
                    "line_free": line, "solved": solved, "median_ms": scp_med,
                    "median_iterations": med(&|r| r.iterations as f64, &|r| r.solved),
                    "rrt_connect_solved": rrt, "rrt_connect_median_ms": med(&|r| r.rrt_us / 1e3, &|r| r.rrt_solved),
                    "median_length": both_med(&|r| r.length), "rrt_connect_median_length": both_med(&|r| r.rrt_length),
                    "median_smoothness": both_med(&|r| r.smoothness),
                    "rrt_connect_median_smoothness": both_med(&|r| r.rrt_smoothness),
                    "compared": both.len(), "shorter": shorter, "smoother": smoother})
            );
        } else {
            outln!(
                "{:<16} {:>5} {:>8.0} {:>6} {:>6} {:>9.1} {:>6.0} {:>9} {:>9.2} {:>9.3} {:>8.3} {:>8.4} {:>8.4} {:>3}/{:<4}",
                sc,
                sel.len(),
                seed_med,
                line,
                solved,
                scp_med,
                med(&|r| r.iterations as f64, &|r| r.solved),
                rrt,
                med(&|r| r.rrt_us / 1e3, &|r| r.rrt_solved),
                both_med(&|r| r.length),
                both_med(&|r| r.rrt_length),
                both_med(&|r| r.smoothness),
                both_med(&|r| r.rrt_smoothness),
                shorter.min(smoother),
                both.len()
            );
        }
    }
    if !a.json {
        for r in rows.iter().filter(|r| !r.valid) {
            outln!("  invalid: {} #{}: {}", r.scene, r.id, r.invalid_reason.as_deref().unwrap_or(""));
        }
        for r in rows.iter().filter(|r| r.valid && !r.solved) {
            outln!("  NOT SOLVED by SCP: {} #{}: {}", r.scene, r.id, r.failure.as_deref().unwrap_or(""));
        }
        let seed_free = rows.iter().filter(|r| r.valid && r.seed_qp_line_free).count();
        let valid = rows.iter().filter(|r| r.valid).count();
        outln!(
            "\nthe seed's QP (no obstacles) gives a collision-free path on {seed_free} of {valid} valid problems; \
             SCP from the line on {}, SCP overall on {} ({} of them the unchanged initial path)",
            rows.iter().filter(|r| r.line_free).count(),
            rows.iter().filter(|r| r.solved).count(),
            rows.iter().filter(|r| r.kept_initial).count()
        );
        outln!(
            "targets: seed QP at N = 50 median {:.0} us vs 5000 us target ({:.3}x); collision-aware median {:.1} ms vs 50 ms target ({:.2}x), cuRobo's GPU pipeline 31 ms ({:.2}x)",
            overall.0,
            overall.0 / 5000.0,
            overall.1,
            overall.1 / 50.0,
            overall.1 / 31.0
        );
        outln!(
            "(\"shorter smoother\": problems where the SCP path is both shorter and smoother than simplified RRT-Connect's)"
        );
    }
    Ok(std::process::ExitCode::SUCCESS)
}
