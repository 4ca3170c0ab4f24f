//! Geometric consistency of a scene at its start, checked when it loads (exact shape queries with parry3d):
//! the robot's base overlapping a fixture, a drawer, or a box; a drawer cutting into a fixture anywhere along
//! its travel; boxes interpenetrating fixtures, drawers or each other. Each is an error naming both entities.
//! A box that floats above whatever is under it is only a warning: the physics lets it drop and settle.

use parry3d::math::{Pose, Rotation, Vector};
use parry3d::query;
use parry3d::shape::SharedShape;

use super::format::{SceneSpec, ShapeSpec};
use crate::math::{DQuat, DVec3, Iso};

/// Penetration accepted between bodies that rest on or beside each other (m).
const TOUCH: f64 = 0.002;
/// A box whose bottom is farther than this above anything under it floats (m).
const FLOAT: f64 = 0.005;

/// A named solid at a pose.
struct Solid {
    /// `fixture[range]`, `drawer[indigo_drawer]`, `object[spam_box]`, `robot.base`.
    label: String,
    shape: SharedShape,
    pose: Pose,
}

fn solid(label: String, s: &ShapeSpec, pose: Iso) -> Solid {
    let (shape, local) = s.parry_shape();
    let p = pose * local;
    let t = p.translation.as_vec3();
    let r = p.rotation.as_quat();
    Solid {
        label,
        shape,
        pose: Pose::from_parts(Vector::new(t.x, t.y, t.z), Rotation::from_xyzw(r.x, r.y, r.z, r.w).normalize()),
    }
}

/// Penetration depth of two solids (m; 0 when apart).
fn depth(a: &Solid, b: &Solid) -> f64 {
    match query::contact(&a.pose, a.shape.as_ref(), &b.pose, b.shape.as_ref(), 0.0) {
        Ok(Some(c)) if c.dist < 0.0 => -(c.dist as f64),
        _ => 0.0,
    }
}

fn fixtures(s: &SceneSpec) -> Vec<Solid> {
    s.fixtures.iter().map(|f| solid(format!("fixture[{}]", f.name), &f.shape, f.pose.iso())).collect()
}

fn drawer_parts(s: &SceneSpec, opening: impl Fn(&super::format::DrawerSpec) -> f64) -> Vec<(String, Solid)> {
    let mut out = Vec::new();
    for d in &s.drawers {
        let axis = DVec3::from_array(d.axis).normalize();
        let frame = d.frame.iso() * Iso::from_translation(axis * opening(d));
        for p in &d.parts {
            out.push((d.name.clone(), solid(format!("drawer[{}]", d.name), &p.shape, frame * p.pose.iso())));
        }
        out.push((
            d.name.clone(),
            solid(format!("drawer[{}].handle", d.name), &d.handle.shape, frame * d.handle.pose.iso()),
        ));
    }
    out
}

fn objects(s: &SceneSpec) -> Vec<Solid> {
    s.objects.iter().map(|o| solid(format!("object[{}]", o.name), &o.solid(), o.pose.iso())).collect()
}

fn clash(field: &str, a: &str, b: &str, d: f64, fix: &str) -> (String, String) {
    (field.to_string(), format!("{a} and {b} interpenetrate by {:.0} mm at the start: {fix}", d * 1e3))
}

/// Checks the scene's start; returns warnings, or the first error as (field, reason).
pub(super) fn check(s: &SceneSpec) -> Result<Vec<String>, (String, String)> {
    let mut warnings = Vec::new();
    let fixed = fixtures(s);
    // The robot's chassis at its start pose.
    let b = &s.robot.base;
    let chassis = solid(
        "robot.base".into(),
        &ShapeSpec::Box(b.chassis),
        Iso::new(
            DVec3::new(b.start[0], b.start[1], b.clearance + b.chassis[2] / 2.0),
            DQuat::from_rotation_z(b.start[2]),
        ),
    );
    let start_drawers = drawer_parts(s, |d| d.open);
    for other in fixed.iter().chain(start_drawers.iter().map(|(_, p)| p)) {
        let d = depth(&chassis, other);
        if d > TOUCH {
            return Err(clash(
                "robot.base.start",
                "the robot's base",
                &other.label,
                d,
                "start the base in free floor space",
            ));
        }
    }
    // Drawers against fixtures, closed, at the start and fully open.
    for d in &s.drawers {
        for (what, opening) in [("closed", d.limits[0]), ("at its start opening", d.open), ("fully open", d.limits[1])]
        {
            let parts = drawer_parts(s, |x| if x.name == d.name { opening } else { x.open });
            for (_, p) in parts.iter().filter(|(n, _)| *n == d.name) {
                for f in &fixed {
                    let dd = depth(p, f);
                    if dd > TOUCH {
                        return Err((
                            format!("drawer[{}]", d.name),
                            format!(
                                "{} cuts {:.0} mm into {} when {what} ({opening:.3} m): move the drawer's frame or shrink its parts so it slides free",
                                p.label,
                                dd * 1e3,
                                f.label
                            ),
                        ));
                    }
                }
            }
        }
    }
    // Boxes against everything.
    let boxes = objects(s);
    for (i, o) in boxes.iter().enumerate() {
        let field = o.label.clone() + ".pose";
        let d = depth(&chassis, o);
        if d > TOUCH {
            return Err(clash(
                "robot.base.start",
                "the robot's base",
                &o.label,
                d,
                "start the base clear of the boxes",
            ));
        }
        for other in fixed.iter().chain(start_drawers.iter().map(|(_, p)| p)).chain(boxes[..i].iter()) {
            let d = depth(o, other);
            if d > TOUCH {
                return Err(clash(
                    &field,
                    &o.label,
                    &other.label,
                    d,
                    "move or raise the box so it rests on the surface",
                ));
            }
        }
        // Floating: nothing within FLOAT under the box's lowest point.
        let spec = &s.objects[i];
        let pose = spec.pose.iso();
        let lowest = ShapeSpec::Box(spec.size).world_aabb(&pose).0.z;
        let lifted = solid(String::new(), &spec.solid(), Iso::new(pose.translation - DVec3::Z * FLOAT, pose.rotation));
        let supported = fixed
            .iter()
            .chain(start_drawers.iter().map(|(_, p)| p))
            .chain(boxes.iter().filter(|b| b.label != o.label))
            .any(|other| depth(&lifted, other) > 0.0)
            || lowest <= FLOAT;
        if !supported {
            warnings.push(format!(
                "{}: nothing is within {:.0} mm under it at the start (its bottom at {lowest:.3} m): it will drop and settle where the physics takes it",
                o.label,
                FLOAT * 1e3
            ));
        }
    }
    Ok(warnings)
}
