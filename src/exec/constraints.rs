//! What geometry tells the task planner that the symbolic model cannot know, as in task-and-motion planners
//! that feed failed or impossible geometric facts back into the symbolic search.
//!
//! Before the first plan, [`derive()`] reads the scene: which boxes the gripper can hold at all (their
//! narrowest side against the fingers' opening, their mass against the arm's payload), which boxes fit which
//! drawers and surface regions, and which places lie beyond the arm's vertical reach. During the run, a skill
//! that fails for a geometric reason returns the combination it proved impossible. Each [`Constraint`] is a
//! skill with some of its roles filled (pick `spam_box`; place `sugar_box` into `indigo_drawer`), turned into
//! the ground actions the planner leaves out by the task's binding, so a replan never repeats a plan that
//! failed for the same reason.

use crate::math::{DVec3, Iso};
use crate::pddl::ast::Domain;
use crate::pddl::ground::Exclusion;
use crate::scene::{Scene, ShapeSpec};

use super::binding::{Role, SkillId, TaskBinding};
use super::grasp::MAX_GRASP_WIDTH;
use super::world::{PlaceGeometry, World, world_aabb};

/// A combination the robot cannot carry out, and why.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Constraint {
    pub skill: SkillId,
    pub roles: Vec<(Role, String)>,
    pub why: String,
}

impl Constraint {
    pub fn new(skill: SkillId, roles: &[(Role, &str)], why: impl Into<String>) -> Constraint {
        Constraint { skill, roles: roles.iter().map(|(r, o)| (*r, o.to_string())).collect(), why: why.into() }
    }

    /// The ground actions it rules out.
    pub fn exclusions(&self, binding: &TaskBinding, domain: &Domain) -> Vec<Exclusion> {
        let fill: Vec<(Role, &str)> = self.roles.iter().map(|(r, o)| (*r, o.as_str())).collect();
        binding.patterns(domain, self.skill, &fill)
    }

    /// `pick spam_box`, `place sugar_box -> indigo_drawer`.
    pub fn describe(&self) -> String {
        let roles: Vec<String> = self.roles.iter().map(|(r, o)| format!("{} {o}", r.name())).collect();
        format!("no {} with {}: {}", self.skill.name(), roles.join(", "), self.why)
    }
}

/// The scene's limits on what the arm can do.
#[derive(Clone, Copy, Debug)]
pub struct Reach {
    /// Heaviest box the arm may carry (kg).
    pub payload: f64,
    /// Height of the shoulder (joint 2) above the floor (m).
    pub shoulder: f64,
    /// How far above or below the shoulder the hand can work (m).
    pub vertical: f64,
}

impl Reach {
    pub fn of(scene: &Scene) -> Reach {
        let r = &scene.spec.robot;
        // The Panda's shoulder (joint 2) is 0.333 m above its root; the hand works within about 0.85 m of it.
        Reach { payload: r.payload, shoulder: r.base.mount[2] + 0.333, vertical: 0.85 }
    }
}

/// The extents of a box at rest (world-axis-aligned bounds of its current pose): (x, y, z) full sizes.
fn rest_extents(size: [f64; 3], pose: &Iso) -> DVec3 {
    let (lo, hi) = world_aabb(&ShapeSpec::Box(size), &Iso::from_rotation(pose.rotation));
    hi - lo
}

/// Whether a footprint (a, b) fits a rectangle (w, h), turned by a quarter turn if need be, with `gap` on
/// each side.
fn fits(a: f64, b: f64, w: f64, h: f64, gap: f64) -> bool {
    (a + 2.0 * gap <= w && b + 2.0 * gap <= h) || (b + 2.0 * gap <= w && a + 2.0 * gap <= h)
}

