//! `kitchen-sim bench pddl DIR...`: runs every problem of the benchmark folders as a fresh `kitchen-sim plan`
//! process (whole-process time, as the reference figures are measured), validates every plan with the lifted
//! validator, and, when Fast Downward is available, runs it side by side on the same problems (`--alias
//! lama-first` and lazy greedy search with h_FF and preferred operators) and prints the ratios. The reference
//! figures of FF 2.3 are read from the benchmark's README.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use wait_timeout::ChildExt;

use kitchen_sim::pddl;

#[derive(Args, Debug)]
pub struct BenchPddlArgs {
    /// Benchmark folders: each holds a domain.pddl and problem files, or folders that do.
    #[arg(default_value = "../shared/bench/pddl")]
    dirs: Vec<PathBuf>,
    /// Time limit per problem and planner (s).
    #[arg(long, default_value_t = 60.0, value_parser = super::numbers::in_range(0.0..=86400.0, true))]
    time_limit: f64,
    /// Fast Downward's driver (fast-downward.py); also found through $FAST_DOWNWARD.
    #[arg(long)]
    fast_downward: Option<PathBuf>,
    /// Python interpreter for Fast Downward's driver.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Skip Fast Downward even if it is available.
    #[arg(long)]
    no_fast_downward: bool,
    /// Search engine for kitchen-sim (passed to `plan --search`).
    #[arg(long, default_value = "ehc")]
    search: String,
    /// One JSON object per problem (and one for the totals), for scripts.
    #[arg(long)]
    json: bool,
}

/// One planner's result on one problem.
#[derive(Clone, Debug, Default, serde::Serialize)]
struct Run {
    solved: bool,
    /// Plan length (validated).
    length: Option<usize>,
    /// Plan cost under the metric (the length without one), from the validator.
    cost: Option<u64>,
    expanded: Option<u64>,
    evaluated: Option<u64>,
    search_ms: Option<f64>,
    process_ms: f64,
    status: String,
}

fn problems(dirs: &[PathBuf]) -> anyhow::Result<Vec<(String, PathBuf, PathBuf)>> {
    let mut out = Vec::new();
    for d in dirs {
        let mut sub: Vec<PathBuf> = if d.join("domain.pddl").exists() {
            vec![d.clone()]
        } else {
            let mut v: Vec<PathBuf> = std::fs::read_dir(d)
                .with_context(|| format!("reading {}", d.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("domain.pddl").exists())
                .collect();
            v.sort();
            v
        };
        sub.sort();
        for dir in sub {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension().is_some_and(|x| x == "pddl") && p.file_name().is_some_and(|n| n != "domain.pddl")
                })
                .collect();
            // Natural order: prob2 before prob10.
            files.sort_by_key(|p| {
                let s = p.file_stem().unwrap_or_default().to_string_lossy().to_string();
                let digits: String = s.chars().filter(|c| c.is_ascii_digit()).collect();
                (
                    s.trim_end_matches(|c: char| c.is_ascii_digit() || c == '-').to_string(),
                    digits.parse::<u64>().unwrap_or(0),
                    s,
                )
            });
            let domain_name = dir.file_name().unwrap_or_default().to_string_lossy().to_string();
            for f in files {
                out.push((domain_name.clone(), dir.join("domain.pddl"), f));
            }
        }
    }
    Ok(out)
}

/// Runs a planner in its own process group, so that a time-out kills it together with any process it started
/// (Fast Downward's driver runs its search as a child). Its output goes to a file of our own, read after it
/// exits: a pipe read only then would fill and block a planner that prints a long plan until the limit.
fn run_with_limit(mut cmd: Command, limit: Duration) -> anyhow::Result<(Option<i32>, String, f64)> {
    use std::os::unix::process::CommandExt;
    static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out_path = std::env::temp_dir().join(format!("kitchen-sim-bench-{}-{n}.out", std::process::id()));
    let out_file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&out_path)
        .with_context(|| format!("creating {}", out_path.display()))?;
    let start = Instant::now();
    let mut child = cmd
        .stdout(Stdio::from(out_file))
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .context("starting a planner process")?;
    let status = child.wait_timeout(limit)?;
    let elapsed = start.elapsed().as_secs_f64() * 1e3;
    let code = match status {
        Some(s) => s.code(),
        None => {
            // SAFETY: kill(2) on the process group we created; no memory is involved.
            unsafe {
                libc::kill(-(child.id() as i32), libc::SIGKILL);
            }
            let _ = child.wait();
            None
        }
    };
    let out = std::fs::read_to_string(&out_path).unwrap_or_default();
    let _ = std::fs::remove_file(&out_path);
    Ok((code, out, elapsed))
}

