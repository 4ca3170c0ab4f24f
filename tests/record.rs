//! Recordings: a full run's .rrd and .mcap read back completely with the rerun and mcap crates; a run stopped by
//! SIGINT or SIGTERM still leaves both finished; `inspect` reports complete and truncated files.

mod common;
use common::{bin, tmp};

use std::io::{BufRead, BufReader};
use std::process::Stdio;

use foxglove::Decode;
use kitchen_sim::record::inspect::{read_mcap, read_rrd};

const RRD_ENTITIES: &[&str] = &[
    "world/fixtures/indigo_countertop",
    "world/drawers/indigo_drawer",
    "world/objects/sugar_box",
    "world/objects/spam_box",
    "world/robot/world/base_x_link/base_y_link/base_link",
    "world/robot/world/base_x_link/base_y_link/base_link/panda_link0/panda_link1/panda_link2/panda_link3/panda_link4",
    "world/robot/world/base_x_link/base_y_link/base_link/panda_link0/panda_link1/panda_link2/panda_link3/panda_link4/panda_link5/panda_link6/panda_link7/panda_link8/panda_hand",
    "plots/joints/position",
    "plots/joints/target",
    "plots/tracking",
    "plots/velocity",
    "plots/effort",
    "plots/drawer",
    "logs",
    "task/plan",
    "task/state",
    "task/summary",
];

const MCAP_TOPICS: &[&str] =
    &["/tf", "/scene", "/joint_states", "/log", "/task/plan", "/task/action", "/task/summary", "/robot_description"];

