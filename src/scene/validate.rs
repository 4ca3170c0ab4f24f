//! Semantic checks of a parsed scene: finite numbers, positive sizes and masses, ordered limits, unique names
//! and references that resolve. Each failure names the field path, e.g. `object[sugar_box].mass`.

use std::collections::BTreeSet;

use super::format::*;

type Check = Result<(), (String, String)>;

fn fail<T>(field: impl Into<String>, reason: impl Into<String>) -> Result<T, (String, String)> {
    Err((field.into(), reason.into()))
}

fn finite(field: &str, v: &[f64]) -> Check {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            let f = if v.len() > 1 { format!("{field}[{i}]") } else { field.to_string() };
            return fail(f, format!("must be a finite number, got {x}"));
        }
    }
    Ok(())
}

fn positive(field: &str, v: &[f64]) -> Check {
    finite(field, v)?;
    for (i, x) in v.iter().enumerate() {
        if *x <= 0.0 {
            let f = if v.len() > 1 { format!("{field}[{i}]") } else { field.to_string() };
            return fail(f, format!("must be positive, got {x}"));
        }
    }
    Ok(())
}

fn non_negative(field: &str, x: f64) -> Check {
    finite(field, &[x])?;
    if x < 0.0 {
        return fail(field, format!("must not be negative, got {x}"));
    }
    Ok(())
}

/// Sizes beyond this are rejected as typos (a kitchen is not a kilometre wide).
const MAX_EXTENT: f64 = 1000.0;

fn shape(field: &str, s: &ShapeSpec) -> Check {
    let dims: Vec<f64> = match *s {
        ShapeSpec::Box(b) => b.to_vec(),
        ShapeSpec::Cylinder { radius, length } | ShapeSpec::Capsule { radius, length } => vec![radius, length],
        ShapeSpec::Sphere(r) => vec![r],
    };
    positive(field, &dims)?;
    if dims.iter().any(|d| *d > MAX_EXTENT) {
        return fail(field, format!("dimensions above {MAX_EXTENT} m are not plausible: {dims:?}"));
    }
    Ok(())
}

fn pose(field: &str, p: &PoseSpec) -> Check {
    finite(&format!("{field}.xyz"), &p.xyz)?;
    finite(&format!("{field}.rpy"), &p.rpy)?;
    if p.xyz.iter().any(|v| v.abs() > MAX_EXTENT) {
        return fail(format!("{field}.xyz"), format!("coordinates beyond {MAX_EXTENT} m are not plausible"));
    }
    Ok(())
}

/// A world position must lie within the scene's workspace (`[sim] workspace`, a half-width about the origin):
/// every bound on the planners' and the base's search follows from it.
fn within(field: &str, xyz: &[f64], workspace: f64) -> Check {
    if xyz.iter().any(|v| v.abs() > workspace) {
        return fail(
            field,
            format!(
                "{xyz:?} is outside the workspace of {workspace} m about the origin: move it, or set [sim] workspace"
            ),
        );
    }
    Ok(())
}

fn color(field: &str, c: &[f64; 3]) -> Check {
    finite(field, c)?;
    if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return fail(field, format!("colour components must be in [0, 1], got {c:?}"));
    }
    Ok(())
}

fn name(field: &str, n: &str, seen: &mut BTreeSet<String>) -> Check {
    if n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return fail(field, format!("names must be non-empty ASCII letters, digits, '_' or '-', got {n:?}"));
    }
    if n == "robot" {
        return fail(field, "the name \"robot\" is reserved for the robot");
    }
    if !seen.insert(n.to_string()) {
        return fail(
            field,
            format!(
                "the name {n:?} is used twice (names of fixtures, drawers, handles and objects must be unique, and so must place names)"
            ),
        );
    }
    Ok(())
}

/// Most entities of each kind a scene may hold: far more than a kitchen needs, few enough that building and
/// planning stay bounded.
const MAX_FIXTURES: usize = 2000;
const MAX_OBJECTS: usize = 200;
const MAX_DRAWERS: usize = 50;

/// Fills in what follows from what the file gave: a cylinder object's bounding box as its `size`.
pub(super) fn normalize(s: &mut SceneSpec) -> Check {
    for o in &mut s.objects {
        let p = format!("object[{}]", o.name);
        match o.shape {
            None if o.size == [0.0; 3] => {
                return fail(
                    format!("{p}.size"),
                    "missing: give `size = [x, y, z]` for a box, or `shape = { cylinder = { radius = .., length = .. } }`",
                );
            }
            None => {}
            Some(sh) => {
                if o.size != [0.0; 3] {
                    return fail(format!("{p}.shape"), "give `size` (a box) or `shape`, not both");
                }
                shape(&format!("{p}.shape"), &sh)?;
                o.size = match sh {
                    ShapeSpec::Box(b) => b,
                    ShapeSpec::Cylinder { radius, length } => [2.0 * radius, 2.0 * radius, length],
                    _ => return fail(format!("{p}.shape"), "objects are boxes or cylinders"),
                };
            }
        }
    }
    Ok(())
}

