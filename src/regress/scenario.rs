//! The scenario file format (`tests/scenarios/*.toml`): what to run and what to expect.
//!
//! ```toml
//! scene = "../../scenes/kitchen/scene.toml"   # relative to the scenario file
//! problem = "impossible.pddl"                 # optional: another PDDL problem for the scene
//! seed = 0
//! motion = "rrt-connect"                      # rrt-connect | rrt | rrt-star | trajopt
//! inject = "slip-after-pick"                  # optional fault: slip-after-pick | drawer-stuck
//! shift = 0.0                                 # optional start-pose perturbation of the boxes (m, deg)
//! turn = 0.0
//! sim_time_limit = 300.0
//! full = false                                # true: only run with `regress --full`
//!
//! [expect]
//! error = "..."                               # or: the run is refused up front with a message containing this
//! success = true
//! reason = "..."                              # optional: a substring of the outcome's reason
//! plan = ["(navigate franka nowhere indigo_drawer_handle)", ...]   # the exact plan, or
//! plan_max_length = 14                        # any valid plan of at most this many actions
//! replans = [0, 0]                            # inclusive range
//! sim_time_max = 60.0                         # s
//! contacts_max = 0                            # robot contacts with fixtures or bodies it does not handle
//! tracking_error_max = 0.05                   # rad
//! [expect.bodies.sugar_box]
//! position = [0.083, 1.123, 1.014]            # m, world frame, within `tolerance` (Euclidean)
//! tolerance = 0.02
//! place = "countertop"                        # the place the box ends up in
//! [expect.drawers.indigo_drawer]
//! closed = true
//! position = 0.0                              # m along its joint, within `tolerance`
//! tolerance = 0.01
//! [expect.determinism]                        # a bit-identical final state, for one build
//! state_hash = "89b678fbcf36d081"
//! build = "x86_64-linux release features=[] target-features=[...]"
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::RegressError;
use crate::exec::{Fault, MotionKind};

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub scene: PathBuf,
    #[serde(default)]
    pub problem: Option<PathBuf>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_motion")]
    pub motion: String,
    #[serde(default)]
    pub inject: Option<String>,
    #[serde(default)]
    pub shift: f64,
    #[serde(default)]
    pub turn: f64,
    #[serde(default = "default_limit")]
    pub sim_time_limit: f64,
    #[serde(default)]
    pub full: bool,
    pub expect: Expect,
}

fn default_motion() -> String {
    "rrt-connect".into()
}

fn default_limit() -> f64 {
    300.0
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// The run must be refused before it starts (a scene, URDF, PDDL or binding error), with a message
    /// containing this; nothing else is checked then.
    #[serde(default)]
    pub error: Option<String>,
    #[serde(default)]
    pub success: bool,
    #[serde(default)]
    pub reason: Option<String>,
    #[serde(default)]
    pub plan: Option<Vec<String>>,
    #[serde(default)]
    pub plan_max_length: Option<usize>,
    #[serde(default)]
    pub replans: Option<[usize; 2]>,
    #[serde(default)]
    pub sim_time_max: Option<f64>,
    #[serde(default)]
    pub contacts_max: Option<usize>,
    #[serde(default)]
    pub tracking_error_max: Option<f64>,
    #[serde(default)]
    pub bodies: BTreeMap<String, BodyExpect>,
    #[serde(default)]
    pub drawers: BTreeMap<String, DrawerExpect>,
    #[serde(default)]
    pub determinism: Option<Determinism>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodyExpect {
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    #[serde(default = "default_body_tolerance")]
    pub tolerance: f64,
    #[serde(default)]
    pub place: Option<String>,
}

fn default_body_tolerance() -> f64 {
    0.02
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DrawerExpect {
    #[serde(default)]
    pub closed: Option<bool>,
    #[serde(default)]
    pub position: Option<f64>,
    #[serde(default = "default_drawer_tolerance")]
    pub tolerance: f64,
}

fn default_drawer_tolerance() -> f64 {
    0.01
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Determinism {
    pub state_hash: String,
    pub build: String,
}

/// A loaded scenario: its name (the file stem), file, spec and the options parsed out of it.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub path: PathBuf,
    pub spec: ScenarioSpec,
    pub motion: MotionKind,
    pub inject: Option<Fault>,
}

fn invalid(path: &Path, field: &str, reason: impl Into<String>) -> RegressError {
    RegressError::Invalid { path: path.to_path_buf(), field: field.to_string(), reason: reason.into() }
}

fn value_enum<T: clap::ValueEnum>(path: &Path, field: &str, v: &str) -> Result<T, RegressError> {
    T::from_str(v, true).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|x| x.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        invalid(path, field, format!("unknown value {v:?}; expected one of {}", names.join(", ")))
    })
}

