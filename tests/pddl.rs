//! The activity planner: parsing (lexical traps, errors with line and column), grounding, every search engine,
//! optimal lengths on generated families, unsolvability, the validator, and robustness on mutated input.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use kitchen_sim::pddl::{self, HeuristicKind, PlanOptions, PlanOutcome, SearchKind, parse, validate};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shared() -> Option<PathBuf> {
    let p = root().join("../shared/bench/pddl");
    p.exists().then_some(p)
}

fn solve_text(
    domain: &str,
    problem: &str,
    search: SearchKind,
    h: Option<HeuristicKind>,
) -> (PlanOutcome, pddl::Domain, pddl::Problem) {
    let d = parse::parse_domain(domain, "domain.pddl").unwrap();
    let p = parse::parse_problem(problem, "problem.pddl", &d).unwrap();
    let opts = PlanOptions { search, heuristic: h, timeout: Some(Duration::from_secs(60)), ..Default::default() };
    let r = pddl::solve(&d, &p, &opts).unwrap();
    (r.outcome, d, p)
}

/// Solves, validates the plan with the lifted validator, and returns its length.
fn plan_length(domain: &str, problem: &str, search: SearchKind, h: Option<HeuristicKind>) -> usize {
    let (out, d, p) = solve_text(domain, problem, search, h);
    let PlanOutcome::Solved(steps) = out else { panic!("{search:?}/{h:?}: not solved: {out:?}") };
    validate::validate(&d, &p, &steps).unwrap_or_else(|e| panic!("{search:?}/{h:?}: invalid plan: {e}"));
    steps.len()
}

const ALL: [(SearchKind, Option<HeuristicKind>); 9] = [
    (SearchKind::Ehc, None),
    (SearchKind::Gbfs, None),
    (SearchKind::Gbfs, Some(HeuristicKind::Ffadd)),
    (SearchKind::Gbfs, Some(HeuristicKind::Add)),
    (SearchKind::Bfs, None),
    (SearchKind::Astar, None),
    (SearchKind::Wastar, None),
    (SearchKind::Wastar, Some(HeuristicKind::Add)),
    (SearchKind::Bfws, None),
];

#[test]
fn kitchen_default_search_finds_the_optimal_12_step_plan() {
    let (d, p) =
        pddl::load(&root().join("scenes/kitchen/domain.pddl"), &root().join("scenes/kitchen/problem.pddl")).unwrap();
    let r = pddl::solve(&d, &p, &PlanOptions::default()).unwrap();
    let PlanOutcome::Solved(steps) = r.outcome else { panic!("not solved") };
    validate::validate(&d, &p, &steps).unwrap();
    assert_eq!(steps.len(), 12, "plan: {steps:?}");
    // Breadth-first search proves 12 is the optimum.
    let dt = std::fs::read_to_string(root().join("scenes/kitchen/domain.pddl")).unwrap();
    let pt = std::fs::read_to_string(root().join("scenes/kitchen/problem.pddl")).unwrap();
    assert_eq!(plan_length(&dt, &pt, SearchKind::Bfs, None), 12);
    for (s, h) in ALL {
        let n = plan_length(&dt, &pt, s, h);
        assert!(n >= 12, "{s:?} found {n} < optimal");
    }
}

#[test]
fn the_seeds_exact_kitchen_files_parse_and_solve() {
    let Some(dir) = shared() else { return };
    let dir = dir.join("seed-kitchen");
    let dt = std::fs::read_to_string(dir.join("domain.pddl")).unwrap();
    let pt = std::fs::read_to_string(dir.join("problem.pddl")).unwrap();
    for (s, h) in ALL {
        plan_length(&dt, &pt, s, h);
    }
    assert_eq!(plan_length(&dt, &pt, SearchKind::Bfs, None), 12);
    assert_eq!(plan_length(&dt, &pt, SearchKind::Ehc, None), 12);
    // The seed's own printed plan validates too.
    let (d, p) = pddl::load(&dir.join("domain.pddl"), &dir.join("problem.pddl")).unwrap();
    let plan = pddl::load_plan(&dir.join("seed-plan.txt")).unwrap();
    assert_eq!(plan.len(), 12);
    validate::validate(&d, &p, &plan).unwrap();
}

// ---- generated families ---------------------------------------------------------------------------------

const GRIPPER: &str = "(define (domain gripper) (:requirements :strips :typing)
 (:types room ball gripper)
 (:predicates (at-robby ?r - room) (at ?b - ball ?r - room) (free ?g - gripper) (carry ?b - ball ?g - gripper))
 (:action move :parameters (?from ?to - room) :precondition (at-robby ?from)
   :effect (and (at-robby ?to) (not (at-robby ?from))))
 (:action pick :parameters (?b - ball ?r - room ?g - gripper) :precondition (and (at ?b ?r) (at-robby ?r) (free ?g))
   :effect (and (carry ?b ?g) (not (at ?b ?r)) (not (free ?g))))
 (:action drop :parameters (?b - ball ?r - room ?g - gripper) :precondition (and (carry ?b ?g) (at-robby ?r))
   :effect (and (at ?b ?r) (free ?g) (not (carry ?b ?g)))))";

