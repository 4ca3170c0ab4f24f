//! `kitchen-sim bench sim`: steps per second of the full kitchen scene with every arm motor tracking a changing
//! target (a slow sinusoid, as in the reference measurements), without and with recording; median of N fresh
//! runs, printed beside PyBullet's and MuJoCo's figures read from ../shared/bench/physics/README.md; then where a
//! step's time goes, and the floor under it (the same steps with every contact off: rapier's multibodies alone).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use super::stats::median;
use anyhow::Context;
use clap::Args;

use kitchen_sim::record::{Recorder, Sink, mcap_sink::McapSink, rerun_sink::RerunSink};
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

#[derive(Args, Debug)]
pub struct BenchSimArgs {
    #[arg(long, default_value = "scenes/kitchen/scene.toml")]
    scene: PathBuf,
    /// Fresh runs per configuration (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = super::numbers::count(1..=1000))]
    runs: usize,
    /// Steps per run.
    #[arg(long, default_value_t = 9600, value_parser = super::numbers::count(1..=10_000_000))]
    steps: usize,
    /// Reference figures (a markdown table with "engine | scene | dt | steps/s ..." rows).
    #[arg(long, default_value = "../shared/bench/physics/README.md")]
    reference: PathBuf,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

/// Which sinks a benchmark run records to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sinks {
    None,
    Rerun,
    Mcap,
    Both,
}

impl Sinks {
    fn label(self) -> &'static str {
        match self {
            Sinks::None => "rapier, all motors",
            Sinks::Rerun => "  + Rerun 60 Hz",
            Sinks::Mcap => "  + MCAP 60 Hz",
            Sinks::Both => "  + Rerun and MCAP 60 Hz",
        }
    }
    fn key(self) -> &'static str {
        match self {
            Sinks::None => "none",
            Sinks::Rerun => "rerun",
            Sinks::Mcap => "mcap",
            Sinks::Both => "rerun+mcap",
        }
    }
}

/// What one run measured.
struct Run {
    /// Steps per second over the whole run, finishing the recordings included.
    rate: f64,
    /// Steps per second while stepping (recording as it goes), before the files are finished.
    running: f64,
    /// Seconds to finish the files: the last batch, footers and indexes, fsync and rename.
    finish: f64,
    /// Bytes written per sink.
    sizes: Vec<u64>,
    /// The step breakdown, for a profiled run.
    profile: Option<kitchen_sim::sim::profile::StepProfile>,
}

/// One run of `steps` steps recording to `which`.
fn one_run(
    scene: &Scene,
    steps: usize,
    which: Sinks,
    dir: &std::path::Path,
    profile: bool,
    floor: bool,
) -> anyhow::Result<Run> {
    let mut sim = Sim::new(scene)?;
    sim.set_profiling(profile);
    if floor {
        sim.switch_off_contacts();
    }
    let (rrd, mcap) = (dir.join("bench.rrd"), dir.join("bench.mcap"));
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if matches!(which, Sinks::Rerun | Sinks::Both) {
        sinks.push(Box::new(RerunSink::create(
            &rrd,
            &kitchen_sim::record::RunInfo { scene: scene.spec.name.clone(), motion: "bench".into(), seed: 0 },
        )?));
    }
    if matches!(which, Sinks::Mcap | Sinks::Both) {
        sinks.push(Box::new(McapSink::create(&mcap)?));
    }
    let mut rec = Recorder::for_sim(sinks, scene, &sim, 60.0);
    let home = sim.arm_positions();
    let mut q = home.clone();
    let start = Instant::now();
    for i in 0..steps {
        let t = i as f64 * sim.dt();
        for (j, h) in home.iter().enumerate() {
            q[j] = h + 0.2 * (std::f64::consts::TAU * 0.25 * t + j as f64).sin();
        }
        let qd: Vec<f64> = (0..q.len())
            .map(|j| 0.2 * std::f64::consts::TAU * 0.25 * (std::f64::consts::TAU * 0.25 * t + j as f64).cos())
            .collect();
        sim.set_arm_trajectory_point(&q, &qd);
        sim.step();
        rec.sample(&sim, false);
    }
    let looped = start.elapsed().as_secs_f64();
    let paths = rec.paths();
    rec.finish(&kitchen_sim::record::Outcome { success: true, reason: "benchmark".into(), summary: vec![] })?;
    let secs = start.elapsed().as_secs_f64();
    sim.check_stable()?;
    let sizes = paths.iter().map(|p| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)).collect();
    Ok(Run {
        rate: steps as f64 / secs,
        running: steps as f64 / looped,
        finish: secs - looped,
        sizes,
        profile: sim.profile().cloned(),
    })
}

