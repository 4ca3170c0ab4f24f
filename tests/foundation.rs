//! The foundation: the kitchen in rapier, the Panda under motor control, FK from the URDF, determinism, and the
//! `--record` recording read back with the rerun crate.

mod common;
use common::{bin, root, tmp};

use std::path::{Path, PathBuf};

use kitchen_sim::math::DVec3;
use kitchen_sim::robot::{FLANGE_LINK, RobotModel};
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

fn kitchen() -> Scene {
    Scene::load(root().join("scenes/kitchen/scene.toml")).expect("kitchen scene loads")
}

fn max_abs_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn panda_holds_home_pose_for_5_seconds() {
    let scene = kitchen();
    let mut sim = Sim::new(&scene).unwrap();
    let home = scene.spec.robot.home.clone();
    assert!(max_abs_err(&sim.arm_positions(), &home) < 1e-6, "starts at home");
    let steps = (5.0 / sim.dt()).round() as usize;
    let mut worst = 0.0f64;
    for _ in 0..steps {
        sim.step();
        worst = worst.max(max_abs_err(&sim.arm_positions(), &home));
    }
    assert!(worst < 1e-3, "every joint within 1e-3 rad of home for 5 s, worst {worst:e}");
    sim.check_stable().unwrap();
}

#[test]
fn step_change_is_tracked_without_overshoot() {
    let scene = kitchen();
    for joint in [0usize, 1, 3, 5, 6] {
        let mut sim = Sim::new(&scene).unwrap();
        let start = sim.arm_positions();
        let mut target = start.clone();
        // 0.3 rad toward the middle of the joint's range, so the target is reachable.
        let lim = sim.model().limits().nth(joint).unwrap();
        let step = if start[joint] > 0.5 * (lim.lower + lim.upper) { -0.3 } else { 0.3 };
        target[joint] += step;
        sim.set_arm_targets(&target);
        let n = (1.0 / sim.dt()).round() as usize;
        let mut overshoot = 0.0f64;
        for _ in 0..n {
            sim.step();
            let q = sim.arm_positions()[joint];
            // Signed progress past the target, as a fraction of the step.
            overshoot = overshoot.max((q - target[joint]) / step);
        }
        let err = (sim.arm_positions()[joint] - target[joint]).abs();
        assert!(err < 2e-3, "joint {} within 2e-3 rad after 1 s, error {err:e}", joint + 1);
        assert!(overshoot < 0.10, "joint {} overshoot {:.1} % of the step", joint + 1, overshoot * 100.0);
        // The other joints stay where they were.
        for j in (0..7).filter(|j| *j != joint) {
            assert!((sim.arm_positions()[j] - start[j]).abs() < 2e-3, "joint {} disturbed", j + 1);
        }
    }
}

#[test]
fn boxes_rest_on_counter_and_burner() {
    let scene = kitchen();
    let mut sim = Sim::new(&scene).unwrap();
    let names = sim.object_names();
    assert_eq!(names, vec!["sugar_box", "spam_box"]);
    let start: Vec<DVec3> = names.iter().map(|n| sim.body_pose(n).unwrap().translation).collect();
    let mut worst_depth = 0.0f64;
    for _ in 0..(5.0 / sim.dt()).round() as usize {
        sim.step();
        for c in sim.contacts() {
            if names.contains(&c.a) || names.contains(&c.b) {
                worst_depth = worst_depth.max(c.depth);
            }
        }
    }
    for (n, p0) in names.iter().zip(&start) {
        let d = (sim.body_pose(n).unwrap().translation - *p0).length();
        assert!(d < 1e-3, "{n} drifted {d:e} m in 5 s");
    }
    assert!(worst_depth < 1e-3, "interpenetration {worst_depth:e} m");
    assert!(sim.in_contact("sugar_box", "back_right_burner"), "the sugar box rests on the burner");
    assert!(sim.in_contact("spam_box", "indigo_countertop"), "the spam box rests on the countertop");
}

