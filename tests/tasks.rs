//! Tasks as users write them (`tests/tasks`): scenes and problems that extend the kitchen or start from
//! nothing, each with its expectation in the regression format, run through the binary as a user runs them.
//! Besides the whole suite passing, the tests look at what a user reads: the perceived start's differences,
//! the constraints the geometry derived, the base moving, and refusals that name what to fix.

mod common;
use common::{bin, root, tmp};

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = bin().args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_user_task_suite_passes() {
    let n = std::fs::read_dir(root().join("tests/tasks"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "toml"))
        .count();
    assert!(n >= 30, "the suite has {n} tasks");
    let out = tmp("tasks", "suite-out");
    let (code, stdout, stderr) = run(&["regress", "tests/tasks", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains(&format!("{n} passed, 0 failed")), "{stdout}");
}

#[test]
fn the_base_moves_when_one_parking_pose_does_not_serve_the_task() {
    let (code, stdout, _) = run(&["--scene", "tests/tasks/scenes/far-counter/scene.toml"]);
    assert_eq!(code, Some(0), "{stdout}");
    let moves: usize = stdout
        .lines()
        .find_map(|l| l.split("base moves during the task: ").nth(1))
        .and_then(|v| v.trim().parse().ok())
        .expect("the summary counts base moves");
    assert!(moves >= 2, "{stdout}");
    assert!(stdout.contains("base: moving to"), "{stdout}");
    assert!(stdout.contains("robot contacts with fixtures or other bodies: 0"), "{stdout}");
}

#[test]
fn the_start_is_perceived_and_its_differences_reported() {
    let (code, stdout, _) = run(&["--scene", "tests/tasks/scenes/init-differs/scene.toml"]);
    assert_eq!(code, Some(0), "{stdout}");
    for d in [
        "(in spam_box burner) is in :init but does not hold in the simulation",
        "(in sugar_box burner) holds in the simulation but is not in :init",
        "(closed indigo_drawer) holds in the simulation but is not in :init",
    ] {
        assert!(stdout.contains(d), "{d}:\n{stdout}");
    }
    assert!(stdout.contains("the start as perceived differs from the problem's :init in 5 facts"), "{stdout}");
}

#[test]
fn geometry_rules_out_what_cannot_work_before_anything_moves() {
    // The kitchen itself: the sugar box cannot go into the drawer, and the summary says so.
    let (code, stdout, _) = run(&[]);
    assert_eq!(code, Some(0), "{stdout}");
    assert!(
        stdout.contains("scene: no place with object sugar_box, to indigo_drawer: sugar_box is 0.175 m tall"),
        "{stdout}"
    );
    // A task the geometry makes impossible fails at once, with no motion.
    let (code, stdout, _) = run(&["--scene", "tests/tasks/scenes/too-heavy/scene.toml"]);
    assert_eq!(code, Some(1), "{stdout}");
    assert!(stdout.contains("spam_box weighs 20.00 kg; the arm's payload is 3.00 kg"), "{stdout}");
    assert!(stdout.contains("plan (0 actions"), "{stdout}");
}

/// Runs `tests/tasks/scenes/SCENE` (with `extra` arguments) and asserts it is refused as bad input (exit 2)
/// with a message containing `says`; returns stdout and stderr.
fn refused(scene: &str, says: &str, extra: &[&str]) -> (String, String) {
    let path = format!("tests/tasks/scenes/{scene}/scene.toml");
    let mut args = vec!["--scene", path.as_str()];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, Some(2), "{scene}: {stdout}\n{stderr}");
    assert!(stderr.contains(says), "{scene}: {stderr}");
    (stdout, stderr)
}

#[test]
fn binding_mistakes_are_refused_when_the_task_loads() {
    for (scene, says) in [
        ("no-skill", "[pddl.actions.tidy]"),
        ("unbound-predicate", "`holding = \"carrying\"`"),
        ("bad-role", "the action has no parameter ?x (parameters: ?r ?i ?h)"),
    ] {
        let rec = tmp("tasks", &format!("{scene}.rrd"));
        let (stdout, _) = refused(scene, says, &["--record", rec.to_str().unwrap()]);
        // Refused before the robot moved: no action ran.
        assert!(!stdout.contains("[1/"), "{scene}: {stdout}");
    }
}

#[test]
fn scene_mistakes_name_both_entities() {
    for (scene, says) in [
        ("base-in-range", "field `robot.base.start`: the robot's base and fixture[range] interpenetrate"),
        ("drawer-in-cabinet", "drawer[indigo_drawer] cuts 26 mm into fixture[indigo_side_right] when closed"),
        ("box-in-counter", "object[spam_box] and fixture[indigo_countertop] interpenetrate by 20 mm"),
    ] {
        let (stdout, stderr) = refused(scene, says, &[]);
        assert!(!stderr.contains("NaN") && !stdout.contains("NaN"), "{scene}: {stdout}\n{stderr}");
    }
    // A box dropped from 30 cm is a warning, and the task still succeeds.
    let (code, stdout, stderr) = run(&["--scene", "tests/tasks/scenes/dropped-box/scene.toml"]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(stderr.contains("warning:") && stderr.contains("it will drop and settle"), "{stderr}");
}