fn gripper_problem(n: usize) -> String {
    let balls: Vec<String> = (1..=n).map(|i| format!("b{i}")).collect();
    format!(
        "(define (problem g{n}) (:domain gripper) (:objects a b - room left right - gripper {} - ball)
         (:init (at-robby a) (free left) (free right) {})
         (:goal (and {})))",
        balls.join(" "),
        balls.iter().map(|b| format!("(at {b} a)")).collect::<String>(),
        balls.iter().map(|b| format!("(at {b} b)")).collect::<String>()
    )
}

const BLOCKS: &str = "(define (domain blocks) (:requirements :strips)
 (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
 (:action pick-up :parameters (?x) :precondition (and (clear ?x) (ontable ?x) (handempty))
   :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
 (:action put-down :parameters (?x) :precondition (holding ?x)
   :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
 (:action stack :parameters (?x ?y) :precondition (and (holding ?x) (clear ?y))
   :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
 (:action unstack :parameters (?x ?y) :precondition (and (on ?x ?y) (clear ?x) (handempty))
   :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty)) (not (on ?x ?y)))))";

/// A tower b1 on b2 ... on bn, to be reversed: every block moves once, 2 actions each, so 2n is optimal.
fn reverse_tower(n: usize) -> String {
    let b: Vec<String> = (1..=n).map(|i| format!("b{i}")).collect();
    let init: String = (0..n - 1).map(|i| format!("(on {} {})", b[i], b[i + 1])).collect();
    let goal: String = (0..n - 1).map(|i| format!("(on {} {})", b[i + 1], b[i])).collect();
    format!(
        "(define (problem t{n}) (:domain blocks) (:objects {}) (:init (handempty) (clear b1) (ontable {}) {init})
         (:goal (and (ontable b1) {goal})))",
        b.join(" "),
        b[n - 1]
    )
}

const LOGISTICS: &str = "(define (domain logistics) (:requirements :strips :typing :equality)
 (:types truck airplane - vehicle package vehicle - physobj airport location - place city place physobj - object)
 (:predicates (in-city ?l - place ?c - city) (at ?o - physobj ?l - place) (in ?p - package ?v - vehicle))
 (:action load :parameters (?p - package ?v - vehicle ?l - place) :precondition (and (at ?v ?l) (at ?p ?l))
   :effect (and (not (at ?p ?l)) (in ?p ?v)))
 (:action unload :parameters (?p - package ?v - vehicle ?l - place) :precondition (and (at ?v ?l) (in ?p ?v))
   :effect (and (not (in ?p ?v)) (at ?p ?l)))
 (:action drive :parameters (?t - truck ?from ?to - place ?c - city)
   :precondition (and (at ?t ?from) (in-city ?from ?c) (in-city ?to ?c) (not (= ?from ?to)))
   :effect (and (not (at ?t ?from)) (at ?t ?to)))
 (:action fly :parameters (?a - airplane ?from ?to - airport) :precondition (and (at ?a ?from) (not (= ?from ?to)))
   :effect (and (not (at ?a ?from)) (at ?a ?to))))";

/// One package from a post office of city 1 to the post office of city 2: truck, plane, truck. Optimal: load,
/// drive, unload, load, fly, unload, then truck 2 drives from its post office to the airport, load, drive, unload:
/// 10 (the trucks start at the post offices).
const LOGISTICS_PROBLEM: &str = "(define (problem l1) (:domain logistics)
 (:objects c1 c2 - city p1 p2 - location a1 a2 - airport t1 t2 - truck plane - airplane pkg - package)
 (:init (in-city p1 c1) (in-city a1 c1) (in-city p2 c2) (in-city a2 c2) (at t1 p1) (at t2 p2) (at plane a1) (at pkg p1))
 (:goal (at pkg p2)))";

#[test]
fn generated_families_have_valid_plans_and_optimal_lengths_where_promised() {
    let cases: Vec<(String, String, usize, &str)> = vec![
        (GRIPPER.into(), gripper_problem(2), 5, "gripper-2"),
        (GRIPPER.into(), gripper_problem(4), 11, "gripper-4"),
        (GRIPPER.into(), gripper_problem(6), 17, "gripper-6"),
        (BLOCKS.into(), reverse_tower(3), 6, "tower-3"),
        (BLOCKS.into(), reverse_tower(5), 10, "tower-5"),
        (LOGISTICS.into(), LOGISTICS_PROBLEM.into(), 10, "logistics"),
    ];
    for (d, p, optimum, name) in cases {
        for (s, h) in ALL {
            let n = plan_length(&d, &p, s, h);
            assert!(n >= optimum, "{name}: {s:?} found {n}, below the optimum {optimum}");
        }
        assert_eq!(plan_length(&d, &p, SearchKind::Bfs, None), optimum, "{name}: breadth-first length");
        assert_eq!(
            plan_length(&d, &p, SearchKind::Astar, Some(HeuristicKind::Max)),
            optimum,
            "{name}: A*/h_max length"
        );
        assert_eq!(
            plan_length(&d, &p, SearchKind::Astar, Some(HeuristicKind::Blind)),
            optimum,
            "{name}: uniform-cost length"
        );
    }
}

