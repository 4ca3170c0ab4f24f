//! The whole task in simulation: the plan executed by the simulated robot until the goal holds physically,
//! checked on rapier's state; other scenes; injected faults caught and recovered; an impossible task failing
//! cleanly with a finished recording; the sweep command.

mod common;
use common::{bin, root, tmp};

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use kitchen_sim::exec::{ExecOptions, ExecReport, Executor, Fault};
use kitchen_sim::math::{DVec3, Iso};
use kitchen_sim::record::Recorder;
use kitchen_sim::scene::{Scene, ShapeSpec};
use kitchen_sim::sim::Sim;

fn scene(name: &str) -> Scene {
    Scene::load(root().join(format!("scenes/{name}/scene.toml"))).expect("scene loads")
}

/// Runs a scene's task; returns the report and the simulation as it ended.
fn run(scene: &Scene, opts: ExecOptions) -> (ExecReport, Sim) {
    let sim = Sim::new(scene).unwrap();
    let mut rec = Recorder::disabled();
    let cancel = AtomicBool::new(false);
    let mut ex = Executor::new(scene, sim, &mut rec, opts, &cancel, |_| {}).unwrap();
    let report = ex.run();
    let sim = ex.into_sim();
    (report, sim)
}

/// The lowest point of a box and its centre.
fn box_bottom(sim: &Sim, name: &str) -> (f64, DVec3) {
    let p = sim.body_pose(name).unwrap();
    let h = sim.object_size(name).unwrap().map(|s| s / 2.0);
    let mut lo = f64::INFINITY;
    for i in 0..8 {
        let c = DVec3::new(
            if i & 1 == 0 { -h[0] } else { h[0] },
            if i & 2 == 0 { -h[1] } else { h[1] },
            if i & 4 == 0 { -h[2] } else { h[2] },
        );
        lo = lo.min(p.transform_point(c).z);
    }
    (lo, p.translation)
}

fn fixture_top(scene: &Scene, name: &str) -> f64 {
    let f = scene.fixture(name).unwrap();
    match f.shape {
        ShapeSpec::Box(s) => f.pose.xyz[2] + s[2] / 2.0,
        ShapeSpec::Cylinder { length, .. } => f.pose.xyz[2] + length / 2.0,
        _ => panic!("unexpected shape"),
    }
}

/// A box at rest on a fixture's top face, its centre over `region` (world xy).
fn assert_rests_on(scene: &Scene, sim: &Sim, object: &str, fixture: &str, region: ([f64; 2], [f64; 2])) {
    let (lo, c) = box_bottom(sim, object);
    let top = fixture_top(scene, fixture);
    assert!((lo - top).abs() < 0.005, "{object}'s bottom at {lo:.4} m, {fixture}'s top at {top:.4} m");
    let (min, max) = region;
    assert!(c.x >= min[0] && c.x <= max[0] && c.y >= min[1] && c.y <= max[1], "{object} at {c:?}, outside {region:?}");
    assert!(sim.body_linvel(object).unwrap().length() < 0.01, "{object} is at rest");
}

/// A box at rest inside a drawer's interior.
fn assert_in_drawer(scene: &Scene, sim: &Sim, object: &str, drawer: &str) {
    let d = scene.drawer(drawer).unwrap();
    let frame: Iso = sim.drawer_pose(drawer).unwrap();
    let (lo, c) = box_bottom(sim, object);
    let l = frame.inverse().transform_point(c);
    let (mn, mx) = (d.interior.min, d.interior.max);
    assert!(
        l.x > mn[0] && l.x < mx[0] && l.y > mn[1] && l.y < mx[1],
        "{object} at {l:?} in the drawer frame, outside its interior"
    );
    let floor = frame.transform_point(DVec3::from_array(mn)).z;
    assert!((lo - floor).abs() < 0.005, "{object}'s bottom at {lo:.4} m, the drawer floor at {floor:.4} m");
    assert!(sim.body_linvel(object).unwrap().length() < 0.01, "{object} is at rest");
}

