//! The hostile suite: the release binary driven as a careless or hostile user would, one test per class of
//! abuse. Every case must end without a panic or an abort, leave every user file as it was, and leave only
//! finished recordings (checked with `inspect`, which checks the .rrd footer exactly and the MCAP summary);
//! peak memory is measured for every run of an accepted scene. Each test prints its class's tally (run with
//! `--nocapture` to see the summary).

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::{bin, root, tmp};

/// Peak memory allowed for a run of any accepted scene.
const MAX_PEAK_KB: u64 = 1 << 20;

struct Case {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    /// Peak resident memory seen while it ran (kB).
    peak_kb: u64,
}

impl Case {
    /// No panic, no abort, no death by signal.
    fn assert_clean(&self, what: &str) {
        assert!(self.code.is_some(), "{what}: killed by a signal\nstderr: {}", self.stderr);
        assert_ne!(self.code, Some(101), "{what}: panicked\nstderr: {}", self.stderr);
        assert!(!self.stderr.contains("panicked"), "{what}: panicked\nstderr: {}", self.stderr);
        assert!(!self.stderr.contains("memory allocation"), "{what}: aborted\nstderr: {}", self.stderr);
    }
}

fn vm_hwm(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()
}

/// Waits for `child`, reading its peak memory while it runs; `signal` is sent after the given delay.
fn finish(mut child: Child, signal: Option<(&str, Duration)>) -> Case {
    let pid = child.id();
    let mut peak = 0;
    let t0 = std::time::Instant::now();
    let mut sent = false;
    let out = loop {
        if let Some(k) = vm_hwm(pid) {
            peak = peak.max(k);
        }
        if let Some((sig, after)) = signal
            && !sent
            && t0.elapsed() >= after
        {
            let _ = Command::new("kill").args([&format!("-{sig}"), &pid.to_string()]).status();
            sent = true;
        }
        match child.try_wait() {
            Ok(Some(_)) => break child.wait_with_output().expect("output"),
            _ => std::thread::sleep(Duration::from_millis(if sent || signal.is_none() { 10 } else { 1 })),
        }
    };
    Case {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        peak_kb: peak,
    }
}

fn run(args: &[&str]) -> Case {
    run_with(args, None)
}

fn run_with(args: &[&str], signal: Option<(&str, Duration)>) -> Case {
    let child = bin().args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn");
    finish(child, signal)
}

fn digest(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_default()
}

/// What `inspect` says of a recording: finished and readable, or not.
fn finished(path: &Path) -> bool {
    let c = run(&["inspect", path.to_str().unwrap()]);
    c.assert_clean("inspect");
    c.code == Some(0) && !c.stdout.contains("PROBLEM")
}

/// Temporary files of ours left in a folder.
fn parts(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".part") || n.ends_with(".run"))
                .collect()
        })
        .unwrap_or_default()
}

fn kitchen() -> String {
    root().join("scenes/kitchen/scene.toml").display().to_string()
}

/// A scene file extending the kitchen with `extra` TOML.
fn scene(group: &str, name: &str, extra: &str) -> PathBuf {
    let p = tmp(group, &format!("{name}.toml"));
    std::fs::write(&p, format!("extends = {:?}\nname = {name:?}\n{extra}", kitchen())).unwrap();
    p
}

fn tally(class: &str, cases: usize) {
    println!("hostile: {class:<34} {cases:>3} cases: 0 panics, 0 aborts, 0 lost or clobbered files");
}

