//! The scene as data: the TOML scene format, its loading and its validation.
//!
//! A scene file describes everything the simulation builds: static fixtures, drawers on prismatic joints,
//! dynamic boxes, the robot (URDF, mobile base, home pose, motor gains) and the named places that PDDL objects
//! are bound to. See [`mod@format`] for the file format; every field is documented there and in the README.
//!
//! Loading never panics: TOML syntax and type errors come back with the file, line, column and key from the
//! `toml` crate; semantic errors (a negative mass, a NaN, an unknown body name) name the file and the field path.

pub mod builtin;
mod check;
pub mod extend;
pub mod format;
mod validate;

use std::path::{Path, PathBuf};

pub use format::*;

/// How far inside the edge of its support a perturbed box keeps its centre of mass (m): nearer the edge of a
/// burner's 1 cm disc, a box creeps over the rim and topples within seconds.
pub const SUPPORT_MARGIN: f64 = 0.03;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {error}")]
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

/// A loaded, validated scene, with the directory its relative paths resolve against.
#[derive(Clone, Debug)]
pub struct Scene {
    pub spec: SceneSpec,
    /// The scene file itself.
    pub path: PathBuf,
    /// The scene files it extends, nearest first.
    pub bases: Vec<PathBuf>,
    /// What the geometric check found odd but not wrong (a box that will drop onto its support).
    pub warnings: Vec<String>,
}

impl Scene {
    /// Reads, parses and validates a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|error| SceneError::Io { path: path.clone(), error })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates scene text; `path` is used for messages and to resolve relative paths.
    pub fn from_str(text: &str, path: PathBuf) -> Result<Scene, SceneError> {
        let (table, bases) = extend::load_table(text, &path)?;
        let spec: SceneSpec = if bases.is_empty() {
            // Straight from the text, so type errors carry their line and column.
            toml::from_str(text)
                .map_err(|e| SceneError::Parse { path: path.clone(), message: e.to_string().trim_end().to_string() })?
        } else {
            use serde::Deserialize;
            SceneSpec::deserialize(toml::Value::Table(table)).map_err(|e| SceneError::Parse {
                path: path.clone(),
                message: format!("{} (in the scene as extended from {})", e.to_string().trim_end(), bases[0].display()),
            })?
        };
        let mut spec = spec;
        validate::normalize(&mut spec).map_err(|(field, reason)| SceneError::Invalid {
            path: path.clone(),
            field: field.clone(),
            reason: reason.clone(),
        })?;
        validate::validate(&spec).map_err(|(field, reason)| SceneError::Invalid {
            path: path.clone(),
            field,
            reason,
        })?;
        let warnings =
            check::check(&spec).map_err(|(field, reason)| SceneError::Invalid { path: path.clone(), field, reason })?;
        Ok(Scene { spec, path, bases, warnings })
    }