#[test]
fn pulling_the_handle_opens_the_drawer_to_its_limit_and_the_box_rides_along() {
    let mut scene = kitchen();
    // Put the spam box inside the drawer (floor top at z = 0.7807 in the world).
    let spam = scene.spec.objects.iter_mut().find(|o| o.name == "spam_box").unwrap();
    spam.pose.xyz = [0.15, 1.2, 0.7807 + 0.041 + 0.0005];
    let mut sim = Sim::new(&scene).unwrap();
    sim.step_n(120); // let the box settle in the drawer
    let box0 = sim.body_pose("spam_box").unwrap().translation;
    assert!(sim.drawer_position("indigo_drawer").unwrap().abs() < 1e-3);
    assert!(sim.drawer_closed("indigo_drawer").unwrap());
    let axis = sim.drawer_axis_world("indigo_drawer").unwrap();
    let handle = sim.body_pose("indigo_drawer_handle").unwrap().translation;
    sim.apply_force("indigo_drawer_handle", axis * 15.0, Some(handle)).unwrap();
    let mut max_open = 0.0f64;
    for _ in 0..(4.0 / sim.dt()).round() as usize {
        sim.step();
        max_open = max_open.max(sim.drawer_position("indigo_drawer").unwrap());
    }
    let open = sim.drawer_position("indigo_drawer").unwrap();
    assert!(open > 0.39, "the drawer opened to its limit, at {open}");
    assert!(max_open < 0.4 + 2e-3, "the drawer stopped at its 0.4 m limit, reached {max_open}");
    assert!(!sim.drawer_closed("indigo_drawer").unwrap());
    let moved = sim.body_pose("spam_box").unwrap().translation - box0;
    assert!(
        (moved.x - open).abs() < 0.02 && moved.y.abs() < 0.01 && moved.z.abs() < 0.005,
        "the box rode along: moved {moved:?} for a {open} m opening"
    );
    sim.check_stable().unwrap();
}

#[test]
fn fk_from_urdf_matches_the_franka_facts() {
    let model = RobotModel::load(root().join("assets/franka_panda/panda.urdf")).unwrap();
    assert_eq!(model.dof(), 7);
    let flange = |q: &[f64]| model.chain.named_link_pose(FLANGE_LINK, q, 0.04).unwrap().translation;
    // ../shared/facts/franka-panda.md: q = 0 puts the flange at (0.088, 0, 0.926).
    let p0 = flange(&[0.0; 7]);
    assert!((p0 - DVec3::new(0.088, 0.0, 0.926)).length() < 1e-9, "flange at q = 0: {p0:?}");
    // "ready" (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4): flange at (0.3069, 0, 0.5903).
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    let ready = [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4];
    let pr = flange(&ready);
    assert!((pr - DVec3::new(0.3069, 0.0, 0.5903)).length() < 1e-4, "flange at ready: {pr:?}");
    // And the simulated hand agrees with the model once the arm is mounted on the base.
    let scene = kitchen();
    let sim = Sim::new(&scene).unwrap();
    let root_pose = sim.arm_root_pose();
    let expect = root_pose * model.chain.named_link_pose("panda_hand", &sim.arm_positions(), 0.04).unwrap();
    let got = sim.hand_pose();
    assert!((expect.translation - got.translation).length() < 1e-4, "sim hand {got:?} vs FK {expect:?}");
    // Every arm link, those folded into another link's body (link0 into the chassis; link8, the hand and the
    // TCP into link 7) as well as the bodies' own, is where the model puts it.
    let mut compared = Vec::new();
    for (name, got) in sim.robot_link_poses() {
        if kitchen_sim::robot::FINGER_LINKS.contains(&name.as_str()) {
            continue;
        }
        let Some(expect) = model.chain.named_link_pose(&name, &sim.arm_positions(), 0.04) else { continue };
        let expect = root_pose * expect;
        assert!((expect.translation - got.translation).length() < 1e-4, "sim {name} {got:?} vs FK {expect:?}");
        assert!(kitchen_sim::math::angle_between(expect.rotation, got.rotation) < 1e-4, "{name} orientation");
        compared.push(name);
    }
    for name in ["panda_link0", "panda_link7", FLANGE_LINK, "panda_hand"] {
        assert!(compared.iter().any(|n| n == name), "{name} compared: {compared:?}");
    }
    // The base is one multibody joint (x, y, yaw); its intermediate URDF frames are placed from its coordinates:
    // after x, after x and y, and the chassis after all three.
    let [x, y, yaw] = sim.base_pose();
    assert!((x - scene.spec.robot.base.start[0]).abs() < 1e-6 && (y - scene.spec.robot.base.start[1]).abs() < 1e-6);
    let poses: std::collections::HashMap<String, kitchen_sim::math::Iso> = sim.robot_link_poses().into_iter().collect();
    let near = |a: DVec3, b: DVec3| (a - b).length() < 1e-5;
    assert!(near(poses["base_x_link"].translation, DVec3::new(x, 0.0, 0.0)), "{:?}", poses["base_x_link"]);
    assert!(near(poses["base_y_link"].translation, DVec3::new(x, y, 0.0)), "{:?}", poses["base_y_link"]);
    let chassis = poses[kitchen_sim::robot::base::BASE_LINK];
    assert!(near(chassis.translation, DVec3::new(x, y, 0.0)), "{chassis:?}");
    assert!((kitchen_sim::math::yaw_of(chassis.rotation) - kitchen_sim::math::wrap_angle(yaw)).abs() < 1e-5);
}