#[test]
fn a_full_run_writes_an_rrd_and_an_mcap_that_read_back() {
    let (rrd, mcap) = (tmp("record", "full.rrd"), tmp("record", "full.mcap"));
    let st = bin().arg("--record").arg(&rrd).arg("--mcap").arg(&mcap).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stdout));

    let r = read_rrd(&rrd).unwrap();
    assert!(r.has_footer);
    for e in RRD_ENTITIES {
        assert!(r.has_entity(e), "{e} missing: {:?}", r.entities.keys().collect::<Vec<_>>());
    }
    assert!(!r.entities_under("world/paths").is_empty(), "planned and executed TCP paths are drawn");
    assert!(r.timelines.contains("sim_time") && r.timelines.contains("step"));
    assert!(r.task_text["task/plan"].contains("(close-drawer franka indigo_drawer indigo_drawer_handle)"));
    assert!(r.task_text["task/summary"].contains("SUCCESS"), "{}", r.task_text["task/summary"]);
    assert!(r.blueprint_messages > 0);
    // The default layout sets the 3D view's starting eye, and the carried boxes are marked while held.
    assert!(
        r.blueprint_entities.iter().any(|e| e.starts_with("view/") && e.ends_with("/EyeControls3D")),
        "{:?}",
        r.blueprint_entities
    );
    for b in ["spam_box", "sugar_box"] {
        assert!(r.has_entity(&format!("world/objects/{b}/held")), "{b} is shown as carried");
        assert!(r.has_entity(&format!("world/objects/{b}/held/grasp")), "{b}'s grasp frame is drawn");
    }

    let m = read_mcap(&mcap).unwrap();
    assert!(m.problems().is_empty(), "{:?}", m.problems());
    assert!(m.has_summary && m.monotonic && m.chunks > 0);
    for t in MCAP_TOPICS {
        let c = m.channels.iter().find(|c| c.topic == *t).unwrap_or_else(|| panic!("{t} missing"));
        assert!(c.messages > 0, "{t} is empty");
        assert!(c.schema.is_some(), "{t} has a schema");
    }
    let tf = m.channels.iter().find(|c| c.topic == "/tf").unwrap();
    assert_eq!(tf.schema.as_ref().unwrap(), &("foxglove.FrameTransforms".to_string(), "protobuf".to_string()));
    let rd = m.channels.iter().find(|c| c.topic == "/robot_description").unwrap();
    assert_eq!(rd.schema.as_ref().unwrap().0, "std_msgs/msg/String");
    assert_eq!(m.metadata["outcome"]["success"], "true");
    // The log times span the run, and the transforms tie every URDF link into one tree.
    let (t0, t1) = m.log_time.unwrap();
    assert!(t0 == 0 && t1 as f64 * 1e-9 > 30.0, "{t0}..{t1}");
    let bytes = std::fs::read(&mcap).unwrap();
    let mut children = std::collections::BTreeSet::new();
    let mut urdf = String::new();
    let mut moving = false;
    let mut clouds = std::collections::BTreeMap::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if let Some(frame) = msg.channel.topic.strip_prefix("/points/") {
            // Rerun draws these: x, y, z as f32 and an RGBA colour, in the frame the topic names.
            let pc = foxglove::messages::PointCloud::decode(&msg.data[..]).unwrap();
            assert_eq!(pc.frame_id, frame);
            assert_eq!(pc.point_stride, 16);
            assert_eq!(
                pc.fields.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
                ["x", "y", "z", "red", "green", "blue", "alpha"]
            );
            assert!(!pc.data.is_empty() && pc.data.len() % 16 == 0);
            clouds.insert(frame.to_string(), pc.data.len() / 16);
        }
        if msg.channel.topic == "/tf" && children.is_empty() {
            let tf = foxglove::messages::FrameTransforms::decode(&msg.data[..]).unwrap();
            for t in tf.transforms {
                children.insert(t.child_frame_id);
            }
        }
        if msg.channel.topic == "/joint_states" && msg.log_time > 5_000_000_000 && !moving {
            // Arm joints carry position, velocity and effort; the arm moves and its motors push.
            let js = foxglove::messages::JointStates::decode(&msg.data[..]).unwrap();
            let arm: Vec<_> = js.joints.iter().filter(|j| j.name.starts_with("panda_joint")).collect();
            assert_eq!(arm.len(), 7);
            assert!(arm.iter().all(|j| j.position.is_some() && j.velocity.is_some() && j.effort.is_some()));
            moving = arm.iter().any(|j| j.velocity.unwrap().abs() > 1e-3)
                && arm.iter().any(|j| j.effort.unwrap().abs() > 1e-3);
        }
        if msg.channel.topic == "/robot_description" {
            // CDR: 4-byte encapsulation header, u32 length (with the NUL), the text, NUL.
            let n = u32::from_le_bytes(msg.data[4..8].try_into().unwrap()) as usize;
            urdf = String::from_utf8(msg.data[8..8 + n - 1].to_vec()).unwrap();
        }
    }
    for link in
        ["base_link", "panda_link0", "panda_link7", "panda_hand", "panda_hand_tcp", "sugar_box", "indigo_drawer"]
    {
        assert!(children.contains(link), "/tf has no transform to {link}: {children:?}");
    }
    assert!(moving, "/joint_states shows the arm moving, with efforts");
    for frame in ["world", "panda_link3", "panda_hand", "sugar_box", "indigo_drawer"] {
        assert!(clouds.get(frame).is_some_and(|n| *n > 50), "no point cloud in {frame}: {clouds:?}");
    }
    // The Foxglove layout names only topics the recording has, and joints it publishes.
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::root().join("assets/foxglove/kitchen-sim.json")).unwrap(),
    )
    .unwrap();
    let mut named = Vec::new();
    fn topics(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s)
                if s.starts_with('/')
                    && !s.starts_with("/move_base")
                    && !s.contains("clicked")
                    && !s.contains("initialpose") =>
            {
                out.push(s.clone())
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    if k.starts_with('/') {
                        out.push(k.clone());
                    }
                    topics(x, out);
                }
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| topics(x, out)),
            _ => {}
        }
    }
    topics(&layout["configById"], &mut named);
    assert!(named.len() > 10, "{named:?}");
    for t in &named {
        let topic = t.split(['.', '{']).next().unwrap();
        assert!(m.channels.iter().any(|c| c.topic == topic), "the layout names {topic}, which the MCAP lacks");
        if let Some(j) = t.split("name==\"").nth(1).and_then(|r| r.split('"').next()) {
            assert!(children.contains(&format!("{j}_link")) || urdf.contains(&format!("name=\"{j}\"")), "{j}");
        }
    }
    let robot = urdf_rs::read_from_string(&urdf).expect("the published URDF parses");
    assert!(
        robot.links.iter().all(|l| l.visual.iter().all(|v| !matches!(v.geometry, urdf_rs::Geometry::Capsule { .. })))
    );

    // `inspect` reads both and calls them complete.
    let st = bin().arg("inspect").arg(&rrd).arg(&mcap).output().unwrap();
    let out = String::from_utf8_lossy(&st.stdout);
    assert!(st.status.success(), "{out}");
    assert_eq!(out.matches("complete:").count(), 2, "{out}");
}

