//! `kitchen-sim inspect FILE...`: what a recording holds, read back with the rerun crate (`.rrd`) or the mcap
//! crate (`.mcap`): entities or channels, the time range, the plan and the outcome, and whether the file was
//! finished. Exits 1 if a file is incomplete or inconsistent.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use kitchen_sim::record::inspect::{read_mcap, read_rrd};

use super::EXIT_FAILED;

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// Recordings (.rrd or .mcap).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

fn print_text(title: &str, text: Option<&String>) {
    if let Some(t) = text {
        outln!("  {title}:");
        for l in t.lines().filter(|l| !l.trim().is_empty()) {
            outln!("    {l}");
        }
    }
}

/// Set in the child processes that read one `.rrd` each.
const ISOLATED: &str = "KITCHEN_SIM_INSPECT_ISOLATED";

/// Reads each `.rrd` in a child process of its own. Rerun's decoder (arrow's IPC reader) allocates the lengths
/// a damaged file claims, and an impossible allocation aborts the process, which no handler can catch; a child
/// that dies that way is reported as a damaged file, and the other files are still read.
fn run_isolated(a: &InspectArgs) -> anyhow::Result<ExitCode> {
    let exe = std::env::current_exe().context("finding this program to read recordings in a child process")?;
    let mut worst = 0u8;
    for f in &a.files {
        // Its report goes straight to our output; its errors are passed on unless it died of an abort, whose
        // message ("memory allocation of ... bytes failed") is replaced by what it means.
        let out = std::process::Command::new(&exe)
            .arg("inspect")
            .arg(f)
            .env(ISOLATED, "1")
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::inherit())
            .stderr(std::process::Stdio::piped())
            .output()
            .with_context(|| format!("reading {}: starting a child process", f.display()))?;
        let code = match out.status.code() {
            Some(c) => {
                eprint!("{}", String::from_utf8_lossy(&out.stderr));
                u8::try_from(c).unwrap_or(super::EXIT_ERROR)
            }
            None => {
                eprintln!("error: reading {}: its data is damaged (the decoder aborted on it)", f.display());
                super::EXIT_ERROR
            }
        };
        worst = worst.max(code);
    }
    Ok(ExitCode::from(worst))
}

pub fn run(a: &InspectArgs) -> anyhow::Result<ExitCode> {
    let has_rrd = a.files.iter().any(|f| !f.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap")));
    if has_rrd && std::env::var_os(ISOLATED).is_none() {
        return run_isolated(a);
    }
    let mut ok = true;
    for f in &a.files {
        let is_mcap = f.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        if is_mcap {
            let s = quietly(|| read_mcap(f)).with_context(|| format!("reading {}", f.display()))?;
            outln!("{} (MCAP, written by {:?})", f.display(), s.library);
            match s.log_time {
                Some((a, b)) => outln!(
                    "  {} messages in {} chunks, log time {:.3} .. {:.3} s",
                    s.messages,
                    s.chunks,
                    a as f64 * 1e-9,
                    b as f64 * 1e-9
                ),
                None => outln!("  no messages"),
            }
            outln!("  {:<22} {:>8} {:>10}  schema", "channel", "messages", "encoding");
            for c in &s.channels {
                let schema = c.schema.as_ref().map_or("(none)".to_string(), |(n, e)| format!("{n} ({e})"));
                outln!("  {:<22} {:>8} {:>10}  {schema}", c.topic, c.messages, c.message_encoding);
            }
            print_text("plan", s.task_text.get("/task/plan"));
            print_text("outcome", s.task_text.get("/task/summary"));
            let problems = s.problems();
            if problems.is_empty() {
                outln!("  complete: summary section present, counts match it, log times monotonic");
            } else {
                ok = false;
                for p in problems {
                    outln!("  PROBLEM: {p}");
                }
            }
        } else {
            let s = quietly(|| read_rrd(f)).with_context(|| format!("reading {}", f.display()))?;
            outln!("{} (Rerun, application {:?})", f.display(), s.application_id.as_deref().unwrap_or("?"));
            outln!(
                "  recording: id {:?}, name {:?}",
                s.recording_id.as_deref().unwrap_or("?"),
                s.recording_name.as_deref().unwrap_or("(none)")
            );
            if !s.properties.is_empty() {
                let props: Vec<String> = s.properties.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                outln!("  properties: {}", props.join(", "));
            }
            outln!(
                "  {} messages, {} chunks ({} static), {} rows, {} entities, timelines {:?}",
                s.messages,
                s.chunks,
                s.static_chunks,
                s.rows,
                s.entities.len(),
                s.timelines
            );
            if let Some((a, b)) = s.sim_time {
                outln!("  sim_time {a:.3} .. {b:.3} s");
            }
            let mut groups: std::collections::BTreeMap<String, usize> = Default::default();
            for e in s.entities.keys() {
                let parts: Vec<&str> = e.trim_start_matches('/').split('/').collect();
                let g = parts.iter().take(2).copied().collect::<Vec<_>>().join("/");
                *groups.entry(g).or_default() += 1;
            }
            outln!("  entities: {}", groups.iter().map(|(g, n)| format!("{g} ({n})")).collect::<Vec<_>>().join(", "));
            print_text("plan", s.task_text.get("task/plan"));
            print_text("outcome", s.task_text.get("task/summary"));
            if s.has_footer {
                outln!("  complete: the footer was written");
            } else {
                ok = false;
                outln!("  PROBLEM: no footer (the recording was not finished)");
            }
        }
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}

/// Runs a reader with the panic message silenced: the readers turn a decoder's panic on a damaged file into an
/// error that says so, and the default hook would print a backtrace for it first. (The hook is process-wide;
/// `inspect` reads on this one thread.)
fn quietly<T>(f: impl FnOnce() -> T) -> T {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let out = f();
    std::panic::set_hook(previous);
    out
}
