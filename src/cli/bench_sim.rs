//! `kitchen-sim bench sim`: steps per second of the full kitchen scene with every arm motor tracking a changing
//! target (a slow sinusoid, as in the reference measurements), without and with recording; median of N fresh
//! runs, printed beside PyBullet's and MuJoCo's figures read from ../shared/bench/physics/README.md.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use kitchen_sim::record::{Recorder, Sink, rerun_sink::RerunSink};
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

#[derive(Args, Debug)]
pub struct BenchSimArgs {
    #[arg(long, default_value = "scenes/kitchen/scene.toml")]
    scene: PathBuf,
    /// Fresh runs per configuration (the median is reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Steps per run.
    #[arg(long, default_value_t = 9600)]
    steps: usize,
    /// Reference figures (a markdown table with "engine | scene | dt | steps/s ..." rows).
    #[arg(long, default_value = "../shared/bench/physics/README.md")]
    reference: PathBuf,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

fn one_run(scene: &Scene, steps: usize, record: Option<&std::path::Path>) -> anyhow::Result<f64> {
    let mut sim = Sim::new(scene)?;
    let sinks: Vec<Box<dyn Sink>> = match record {
        Some(p) => vec![Box::new(RerunSink::create(p, 0)?)],
        None => vec![],
    };
    let mut rec = Recorder::for_sim(sinks, scene, &sim, 60.0);
    let home = sim.arm_positions();
    let mut q = home.clone();
    let start = Instant::now();
    for i in 0..steps {
        let t = i as f64 * sim.dt();
        for (j, h) in home.iter().enumerate() {
            q[j] = h + 0.2 * (std::f64::consts::TAU * 0.25 * t + j as f64).sin();
        }
        sim.set_arm_targets(&q);
        sim.step();
        rec.sample(&sim, false);
    }
    rec.finish(&kitchen_sim::record::Outcome { success: true, reason: "benchmark".into(), summary: vec![] })?;
    let secs = start.elapsed().as_secs_f64();
    sim.check_stable()?;
    Ok(steps as f64 / secs)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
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
    let rrd = dir.join("bench.rrd");
    let runs = a.runs.max(1);
    let mut plain = Vec::new();
    let mut recorded = Vec::new();
    for _ in 0..runs {
        plain.push(one_run(&scene, a.steps, None)?);
        recorded.push(one_run(&scene, a.steps, Some(&rrd))?);
    }
    let size = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_dir_all(&dir);
    let dt = Sim::new(&scene)?.dt();
    let (mp, mr) = (median(plain.clone()), median(recorded.clone()));
    let refs = references(&a.reference);
    if a.json {
        let j = serde_json::json!({
            "scene": scene.spec.name, "dt": dt, "steps_per_run": a.steps, "runs": runs,
            "steps_per_s": {"median": mp, "all": plain},
            "steps_per_s_recording": {"median": mr, "all": recorded},
            "us_per_step": 1e6 / mp, "real_time_factor": mp * dt,
            "recording_overhead": mp / mr - 1.0, "rrd_bytes": size,
            "references": refs.iter().map(|(e, s, d, r)| serde_json::json!({"engine": e, "scene": s, "dt": d, "steps_per_s": r, "ratio": mp / r})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "bench sim: scene {}, dt {:.5} s, {} steps per run, median of {runs} fresh runs",
        scene.spec.name, dt, a.steps
    );
    println!("{:<44} {:>12} {:>10} {:>8}", "configuration", "steps/s", "us/step", "RTF");
    println!("{:<44} {:>12.0} {:>10.1} {:>7.1}x", "kitchen-sim (rapier), all motors", mp, 1e6 / mp, mp * dt);
    println!(
        "{:<44} {:>12.0} {:>10.1} {:>7.1}x",
        "kitchen-sim (rapier), + Rerun recording 60 Hz",
        mr,
        1e6 / mr,
        mr * dt
    );
    println!(
        "recording overhead: {:+.1} %, .rrd size for {:.1} s of sim: {} KiB",
        (mp / mr - 1.0) * 100.0,
        a.steps as f64 * dt,
        size / 1024
    );
    if refs.is_empty() {
        println!("(no reference figures found at {})", a.reference.display());
    } else {
        println!("\nreference (from {}):", a.reference.display());
        println!("{:<44} {:>12} {:>10} {:>14}", "engine / scene", "steps/s", "dt", "ours / theirs");
        for (e, s, d, r) in &refs {
            println!("{:<44} {:>12.0} {:>10} {:>13.2}x", format!("{e}: {s}"), r, d, mp / r);
        }
    }
    Ok(ExitCode::SUCCESS)
}
