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
/// (Fast Downward's driver runs its search as a child).
fn run_with_limit(mut cmd: Command, limit: Duration) -> anyhow::Result<(Option<i32>, String, f64)> {
    use std::os::unix::process::CommandExt;
    let start = Instant::now();
    let mut child = cmd
        .stdout(Stdio::piped())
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
    let mut out = String::new();
    if let Some(mut so) = child.stdout.take() {
        use std::io::Read;
        let _ = so.read_to_string(&mut out);
    }
    Ok((code, out, elapsed))
}

fn validate(domain: &Path, problem: &Path, plan: &[pddl::PlanStep]) -> Result<(), String> {
    let (d, p) = pddl::load(domain, problem).map_err(|e| e.to_string())?;
    pddl::validate::validate(&d, &p, plan).map_err(|e| e.to_string())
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
        match validate(domain, problem, &steps) {
            Ok(()) => {
                r.solved = true;
                r.length = Some(steps.len());
            }
            Err(e) => r.status = format!("INVALID PLAN: {e}"),
        }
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
        let steps = pddl::plan::parse_plan(&text, "fd plan").unwrap_or_default();
        match validate(domain, problem, &steps) {
            Ok(()) => {
                r.solved = true;
                r.length = Some(steps.len());
                r.status = "solved".into();
            }
            Err(e) => r.status = format!("invalid plan: {e}"),
        }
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

fn fmt_run(r: &Run) -> String {
    if r.solved {
        format!("{:>5} {:>9.1}", r.length.unwrap_or(0), r.process_ms)
    } else {
        format!(
            "{:>5} {:>9}",
            "-",
            if r.status == "timeout" { "timeout".to_string() } else { r.status.chars().take(9).collect() }
        )
    }
}

/// Processes timed for a kitchen problem.
const KITCHEN_RUNS: usize = 11;

/// The median whole-process time of `KITCHEN_RUNS` runs of our planner (`first` is the one already made).
fn kitchen_median_ms(args: &BenchPddlArgs, domain: &Path, problem: &Path, first: f64) -> anyhow::Result<f64> {
    let mut ms = vec![first];
    for _ in 1..KITCHEN_RUNS {
        ms.push(ours(args, domain, problem)?.process_ms);
    }
    Ok(super::stats::median(ms))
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
    let configs: Vec<(&str, Vec<&str>)> = vec![
        ("FD lama-first", vec!["--alias", "lama-first"]),
        ("FD lazy-ff", vec!["--search", "lazy_greedy([ff()], preferred=[ff()])"]),
    ];
    if !args.json {
        outln!(
            "bench pddl: {} problems, {} s limit each, kitchen-sim --search {}",
            list.len(),
            args.time_limit,
            args.search
        );
        match &fd {
            Some(p) => outln!("Fast Downward: {}", p.display()),
            None => {
                outln!("Fast Downward: not available (pass --fast-downward PATH/fast-downward.py or set FAST_DOWNWARD)")
            }
        }
        out!(
            "{:<14} {:<22} {:>5} {:>8} {:>8} {:>9} {:>9}",
            "domain",
            "problem",
            "len",
            "expanded",
            "evaluated",
            "search ms",
            "proc ms"
        );
        if fd.is_some() {
            for (n, _) in &configs {
                out!(" | {:>15}", n);
            }
        }
        outln!();
    }
    #[derive(Default)]
    struct Totals {
        solved: u32,
        ms: f64,
        len: u64,
        n: u32,
    }
    let mut tot_ours = Totals::default();
    let mut tot_fd: Vec<Totals> = configs.iter().map(|_| Totals::default()).collect();
    // Totals over problems every planner solved, for a like-for-like comparison.
    let mut common: (f64, Vec<f64>, u64, Vec<u64>, u32) = (0.0, vec![0.0; configs.len()], 0, vec![0; configs.len()], 0);
    let mut kitchen = Vec::new();
    for (dname, domain, problem) in &list {
        let pname = problem.file_name().unwrap_or_default().to_string_lossy().to_string();
        let r = ours(args, domain, problem)?;
        let fdr: Vec<Run> = match &fd {
            Some(p) => {
                configs.iter().map(|(_, c)| fast_downward(args, p, c, domain, problem)).collect::<Result<_, _>>()?
            }
            None => vec![],
        };
        let is_ipc = !dname.contains("kitchen");
        if is_ipc {
            tot_ours.n += 1;
            if r.solved {
                tot_ours.solved += 1;
                tot_ours.ms += r.process_ms;
                tot_ours.len += r.length.unwrap_or(0) as u64;
            }
            for (t, f) in tot_fd.iter_mut().zip(&fdr) {
                t.n += 1;
                if f.solved {
                    t.solved += 1;
                    t.ms += f.process_ms;
                    t.len += f.length.unwrap_or(0) as u64;
                }
            }
            if r.solved && !fdr.is_empty() && fdr.iter().all(|f| f.solved) {
                common.0 += r.process_ms;
                common.2 += r.length.unwrap_or(0) as u64;
                for (i, f) in fdr.iter().enumerate() {
                    common.1[i] += f.process_ms;
                    common.3[i] += f.length.unwrap_or(0) as u64;
                }
                common.4 += 1;
            }
        } else {
            // One process is a few milliseconds, so the kitchen's time is the median of several.
            let mut k = r.clone();
            k.process_ms = kitchen_median_ms(args, domain, problem, r.process_ms)?;
            kitchen.push((format!("{dname}/{pname}"), k, fdr.clone()));
        }
        if args.json {
            let j = serde_json::json!({"domain": dname, "problem": pname, "kitchen_sim": r,
                "fast_downward": configs.iter().zip(&fdr).map(|((n, _), f)| serde_json::json!({"config": n, "run": f})).collect::<Vec<_>>()});
            outln!("{j}");
        } else {
            let len = r.length.map_or("-".to_string(), |l| l.to_string());
            let opt = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
            out!(
                "{:<14} {:<22} {:>5} {:>8} {:>8} {:>9} {:>9}",
                dname,
                pname,
                if r.solved { len } else { r.status.chars().take(5).collect() },
                opt(r.expanded),
                opt(r.evaluated),
                r.search_ms.map_or("-".into(), |v| format!("{v:.1}")),
                format!("{:.1}", r.process_ms)
            );
            for f in &fdr {
                out!(" | {}", fmt_run(f));
            }
            outln!();
            use std::io::Write;
            let _ = std::io::stdout().flush();
        }
    }
    let ff = ff_reference(&args.dirs);
    if args.json {
        let j = serde_json::json!({"totals": {
            "problems": tot_ours.n, "kitchen_sim": {"solved": tot_ours.solved, "total_ms": tot_ours.ms, "sum_length": tot_ours.len},
            "fast_downward": configs.iter().zip(&tot_fd).map(|((n, _), t)| serde_json::json!({"config": n, "solved": t.solved, "total_ms": t.ms, "sum_length": t.len})).collect::<Vec<_>>(),
            "ff_2_3_reference": ff.map(|(s, t, l)| serde_json::json!({"solved": s, "total_s": t, "sum_length": l})),
        }});
        outln!("{j}");
        return Ok(std::process::ExitCode::SUCCESS);
    }
    outln!("\ntotals over the {} IPC problems (whole-process wall time, plans validated):", tot_ours.n);
    outln!("{:<44} {:>7} {:>12} {:>10}", "planner", "solved", "total time", "sum len");
    outln!(
        "{:<44} {:>7} {:>10.2} s {:>10}",
        format!("kitchen-sim ({})", args.search),
        tot_ours.solved,
        tot_ours.ms / 1e3,
        tot_ours.len
    );
    for ((n, _), t) in configs.iter().zip(&tot_fd).filter(|_| fd.is_some()) {
        outln!(
            "{:<44} {:>7} {:>10.2} s {:>10}   time ratio ours/theirs {:.3}",
            format!("{n} (measured now)"),
            t.solved,
            t.ms / 1e3,
            t.len,
            tot_ours.ms / t.ms.max(1e-9)
        );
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
    if common.4 > 0 {
        outln!("\non the {} problems every planner solved:", common.4);
        outln!("  kitchen-sim: {:.2} s, sum of lengths {}", common.0 / 1e3, common.2);
        for (i, (n, _)) in configs.iter().enumerate() {
            outln!(
                "  {n}: {:.2} s, sum of lengths {} (time ratio ours/theirs {:.3}, length ratio {:.3})",
                common.1[i] / 1e3,
                common.3[i],
                common.0 / common.1[i].max(1e-9),
                common.2 as f64 / common.3[i].max(1) as f64
            );
        }
    }
    for (p, r, fdr) in kitchen {
        out!(
            "\nkitchen ({p}): kitchen-sim {} steps in {:.1} ms per process (median of {KITCHEN_RUNS})",
            r.length.map_or("-".into(), |l| l.to_string()),
            r.process_ms
        );
        for ((n, _), f) in configs.iter().zip(&fdr) {
            out!("; {n} {} steps in {:.1} ms", f.length.map_or("-".into(), |l| l.to_string()), f.process_ms);
        }
        outln!();
    }
    Ok(std::process::ExitCode::SUCCESS)
}