#[test]
fn same_inputs_same_bits() {
    // The simulation alone is deterministic: the same motor commands from the same seed give a bit-identical
    // state; another seed gives another state. (The whole task's determinism is tested in tests/exec.rs.)
    use rand::{Rng, SeedableRng};
    let scene = kitchen();
    let run = |seed: u64| {
        let mut sim = Sim::new(&scene).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let home = scene.spec.robot.home.clone();
        for _ in 0..4 {
            let q: Vec<f64> = home.iter().map(|h| h + rng.random_range(-0.3..0.3)).collect();
            sim.set_arm_targets(&q);
            sim.set_gripper_target(rng.random_range(0.0..0.04));
            sim.step_n(60);
        }
        sim.state_hash()
    };
    let a = run(7);
    assert_eq!(a, run(7), "same seed, same build: bit-identical final state");
    assert_ne!(a, run(8), "a different seed moves differently");
}

#[test]
fn a_stopped_run_still_writes_a_finished_rrd() {
    // The run stops at its simulated time limit (exit 1, the task unfinished); the recording of what happened
    // is complete and reads back with the rerun crate.
    let out = tmp("test", "foundation.rrd");
    let st = bin().args(["--sim-time-limit", "1.5", "--record"]).arg(&out).output().unwrap();
    assert_eq!(
        st.status.code(),
        Some(1),
        "a run that does not reach its goal exits 1: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(text.contains("simulated time limit"), "the reason is given: {text}");
    assert!(text.contains("real-time factor"), "summary printed: {text}");
    let s = kitchen_sim::record::inspect::read_rrd(&out).unwrap();
    assert!(s.has_footer, "the recording is finished");
    assert_eq!(s.application_id.as_deref(), Some("kitchen_sim"));
    for e in [
        "world",
        "world/fixtures/floor",
        "world/fixtures/indigo_countertop",
        "world/drawers/indigo_drawer",
        "world/objects/sugar_box",
        "world/objects/spam_box",
        "plots/joints/position",
        "plots/joints/target",
        "plots/drawer",
        "logs",
    ] {
        assert!(s.has_entity(e), "entity {e} missing; have {:?}", s.entities.keys().collect::<Vec<_>>());
    }
    for link in ["base_link", "panda_link4", "panda_hand", "panda_leftfinger"] {
        assert!(s.has_link(link), "link {link} missing; have {:?}", s.entities.keys().collect::<Vec<_>>());
    }
    assert!(s.timelines.contains("sim_time") && s.timelines.contains("step"), "timelines {:?}", s.timelines);
    let (t0, t1) = s.sim_time.unwrap();
    assert!(t0 <= 1e-9 && (t1 - 1.5).abs() < 0.05, "sim_time spans the run: {t0}..{t1}");
    assert!(s.blueprint_messages > 0, "a default blueprint is embedded");
}

fn write_scene_variant(name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("scenes/kitchen/scene.toml")).unwrap();
    let text = edit(text).replace("../../assets/", &format!("{}/assets/", root().display()));
    let p = tmp("test", name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn malformed_scene_exits_nonzero_naming_the_field() {
    type Edit = Box<dyn Fn(String) -> String>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        ("neg_mass.toml", Box::new(|t: String| t.replace("mass = 0.514", "mass = -0.514")), "object[sugar_box].mass"),
        ("nan.toml", Box::new(|t: String| t.replace("mass = 0.37", "mass = nan")), "object[spam_box].mass"),
        (
            "typo.toml",
            Box::new(|t: String| {
                t.replace("friction = 0.9\npose = { xyz = [-0.2", "fricton = 0.9\npose = { xyz = [-0.2")
            }),
            "fricton",
        ),
        ("syntax.toml", Box::new(|t: String| t.replace("name = \"floor\"", "name = \"floor")), "line"),
        (
            "limits.toml",
            Box::new(|t: String| t.replace("limits = [0.0, 0.4]", "limits = [0.4, 0.0]")),
            "drawer[indigo_drawer].limits",
        ),
        (
            "place.toml",
            Box::new(|t: String| t.replace("on = \"back_right_burner\"", "on = \"no_such_burner\"")),
            "place[burner].on",
        ),
        ("home.toml", Box::new(|t: String| t.replace("home = [0.0, -1.7", "home = [9.0, -1.7")), "robot.home"),
    ];
    for (file, edit, needle) in cases {
        let p = write_scene_variant(file, edit);
        let st = bin().args(["--sim-time-limit", "0.1", "--scene"]).arg(&p).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success(), "{file}: must fail");
        assert_eq!(st.status.code(), Some(2), "{file}: input errors exit with 2");
        assert!(err.contains(needle), "{file}: message names {needle:?}: {err}");
        assert!(
            err.contains(p.file_name().unwrap().to_str().unwrap()) || file == "home.toml",
            "{file}: message names the file: {err}"
        );
        assert!(!err.contains("panicked"), "{file}: no panic: {err}");
    }
    let st = bin().args(["--scene", "/nonexistent/scene.toml"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("/nonexistent/scene.toml"));
    let _ = Path::new("");
}

#[test]
fn the_builtin_kitchen_runs_from_any_folder_and_exports() {
    // An empty folder, no --scene: the built-in kitchen (written once to the cache folder) is used.
    let dir = tmp("foundation", "empty-folder");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cache = tmp("foundation", "cache");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_kitchen-sim"))
            .args(args)
            .current_dir(&dir)
            .env("XDG_CACHE_HOME", &cache)
            .output()
            .unwrap()
    };
    let st = run(&["--record", "run.rrd", "--sim-time-limit", "3"]);
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("using the built-in kitchen"), "{err}");
    assert!(dir.join("run.rrd").exists(), "{err}");
    assert!(String::from_utf8_lossy(&st.stdout).contains("plan: 12 actions"));
    // Exported, the files run as a scene of their own; a second export writes nothing.
    let st = run(&["scenes", "export", "mine"]);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let scene = kitchen_sim::scene::Scene::load(dir.join("mine/scenes/kitchen/scene.toml")).unwrap();
    assert_eq!(scene.spec.name, "kitchen");
    let before = std::fs::read(dir.join("mine/scenes/kitchen/domain.pddl")).unwrap();
    let st = run(&["scenes", "export", "mine"]);
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("exists already"));
    assert_eq!(std::fs::read(dir.join("mine/scenes/kitchen/domain.pddl")).unwrap(), before);
    // The built-in files are the repository's.
    for (p, text) in kitchen_sim::scene::builtin::FILES {
        assert_eq!(std::fs::read_to_string(root().join(p)).unwrap(), *text, "{p}");
    }
}

