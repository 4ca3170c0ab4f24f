//! Property-based fuzzing of the PDDL and scene parsers: the kitchen's own files, mutated (spans deleted,
//! duplicated or replaced, hostile tokens inserted, up to three mutations per case), must never panic; what
//! parses must hold what the parser promises (a grounded task solves to a plan the validator accepts; a scene
//! that loads has finite, positive sizes and masses and builds a simulation).
//!
//! Cases per property: `KS_FUZZ_CASES` (default 300, for CI); run locally with e.g.
//! `KS_FUZZ_CASES=50000 cargo test --release --test fuzz -- --nocapture` (the count and time are printed).

mod common;
use common::root;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use proptest::prelude::*;

use kitchen_sim::pddl::{self, PlanOptions, PlanOutcome, parse, validate};
use kitchen_sim::scene::Scene;

fn cases() -> u32 {
    std::env::var("KS_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(300)
}

fn config() -> ProptestConfig {
    ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() }
}

/// One mutation: delete, duplicate or replace a span, or insert a token before it.
fn mutate(text: &str, kind: u8, at: usize, len: usize, token: &str) -> String {
    let b = text.as_bytes();
    let at = at % (b.len() + 1);
    let end = (at + len).min(b.len());
    let mut out = Vec::with_capacity(b.len() + 16);
    out.extend_from_slice(&b[..at]);
    match kind % 4 {
        0 => {}
        1 => {
            out.extend_from_slice(&b[at..end]);
            out.extend_from_slice(&b[at..end]);
        }
        2 => out.extend_from_slice(token.as_bytes()),
        _ => {
            out.extend_from_slice(token.as_bytes());
            out.extend_from_slice(&b[at..end]);
        }
    }
    out.extend_from_slice(&b[end..]);
    String::from_utf8_lossy(&out).into_owned()
}

fn mutations() -> impl Strategy<Value = Vec<(u8, usize, usize, usize)>> {
    prop::collection::vec((0u8..4, 0usize..20_000, 0usize..60, 0usize..64), 1..=3)
}

fn apply(text: &str, muts: &[(u8, usize, usize, usize)], tokens: &[&str]) -> String {
    muts.iter().fold(text.to_string(), |t, &(k, at, len, tok)| mutate(&t, k, at, len, tokens[tok % tokens.len()]))
}

const PDDL_TOKENS: &[&str] = &[
    "(",
    ")",
    " ",
    "?x",
    "-",
    "not",
    "and",
    "(and)",
    ":action",
    "(= ?r ?r)",
    "robot",
    "\u{1F600}",
    "\0",
    "(either a b)",
    "(:types a - b b - a)",
    ":adl",
    "(forall (?x) (p ?x))",
    ";",
    "\r\n",
    "object",
    "(:constants c)",
    "?",
];

const TOML_TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e309",
    "-1e30",
    "0",
    "-0.0",
    "\"",
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    "\n",
    "true",
    "\n[[object]]\nname = \"x\"\n",
    "\n[[fixture]]\n",
    "extends = \"scene.toml\"\n",
    "1e-300",
    "\u{0}",
    "#",
    "\u{1F600}",
    "[1, 2]",
    "\"\"\"",
    "'",
    "9999999999999999999999",
    "{ box = [0.1, 0.1] }",
    "{ cylinder = {} }",
];

/// Per property: cases run, cases that parsed, cases that went further (solved / built), start time.
struct Tally {
    n: AtomicU64,
    parsed: AtomicU64,
    further: AtomicU64,
    start: std::sync::OnceLock<Instant>,
}

impl Tally {
    const fn new() -> Tally {
        Tally {
            n: AtomicU64::new(0),
            parsed: AtomicU64::new(0),
            further: AtomicU64::new(0),
            start: std::sync::OnceLock::new(),
        }
    }

    fn begin(&self) {
        self.start.get_or_init(Instant::now);
    }

    /// Counts a case; prints the totals after the last one (see them with --nocapture).
    fn end(&self, what: &str, further: &str) {
        let n = self.n.fetch_add(1, Ordering::Relaxed) + 1;
        if n == u64::from(cases()) {
            println!(
                "fuzz {what}: {n} cases in {:.1} s ({} parsed, {} {further})",
                self.start.get().map_or(0.0, |s| s.elapsed().as_secs_f64()),
                self.parsed.load(Ordering::Relaxed),
                self.further.load(Ordering::Relaxed)
            );
        }
    }
}

static PDDL: Tally = Tally::new();
static SCENE: Tally = Tally::new();

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_pddl_never_panics(muts in mutations(), which in 0u8..2) {
        PDDL.begin();
        let d = std::fs::read_to_string(root().join("scenes/kitchen/domain.pddl")).unwrap();
        let p = std::fs::read_to_string(root().join("scenes/kitchen/problem.pddl")).unwrap();
        let (d, p) = if which == 0 { (apply(&d, &muts, PDDL_TOKENS), p) } else { (d, apply(&p, &muts, PDDL_TOKENS)) };
        if let Ok(dom) = parse::parse_domain(&d, "d.pddl")
            && let Ok(prob) = parse::parse_problem(&p, "p.pddl", &dom)
        {
            PDDL.parsed.fetch_add(1, Ordering::Relaxed);
            let opts = PlanOptions { timeout: Some(Duration::from_millis(300)), ..Default::default() };
            if let Ok(r) = pddl::solve(&dom, &prob, &opts)
                && let PlanOutcome::Solved(steps) = r.outcome
            {
                PDDL.further.fetch_add(1, Ordering::Relaxed);
                prop_assert!(validate::validate(&dom, &prob, &steps).is_ok(), "a returned plan validates");
            }
        }
        PDDL.end("pddl", "solved and validated");
    }

    #[test]
    fn mutated_scenes_never_panic(muts in mutations()) {
        SCENE.begin();
        let path = root().join("scenes/kitchen/scene.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let text = apply(&text, &muts, TOML_TOKENS);
        if let Ok(scene) = Scene::from_str(&text, path.clone()) {
            SCENE.parsed.fetch_add(1, Ordering::Relaxed);
            for o in &scene.spec.objects {
                prop_assert!(o.mass.is_finite() && o.mass > 0.0, "{}: mass {}", o.name, o.mass);
                prop_assert!(o.size.iter().all(|s| s.is_finite() && *s > 0.0), "{}: size {:?}", o.name, o.size);
            }
            // Whatever loads must build (or fail to build with an error), never panic.
            if kitchen_sim::sim::Sim::new(&scene).is_ok() {
                SCENE.further.fetch_add(1, Ordering::Relaxed);
            }
        }
        SCENE.end("scene", "built a simulation");
    }
}