#[test]
fn a_run_stopped_by_a_signal_leaves_both_recordings_finished() {
    for (signal, name) in [(libc::SIGINT, "sigint"), (libc::SIGTERM, "sigterm")] {
        let (rrd, mcap) = (tmp("record", &format!("{name}.rrd")), tmp("record", &format!("{name}.mcap")));
        let mut child = bin()
            .arg("--record")
            .arg(&rrd)
            .arg("--mcap")
            .arg(&mcap)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait until the task is under way, then signal.
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        for line in lines.by_ref() {
            if line.unwrap().contains("[2/12]") {
                break;
            }
        }
        unsafe {
            libc::kill(child.id() as libc::pid_t, signal);
        }
        let rest: Vec<String> = lines.map_while(Result::ok).collect();
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(1), "{name}: an interrupted run exits 1");
        let text = rest.join("\n");
        assert!(text.contains("interrupted at t ="), "{name}: the reason is printed: {text}");
        let r = read_rrd(&rrd).unwrap();
        assert!(r.has_footer, "{name}: the .rrd is finished");
        assert!(r.task_text["task/summary"].contains("interrupted"), "{name}");
        let m = read_mcap(&mcap).unwrap();
        assert!(m.problems().is_empty(), "{name}: {:?}", m.problems());
        assert_eq!(m.metadata["outcome"]["success"], "false");
        assert!(m.metadata["outcome"]["reason"].contains("interrupted"));
    }
}

#[test]
fn record_picks_the_sink_by_extension_and_inspect_flags_a_truncated_file() {
    let mcap = tmp("record", "by-ext.mcap");
    let st = bin().args(["--sim-time-limit", "2"]).arg("--record").arg(&mcap).output().unwrap();
    assert_eq!(st.status.code(), Some(1));
    let m = read_mcap(&mcap).unwrap();
    assert!(m.problems().is_empty(), "{:?}", m.problems());
    // Cut the file in half: inspect says what is wrong and exits non-zero, without a panic.
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = tmp("record", "cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let st = bin().arg("inspect").arg(&cut).output().unwrap();
    let all = format!("{}{}", String::from_utf8_lossy(&st.stdout), String::from_utf8_lossy(&st.stderr));
    assert!(!st.status.success(), "{all}");
    assert!(all.contains("cut.mcap") && !all.contains("panicked"), "{all}");
}

#[test]
fn each_run_is_its_own_named_recording() {
    let (a, b) = (tmp("record", "id-a.rrd"), tmp("record", "id-b.rrd"));
    for p in [&a, &b] {
        let st = bin().args(["--sim-time-limit", "2", "--record"]).arg(p).output().unwrap();
        assert!(st.status.code().is_some_and(|c| c <= 1), "{}", String::from_utf8_lossy(&st.stderr));
    }
    let (ra, rb) = (read_rrd(&a).unwrap(), read_rrd(&b).unwrap());
    assert!(ra.recording_id.is_some());
    assert_ne!(ra.recording_id, rb.recording_id, "two runs of one seed are two recordings in the viewer");
    assert_eq!(ra.recording_name.as_deref(), Some("kitchen, rrt-connect, seed 0"));
    assert_eq!(ra.properties.get("run/seed").map(String::as_str), Some("0"));
    assert_eq!(ra.properties.get("run/scene").map(String::as_str), Some("kitchen"));
    // The task's text documents each have their own entity (the viewer shows one document per view).
    for e in ["task/plan", "task/summary"] {
        assert!(ra.has_entity(e), "{e}");
    }
    assert!(!ra.has_entity("task/robot_urdf") && ra.has_entity("robot/urdf"), "the URDF is not a task document");
}
