//! The bad input suite: malformed and hostile inputs for every parser the command line reads (PDDL domains,
//! problems and plans; scene TOML; the robot's URDF; MotionBenchMaker JSON; scenario files), each run through
//! the real binary with a time limit. Every one must exit 2 with a message naming the file and what is wrong,
//! and never panic or hang.

mod common;
use common::{bin, root, tmp};

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use wait_timeout::ChildExt;

/// Runs the binary with `args`; returns the exit code and stderr, or fails the test on a hang.
fn run(label: &str, args: &[&str]) -> (Option<i32>, String) {
    let mut child = bin().args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let status = match child.wait_timeout(Duration::from_secs(60)).unwrap() {
        Some(s) => s,
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{label}: no answer within 60 s (a hang)");
        }
    };
    (status.code(), reader.join().unwrap())
}

fn expect_error(label: &str, args: &[&str], file: &Path, fragments: &[&str]) {
    let (code, err) = run(label, args);
    assert!(!err.contains("panicked"), "{label}: a panic:\n{err}");
    assert_eq!(code, Some(2), "{label}: exit code 2 for bad input, got {code:?}:\n{err}");
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(err.contains(name.as_ref()), "{label}: the message names the file {name}:\n{err}");
    for f in fragments {
        assert!(err.contains(f), "{label}: the message says {f:?}:\n{err}");
    }
}

fn write(dir: &str, name: &str, text: impl AsRef<[u8]>) -> PathBuf {
    let p = tmp("bad", &format!("{dir}-{name}"));
    std::fs::write(&p, text).unwrap();
    p
}

fn kitchen(file: &str) -> String {
    std::fs::read_to_string(root().join("scenes/kitchen").join(file)).unwrap()
}