pub(super) fn validate(s: &SceneSpec) -> Check {
    for (field, n, max) in [
        ("fixture", s.fixtures.len(), MAX_FIXTURES),
        ("object", s.objects.len(), MAX_OBJECTS),
        ("drawer", s.drawers.len(), MAX_DRAWERS),
    ] {
        if n > max {
            return fail(format!("[[{field}]]"), format!("{n} entries; a scene may have at most {max}"));
        }
    }
    let sim = &s.sim;
    positive("sim.dt", &[sim.dt])?;
    if sim.dt > 0.02 {
        return fail("sim.dt", format!("a time step above 0.02 s is too coarse for the arm's motors, got {}", sim.dt));
    }
    if sim.dt < 1e-4 {
        return fail(
            "sim.dt",
            format!("a time step below 0.1 ms would take hours per simulated minute, got {}", sim.dt),
        );
    }
    if sim.substeps == 0 || sim.substeps > 64 {
        return fail("sim.substeps", format!("must be between 1 and 64, got {}", sim.substeps));
    }
    finite("sim.gravity", &sim.gravity)?;
    if sim.gravity.iter().map(|g| g * g).sum::<f64>().sqrt() > 100.0 {
        return fail("sim.gravity", format!("more than 100 m/s^2 (10 g) is not plausible, got {:?}", sim.gravity));
    }
    if !(1.0..=MAX_EXTENT).contains(&sim.workspace) {
        return fail("sim.workspace", format!("must be from 1 to {MAX_EXTENT} m, got {}", sim.workspace));
    }

    let r = &s.robot;
    if r.home.is_empty() {
        return fail("robot.home", "must list one value per arm joint");
    }
    finite("robot.home", &r.home)?;
    if let Some(t) = &r.tuck {
        if t.len() != r.home.len() {
            return fail(
                "robot.tuck",
                format!("must list one value per arm joint, as robot.home does ({})", r.home.len()),
            );
        }
        finite("robot.tuck", t)?;
    }
    positive("robot.payload", &[r.payload])?;
    non_negative("robot.gripper", r.gripper)?;
    finite("robot.base.start", &r.base.start)?;
    within("robot.base.start", &r.base.start[..2], s.sim.workspace)?;
    if r.base.start[..2].iter().any(|v| v.abs() > MAX_EXTENT) {
        return fail("robot.base.start", format!("coordinates beyond {MAX_EXTENT} m are not plausible"));
    }
    positive("robot.base.chassis", &r.base.chassis)?;
    non_negative("robot.base.clearance", r.base.clearance)?;
    positive("robot.base.mass", &[r.base.mass])?;
    finite("robot.base.mount", &r.base.mount)?;
    positive("robot.base.max_speed", &[r.base.max_speed])?;
    positive("robot.base.max_yaw_rate", &[r.base.max_yaw_rate])?;
    color("robot.base.color", &r.base.color)?;
    let m = &r.motors;
    for (f, v) in [
        ("robot.motors.arm_stiffness", m.arm_stiffness),
        ("robot.motors.arm_damping", m.arm_damping),
        ("robot.motors.finger_stiffness", m.finger_stiffness),
        ("robot.motors.finger_damping", m.finger_damping),
        ("robot.motors.finger_force", m.finger_force),
        ("robot.motors.base_stiffness", m.base_stiffness),
        ("robot.motors.base_damping", m.base_damping),
        ("robot.motors.base_force", m.base_force),
    ] {
        positive(f, &[v])?;
    }

    let mut names = BTreeSet::new();
    for f in &s.fixtures {
        let p = format!("fixture[{}]", f.name);
        name(&format!("{p}.name"), &f.name, &mut names)?;
        shape(&format!("{p}.shape"), &f.shape)?;
        pose(&format!("{p}.pose"), &f.pose)?;
        within(&format!("{p}.pose.xyz"), &f.pose.xyz, s.sim.workspace)?;
        color(&format!("{p}.color"), &f.color)?;
        non_negative(&format!("{p}.friction"), f.friction)?;
    }
    for d in &s.drawers {
        let p = format!("drawer[{}]", d.name);
        name(&format!("{p}.name"), &d.name, &mut names)?;
        name(&format!("{p}.handle.name"), &d.handle.name, &mut names)?;
        pose(&format!("{p}.frame"), &d.frame)?;
        within(&format!("{p}.frame.xyz"), &d.frame.xyz, s.sim.workspace)?;
        finite(&format!("{p}.axis"), &d.axis)?;
        if d.axis.iter().map(|a| a * a).sum::<f64>() < 1e-12 {
            return fail(format!("{p}.axis"), "must not be the zero vector");
        }
        finite(&format!("{p}.limits"), &d.limits)?;
        if d.limits[0] >= d.limits[1] {
            return fail(format!("{p}.limits"), format!("lower limit must be below upper, got {:?}", d.limits));
        }
        non_negative(&format!("{p}.damping"), d.damping)?;
        non_negative(&format!("{p}.friction"), d.friction)?;
        positive(&format!("{p}.mass"), &[d.mass])?;
        finite(&format!("{p}.open"), &[d.open])?;
        if d.open < d.limits[0] || d.open > d.limits[1] {
            return fail(format!("{p}.open"), format!("{} is outside the limits {:?}", d.open, d.limits));
        }
        finite(&format!("{p}.closed_below"), &[d.closed_below])?;
        if let Some(o) = d.open_to {
            finite(&format!("{p}.open_to"), &[o])?;
            if o <= d.closed_below || o > d.limits[1] {
                return fail(
                    format!("{p}.open_to"),
                    format!("{o} must be above closed_below and within the limits {:?}", d.limits),
                );
            }
        }
        finite(&format!("{p}.interior.min"), &d.interior.min)?;
        finite(&format!("{p}.interior.max"), &d.interior.max)?;
        for k in 0..3 {
            if d.interior.min[k] >= d.interior.max[k] {
                return fail(format!("{p}.interior"), "min must be below max on every axis");
            }
        }
        if d.parts.is_empty() {
            return fail(format!("{p}.part"), "a drawer needs at least one part");
        }
        for (i, part) in d.parts.iter().enumerate() {
            shape(&format!("{p}.part[{i}].shape"), &part.shape)?;
            pose(&format!("{p}.part[{i}].pose"), &part.pose)?;
            color(&format!("{p}.part[{i}].color"), &part.color)?;
        }
        shape(&format!("{p}.handle.shape"), &d.handle.shape)?;
        pose(&format!("{p}.handle.pose"), &d.handle.pose)?;
        color(&format!("{p}.handle.color"), &d.handle.color)?;
    }
    for o in &s.objects {
        let p = format!("object[{}]", o.name);
        name(&format!("{p}.name"), &o.name, &mut names)?;
        positive(&format!("{p}.size"), &o.size)?;
        if o.size.iter().any(|v| *v > 10.0) {
            return fail(format!("{p}.size"), format!("objects above 10 m are not plausible: {:?}", o.size));
        }
        positive(&format!("{p}.mass"), &[o.mass])?;
        if o.mass > 1000.0 {
            return fail(format!("{p}.mass"), format!("{} kg is not a box a Panda can carry", o.mass));
        }
        non_negative(&format!("{p}.friction"), o.friction)?;
        pose(&format!("{p}.pose"), &o.pose)?;
        within(&format!("{p}.pose.xyz"), &o.pose.xyz, s.sim.workspace)?;
        color(&format!("{p}.color"), &o.color)?;
    }
    let fixture_names: BTreeSet<&str> = s.fixtures.iter().map(|f| f.name.as_str()).collect();
    let drawer_names: BTreeSet<&str> = s.drawers.iter().map(|d| d.name.as_str()).collect();
    // Places have their own namespace: a place may share its drawer's name.
    let mut place_names = BTreeSet::new();
    for pl in &s.places {
        let p = format!("place[{}]", pl.name);
        name(&format!("{p}.name"), &pl.name, &mut place_names)?;
        match pl.kind {
            PlaceKind::Surface => match &pl.on {
                Some(on) if fixture_names.contains(on.as_str()) => {}
                Some(on) => return fail(format!("{p}.on"), format!("no fixture named {on:?}")),
                None => return fail(format!("{p}.on"), "a surface place must name the fixture it is on"),
            },
            PlaceKind::Container | PlaceKind::Handle => match &pl.on {
                Some(on) if drawer_names.contains(on.as_str()) => {}
                Some(on) => return fail(format!("{p}.on"), format!("no drawer named {on:?}")),
                None => return fail(format!("{p}.on"), "a container or handle place must name its drawer"),
            },
            PlaceKind::Free => {
                if pl.on.is_some() {
                    return fail(format!("{p}.on"), "a free place is not on anything");
                }
            }
        }
        if let Some(r) = &pl.region {
            finite(&format!("{p}.region.min"), &r.min)?;
            finite(&format!("{p}.region.max"), &r.max)?;
            if r.min[0] >= r.max[0] || r.min[1] >= r.max[1] {
                return fail(format!("{p}.region"), "min must be below max on x and y");
            }
        }
    }
    if let Some(pddl) = &s.pddl {
        let object_names: BTreeSet<&str> = s.objects.iter().map(|o| o.name.as_str()).collect();
        let place_names: BTreeSet<&str> = s.places.iter().map(|p| p.name.as_str()).collect();
        for (k, v) in &pddl.bind {
            if v != "robot" && !object_names.contains(v.as_str()) && !place_names.contains(v.as_str()) {
                return fail(
                    format!("pddl.bind.{k}"),
                    format!("{v:?} is not \"robot\", an object or a place of this scene"),
                );
            }
        }
    }
    Ok(())
}
