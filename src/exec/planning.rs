//! The planning view of the current simulated state: the arm's collision model (with the base chassis and the
//! grasped box attached to the hand) against the scene as it is now (drawers at their openings, boxes where
//! they rest), in the arm's root frame; and the queries the skills make of it: collision-free IK for a world
//! TCP pose, joint-space paths, straight Cartesian moves.

use rand_chacha::ChaCha8Rng;

use crate::collision::checker::Clearances;
use crate::collision::{CollisionChecker, RobotGeometry, environment_from};
use crate::math::{DVec3, Iso};
use crate::motion::ik::{CartesianOptions, IkOptions, cartesian_path, solve_ik};
use crate::motion::{
    Budget, JointSpace, MotionValidator, Path, PlanError, PlannerKind, Query, ValidityChecker, simplify,
};
use crate::robot::{HAND_LINK, RobotModel};
use crate::scene::Scene;
use crate::sim::Sim;

/// Collision margin while planning (m): the physical robot is never closer than this to a fixture.
pub const PLANNING_MARGIN: f32 = 0.01;
/// Edge checking resolution (rad).
pub const RESOLUTION: f64 = 0.03;
/// A planner's search tree as edges (for drawing).
pub type TreeEdges = Vec<(Vec<f64>, Vec<f64>)>;

/// A query's budget: counted, not timed, so a run's outcome does not depend on the machine's load. A goal
/// the planner cannot reach within it is given up for another (another IK solution, another base pose).
pub const QUERY_BUDGET: Budget = Budget { max_iterations: 50_000, time_limit: None };

/// Joint-space distance from a start or goal within which the margin may be waived (rad).
pub const RELAXED_RADIUS: f64 = 0.25;

/// The margin checker, except near the two ends of a query, where the tight one decides.
struct EndpointsRelaxed<'a> {
    margin: &'a CollisionChecker,
    tight: &'a CollisionChecker,
    ends: [Vec<f64>; 2],
}

impl EndpointsRelaxed<'_> {
    fn pick(&self, q: &[f64]) -> &CollisionChecker {
        if self.ends.iter().any(|e| JointSpace::distance(e, q) < RELAXED_RADIUS) { self.tight } else { self.margin }
    }

    /// The checker that judges every configuration of a batch, if one does (else they go one by one).
    fn single_checker(&self, dof: usize, qs: &[f64]) -> Option<&CollisionChecker> {
        let c = self.pick(qs.get(..dof)?);
        qs.chunks_exact(dof.max(1)).take(crate::motion::BATCH).all(|q| std::ptr::eq(self.pick(q), c)).then_some(c)
    }
}

impl ValidityChecker for EndpointsRelaxed<'_> {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.pick(q).is_free(q)
    }

    fn valid_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        match self.single_checker(dof, qs) {
            Some(c) => c.free_mask(dof, qs),
            None => crate::motion::valid_one_by_one(self, dof, qs),
        }
    }

    fn all_valid(&self, dof: usize, qs: &[f64]) -> bool {
        match self.single_checker(dof, qs) {
            Some(c) => c.all_free(dof, qs),
            None => qs.chunks_exact(dof.max(1)).take(crate::motion::BATCH).all(|q| self.is_valid(q)),
        }
    }

    /// Always the margin checker's answers, the stricter: an edge proved free with the margin is free with
    /// whichever checker judges each of its configurations.
    fn valid_mask_swept(&self, dof: usize, qs: &[f64], step: &[f64], reach: f64) -> Option<u32> {
        ValidityChecker::valid_mask_swept(self.margin, dof, qs, step, reach)
    }

    fn valid_mask_swept_along(&self, a: &[f64], b: &[f64], ts: &[f64], step: &[f64], reach: f64) -> Option<u32> {
        ValidityChecker::valid_mask_swept_along(self.margin, a, b, ts, step, reach)
    }

    fn lever_arms(&self) -> Option<&[f64]> {
        Some(&self.margin.robot().lever_arms)
    }

    fn has_clearance(&self) -> bool {
        true
    }

    fn link_clearances(&self, q: &[f64], cap: f32, out: &mut Clearances) -> bool {
        self.pick(q).link_clearances(q, cap, out)
    }

    fn link_clearances_batch(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        match self.single_checker(dof, qs) {
            Some(c) => c.link_clearances_batch(dof, qs, cap, outs),
            None => crate::motion::clearances_one_by_one(self, dof, qs, cap, outs),
        }
    }

    fn self_pairs(&self) -> &[(u16, u16)] {
        ValidityChecker::self_pairs(self.margin)
    }
}