#[test]
fn outputs_never_clobber_inputs_or_each_other() {
    let dir = tmp("hostile-out", "");
    let own_scene = scene("hostile-out", "mine", "");
    let domain = root().join("scenes/kitchen/domain.pddl");
    let problem = root().join("scenes/kitchen/problem.pddl");
    let notes = dir.join("notes.rrd");
    std::fs::write(&notes, "my notes, not a recording").unwrap();
    let a = dir.join("a.rrd").display().to_string();
    let a2 = format!("{}/./a.rrd", dir.display());
    let guarded: Vec<PathBuf> = vec![own_scene.clone(), domain.clone(), problem.clone(), notes.clone()];
    let before: Vec<Vec<u8>> = guarded.iter().map(|p| digest(p)).collect();
    let s = own_scene.to_str().unwrap();
    let cases: Vec<Vec<String>> = vec![
        vec!["--scene", s, "--record", s],
        vec!["--scene", s, "--mcap", domain.to_str().unwrap()],
        vec!["--scene", s, "--record", problem.to_str().unwrap()],
        vec!["--scene", s, "--record", &a, "--mcap", &a],
        vec!["--scene", s, "--record", &a, "--mcap", &a2],
        vec![
            "--scene",
            s,
            "--mcap",
            &format!("{}/x.mcap", dir.display()),
            "--record",
            &format!("{}/x.mcap", dir.display()),
        ],
        vec!["--scene", s, "--record", notes.to_str().unwrap()],
        vec!["--scene", s, "--record", dir.to_str().unwrap()],
        vec!["--scene", s, "--record", "/dev/null"],
        vec!["plan", domain.to_str().unwrap(), problem.to_str().unwrap(), "--plan-file", domain.to_str().unwrap()],
        vec!["plan", domain.to_str().unwrap(), problem.to_str().unwrap(), "--plan-file", problem.to_str().unwrap()],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect();
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let c = run(&args);
        c.assert_clean(&args.join(" "));
        assert_eq!(c.code, Some(2), "{args:?} must be refused\nstdout {}\nstderr {}", c.stdout, c.stderr);
        assert!(c.stderr.contains("output"), "{args:?}: the error names the output: {}", c.stderr);
        for (p, b) in guarded.iter().zip(&before) {
            assert_eq!(&digest(p), b, "{args:?} changed {}", p.display());
        }
        assert!(!Path::new(&a).exists(), "{args:?}: nothing is written when refused");
    }
    // A refused second output leaves an earlier recording of the same run untouched.
    let prev = dir.join("prev.rrd");
    let ok = run(&["--scene", s, "--record", prev.to_str().unwrap()]);
    ok.assert_clean("first run");
    let prev_bytes = digest(&prev);
    let c = run(&["--scene", s, "--record", prev.to_str().unwrap(), "--mcap", "/proc/nope/b.mcap"]);
    c.assert_clean("unwritable second output");
    assert_eq!(c.code, Some(2));
    assert_eq!(digest(&prev), prev_bytes, "the earlier recording is kept");
    assert!(parts(&dir).is_empty(), "no temporary files left: {:?}", parts(&dir));
    tally("outputs against inputs", cases.len() + 1);
}

#[test]
fn signals_at_any_moment_leave_finished_recordings() {
    let dir = tmp("hostile-sig", "");
    let delays_ms = [1u64, 5, 15, 40, 100, 250, 600, 1500];
    let mut n = 0;
    for (k, ms) in delays_ms.iter().enumerate() {
        for sig in ["INT", "TERM"] {
            let rrd = dir.join(format!("s{k}{sig}.rrd"));
            let mcap = dir.join(format!("s{k}{sig}.mcap"));
            let c = run_with(
                &["--record", rrd.to_str().unwrap(), "--mcap", mcap.to_str().unwrap()],
                Some((sig, Duration::from_millis(*ms))),
            );
            n += 1;
            // Before main installs its handler a signal may end the process by default: nothing is written.
            if c.code.is_none() {
                assert!(!rrd.exists() && !mcap.exists(), "{sig} at {ms} ms killed the run after it wrote");
                continue;
            }
            c.assert_clean(&format!("{sig} at {ms} ms"));
            assert!(matches!(c.code, Some(0) | Some(1)), "{sig} at {ms} ms: exit {:?}: {}", c.code, c.stderr);
            for p in [&rrd, &mcap] {
                assert!(p.exists(), "{sig} at {ms} ms left no {}", p.display());
                assert!(finished(p), "{sig} at {ms} ms left an unfinished {}", p.display());
            }
            assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
        }
    }
    // SIGKILL over an existing recording: the old file stays whole; only our temporary file is left.
    let keep = dir.join("keep.rrd");
    run(&["--record", keep.to_str().unwrap()]).assert_clean("first run");
    let old = digest(&keep);
    let c = run_with(&["--record", keep.to_str().unwrap()], Some(("KILL", Duration::from_millis(300))));
    assert!(c.code.is_none() || c.code == Some(0));
    assert_eq!(digest(&keep), old, "SIGKILL must not touch the previous recording");
    for p in parts(&dir) {
        let _ = std::fs::remove_file(dir.join(p));
    }
    tally("signals (INT, TERM at 1 ms..1.5 s; KILL)", n + 1);
}