#[test]
fn the_kitchen_task_succeeds_in_the_physics_and_is_deterministic() {
    let kitchen = scene("kitchen");
    let (r, sim) = run(&kitchen, ExecOptions::default());
    assert!(r.success, "{}\n{}", r.reason, r.summary().join("\n"));
    assert_eq!(r.replans, 0, "the default run needs no replanning:\n{}", r.summary().join("\n"));
    // The goal, read off rapier's state.
    let counter = kitchen.place("countertop").unwrap().region.unwrap();
    assert_rests_on(&kitchen, &sim, "sugar_box", "indigo_countertop", (counter.min, counter.max));
    assert_in_drawer(&kitchen, &sim, "spam_box", "indigo_drawer");
    assert!(sim.drawer_closed("indigo_drawer").unwrap(), "drawer at {}", sim.drawer_position("indigo_drawer").unwrap());
    assert!(sim.grasped().is_none());
    // The robot never touched a fixture (or a box it was not handling) on the way.
    assert!(r.contacts.is_empty(), "robot contacts: {:?}", &r.contacts[..r.contacts.len().min(5)]);
    assert!(r.max_tracking_error < 0.05, "joint tracking error {:.3} rad", r.max_tracking_error);
    assert_eq!(r.plan.len(), 12, "the seed's plan: {:?}", r.plan);
    // Same seed, same final state, bit for bit.
    let (again, _) = run(&kitchen, ExecOptions::default());
    assert_eq!(r.state_hash, again.state_hash, "same seed, same bits");
}

#[test]
fn the_kitchen_task_succeeds_with_optimized_trajectories() {
    let kitchen = scene("kitchen");
    let opts = ExecOptions { motion: kitchen_sim::exec::MotionKind::Trajopt, ..Default::default() };
    let (r, sim) = run(&kitchen, opts);
    assert!(r.success, "{}\n{}", r.reason, r.summary().join("\n"));
    let counter = kitchen.place("countertop").unwrap().region.unwrap();
    assert_rests_on(&kitchen, &sim, "sugar_box", "indigo_countertop", (counter.min, counter.max));
    assert_in_drawer(&kitchen, &sim, "spam_box", "indigo_drawer");
    assert!(sim.drawer_closed("indigo_drawer").unwrap());
    assert!(r.contacts.is_empty(), "robot contacts: {:?}", &r.contacts[..r.contacts.len().min(5)]);
    // Every arm motion was the optimizer's, not the planner's fallback, and tracked within the limits.
    assert!(r.arm_motions >= 6, "{} arm motions", r.arm_motions);
    assert_eq!(r.optimized, r.arm_motions, "{}", r.summary().join("\n"));
    assert!(r.max_tracking_error < 0.05, "joint tracking error {:.3} rad", r.max_tracking_error);
}

#[test]
fn the_other_scenes_succeed() {
    for (name, sugar_on, sugar_region) in [
        ("drawer-open", "indigo_countertop", None),
        ("swapped", "front_right_burner", Some(([-0.045, 0.455], [0.175, 0.675]))),
    ] {
        let s = scene(name);
        let (r, sim) = run(&s, ExecOptions::default());
        assert!(r.success, "{name}: {}\n{}", r.reason, r.summary().join("\n"));
        let region = sugar_region.unwrap_or_else(|| {
            let c = s.place("countertop").unwrap().region.unwrap();
            (c.min, c.max)
        });
        assert_rests_on(&s, &sim, "sugar_box", sugar_on, region);
        assert_in_drawer(&s, &sim, "spam_box", "indigo_drawer");
        assert!(sim.drawer_closed("indigo_drawer").unwrap(), "{name}: drawer closed");
        assert!(r.contacts.is_empty(), "{name}: robot contacts {:?}", &r.contacts[..r.contacts.len().min(5)]);
    }
    // The drawer-open plan has no open-drawer action; the swapped one clears the burner first.
    let (r, _) = run(&scene("drawer-open"), ExecOptions::default());
    assert!(!r.plan.iter().any(|a| a.starts_with("(open-drawer")), "{:?}", r.plan);
}

#[test]
fn an_injected_slip_is_detected_and_recovered_by_replanning() {
    let kitchen = scene("kitchen");
    let (r, sim) = run(&kitchen, ExecOptions { inject: Some(Fault::SlipAfterPick), ..Default::default() });
    assert!(r.success, "{}\n{}", r.reason, r.summary().join("\n"));
    assert!(r.replans >= 1, "the slip forced a replan");
    let failed = r.actions.iter().find(|a| !a.ok).expect("an action failed");
    assert!(failed.action.starts_with("(pick-up"), "the pick-up failed: {failed:?}");
    assert!(
        failed.detail.contains("holding") && failed.detail.contains("does not hold"),
        "the monitor saw the box was not held: {}",
        failed.detail
    );
    assert_in_drawer(&kitchen, &sim, "spam_box", "indigo_drawer");
}

#[test]
fn a_stuck_drawer_is_detected_and_recovered() {
    let (r, sim) = run(&scene("kitchen"), ExecOptions { inject: Some(Fault::DrawerStuck), ..Default::default() });
    assert!(r.success, "{}\n{}", r.reason, r.summary().join("\n"));
    let failed = r.actions.iter().find(|a| !a.ok).expect("an action failed");
    assert!(failed.action.starts_with("(open-drawer"), "{failed:?}");
    assert!(failed.detail.contains("(closed indigo_drawer) holds unexpectedly"), "{}", failed.detail);
    assert!(sim.drawer_closed("indigo_drawer").unwrap());
}

