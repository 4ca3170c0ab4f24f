//! `kitchen-sim regress [SCENARIOS...] [--full] [--bless] [--jobs N] [--out DIR]`: runs regression scenarios
//! in parallel, prints a table of what passed and what differed, keeps the recording of every failing
//! scenario, and exits non-zero on any failure; `--bless` rewrites the expectations from the current results
//! and shows the diff.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use kitchen_sim::regress::{self, Finding, Observed, Scenario, bless};

use super::EXIT_FAILED;

#[derive(Args, Debug)]
pub struct RegressArgs {
    /// Scenario files, or folders of them (`*.toml`).
    #[arg(default_value = "tests/scenarios")]
    scenarios: Vec<PathBuf>,
    /// Also the scenarios marked `full = true` in the folders given (nightly-style runs).
    #[arg(long)]
    full: bool,
    /// Rewrite the expectations from the current results, showing the diff.
    #[arg(long)]
    bless: bool,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Where the recordings of failing scenarios go.
    #[arg(long, default_value = "recordings/regress")]
    out: PathBuf,
}

/// The scenario files named or found in the folders named; `full = true` ones only with `--full` (unless
/// named one by one).
fn collect(args: &RegressArgs) -> anyhow::Result<Vec<Scenario>> {
    let mut out = Vec::new();
    for p in &args.scenarios {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading the scenario folder {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            files.sort();
            if files.is_empty() {
                anyhow::bail!("{}: no scenario files (*.toml) in this folder", p.display());
            }
            for f in files {
                let s = Scenario::load(&f)?;
                if !s.spec.full || args.full {
                    out.push(s);
                }
            }
        } else if p.is_file() {
            out.push(Scenario::load(p)?);
        } else {
            anyhow::bail!("{}: no such scenario file or folder", p.display());
        }
    }
    let mut names: Vec<&str> = out.iter().map(|s| s.name.as_str()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        anyhow::bail!("two scenarios are named {:?} (names are file stems; recordings are named after them)", w[0]);
    }
    Ok(out)
}

struct Outcome {
    observed: Result<Observed, String>,
    findings: Vec<Finding>,
    recording: PathBuf,
}

impl Outcome {
    fn passed(&self) -> bool {
        self.observed.is_ok() && self.findings.iter().all(|f| f.ok)
    }
}

fn run_one(s: &Scenario, out: &Path, cancel: &std::sync::atomic::AtomicBool) -> Outcome {
    let recording = out.join(format!("{}.rrd", s.name));
    if let Some(expected) = &s.spec.expect.error {
        // Expected to be refused: the refusal is the outcome.
        let run = regress::run_scenario(s, Some(&recording), cancel);
        let f = regress::check::check_refusal(expected, &run);
        let reason = match &run {
            Err(e) => e.to_string(),
            Ok(o) => o.reason.clone(),
        };
        let o = Outcome { observed: Ok(Observed { reason, ..Default::default() }), findings: vec![f], recording };
        let _ = std::fs::remove_file(&o.recording);
        return o;
    }
    let observed = regress::run_scenario(s, Some(&recording), cancel).map_err(|e| e.to_string());
    let findings = observed.as_ref().map(|o| regress::check(s, o)).unwrap_or_default();
    let o = Outcome { observed, findings, recording };
    // Only failing runs keep their recording.
    if o.passed() {
        let _ = std::fs::remove_file(&o.recording);
    }
    o
}