#[test]
fn bad_pddl_is_a_clear_error() {
    let domain = kitchen("domain.pddl");
    let problem = kitchen("problem.pddl");
    let good_d = write("pddl", "good-domain.pddl", &domain);
    let good_p = write("pddl", "good-problem.pddl", &problem);
    let many_objects: String = (0..60).map(|i| format!("o{i} ")).collect();
    let wide_action = "(define (domain wide) (:requirements :strips) (:predicates (p ?a ?b ?c ?d ?e ?f ?g ?h))
        (:action a :parameters (?a ?b ?c ?d ?e ?f ?g ?h) :precondition (and) :effect (p ?a ?b ?c ?d ?e ?f ?g ?h)))";
    let cases: Vec<(&str, bool, String, Vec<&str>)> = vec![
        ("truncated-domain", true, domain[..domain.len() / 2].to_string(), vec!["line"]),
        ("truncated-problem", false, problem[..problem.len() / 2].to_string(), vec!["line"]),
        ("empty-domain", true, String::new(), vec![]),
        ("binary", true, "\u{0}\u{1}\u{2}(define".to_string() + &"\u{fffd}".repeat(10), vec![]),
        (
            "unknown-goal-predicate",
            false,
            problem.replace("(closed indigo_drawer)", "(shut indigo_drawer)"),
            vec!["shut"],
        ),
        (
            "unknown-goal-object",
            false,
            problem.replace("(in sugar_box countertop)", "(in teapot countertop)"),
            vec!["teapot"],
        ),
        ("unknown-type", false, problem.replace("- item", "- gadget"), vec!["gadget"]),
        ("type-cycle", true, domain.replacen("(:types", "(:types alpha - beta beta - alpha", 1), vec!["cycle"]),
        (
            "unsupported-requirement",
            true,
            domain.replacen("(:requirements", "(:requirements :derived-predicates", 1),
            vec![":derived-predicates", "not supported", "derived predicates"],
        ),
        (
            "malformed-when",
            true,
            domain.replacen(":effect (and", ":effect (and (when (holding ?r ?b))", 1),
            vec!["`when` takes a condition and an effect"],
        ),
        (
            "malformed-forall",
            true,
            domain.replacen(":precondition (and", ":precondition (and (forall ?x (hand-empty ?x))", 1),
            vec!["expected a variable list like `(?x - t)`"],
        ),
        (
            "unbound-quantified-variable",
            true,
            domain.replacen(":precondition (and", ":precondition (and (exists (?zz) (hand-empty ?qq))", 1),
            vec!["`?qq` is not one of its parameters or quantified variables"],
        ),
        (
            "cost-without-metric",
            true,
            domain.replacen("(:predicates", "(:functions (total-cost) - number)\n  (:predicates", 1).replacen(
                ":effect (and",
                ":effect (and (increase (total-cost) 3)",
                1,
            ),
            vec!["no metric", "(:metric minimize (total-cost))"],
        ),
        (
            "cost-undeclared",
            true,
            domain.replacen(":effect (and", ":effect (and (increase (total-cost) 3)", 1),
            vec!["`total-cost`, which is not declared", "(:functions (total-cost) - number)"],
        ),
        ("deep-nesting", true, "(".repeat(100_000), vec!["nesting deeper than"]),
        ("huge-grounding-domain", true, wide_action.to_string(), vec![]),
    ];
    for (label, is_domain, text, fragments) in &cases {
        let bad = write("pddl", &format!("{label}.pddl"), text);
        let (d, p) = if *is_domain { (bad.clone(), good_p.clone()) } else { (good_d.clone(), bad.clone()) };
        if *label == "huge-grounding-domain" {
            // 60 objects, 8 parameters: 60^8 = 1.7e14 ground actions. Must be refused, not attempted.
            let prob = write(
                "pddl",
                "huge-grounding-problem.pddl",
                format!(
                    "(define (problem w) (:domain wide) (:objects {many_objects}) (:init) (:goal (p o1 o2 o3 o4 o5 o6 o7 o8)))"
                ),
            );
            // A limit reached (exit 4, as the README says), with the reason on the plan's comment line.
            let out =
                bin().args(["plan", d.to_str().unwrap(), prob.to_str().unwrap(), "--timeout", "20"]).output().unwrap();
            let (stdout, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
            assert!(!err.contains("panicked"), "{label}: {err}");
            assert_eq!(out.status.code(), Some(4), "{label}: {stdout}{err}");
            assert!(stdout.contains("ground"), "{label}: the message says grounding is too large: {stdout}");
            continue;
        }
        expect_error(label, &["plan", d.to_str().unwrap(), p.to_str().unwrap()], &bad, fragments);
    }
    // Plans for `validate`: garbage is bad input (exit 2); a well-formed plan naming an unknown action or
    // giving the wrong number of arguments is an invalid plan (exit 1), reported with the step.
    let garbage = write("pddl", "plan-garbage.plan", "navigate franka ((( \n");
    expect_error(
        "plan-garbage",
        &["validate", good_d.to_str().unwrap(), good_p.to_str().unwrap(), garbage.to_str().unwrap()],
        &garbage,
        &["line"],
    );
    for (label, text, fragment) in [
        ("plan-unknown-action", "(teleport franka nowhere countertop)\n", "no action `teleport`"),
        ("plan-arity", "(navigate franka nowhere)\n", "step 1"),
    ] {
        let plan = write("pddl", &format!("{label}.plan"), text);
        let out = bin()
            .args(["validate", good_d.to_str().unwrap(), good_p.to_str().unwrap(), plan.to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{label}: {text}");
        assert!(text.contains(fragment) && !text.contains("panicked"), "{label}: {text}");
    }
}

/// A scene extending the kitchen with `extra` TOML.
fn scene_extending(label: &str, extra: &str) -> PathBuf {
    let base = root().join("scenes/kitchen/scene.toml");
    write("scene", &format!("{label}.toml"), format!("extends = {:?}\n{extra}", base.display().to_string()))
}

#[test]
fn bad_scene_files_are_a_clear_error() {
    let scene = kitchen("scene.toml");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("truncated", scene[..scene.len() / 3].to_string(), vec!["line"]),
        ("wrong-type", scene.replacen("mass = 40.0", "mass = \"heavy\"", 1), vec!["mass"]),
        ("nan", scene.replacen("mass = 40.0", "mass = nan", 1), vec!["mass", "finite"]),
        ("infinite", scene.replacen("max_speed = 0.5", "max_speed = inf", 1), vec!["max_speed"]),
        (
            "huge-size",
            scene.replacen("shape = { box = [3.4, 3.6, 0.1] }", "shape = { box = [3.4e30, 3.6, 0.1] }", 1),
            vec!["plausible"],
        ),
        ("negative-mass", scene.replacen("mass = 40.0", "mass = -40.0", 1), vec!["mass"]),
        ("unknown-field", scene.replacen("clearance = 0.03", "clearance = 0.03\nwheels = 4", 1), vec!["wheels"]),
        (
            "missing-urdf",
            scene.replacen("../../assets/franka_panda/panda.urdf", "../../assets/nothing.urdf", 1),
            vec!["nothing.urdf"],
        ),
        ("tiny-step", scene.replacen("dt = 0.004166666666666667", "dt = 1e-12", 1), vec!["sim.dt"]),
        ("not-toml", "\u{0}\u{1}garbage [[[".to_string(), vec![]),
    ];
    for (label, text, fragments) in &cases {
        let mut text = text.clone();
        // Relative paths in the scene resolve against the scene's own folder: keep them pointing at the repo.
        text = text.replace("../../assets/", &format!("{}/assets/", root().display()));
        let path = write("scene", &format!("{label}.toml"), text);
        expect_error(label, &["--scene", path.to_str().unwrap()], &path, fragments);
    }
    // `extends` cycles.
    let a = tmp("bad", "scene-cycle-a.toml");
    let b = tmp("bad", "scene-cycle-b.toml");
    std::fs::write(&a, format!("extends = {:?}\n", b.display().to_string())).unwrap();
    std::fs::write(&b, format!("extends = {:?}\n", a.display().to_string())).unwrap();
    expect_error("extends-cycle", &["--scene", a.to_str().unwrap()], &a, &["cycle"]);
    // Too many bodies to be a kitchen.
    let boxes: String = (0..5000)
        .map(|i| format!("[[object]]\nname = \"b{i}\"\nsize = [0.05, 0.05, 0.05]\nmass = 0.1\npose = {{ xyz = [0.0, 0.0, {}] }}\n", 2.0 + i as f64 * 0.06))
        .collect();
    let many = scene_extending("many-objects", &boxes);
    expect_error("many-objects", &["--scene", many.to_str().unwrap()], &many, &["[[object]]", "at most"]);
}

#[test]
fn bad_urdf_is_a_clear_error() {
    let urdf = std::fs::read_to_string(root().join("assets/franka_panda/panda.urdf")).unwrap();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("truncated", urdf[..urdf.len() / 2].to_string(), vec![]),
        (
            "missing-link",
            urdf.replacen("<child link=\"panda_link3\"/>", "<child link=\"panda_link99\"/>", 1),
            vec!["panda_link99"],
        ),
        ("nan-origin", urdf.replacen("<origin xyz=\"0 0 0.333\"", "<origin xyz=\"nan 0 0.333\"", 1), vec!["finite"]),
        ("empty", String::new(), vec![]),
        ("loop", urdf.replacen("<child link=\"panda_link3\"/>", "<child link=\"panda_link1\"/>", 1), vec![]),
        // A joint the motion planners' collision model cannot describe: refused before the run, not at its
        // first motion.
        (
            "x-axis-joint",
            urdf.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"1 0 0\"/>", 1),
            vec!["robot.urdf", "panda_joint1", "revolute joints about z only"],
        ),
    ];
    for (label, text, fragments) in &cases {
        assert!(*label == "truncated" || *label == "empty" || *text != urdf, "{label}: the edit applies");
        let path = write("urdf", &format!("{label}.urdf"), text);
        let scene =
            scene_extending(&format!("urdf-{label}"), &format!("[robot]\nurdf = {:?}\n", path.display().to_string()));
        expect_error(label, &["--scene", scene.to_str().unwrap()], &path, fragments);
    }
}

