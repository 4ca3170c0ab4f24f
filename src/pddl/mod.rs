//! Classical planning for PDDL with typing, ADL (negation, disjunction, quantifiers, conditional effects),
//! equality and action costs, in stages as Fast Downward does it: parse ([`sexpr`], [`parse`]) -> normalize and
//! ground ([`formula`], [`ground`], producing a [`task::Task`]) -> search
//! ([`search`] engines with [`heuristic`]s) -> validate ([`validate`], on the lifted model). [`solve`] runs the
//! pipeline and times each phase.

pub mod ast;
pub mod formula;
pub mod ground;
pub mod heuristic;
pub mod parse;
pub mod plan;
pub mod search;
pub mod sexpr;
pub mod task;
pub mod typecheck;
pub mod validate;

use std::path::Path;
use std::time::{Duration, Instant};

pub use ast::{Domain, Problem};
pub use plan::PlanStep;

use heuristic::{Blind, CostType, Heuristic, Relaxed, RelaxedKind};
use search::{
    AStar, BreadthFirst, EnforcedHillClimbing, GreedyBestFirst, Limits, SearchEngine, SearchOutcome, SearchStats,
};

/// A position in a source file (1-based).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Pos {
    pub line: u32,
    pub col: u32,
}

/// A PDDL input error: file, line, column and what was expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{col}: {message}", line = pos.line, col = pos.col)]
pub struct PddlError {
    pub file: String,
    pub pos: Pos,
    pub message: String,
}

impl PddlError {
    pub fn at(file: &str, pos: Pos, message: impl Into<String>) -> PddlError {
        PddlError { file: file.to_string(), pos, message: message.into() }
    }
}

/// Why files could not be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {error}")]
    Io {
        path: String,
        /// The reason (in the message itself, so an error chain does not repeat it).
        error: std::io::Error,
    },
    #[error(transparent)]
    Pddl(#[from] PddlError),
}

/// Reads a PDDL file; a UTF-8 byte-order mark (some editors write one) is not part of the text.
fn read(path: &Path) -> Result<String, LoadError> {
    let text =
        std::fs::read_to_string(path).map_err(|error| LoadError::Io { path: path.display().to_string(), error })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// Reads and parses a domain and a problem file.
pub fn load(domain: &Path, problem: &Path) -> Result<(Domain, Problem), LoadError> {
    let d = parse::parse_domain(&read(domain)?, &domain.display().to_string())?;
    typecheck::check_domain(&d)?;
    let p = parse::parse_problem(&read(problem)?, &problem.display().to_string(), &d)?;
    typecheck::check_problem(&d, &p)?;
    Ok((d, p))
}

/// Reads a plan file.
pub fn load_plan(path: &Path) -> Result<Vec<PlanStep>, LoadError> {
    Ok(plan::parse_plan(&read(path)?, &path.display().to_string())?)
}

/// The search engines offered on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchKind {
    /// Enforced hill climbing with helpful actions, falling back to greedy best-first search.
    Ehc,
    /// Lazy greedy best-first search with preferred operators.
    Gbfs,
    /// Breadth-first search (shortest plans).
    Bfs,
    /// A* (optimal with an admissible heuristic: h_max).
    Astar,
    /// Weighted A* (w = 2).
    Wastar,
    /// Best-first width search BFWS(f5): novelty, then unachieved goals.
    Bfws,
}

/// The heuristics offered on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeuristicKind {
    /// h_FF as in FF 2.3 (relaxed planning graph layers), with helpful actions.
    Ff,
    /// h_FF from h_add best supporters (as in Fast Downward), with preferred operators.
    Ffadd,
    Add,
    Max,
    Blind,
}

impl SearchKind {
    /// The heuristic used when none is given.
    pub fn default_heuristic(self) -> HeuristicKind {
        match self {
            SearchKind::Ehc | SearchKind::Gbfs | SearchKind::Wastar | SearchKind::Bfws => HeuristicKind::Ff,
            SearchKind::Astar => HeuristicKind::Max,
            SearchKind::Bfs => HeuristicKind::Blind,
        }
    }