/// Plan neighborhood graph search: from the raw plan of greedy best-first search (no post-processing), a budget
/// big enough to hold the whole state space finds the optimum; small budgets give valid plans no longer than the
/// input, and never longer as the budget grows past the whole space.
#[test]
fn plan_neighborhood_search_shortens_plans_and_finds_the_optimum_when_the_graph_is_everything() {
    for (d, p, optimum, name) in [
        (GRIPPER, gripper_problem(4), 11, "gripper-4"),
        (BLOCKS, reverse_tower(5), 10, "tower-5"),
        (LOGISTICS, LOGISTICS_PROBLEM.to_string(), 10, "logistics"),
    ] {
        let dom = parse::parse_domain(d, "domain.pddl").unwrap();
        let prob = parse::parse_problem(&p, "problem.pddl", &dom).unwrap();
        let task = pddl::ground::ground(&dom, &prob).unwrap();
        let succ = pddl::task::SuccessorGenerator::new(&task);
        // A raw plan with detours: greedy best-first search on h_add, nothing removed.
        let mut h = pddl::heuristic::Relaxed::new(&task, pddl::heuristic::RelaxedKind::Add);
        let mut stats = pddl::search::SearchStats::default();
        let pddl::search::SearchOutcome::Solved(raw) = pddl::search::SearchEngine::search(
            &mut pddl::search::GreedyBestFirst { preferred: false },
            &task,
            &mut h,
            &pddl::search::Limits::default(),
            &mut stats,
        ) else {
            panic!("{name}: greedy search failed")
        };
        assert!(task.is_plan(&raw));
        let mut padded = raw.clone();
        // And a detour in front: a step from the initial state and the step that undoes it.
        let mut ops = Vec::new();
        succ.applicable(&task.init, &mut ops);
        'pad: for &a in &ops {
            let s1 = task.apply(&task.init, a);
            let mut back = Vec::new();
            succ.applicable(&s1, &mut back);
            for &b in &back {
                if task.apply(&s1, b) == task.init {
                    padded.splice(0..0, [a, b]);
                    break 'pad;
                }
            }
        }
        assert!(task.is_plan(&padded));
        let best =
            pddl::search::shortest_in_neighborhood(&task, &succ, &padded, 10_000_000).unwrap_or_else(|| padded.clone());
        assert!(task.is_plan(&best), "{name}: invalid plan from the neighborhood graph");
        assert_eq!(best.len(), optimum, "{name}: the whole state space holds an optimal plan");
        for budget in [10, 100, 1000] {
            let p = pddl::search::shortest_in_neighborhood(&task, &succ, &padded, budget).unwrap_or(padded.clone());
            assert!(task.is_plan(&p), "{name}: budget {budget}: invalid");
            assert!(p.len() <= padded.len() && p.len() >= optimum, "{name}: budget {budget}: {} steps", p.len());
            // Graphs searched one after another, each around the last one's plan, keep what they expanded:
            // each gives what a graph grown alone gives.
            let mut graphs = pddl::search::NeighborhoodGraphs::new(&task, budget);
            let (mut plan, mut rounds) = (padded.clone(), 0);
            loop {
                let alone = pddl::search::neighborhood_search(&task, &succ, &plan, budget);
                assert_eq!(
                    graphs.search(&task, &succ, &plan, budget),
                    alone,
                    "{name}: budget {budget}, round {rounds}"
                );
                let Some(shorter) = alone.0 else { break };
                plan = shorter;
                rounds += 1;
            }
        }
    }
}

#[test]
fn grounding_prunes_unreachable_actions_and_eliminates_static_predicates() {
    let d = parse::parse_domain(LOGISTICS, "d").unwrap();
    let p = parse::parse_problem(LOGISTICS_PROBLEM, "p", &d).unwrap();
    let t = pddl::ground::ground(&d, &p).unwrap();
    // in-city is static: no fact mentions it.
    assert!(t.facts.iter().all(|f| !f.starts_with("(in-city")), "{:?}", t.facts);
    // Trucks only drive within their city: 1 drive each way per city, never across cities.
    let drives: Vec<&str> =
        t.operators.iter().filter(|o| o.name.starts_with("drive")).map(|o| o.name.as_str()).collect();
    assert_eq!(drives.len(), 4, "{drives:?}");
    assert!(t.operators.iter().all(|o| !o.name.starts_with("load pkg t2 p1")), "t2 never reaches p1");
    assert!(t.operators.len() < 40, "{} operators", t.operators.len());
}

// ---- unsolvable -----------------------------------------------------------------------------------------

const ONE_SHOT: &str = "(define (domain one-shot) (:requirements :strips)
 (:predicates (token) (b) (c) (d))
 (:action use-for-b :parameters () :precondition (token) :effect (and (b) (not (token))))
 (:action use-for-c :parameters () :precondition (token) :effect (and (c) (not (token)))))";

#[test]
fn an_unsolvable_problem_is_reported_unsolvable_by_exhaustion() {
    let p = "(define (problem p) (:domain one-shot) (:init (token)) (:goal (and (b) (c))))";
    for (s, h) in ALL {
        let (out, _, _) = solve_text(ONE_SHOT, p, s, h);
        assert!(matches!(out, PlanOutcome::Unsolvable(ref w) if w.contains("exhausted")), "{s:?}: {out:?}");
    }
}