/// The constraints the scene's geometry implies, before anything moves: each states its reason.
pub fn derive(scene: &Scene, world: &World, object_pose: impl Fn(&str) -> Option<Iso>) -> Vec<Constraint> {
    let reach = Reach::of(scene);
    let mut out = Vec::new();
    for (pddl, obj) in &world.items {
        let Some(spec) = scene.object(obj) else { continue };
        let narrowest = spec.size.iter().copied().fold(f64::INFINITY, f64::min);
        if narrowest > MAX_GRASP_WIDTH {
            out.push(Constraint::new(
                SkillId::Pick,
                &[(Role::Object, pddl)],
                format!(
                    "{obj} is {:.3} m across its narrowest side; the gripper closes on at most {MAX_GRASP_WIDTH:.3} m",
                    narrowest
                ),
            ));
        }
        if spec.mass > reach.payload {
            out.push(Constraint::new(
                SkillId::Pick,
                &[(Role::Object, pddl)],
                format!("{obj} weighs {:.2} kg; the arm's payload is {:.2} kg", spec.mass, reach.payload),
            ));
        }
        let pose = object_pose(obj).unwrap_or_else(|| spec.pose.iso());
        let ext = rest_extents(spec.size, &pose);
        for (place, p) in &world.places {
            match &p.geometry {
                PlaceGeometry::Container { drawer } => {
                    let Some(d) = scene.drawer(drawer) else { continue };
                    let (mn, mx) = (DVec3::from_array(d.interior.min), DVec3::from_array(d.interior.max));
                    let inside = (mx - mn).abs();
                    // Placements turn a box about the vertical, or tip it a quarter turn about the axis the
                    // fingers hold (one no wider than the gripper opens), within the drawer's walls.
                    let size = spec.size;
                    let tips = (0..3).any(|f| {
                        size[f] <= MAX_GRASP_WIDTH
                            && (0..3).any(|v| {
                                v != f
                                    && size[v] <= inside.z
                                    && fits(size[f], size[3 - f - v], inside.x, inside.y, 0.01)
                            })
                    });
                    if ext.z > inside.z + 0.005 && !tips {
                        out.push(Constraint::new(
                            SkillId::Place,
                            &[(Role::Object, pddl), (Role::To, place)],
                            format!("{obj} is {:.3} m tall and {drawer} holds {:.3} m", ext.z, inside.z),
                        ));
                    } else if !fits(ext.x, ext.y, inside.x, inside.y, 0.01) && !tips {
                        out.push(Constraint::new(
                            SkillId::Place,
                            &[(Role::Object, pddl), (Role::To, place)],
                            format!(
                                "{obj}'s footprint ({:.3} x {:.3} m) does not fit {drawer}'s interior ({:.3} x {:.3} m)",
                                ext.x, ext.y, inside.x, inside.y
                            ),
                        ));
                    }
                }
                PlaceGeometry::Surface { min, max, .. } => {
                    let (w, h) = (max[0] - min[0], max[1] - min[1]);
                    if !fits(ext.x, ext.y, w, h, 0.01) {
                        out.push(Constraint::new(
                            SkillId::Place,
                            &[(Role::Object, pddl), (Role::To, place)],
                            format!(
                                "{obj}'s footprint ({:.3} x {:.3} m) does not fit {place} ({:.3} x {:.3} m)",
                                ext.x, ext.y, w, h
                            ),
                        ));
                    }
                }
                _ => {}
            }
        }
    }
    // Places out of the arm's vertical reach, from any base pose.
    for (place, p) in &world.places {
        let height = match &p.geometry {
            PlaceGeometry::Surface { top, .. } => Some(*top),
            PlaceGeometry::Container { drawer } => scene.drawer(drawer).map(|d| d.frame.xyz[2] + d.interior.min[2]),
            _ => None,
        };
        if let Some(z) = height
            && (z - reach.shoulder).abs() > reach.vertical
        {
            let why = format!(
                "{place} is at {z:.2} m, beyond the arm's reach ({:.2} to {:.2} m above the floor)",
                reach.shoulder - reach.vertical,
                reach.shoulder + reach.vertical
            );
            out.push(Constraint::new(SkillId::Place, &[(Role::To, place)], why.clone()));
            out.push(Constraint::new(SkillId::Pick, &[(Role::From, place)], why));
        }
    }
    out.sort();
    out.dedup();
    out
}