impl Scenario {
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, RegressError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|error| RegressError::Io { path: path.clone(), error })?;
        Self::from_str(&text, path)
    }

    pub fn from_str(text: &str, path: PathBuf) -> Result<Scenario, RegressError> {
        let spec: ScenarioSpec = toml::from_str(text)
            .map_err(|e| RegressError::Parse { path: path.clone(), message: e.to_string().trim_end().to_string() })?;
        let motion = value_enum(&path, "motion", &spec.motion)?;
        let inject = spec.inject.as_deref().map(|v| value_enum(&path, "inject", v)).transpose()?;
        let finite_nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(&path, field, format!("must be a finite number of 0 or more, got {v}")))
            }
        };
        finite_nonneg("shift", spec.shift)?;
        finite_nonneg("turn", spec.turn)?;
        // As the command line's --shift and --turn allow.
        if spec.shift > 0.5 {
            return Err(invalid(&path, "shift", format!("must be at most 0.5 m, got {}", spec.shift)));
        }
        if spec.turn > 180.0 {
            return Err(invalid(&path, "turn", format!("must be at most 180 degrees, got {}", spec.turn)));
        }
        finite_nonneg("sim_time_limit", spec.sim_time_limit)?;
        if spec.sim_time_limit == 0.0 || spec.sim_time_limit > 3600.0 {
            return Err(invalid(
                &path,
                "sim_time_limit",
                format!("must be in (0, 3600] s, got {}", spec.sim_time_limit),
            ));
        }
        let e = &spec.expect;
        if e.plan.is_some() && e.plan_max_length.is_some() {
            return Err(invalid(&path, "expect", "give `plan` or `plan_max_length`, not both"));
        }
        if let Some([lo, hi]) = e.replans
            && lo > hi
        {
            return Err(invalid(&path, "expect.replans", format!("[{lo}, {hi}] is not a range (min above max)")));
        }
        for (f, v) in [("expect.sim_time_max", e.sim_time_max), ("expect.tracking_error_max", e.tracking_error_max)] {
            if let Some(v) = v {
                finite_nonneg(f, v)?;
            }
        }
        for (name, b) in &e.bodies {
            finite_nonneg(&format!("expect.bodies.{name}.tolerance"), b.tolerance)?;
            if let Some(p) = b.position
                && p.iter().any(|v| !v.is_finite())
            {
                return Err(invalid(
                    &path,
                    &format!("expect.bodies.{name}.position"),
                    format!("must be finite, got {p:?}"),
                ));
            }
        }
        for (name, d) in &e.drawers {
            finite_nonneg(&format!("expect.drawers.{name}.tolerance"), d.tolerance)?;
            if let Some(p) = d.position
                && !p.is_finite()
            {
                return Err(invalid(
                    &path,
                    &format!("expect.drawers.{name}.position"),
                    format!("must be finite, got {p}"),
                ));
            }
        }
        if let Some(d) = &e.determinism
            && u64::from_str_radix(&d.state_hash, 16).is_err()
        {
            return Err(invalid(
                &path,
                "expect.determinism.state_hash",
                format!("{:?} is not a hexadecimal hash", d.state_hash),
            ));
        }
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".into());
        Ok(Scenario { name, path, spec, motion, inject })
    }

    /// A path in the scenario file, resolved against the file's directory.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.path.parent().unwrap_or(Path::new(".")).join(p) }
    }
}
