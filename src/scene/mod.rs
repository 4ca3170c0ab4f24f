//! The scene as data: the TOML scene format, its loading and its validation.
//!
//! A scene file describes everything the simulation builds: static fixtures, drawers on prismatic joints,
//! dynamic boxes, the robot (URDF, mobile base, home pose, motor gains) and the named places that PDDL objects
//! are bound to. See [`format`] for the file format; every field is documented there and in the README.
//!
//! Loading never panics: TOML syntax and type errors come back with the file, line, column and key from the
//! `toml` crate; semantic errors (a negative mass, a NaN, an unknown body name) name the file and the field path.

mod check;
pub mod extend;
pub mod format;
mod validate;

use std::path::{Path, PathBuf};

pub use format::*;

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
        validate::validate(&spec).map_err(|(field, reason)| SceneError::Invalid {
            path: path.clone(),
            field,
            reason,
        })?;
        let warnings = check::check(&spec).map_err(|(field, reason)| SceneError::Invalid {
            path: path.clone(),
            field,
            reason,
        })?;
        Ok(Scene { spec, path, bases, warnings })
    }

    /// Resolves a path written in the scene file (relative to the file's directory).
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.path.parent().unwrap_or_else(|| Path::new(".")).join(p) }
    }

    /// A copy with every box's start pose moved by up to `xy` metres along x and y and turned by up to `yaw`
    /// radians about the vertical (uniformly, from `seed`), for robustness sweeps. Heights stay: a box still
    /// rests on what it rested on if the offsets are small against its support.
    pub fn perturbed(&self, seed: u64, xy: f64, yaw: f64) -> Scene {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = self.clone();
        for o in &mut out.spec.objects {
            // rpy is applied as Rz * Ry * Rx, so adding to the yaw turns the box about the world's z axis.
            o.pose.xyz[0] += rng.random_range(-xy..=xy);
            o.pose.xyz[1] += rng.random_range(-xy..=xy);
            o.pose.rpy[2] += rng.random_range(-yaw..=yaw);
        }
        out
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
                out.push((o.name.clone(), ShapeSpec::Box(o.size), pose));
            }
        }
        out
    }
}