/// The arm's collision world at one moment.
pub struct PlanningScene {
    /// The arm's root (panda_link0) in the world.
    pub arm_root: Iso,
    pub checker: CollisionChecker,
    /// The same without margin (for the final approach to contacts).
    pub tight: CollisionChecker,
    pub space: JointSpace,
}

/// Which scene entities to leave out of the environment, how wide the fingers are, and hypothetical changes
/// (another base pose, other drawer openings, a box in the hand) for probing what would be reachable.
#[derive(Clone, Debug, Default)]
pub struct SceneOptions {
    pub exclude: Vec<String>,
    /// Finger opening for the collision model (None: the simulated fingers' current opening).
    pub opening: Option<f64>,
    /// The arm's root in the world (None: where the simulated base has it now).
    pub arm_root: Option<Iso>,
    /// Drawer openings to use instead of the simulated ones.
    pub drawers: Vec<(String, f64)>,
    /// A box to treat as held: (object, its pose in the hand frame). Defaults to the grasped object.
    pub held: Option<(String, Iso)>,
    /// Shrink the held box's model by this much on every side (m): for the last part of a placement, where
    /// the box comes to rest millimetres above its support and its sphere cover would reach into it.
    pub held_shrink: f64,
}

impl PlanningScene {
    /// The robot's collision model with the base chassis, built once per run (the self-collision pairs take a
    /// few thousand samples to find).
    pub fn robot_geometry(scene: &Scene, model: &RobotModel) -> RobotGeometry {
        let b = &scene.spec.robot.base;
        let chassis_center =
            Iso::from_translation(DVec3::new(0.0, 0.0, b.clearance + b.chassis[2] / 2.0) - DVec3::from_array(b.mount));
        RobotGeometry::new(model, 0.04, Some((chassis_center, b.chassis)))
            .expect("the robot model was checked when the simulation was built")
    }

    /// Builds the planning world from the simulation's current state and the robot's collision model.
    pub fn new(scene: &Scene, sim: &Sim, robot: &RobotGeometry, opts: &SceneOptions) -> PlanningScene {
        let arm_root = opts.arm_root.unwrap_or_else(|| sim.arm_root_pose());
        let held: Option<(String, Iso)> = opts.held.clone().or_else(|| {
            let g = sim.grasped()?;
            Some((g.to_string(), sim.hand_pose().inverse() * sim.body_pose(g).ok()?))
        });
        let grasped = held.as_ref().map(|h| h.0.clone());
        let prims = scene.world_primitives(
            |d| {
                opts.drawers
                    .iter()
                    .find(|(n, _)| n == d)
                    .map(|(_, o)| *o)
                    .unwrap_or_else(|| sim.drawer_position(d).unwrap_or(0.0))
            },
            |o| {
                if grasped.as_deref() == Some(o) || opts.exclude.iter().any(|e| e == o) {
                    None
                } else {
                    sim.body_pose(o).ok()
                }
            },
        );
        let prims: Vec<_> = prims.into_iter().filter(|(n, _, _)| !opts.exclude.iter().any(|e| e == n)).collect();
        let env = environment_from(&prims, &arm_root);
        let opening = opts.opening.unwrap_or_else(|| {
            let f = sim.finger_positions();
            0.5 * (f[0] + f[1])
        });
        let mut geometry = robot.clone();
        geometry.set_opening(opening);
        if let Some((g, rel)) = &held
            && let Ok(size) = sim.object_size(g)
        {
            let h = |i: usize| (size[i] / 2.0 - opts.held_shrink).max(0.002);
            geometry.attach_box(g, HAND_LINK, rel, [h(0), h(1), h(2)]);
        }
        let space = JointSpace::new(&geometry.limits);
        let checker = CollisionChecker::new(geometry.clone(), env.clone(), PLANNING_MARGIN);
        let tight = CollisionChecker::new(geometry, env, 0.0);
        PlanningScene { arm_root, checker, tight, space }
    }