    /// Whether the engine's plans are guaranteed shortest (then they are not post-processed).
    pub fn optimal(self, h: HeuristicKind) -> bool {
        match self {
            SearchKind::Bfs => true,
            SearchKind::Astar => matches!(h, HeuristicKind::Max | HeuristicKind::Blind),
            _ => false,
        }
    }
}

/// Planner options.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    pub search: SearchKind,
    pub heuristic: Option<HeuristicKind>,
    pub timeout: Option<Duration>,
    /// Shorten satisficing plans (shortcuts along the plan's states, redundant-action elimination).
    pub postprocess: bool,
    /// Heuristic evaluations for anytime improvement of a satisficing plan (weighted A* passes with w = 5, 3,
    /// 2, 1 bounded by the best length so far), at least this many and at least as many as the first plan took.
    /// 0 turns improvement off. Counted, not timed, so results do not depend on the machine.
    pub improve_evaluations: u64,
    /// Transitions in the plan neighborhood graph searched for shorter plans during post-processing (0: none).
    pub neighborhood_transitions: usize,
    /// Ground actions left out of the task (constraints from outside the symbolic model).
    pub exclude: Vec<ground::Exclusion>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            search: SearchKind::Ehc,
            heuristic: None,
            timeout: None,
            postprocess: true,
            improve_evaluations: 5000,
            neighborhood_transitions: 100_000,
            exclude: Vec::new(),
        }
    }
}

/// How planning ended.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanOutcome {
    Solved(Vec<PlanStep>),
    /// Proved unsolvable (exhausted search or an unreachable goal), with the reason.
    Unsolvable(String),
    /// A time or memory limit stopped the search.
    Limit(String),
}

/// The result of [`solve`], with statistics.
#[derive(Clone, Debug)]
pub struct PlanResult {
    pub outcome: PlanOutcome,
    pub engine: String,
    pub heuristic: &'static str,
    pub facts: usize,
    pub operators: usize,
    pub ground: task::GroundStats,
    pub initial_h: Option<u32>,
    pub stats: SearchStats,
    /// Length before redundant-action elimination.
    pub raw_length: Option<usize>,
    /// The plan's cost under the problem's metric (`None` without a metric).
    pub plan_cost: Option<u64>,
    pub ground_time: Duration,
    pub search_time: Duration,
}

/// Grounds and solves a parsed problem.
/// The time limit covers grounding, search and post-processing; a task too large to ground is a limit too.
pub fn solve(domain: &Domain, problem: &Problem, opts: &PlanOptions) -> Result<PlanResult, PddlError> {
    let start = Instant::now();
    let deadline = opts.timeout.map(|t| start + t);
    let task = match ground::ground_within(domain, problem, &opts.exclude, deadline)? {
        Ok(task) => task,
        Err(limit) => {
            return Ok(PlanResult {
                outcome: PlanOutcome::Limit(limit),
                engine: format!("{:?}", opts.search).to_lowercase(),
                heuristic: "-",
                facts: 0,
                operators: 0,
                ground: task::GroundStats::default(),
                initial_h: None,
                stats: SearchStats::default(),
                raw_length: None,
                plan_cost: None,
                ground_time: start.elapsed(),
                search_time: Duration::ZERO,
            });
        }
    };
    let ground_time = start.elapsed();
    let opts = PlanOptions { timeout: opts.timeout.map(|t| t.saturating_sub(ground_time)), ..opts.clone() };
    solve_task(&task, &opts, ground_time)
}