#[test]
fn an_unreachable_goal_fact_is_detected_before_search() {
    let p = "(define (problem p) (:domain one-shot) (:init (token)) (:goal (and (b) (d))))";
    let d = parse::parse_domain(ONE_SHOT, "d").unwrap();
    let pr = parse::parse_problem(p, "p", &d).unwrap();
    let r = pddl::solve(&d, &pr, &PlanOptions::default()).unwrap();
    match r.outcome {
        PlanOutcome::Unsolvable(w) => assert!(w.contains("(d)") && w.contains("never hold"), "{w}"),
        o => panic!("{o:?}"),
    }
    assert_eq!(r.stats.expanded, 0, "no search was needed");
}

// ---- parsing --------------------------------------------------------------------------------------------

#[test]
fn lexical_traps_of_real_files_are_accepted() {
    // Upper case, CRLF, `)(`, `(p ?x )`, no :requirements, comments in :predicates, a repeated variable name.
    let d = "(DEFINE (DOMAIN Traps)\r\n (:PREDICATES (At ?X ?Y) ; where things are\r\n  (In ?obj ?obj)(Free ?x ))\r\n\
             (:ACTION Move :PARAMETERS (?A ?B) :PRECONDITION (AND (At ?A ?B)) :EFFECT (AND (NOT (At ?A ?B))(Free ?A ))))";
    let p = "(define (problem P) (:domain TRAPS) (:objects X Y) (:INIT (AT x y)) (:goal (free X)))";
    assert_eq!(plan_length(d, p, SearchKind::Ehc, None), 1);
    let (PlanOutcome::Solved(steps), _, _) = solve_text(d, p, SearchKind::Bfs, None) else { panic!() };
    assert_eq!(steps[0].to_string(), "(move x y)");
}

fn parse_err(domain: &str, problem: Option<&str>) -> String {
    match parse::parse_domain(domain, "d.pddl") {
        Err(e) => e.to_string(),
        Ok(d) => parse::parse_problem(problem.expect("a problem"), "p.pddl", &d).expect_err("must fail").to_string(),
    }
}

#[test]
fn malformed_input_gets_line_and_column_errors() {
    let d_ok = "(define (domain k) (:requirements :strips :typing)\n (:types t)\n (:predicates (p ?x - t))\n (:action a :parameters (?x - t) :precondition (p ?x) :effect (not (p ?x))))";
    let cases: Vec<(String, Option<String>, &str)> = vec![
        ("(define (domain k)\n  (:predicates (p ?x)".into(), None, "d.pddl:2:3: this `(` is never closed"),
        ("(define (domain k) (:requirements :derived-predicates))".into(), None, "d.pddl:1:35: requirement `:derived-predicates` is not supported: derived predicates (axioms)"),
        ("(define (domain k) (:requirements :durative-actions))".into(), None, "durative actions are not supported"),
        ("(define (domain k) (:requirements :numeric-fluents))".into(), None, "numeric fluents beyond `total-cost`"),
        ("(define (domain k) (:predicates (p)) (:derived (p) (and)))".into(), None, "d.pddl:1:38: derived predicates (`:derived`, axioms) are not supported"),
        ("(define (domain k) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x) :effect (when (p ?x))))".into(), None, "`when` takes a condition and an effect"),
        ("(define (domain k) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (forall (?y) (p ?z)) :effect (p ?x)))".into(), None, "`?z` is not one of its parameters or quantified variables"),
        ("(define (domain k) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x) :effect (assign (total-cost) 1)))".into(), None, "numeric effect `assign` is not supported"),
        ("(define (domain k) (:functions (total-cost)) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x) :effect (increase (total-cost) -2)))".into(), None, "an action cost must be a whole number"),
        ("(define (domain k)\n (:predicates (p ?x))\n (:action a :parameters (?x) :precondition (q ?x) :effect (p ?x)))".into(), None, "d.pddl:3:44: action `a`: unknown predicate `q`"),
        ("(define (domain k) (:types a - b b - a))".into(), None, "cycle"),
        ("(define (domain k) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x) :effect (or (p ?x) (p ?x))))".into(), None, "`or` cannot be an effect"),
        ("(define (domain k) (:types a b t - (either a b)))".into(), None, "an `either` type cannot be a parent type"),
        ("(define (domain k) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?y) :effect (p ?x)))".into(), None, "`?y` is not one of its parameters"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - t) (:init (p o))\n (:goal (and (p o) (r o))))".into()), "p.pddl:2:20: unknown predicate `r` in the goal"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - t) (:init (p o))\n (:goal (p z)))".into()), "p.pddl:2:9: unknown object `z` in the goal"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - u) (:init) (:goal (p o)))".into()), "unknown type `u`"),
        (d_ok.into(), Some("(define (problem q) (:domain other) (:init) (:goal (and)))".into()), "for domain `other`"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - t) (:init) (:goal (p o)) (:metric minimize (total-cost)))".into()), "which the domain does not declare"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - t) (:init) (:goal (p o)) (:metric maximize (total-cost)))".into()), "only `(:metric minimize (total-cost))` is supported"),
        (d_ok.into(), Some("(define (problem q) (:domain k) (:objects o - t) (:init) (:goal (forall (?x - t) (p ?y))))".into()), "variable `?y` in the goal"),
        (d_ok.into(), Some("(define (domain q))".into()), "expected a problem file, but this is a domain file"),
    ];
    for (d, p, want) in cases {
        let e = parse_err(&d, p.as_deref());
        assert!(e.contains(want), "expected {want:?} in {e:?}");
    }
}

