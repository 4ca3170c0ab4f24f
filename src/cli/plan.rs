//! `kitchen-sim plan DOMAIN PROBLEM` and `kitchen-sim validate DOMAIN PROBLEM PLAN`.
//!
//! Exit codes of `plan`: 0 a plan was found, 3 the problem is proved unsolvable, 4 a time or memory limit was
//! reached, 2 bad input. `validate`: 0 valid, 1 invalid, 2 bad input.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;

use kitchen_sim::pddl::{self, HeuristicKind, PlanOptions, PlanOutcome, SearchKind};

pub const EXIT_UNSOLVABLE: u8 = 3;
pub const EXIT_LIMIT: u8 = 4;

#[derive(Args, Debug)]
pub struct PlanArgs {
    pub domain: PathBuf,
    pub problem: PathBuf,
    /// Search engine.
    #[arg(long, value_enum, default_value_t = PlanOptions::default().search)]
    pub search: SearchKind,
    /// Heuristic (default: h_FF for ehc/gbfs/wastar, h_max for astar, none for bfs).
    #[arg(long, value_enum)]
    pub heuristic: Option<HeuristicKind>,
    /// Also write the plan to this file.
    #[arg(long)]
    pub plan_file: Option<PathBuf>,
    /// Time limit for grounding and search, in seconds.
    #[arg(long, value_parser = timeout_value)]
    pub timeout: Option<f64>,
    /// Keep the plan exactly as the search found it (no shortcuts, no redundant-action elimination, no anytime
    /// improvement).
    #[arg(long)]
    pub no_postprocess: bool,
    /// Heuristic evaluations for anytime improvement of satisficing plans (at least as many as the first plan
    /// took; 0: off). A count, not a time, so plans do not depend on the machine.
    #[arg(long, default_value_t = PlanOptions::default().improve_evaluations)]
    pub improve: u64,
    /// Transitions in the plan neighborhood graph searched for a shorter plan during post-processing (0: off).
    #[arg(long, default_value_t = PlanOptions::default().neighborhood_transitions)]
    pub neighborhood: usize,
    /// Print the statistics as one JSON object instead of comment lines.
    #[arg(long)]
    pub json: bool,
}

/// `--timeout`'s value: seconds, above 0 and at most 10^6.
pub fn timeout_value(s: &str) -> Result<f64, String> {
    super::numbers::in_range(0.0..=1e6, true)(s)
}