    /// Resolves a path written in the scene file (relative to the file's directory).
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.path.parent().unwrap_or_else(|| Path::new(".")).join(p) }
    }

    /// A copy with every box's start pose moved by up to `xy` metres along x and y and turned by up to `yaw`
    /// radians about the vertical (uniformly, from `seed`), for robustness sweeps. Heights stay, and a box
    /// keeps its centre of mass over the fixture it rests on (3 cm inside its top face's edge): where the
    /// offset would take it past the edge, the offset is scaled back until it does not, since a box started
    /// with its centre beyond its support's edge falls over at t = 0 (a test of the fall, not of the task).
    pub fn perturbed(&self, seed: u64, xy: f64, yaw: f64) -> Scene {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = self.clone();
        for o in &mut out.spec.objects {
            // rpy is applied as Rz * Ry * Rx, so adding to the yaw turns the box about the world's z axis.
            let (x0, y0) = (o.pose.xyz[0], o.pose.xyz[1]);
            let (dx, dy) = (rng.random_range(-xy..=xy), rng.random_range(-xy..=xy));
            o.pose.rpy[2] += rng.random_range(-yaw..=yaw);
            let bottom = o.pose.xyz[2] - Self::half_height(o);
            let support = self.support_under(x0, y0, bottom);
            let over = |k: f64| support.is_none_or(|f| Self::over_top(f, x0 + k * dx, y0 + k * dy, SUPPORT_MARGIN));
            let mut k = 1.0;
            if !over(1.0) {
                // The largest scale in [0, 1] that keeps the centre over the support (bisection).
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..30 {
                    let mid = 0.5 * (lo + hi);
                    if over(mid) { lo = mid } else { hi = mid }
                }
                k = lo;
            }
            o.pose.xyz[0] = x0 + k * dx;
            o.pose.xyz[1] = y0 + k * dy;
        }
        out
    }

    /// Half the vertical extent of a box at its pose.
    ///
    /// (A perturbed box keeps its centre of mass [`SUPPORT_MARGIN`] inside its support's edge.)
    fn half_height(o: &ObjectSpec) -> f64 {
        let (lo, hi) = ShapeSpec::Box(o.size).world_aabb(&o.pose.iso());
        0.5 * (hi.z - lo.z)
    }

    /// The upright fixture whose top face is within 5 mm of `bottom` under (x, y).
    fn support_under(&self, x: f64, y: f64, bottom: f64) -> Option<&FixtureSpec> {
        self.spec.fixtures.iter().find(|f| {
            let upright = f.pose.rpy[0].abs() < 1e-6 && f.pose.rpy[1].abs() < 1e-6;
            let top = f.pose.xyz[2] + f.shape.half_extents()[2];
            upright && (top - bottom).abs() < 0.005 && Self::over_top(f, x, y, 0.0)
        })
    }

    /// Whether (x, y) is over an upright fixture's top face, `margin` inside its edge.
    fn over_top(f: &FixtureSpec, x: f64, y: f64, margin: f64) -> bool {
        let (c, s) = (f.pose.rpy[2].cos(), f.pose.rpy[2].sin());
        let (dx, dy) = (x - f.pose.xyz[0], y - f.pose.xyz[1]);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        match f.shape {
            ShapeSpec::Cylinder { radius, .. } | ShapeSpec::Capsule { radius, .. } => {
                (lx * lx + ly * ly).sqrt() <= radius - margin
            }
            ShapeSpec::Sphere(_) => false,
            ShapeSpec::Box(b) => lx.abs() <= b[0] / 2.0 - margin && ly.abs() <= b[1] / 2.0 - margin,
        }
    }

    pub fn object(&self, name: &str) -> Option<&ObjectSpec> {
        self.spec.objects.iter().find(|o| o.name == name)
    }

    pub fn fixture(&self, name: &str) -> Option<&FixtureSpec> {
        self.spec.fixtures.iter().find(|f| f.name == name)
    }

    pub fn drawer(&self, name: &str) -> Option<&DrawerSpec> {
        self.spec.drawers.iter().find(|d| d.name == name)
    }

    pub fn place(&self, name: &str) -> Option<&PlaceSpec> {
        self.spec.places.iter().find(|p| p.name == name)
    }

    /// Every primitive of the scene in the world frame: fixtures, drawer parts and handles at the openings
    /// `drawer_opening` gives, and objects at the poses `object_pose` gives (`None`: left out, e.g. while
    /// grasped). Names are the fixture, drawer, handle and object names.
    pub fn world_primitives(
        &self,
        drawer_opening: impl Fn(&str) -> f64,
        object_pose: impl Fn(&str) -> Option<crate::math::Iso>,
    ) -> Vec<(String, ShapeSpec, crate::math::Iso)> {
        let mut out = Vec::new();
        for f in &self.spec.fixtures {
            out.push((f.name.clone(), f.shape, f.pose.iso()));
        }
        for d in &self.spec.drawers {
            let axis = crate::math::DVec3::from_array(d.axis).normalize();
            let frame = d.frame.iso() * crate::math::Iso::from_translation(axis * drawer_opening(&d.name));
            for p in &d.parts {
                out.push((d.name.clone(), p.shape, frame * p.pose.iso()));
            }
            out.push((d.handle.name.clone(), d.handle.shape, frame * d.handle.pose.iso()));
        }
        for o in &self.spec.objects {
            if let Some(pose) = object_pose(&o.name) {
                out.push((o.name.clone(), o.solid(), pose));
            }
        }
        out
    }
}