/// A bare rapier multibody chain, as `bench sim` measures it beside the floor: `links` revolute links in a line
/// (1 kg capsules, axes alternating between z and y, a force-based position motor on every joint tracking a
/// slow sinusoid), on the world or on a planar base (x, y and yaw on one link, as the robot's), with every
/// contact off. What rapier's multibody costs per step for chains of these sizes, whatever their masses.
struct Chain {
    label: &'static str,
    links: usize,
    base: bool,
}

/// The chains measured: a fixed-base arm, a fixed-base Panda with its fingers (MuJoCo's model in the
/// reference rows), and a mobile base under the same nine links (the robot's size).
const CHAINS: [Chain; 3] = [
    Chain { label: "7 links, 7 dofs: a fixed-base arm", links: 7, base: false },
    Chain { label: "9 links, 9 dofs: a fixed-base Panda with fingers", links: 9, base: false },
    Chain { label: "base + 9 links, 12 dofs: the robot's size", links: 9, base: true },
];

/// Microseconds per step of `c` over `steps` steps.
fn chain_us(c: &Chain, steps: usize, dt: f64) -> f64 {
    use rapier3d::prelude::*;
    let mut w = PhysicsWorld::default();
    w.integration_parameters.dt = dt as f32;
    w.integration_parameters.num_solver_iterations = 1;
    let mut parent = w.bodies.insert(RigidBodyBuilder::fixed());
    let none = InteractionGroups::none();
    if c.base {
        let b = w.bodies.insert(RigidBodyBuilder::dynamic().gravity_scale(0.0).can_sleep(false));
        w.colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.25, 0.22, 0.25).mass(30.0).collision_groups(none),
            b,
            &mut w.bodies,
        );
        let j = GenericJointBuilder::new(JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y)
            .contacts_enabled(false)
            .build();
        w.multibody_joints.insert(parent, b, j, true);
        parent = b;
    }
    let mut joints = Vec::new();
    for i in 0..c.links {
        let at = Vector::new(0.0, 0.0, 0.1 * (i + 1) as f32);
        let b = w.bodies.insert(RigidBodyBuilder::dynamic().gravity_scale(0.0).can_sleep(false).translation(at));
        w.colliders.insert_with_parent(
            ColliderBuilder::capsule_z(0.04, 0.05).mass(1.0).collision_groups(none),
            b,
            &mut w.bodies,
        );
        let axis = if i % 2 == 0 { Vector::Z } else { Vector::Y };
        let j = RevoluteJointBuilder::new(axis)
            .local_anchor1(Vector::new(0.0, 0.0, 0.1))
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, 200.0, 20.0)
            .contacts_enabled(false)
            .build();
        joints.extend(w.multibody_joints.insert(parent, b, j, true));
        parent = b;
    }
    let start = Instant::now();
    for k in 0..steps {
        let t = k as f64 * dt;
        for (i, h) in joints.iter().enumerate() {
            if let Some((mb, link)) = w.multibody_joints.get_mut(*h)
                && let Some(l) = mb.link_mut(link)
            {
                let target = 0.2 * (std::f64::consts::TAU * 0.25 * t + i as f64).sin();
                l.joint.data.set_motor_position(JointAxis::AngX, target as f32, 200.0, 20.0);
            }
        }
        w.step();
    }
    start.elapsed().as_secs_f64() * 1e6 / steps as f64
}

/// Reference rows: (engine, scene, steps/s).
fn references(path: &std::path::Path) -> Vec<(String, String, String, f64)> {
    let Ok(text) = std::fs::read_to_string(path) else { return Vec::new() };
    text.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(|c| c.trim()).collect();
            if cells.len() < 6 || !(cells[1].starts_with("PyBullet") || cells[1].starts_with("MuJoCo")) {
                return None;
            }
            let rate: f64 = cells[4].split_whitespace().next()?.replace(',', "").parse().ok()?;
            Some((cells[1].to_string(), cells[2].to_string(), cells[3].to_string(), rate))
        })
        .collect()
}