#[test]
fn the_step_profile_counts_every_step_and_its_stages_add_up_without_changing_the_physics() {
    let scene = kitchen();
    let mut plain = Sim::new(&scene).unwrap();
    let mut profiled = Sim::new(&scene).unwrap();
    profiled.set_profiling(true);
    plain.step_n(120);
    profiled.step_n(120);
    let p = profiled.profile().expect("profiling is on").clone();
    assert_eq!(p.steps, 120);
    // The counters are wired: rapier's step and its solver took some time, and the stages are parts of it.
    assert!(p.rapier > 0.0 && p.solver_assembly > 0.0, "{p:?}");
    let parts = p.user_changes
        + p.broad_phase
        + p.narrow_phase
        + p.collision_other
        + p.islands
        + p.solver_assembly
        + p.solver_resolution
        + p.solver_other
        + p.ccd
        + p.rapier_other;
    assert!(parts <= p.rapier * 1.0001 + 1e-9, "parts {parts} > total {}", p.rapier);
    assert!(p.contact_pairs > 0, "the boxes rest on their supports");
    // Clocks only: the same bits as without profiling.
    assert_eq!(plain.state_hash(), profiled.state_hash());
    profiled.set_profiling(false);
    assert!(profiled.profile().is_none());
}

/// `bench sim`'s floor: with contacts off, nothing touches (the boxes resting on their supports no longer do),
/// the boxes stay where they were instead of falling, and the motors still drive the arm.
#[test]
fn the_floor_switches_off_every_contact_keeps_the_boxes_put_and_the_motors_on() {
    let scene = kitchen();
    let mut sim = Sim::new(&scene).unwrap();
    assert_eq!(sim.robot_multibody_size(), (10, 12), "base (x, y and yaw on one link), 7 arm joints, 2 fingers");
    sim.step_n(10);
    assert!(!sim.contacts().is_empty(), "the boxes rest on their supports");
    sim.switch_off_contacts();
    let boxes: Vec<_> = sim.object_names().iter().map(|n| (n.clone(), sim.body_pose(n).unwrap())).collect();
    let mut q = sim.arm_positions();
    q[0] += 0.3;
    sim.set_arm_targets(&q);
    sim.step_n(480);
    assert!(sim.contacts().is_empty(), "{:?}", sim.contacts());
    for (n, before) in &boxes {
        let after = sim.body_pose(n).unwrap();
        assert!((after.translation - before.translation).length() < 1e-9, "{n} moved");
    }
    assert!((sim.arm_positions()[0] - q[0]).abs() < 0.01, "joint 1 at {} for {}", sim.arm_positions()[0], q[0]);
    sim.check_stable().unwrap();
}

