//! `kitchen-sim bench motion FILES...`: the sampling-based planners on MotionBenchMaker problem sets and on the
//! kitchen run's own queries (home to each action's pose; their own row, outside the overall figures). Per
//! problem: validity (start and goal within the robot's joint limits and collision-free), planning time of the
//! whole call (the fastest of `--repeat` runs from scratch, which must return the same path; the first runs'
//! median is printed too), simplification time, path length before and after, configuration checks; every
//! path is re-checked by sampling at 5x finer resolution without the planning margin. Per scene and overall: medians and 95th percentiles,
//! beside the VAMP and OMPL figures of the benchmark's README.

use std::time::{Duration, Instant};

use super::bench_problems::ProblemArgs;
use super::stats::{groups, percentile, print_json_lines};
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use kitchen_sim::collision::{CollisionChecker, Simd};
use kitchen_sim::motion::{Budget, JointSpace, MotionValidator, PlannerKind, Query, SampledOnly, simplify};

#[derive(Args, Debug)]
pub struct BenchMotionArgs {
    #[command(flatten)]
    problems: ProblemArgs,
    #[arg(long, value_enum, default_value = "rrt-connect")]
    planner: PlannerKind,
    /// Simplify every path (vertex reduction and shortcutting).
    #[arg(long)]
    simplify: bool,
    /// Collision margin added to the robot's spheres while planning (m).
    #[arg(long, default_value_t = 0.0, value_parser = super::numbers::in_range_f32(0.0..=0.2))]
    margin: f32,
    /// Edge checking resolution (rad, joint-space length between checks; the independent re-check samples at
    /// a fifth of it).
    #[arg(long, default_value_t = 0.03, value_parser = super::numbers::in_range(0.001..=0.5, false))]
    resolution: f64,
    /// One JSON object per problem, then one per scene and one overall.
    #[arg(long)]
    json: bool,
    /// Plan each problem this many times (fresh validator and generator each time, so the same plan) and
    /// time it by its fastest run: on a shared machine the slower runs measure the neighbours.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=1000))]
    repeat: u32,
    /// Planning time limit per problem and run (s); a problem not solved within it counts as not solved.
    #[arg(long, default_value_t = 10.0, value_parser = super::numbers::in_range(0.0..=3600.0, true))]
    time_limit: f64,
    /// Planner iterations per problem and run, at most.
    #[arg(long, default_value_t = 200_000, value_parser = super::numbers::count(1..=100_000_000))]
    max_iterations: usize,
    /// The lanes the batched checks run on (default: what the CPU offers, as `Simd::detect` chooses). The
    /// answers, and so the paths, are the same on each; only the speed differs.
    #[arg(long, value_enum)]
    lanes: Option<Simd>,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
struct Row {
    scene: String,
    id: String,
    valid: bool,
    invalid_reason: Option<String>,
    solved: bool,
    /// Fastest of the repeated runs.
    plan_us: f64,
    /// The first run.
    plan_us_first: f64,
    /// Whether every repeated run returned the first run's path.
    repeatable: bool,
    simplify_us: f64,
    /// The whole call: the validator's and planner's set-up, planning and (with --simplify) simplification, timed
    /// as one; the fastest of the runs.
    whole_us: f64,
    length: f64,
    length_simplified: f64,
    waypoints: usize,
    configuration_checks: u64,
    edges: u64,
    /// Edges the planner added after their cheap checks and cut when their proof failed (lazy RRT-Connect).
    cut_edges: u64,
    path_checked: bool,
}

pub fn run(a: &BenchMotionArgs) -> anyhow::Result<std::process::ExitCode> {
    let (_, mut problems) = a.problems.load(a.margin, None)?;
    if let Some(simd) = a.lanes {
        use clap::ValueEnum;
        let name = |s: &Simd| s.to_possible_value().map_or_else(String::new, |v| v.get_name().to_string());
        for p in &mut problems {
            if !p.checker.set_simd(simd) {
                let offered: Vec<String> = Simd::value_variants().iter().filter(|s| s.available()).map(name).collect();
                anyhow::bail!(
                    "--lanes {}: this CPU cannot run them (it offers: {}); pick another or leave --lanes out",
                    name(&simd),
                    offered.join(", ")
                );
            }
        }
    }
    let mut rows: Vec<Row> = Vec::new();
    let mut check_cost_ns: Vec<f64> = Vec::new();
    // Batched check costs a configuration, in batches of 8 and of 16 (on the lanes chosen, and on the
    // build's own).
    let mut batch_cost_ns: Vec<f64> = Vec::new();
    let mut batch16_cost_ns: Vec<f64> = Vec::new();
    let mut batch_build_ns: Vec<f64> = Vec::new();
    let mut batch16_build_ns: Vec<f64> = Vec::new();
    let mut rake_cost_ns: Vec<f64> = Vec::new();
    let mut batch_disagrees: Vec<String> = Vec::new();
    let budget =
        Budget { max_iterations: a.max_iterations as u64, time_limit: Some(Duration::from_secs_f64(a.time_limit)) };
    for (index, p) in problems.iter().enumerate() {
        let checker = &p.checker;
        let space = JointSpace::new(&checker.robot().limits);
        let strict = CollisionChecker::new(checker.robot().clone(), checker.env().clone(), 0.0);
        let mut row = Row { scene: p.scene.clone(), id: p.id.clone(), ..Default::default() };
        let reason = if !space.contains(&p.start) {
            Some("start outside the joint limits of the robot (--urdf)".to_string())
        } else if !space.contains(&p.goal) {
            Some("goal outside the joint limits of the robot (--urdf)".to_string())
        } else if let Some(c) = checker.contact(&p.start) {
            Some(format!("start in collision: {c}"))
        } else {
            checker.contact(&p.goal).map(|c| format!("goal in collision: {c}"))
        };
        if let Some(r) = reason {
            row.invalid_reason = Some(r);
            rows.push(row);
            continue;
        }
        row.valid = true;
        let setup = Instant::now();
        let motion = MotionValidator::new(checker, a.resolution);
        let mut rng = a.problems.rng(index);
        let goals = vec![p.goal.clone()];
        let query = Query { start: &p.start, goals: &goals, budget: budget.clone(), record_tree: false, cancel: None };
        let mut planner = a.planner.build(&space);
        let setup_us = setup.elapsed().as_secs_f64() * 1e6;
        checker.reset_counts();
        let t0 = Instant::now();
        let result = planner.solve(&space, &motion, &query, &mut rng);
        row.plan_us = t0.elapsed().as_secs_f64() * 1e6;
        row.plan_us_first = row.plan_us;
        row.configuration_checks = checker.counts().configurations;
        row.edges = motion.counts().0;
        // The repeats: the same query from scratch (the first run's validator and generator go on to the
        // simplification below). A problem the first run did not solve has no plan to time again.
        row.repeatable = true;
        let runs = if result.is_ok() { a.repeat } else { 1 };
        let mut repeat_whole_us = f64::INFINITY;
        for _ in 1..runs {
            let whole = Instant::now();
            let again = MotionValidator::new(checker, a.resolution);
            let mut rng = a.problems.rng(index);
            let mut planner = a.planner.build(&space);
            let t0 = Instant::now();
            let r = planner.solve(&space, &again, &query, &mut rng);
            row.plan_us = row.plan_us.min(t0.elapsed().as_secs_f64() * 1e6);
            if a.simplify
                && let Ok((path, _)) = &r
            {
                std::hint::black_box(simplify::simplify(path, &again, &mut rng, None));
            }
            repeat_whole_us = repeat_whole_us.min(whole.elapsed().as_secs_f64() * 1e6);
            row.repeatable &= r.ok().map(|(p, _)| p).as_ref() == result.as_ref().ok().map(|(p, _)| p);
        }
        let Ok((path, stats)) = result else {
            rows.push(row);
            continue;
        };
        row.solved = true;
        row.length = stats.path_length;
        row.cut_edges = stats.cut_edges;
        let path = if a.simplify {
            let t1 = Instant::now();
            let (sp, s) = simplify::simplify(&path, &motion, &mut rng, None);
            row.simplify_us = t1.elapsed().as_secs_f64() * 1e6;
            row.length_simplified = s.length_after;
            sp
        } else {
            row.length_simplified = row.length;
            path
        };
        row.whole_us = (setup_us + row.plan_us_first + row.simplify_us).min(repeat_whole_us);
        row.waypoints = path.len();
        // Sampled, not advanced: independent of the validator the planner used.
        let sampled = SampledOnly(&strict);
        let fine = MotionValidator::new(&sampled, a.resolution / 5.0);
        row.path_checked = path.first() == Some(&p.start)
            && path.last() == Some(&p.goal)
            && path.iter().all(|q| space.contains(q))
            && fine.path_valid(&path);
        // Cost of one configuration check in this scene: a fixed seeded set of random configurations.
        let mut q = vec![0.0; space.dof()];
        let mut crng = ChaCha8Rng::seed_from_u64(index as u64);
        let samples: Vec<Vec<f64>> = (0..2000)
            .map(|_| {
                space.sample(&mut crng, &mut q);
                q.clone()
            })
            .collect();
        let t2 = Instant::now();
        let mut free = 0usize;
        for s in &samples {
            free += checker.is_free(s) as usize;
        }
        check_cost_ns.push(t2.elapsed().as_secs_f64() * 1e9 / samples.len() as f64);
        // Rakes as the motion validator checks them: 8 and 16 configurations spread along a random edge as long
        // as RRT-Connect's step (0.5 rad), checked one by one, and 8 or 16 to a batch; the answers must agree.
        let (mut rakes, mut rakes16) = (Vec::with_capacity(250 * 8 * space.dof()), Vec::new());
        let (mut a0, mut b0, mut qt) = (q.clone(), q.clone(), q.clone());
        for _ in 0..250 {
            space.sample(&mut crng, &mut a0);
            space.sample(&mut crng, &mut b0);
            let d = JointSpace::distance(&a0, &b0).max(1e-9);
            for (b, a) in b0.iter_mut().zip(&a0) {
                *b = a + (*b - a) * (0.5 / d).min(1.0);
            }
            for (k, out) in [(8, &mut rakes), (16, &mut rakes16)] {
                for i in 0..k {
                    JointSpace::interpolate(&a0, &b0, (i as f64 + 0.5) / k as f64, &mut qt);
                    out.extend_from_slice(&qt);
                }
            }
        }
        let n = rakes.len() / space.dof();
        let t3 = Instant::now();
        let mut rake_free = 0usize;
        for s in rakes.chunks(space.dof()) {
            rake_free += checker.is_free(s) as usize;
        }
        rake_cost_ns.push(t3.elapsed().as_secs_f64() * 1e9 / n as f64);
        let rake16_free: usize = rakes16.chunks(space.dof()).map(|s| checker.is_free(s) as usize).sum();
        // `k` to a batch: the time per configuration and the free ones.
        let batched = |c: &CollisionChecker, rakes: &[f64], k: usize| {
            let t = Instant::now();
            let free: usize =
                rakes.chunks(k * space.dof()).map(|chunk| c.free_mask(space.dof(), chunk).count_ones() as usize).sum();
            (t.elapsed().as_secs_f64() * 1e9 * space.dof() as f64 / rakes.len() as f64, free)
        };
        let mut each = |c: &CollisionChecker, to: [&mut Vec<f64>; 2], lanes: &str| {
            for ((rakes, k, expected), to) in [(&rakes, 8, rake_free), (&rakes16, 16, rake16_free)].into_iter().zip(to)
            {
                let (ns, free) = batched(c, rakes, k);
                to.push(ns);
                if free != expected {
                    batch_disagrees.push(format!("{} #{} (batches of {k}{lanes})", row.scene, row.id));
                }
            }
        };
        each(checker, [&mut batch_cost_ns, &mut batch16_cost_ns], "");
        // The same batches on the build's own lanes, where the checker chose others at run time.
        if checker.simd() != Simd::Build {
            let mut build = checker.clone();
            build.set_simd(Simd::Build);
            each(&build, [&mut batch_build_ns, &mut batch16_build_ns], ", the build's lanes");
        }
        std::hint::black_box(free);
        rows.push(row);
    }
    // Reference figures from the MBM README.
    let readme = a.problems.files.first().and_then(|f| f.parent()).map(|d| d.join("README.md"));
    let refs = readme.and_then(|p| std::fs::read_to_string(p).ok()).unwrap_or_default();
    // One space between words: the README's lines wrap anywhere.
    let refs = refs.split_whitespace().collect::<Vec<_>>().join(" ");
    let vamp_median_us = refs.find("median 63 us").map(|_| 63.0);
    let ompl_median_us = refs.find("median about 4 ms").map(|_| 4000.0);
    let vamp_simplify_us = refs.find("135 us simplification").map(|_| 135.0);
    let vamp_whole_ms = refs.find("the median is 0.55 to 0.83 ms").map(|_| (0.55, 0.83));
    let scenes = groups(rows.iter().map(|r| r.scene.as_str()));
    if a.json {
        print_json_lines(&rows)?;
    } else {
        outln!(
            "bench motion: planner {}, simplify {}, margin {} m, edge resolution {} rad, seed {}, budget {} s or {} \
             iterations; planning time: fastest of {} runs per problem",
            a.planner.to_possible_value_name(),
            a.simplify,
            a.margin,
            a.resolution,
            a.problems.seed,
            a.time_limit,
            a.max_iterations,
            a.repeat
        );
        outln!("{}", a.problems.describe_robot());
        outln!(
            "{:<16} {:>6} {:>7} {:>7} {:>10} {:>10} {:>11} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
            "scene",
            "valid",
            "solved",
            "checked",
            "median us",
            "p95 us",
            "simplify us",
            "length",
            "simpl len",
            "checks",
            "check ns",
            "batch ns",
            "by 16"
        );
        outln!("{:>138}", "(edges)");
    }
    let (mut overall_median, mut overall_first) = (f64::NAN, f64::NAN);
    let (mut overall_simplify, mut overall_whole) = (f64::NAN, f64::NAN);
    for sc in &scenes {
        let sel: Vec<&Row> =
            rows.iter().filter(|r| if sc == "overall" { r.scene != "kitchen" } else { &r.scene == sc }).collect();
        let valid = sel.iter().filter(|r| r.valid).count();
        let solved: Vec<&&Row> = sel.iter().filter(|r| r.solved).collect();
        let checked = solved.iter().filter(|r| r.path_checked).count();
        let t: Vec<f64> = solved.iter().map(|r| r.plan_us).collect();
        let med = percentile(t.iter().copied(), 0.5);
        let p95 = percentile(t.iter().copied(), 0.95);
        let st: Vec<f64> = solved.iter().map(|r| r.simplify_us).collect();
        let l: Vec<f64> = solved.iter().map(|r| r.length).collect();
        let ls: Vec<f64> = solved.iter().map(|r| r.length_simplified).collect();
        let c: Vec<f64> = solved.iter().map(|r| r.configuration_checks as f64).collect();
        let e: Vec<f64> = solved.iter().map(|r| r.edges as f64).collect();
        let first = percentile(solved.iter().map(|r| r.plan_us_first), 0.5);
        let whole = percentile(solved.iter().map(|r| r.whole_us), 0.5);
        if sc == "overall" {
            overall_median = med;
            overall_first = first;
            overall_simplify = percentile(st.iter().copied(), 0.5);
            overall_whole = whole;
        }
        let cost = percentile(check_cost_ns.iter().copied(), 0.5);
        let batch_cost = percentile(batch_cost_ns.iter().copied(), 0.5);
        let batch16_cost = percentile(batch16_cost_ns.iter().copied(), 0.5);
        if a.json {
            outln!(
                "{}",
                serde_json::json!({"scene": sc, "valid": valid, "solved": solved.len(), "paths_checked": checked,
                "median_plan_us": med, "median_first_run_plan_us": first, "median_whole_call_us": whole, "p95_plan_us": p95, "median_simplify_us": percentile(st.iter().copied(), 0.5),
                "median_length": percentile(l.iter().copied(), 0.5), "median_simplified_length": percentile(ls.iter().copied(), 0.5),
                "median_checks": percentile(c.iter().copied(), 0.5), "median_edges": percentile(e.iter().copied(), 0.5), "configuration_check_ns": cost, "batched_check_ns": batch_cost, "batched_16_check_ns": batch16_cost})
            );
        } else {
            outln!(
                "{:<16} {:>6} {:>7} {:>7} {:>10.1} {:>10.1} {:>11.1} {:>9.3} {:>9.3} {:>9.0} {:>8.0} {:>8.0} {:>8.0} {:>6.0}",
                sc,
                valid,
                solved.len(),
                checked,
                med,
                p95,
                percentile(st.iter().copied(), 0.5),
                percentile(l.iter().copied(), 0.5),
                percentile(ls.iter().copied(), 0.5),
                percentile(c.iter().copied(), 0.5),
                cost,
                batch_cost,
                batch16_cost,
                percentile(e.iter().copied(), 0.5)
            );
        }
    }
    if !a.json {
        for r in rows.iter().filter(|r| !r.valid) {
            outln!("  invalid: {} #{}: {}", r.scene, r.id, r.invalid_reason.as_deref().unwrap_or(""));
        }
        for r in rows.iter().filter(|r| r.valid && !r.solved) {
            outln!("  NOT SOLVED: {} #{}", r.scene, r.id);
        }
        for r in rows.iter().filter(|r| r.solved && !r.path_checked) {
            outln!("  PATH FAILS THE FINE RE-CHECK: {} #{}", r.scene, r.id);
        }
        for p in &batch_disagrees {
            outln!("  BATCHED CHECK DISAGREES WITH THE SCALAR ONE: {p}");
        }
        for r in rows.iter().filter(|r| r.valid && !r.repeatable) {
            outln!("  NOT REPEATABLE (another path from the same seed): {} #{}", r.scene, r.id);
        }
        let solved: Vec<&Row> = rows.iter().filter(|r| r.solved).collect();
        let cut: u64 = solved.iter().map(|r| r.cut_edges).sum();
        if cut > 0 {
            outln!(
                "  edges that passed their pre-checks and failed their proof (cut, and the search went on): {cut} in {} \
                 of {} solved problems",
                solved.iter().filter(|r| r.cut_edges > 0).count(),
                solved.len()
            );
        }
        let med = |v: &[f64]| percentile(v.iter().copied(), 0.5);
        let (rake, batch, batch16) = (med(&rake_cost_ns), med(&batch_cost_ns), med(&batch16_cost_ns));
        outln!(
            "\nconfiguration check, median over problems: {:.0} ns random configurations one by one; rakes along \
             0.5 rad edges: {rake:.0} ns one by one, batched {batch:.0} ns a configuration by 8 ({:.2}x) and \
             {batch16:.0} ns by 16 ({:.2}x)",
            med(&check_cost_ns),
            rake / batch,
            rake / batch16
        );
        // Every problem's checker chose its lanes the same way (`Simd::detect`).
        let simd = problems.first().map_or(Simd::Build, |p| p.checker.simd());
        outln!("batched on {}", kitchen_sim::collision::lanes::describe_simd(simd));
        if !batch_build_ns.is_empty() {
            let (b, b16) = (med(&batch_build_ns), med(&batch16_build_ns));
            outln!(
                "the same batches on the build's own lanes: {b:.0} ns a configuration by 8 ({:.2}x slower), {b16:.0} ns \
                 by 16 ({:.2}x slower)",
                b / batch,
                b16 / batch16
            );
        }
        if let Some(v) = vamp_median_us {
            outln!(
                "\nreference (../shared/bench/mbm/README.md, one core, machine like ours): VAMP RRT-Connect median {v} us planning; OMPL RRT-Connect median about 4 ms"
            );
            outln!(
                "ours / VAMP: {:.2}x   ours / OMPL: {:.3}x   (median planning time: the planner's solve call)",
                overall_median / v,
                overall_median / ompl_median_us.unwrap_or(f64::NAN)
            );
            if a.repeat > 1 {
                outln!("first runs alone: median {overall_first:.1} us ({:.2}x VAMP)", overall_first / v);
            }
            if a.simplify
                && let Some(vs) = vamp_simplify_us
            {
                outln!(
                    "simplification: median {overall_simplify:.1} us ({:.2}x VAMP's {vs} us)",
                    overall_simplify / vs
                );
            }
            let what = if a.simplify { "set-up, planning, simplification" } else { "set-up and planning" };
            match vamp_whole_ms.filter(|_| a.simplify) {
                Some((lo, hi)) => outln!(
                    "whole call ({what}, timed as one): median {overall_whole:.1} us; VAMP timed around its whole call: \
                     {lo} to {hi} ms ({:.2}x to {:.2}x)",
                    overall_whole / (hi * 1e3),
                    overall_whole / (lo * 1e3)
                ),
                None => outln!("whole call ({what}, timed as one): median {overall_whole:.1} us"),
            }
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}

trait ValueName {
    fn to_possible_value_name(&self) -> String;
}

impl ValueName for PlannerKind {
    fn to_possible_value_name(&self) -> String {
        use clap::ValueEnum;
        self.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default()
    }
}
