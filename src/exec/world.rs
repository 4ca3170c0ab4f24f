//! The task's view of the world: which scene entity each PDDL object is (bindings), the geometry of named
//! places (surface regions, drawer interiors, handles), and perception, which reads the symbolic state off the
//! simulation (where each box rests, whether the hand holds it, whether a drawer is closed).
//!
//! Which domain predicates are the perceived facts (`robot-at`, `hand-empty`, `holding`, `in`, `full`,
//! `closed`, by whatever names the domain gives them) comes from the task's binding ([`super::binding`]); any
//! other predicate is static (given by the problem).

use std::collections::BTreeMap;

use crate::math::{DVec3, Iso};
use crate::pddl::ast::{Atom, Domain, Problem, Term};
use crate::scene::{PlaceKind, Scene, ShapeSpec};
use crate::sim::Sim;

use super::ExecError;
use super::binding::{Fluent, PredicateBinding};

/// Geometry of a named place.
#[derive(Clone, Debug)]
pub enum PlaceGeometry {
    /// The top face of a fixture: items rest on it within the xy rectangle.
    Surface { top: f64, min: [f64; 2], max: [f64; 2] },
    /// A drawer's interior (drawer frame); its world pose follows the drawer.
    Container { drawer: String },
    /// A drawer's handle.
    Handle { drawer: String },
    /// Free space.
    Free,
}

/// A named place.
#[derive(Clone, Debug)]
pub struct Place {
    pub name: String,
    pub geometry: PlaceGeometry,
}

/// PDDL objects bound to scene entities, and the places' geometry.
#[derive(Clone, Debug)]
pub struct World {
    /// The robot's PDDL name (a domain whose facts do not name the robot needs none).
    pub robot: Option<String>,
    /// PDDL object -> scene object (movable boxes).
    pub items: BTreeMap<String, String>,
    /// PDDL object -> place.
    pub places: BTreeMap<String, Place>,
    /// The static facts of the problem (predicates perception does not read).
    pub static_facts: Vec<Atom>,
    /// Which domain predicate is each perceived fact.
    pub predicates: PredicateBinding,
}

/// World-frame axis-aligned bounds of a primitive at a pose ([`ShapeSpec::world_aabb`]).
pub fn world_aabb(shape: &ShapeSpec, pose: &Iso) -> (DVec3, DVec3) {
    shape.world_aabb(pose)
}

impl World {
    /// Binds the problem's objects to the scene: `[pddl.bind]` entries first, then objects whose name is a
    /// scene object or place. Fails naming the first object that stays unbound.
    pub fn new(
        scene: &Scene,
        domain: &Domain,
        problem: &Problem,
        predicates: &PredicateBinding,
    ) -> Result<World, ExecError> {
        let bind = scene.spec.pddl.as_ref().map(|p| p.bind.clone()).unwrap_or_default();
        let mut robot = None;
        // The robot's type: `robot`, or whatever the perceived facts take as their robot argument.
        let robot_type = [(Fluent::At, 2), (Fluent::Holding, 2), (Fluent::HandEmpty, 1)]
            .iter()
            .find_map(|(f, n)| {
                let (name, arity) = predicates.get(*f)?;
                if arity != *n {
                    return None;
                }
                domain.predicate(name)?.params.first().map(|p| p.ty.clone())
            })
            .filter(|t| t != "object")
            .unwrap_or_else(|| "robot".to_string());
        let mut items = BTreeMap::new();
        let mut places = BTreeMap::new();
        for o in &problem.objects {
            let target = bind.get(&o.name).cloned().unwrap_or_else(|| o.name.clone());
            if target == "robot" || (!bind.contains_key(&o.name) && domain.is_subtype(&o.ty, &robot_type)) {
                robot = Some(o.name.clone());
            } else if scene.object(&target).is_some() {
                items.insert(o.name.clone(), target);
            } else if let Some(p) = scene.place(&target) {
                let geometry = match p.kind {
                    PlaceKind::Surface => {
                        let f = scene
                            .fixture(p.on.as_deref().unwrap_or_default())
                            .ok_or_else(|| ExecError::Binding(format!("place {} has no fixture", p.name)))?;
                        let (lo, hi) = world_aabb(&f.shape, &f.pose.iso());
                        let (mut min, mut max) = ([lo.x, lo.y], [hi.x, hi.y]);
                        if let Some(r) = &p.region {
                            min = [min[0].max(r.min[0]), min[1].max(r.min[1])];
                            max = [max[0].min(r.max[0]), max[1].min(r.max[1])];
                        }
                        PlaceGeometry::Surface { top: hi.z, min, max }
                    }
                    PlaceKind::Container => PlaceGeometry::Container { drawer: p.on.clone().unwrap_or_default() },
                    PlaceKind::Handle => PlaceGeometry::Handle { drawer: p.on.clone().unwrap_or_default() },
                    PlaceKind::Free => PlaceGeometry::Free,
                };
                places.insert(o.name.clone(), Place { name: p.name.clone(), geometry });
            } else {
                return Err(ExecError::Binding(format!(
                    "PDDL object `{}` is not bound to the scene: add `{} = \"<object or place>\"` under [pddl.bind] in {}",
                    o.name,
                    o.name,
                    scene.path.display()
                )));
            }
        }
        let needs_robot = [Fluent::At, Fluent::Holding].iter().any(|f| predicates.get(*f).is_some_and(|(_, n)| n == 2))
            || predicates.get(Fluent::HandEmpty).is_some_and(|(_, n)| n == 1);
        if robot.is_none() && needs_robot {
            return Err(ExecError::Binding(format!(
                "{}: the problem has no robot object: declare one of type robot, or bind one with `<name> = \"robot\"` under [pddl.bind] in {}",
                problem.file,
                scene.path.display()
            )));
        }
        let static_facts = problem.init.iter().filter(|a| predicates.fluent_of(&a.pred).is_none()).cloned().collect();
        Ok(World { robot, items, places, static_facts, predicates: predicates.clone() })
    }