#[test]
fn concurrent_writers_leave_one_valid_file() {
    let dir = tmp("hostile-conc", "");
    let rrd = dir.join("same.rrd");
    let mcap = dir.join("same.mcap");
    let spawn = || {
        bin()
            .args(["--record", rrd.to_str().unwrap(), "--mcap", mcap.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn")
    };
    let (a, b) = (spawn(), spawn());
    for c in [finish(a, None), finish(b, None)] {
        c.assert_clean("concurrent run");
        assert_eq!(c.code, Some(0), "{}", c.stderr);
    }
    assert!(finished(&rrd) && finished(&mcap), "the file both wrote is one complete recording");
    assert!(parts(&dir).is_empty());
    tally("concurrent writers", 2);
}

#[test]
fn interrupted_bless_writes_nothing() {
    let dir = tmp("hostile-bless", "");
    let src = root().join("tests/scenarios/kitchen.toml");
    let text = std::fs::read_to_string(&src).unwrap();
    // The scenario's scene path is relative to its file: point it at the kitchen.
    // A stale hash: a run that completed would be blessed with a change.
    let fixed: String = text
        .lines()
        .map(|l| if l.starts_with("scene =") { format!("scene = {:?}", kitchen()) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n")
        .replace("d2ad4d872f9e9374", "0000000000000000");
    let mut n = 0;
    for ms in [50u64, 200, 400] {
        let scen = dir.join(format!("k{ms}.toml"));
        std::fs::write(&scen, &fixed).unwrap();
        let before = digest(&scen);
        let out = dir.join(format!("out{ms}"));
        let c = run_with(
            &["regress", scen.to_str().unwrap(), "--bless", "--out", out.to_str().unwrap()],
            Some(("INT", Duration::from_millis(ms))),
        );
        n += 1;
        c.assert_clean("interrupted bless");
        if c.stdout.contains("interrupted") {
            assert_eq!(digest(&scen), before, "an interrupted run is never blessed:\n{}", c.stdout);
            assert!(c.stdout.contains("not written"), "bless says what it did not write:\n{}", c.stdout);
            assert_ne!(c.code, Some(0));
        }
        assert!(parts(&out).is_empty(), "regress leaves no staging files: {:?}", parts(&out));
    }
    // A read-only scenario is not rewritten, and the summary says so.
    let ro = dir.join("ro.toml");
    std::fs::write(&ro, &fixed).unwrap();
    let mut perm = std::fs::metadata(&ro).unwrap().permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(&ro, perm).unwrap();
    let before = digest(&ro);
    let c = run(&["regress", ro.to_str().unwrap(), "--bless", "--out", dir.join("o").to_str().unwrap()]);
    c.assert_clean("read-only bless");
    assert_eq!(digest(&ro), before);
    assert!(c.stdout.contains("read-only") && c.stdout.contains("not written"), "{}", c.stdout);
    // `--out` holding a file of the user's: a passing scenario does not delete it, a failing one does not
    // replace it unless it is a recording.
    let out = dir.join("userout");
    std::fs::create_dir_all(&out).unwrap();
    let mine = out.join("k50.rrd");
    std::fs::write(&mine, "mine").unwrap();
    let c = run(&["regress", dir.join("k50.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    c.assert_clean("regress with a user file in --out");
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "mine");
    tally("regress --bless and --out", n + 2);
}

#[test]
fn scenario_folders_take_only_regular_toml_files() {
    let dir = tmp("hostile-folder", "scen");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(".#lock.toml"), "not toml at all").unwrap();
    std::fs::write(dir.join("notes.txt"), "x").unwrap();
    let fifo = dir.join("pipe.toml");
    let made = Command::new("mkfifo").arg(&fifo).status().map(|s| s.success()).unwrap_or(false);
    std::fs::write(
        dir.join("UPPER.TOML"),
        format!("scene = {:?}\nseed = 0\n[expect]\nerror = \"x\"\n", root().join("tests/nope.toml").display()),
    )
    .unwrap();
    let c = run(&["regress", dir.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    c.assert_clean("odd scenario folder");
    assert!(c.stdout.contains("UPPER"), "*.TOML is a scenario: {}", c.stdout);
    assert!(c.stderr.contains(".#lock.toml"), "skipped files are named: {}", c.stderr);
    if made {
        assert!(c.stderr.contains("pipe.toml") && c.stderr.contains("not a regular file"), "{}", c.stderr);
    }
    tally("scenario folders", 1);
}

#[test]
fn huge_values_and_tiny_speeds_are_bounded() {
    let g = "hostile-huge";
    let mut cases = 0;
    // Refused up front, with the field named.
    for (name, extra, field) in [
        ("far", "[[object]]\nname = \"sugar_box\"\npose = { xyz = [900.0, 900.0, 0.05] }\n", "workspace"),
        ("start", "[robot.base]\nstart = [1e300, 0.0, 0.0]\n", "robot.base.start"),
        ("gravity", "[sim]\ngravity = [0.0, 0.0, -1e300]\n", "sim.gravity"),
        ("mass", "[[object]]\nname = \"spam_box\"\nmass = 1e300\n", "mass"),
    ] {
        let s = scene(g, name, extra);
        let c = run(&["--scene", s.to_str().unwrap()]);
        cases += 1;
        c.assert_clean(name);
        assert_eq!(c.code, Some(2), "{name}: {}", c.stderr);
        assert!(c.stderr.contains(field), "{name}: the error names {field}: {}", c.stderr);
    }
    for args in [
        vec!["--sim-time-limit", "1e300"],
        vec!["--shift", "1000"],
        vec!["--record-rate", "1e12"],
        vec!["plan", "scenes/kitchen/domain.pddl", "scenes/kitchen/problem.pddl", "--timeout", "1e20"],
    ] {
        let c = run(&args);
        cases += 1;
        c.assert_clean(&args.join(" "));
        assert_eq!(c.code, Some(2), "{args:?}");
    }
    // Accepted but slow: bounded by the sim time limit, in time and memory.
    let slow = scene(g, "slow", "[robot.base]\nmax_speed = 1e-6\n");
    let c = run(&["--scene", slow.to_str().unwrap(), "--sim-time-limit", "30"]);
    cases += 1;
    c.assert_clean("slow base");
    assert_eq!(c.code, Some(1), "{}", c.stdout);
    assert!(c.stdout.contains("time limit"), "{}", c.stdout);
    assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
    // A URDF joint at 1e-9 rad/s.
    let urdf = std::fs::read_to_string(root().join("assets/franka_panda/panda.urdf")).unwrap();
    let i = urdf.find("name=\"panda_joint4\"").unwrap();
    let v = i + urdf[i..].find("velocity=\"").unwrap() + "velocity=\"".len();
    let e = v + urdf[v..].find('"').unwrap();
    let slow_urdf = tmp(g, "slow.urdf");
    std::fs::write(&slow_urdf, format!("{}1e-9{}", &urdf[..v], &urdf[e..])).unwrap();
    let s = scene(g, "slowjoint", &format!("[robot]\nurdf = {:?}\n", slow_urdf.display()));
    let c = run(&["--scene", s.to_str().unwrap(), "--sim-time-limit", "30"]);
    cases += 1;
    c.assert_clean("slow joint");
    assert!(matches!(c.code, Some(1) | Some(2)), "{}", c.stdout);
    assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
    // Grounding too large: a limit (exit 4), reached within the time limit.
    let d = tmp(g, "wide-d.pddl");
    let p = tmp(g, "wide-p.pddl");
    std::fs::write(
        &d,
        "(define (domain wide) (:predicates (p ?a ?b ?c ?d) (q))\n (:action a :parameters (?a ?b ?c ?d) :precondition (q) :effect (p ?a ?b ?c ?d)))",
    )
    .unwrap();
    let objs: Vec<String> = (0..120).map(|i| format!("o{i}")).collect();
    std::fs::write(
        &p,
        format!(
            "(define (problem w) (:domain wide) (:objects {}) (:init (q)) (:goal (p o1 o2 o3 o4)))",
            objs.join(" ")
        ),
    )
    .unwrap();
    let c = run(&["plan", d.to_str().unwrap(), p.to_str().unwrap(), "--timeout", "2"]);
    cases += 1;
    c.assert_clean("grounding limit");
    assert_eq!(c.code, Some(4), "limits exit 4: {}{}", c.stdout, c.stderr);
    assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
    tally("huge values, tiny speeds, limits", cases);
}

#[test]
fn a_continuous_joint_is_supported() {
    let urdf = std::fs::read_to_string(root().join("assets/franka_panda/panda.urdf")).unwrap();
    let i = urdf.find("<joint name=\"panda_joint1\" type=\"revolute\"").expect("joint 1");
    let cont = format!(
        "{}<joint name=\"panda_joint1\" type=\"continuous\"{}",
        &urdf[..i],
        &urdf[i + "<joint name=\"panda_joint1\" type=\"revolute\"".len()..]
    );
    // The meshes and relative paths stay valid beside the original.
    let p = root().join("assets/franka_panda").join(format!(".continuous-{}.urdf", std::process::id()));
    std::fs::write(&p, cont).unwrap();
    let s = scene("hostile-cont", "cont", &format!("[robot]\nurdf = {:?}\n", p.display()));
    let c = run(&["--scene", s.to_str().unwrap()]);
    let _ = std::fs::remove_file(&p);
    c.assert_clean("continuous joint");
    assert_eq!(c.code, Some(0), "the task succeeds with a continuous joint 1:\n{}", c.stdout);
    assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
    tally("continuous joint", 1);
}

#[test]
fn closed_pipes_and_full_disks_end_cleanly() {
    let exe = env!("CARGO_BIN_EXE_kitchen-sim");
    let scen = tmp("hostile-pipe", "k.toml");
    let text = std::fs::read_to_string(root().join("tests/scenarios/kitchen.toml")).unwrap();
    let fixed: Vec<String> = text
        .lines()
        .map(|l| if l.starts_with("scene =") { format!("scene = {:?}", kitchen()) } else { l.to_string() })
        .collect();
    std::fs::write(&scen, fixed.join("\n")).unwrap();
    let out = tmp("hostile-pipe", "o");
    let rec = tmp("hostile-pipe", "r.rrd");
    run(&["--record", rec.to_str().unwrap(), "--sim-time-limit", "3"]).assert_clean("recording");
    let commands = [
        String::new(),
        "plan scenes/kitchen/domain.pddl scenes/kitchen/problem.pddl".into(),
        "plan --json scenes/kitchen/domain.pddl scenes/kitchen/problem.pddl".into(),
        format!("inspect {}", rec.display()),
        "sweep --runs 2 --jobs 1".into(),
        format!("regress {} --out {}", scen.display(), out.display()),
    ];
    let mut n = 0;
    for args in &commands {
        let sh = format!("{exe} {args} | head -c 10 >/dev/null; echo \"status=${{PIPESTATUS[0]}}\"");
        let o = Command::new("bash").arg("-c").arg(&sh).current_dir(root()).output().expect("bash");
        let text = String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        n += 1;
        assert!(!text.contains("panicked"), "`{args} | head`: {text}");
        let status: i32 = text.rsplit("status=").next().and_then(|s| s.trim().parse().ok()).unwrap_or(-1);
        assert!(matches!(status, 0 | 1), "`{args} | head` exits quietly: status {status}: {text}");
        let full = Command::new("bash")
            .arg("-c")
            .arg(format!("{exe} {args} >/dev/full"))
            .current_dir(root())
            .output()
            .expect("bash");
        n += 1;
        let err = String::from_utf8_lossy(&full.stderr);
        assert!(!err.contains("panicked"), "`{args} >/dev/full`: {err}");
        assert_eq!(full.status.code(), Some(2), "`{args} > /dev/full` is an error: {err}");
        assert!(err.contains("No space left"), "names the cause: {err}");
    }
    tally("closed pipes, /dev/full", n);
}

#[test]
fn corrupted_and_huge_recordings_are_refused_cleanly() {
    let dir = tmp("hostile-corrupt", "");
    let rrd = dir.join("good.rrd");
    let mcap = dir.join("good.mcap");
    let c = run(&["--record", rrd.to_str().unwrap(), "--mcap", mcap.to_str().unwrap(), "--sim-time-limit", "8"]);
    c.assert_clean("recording");
    let mut n = 0;
    for good in [&rrd, &mcap] {
        let bytes = std::fs::read(good).unwrap();
        let ext = good.extension().unwrap().to_str().unwrap();
        let bad = dir.join(format!("bad.{ext}"));
        // Cut short: never called complete.
        for cut in [1usize, 7, 16, 31, 32, 33, 100, 4096, bytes.len() / 2, bytes.len() - 9] {
            std::fs::write(&bad, &bytes[..bytes.len() - cut]).unwrap();
            n += 1;
            assert!(!finished(&bad), "{ext} cut {cut} bytes short is not complete");
        }
        // Bit flips at deterministic positions: any answer but a crash or a hang.
        let mut x: u64 = 0x9e3779b97f4a7c15;
        for _ in 0..40 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mut b = bytes.clone();
            let at = (x as usize) % b.len();
            b[at] ^= 1 << (x % 8);
            std::fs::write(&bad, &b).unwrap();
            let c = run(&["inspect", bad.to_str().unwrap()]);
            n += 1;
            c.assert_clean(&format!("{ext} with bit {} of byte {at} flipped", x % 8));
            assert!(c.peak_kb < MAX_PEAK_KB, "peak memory {} kB", c.peak_kb);
        }
    }
    // A message length with a high bit flipped (terabytes): the decoder would allocate it; it must be read as a
    // file cut short there.
    let bytes = std::fs::read(&rrd).unwrap();
    let mut heads = Vec::new();
    let mut pos = 12usize;
    while pos + 16 <= bytes.len() && &bytes[pos..pos + 4] != b"RRF2" {
        heads.push(pos);
        pos += 16 + u64::from_le_bytes(bytes[pos + 8..pos + 16].try_into().unwrap()) as usize;
    }
    assert!(heads.len() > 10, "{} messages", heads.len());
    let bad = dir.join("bad-length.rrd");
    for k in [0, 1, heads.len() / 2, heads.len() - 1] {
        let mut b = bytes.clone();
        b[heads[k] + 8 + 5] ^= 1 << 5;
        std::fs::write(&bad, &b).unwrap();
        let c = run(&["inspect", bad.to_str().unwrap()]);
        n += 1;
        c.assert_clean(&format!("rrd with the length of message {k} made huge"));
        assert_eq!(c.code, Some(1), "not complete: {}{}", c.stdout, c.stderr);
    }
    // Huge and endless inputs: refused without holding them.
    let huge = dir.join("huge.mcap");
    {
        let mut f = std::fs::File::create(&huge).unwrap();
        f.write_all(b"\x89MCAP0\r\n").unwrap();
        f.set_len(3 << 30).unwrap();
    }
    for p in [huge.to_str().unwrap(), "/dev/zero"] {
        let c = run(&["inspect", p]);
        n += 1;
        c.assert_clean(p);
        assert!(matches!(c.code, Some(1) | Some(2)), "{p} is not a complete recording: {}{}", c.stdout, c.stderr);
        assert!(c.peak_kb < 200 << 10, "{p}: peak memory {} kB", c.peak_kb);
    }
    let _ = std::fs::remove_file(&huge);
    tally("corrupted and huge recordings", n);
}

#[test]
fn misleading_inputs_get_clear_answers() {
    let g = "hostile-mislead";
    let domain = root().join("scenes/kitchen/domain.pddl");
    let problem = std::fs::read_to_string(root().join("scenes/kitchen/problem.pddl")).unwrap();
    let mut n = 0;
    // A type error in :init is bad input with its line, not "unsolvable".
    let p = tmp(g, "typo.pddl");
    std::fs::write(&p, problem.replace("(hand-empty franka)", "(hand-empty sugar_box)")).unwrap();
    let c = run(&["plan", domain.to_str().unwrap(), p.to_str().unwrap()]);
    n += 1;
    c.assert_clean("type error");
    assert_eq!(c.code, Some(2), "{}", c.stderr);
    assert!(c.stderr.contains("typo.pddl:") && c.stderr.contains("hand-empty"), "{}", c.stderr);
    // A byte-order mark is accepted.
    let bom = tmp(g, "bom.pddl");
    std::fs::write(&bom, format!("\u{feff}{problem}")).unwrap();
    let c = run(&["plan", domain.to_str().unwrap(), bom.to_str().unwrap()]);
    n += 1;
    c.assert_clean("BOM");
    assert_eq!(c.code, Some(0), "{}", c.stderr);
    // --mcap into a folder that does not exist yet is created, as --record's is.
    let deep = tmp(g, "new/folder/run.mcap");
    let c = run(&["--mcap", deep.to_str().unwrap(), "--sim-time-limit", "3"]);
    n += 1;
    c.assert_clean("mcap in a new folder");
    assert!(finished(&deep), "{}", c.stderr);
    tally("misleading inputs", n);
}

#[test]
fn every_shipped_scene_runs_within_1_gb() {
    let mut n = 0;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root().join("scenes")).unwrap().map(|e| e.unwrap().path()).collect();
    dirs.sort();
    for d in dirs {
        let s = d.join("scene.toml");
        if !s.is_file() {
            continue;
        }
        let rec = tmp("hostile-mem", &format!("{}.rrd", d.file_name().unwrap().to_string_lossy()));
        let c = run(&["--scene", s.to_str().unwrap(), "--record", rec.to_str().unwrap()]);
        n += 1;
        c.assert_clean(&s.display().to_string());
        assert!(c.peak_kb < MAX_PEAK_KB, "{}: peak memory {} kB", s.display(), c.peak_kb);
        println!("hostile: {:<34} peak memory {:>6.1} MB", s.display(), c.peak_kb as f64 / 1024.0);
    }
    tally("peak memory of the shipped scenes", n);
}