/// A scene extending the kitchen with another problem.
fn variant(name: &str, problem: &str) -> PathBuf {
    let dir = tmp("exec", name);
    std::fs::create_dir_all(&dir).unwrap();
    let base = root().join("scenes/kitchen/scene.toml");
    std::fs::write(
        dir.join("scene.toml"),
        format!("extends = {:?}\nname = {name:?}\n[pddl]\nproblem = \"problem.pddl\"\n", base.display().to_string()),
    )
    .unwrap();
    std::fs::write(dir.join("problem.pddl"), problem).unwrap();
    dir.join("scene.toml")
}

#[test]
fn an_impossible_task_fails_cleanly_with_a_finished_recording() {
    // The sugar box is 17.5 cm tall; the drawer holds 8.5 cm. The PDDL allows it; the physics does not.
    let problem = std::fs::read_to_string(root().join("scenes/kitchen/problem.pddl"))
        .unwrap()
        .replace("(in sugar_box countertop)\n    (in spam_box indigo_drawer)", "(in sugar_box indigo_drawer)");
    assert!(problem.contains("(in sugar_box indigo_drawer)"));
    let scene_file = variant("impossible", &problem);
    let out = tmp("exec", "impossible.rrd");
    let st = bin().arg("--scene").arg(&scene_file).arg("--record").arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert_eq!(
        st.status.code(),
        Some(1),
        "the task fails with exit 1: {stdout}\n{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(stdout.contains("summary: FAILURE"), "{stdout}");
    assert!(stdout.contains("sugar_box is 0.175 m tall and indigo_drawer holds"), "the reason is clear: {stdout}");
    assert!(!String::from_utf8_lossy(&st.stderr).contains("panicked"));
    let s = kitchen_sim::record::inspect::read_rrd(&out).unwrap();
    assert!(s.has_footer, "the recording is finished");
    assert!(s.has_link("panda_hand") && s.has_entity("logs"));
}

#[test]
fn an_unbound_pddl_object_is_a_clear_error() {
    let problem = std::fs::read_to_string(root().join("scenes/kitchen/problem.pddl"))
        .unwrap()
        .replace("sugar_box spam_box - item", "sugar_box spam_box teapot - item");
    let scene_file = variant("unbound", &problem);
    let st = bin().arg("--scene").arg(&scene_file).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
    assert!(err.contains("`teapot`") && err.contains("[pddl.bind]"), "{err}");
}

#[test]
fn sweep_reports_json() {
    let st = bin().args(["sweep", "--runs", "2", "--json"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(v["runs"], 2);
    assert_eq!(v["successes"], 2, "{v}");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    // Perturbed runs differ from each other.
    assert_ne!(results[0]["state_hash"], results[1]["state_hash"]);
}

#[test]
fn sweep_shards_merged_give_the_unsharded_rows_and_exit_code() {
    // Wide perturbations, so that some runs fail and the exit code says so.
    let common = ["sweep", "--runs", "4", "--shift", "0.25", "--turn", "90"];
    let file = |n: &str| tmp("exec", &format!("sweep-{n}.jsonl"));
    let all = file("all");
    let st = bin().args(common).arg("--jsonl").arg(&all).output().unwrap();
    let want = std::fs::read(&all).unwrap();
    assert_eq!(String::from_utf8_lossy(&want).lines().count(), 4);
    let failed = !st.status.success();
    for n in [1usize, 3] {
        let mut parts = Vec::new();
        for k in 1..=n {
            let f = file(&format!("{n}-{k}"));
            bin().args(common).args(["--shard", &format!("{k}/{n}"), "--jsonl"]).arg(&f).output().unwrap();
            parts.push(f);
        }
        let merged = file(&format!("{n}-merged"));
        let st = bin().args(["sweep", "merge"]).args(&parts).arg("--jsonl").arg(&merged).output().unwrap();
        assert_eq!(!st.status.success(), failed, "{}", String::from_utf8_lossy(&st.stdout));
        assert!(st.status.code().unwrap_or(-1) <= 1, "{}", String::from_utf8_lossy(&st.stderr));
        assert_eq!(std::fs::read(&merged).unwrap(), want, "N = {n}");
    }
    // A shard missing is named.
    let st = bin().args(["sweep", "merge"]).arg(file("3-1")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("are in none of the files"));
}