#[derive(Args, Debug)]
pub struct ValidateArgs {
    pub domain: PathBuf,
    pub problem: PathBuf,
    pub plan: PathBuf,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

pub fn plan(a: &PlanArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let timeout = match a.timeout {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            anyhow::bail!("--timeout must be a positive number of seconds, got {t}")
        }
        Some(t) => Some(Duration::from_secs_f64(t)),
        None => None,
    };
    if let Some(f) = &a.plan_file {
        // Checked before anything is read or searched: the plan must not replace the domain or problem.
        let mut claims = kitchen_sim::output::Claims::new();
        claims.input("PDDL domain", &a.domain).input("PDDL problem", &a.problem);
        claims.output(f, kitchen_sim::output::OutputKind::Text)?;
    }
    let (domain, problem) = pddl::load(&a.domain, &a.problem)?;
    let parse_time = t0.elapsed();
    let opts = PlanOptions {
        search: a.search,
        heuristic: a.heuristic,
        timeout,
        postprocess: !a.no_postprocess,
        improve_evaluations: if a.no_postprocess { 0 } else { a.improve },
        neighborhood_transitions: if a.no_postprocess { 0 } else { a.neighborhood },
        exclude: Vec::new(),
    };
    let r = pddl::solve(&domain, &problem, &opts)?;
    let total = t0.elapsed();
    let (status, code) = match &r.outcome {
        PlanOutcome::Solved(_) => ("solved", ExitCode::SUCCESS),
        PlanOutcome::Unsolvable(_) => ("unsolvable", ExitCode::from(EXIT_UNSOLVABLE)),
        PlanOutcome::Limit(_) => ("limit", ExitCode::from(EXIT_LIMIT)),
    };
    let steps = match &r.outcome {
        PlanOutcome::Solved(s) => s.clone(),
        _ => vec![],
    };
    let mut cost = None;
    if let PlanOutcome::Solved(s) = &r.outcome {
        // Every plan is checked against the lifted model before it is printed.
        let checked = pddl::validate::validate_cost(&domain, &problem, s)
            .context("internal error: the planner produced an invalid plan")?;
        cost = Some(checked.cost);
        if let Some(f) = &a.plan_file {
            kitchen_sim::output::atomic::write(f, pddl::plan::format_plan(s).as_bytes())
                .with_context(|| format!("writing {}", f.display()))?;
        }
    }
    let reason = match &r.outcome {
        PlanOutcome::Solved(_) => String::new(),
        PlanOutcome::Unsolvable(w) | PlanOutcome::Limit(w) => w.clone(),
    };
    if a.json {
        let j = serde_json::json!({
            "domain": a.domain.display().to_string(), "problem": a.problem.display().to_string(),
            "status": status, "reason": reason, "search": r.engine, "heuristic": r.heuristic,
            "plan": steps.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
            "length": if steps.is_empty() && status != "solved" { serde_json::Value::Null } else { steps.len().into() },
            "raw_length": r.raw_length, "cost": cost, "metric": problem.metric,
            "facts": r.facts, "operators": r.operators,
            "reachable_actions": r.ground.reachable_actions, "static_predicates": r.ground.static_predicates,
            "negated_facts": r.ground.negated_facts, "initial_h": r.initial_h,
            "expanded": r.stats.expanded, "evaluated": r.stats.evaluated, "generated": r.stats.generated,
            "dead_ends": r.stats.dead_ends, "ehc_fallback": r.stats.fallback, "improvements": r.stats.improvements,
            "parse_ms": ms(parse_time), "ground_ms": ms(r.ground_time), "search_ms": ms(r.search_time), "total_ms": ms(total),
        });
        outln!("{j}");
        return Ok(code);
    }
    out!("{}", pddl::plan::format_plan(&steps));
    match &r.outcome {
        PlanOutcome::Solved(s) => {
            let cost = match cost {
                Some(c) if problem.metric => format!(", cost {c} (total-cost)"),
                _ => String::new(),
            };
            match r.raw_length {
                Some(raw) if raw != s.len() => {
                    outln!("; plan length {}{cost} ({} steps before post-processing)", s.len(), raw)
                }
                _ => outln!("; plan length {}{cost}", s.len()),
            }
        }
        PlanOutcome::Unsolvable(w) => outln!("; unsolvable: {w}"),
        PlanOutcome::Limit(w) => outln!("; no plan: {w}"),
    }
    outln!(
        "; search: {}, heuristic {}{}",
        r.engine,
        r.heuristic,
        if r.stats.fallback { " (EHC failed; best-first fallback)" } else { "" }
    );
    outln!(
        "; task: {} facts, {} operators ({} reachable ground actions, {} static predicates, {} negated facts)",
        r.facts,
        r.operators,
        r.ground.reachable_actions,
        r.ground.static_predicates,
        r.ground.negated_facts
    );
    outln!(
        "; search: expanded {}, evaluated {}, generated {}, dead ends {}, initial h {}",
        r.stats.expanded,
        r.stats.evaluated,
        r.stats.generated,
        r.stats.dead_ends,
        r.initial_h.map_or("inf".to_string(), |h| h.to_string())
    );
    outln!(
        "; time: parse {:.2} ms, ground {:.2} ms, search {:.2} ms, total {:.2} ms",
        ms(parse_time),
        ms(r.ground_time),
        ms(r.search_time),
        ms(total)
    );
    Ok(code)
}

pub fn validate(a: &ValidateArgs) -> anyhow::Result<ExitCode> {
    let (domain, problem) = pddl::load(&a.domain, &a.problem)?;
    let steps = pddl::load_plan(&a.plan)?;
    match pddl::validate::validate_cost(&domain, &problem, &steps) {
        Ok(c) => {
            let cost = if problem.metric { format!(", cost {} (total-cost)", c.cost) } else { String::new() };
            outln!("valid: {} steps reach the goal of {}{cost}", steps.len(), problem.name);
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            outln!("invalid: {e}");
            Ok(ExitCode::from(super::EXIT_FAILED))
        }
    }
}