// ---- validator ------------------------------------------------------------------------------------------

#[test]
fn the_validator_reports_the_first_failing_step() {
    let d = parse::parse_domain(GRIPPER, "d").unwrap();
    let p = parse::parse_problem(&gripper_problem(2), "p", &d).unwrap();
    let plan = pddl::plan::parse_plan("(pick b1 a left)\n(drop b1 b left)\n", "plan").unwrap();
    let e = validate::validate(&d, &p, &plan).unwrap_err().to_string();
    assert!(e.contains("step 2") && e.contains("(at-robby b)"), "{e}");
    let plan = pddl::plan::parse_plan("(pick b1 a left)\n(move a b)\n(drop b1 b left)\n", "plan").unwrap();
    let e = validate::validate(&d, &p, &plan).unwrap_err().to_string();
    assert!(e.contains("goal") && e.contains("(at b2 b)"), "{e}");
    let plan = pddl::plan::parse_plan("(pick b1 a b)\n", "plan").unwrap();
    let e = validate::validate(&d, &p, &plan).unwrap_err().to_string();
    assert!(e.contains("step 1") && e.contains("must be a gripper"), "{e}");
}

// ---- the command line -----------------------------------------------------------------------------------

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kitchen-sim"));
    c.current_dir(root());
    c
}