pub fn run(args: &RegressArgs) -> anyhow::Result<ExitCode> {
    let scenarios = collect(args)?;
    if scenarios.is_empty() {
        anyhow::bail!("no scenarios to run (all are `full = true`; add --full)");
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, scenarios.len());
    println!("regress: {} scenarios on {jobs} workers, build {}", scenarios.len(), regress::build_id());
    let cancel = super::run::cancel_flag();
    let t0 = Instant::now();
    let done = AtomicUsize::new(0);
    let results = super::parallel::run_indexed(scenarios.len(), jobs, &cancel, |i| {
        let s = &scenarios[i];
        let o = run_one(s, &args.out, &cancel);
        let k = done.fetch_add(1, Ordering::SeqCst) + 1;
        let what = match &o.observed {
            Ok(obs) => format!("sim {:.1} s, wall {:.2} s", obs.sim_time, obs.wall_time),
            Err(e) => format!("error: {e}"),
        };
        println!("  [{k}/{}] {:<24} {} ({what})", scenarios.len(), s.name, if o.passed() { "pass" } else { "FAIL" });
        o
    });
    let interrupted = results.iter().any(Option::is_none);

    println!();
    println!("{:<24} {:<6} {:>7} {:>9} {:>8}  what differed", "scenario", "result", "checks", "sim s", "wall s");
    let mut failed = 0;
    let mut errors = 0;
    for (s, o) in scenarios.iter().zip(&results) {
        let Some(o) = o else {
            println!("{:<24} {:<6}", s.name, "not run (interrupted)");
            continue;
        };
        let (sim, wall) = o.observed.as_ref().map_or((f64::NAN, f64::NAN), |x| (x.sim_time, x.wall_time));
        let bad: Vec<&Finding> = o.findings.iter().filter(|f| !f.ok).collect();
        let first = match (&o.observed, bad.first()) {
            (Err(e), _) => format!("could not run: {e}"),
            (Ok(_), Some(f)) => format!("{}: expected {}, got {}", f.field, f.expected, f.actual),
            (Ok(_), None) => String::new(),
        };
        let result = if o.passed() { "pass" } else { "FAIL" };
        println!(
            "{:<24} {:<6} {:>3}/{:<3} {:>9.2} {:>8.2}  {first}",
            s.name,
            result,
            o.findings.len() - bad.len(),
            o.findings.len(),
            sim,
            wall
        );
        failed += usize::from(!o.passed());
        errors += usize::from(o.observed.is_err());
    }
    // Details: every differing expectation, notes, and where the recording is.
    for (s, o) in scenarios.iter().zip(&results) {
        let Some(o) = o else { continue };
        let notes: Vec<&Finding> = o.findings.iter().filter(|f| !f.compared).collect();
        if o.passed() && notes.is_empty() {
            continue;
        }
        println!("\n{} ({}):", s.name, s.path.display());
        for f in o.findings.iter().filter(|f| !f.ok) {
            println!(
                "  {}: expected {}, got {}{}",
                f.field,
                f.expected,
                f.actual,
                if f.note.is_empty() { String::new() } else { format!("  ({})", f.note) }
            );
        }
        for f in notes {
            println!("  note: {}: {}", f.field, f.note);
        }
        if !o.passed() {
            if let Err(e) = &o.observed {
                println!("  could not run: {e}");
            }
            if o.recording.exists() {
                println!("  recording: {}   (open with: rerun {})", o.recording.display(), o.recording.display());
            }
            if let Ok(obs) = &o.observed {
                println!("  replay: kitchen-sim regress {}", s.path.display());
                if s.spec.problem.is_none() {
                    println!(
                        "      or: kitchen-sim --scene {} --seed {} --motion {}{}{} --record run.rrd",
                        s.resolve(&s.spec.scene).display(),
                        s.spec.seed,
                        s.spec.motion,
                        s.spec.inject.as_deref().map(|f| format!(" --inject {f}")).unwrap_or_default(),
                        if s.spec.shift > 0.0 || s.spec.turn > 0.0 {
                            format!(" --shift {} --turn {}", s.spec.shift, s.spec.turn)
                        } else {
                            String::new()
                        }
                    );
                }
                println!("  outcome: {} ({})", if obs.success { "success" } else { "failure" }, obs.reason);
            }
        }
    }
    if args.bless {
        println!();
        for (s, o) in scenarios.iter().zip(&results) {
            let Some(Outcome { observed: Ok(obs), recording, .. }) = o else { continue };
            if s.spec.expect.error.is_some() {
                println!("bless: {} expects a refusal; left as it is", s.path.display());
                continue;
            }
            let _ = std::fs::remove_file(recording);
            let old = std::fs::read_to_string(&s.path).with_context(|| format!("reading {}", s.path.display()))?;
            let new = bless::bless(s, &old, obs)?;
            let d = bless::diff(&s.path.display().to_string(), &old, &new);
            if d.is_empty() {
                println!("bless: {} unchanged", s.path.display());
            } else {
                print!("{d}");
                std::fs::write(&s.path, &new).with_context(|| format!("writing {}", s.path.display()))?;
                println!("bless: rewrote {}", s.path.display());
            }
        }
    }
    println!(
        "\nregress: {} scenarios, {} passed, {} failed{}{} in {:.1} s on {jobs} workers",
        scenarios.len(),
        results.iter().flatten().filter(|o| o.passed()).count(),
        failed,
        if errors > 0 { format!(" ({errors} could not run)") } else { String::new() },
        if interrupted { ", interrupted" } else { "" },
        t0.elapsed().as_secs_f64()
    );
    if args.bless {
        return Ok(if errors == 0 && !interrupted { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) });
    }
    Ok(if failed == 0 && !interrupted { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
