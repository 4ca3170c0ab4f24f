//! `kitchen-sim regress [SCENARIOS...] [--full] [--bless] [--jobs N] [--out DIR] [--junit FILE]`: runs regression scenarios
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

use super::{EXIT_FAILED, junit};

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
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
    /// Also write the results as JUnit XML (GitHub Actions, GitLab and Jenkins read it).
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
    /// Run only shard K of N (scenarios K, K+N, K+2N, ... in the order they are collected); without it, from
    /// KITCHEN_SIM_SHARD, a Kubernetes Indexed Job or a Slurm job array (see the README).
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Also write one JSON line per scenario (what `regress merge` combines).
    #[arg(long, value_name = "FILE")]
    jsonl: Option<PathBuf>,
    #[command(subcommand)]
    pub action: Option<RegressAction>,
}

#[derive(clap::Subcommand, Debug)]
pub enum RegressAction {
    /// Combine the `--jsonl` files of the shards of one run into its table and exit code.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    #[command(flatten)]
    rows: super::shard::MergeFiles,
    /// Write the merged results as JUnit XML.
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
}

/// Claims the report outputs (`--junit`, `--jsonl`) against the scenario files and each other.
fn claim_reports(junit: Option<&Path>, jsonl: Option<&Path>, scenarios: &[Scenario]) -> anyhow::Result<()> {
    let mut claims = kitchen_sim::output::Claims::new();
    for s in scenarios {
        claims.input("scenario", &s.path);
    }
    if let Some(j) = junit {
        claims.output(j, kitchen_sim::output::OutputKind::JUnit)?;
    }
    if let Some(j) = jsonl {
        claims.output(j, kitchen_sim::output::OutputKind::Rows)?;
    }
    Ok(())
}

/// Whether a folder entry is a scenario file: a regular file (or a link to one) named `*.toml` in any case,
/// not hidden and not an editor's lock or backup file. Anything else is skipped, and said so.
fn scenario_file(path: &Path) -> Result<(), &'static str> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    if !path.extension().is_some_and(|x| x.eq_ignore_ascii_case("toml")) {
        return Err("not *.toml");
    }
    if name.starts_with('.') || name.starts_with('#') || name.ends_with('~') {
        return Err("a hidden, lock or backup file");
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(()),
        Ok(_) => Err("not a regular file"),
        Err(_) => Err("unreadable"),
    }
}