fn tmpdir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("kitchen-sim-pddl-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn plan_and_validate_commands_print_ipc_plans_and_use_distinct_exit_codes() {
    let dir = tmpdir();
    let plan_file = dir.join("kitchen.plan");
    let out = bin()
        .args(["plan", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl", "--plan-file"])
        .arg(&plan_file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("(navigate franka nowhere indigo_drawer_handle)\n"), "{text}");
    assert!(text.contains("; plan length 12") && text.contains("expanded") && text.contains("ground"), "{text}");
    let v = bin()
        .args(["validate", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"])
        .arg(&plan_file)
        .output()
        .unwrap();
    assert_eq!(v.status.code(), Some(0), "{}", String::from_utf8_lossy(&v.stdout));
    // An invalid plan: exit 1, naming the step.
    std::fs::write(dir.join("bad.plan"), "(open-drawer franka indigo_drawer indigo_drawer_handle)\n").unwrap();
    let v = bin()
        .args(["validate", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"])
        .arg(dir.join("bad.plan"))
        .output()
        .unwrap();
    assert_eq!(v.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&v.stdout).contains("step 1"));
    // Unsolvable: exit 3.
    std::fs::write(dir.join("one-shot.pddl"), ONE_SHOT).unwrap();
    std::fs::write(dir.join("p.pddl"), "(define (problem p) (:domain one-shot) (:init (token)) (:goal (and (b) (c))))")
        .unwrap();
    let u = bin().arg("plan").arg(dir.join("one-shot.pddl")).arg(dir.join("p.pddl")).output().unwrap();
    assert_eq!(u.status.code(), Some(3), "{}", String::from_utf8_lossy(&u.stdout));
    // A time limit: exit 4 (breadth-first search on 40 balls cannot finish in 1 ms).
    std::fs::write(dir.join("g.pddl"), GRIPPER).unwrap();
    std::fs::write(dir.join("g40.pddl"), gripper_problem(40)).unwrap();
    let t = bin()
        .args(["plan", "--search", "bfs", "--timeout", "0.001"])
        .arg(dir.join("g.pddl"))
        .arg(dir.join("g40.pddl"))
        .output()
        .unwrap();
    assert_eq!(t.status.code(), Some(4), "{}", String::from_utf8_lossy(&t.stdout));
    // Bad input: exit 2 with file:line:col.
    std::fs::write(dir.join("broken.pddl"), "(define (domain x)\n (:predicates (p))\n (:action a :effect (q)))")
        .unwrap();
    let b = bin().arg("plan").arg(dir.join("broken.pddl")).arg(dir.join("p.pddl")).output().unwrap();
    assert_eq!(b.status.code(), Some(2));
    let err = String::from_utf8_lossy(&b.stderr);
    assert!(err.contains("broken.pddl:3:") && err.contains("unknown predicate `q`"), "{err}");
}

/// `plan` and `validate` are parsed against their own subcommand (a faster start); what that small parser
/// does not accept goes to the whole command tree, so help, errors and options read the same as for every
/// other subcommand; `-v` works anywhere, and the main run's options before a subcommand are refused, not ignored.
#[test]
fn the_planner_command_lines_read_as_the_whole_command_tree_defines_them() {
    let run = |args: &[&str]| bin().args(args).output().unwrap();
    let help = run(&["plan", "--help"]);
    assert_eq!(help.status.code(), Some(0));
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("Usage: kitchen-sim plan [OPTIONS] <DOMAIN> <PROBLEM>") && text.contains("--neighborhood"),
        "{text}"
    );
    let missing = run(&["plan", "scenes/kitchen/domain.pddl"]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("<PROBLEM>") && err.contains("Usage: kitchen-sim plan"), "{err}");
    let bad = run(&["plan", "--search", "dijkstra", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("possible values"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    for args in [
        ["-v", "plan", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"],
        ["plan", "-v", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"],
        ["plan", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl", "-v"],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(0));
        assert!(String::from_utf8_lossy(&out.stderr).contains("DEBUG"), "{args:?}: no debug log");
    }
    let quiet =
        run(&["plan", "--search", "bfs", "--json", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl"]);
    assert_eq!(quiet.status.code(), Some(0));
    assert!(quiet.stderr.is_empty());
    let json: serde_json::Value = serde_json::from_slice(&quiet.stdout).unwrap();
    assert_eq!((json["length"].as_u64(), json["search"].as_str()), (Some(12), Some("breadth-first search")));
}

#[test]
fn excluded_ground_actions_are_left_out_and_the_planner_goes_around_them() {
    use kitchen_sim::pddl::ground::Exclusion;
    let (d, p) =
        pddl::load(&root().join("scenes/kitchen/domain.pddl"), &root().join("scenes/kitchen/problem.pddl")).unwrap();
    // The spam box may not go into the drawer: the goal needs it there, so the task becomes unsolvable.
    let no_drawer =
        Exclusion { action: "place".into(), args: vec![None, Some("spam_box".into()), Some("indigo_drawer".into())] };
    assert_eq!(no_drawer.to_string(), "(place * spam_box indigo_drawer)");
    let opts = PlanOptions { exclude: vec![no_drawer], ..Default::default() };
    let r = pddl::solve(&d, &p, &opts).unwrap();
    assert!(matches!(r.outcome, PlanOutcome::Unsolvable(_)), "{:?}", r.outcome);
    // Without the direct move from the countertop to the drawer, the plan takes another way round, still valid.
    let no_direct = Exclusion {
        action: "navigate".into(),
        args: vec![None, Some("countertop".into()), Some("indigo_drawer".into())],
    };
    let r = pddl::solve(&d, &p, &PlanOptions { exclude: vec![no_direct], ..Default::default() }).unwrap();
    let PlanOutcome::Solved(steps) = r.outcome else { panic!("not solved: {:?}", r.outcome) };
    validate::validate(&d, &p, &steps).unwrap();
    assert!(
        !steps.iter().any(|s| s.name == "navigate" && s.args[1] == "countertop" && s.args[2] == "indigo_drawer"),
        "{steps:?}"
    );
    // An unknown action or object matches nothing.
    let none = Exclusion { action: "fly".into(), args: vec![] };
    let r = pddl::solve(&d, &p, &PlanOptions { exclude: vec![none], ..Default::default() }).unwrap();
    assert!(matches!(r.outcome, PlanOutcome::Solved(ref s) if s.len() == 12));
}

#[test]
fn an_initial_state_built_in_memory_with_an_unknown_predicate_is_an_error_not_a_panic() {
    let (d, mut p) =
        pddl::load(&root().join("scenes/kitchen/domain.pddl"), &root().join("scenes/kitchen/problem.pddl")).unwrap();
    let mut bogus = p.init[0].clone();
    bogus.pred = "levitating".into();
    p.init.push(bogus);
    let e = pddl::solve(&d, &p, &PlanOptions::default()).unwrap_err();
    assert!(e.message.contains("`levitating` is not a predicate of the domain"), "{e}");
}

// ---- PDDL 1.2 typing, ADL and action costs ------------------------------------------------------------------

/// Solves with every engine, validates each plan, and returns the plans' lengths and costs under the metric.
fn solve_all(domain: &str, problem: &str) -> Vec<(usize, u64)> {
    let d = parse::parse_domain(domain, "d.pddl").unwrap_or_else(|e| panic!("{e}"));
    let p = parse::parse_problem(problem, "p.pddl", &d).unwrap_or_else(|e| panic!("{e}"));
    let mut out = Vec::new();
    for (search, h) in ALL {
        let opts = PlanOptions { search, heuristic: h, timeout: Some(Duration::from_secs(60)), ..Default::default() };
        let r = pddl::solve(&d, &p, &opts).unwrap();
        let PlanOutcome::Solved(steps) = r.outcome else { panic!("{search:?}/{h:?}: not solved: {:?}", r.outcome) };
        let c = validate::validate_cost(&d, &p, &steps).unwrap_or_else(|e| panic!("{search:?}/{h:?}: {e}: {steps:?}"));
        out.push((steps.len(), c.cost));
    }
    out
}

#[test]
fn either_types_and_a_question_mark_inside_a_name_are_read_as_pddl_defines_them() {
    // `(at?x?p)` is `at ?x ?p`; a parameter of type (either truck plane) takes both; types are used before they
    // are declared, and `vehicle` is only ever a parent.
    let d = "(define (domain e) (:requirements :typing)
      (:types truck plane - vehicle place cargo)
      (:constants depot - place)
      (:predicates (at?x - (either vehicle cargo) ?p - place) (fuelled ?v - (either truck plane)))
      (:action fuel :parameters (?v - (either truck plane)) :precondition (at?v depot) :effect (fuelled?v)))";
    let p = "(define (problem q) (:domain e) (:objects t1 - truck p1 - plane box - cargo)
      (:init (at t1 depot) (at p1 depot) (at box depot)) (:goal (and (fuelled t1) (fuelled p1))))";
    for (len, _) in solve_all(d, p) {
        assert_eq!(len, 2);
    }
    // An object of an `either` type is of both types.
    let p2 =
        "(define (problem q) (:domain e) (:objects v - (either truck plane)) (:init (at v depot)) (:goal (fuelled v)))";
    assert_eq!(plan_length(d, p2, SearchKind::Bfs, None), 1);
    // A box is not a vehicle: fuelling it is a type error in the plan.
    let dd = parse::parse_domain(d, "d").unwrap();
    let pp = parse::parse_problem(p, "p", &dd).unwrap();
    let bad = pddl::plan::parse_plan("(fuel box)", "plan").unwrap();
    assert!(validate::validate(&dd, &pp, &bad).unwrap_err().to_string().contains("must be a (either truck plane)"));
}

/// A lift that serves passengers with conditional and universally quantified effects (after miconic ADL).
const LIFT: &str = "(define (domain lift) (:requirements :adl)
  (:types passenger floor)
  (:predicates (origin ?p - passenger ?f - floor) (destin ?p - passenger ?f - floor) (at ?f - floor)
               (boarded ?p - passenger) (served ?p - passenger) (vip ?p - passenger) (next ?a - floor ?b - floor))
  (:action stop :parameters (?f - floor)
    :precondition (and (at ?f)
                       (or (forall (?p - passenger) (imply (vip ?p) (served ?p)))
                           (exists (?p - passenger) (and (vip ?p) (or (origin ?p ?f) (destin ?p ?f))))))
    :effect (and (forall (?p - passenger) (when (and (boarded ?p) (destin ?p ?f)) (and (not (boarded ?p)) (served ?p))))
                 (forall (?p - passenger) (when (and (origin ?p ?f) (not (served ?p))) (boarded ?p)))))
  (:action move :parameters (?a - floor ?b - floor)
    :precondition (and (at ?a) (or (next ?a ?b) (next ?b ?a)))
    :effect (and (not (at ?a)) (at ?b))))";

fn lift_problem(n: usize, vip: bool) -> String {
    let floors: Vec<String> = (0..n).map(|i| format!("f{i}")).collect();
    let mut init = vec!["(at f0)".to_string()];
    for i in 0..n - 1 {
        init.push(format!("(next f{i} f{})", i + 1));
    }
    let mut pass = Vec::new();
    for k in 0..n - 1 {
        pass.push(format!("p{k}"));
        init.push(format!("(origin p{k} f{})", n - 1 - k));
        init.push(format!("(destin p{k} f{k})"));
    }
    if vip {
        init.push("(vip p0)".into());
    }
    format!(
        "(define (problem l) (:domain lift) (:objects {} - floor {} - passenger) (:init {}) (:goal (forall (?p - passenger) (served ?p))))",
        floors.join(" "),
        pass.join(" "),
        init.join(" ")
    )
}

#[test]
fn adl_preconditions_goals_and_conditional_effects_are_planned_and_validated() {
    for vip in [false, true] {
        let lengths = solve_all(LIFT, &lift_problem(4, vip));
        // The optimum: breadth-first search's length, and no engine returns a plan the validator refuses.
        let optimum = lengths[4].0;
        assert!(lengths.iter().all(|(l, _)| *l >= optimum), "{lengths:?}");
        assert!(optimum >= 6, "the lift must travel and stop: {lengths:?}");
    }
    // The validator applies conditional effects: stopping at f1 without anyone aboard serves no one.
    let d = parse::parse_domain(LIFT, "d").unwrap();
    let p = parse::parse_problem(&lift_problem(3, false), "p", &d).unwrap();
    let partial = pddl::plan::parse_plan("(move f0 f1)\n(stop f1)\n", "plan").unwrap();
    let e = validate::validate(&d, &p, &partial).unwrap_err().to_string();
    assert!(e.contains("the goal's formula"), "{e}");
    // The vip condition refuses a stop where the vip is not served and neither boards nor leaves.
    let p = parse::parse_problem(&lift_problem(3, true), "p", &d).unwrap();
    let early = pddl::plan::parse_plan("(move f0 f1)\n(stop f1)\n", "plan").unwrap();
    let e = validate::validate(&d, &p, &early).unwrap_err().to_string();
    assert!(e.contains("step 2") && e.contains("formula"), "{e}");
}

#[test]
fn a_disjunctive_goal_and_negated_formulas_are_planned() {
    let d = "(define (domain g) (:requirements :adl)
      (:predicates (a) (b) (c) (blocked))
      (:action make-a :parameters () :precondition (not (or (blocked) (b))) :effect (a))
      (:action make-b :parameters () :precondition (and) :effect (and (b) (blocked)))
      (:action make-c :parameters () :precondition (not (and (a) (b))) :effect (c)))";
    let p = "(define (problem g1) (:domain g) (:init (blocked)) (:goal (or (and (a) (c)) (b))))";
    for (len, _) in solve_all(d, p) {
        assert_eq!(len, 1, "make-b reaches the second alternative in one step");
    }
    let p2 = "(define (problem g2) (:domain g) (:init) (:goal (and (a) (not (b)) (imply (a) (c)))))";
    for (len, _) in solve_all(d, p2) {
        assert_eq!(len, 2);
    }
}

/// Two roads to the goal: one step that costs 10, or three steps that cost 2 each.
const ROADS: &str = "(define (domain roads) (:requirements :typing :action-costs)
  (:types city)
  (:predicates (at ?c - city) (road ?a - city ?b - city))
  (:functions (total-cost) - number (length ?a - city ?b - city) - number)
  (:action drive :parameters (?a - city ?b - city)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (not (at ?a)) (at ?b) (increase (total-cost) (length ?a ?b)))))";

const ROADS_PROBLEM: &str = "(define (problem r) (:domain roads) (:objects a b c d - city)
  (:init (at a) (road a d) (road a b) (road b c) (road c d)
         (= (length a d) 10) (= (length a b) 2) (= (length b c) 2) (= (length c d) 2) (= (total-cost) 0))
  (:goal (at d)) (:metric minimize (total-cost)))";

#[test]
fn action_costs_are_minimised_and_checked() {
    let d = parse::parse_domain(ROADS, "d").unwrap();
    let p = parse::parse_problem(ROADS_PROBLEM, "p", &d).unwrap();
    let r = pddl::solve(&d, &p, &PlanOptions::default()).unwrap();
    let PlanOutcome::Solved(steps) = &r.outcome else { panic!("{:?}", r.outcome) };
    let c = validate::validate_cost(&d, &p, steps).unwrap();
    assert_eq!((c.length, c.cost), (3, 6), "the cheap road: {steps:?}");
    assert_eq!(r.plan_cost, Some(6));
    // A* with a blind heuristic is optimal in cost.
    let opts = PlanOptions { search: SearchKind::Astar, heuristic: Some(HeuristicKind::Blind), ..Default::default() };
    let PlanOutcome::Solved(steps) = pddl::solve(&d, &p, &opts).unwrap().outcome else { panic!() };
    assert_eq!(validate::validate_cost(&d, &p, &steps).unwrap().cost, 6);
    // The validator sums costs: the direct road costs 10.
    let direct = pddl::plan::parse_plan("(drive a d)", "plan").unwrap();
    assert_eq!(validate::validate_cost(&d, &p, &direct).unwrap(), validate::PlanCost { length: 1, cost: 10 });
    // A cost whose value is missing from :init is an error naming the function.
    let missing = ROADS_PROBLEM.replace("(= (length a b) 2)", "");
    let p = parse::parse_problem(&missing, "p", &d).unwrap();
    let e = pddl::solve(&d, &p, &PlanOptions::default()).unwrap_err().to_string();
    assert!(e.contains("(length a b)") && e.contains("no value"), "{e}");
}

#[test]
fn plan_and_validate_print_the_cost_and_refuse_unsupported_requirements_with_exit_2() {
    let dir = tmpdir();
    std::fs::write(dir.join("roads.pddl"), ROADS).unwrap();
    std::fs::write(dir.join("roads-p.pddl"), ROADS_PROBLEM).unwrap();
    let out = bin().arg("plan").arg(dir.join("roads.pddl")).arg(dir.join("roads-p.pddl")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("; plan length 3, cost 6 (total-cost)"), "{text}");
    std::fs::write(dir.join("roads.plan"), "(drive a d)\n").unwrap();
    let v = bin()
        .arg("validate")
        .arg(dir.join("roads.pddl"))
        .arg(dir.join("roads-p.pddl"))
        .arg(dir.join("roads.plan"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&v.stdout).contains("cost 10 (total-cost)"));
    std::fs::write(dir.join("derived.pddl"), "(define (domain k)\n  (:requirements :strips :derived-predicates))")
        .unwrap();
    let b = bin().arg("plan").arg(dir.join("derived.pddl")).arg(dir.join("roads-p.pddl")).output().unwrap();
    assert_eq!(b.status.code(), Some(2));
    let err = String::from_utf8_lossy(&b.stderr);
    assert!(err.contains("derived.pddl:2:26") && err.contains("`:derived-predicates` is not supported"), "{err}");
}

#[test]
fn quantifiers_too_large_to_expand_are_a_limit_not_a_wrong_task() {
    // forall over 4 variables of 120 objects: 2e8 bindings per ground action, past the grounding budget.
    let objects: Vec<String> = (0..120).map(|i| format!("o{i}")).collect();
    let d = "(define (domain q) (:requirements :adl)
      (:predicates (p ?a ?b ?c ?d) (done))
      (:action a :parameters () :precondition (forall (?a ?b ?c ?d) (not (p ?a ?b ?c ?d))) :effect (done)))";
    let p = format!("(define (problem q1) (:domain q) (:objects {}) (:init) (:goal (done)))", objects.join(" "));
    let dd = parse::parse_domain(d, "d").unwrap();
    let pp = parse::parse_problem(&p, "p", &dd).unwrap();
    let r = pddl::solve(&dd, &pp, &PlanOptions::default()).unwrap();
    match r.outcome {
        PlanOutcome::Limit(why) => assert!(why.contains("too large to ground"), "{why}"),
        other => panic!("expected a limit, got {other:?}"),
    }
}