pub fn run(a: &BenchSimArgs) -> anyhow::Result<ExitCode> {
    let scene = Scene::load(&a.scene).with_context(|| format!("loading {}", a.scene.display()))?;
    let dir = std::env::temp_dir().join(format!("kitchen-sim-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let runs = a.runs.max(1);
    let configs = [Sinks::None, Sinks::Rerun, Sinks::Mcap, Sinks::Both];
    let mut rates: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    let mut running: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    let mut finish: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    let mut sizes: Vec<Vec<u64>> = vec![Vec::new(); configs.len()];
    // The floor: the same steps with every contact off and the objects fixed (rapier's multibodies and motors).
    let mut floor = Vec::new();
    let mut chains: Vec<Vec<f64>> = vec![Vec::new(); CHAINS.len()];
    // Interleaved, so that a noisy neighbour hits every configuration alike; overheads are the median of each
    // round's ratio to the same round's run without recording.
    for _ in 0..runs {
        for (k, c) in configs.iter().enumerate() {
            let r = one_run(&scene, a.steps, *c, &dir, false, false)?;
            rates[k].push(r.rate);
            running[k].push(r.running);
            finish[k].push(r.finish);
            sizes[k] = r.sizes;
        }
        floor.push(one_run(&scene, a.steps, Sinks::None, &dir, false, true)?.rate);
        for (c, v) in CHAINS.iter().zip(chains.iter_mut()) {
            v.push(chain_us(c, a.steps, scene.spec.sim.dt));
        }
    }
    // One more run without recording, profiled (the clocks cost a little, so it is not one of the timed runs).
    let profile = one_run(&scene, a.steps, Sinks::None, &dir, true, false)?.profile.unwrap_or_default();
    let paired =
        |v: &[Vec<f64>], k: usize| median(v[0].iter().zip(&v[k]).map(|(b, x)| b / x - 1.0).collect::<Vec<f64>>());
    let _ = std::fs::remove_dir_all(&dir);
    let probe = Sim::new(&scene)?;
    let (dt, (links, dofs)) = (probe.dt(), probe.robot_multibody_size());
    let floor_rate = median(floor.clone());
    let medians: Vec<f64> = rates.iter().map(|r| median(r.clone())).collect();
    let mp = medians[0];
    let minutes = a.steps as f64 * dt / 60.0;
    let refs = references(&a.reference);
    if a.json {
        let j = serde_json::json!({
            "scene": scene.spec.name, "dt": dt, "steps_per_run": a.steps, "runs": runs,
            "steps_per_s": {"median": mp, "all": rates[0]},
            "us_per_step": 1e6 / mp, "real_time_factor": mp * dt,
            "recording": configs.iter().enumerate().skip(1).map(|(k, c)| serde_json::json!({
                "sinks": c.key(), "steps_per_s": {"median": medians[k], "all": rates[k]},
                "overhead": paired(&rates, k), "overhead_while_running": paired(&running, k),
                "finish_s": {"median": median(finish[k].clone()), "all": finish[k]}, "bytes": sizes[k],
                "bytes_per_sim_minute": sizes[k].iter().map(|b| *b as f64 / minutes).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "step_breakdown_us": profile.per_step_us().into_iter().map(|(k, v)| serde_json::json!({"stage": k, "us_per_step": v})).collect::<Vec<_>>(),
            "floor": {"what": "every contact off, the objects fixed: rapier's multibodies and motors alone",
                "robot_links": links, "robot_dofs": dofs,
                "steps_per_s": {"median": floor_rate, "all": floor}, "us_per_step": 1e6 / floor_rate},
            "bare_chains": CHAINS.iter().zip(&chains).map(|(c, v)| serde_json::json!({
                "chain": c.label, "links": c.links, "planar_base": c.base, "us_per_step": median(v.clone()),
            })).collect::<Vec<_>>(),
            "contact_pairs_per_step": profile.contact_pairs as f64 / profile.steps.max(1) as f64,
            "constraints_per_step": profile.constraints as f64 / profile.steps.max(1) as f64,
            "references": refs.iter().map(|(e, s, d, r)| serde_json::json!({"engine": e, "scene": s, "dt": d, "steps_per_s": r, "ratio": mp / r, "floor_ratio": floor_rate / r})).collect::<Vec<_>>(),
        });
        outln!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(ExitCode::SUCCESS);
    }
    outln!(
        "bench sim: scene {}, dt {:.5} s, {} steps ({:.1} s of sim) per run, median of {runs} fresh runs",
        scene.spec.name,
        dt,
        a.steps,
        a.steps as f64 * dt
    );
    outln!(
        "{:<30} {:>8} {:>8} {:>7} {:>9} {:>9} {:>9} {:>16}",
        "configuration",
        "steps/s",
        "us/step",
        "RTF",
        "overhead",
        "running",
        "finish",
        "MiB/sim minute"
    );
    for (k, c) in configs.iter().enumerate() {
        let m = medians[k];
        let size: String =
            sizes[k].iter().map(|b| format!("{:.2}", *b as f64 / minutes / 1048576.0)).collect::<Vec<_>>().join(" + ");
        let (overhead, while_running, done) = if k == 0 {
            (String::new(), String::new(), String::new())
        } else {
            (
                format!("{:+.1} %", paired(&rates, k) * 100.0),
                format!("{:+.1} %", paired(&running, k) * 100.0),
                format!("{:.0} ms", median(finish[k].clone()) * 1e3),
            )
        };
        outln!(
            "{:<30} {:>8.0} {:>8.1} {:>6.1}x {:>9} {:>9} {:>9} {:>16}",
            c.label(),
            m,
            1e6 / m,
            m * dt,
            overhead,
            while_running,
            done,
            size
        );
    }
    outln!(
        "overhead: the whole run, finishing the files included (median of the rounds' ratios); running: while \
         stepping; finish: last batch, footer and indexes, fsync and rename"
    );
    let stages = profile.per_step_us();
    let profiled_total: f64 = stages.iter().map(|(_, v)| v).sum();
    outln!(
        "\nstep breakdown (rapier's counters and our own clock, one more run without recording; {:.1} us/step in all \
         with the clocks, {:.1} contact pairs and {:.1} solver constraints per step):",
        profiled_total,
        profile.contact_pairs as f64 / profile.steps.max(1) as f64,
        profile.constraints as f64 / profile.steps.max(1) as f64
    );
    for (k, v) in &stages {
        outln!("  {:<30} {:>8.2} us {:>6.1} %", k, v, v / profiled_total.max(1e-12) * 100.0);
    }
    outln!(
        "\nfloor: the same steps with every contact off and the objects fixed, so only rapier's multibodies and \
         their motors (the robot's {links} links and {dofs} dofs, the drawers'): {:.0} steps/s, {:.1} us/step, \
         {:.0} % of the step",
        floor_rate,
        1e6 / floor_rate,
        mp / floor_rate * 100.0
    );
    let fastest = refs.iter().map(|r| r.3).fold(0.0, f64::max);
    outln!(
        "bare rapier multibody chains (1 kg links, a motor on every joint, no contacts; median of {runs}), against \
         the fastest reference's whole step ({:.1} us):",
        1e6 / fastest.max(1e-9)
    );
    for (c, v) in CHAINS.iter().zip(&chains) {
        let us = median(v.clone());
        outln!(
            "  {:<52} {:>6.1} us/step {:>9.0} steps/s {:>7.2}x",
            c.label,
            us,
            1e6 / us,
            1e6 / us / fastest.max(1e-9)
        );
    }
    if refs.is_empty() {
        outln!("(no reference figures found at {})", a.reference.display());
    } else {
        outln!("\nreference (from {}):", a.reference.display());
        outln!(
            "{:<44} {:>12} {:>10} {:>14} {:>15}",
            "engine / scene",
            "steps/s",
            "dt",
            "ours / theirs",
            "floor / theirs"
        );
        for (e, s, d, r) in &refs {
            outln!("{:<44} {:>12.0} {:>10} {:>13.2}x {:>14.2}x", format!("{e}: {s}"), r, d, mp / r, floor_rate / r);
        }
    }
    Ok(ExitCode::SUCCESS)
}