/// Checks a plan with the lifted validator: its length and cost, `Err(Invalid)` for a plan that fails, and
/// `Err(NotValidated)` where the validator cannot read the task (the plan may well be right).
enum Check {
    Invalid(String),
    NotValidated(String),
}

fn validate(domain: &Path, problem: &Path, plan: &[pddl::PlanStep]) -> Result<pddl::validate::PlanCost, Check> {
    let (d, p) = pddl::load(domain, problem).map_err(|e| Check::NotValidated(e.to_string()))?;
    pddl::validate::validate_cost(&d, &p, plan).map_err(|e| Check::Invalid(e.to_string()))
}

/// Records a validated plan in `r`, or why it is not counted.
fn record_check(r: &mut Run, steps: &[pddl::PlanStep], check: Result<pddl::validate::PlanCost, Check>) {
    match check {
        Ok(c) => {
            r.solved = true;
            r.length = Some(steps.len());
            r.cost = Some(c.cost);
            r.status = "solved".into();
        }
        Err(Check::Invalid(e)) => r.status = format!("invalid plan: {e}"),
        Err(Check::NotValidated(e)) => {
            // Counted as solved with the planner's own length; its cost is unknown.
            r.solved = true;
            r.length = Some(steps.len());
            r.status = format!("not validated: {e}");
        }
    }
}

fn ours(args: &BenchPddlArgs, domain: &Path, problem: &Path) -> anyhow::Result<Run> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.args(["plan", "--json", "--search", &args.search, "--timeout"])
        .arg(format!("{}", args.time_limit))
        .arg(domain)
        .arg(problem);
    let (code, out, ms) = run_with_limit(cmd, Duration::from_secs_f64(args.time_limit + 5.0))?;
    let mut r = Run { process_ms: ms, status: "timeout".into(), ..Default::default() };
    let Some(code) = code else { return Ok(r) };
    let Ok(j) = serde_json::from_str::<serde_json::Value>(out.trim()) else {
        r.status = format!("exit {code}, no output");
        return Ok(r);
    };
    r.status = j["status"].as_str().unwrap_or("?").to_string();
    r.expanded = j["expanded"].as_u64();
    r.evaluated = j["evaluated"].as_u64();
    r.search_ms = j["search_ms"].as_f64();
    if r.status == "solved" {
        let steps: Vec<pddl::PlanStep> = j["plan"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.as_str())
                    .flat_map(|s| pddl::plan::parse_plan(s, "plan").unwrap_or_default())
                    .collect()
            })
            .unwrap_or_default();
        record_check(&mut r, &steps, validate(domain, problem, &steps));
    }
    Ok(r)
}