/// `bench sim --json` carries the floor and the bare chains beside the runs: the robot multibody's size, and a
/// time for each of the three chains (no time is compared with anything here).
#[test]
fn bench_sim_reports_the_floor_and_the_bare_chains() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kitchen-sim"))
        .args(["bench", "sim", "--steps", "40", "--runs", "1", "--json"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["floor"]["robot_links"], 10);
    assert_eq!(j["floor"]["robot_dofs"], 12);
    assert!(j["floor"]["us_per_step"].as_f64().unwrap() > 0.0);
    let chains = j["bare_chains"].as_array().unwrap();
    let links: Vec<u64> = chains.iter().map(|c| c["links"].as_u64().unwrap()).collect();
    assert_eq!(links, [7, 9, 9]);
    assert!(chains.iter().all(|c| c["us_per_step"].as_f64().unwrap() > 0.0), "{chains:?}");
}

/// The program headers' types of a 64-bit little-endian ELF file (`None` for anything else).
fn elf_segment_types(path: &Path) -> Option<Vec<u32>> {
    let b = std::fs::read(path).ok()?;
    if b.len() < 64 || &b[..4] != b"\x7fELF" || b[4] != 2 || b[5] != 1 {
        return None;
    }
    let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
    let phoff = u64::from_le_bytes(b[32..40].try_into().ok()?) as usize;
    let (phentsize, phnum) = (u16_at(54), u16_at(56));
    (0..phnum)
        .map(|i| {
            let o = phoff + i * phentsize;
            Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?))
        })
        .collect()
}

#[test]
fn the_binary_starts_without_the_dynamic_loader_where_glibc_static_libraries_are_installed() {
    // scripts/rustc-static-bin.sh links the binary statically when the C compiler finds glibc's libc.a.
    if !cfg!(all(target_os = "linux", target_env = "gnu")) {
        return;
    }
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let found = std::process::Command::new(cc)
        .arg("-print-file-name=libc.a")
        .output()
        .ok()
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
        .filter(|p| p.is_absolute() && p.is_file());
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_kitchen-sim"));
    let types = elf_segment_types(&exe).expect("the binary is a 64-bit little-endian ELF file");
    const PT_DYNAMIC: u32 = 2;
    const PT_INTERP: u32 = 3;
    let dynamic = types.contains(&PT_INTERP) || types.contains(&PT_DYNAMIC);
    match found {
        Some(libc_a) => assert!(
            !dynamic,
            "{} is linked dynamically although {} is installed: the workspace's rustc wrapper (.cargo/config.toml) \
             did not link it statically",
            exe.display(),
            libc_a.display()
        ),
        None => assert!(dynamic, "without glibc's static libraries the binary is linked dynamically"),
    }
    let out = bin().arg("--version").output().unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).starts_with("kitchen-sim "));
}