#[test]
fn bad_benchmark_json_is_a_clear_error() {
    let good = r#"{"scene": "s", "robot": "panda", "joint_order": ["j1","j2","j3","j4","j5","j6","j7"], "problems": [
        {"id": 1, "start": [0,0,0,-1.5,0,1.5,0.7], "goal": [0.5,0,0,-1.5,0,1.5,0.7], "obstacles": [
            {"type": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1}]}]}"#;
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("truncated", good[..good.len() / 2].to_string(), vec!["line"]),
        (
            "wrong-type",
            good.replacen("\"start\": [0,0,0,-1.5,0,1.5,0.7]", "\"start\": \"home\"", 1),
            vec!["invalid type", "line 2"],
        ),
        ("joint-count", good.replacen("\"start\": [0,0,0,-1.5,0,1.5,0.7]", "\"start\": [0,0,0]", 1), vec!["start"]),
        ("out-of-range", good.replacen("\"radius\": 0.1", "\"radius\": 1e999", 1), vec!["line"]),
        ("nan-literal", good.replacen("\"radius\": 0.1", "\"radius\": NaN", 1), vec!["line"]),
        ("negative-radius", good.replacen("\"radius\": 0.1", "\"radius\": -0.1", 1), vec!["radius"]),
        ("huge-radius", good.replacen("\"radius\": 0.1", "\"radius\": 1e300", 1), vec!["radius"]),
        ("unknown-shape", good.replacen("\"type\": \"sphere\"", "\"type\": \"torus\"", 1), vec!["torus"]),
    ];
    for (label, text, fragments) in &cases {
        let path = write("json", &format!("{label}.json"), text);
        expect_error(label, &["bench", "motion", path.to_str().unwrap()], &path, fragments);
        expect_error(label, &["bench", "trajopt", path.to_str().unwrap(), "--kitchen", "none"], &path, fragments);
    }
}

