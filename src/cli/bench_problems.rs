//! The planning problems the motion benchmarks run: MotionBenchMaker problem sets, and the joint-space queries
//! the kitchen run poses (found by executing the task once), each with its own collision checker.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use kitchen_sim::collision::{CollisionChecker, RobotGeometry};
use kitchen_sim::exec::{ExecOptions, Executor};
use kitchen_sim::motion::problems::{MBM_FINGER_OPENING, ProblemSet};
use kitchen_sim::record::Recorder;
use kitchen_sim::robot::RobotModel;
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

/// MotionBenchMaker's Panda, as its problem sets define it (see the file's header).
pub const MBM_URDF: &str = "assets/franka_panda/panda_mbm.urdf";

/// The public MotionBenchMaker sets, from the repository's root.
const DEFAULT_FILES: [&str; 3] =
    ["../shared/bench/mbm/table_pick.json", "../shared/bench/mbm/bookshelf_small.json", "../shared/bench/mbm/box.json"];

/// The problem arguments both motion benchmarks take.
#[derive(Args, Debug)]
pub struct ProblemArgs {
    /// Problem files (MotionBenchMaker JSON).
    #[arg(default_values = DEFAULT_FILES)]
    pub files: Vec<PathBuf>,
    /// The scene whose run's queries are benchmarked too ("none" to skip).
    #[arg(long, default_value = "scenes/kitchen/scene.toml")]
    pub kitchen: String,
    /// The robot for the problem files: by default MotionBenchMaker's Panda (the joint limits its sets were
    /// generated with, VAMP's 59 collision spheres).
    #[arg(long, default_value = MBM_URDF)]
    pub urdf: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Each finger's distance from the hand's centre plane for the problem files (m); the default is the one
    /// MotionBenchMaker's sets were generated with.
    #[arg(long, default_value_t = MBM_FINGER_OPENING, value_parser = super::numbers::in_range(0.0..=0.2, false))]
    pub finger_opening: f64,
}

impl ProblemArgs {
    /// The robot and every problem: the files' (at most `limit` each, checked with `margin`), then the
    /// kitchen's queries (at most `limit`).
    pub fn load(&self, margin: f32, limit: Option<usize>) -> anyhow::Result<(RobotModel, Vec<Problem>)> {
        // The defaults are paths from the repository's root (the problem sets from `../shared` beside it).
        let is_default = |p: &Path| p == Path::new(MBM_URDF) || DEFAULT_FILES.iter().any(|d| p == Path::new(d));
        let mut given = std::iter::once(self.urdf.as_path()).chain(self.files.iter().map(PathBuf::as_path));
        if let Some(missing) = given.find(|p| is_default(p) && !p.exists()) {
            anyhow::bail!(
                "{} (a default) not found from {}: the defaults are relative to the repository's root, with \
                 MotionBenchMaker's sets in ../shared/bench/mbm beside it; run from there, or name the problem \
                 files and --urdf",
                missing.display(),
                std::env::current_dir().map_or_else(|_| "here".into(), |d| d.display().to_string())
            );
        }
        let model = RobotModel::load(&self.urdf).with_context(|| format!("loading {}", self.urdf.display()))?;
        let geometry = RobotGeometry::new(&model, self.finger_opening, None)?;
        let mut problems = mbm_problems(&self.files, &geometry, margin, limit)?;
        if self.kitchen != "none" {
            let mut k = kitchen_queries(Path::new(&self.kitchen), self.seed)?;
            k.truncate(limit.unwrap_or(usize::MAX));
            problems.extend(k);
        }
        Ok((model, problems))
    }

    /// The robot model the problem files are checked with, for the benchmarks' header.
    pub fn describe_robot(&self) -> String {
        let mbm = self.urdf == Path::new(MBM_URDF);
        format!(
            "robot: {}{}, fingers {:.3} m from the hand's centre plane{} (kitchen queries: the scene's own model)",
            self.urdf.display(),
            if mbm {
                " (MotionBenchMaker's Panda: its sets' joint limits, VAMP's 59 spheres)"
            } else {
                " (its collision geometry as spheres)"
            },
            self.finger_opening,
            if self.finger_opening == MBM_FINGER_OPENING { ", as MotionBenchMaker's sets define it" } else { "" }
        )
    }

    /// The random stream of problem number `index`.
    pub fn rng(&self, index: usize) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15))
    }
}

/// One query: a scene, the checker to plan with, start and goal.
pub struct Problem {
    pub scene: String,
    pub id: String,
    pub checker: CollisionChecker,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
}

/// The problems of MotionBenchMaker files (at most `limit` per file), checked with `geometry` plus `margin`.
fn mbm_problems(
    files: &[PathBuf],
    geometry: &RobotGeometry,
    margin: f32,
    limit: Option<usize>,
) -> anyhow::Result<Vec<Problem>> {
    let mut out = Vec::new();
    for f in files {
        let set = ProblemSet::load(f, geometry.dof())?;
        for p in set.problems.iter().take(limit.unwrap_or(usize::MAX)) {
            out.push(Problem {
                scene: set.scene.clone(),
                id: p.id.to_string(),
                checker: CollisionChecker::new(geometry.clone(), p.environment(), margin),
                start: p.start.clone(),
                goal: p.goal.clone(),
            });
        }
    }
    Ok(out)
}

/// The kitchen run's joint-space queries (scene "kitchen"), posed by executing the task of `path` once.
fn kitchen_queries(path: &Path, seed: u64) -> anyhow::Result<Vec<Problem>> {
    let scene = Scene::load(path).with_context(|| format!("loading scene {}", path.display()))?;
    let sim = Sim::new(&scene).with_context(|| format!("building the simulation of {}", path.display()))?;
    let mut rec = Recorder::for_sim(Vec::new(), &scene, &sim, 60.0);
    let cancel = AtomicBool::new(false);
    let opts = ExecOptions { seed, collect_queries: true, ..Default::default() };
    let mut ex = Executor::new(&scene, sim, &mut rec, opts, &cancel, |_| {})
        .with_context(|| format!("preparing the task of {}", path.display()))?;
    let report = ex.run();
    if !report.success {
        eprintln!("warning: the kitchen run did not succeed ({}); benchmarking the queries it posed", report.reason);
    }
    Ok(ex
        .queries()
        .iter()
        .enumerate()
        .map(|(i, q)| Problem {
            scene: "kitchen".into(),
            id: format!("{i}:{}", q.name),
            checker: q.checker.clone(),
            start: q.start.clone(),
            goal: q.goal.clone(),
        })
        .collect())
}