    /// A world pose in the arm's root frame.
    pub fn to_root(&self, world: &Iso) -> Iso {
        self.arm_root.inverse() * *world
    }

    /// A collision-free configuration with the TCP at a world pose (with margin unless `tight`).
    pub fn ik(
        &self,
        model: &RobotModel,
        tcp_world: &Iso,
        seed: &[f64],
        restarts: usize,
        rng: &mut ChaCha8Rng,
        tight: bool,
    ) -> Option<Vec<f64>> {
        let target = self.to_root(tcp_world);
        let opts = IkOptions { restarts, ..Default::default() };
        let checker = if tight { &self.tight } else { &self.checker };
        solve_ik(&model.chain, &target, seed, &opts, rng, Some(checker)).ok().map(|s| s.q)
    }

    /// A simplified collision-free joint path.
    ///
    /// Kept [`PLANNING_MARGIN`] from everything where possible. A start or goal closer than that (a hand just
    /// off a released box, a pre-grasp near a wall) gets the margin waived within [`RELAXED_RADIUS`] of it
    /// only; if that finds nothing, the whole path is planned without margin. The start is the simulated
    /// arm's configuration: a joint a hair past its limit (the motors' limit rows are springs too) is taken
    /// at the limit.
    pub fn plan(
        &self,
        kind: PlannerKind,
        start: &[f64],
        goal: &[f64],
        rng: &mut ChaCha8Rng,
        record_tree: bool,
        cancel: &std::sync::atomic::AtomicBool,
    ) -> Result<(Path, TreeEdges), PlanError> {
        let start = &self.space.clamp(start)[..];
        if let Some(c) = self.tight.contact(start) {
            return Err(PlanError::InvalidStart(c.to_string()));
        }
        let run = |validity: &dyn ValidityChecker, rng: &mut ChaCha8Rng| {
            let motion = MotionValidator::new(validity, RESOLUTION);
            let goals = vec![goal.to_vec()];
            let q = Query { start, goals: &goals, budget: QUERY_BUDGET, record_tree, cancel: Some(cancel) };
            let mut planner = kind.build(&self.space);
            let (path, stats) = planner.solve(&self.space, &motion, &q, rng)?;
            let (path, _) = simplify::simplify(&path, &motion, rng, None);
            Ok::<_, PlanError>((path, stats.tree_edges))
        };
        if self.checker.is_free(start) && self.checker.is_free(goal) {
            return run(&self.checker, rng);
        }
        let relaxed =
            EndpointsRelaxed { margin: &self.checker, tight: &self.tight, ends: [start.to_vec(), goal.to_vec()] };
        match run(&relaxed, rng) {
            Ok(p) => Ok(p),
            Err(_) => run(&self.tight, rng),
        }
    }

    /// A straight TCP move to a world pose, checked against the scene (tight: no margin).
    pub fn cartesian(&self, model: &RobotModel, start: &[f64], tcp_world: &Iso, check: bool) -> Option<Path> {
        let target = self.to_root(tcp_world);
        let opts = CartesianOptions { step: 0.005, ..Default::default() };
        let v: Option<&dyn crate::motion::ValidityChecker> = if check { Some(&self.tight) } else { None };
        cartesian_path(&model.chain, start, &target, &opts, v).ok()
    }

    /// The TCP in the world at a configuration.
    pub fn tcp_world(&self, model: &RobotModel, q: &[f64]) -> Iso {
        self.arm_root * model.chain.tip_pose(q)
    }
}
