//! The command lines of `plan` and `validate`, read by hand: scripts and `bench pddl` start these once per
//! problem, and clap spent 0.13 to 0.2 ms of a 2 ms `kitchen-sim plan` on building even this one subcommand's
//! parser (written by hand for that speed). It reads only the plain forms: `plan` or `validate` first, then the
//! positional files and the subcommand's own options as `--name value` or `--name=value`, each at most once,
//! and `-v`/`--verbose`. Anything else (help, `--`, a value or file starting with `-`, an unknown or repeated
//! option, a value clap would refuse, a missing or extra file) is `None`, and the caller parses the command line
//! with clap's whole tree, so help and every error message stay clap's. A property test checks that whatever
//! this accepts, clap reads the same.

use std::ffi::OsString;
use std::path::PathBuf;

use clap::ValueEnum;
use kitchen_sim::pddl;

use super::Command;
use super::plan::{PlanArgs, ValidateArgs};

/// `(verbosity, command)` for a plain `plan` or `validate` command line (`args[0]` is the program).
pub fn parse(args: &[OsString]) -> Option<(u8, Command)> {
    let name = args.get(1)?.to_str()?;
    let mut verbose = 0u8;
    let mut files: Vec<PathBuf> = Vec::new();
    let mut options: Vec<(&str, &str)> = Vec::new();
    let mut rest = args[2..].iter();
    while let Some(arg) = rest.next() {
        let Some(text) = arg.to_str() else {
            // Not UTF-8: a file name, unless it looks like an option.
            if arg.as_encoded_bytes().first() == Some(&b'-') {
                return None;
            }
            files.push(PathBuf::from(arg));
            continue;
        };
        if !text.starts_with('-') {
            files.push(PathBuf::from(arg));
        } else if text == "--verbose" {
            verbose = verbose.checked_add(1)?;
        } else if let Some(vs) = text.strip_prefix('-').filter(|v| !v.is_empty() && v.bytes().all(|b| b == b'v')) {
            verbose = verbose.checked_add(u8::try_from(vs.len()).ok()?)?;
        } else if let Some(long) = text.strip_prefix("--") {
            let flag = |k: &str| matches!(k, "no-postprocess" | "json");
            let (key, value) = match long.split_once('=') {
                Some((k, _)) if flag(k) => return None,
                Some((k, v)) => (k, v),
                None if flag(long) => (long, ""),
                None => {
                    let v = rest.next()?.to_str()?;
                    if v.starts_with('-') {
                        return None;
                    }
                    (long, v)
                }
            };
            if options.iter().any(|(k, _)| *k == key) {
                return None;
            }
            options.push((key, value));
        } else {
            return None;
        }
    }
    let command = match name {
        "plan" => Command::Plan(plan_args(files, &options)?),
        "validate" => {
            let [domain, problem, plan] = <[PathBuf; 3]>::try_from(files).ok()?;
            if !options.is_empty() {
                return None;
            }
            Command::Validate(ValidateArgs { domain, problem, plan })
        }
        _ => return None,
    };
    Some((verbose, command))
}

