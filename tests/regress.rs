//! The regression harness as users run it: the default scenario set passes; a changed expectation fails with
//! a readable diff and keeps the failing run's recording; `--bless` rewrites expectations and shows the diff;
//! a state hash recorded for another build is reported as a build change, not a regression; a bad scenario
//! file is a clear error.

mod common;
use common::{bin, root, tmp};

use std::path::PathBuf;

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = bin().args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A copy of a stored scenario in a scratch folder, its scene path made absolute, edited by `edit`.
fn scenario_copy(name: &str, from: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let dir = tmp("regress", name);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("tests/scenarios").join(from)).unwrap();
    let scene = root().join("scenes/kitchen/scene.toml");
    let text = text.replace("\"../../scenes/kitchen/scene.toml\"", &format!("{:?}", scene.display().to_string()));
    let path = dir.join(from);
    std::fs::write(&path, edit(text)).unwrap();
    path
}

#[test]
fn the_default_scenario_set_passes() {
    let out = tmp("regress", "default-out");
    let (code, stdout, stderr) = run(&["regress", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    for name in [
        "kitchen",
        "kitchen-trajopt",
        "kitchen-rrt",
        "kitchen-rrt-star",
        "drawer-open",
        "swapped",
        "fault-slip",
        "fault-drawer-stuck",
        "impossible",
    ] {
        assert!(stdout.lines().any(|l| l.starts_with(name) && l.contains(" pass ")), "{name} passes:\n{stdout}");
    }
    assert!(!stdout.contains("perturbed-"), "the --full scenarios stay out of the default set:\n{stdout}");
    assert!(stdout.contains("9 passed, 0 failed"), "{stdout}");
    // Passing runs leave no recordings behind.
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
}

#[test]
fn a_changed_expectation_fails_with_a_readable_diff_and_keeps_the_recording() {
    let path = scenario_copy("changed", "kitchen.toml", |t| {
        t.replace("position = [0.2946, 1.2098, 0.8215]", "position = [0.3446, 1.2098, 0.8215]")
            .replace("tracking_error_max = 0.042", "tracking_error_max = 0.001")
    });
    let out = tmp("regress", "changed-out");
    let (code, stdout, stderr) = run(&["regress", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(1), "a failing scenario exits 1:\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("expect.bodies.spam_box.position: expected (0.3446, 1.2098, 0.8215) +- 20.0 mm")
            && stdout.contains("off by 50.0 mm (dx -50.0"),
        "{stdout}"
    );
    assert!(stdout.contains("expect.tracking_error_max: expected <= 1.00 mrad"), "{stdout}");
    // What did not change still passes: the plan, the drawer, the determinism hash.
    assert!(!stdout.contains("expect.plan:") && !stdout.contains("expect.drawers"), "{stdout}");
    let rec = out.join("kitchen.rrd");
    assert!(stdout.contains(&format!("recording: {}", rec.display())), "{stdout}");
    let summary = kitchen_sim::record::inspect::read_rrd(&rec).unwrap();
    assert!(summary.has_footer, "the failing scenario's recording is finished");
    assert!(summary.has_link("panda_hand"));
}

#[test]
fn bless_rewrites_the_expectations_and_shows_the_diff() {
    let path =
        scenario_copy("bless", "kitchen.toml", |t| {
            t.replace(
                "    \"(navigate franka nowhere indigo_drawer_handle)\",\n    \"(open-drawer",
                "    \"(navigate franka nowhere countertop)\",\n    \"(open-drawer",
            )
            .lines()
            .map(|l| {
                if l.starts_with("build = ") {
                    "build = \"some-other-build features=[enhanced-determinism]\""
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
            .replace("state_hash = \"6513795448585d64\"", "state_hash = \"0123456789abcdef\"")
        });
    let out = tmp("regress", "bless-out");
    let (code, stdout, _) = run(&["regress", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{stdout}");
    assert!(
        stdout.contains("first difference at action 1: expected (navigate franka nowhere countertop) got (navigate franka nowhere indigo_drawer_handle)"),
        "{stdout}"
    );
    // A hash from another build is not compared: it is a build change.
    assert!(stdout.contains("not compared: the hash was recorded for build `some-other-build"), "{stdout}");
    assert!(!stdout.contains("expect.determinism.state_hash: expected"), "{stdout}");

    let (code, stdout, _) = run(&["regress", path.to_str().unwrap(), "--bless", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stdout}");
    assert!(
        stdout.contains("-    \"(navigate franka nowhere countertop)\","),
        "the diff shows the old line:\n{stdout}"
    );
    assert!(stdout.contains("+    \"(navigate franka nowhere indigo_drawer_handle)\","), "and the new one:\n{stdout}");
    assert!(stdout.contains("-build = \"some-other-build"), "{stdout}");
    let blessed = std::fs::read_to_string(&path).unwrap();
    assert!(blessed.starts_with("# The seed's task"), "comments are kept:\n{blessed}");
    assert!(!blessed.contains("some-other-build"));

    let (code, stdout, _) = run(&["regress", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "the blessed scenario passes:\n{stdout}");
    assert!(!stdout.contains("not compared"), "the hash is now compared for this build:\n{stdout}");
}

#[test]
fn a_bad_scenario_file_is_a_clear_error() {
    for (name, from, to, expect) in [
        ("typo", "seed = 0", "seed = 0\ncolour = \"red\"", "unknown field `colour`"),
        ("motion", "seed = 0", "seed = 0\nmotion = \"teleport\"", "field `motion`: unknown value \"teleport\""),
        ("nan", "seed = 0", "seed = 0\nshift = nan", "field `shift`: must be a finite number"),
        ("range", "replans = [0, 0]", "replans = [3, 1]", "[3, 1] is not a range"),
        ("type", "seed = 0", "seed = \"zero\"", "invalid type"),
    ] {
        let path = scenario_copy(name, "drawer-open.toml", |t| {
            assert!(t.contains(from), "{name}: {from:?} in the scenario");
            t.replacen(from, to, 1)
        });
        let (code, stdout, stderr) = run(&["regress", path.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{name}: {stdout}\n{stderr}");
        assert!(stderr.contains(&path.display().to_string()) && stderr.contains(expect), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn junit_reports_each_scenario_as_a_test_case() {
    let problem = root().join("tests/scenarios/problems/sugar-into-drawer.pddl");
    let abs = move |t: String| {
        t.replace("\"problems/sugar-into-drawer.pddl\"", &format!("{:?}", problem.display().to_string()))
    };
    let slow = scenario_copy("junit-fail", "impossible.toml", move |t| {
        abs(t).replace("sim_time_max = 1.0", "sim_time_max = 0.0")
    });
    // Its problem file is not beside the copy: the scenario cannot run.
    let broken = scenario_copy("junit-error", "impossible.toml", |t| t);
    let rename = |p: PathBuf, to: &str| {
        let q = p.with_file_name(to);
        std::fs::rename(&p, &q).unwrap();
        q
    };
    let (slow, broken) = (rename(slow, "too-slow.toml"), rename(broken, "broken.toml"));
    let report = tmp("regress", "junit.xml");
    let good = root().join("tests/scenarios/impossible.toml");
    let (code, out, err) = run(&[
        "regress",
        good.to_str().unwrap(),
        slow.to_str().unwrap(),
        broken.to_str().unwrap(),
        "--out",
        tmp("regress", "junit-out").to_str().unwrap(),
        "--junit",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{out}{err}");
    let xml = std::fs::read_to_string(&report).unwrap();
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
    assert!(
        xml.contains("<testsuites name=\"kitchen-sim regress\" tests=\"3\" failures=\"1\" errors=\"1\" skipped=\"0\""),
        "{xml}"
    );
    assert_eq!(xml.matches("<testcase ").count(), 3);
    assert!(xml.contains("<failure message=\"expect.sim_time_max"), "{xml}");
    assert!(xml.contains("<error message=\"could not run"), "{xml}");
    // A file that is not a JUnit report is never replaced.
    let notes = tmp("regress", "notes.xml");
    std::fs::write(&notes, "my notes").unwrap();
    let (code, _, err) = run(&["regress", good.to_str().unwrap(), "--junit", notes.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is not a JUnit report"), "{err}");
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "my notes");
}

#[test]
fn shards_merged_give_the_unsharded_rows_and_exit_code() {
    let problem = root().join("tests/scenarios/problems/sugar-into-drawer.pddl");
    let abs = move |t: String| {
        t.replace("\"problems/sugar-into-drawer.pddl\"", &format!("{:?}", problem.display().to_string()))
    };
    let dir = tmp("regress", "shards");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, limit) in [("a", "1.0"), ("b", "1.0"), ("c", "0.0"), ("d", "1.0"), ("e", "1.0")] {
        let edit = abs.clone();
        let p = scenario_copy(&format!("shard-{name}"), "impossible.toml", move |t| {
            edit(t).replace("sim_time_max = 1.0", &format!("sim_time_max = {limit}"))
        });
        std::fs::rename(&p, dir.join(format!("{name}.toml"))).unwrap();
    }
    let out = tmp("regress", "shards-out");
    let json = |n: &str| tmp("regress", &format!("shards-{n}.jsonl"));
    let d = dir.to_str().unwrap().to_string();
    let o = out.to_str().unwrap().to_string();
    let all = json("all");
    let (code, text, err) = run(&["regress", &d, "--out", &o, "--jsonl", all.to_str().unwrap()]);
    assert_eq!(code, Some(1), "c fails: {text}{err}");
    let want = std::fs::read(&all).unwrap();
    assert_eq!(String::from_utf8_lossy(&want).lines().count(), 5);
    for n in [1usize, 2, 3, 7] {
        let mut files = Vec::new();
        for k in 1..=n {
            let f = json(&format!("{n}-{k}"));
            let (code, text, err) =
                run(&["regress", &d, "--out", &o, "--shard", &format!("{k}/{n}"), "--jsonl", f.to_str().unwrap()]);
            assert!(code == Some(0) || code == Some(1), "{text}{err}");
            files.push(f.to_str().unwrap().to_string());
        }
        let merged = json(&format!("{n}-merged"));
        let mut args = vec!["regress".to_string(), "merge".into()];
        args.extend(files.iter().cloned());
        args.extend(["--jsonl".to_string(), merged.to_str().unwrap().to_string()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, text, err) = run(&args);
        assert_eq!(code, Some(1), "{text}{err}");
        assert!(text.contains("5 scenarios, 4 passed, 1 failed"), "{text}");
        assert_eq!(std::fs::read(&merged).unwrap(), want, "N = {n}: the merged rows are the unsharded run's bytes");
        if n > 1 {
            // A shard left out (the first: with 7 shards of 5 scenarios, the last ones are empty) is named.
            let mut short: Vec<&str> = args[..args.len() - 2].to_vec();
            short.remove(2);
            let (code, _, err) = run(&short);
            assert_eq!(code, Some(2), "{err}");
            assert!(err.contains("are in none of the files"), "{err}");
        }
    }
}

#[test]
fn jsonl_never_replaces_a_file_that_is_not_rows() {
    let notes = tmp("regress", "notes.jsonl");
    std::fs::write(&notes, "my notes\n").unwrap();
    let good = root().join("tests/scenarios/impossible.toml");
    for args in [
        vec!["regress", good.to_str().unwrap(), "--jsonl", notes.to_str().unwrap()],
        vec!["sweep", "--runs", "1", "--jsonl", notes.to_str().unwrap()],
        vec!["regress", "merge", notes.to_str().unwrap(), "--jsonl", notes.to_str().unwrap()],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("it is kept"), "{err}");
        assert_eq!(std::fs::read_to_string(&notes).unwrap(), "my notes\n");
    }
}