/// The scenario files named or found in the folders named; `full = true` ones only with `--full` (unless
/// named one by one).
fn collect(args: &RegressArgs) -> anyhow::Result<Vec<Scenario>> {
    let mut out = Vec::new();
    for p in &args.scenarios {
        if p.is_dir() {
            let mut files = Vec::new();
            let mut skipped = Vec::new();
            for e in std::fs::read_dir(p).with_context(|| format!("reading the scenario folder {}", p.display()))? {
                let f = e.with_context(|| format!("reading the scenario folder {}", p.display()))?.path();
                match scenario_file(&f) {
                    Ok(()) => files.push(f),
                    // Other files (recordings, notes) are expected in a folder; say only what looks like a
                    // scenario and is left out.
                    Err(why) if why != "not *.toml" => skipped.push(format!("{} ({why})", f.display())),
                    Err(_) => {}
                }
            }
            files.sort();
            skipped.sort();
            for s in &skipped {
                eprintln!("regress: skipping {s}");
            }
            if files.is_empty() {
                anyhow::bail!("{}: no scenario files (*.toml) in this folder", p.display());
            }
            for f in files {
                let s = Scenario::load(&f)?;
                if !s.spec.full || args.full {
                    out.push(s);
                }
            }
        } else if p.exists() {
            if let Err(why) = scenario_file(p)
                && why != "not *.toml"
            {
                anyhow::bail!("{}: not a scenario file: {why}", p.display());
            }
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
    /// Where the recording of a failing run is kept (written only when it fails).
    recording: PathBuf,
    /// Whether the recording was kept.
    kept: bool,
    /// The run was cut short by Ctrl-C: its observations say nothing about the scenario.
    interrupted: bool,
}

impl Outcome {
    fn passed(&self) -> bool {
        !self.interrupted && self.observed.is_ok() && self.findings.iter().all(|f| f.ok)
    }
}

/// Runs one scenario, recording it under a name of this run's own; the recording takes the scenario's name in
/// `out` only when the run fails, and is removed otherwise: nothing in `out` that this run did not write is
/// touched, and a file there that is not a recording is never replaced.
fn run_one(s: &Scenario, out: &Path, cancel: &std::sync::atomic::AtomicBool) -> Outcome {
    let recording = out.join(format!("{}.rrd", s.name));
    let staged = out.join(format!(".{}.rrd.{}.run", s.name, std::process::id()));
    let run = regress::run_scenario(s, Some(&staged), cancel);
    let interrupted = cancel.load(std::sync::atomic::Ordering::SeqCst);
    let mut o = if let Some(expected) = &s.spec.expect.error {
        // Expected to be refused: the refusal is the outcome.
        let f = regress::check::check_refusal(expected, &run);
        let reason = match &run {
            Err(e) => e.to_string(),
            Ok(o) => o.reason.clone(),
        };
        Outcome {
            observed: Ok(Observed { reason, ..Default::default() }),
            findings: vec![f],
            recording,
            kept: false,
            interrupted,
        }
    } else {
        let observed = run.map_err(|e| e.to_string());
        let findings = observed.as_ref().map(|o| regress::check(s, o)).unwrap_or_default();
        Outcome { observed, findings, recording, kept: false, interrupted }
    };
    if staged.exists() {
        let replaceable = kitchen_sim::output::Claims::new()
            .output(&o.recording, kitchen_sim::output::OutputKind::Rerun)
            .map_err(|e| e.to_string());
        if !o.passed() && replaceable.is_ok() && std::fs::rename(&staged, &o.recording).is_ok() {
            o.kept = true;
        } else {
            if let Err(e) = replaceable
                && !o.passed()
            {
                eprintln!("regress: {}: the recording was not kept: {e}", s.name);
            }
            let _ = std::fs::remove_file(&staged);
        }
    }
    o
}

/// Writes the blessed expectations of the scenarios that ran to completion, each atomically, and says what it
/// did and did not write. An interrupted, panicked or errored run is never blessed.
fn bless_all(scenarios: &[Scenario], results: &[Option<Result<Outcome, String>>]) -> (usize, usize) {
    let (mut written, mut not_written) = (0, 0);
    for (s, o) in scenarios.iter().zip(results) {
        let path = s.path.display();
        let obs = match o {
            None => {
                outln!("bless: {path} not written: not run (interrupted)");
                not_written += 1;
                continue;
            }
            Some(Err(panic)) => {
                outln!("bless: {path} not written: the run panicked: {panic}");
                not_written += 1;
                continue;
            }
            Some(Ok(o)) if o.interrupted => {
                outln!("bless: {path} not written: the run was interrupted");
                not_written += 1;
                continue;
            }
            Some(Ok(Outcome { observed: Err(e), .. })) => {
                outln!("bless: {path} not written: the run could not run: {e}");
                not_written += 1;
                continue;
            }
            Some(Ok(Outcome { observed: Ok(obs), .. })) => obs,
        };
        if s.spec.expect.error.is_some() {
            outln!("bless: {path} expects a refusal; left as it is");
            continue;
        }
        if std::fs::metadata(&s.path).is_ok_and(|m| m.permissions().readonly()) {
            println!("bless: {path} not written: the file is read-only (make it writable to bless it)");
            not_written += 1;
            continue;
        }
        let result = std::fs::read_to_string(&s.path)
            .with_context(|| format!("reading {path}"))
            .and_then(|old| Ok((bless::bless(s, &old, obs)?, old)))
            .and_then(|(new, old)| {
                let d = bless::diff(&path.to_string(), &old, &new);
                if d.is_empty() {
                    return Ok(false);
                }
                out!("{d}");
                kitchen_sim::output::atomic::write(&s.path, new.as_bytes())
                    .with_context(|| format!("writing {path}"))?;
                Ok(true)
            });
        match result {
            Ok(true) => {
                outln!("bless: rewrote {path}");
                written += 1;
            }
            Ok(false) => outln!("bless: {path} unchanged"),
            Err(e) => {
                outln!("bless: {path} not written: {e:#}");
                not_written += 1;
            }
        }
    }
    (written, not_written)
}

pub fn run(args: &RegressArgs) -> anyhow::Result<ExitCode> {
    // First: a signal from here on stops the runs cleanly and is never blessed.
    let cancel = super::run::cancel_flag();
    let all = collect(args)?;
    if all.is_empty() {
        anyhow::bail!("no scenarios to run (all are `full = true`; add --full)");
    }
    let total = all.len();
    let shard = super::shard::from(args.shard.as_deref())?;
    let (index, scenarios): (Vec<usize>, Vec<Scenario>) =
        all.into_iter().enumerate().filter(|(i, _)| super::shard::holds(shard, *i)).unzip();
    let shard_text = shard.map_or(String::new(), |(k, n)| format!(" (shard {k}/{n} of {total})"));
    if scenarios.is_empty() {
        // More shards than scenarios: this one has none, and says so in its outputs.
        outln!("regress: no scenarios in{shard_text}");
        write_reports(args.junit.as_deref(), args.jsonl.as_deref(), &[], None)?;
        return Ok(ExitCode::SUCCESS);
    }
    claim_reports(args.junit.as_deref(), args.jsonl.as_deref(), &scenarios)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, scenarios.len());
    outln!("regress: {} scenarios{shard_text} on {jobs} workers, build {}", scenarios.len(), regress::build_id());
    let t0 = Instant::now();
    let done = AtomicUsize::new(0);
    let results = super::parallel::run_indexed(scenarios.len(), jobs, &cancel, |i| {
        let s = &scenarios[i];
        let o = run_one(s, &args.out, &cancel);
        let k = done.fetch_add(1, Ordering::SeqCst) + 1;
        let what = match &o.observed {
            _ if o.interrupted => "interrupted".to_string(),
            Ok(obs) => format!("sim {:.1} s, wall {:.2} s", obs.sim_time, obs.wall_time),
            Err(e) => format!("error: {e}"),
        };
        let verdict = if o.interrupted {
            "INTR"
        } else if o.passed() {
            "pass"
        } else {
            "FAIL"
        };
        outln!("  [{k}/{}] {:<24} {verdict} ({what})", scenarios.len(), s.name);
        o
    });

    let build = regress::build_id();
    let rows: Vec<Row> =
        scenarios.iter().zip(&results).zip(&index).map(|((s, o), &i)| row_of(i, total, &build, s, o)).collect();
    let walls: Vec<f64> = results
        .iter()
        .map(|o| match o {
            Some(Ok(o)) => o.observed.as_ref().map_or(f64::NAN, |x| x.wall_time),
            _ => f64::NAN,
        })
        .collect();
    print_rows(&rows, Some(&walls));
    write_reports(args.junit.as_deref(), args.jsonl.as_deref(), &rows, Some(&walls))?;
    let blessed = args.bless.then(|| {
        outln!();
        bless_all(&scenarios, &results)
    });
    let t = Tally::of(&rows);
    outln!("\nregress: {}{} in {:.1} s on {jobs} workers", t.line(), shard_text, t0.elapsed().as_secs_f64());
    if let Some((written, not_written)) = blessed {
        outln!("bless: {written} scenario files rewritten, {not_written} not written");
        return Ok(if t.errors == 0 && !t.interrupted && not_written == 0 {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(EXIT_FAILED)
        });
    }
    Ok(t.exit())
}

/// What one scenario came to, as `--jsonl` writes it and `regress merge` reads it: everything the table and
/// the details below it show except wall time, so that the same build gives the same bytes however the
/// scenarios were spread over shards.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
struct Row {
    /// Position in the unsharded run, and how many scenarios it has.
    index: usize,
    of: usize,
    build: String,
    name: String,
    file: String,
    /// "pass", "FAIL", "INTR" (cut short, not compared) or "not run" (interrupted before it started).
    result: String,
    /// Checks that held, and checks.
    checks: Option<(usize, usize)>,
    sim_time: Option<f64>,
    /// The first difference (or why it could not run).
    first: String,
    /// The lines printed below the table for this scenario.
    details: Vec<String>,
    could_not_run: bool,
    panicked: bool,
}

fn row_of(index: usize, of: usize, build: &str, s: &Scenario, o: &Option<Result<Outcome, String>>) -> Row {
    let mut row = Row {
        index,
        of,
        build: build.to_string(),
        name: s.name.clone(),
        file: s.path.display().to_string(),
        result: "not run".into(),
        checks: None,
        sim_time: None,
        first: String::new(),
        details: Vec::new(),
        could_not_run: false,
        panicked: false,
    };
    let o = match o {
        None => return row,
        Some(Err(panic)) => {
            return Row { result: "FAIL".into(), first: panic.clone(), could_not_run: true, panicked: true, ..row };
        }
        Some(Ok(o)) => o,
    };
    row.sim_time = o.observed.as_ref().ok().map(|x| x.sim_time);
    // An interrupted run says nothing about the scenario: its differences are not listed as regressions.
    if o.interrupted {
        return Row { result: "INTR".into(), first: "interrupted (not compared)".into(), ..row };
    }
    let bad: Vec<&Finding> = o.findings.iter().filter(|f| !f.ok).collect();
    row.first = match (&o.observed, bad.first()) {
        (Err(e), _) => format!("could not run: {e}"),
        (Ok(_), Some(f)) => format!("{}: expected {}, got {}", f.field, f.expected, f.actual),
        (Ok(_), None) => String::new(),
    };
    row.result = if o.passed() { "pass" } else { "FAIL" }.into();
    row.checks = Some((o.findings.len() - bad.len(), o.findings.len()));
    row.could_not_run = o.observed.is_err();
    // Details: every differing expectation, notes, and where the recording is.
    let notes: Vec<&Finding> = o.findings.iter().filter(|f| !f.compared).collect();
    let d = &mut row.details;
    for f in &bad {
        d.push(format!(
            "  {}: expected {}, got {}{}",
            f.field,
            f.expected,
            f.actual,
            if f.note.is_empty() { String::new() } else { format!("  ({})", f.note) }
        ));
    }
    for f in notes {
        d.push(format!("  note: {}: {}", f.field, f.note));
    }
    if !o.passed() {
        if let Err(e) = &o.observed {
            d.push(format!("  could not run: {e}"));
        }
        if o.kept {
            d.push(format!("  recording: {}   (open with: rerun {})", o.recording.display(), o.recording.display()));
        }
        if let Ok(obs) = &o.observed {
            d.push(format!("  replay: kitchen-sim regress {}", s.path.display()));
            if s.spec.problem.is_none() {
                d.push(format!(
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
                ));
            }
            d.push(format!("  outcome: {} ({})", if obs.success { "success" } else { "failure" }, obs.reason));
        }
    }
    row
}

/// The table, then each scenario's details. Wall times only where they are known (not in a merge).
fn print_rows(rows: &[Row], walls: Option<&[f64]>) {
    outln!();
    outln!("{:<24} {:<6} {:>7} {:>9} {:>8}  what differed", "scenario", "result", "checks", "sim s", "wall s");
    for (k, r) in rows.iter().enumerate() {
        let wall = walls.and_then(|w| w.get(k)).copied().filter(|w| w.is_finite());
        let wall = wall.map_or("-".to_string(), |w| format!("{w:.2}"));
        let sim = r.sim_time.map_or("-".to_string(), |t| format!("{t:.2}"));
        match (r.result.as_str(), r.checks) {
            ("not run", _) => outln!("{:<24} {:<6}", r.name, "not run (interrupted)"),
            (_, None) if r.panicked => {
                outln!("{:<24} {:<6} {:>7} {:>9} {:>8}  {}", r.name, "FAIL", "-", "-", "-", r.first)
            }
            ("INTR", _) => outln!("{:<24} {:<6} {:>7} {:>9} {:>8}  {}", r.name, "INTR", "-", sim, wall, r.first),
            (result, Some((ok, n))) => {
                outln!("{:<24} {:<6} {:>3}/{:<3} {:>9} {:>8}  {}", r.name, result, ok, n, sim, wall, r.first)
            }
            (result, None) => outln!("{:<24} {:<6} {:>7} {:>9} {:>8}  {}", r.name, result, "-", sim, wall, r.first),
        }
    }
    for r in rows.iter().filter(|r| !r.details.is_empty()) {
        outln!("\n{} ({}):", r.name, r.file);
        for l in &r.details {
            outln!("{l}");
        }
    }
}

/// `--junit` and `--jsonl`, each written atomically.
fn write_reports(
    junit_path: Option<&Path>,
    json: Option<&Path>,
    rows: &[Row],
    walls: Option<&[f64]>,
) -> anyhow::Result<()> {
    if let Some(j) = junit_path {
        let cases: Vec<junit::Case> = rows
            .iter()
            .enumerate()
            .map(|(k, r)| junit::Case {
                name: r.name.clone(),
                file: r.file.clone(),
                time: walls.and_then(|w| w.get(k)).copied().filter(|w| w.is_finite()).unwrap_or(0.0),
                verdict: match r.result.as_str() {
                    "pass" => junit::Verdict::Passed,
                    "not run" | "INTR" => junit::Verdict::Skipped { message: r.first.clone() },
                    _ if r.could_not_run => junit::Verdict::Error { message: r.first.clone() },
                    _ => junit::Verdict::Failed {
                        message: r.first.clone(),
                        details: r.details.iter().map(|l| l.trim()).collect::<Vec<_>>().join("\n"),
                    },
                },
            })
            .collect();
        let build = rows.first().map_or_else(regress::build_id, |r| r.build.clone());
        let xml = junit::report(&cases, &build);
        kitchen_sim::output::atomic::write(j, xml.as_bytes()).with_context(|| format!("writing {}", j.display()))?;
        outln!("junit: {} ({} test cases)", j.display(), cases.len());
    }
    if let Some(p) = json {
        super::shard::write_rows(p, rows)?;
        outln!("json: {} ({} rows)", p.display(), rows.len());
    }
    Ok(())
}

/// The counts of the last line, and the exit code.
struct Tally {
    scenarios: usize,
    passed: usize,
    failed: usize,
    errors: usize,
    panicked: usize,
    interrupted: bool,
}

impl Tally {
    fn of(rows: &[Row]) -> Tally {
        Tally {
            scenarios: rows.len(),
            passed: rows.iter().filter(|r| r.result == "pass").count(),
            failed: rows.iter().filter(|r| r.result == "FAIL").count(),
            errors: rows.iter().filter(|r| r.could_not_run).count(),
            panicked: rows.iter().filter(|r| r.panicked).count(),
            interrupted: rows.iter().any(|r| r.result == "INTR" || r.result == "not run"),
        }
    }
    fn line(&self) -> String {
        format!(
            "{} scenarios, {} passed, {} failed{}{}",
            self.scenarios,
            self.passed,
            self.failed,
            if self.errors > 0 {
                format!(
                    " ({} could not run{})",
                    self.errors,
                    if self.panicked > 0 { format!(", {} panicked", self.panicked) } else { String::new() }
                )
            } else {
                String::new()
            },
            if self.interrupted { ", interrupted" } else { "" }
        )
    }
    fn exit(&self) -> ExitCode {
        if self.failed == 0 && !self.interrupted { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) }
    }
}

/// `regress merge FILES...`: the rows of every shard's `--jsonl`, as one table with the unsharded run's exit
/// code; refuses rows of different builds, duplicates and missing scenarios.
pub fn merge(a: &MergeArgs) -> anyhow::Result<ExitCode> {
    claim_reports(a.junit.as_deref(), a.rows.jsonl.as_deref(), &[])?;
    let mut rows: Vec<Row> = super::shard::read_rows(&a.rows.files, "regress --jsonl")?;
    let first = rows[0].clone();
    if let Some(r) = rows.iter().find(|r| r.build != first.build || r.of != first.of) {
        anyhow::bail!(
            "{} comes from another run (build {}, {} scenarios) than {} (build {}, {} scenarios): merge the shards of one run",
            r.name,
            r.build,
            r.of,
            first.name,
            first.build,
            first.of
        );
    }
    super::shard::complete(&mut rows, first.of, |r| r.index, |i| format!("scenario {}", i + 1))?;
    print_rows(&rows, None);
    write_reports(a.junit.as_deref(), a.rows.jsonl.as_deref(), &rows, None)?;
    let t = Tally::of(&rows);
    outln!("\nregress: {} (merged from {} files)", t.line(), a.rows.files.len());
    Ok(t.exit())
}