/// Run from outside the repository, the motion benchmarks' default robot and problem sets (paths from the
/// repository's root) are not there: the error says so and what to do, with exit 2.
#[test]
fn benchmark_defaults_away_from_the_repository_say_where_they_are_looked_for() {
    let away = tmp("bad", "away");
    std::fs::create_dir_all(&away).unwrap();
    let urdf = root().join("assets/franka_panda/panda_mbm.urdf");
    let urdf = urdf.to_str().unwrap();
    for (args, missing) in [
        (&["bench", "motion", "--kitchen", "none"][..], "assets/franka_panda/panda_mbm.urdf"),
        (&["bench", "motion", "--kitchen", "none", "--urdf", urdf][..], "../shared/bench/mbm/table_pick.json"),
        (&["bench", "trajopt", "--kitchen", "none"][..], "assets/franka_panda/panda_mbm.urdf"),
    ] {
        let mut child =
            bin().current_dir(&away).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let mut err = String::new();
        child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
        let code = child.wait().unwrap().code();
        assert_eq!(code, Some(2), "{args:?}: exit 2:\n{err}");
        assert!(err.contains(missing) && err.contains("repository's root"), "{args:?}: names {missing}:\n{err}");
    }
}

#[test]
fn a_missing_file_is_named_and_its_reason_given_once() {
    let missing = tmp("bad", "no-such-scene.toml");
    let _ = std::fs::remove_file(&missing);
    let path = missing.to_string_lossy().to_string();
    let (code, err) =
        run("missing scene", &["--scene", &path, "--record", &tmp("bad", "missing.rrd").to_string_lossy()]);
    assert_eq!(code, Some(2), "exit code 2 for a missing scene file:\n{err}");
    assert!(err.contains("no-such-scene.toml"), "names the file:\n{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "the reason once, not repeated by the error chain:\n{err}");
}

#[test]
fn numeric_options_out_of_range_are_a_clear_error() {
    let cases: &[(&[&str], &str)] = &[
        (&["--sim-time-limit", "nan"], "--sim-time-limit"),
        (&["--sim-time-limit=-1"], "--sim-time-limit"),
        (&["--record-rate", "0"], "--record-rate"),
        (&["--record-rate", "inf"], "--record-rate"),
        (&["--shift", "nan"], "--shift"),
        (&["--turn=-5"], "--turn"),
        (&["sweep", "--shift", "inf"], "--shift"),
        (&["bench", "motion", "--resolution", "0"], "--resolution"),
        (&["bench", "motion", "--resolution", "1e-9"], "--resolution"),
        (&["bench", "motion", "--resolution", "NaN"], "--resolution"),
        (&["bench", "motion", "--margin=-0.01"], "--margin"),
        (&["bench", "motion", "--margin", "nan"], "--margin"),
        (&["bench", "motion", "--time-limit", "0"], "--time-limit"),
        (&["bench", "motion", "--max-iterations", "0"], "--max-iterations"),
        (&["bench", "pddl", "--time-limit", "nan"], "--time-limit"),
        (&["bench", "pddl", "--time-limit", "0"], "--time-limit"),
        (&["bench", "sim", "--runs", "0"], "--runs"),
        (&["bench", "sim", "--steps", "100000000000"], "--steps"),
        (&["sweep", "--runs", "100000000000"], "--runs"),
        (&["sweep", "--runs", "0"], "--runs"),
    ];
    for (args, option) in cases {
        let label = args.join(" ");
        let (code, err) = run(&label, args);
        assert!(!err.contains("panicked"), "{label}: a panic:\n{err}");
        assert_eq!(code, Some(2), "{label}: exit code 2 for bad input, got {code:?}:\n{err}");
        assert!(err.contains(option) && err.contains("out of range"), "{label}: names {option}:\n{err}");
    }
}