fn plan_args(files: Vec<PathBuf>, options: &[(&str, &str)]) -> Option<PlanArgs> {
    let [domain, problem] = <[PathBuf; 2]>::try_from(files).ok()?;
    // The library's defaults, as PlanArgs' own.
    let d = pddl::PlanOptions::default();
    let mut a = PlanArgs {
        domain,
        problem,
        search: d.search,
        heuristic: None,
        plan_file: None,
        timeout: None,
        no_postprocess: false,
        improve: d.improve_evaluations,
        neighborhood: d.neighborhood_transitions,
        json: false,
    };
    for &(key, value) in options {
        match key {
            "search" => a.search = ValueEnum::from_str(value, false).ok()?,
            "heuristic" => a.heuristic = Some(ValueEnum::from_str(value, false).ok()?),
            "plan-file" if !value.is_empty() => a.plan_file = Some(PathBuf::from(value)),
            "timeout" => a.timeout = Some(super::plan::timeout_value(value).ok()?),
            "improve" => a.improve = value.parse().ok()?,
            "neighborhood" => a.neighborhood = value.parse().ok()?,
            "no-postprocess" if value.is_empty() => a.no_postprocess = true,
            "json" if value.is_empty() => a.json = true,
            _ => return None,
        }
    }
    Some(a)
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use proptest::prelude::*;

    use super::*;
    use crate::cli::Cli;

    fn os(args: &[&str]) -> Vec<OsString> {
        std::iter::once("kitchen-sim").chain(args.iter().copied()).map(OsString::from).collect()
    }

    /// What clap's whole tree reads, in the same form.
    fn clap_reads(args: &[OsString]) -> Option<String> {
        let cli = Cli::try_parse_from(args).ok()?;
        Some(format!("{:?}", (cli.verbosity.verbose, cli.command?)))
    }

    #[test]
    fn reads_the_plain_forms_and_leaves_the_rest_to_clap() {
        let a = os(&["plan", "d.pddl", "p.pddl", "--search=bfs", "-vv", "--improve", "7", "--json", "--verbose"]);
        let (v, Command::Plan(p)) = parse(&a).unwrap() else { panic!() };
        assert_eq!((v, p.search, p.improve, p.json), (3, pddl::SearchKind::Bfs, 7, true));
        assert_eq!(clap_reads(&a), Some(format!("{:?}", parse(&a).unwrap())));
        for other in [
            &["plan", "--help"][..],
            &["plan", "d", "p", "--search", "dijkstra"],
            &["plan", "d", "p", "--timeout", "0"],
            &["plan", "d", "p", "--json", "--json"],
            &["plan", "d", "p", "--", "-x"],
            &["plan", "d", "p", "q"],
            &["plan", "d"],
            &["plan", "d", "p", "--plan-file", "-o"],
            &["validate", "d", "p"],
            &["validate", "d", "p", "x", "--json"],
            &["inspect", "x"],
        ] {
            assert!(parse(&os(other)).is_none(), "{other:?}");
        }
    }

    /// The subcommand's options that take a value.
    const VALUED: &[&str] = &["search", "heuristic", "plan-file", "timeout", "improve", "neighborhood"];

    /// Words a command line is made of: subcommands, flags, values (good and bad) and file names.
    #[rustfmt::skip]
    const WORDS: &[&str] = &[
        "plan", "validate", "-v", "-vv", "--verbose", "-x", "--", "-", "--json", "--json=", "--no-postprocess",
        "--help", "--seed", "ehc", "gbfs", "bfs", "astar", "wastar", "bfws", "ff", "max", "add", "blind", "EHC",
        "1", "0", "+5", "1e3", "-1", "0.5", "nan", "inf", "1e7", "1e999", "-0",
    ];

    fn token() -> impl Strategy<Value = String> {
        prop_oneof![
            prop::sample::select(WORDS).prop_map(String::from),
            prop::sample::select(VALUED).prop_map(|k| format!("--{k}")),
            (prop::sample::select(VALUED), "[a-z0-9.+-]{0,4}").prop_map(|(k, v)| format!("--{k}={v}")),
            Just("18446744073709551616".to_string()),
            "[a-z]{1,3}\\.pddl",
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]
        /// Whatever the hand parser accepts, clap's whole tree reads the same way.
        #[test]
        fn what_it_accepts_clap_reads_the_same(
            name in prop::sample::select(vec!["plan", "validate", "-v", "inspect"]),
            files in prop::collection::vec("[a-z]{1,3}\\.pddl", 0..4),
            tokens in prop::collection::vec(token(), 0..7),
            at in prop::collection::vec(0usize..10, 4),
        ) {
            // The files spread among the other tokens.
            let mut rest = tokens;
            for (f, &i) in files.into_iter().zip(&at) {
                rest.insert(i.min(rest.len()), f);
            }
            let args: Vec<OsString> =
                ["kitchen-sim".to_string(), name.to_string()].into_iter().chain(rest).map(OsString::from).collect();
            if let Some(fast) = parse(&args) {
                prop_assert_eq!(Some(format!("{fast:?}")), clap_reads(&args), "{:?}", args);
            }
        }

        /// The common command lines are taken by the hand parser, not only refused to clap.
        #[test]
        fn plain_plan_lines_are_taken(
            opts in prop::collection::vec((
                prop::sample::select(vec!["search", "heuristic", "improve", "neighborhood", "timeout"]),
                0usize..3,
                any::<bool>(),
            ), 0..4),
        ) {
            let mut args = vec!["plan".to_string(), "d.pddl".to_string(), "p.pddl".to_string()];
            let mut seen = Vec::new();
            for (k, i, eq) in opts {
                if seen.contains(&k) { continue; }
                seen.push(k);
                let v = match k {
                    "search" => ["ehc", "gbfs", "bfs"][i],
                    "heuristic" => ["ff", "max", "add"][i],
                    "timeout" => ["1", "0.5", "60"][i],
                    _ => ["0", "10", "100000"][i],
                };
                if eq { args.push(format!("--{k}={v}")); } else { args.push(format!("--{k}")); args.push(v.to_string()); }
            }
            let args: Vec<OsString> = std::iter::once("kitchen-sim".to_string()).chain(args).map(OsString::from).collect();
            let fast = parse(&args);
            prop_assert!(fast.is_some(), "{:?}", args);
            prop_assert_eq!(Some(format!("{:?}", fast.unwrap())), clap_reads(&args));
        }
    }
}