fn fast_downward(
    args: &BenchPddlArgs,
    fd: &Path,
    config: &[&str],
    domain: &Path,
    problem: &Path,
) -> anyhow::Result<Run> {
    let plan_file = std::env::temp_dir().join(format!("kitchen-sim-fd-{}.plan", std::process::id()));
    let _ = std::fs::remove_file(&plan_file);
    let work = std::env::temp_dir().join(format!("kitchen-sim-fd-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let mut cmd = Command::new(&args.python);
    cmd.current_dir(&work)
        .arg(fd)
        .arg("--plan-file")
        .arg(&plan_file)
        .arg("--overall-time-limit")
        .arg(format!("{}s", args.time_limit.ceil() as u64))
        .args(config.iter().take_while(|a| **a != "--search"))
        .arg(std::fs::canonicalize(domain)?)
        .arg(std::fs::canonicalize(problem)?)
        .args(config.iter().skip_while(|a| **a != "--search"));
    let (code, _out, ms) = run_with_limit(cmd, Duration::from_secs_f64(args.time_limit + 2.0))?;
    let mut r = Run { process_ms: ms, status: "timeout".into(), ..Default::default() };
    if code.is_none() {
        return Ok(r);
    }
    r.status = format!("exit {}", code.unwrap_or(-1));
    if let Ok(text) = std::fs::read_to_string(&plan_file) {
        // Fast Downward ends its plan file with a `; cost = N (unit cost)` comment.
        let steps = pddl::plan::parse_plan(&text, "fd plan").unwrap_or_default();
        record_check(&mut r, &steps, validate(domain, problem, &steps));
    }
    let _ = std::fs::remove_file(&plan_file);
    Ok(r)
}

/// FF 2.3's row of the README table: (solved, total seconds, sum of lengths).
fn ff_reference(dirs: &[PathBuf]) -> Option<(u32, f64, u64)> {
    for d in dirs {
        for p in [d.join("README.md"), d.join("../README.md")] {
            let Ok(text) = std::fs::read_to_string(&p) else { continue };
            for l in text.lines() {
                if l.starts_with("| FF 2.3") {
                    let c: Vec<&str> = l.split('|').map(|c| c.trim()).collect();
                    let solved = c.get(2)?.parse().ok()?;
                    let secs = c.get(3)?.split_whitespace().next()?.parse().ok()?;
                    let len = c.get(4)?.parse().ok()?;
                    return Some((solved, secs, len));
                }
            }
        }
    }
    None
}

/// Per-problem reference figures read from a `lama-first.txt` next to the problems (domain, problem, solved,
/// seconds, cost, length), keyed by (domain folder, problem file).
fn lama_reference(dirs: &[PathBuf]) -> std::collections::BTreeMap<(String, String), Run> {
    let mut out = std::collections::BTreeMap::new();
    for d in dirs {
        for p in [d.join("lama-first.txt"), d.join("../lama-first.txt")] {
            let Ok(text) = std::fs::read_to_string(&p) else { continue };
            for l in text.lines() {
                let c: Vec<&str> = l.split_whitespace().collect();
                if c.len() < 6 {
                    continue;
                }
                let solved = c[2] == "1";
                let secs: f64 = c[3].parse().unwrap_or(f64::NAN);
                let run = Run {
                    solved,
                    length: c[5].parse().ok(),
                    cost: c[4].parse().ok(),
                    process_ms: secs * 1e3,
                    status: if solved { "solved".into() } else { "timeout".into() },
                    ..Default::default()
                };
                out.insert((c[0].to_string(), c[1].to_string()), run);
            }
            break;
        }
    }
    out
}

fn fmt_run(r: &Run) -> String {
    if r.solved {
        format!(
            "{:>5} {:>6} {:>9.1}",
            r.length.unwrap_or(0),
            r.cost.map_or("?".into(), |c| c.to_string()),
            r.process_ms
        )
    } else {
        let why = if r.status == "timeout" { "timeout".to_string() } else { r.status.chars().take(16).collect() };
        format!("{:>5} {:>16}", "-", why)
    }
}

/// Processes timed for a kitchen problem (a few milliseconds each: enough for a median that load moves less).
const KITCHEN_RUNS: usize = 31;

/// The median whole-process time of `KITCHEN_RUNS` runs of our planner (`first` is the one already made).
fn kitchen_median_ms(args: &BenchPddlArgs, domain: &Path, problem: &Path, first: f64) -> anyhow::Result<f64> {
    let mut ms = vec![first];
    for _ in 1..KITCHEN_RUNS {
        ms.push(ours(args, domain, problem)?.process_ms);
    }
    Ok(super::stats::median(ms))
}

/// The median time of `KITCHEN_RUNS` processes of `kitchen-sim --version`: starting and ending this binary,
/// the floor under every per-process figure, printed beside the kitchen's.
fn start_median_ms() -> anyhow::Result<f64> {
    let exe = std::env::current_exe()?;
    let mut ms = Vec::new();
    for _ in 0..KITCHEN_RUNS {
        let mut cmd = Command::new(&exe);
        cmd.arg("--version");
        ms.push(run_with_limit(cmd, Duration::from_secs(10))?.2);
    }
    Ok(super::stats::median(ms))
}

/// Totals of one planner over the IPC problems.
#[derive(Default)]
struct Totals {
    solved: u32,
    ms: f64,
    len: u64,
    cost: u64,
}

impl Totals {
    fn add(&mut self, r: &Run) {
        if r.solved {
            self.solved += 1;
            self.ms += r.process_ms;
            self.len += r.length.unwrap_or(0) as u64;
            self.cost += r.cost.unwrap_or(0);
        }
    }
}

pub fn run(args: &BenchPddlArgs) -> anyhow::Result<std::process::ExitCode> {
    let list = problems(&args.dirs)?;
    if list.is_empty() {
        anyhow::bail!("no domain.pddl found under {:?}", args.dirs);
    }
    let fd = if args.no_fast_downward {
        None
    } else {
        args.fast_downward
            .clone()
            .or_else(|| std::env::var_os("FAST_DOWNWARD").map(PathBuf::from))
            .filter(|p| p.exists())
    };
    let configs: Vec<(&str, Vec<&str>)> = match &fd {
        Some(_) => vec![
            ("FD lama-first", vec!["--alias", "lama-first"]),
            ("FD lazy-ff", vec!["--search", "lazy_greedy([ff()], preferred=[ff()])"]),
        ],
        None => vec![],
    };
    let reference = lama_reference(&args.dirs);
    // Columns after ours: Fast Downward measured now, then lama-first's figures from the benchmark's file.
    let mut names: Vec<String> = configs.iter().map(|(n, _)| format!("{n} (now)")).collect();
    if !reference.is_empty() {
        names.push("lama-first (ref)".into());
    }
    if !args.json {
        outln!(
            "bench pddl: {} problems, {} s limit each, kitchen-sim --search {}   (load {})",
            list.len(),
            args.time_limit,
            args.search,
            super::stats::load_average()
        );
        match &fd {
            Some(p) => outln!("Fast Downward: {}", p.display()),
            None => {
                outln!("Fast Downward: not available (pass --fast-downward PATH/fast-downward.py or set FAST_DOWNWARD)")
            }
        }
        if !reference.is_empty() {
            outln!("lama-first (ref): the figures of the benchmark's lama-first.txt, measured on a machine like ours");
        }
        outln!(
            "every plan is checked by kitchen-sim's lifted validator; cost is total-cost under a metric, else length"
        );
        out!(
            "{:<22} {:<24} {:>5} {:>6} {:>8} {:>8} {:>9} {:>9}",
            "domain",
            "problem",
            "len",
            "cost",
            "expanded",
            "evaluated",
            "search ms",
            "proc ms"
        );
        for n in &names {
            out!(" | {:>22}", n);
        }
        outln!();
    }
    let mut tot_ours = Totals::default();
    let mut tot_other: Vec<Totals> = names.iter().map(|_| Totals::default()).collect();
    let mut n_ipc = 0u32;
    // Totals over problems every planner solved, for a like-for-like comparison.
    let mut common_ours = Totals::default();
    let mut common_other: Vec<Totals> = names.iter().map(|_| Totals::default()).collect();
    let mut kitchen = Vec::new();
    for (dname, domain, problem) in &list {
        let pname = problem.file_name().unwrap_or_default().to_string_lossy().to_string();
        let r = ours(args, domain, problem)?;
        let mut other: Vec<Run> = match &fd {
            Some(p) => {
                configs.iter().map(|(_, c)| fast_downward(args, p, c, domain, problem)).collect::<Result<_, _>>()?
            }
            None => vec![],
        };
        if !reference.is_empty() {
            other.push(
                reference
                    .get(&(dname.clone(), pname.clone()))
                    .cloned()
                    .unwrap_or_else(|| Run { status: "no figure".into(), ..Default::default() }),
            );
        }
        let is_ipc = !dname.contains("kitchen");
        if is_ipc {
            n_ipc += 1;
            tot_ours.add(&r);
            for (t, f) in tot_other.iter_mut().zip(&other) {
                t.add(f);
            }
            if r.solved && other.iter().all(|f| f.solved) {
                common_ours.add(&r);
                for (t, f) in common_other.iter_mut().zip(&other) {
                    t.add(f);
                }
            }
        } else {
            // One process is a few milliseconds, so the kitchen's time is the median of several.
            let mut k = r.clone();
            k.process_ms = kitchen_median_ms(args, domain, problem, r.process_ms)?;
            kitchen.push((format!("{dname}/{pname}"), k, other.clone()));
        }
        if args.json {
            let j = serde_json::json!({"domain": dname, "problem": pname, "kitchen_sim": r,
                "others": names.iter().zip(&other).map(|(n, f)| serde_json::json!({"planner": n, "run": f})).collect::<Vec<_>>()});
            outln!("{j}");
        } else {
            let opt = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
            let (len, cost) = if r.solved {
                (opt(r.length.map(|l| l as u64)), opt(r.cost))
            } else {
                (r.status.chars().take(5).collect(), "-".into())
            };
            out!(
                "{:<22} {:<24} {:>5} {:>6} {:>8} {:>8} {:>9} {:>9}",
                dname,
                pname,
                len,
                cost,
                opt(r.expanded),
                opt(r.evaluated),
                r.search_ms.map_or("-".into(), |v| format!("{v:.1}")),
                format!("{:.1}", r.process_ms)
            );
            for f in &other {
                out!(" | {}", fmt_run(f));
            }
            outln!();
            if !r.solved && r.status != "timeout" && r.status != "unsolvable" {
                outln!("    kitchen-sim: {}", r.status);
            }
            use std::io::Write;
            let _ = std::io::stdout().flush();
        }
    }
    let ff = ff_reference(&args.dirs);
    if args.json {
        let tot = |t: &Totals| serde_json::json!({"solved": t.solved, "total_ms": t.ms, "sum_length": t.len, "sum_cost": t.cost});
        let j = serde_json::json!({"totals": {
            "problems": n_ipc, "kitchen_sim": tot(&tot_ours),
            "others": names.iter().zip(&tot_other).map(|(n, t)| serde_json::json!({"planner": n, "totals": tot(t)})).collect::<Vec<_>>(),
            "ff_2_3_reference": ff.map(|(s, t, l)| serde_json::json!({"solved": s, "total_s": t, "sum_length": l})),
        }});
        outln!("{j}");
        return Ok(std::process::ExitCode::SUCCESS);
    }
    outln!("\ntotals over the {n_ipc} IPC problems (whole-process wall time, plans validated):");
    outln!("{:<44} {:>7} {:>12} {:>10} {:>10}", "planner", "solved", "total time", "sum len", "sum cost");
    outln!(
        "{:<44} {:>7} {:>10.2} s {:>10} {:>10}",
        format!("kitchen-sim ({})", args.search),
        tot_ours.solved,
        tot_ours.ms / 1e3,
        tot_ours.len,
        tot_ours.cost
    );
    for (n, t) in names.iter().zip(&tot_other) {
        outln!("{:<44} {:>7} {:>10.2} s {:>10} {:>10}", n, t.solved, t.ms / 1e3, t.len, t.cost);
    }
    if let Some((s, t, l)) = ff {
        outln!(
            "{:<44} {:>7} {:>10.2} s {:>10}   time ratio ours/FF {:.3}, length ratio {:.3} (FF's figures from the README)",
            "FF 2.3 (reference, same kind of machine)",
            s,
            t,
            l,
            tot_ours.ms / 1e3 / t,
            tot_ours.len as f64 / l as f64
        );
    }
    if !names.is_empty() {
        outln!("\non the {} problems every planner solved:", common_ours.solved);
        outln!(
            "  kitchen-sim: {:.2} s, sum of lengths {}, sum of costs {}",
            common_ours.ms / 1e3,
            common_ours.len,
            common_ours.cost
        );
        for (n, t) in names.iter().zip(&common_other) {
            outln!(
                "  {n}: {:.2} s, sum of lengths {}, sum of costs {} (ours/theirs: time {:.3}, length {:.3}, cost {:.3})",
                t.ms / 1e3,
                t.len,
                t.cost,
                common_ours.ms / t.ms.max(1e-9),
                common_ours.len as f64 / t.len.max(1) as f64,
                common_ours.cost as f64 / t.cost.max(1) as f64
            );
        }
    }
    if !kitchen.is_empty() {
        outln!(
            "\nprocess start and exit alone (`kitchen-sim --version`): {:.1} ms (median of {KITCHEN_RUNS})",
            start_median_ms()?
        );
    }
    for (p, r, other) in kitchen {
        out!(
            "\nkitchen ({p}): kitchen-sim {} steps in {:.1} ms per process (median of {KITCHEN_RUNS})",
            r.length.map_or("-".into(), |l| l.to_string()),
            r.process_ms
        );
        for (n, f) in names.iter().zip(&other) {
            out!("; {n} {} steps in {:.1} ms", f.length.map_or("-".into(), |l| l.to_string()), f.process_ms);
        }
        outln!();
    }
    Ok(std::process::ExitCode::SUCCESS)
}