#[test]
fn the_base_motors_drive_x_y_and_yaw_and_its_frames_follow() {
    // x, y and yaw are three free axes of one multibody joint: each motor must move its own coordinate.
    let scene = kitchen();
    let mut sim = Sim::new(&scene).unwrap();
    let [x0, y0, yaw0] = sim.base_pose();
    let goal = [x0 - 0.15, y0 + 0.1, yaw0 + 0.4];
    sim.set_base_target(goal, [0.0; 3]);
    sim.step_n((3.0 / sim.dt()) as usize);
    let [x, y, yaw] = sim.base_pose();
    assert!((x - goal[0]).abs() < 5e-3 && (y - goal[1]).abs() < 5e-3, "base at ({x}, {y}), goal {goal:?}");
    assert!((yaw - goal[2]).abs() < 1e-2, "yaw {yaw}, goal {}", goal[2]);
    let poses: std::collections::HashMap<String, kitchen_sim::math::Iso> = sim.robot_link_poses().into_iter().collect();
    let chassis = poses[kitchen_sim::robot::base::BASE_LINK];
    assert!((chassis.translation - DVec3::new(x, y, 0.0)).length() < 1e-4, "{chassis:?}");
    assert!((kitchen_sim::math::yaw_of(chassis.rotation) - kitchen_sim::math::wrap_angle(yaw)).abs() < 1e-4);
    assert!((poses["base_y_link"].translation - DVec3::new(x, y, 0.0)).length() < 1e-5);
    assert!((poses["base_x_link"].translation - DVec3::new(x, 0.0, 0.0)).length() < 1e-5);
    // The arm rides on the chassis: its root is the chassis pose times the mount.
    let m = scene.spec.robot.base.mount;
    let mount = chassis.transform_point(DVec3::new(m[0], m[1], m[2]));
    assert!((sim.arm_root_pose().translation - mount).length() < 1e-4, "{:?} vs {mount:?}", sim.arm_root_pose());
}

#[test]
fn joint_limits_switched_on_only_near_them_give_the_same_bits_and_still_stop_the_joint() {
    // The simulation switches a joint's limit on only where it can act (sim::limits). Driven past its limit
    // from either side, a joint must move exactly as with every limit always on, and stop near the limit.
    let scene = kitchen();
    for (joint, upper) in [(3usize, true), (5, false), (0, true), (1, false)] {
        let mut gated = Sim::new(&scene).unwrap();
        let mut always = Sim::new(&scene).unwrap();
        always.keep_joint_limits_on();
        let lim = gated.model().limits().nth(joint).unwrap();
        let (bound, beyond) = if upper { (lim.upper, lim.upper + 0.4) } else { (lim.lower, lim.lower - 0.4) };
        let mut q = gated.arm_positions();
        q[joint] = beyond;
        let qd = vec![0.0; q.len()];
        let mut worst = 0.0f64;
        for k in 0..(3.0 / gated.dt()) as usize {
            for sim in [&mut gated, &mut always] {
                sim.set_arm_trajectory_point(&q, &qd);
                sim.step();
            }
            let (a, b) = (gated.arm_positions(), always.arm_positions());
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "step {k}: {a:?} vs {b:?}");
            let past = if upper { a[joint] - bound } else { bound - a[joint] };
            worst = worst.max(past);
        }
        let end = gated.arm_positions()[joint];
        // Rapier's limits are soft against a motor pulling 0.4 rad past them: the joint overshoots by up to
        // about 0.13 rad on its way in and settles about a centimetre-radian past.
        assert!((end - bound).abs() < 0.03, "joint {} ends at {end}, its limit is {bound}", joint + 1);
        assert!(worst < 0.2, "joint {} went {worst} past its limit {bound}", joint + 1);
        gated.check_stable().unwrap();
    }
}
