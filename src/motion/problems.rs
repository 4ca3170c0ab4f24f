//! Benchmark problems: the MotionBenchMaker Panda sets (JSON: start, goal and obstacles in the arm's root
//! frame), read and checked field by field so a bad file gets a message naming the field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::collision::{Environment, Obstacle, Shape, Vec3A, Xf};

/// How far each finger of the Panda stands from the hand's centre plane in the MotionBenchMaker sets (m): the
/// fingers' joint origins at y = +-0.065 in the hand frame, wider than the real Panda's 0.04 m stroke, as VAMP's
/// spherized Panda has them (`../shared/bench/mbm/README.md`). Checked at 0.04 m, goals that grasp between
/// obstacles put a finger into the object and the set's valid problems are reported invalid.
pub const MBM_FINGER_OPENING: f64 = 0.065;

/// Why a problem file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    #[error("cannot read {path}: {error}")]
    Io {
        path: PathBuf,
        /// The reason (in the message itself, so an error chain does not repeat it).
        error: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {reason}")]
    Invalid { path: PathBuf, field: String, reason: String },
}

#[derive(Clone, Debug, Deserialize)]
pub struct ProblemSet {
    pub scene: String,
    #[serde(default)]
    pub robot: String,
    pub joint_order: Vec<String>,
    pub problems: Vec<Problem>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    pub id: u64,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    pub obstacles: Vec<ObstacleSpec>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleSpec {
    Box { center: [f64; 3], rotation: [f64; 9], half_extents: [f64; 3] },
    Cylinder { center: [f64; 3], rotation: [f64; 9], radius: f64, length: f64 },
    Sphere { center: [f64; 3], radius: f64 },
}

fn rotation(r: &[f64; 9]) -> Result<Xf, String> {
    if r.iter().any(|v| !v.is_finite()) {
        return Err("must be finite".into());
    }
    // Row-major in the file.
    let m = rapier3d::math::glamx::Mat3A::from_cols(
        Vec3A::new(r[0] as f32, r[3] as f32, r[6] as f32),
        Vec3A::new(r[1] as f32, r[4] as f32, r[7] as f32),
        Vec3A::new(r[2] as f32, r[5] as f32, r[8] as f32),
    );
    let should_be_identity = m.transpose() * m;
    let dev = (should_be_identity - rapier3d::math::glamx::Mat3A::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f32, |a, v| a.max(v.abs()));
    if dev > 1e-3 || (m.determinant() - 1.0).abs() > 1e-3 {
        return Err("is not a rotation matrix (orthonormal, determinant 1)".into());
    }
    Ok(Xf { r: m, t: Vec3A::ZERO })
}

fn vec3(c: &[f64; 3]) -> Result<Vec3A, String> {
    if c.iter().any(|v| !v.is_finite() || v.abs() > 1e3) {
        return Err(format!("must be finite and plausible, got {c:?}"));
    }
    Ok(Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32))
}

fn size(v: f64) -> Result<f32, String> {
    if !v.is_finite() || v <= 0.0 || v > 1e3 {
        return Err(format!("must be a positive size, got {v}"));
    }
    Ok(v as f32)
}

impl ProblemSet {
    /// Reads and checks a problem file (`dof` joint values per configuration).
    pub fn load(path: impl AsRef<Path>, dof: usize) -> Result<ProblemSet, ProblemError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|error| ProblemError::Io { path: path.clone(), error })?;
        let set: ProblemSet = serde_json::from_str(&text)
            .map_err(|e| ProblemError::Parse { path: path.clone(), message: e.to_string() })?;
        let bad = |field: String, reason: String| ProblemError::Invalid { path: path.clone(), field, reason };
        if set.joint_order.len() != dof {
            return Err(bad("joint_order".into(), format!("expected {dof} joints, got {}", set.joint_order.len())));
        }
        for (i, p) in set.problems.iter().enumerate() {
            for (what, q) in [("start", &p.start), ("goal", &p.goal)] {
                if q.len() != dof {
                    return Err(bad(
                        format!("problems[{i}].{what}"),
                        format!("expected {dof} values, got {}", q.len()),
                    ));
                }
                if q.iter().any(|v| !v.is_finite()) {
                    return Err(bad(format!("problems[{i}].{what}"), "values must be finite".into()));
                }
            }
            for (k, o) in p.obstacles.iter().enumerate() {
                o.obstacle().map_err(|(f, r)| bad(format!("problems[{i}].obstacles[{k}].{f}"), r))?;
            }
        }
        Ok(set)
    }
}

impl ObstacleSpec {
    /// The obstacle, or (field, reason).
    pub fn obstacle(&self) -> Result<Obstacle, (String, String)> {
        let f = |name: &'static str| move |r: String| (name.to_string(), r);
        Ok(match self {
            ObstacleSpec::Box { center, rotation: r, half_extents } => {
                let mut xf = rotation(r).map_err(f("rotation"))?;
                xf.t = vec3(center).map_err(f("center"))?;
                let h = Vec3A::new(
                    size(half_extents[0]).map_err(f("half_extents"))?,
                    size(half_extents[1]).map_err(f("half_extents"))?,
                    size(half_extents[2]).map_err(f("half_extents"))?,
                );
                Obstacle::new(Shape::Box { half: h }, xf)
            }
            ObstacleSpec::Cylinder { center, rotation: r, radius, length } => {
                let mut xf = rotation(r).map_err(f("rotation"))?;
                xf.t = vec3(center).map_err(f("center"))?;
                Obstacle::new(
                    Shape::Cylinder {
                        radius: size(*radius).map_err(f("radius"))?,
                        half_length: size(*length).map_err(f("length"))? / 2.0,
                    },
                    xf,
                )
            }
            ObstacleSpec::Sphere { center, radius } => {
                let xf = Xf { r: rapier3d::math::glamx::Mat3A::IDENTITY, t: vec3(center).map_err(f("center"))? };
                Obstacle::new(Shape::Ball { radius: size(*radius).map_err(f("radius"))? }, xf)
            }
        })
    }
}

impl Problem {
    /// The problem's obstacles as a checker environment (already validated by [`ProblemSet::load`]).
    pub fn environment(&self) -> Environment {
        let mut env = Environment::default();
        for (k, o) in self.obstacles.iter().enumerate() {
            if let Ok(ob) = o.obstacle() {
                env.push(format!("obstacle {k}"), ob);
            }
        }
        env
    }
}