    /// The PDDL name of a scene object.
    pub fn item_name(&self, scene_object: &str) -> Option<&str> {
        self.items.iter().find(|(_, v)| *v == scene_object).map(|(k, _)| k.as_str())
    }

    /// The interior of a drawer in the world at its current opening: (pose of the drawer frame, min, max) in
    /// the drawer frame.
    pub fn drawer_interior(scene: &Scene, sim: &Sim, drawer: &str) -> Option<(Iso, DVec3, DVec3)> {
        let d = scene.drawer(drawer)?;
        let pose = sim.drawer_pose(drawer).ok()?;
        Some((pose, DVec3::from_array(d.interior.min), DVec3::from_array(d.interior.max)))
    }

    /// The PDDL place an object rests in or on, if any: a container when its centre is inside the drawer's
    /// interior, a surface when its bottom is on the top face and its centre over the region.
    pub fn place_of(&self, scene: &Scene, sim: &Sim, object: &str) -> Option<String> {
        let size = sim.object_size(object).ok()?;
        let pose = sim.body_pose(object).ok()?;
        let (lo, _) = world_aabb(&ShapeSpec::Box(size), &pose);
        let c = pose.translation;
        for (pddl, p) in &self.places {
            let inside = match &p.geometry {
                PlaceGeometry::Surface { top, min, max } => {
                    (lo.z - top).abs() < 0.015 && c.x >= min[0] && c.x <= max[0] && c.y >= min[1] && c.y <= max[1]
                }
                PlaceGeometry::Container { drawer } => match Self::drawer_interior(scene, sim, drawer) {
                    Some((f, mn, mx)) => {
                        let l = f.inverse().transform_point(c);
                        l.x >= mn.x
                            && l.x <= mx.x
                            && l.y >= mn.y
                            && l.y <= mx.y
                            && l.z >= mn.z - 0.01
                            && l.z <= mx.z + 0.05
                    }
                    None => false,
                },
                _ => false,
            };
            if inside {
                return Some(pddl.clone());
            }
        }
        None
    }

    /// The symbolic state read off the simulation. `robot_place` is where the last motion left the robot
    /// (perception does not localise the hand among places).
    pub fn perceive(&self, scene: &Scene, sim: &Sim, robot_place: &str) -> Vec<Atom> {
        let mut facts = self.static_facts.clone();
        // A fact of a fluent the domain has, with the robot first where the predicate takes it.
        let mut push = |f: Fluent, args: &[&str]| {
            let Some((pred, arity)) = self.predicates.get(f) else { return };
            let mut all: Vec<&str> = Vec::new();
            if arity > args.len() {
                let Some(r) = self.robot.as_deref() else { return };
                all.push(r);
            }
            all.extend_from_slice(args);
            facts.push(Atom {
                pred: pred.to_string(),
                args: all.iter().map(|a| Term::Obj(a.to_string())).collect(),
                pos: Default::default(),
            });
        };
        push(Fluent::At, &[robot_place]);
        match sim.grasped().and_then(|g| self.item_name(g)) {
            Some(item) => push(Fluent::Holding, &[item]),
            None => push(Fluent::HandEmpty, &[]),
        }
        let mut full = std::collections::BTreeSet::new();
        for (item, obj) in &self.items {
            if sim.grasped() == Some(obj.as_str()) {
                continue;
            }
            if let Some(p) = self.place_of(scene, sim, obj) {
                push(Fluent::In, &[item, &p]);
                full.insert(p);
            }
        }
        for p in full {
            push(Fluent::Full, &[&p]);
        }
        for (pddl, p) in &self.places {
            if let PlaceGeometry::Container { drawer } = &p.geometry
                && sim.drawer_closed(drawer).unwrap_or(false)
            {
                push(Fluent::Closed, &[pddl]);
            }
        }
        facts
    }

    /// The named places nearest an object, with their distances (m), nearest first.
    pub fn nearest_places(&self, scene: &Scene, sim: &Sim, object: &str) -> Vec<(String, f64)> {
        let Ok(pose) = sim.body_pose(object) else { return Vec::new() };
        let c = pose.translation;
        let mut v: Vec<(String, f64)> = self
            .places
            .iter()
            .filter_map(|(pddl, p)| {
                let d = match &p.geometry {
                    PlaceGeometry::Surface { top, min, max } => {
                        let q = DVec3::new(c.x.clamp(min[0], max[0]), c.y.clamp(min[1], max[1]), *top);
                        (c - q).length()
                    }
                    PlaceGeometry::Container { drawer } => {
                        let (f, mn, mx) = Self::drawer_interior(scene, sim, drawer)?;
                        let l = f.inverse().transform_point(c);
                        (l - l.clamp(mn, mx)).length()
                    }
                    _ => return None,
                };
                Some((pddl.clone(), d))
            })
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v
    }
}

/// Formats atoms as `(pred a b)` strings, sorted.
pub fn format_facts(facts: &[Atom]) -> Vec<String> {
    let mut v: Vec<String> = facts
        .iter()
        .map(|a| {
            let args: Vec<String> = a
                .args
                .iter()
                .map(|t| match t {
                    Term::Obj(o) => o.clone(),
                    Term::Var(v) => format!("?{v}"),
                })
                .collect();
            if args.is_empty() { format!("({})", a.pred) } else { format!("({} {})", a.pred, args.join(" ")) }
        })
        .collect();
    v.sort();
    v.dedup();
    v
}