/// Solves a grounded task.
pub fn solve_task(task: &task::Task, opts: &PlanOptions, ground_time: Duration) -> Result<PlanResult, PddlError> {
    let hk = opts.heuristic.unwrap_or(opts.search.default_heuristic());
    let mut h: Box<dyn Heuristic> = match hk {
        HeuristicKind::Ff => Box::new(Relaxed::new(task, RelaxedKind::FF)),
        HeuristicKind::Ffadd => Box::new(Relaxed::new(task, RelaxedKind::FFAdd)),
        HeuristicKind::Add => Box::new(Relaxed::new(task, RelaxedKind::Add)),
        HeuristicKind::Max => Box::new(Relaxed::new(task, RelaxedKind::Max)),
        HeuristicKind::Blind => Box::new(Blind::new(task)),
    };
    let mut engine: Box<dyn SearchEngine> = match opts.search {
        SearchKind::Ehc => Box::new(EnforcedHillClimbing::default()),
        SearchKind::Gbfs => Box::new(GreedyBestFirst { preferred: true }),
        SearchKind::Bfs => Box::new(BreadthFirst),
        SearchKind::Astar => Box::new(AStar { weight: 1, bound: None }),
        SearchKind::Wastar => Box::new(AStar { weight: 2, bound: None }),
        SearchKind::Bfws => Box::new(search::Bfws),
    };
    let t0 = Instant::now();
    let limits = Limits { deadline: opts.timeout.map(|t| t0 + t), ..Default::default() };
    let initial_h = h.evaluate(&task.init);
    let mut stats = SearchStats::default();
    let mut raw_length = None;
    let mut plan_cost = None;
    let outcome = if let Some(why) = &task.unreachable_goal {
        PlanOutcome::Unsolvable(format!("goal {why}"))
    } else {
        match engine.search(task, h.as_mut(), &limits, &mut stats) {
            SearchOutcome::Solved(mut plan) => {
                raw_length = Some(plan.len());
                let mut proven = false;
                // One successor generator for post-processing and the passes, built if either runs.
                let succ = std::cell::OnceCell::new();
                let succ = || succ.get_or_init(|| task::SuccessorGenerator::new(task));
                if opts.postprocess && !opts.search.optimal(hk) {
                    (plan, proven) = search::improve_plan(task, succ(), &plan, opts.neighborhood_transitions);
                }
                // A plan proven optimal (the neighborhood graph was the whole state space) needs no passes.
                if opts.improve_evaluations > 0 && !opts.search.optimal(hk) && !proven {
                    let budget = opts.improve_evaluations;
                    let improve_limits = limits.with_evaluation_budget(&stats, budget);
                    // Under a cost metric the passes search by cost, with h_FF counting costs.
                    let mut cost_h = task.metric.then(|| Relaxed::with_costs(task, RelaxedKind::FFAdd, CostType::Cost));
                    let measure = |p: &[task::OpId]| if task.metric { task.plan_cost(p) } else { p.len() as u64 };
                    for w in [2, 1] {
                        if plan.is_empty() {
                            break;
                        }
                        let bound = measure(&plan).min(u32::MAX as u64 / 2) as u32;
                        let mut pass = AStar { weight: w, bound: Some(bound) };
                        let hp: &mut dyn Heuristic = match cost_h.as_mut() {
                            Some(c) => c,
                            None => h.as_mut(),
                        };
                        match pass.search_with(task, succ(), hp, &improve_limits, &mut stats) {
                            SearchOutcome::Solved(p) if measure(&p) < measure(&plan) => {
                                stats.improvements += 1;
                                plan = if opts.postprocess {
                                    search::improve_plan(task, succ(), &p, opts.neighborhood_transitions).0
                                } else {
                                    p
                                };
                            }
                            SearchOutcome::Limit(_) => break,
                            // A pass that runs out of states has expanded every state whose best `g`
                            // through unpruned states keeps `g + h` under the bound: a set that the weight,
                            // which only orders the expansions, does not change. The next pass, with the same
                            // bound, would evaluate the same states and find nothing either.
                            SearchOutcome::Unsolvable => break,
                            SearchOutcome::Solved(_) => {}
                        }
                    }
                }
                debug_assert!(task.is_plan(&plan));
                plan_cost = task.metric.then(|| task.plan_cost(&plan));
                PlanOutcome::Solved(
                    plan.iter()
                        .map(|&op| &task.operators[op as usize].name)
                        .filter(|n| *n != ground::GOAL_OPERATOR)
                        .map(|n| PlanStep::from_operator_name(n))
                        .collect(),
                )
            }
            SearchOutcome::Unsolvable => PlanOutcome::Unsolvable("the reachable state space was exhausted".into()),
            SearchOutcome::Limit(why) => PlanOutcome::Limit(why),
        }
    };
    Ok(PlanResult {
        outcome,
        engine: engine.name(),
        heuristic: h.name(),
        facts: task.facts.len(),
        operators: task.operators.len(),
        ground: task.stats.clone(),
        initial_h,
        stats,
        raw_length,
        plan_cost,
        ground_time,
        search_time: t0.elapsed(),
    })
}
