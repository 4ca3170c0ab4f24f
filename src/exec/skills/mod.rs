//! The skills: what each kind of PDDL action physically does, one per file, bound to the domain's actions by
//! data ([`super::binding`]).
//!
//! - [`navigate`]: take the robot to a place: move the arm to the pre-pose of the manipulation that follows
//!   there, driving the base first when that pose cannot be reached from where it stands;
//! - [`pick`]: open, approach straight, close the fingers by motor until both touch the box, weld it to the
//!   hand, lift;
//! - [`place`]: lower until the box touches its support, release, retreat; the box settles by physics;
//! - [`drawer`]: open or close a drawer: grasp the handle (a friction grasp), pull or push along the slide
//!   axis while the drawer slides on its joint, release, retreat.
//!
//! Shared parts: [`arm`] (planned and straight arm moves, the gripper), [`track`] (the one loop in which
//! joint motors follow a timed trajectory), [`choose`] (grasps, placements, handle grasps) and [`park`]
//! (where the base stands, and driving it there).
//!
//! A manipulation skill says where the robot must be for it ([`Skill::at`]), where its hand works
//! ([`Skill::target`], for choosing a parking pose) and what pose its hand starts from ([`Skill::prepare`],
//! which `navigate` moves the arm to, and which probes a hypothetical base pose when parking).

mod arm;
mod choose;
mod drawer;
mod navigate;
mod park;
mod pick;
mod place;
mod track;

use crate::math::{DVec3, Iso};

use super::ExecError;
use super::Executor;
use super::binding::{BoundStep, Role, SkillId};
use super::constraints::Constraint;
use super::grasp::Grasp;
use super::planning::{PlanningScene, SceneOptions};
use super::world::PlaceGeometry;

/// Why an action failed: the message, whether it is a matter of reach (another base pose may help), and
/// what the next replan must not try again.
#[derive(Clone, Debug)]
pub(super) struct Failure {
    pub message: String,
    pub reach: bool,
    pub learned: Vec<Constraint>,
}

impl Failure {
    pub fn new(message: impl Into<String>) -> Failure {
        Failure { message: message.into(), reach: false, learned: Vec::new() }
    }

    /// A failure that another base pose may cure.
    pub fn reach(message: impl Into<String>) -> Failure {
        Failure { reach: true, ..Failure::new(message) }
    }

    pub fn learning(mut self, c: Constraint) -> Failure {
        self.learned.push(c);
        self
    }
}

/// A skill's failure: either the action failed (the monitor replans) or the run cannot go on.
pub(super) enum SkillError {
    Failed(Failure),
    Fatal(ExecError),
}

impl From<ExecError> for SkillError {
    fn from(e: ExecError) -> Self {
        SkillError::Fatal(e)
    }
}

impl From<Failure> for SkillError {
    fn from(f: Failure) -> Self {
        SkillError::Failed(f)
    }
}

type SkillResult = Result<String, SkillError>;

fn failed<T>(msg: impl Into<String>) -> Result<T, SkillError> {
    Err(SkillError::Failed(Failure::new(msg)))
}

/// A manipulation prepared for the action that follows: where the hand goes.
#[derive(Clone, Debug)]
pub(super) enum Pending {
    Pick { item: String, grasp: Grasp },
    Place { item: String, tcp: Iso, support: String },
    Handle { drawer: String, grasp: Grasp },
}

/// A prepared manipulation: the pending hand pose, the arm configuration at its pre-pose, and what it is.
pub(super) struct Prepared {
    pub pending: Pending,
    pub q: Vec<f64>,
    pub what: String,
}

/// Where a grasp, placement or handle grasp is looked for: the arm's root (None: where the base has it now),
/// IK restarts, drawer openings to assume instead of the simulated ones, and whether a search that finds
/// nothing should say what blocks the hand.
#[derive(Clone, Debug, Default)]
pub(super) struct Probe {
    pub arm_root: Option<Iso>,
    pub restarts: usize,
    pub drawers: Vec<(String, f64)>,
    pub explain: bool,
}

impl Probe {
    /// From where the base stands, for the move that follows.
    fn here() -> Probe {
        Probe { restarts: IK_RESTARTS, explain: true, ..Default::default() }
    }

    /// From a hypothetical parking pose (the arm's root there).
    fn at(root: Iso) -> Probe {
        Probe { arm_root: Some(root), restarts: PROBE_RESTARTS, ..Default::default() }
    }
}

/// A skill: the physical meaning of one kind of action.
pub(super) trait Skill {
    fn id(&self) -> SkillId;

    /// The place the robot must have navigated to for this step (`None`: anywhere).
    fn at<'s>(&self, _step: &'s BoundStep) -> Option<&'s str> {
        None
    }

    /// Where the hand works (world), for choosing where the base parks.
    fn target(&self, _ex: &Executor<'_>, _step: &BoundStep) -> Option<DVec3> {
        None
    }

    /// The hand's pre-pose for this step, computed on the current state as seen from `probe`'s base pose.
    /// `Ok(None)`: nothing to prepare.
    fn prepare(
        &self,
        _ex: &mut Executor<'_>,
        _step: &BoundStep,
        _rest: &[BoundStep],
        _probe: &Probe,
    ) -> Result<Option<Prepared>, Failure> {
        Ok(None)
    }

    /// Carries the step out. `rest` is the remainder of the plan.
    fn run(&self, ex: &mut Executor<'_>, step: &BoundStep, rest: &[BoundStep]) -> SkillResult;
}

/// The registry: the skill of each identity.
pub(super) fn skill(id: SkillId) -> &'static dyn Skill {
    match id {
        SkillId::Navigate => &navigate::Navigate,
        SkillId::Pick => &pick::Pick,
        SkillId::Place => &place::Place,
        SkillId::OpenDrawer => &drawer::Drawer { open: true },
        SkillId::CloseDrawer => &drawer::Drawer { open: false },
    }
}

/// IK restarts for the skills' own queries and for probing parking poses.
const IK_RESTARTS: usize = 20;
const PROBE_RESTARTS: usize = 6;
/// Speed of straight approach moves, as a fraction of the joint limits.
const APPROACH_SPEED: f64 = 0.12;

impl Executor<'_> {
    /// Runs one plan step's skill. A failure carries what the replan must avoid.
    pub(super) fn perform(&mut self, step: &BoundStep, rest: &[BoundStep]) -> Result<String, Failure> {
        self.placement_note = None;
        self.blocked_note = None;
        let s = skill(step.skill);
        tracing::debug!("{step}: the {} skill", s.id().name());
        let r = s.run(self, step, rest);
        self.allowed.bodies.clear();
        match r {
            Ok(d) => Ok(d),
            Err(SkillError::Failed(f)) => Err(f),
            Err(SkillError::Fatal(e)) => {
                let m = e.to_string();
                self.fatal = Some(e);
                Err(Failure::new(m))
            }
        }
    }

    /// Moves the arm to `step`'s pre-pose and leaves it pending for the step: from where the base stands if
    /// the pose is reachable there, otherwise after driving the base to a parking pose from which it is.
    pub(super) fn approach(
        &mut self,
        name: Option<&str>,
        step: &BoundStep,
        rest: &[BoundStep],
    ) -> Result<Option<String>, SkillError> {
        let s = skill(step.skill);
        // From here (a second IK goal if the first has no path), else from another base pose.
        let why = match self.prepare_and_move(s, name, step, rest, 2)? {
            Ok(what) => return Ok(what),
            Err(why) => why,
        };
        tracing::debug!("{step}: {} from here; moving the base", why.message);
        self.repark(step, rest, &why)?;
        self.prepare_and_move(s, name, step, rest, 1)?.map_err(SkillError::Failed)
    }

    /// Prepares `step` from where the base stands and moves the arm to its pre-pose, trying up to `attempts`
    /// preparations while the path planner finds no path. The inner `Err` is a failure of reach (another base
    /// pose may help); the outer one anything else.
    fn prepare_and_move(
        &mut self,
        s: &dyn Skill,
        name: Option<&str>,
        step: &BoundStep,
        rest: &[BoundStep],
        attempts: usize,
    ) -> Result<Result<Option<String>, Failure>, SkillError> {
        let mut last = Failure::reach(format!("{step} cannot be prepared"));
        for _ in 0..attempts {
            let p = match s.prepare(self, step, rest, &Probe::here()) {
                Ok(None) => return Ok(Ok(None)),
                Ok(Some(p)) => p,
                Err(f) if f.reach => return Ok(Err(f)),
                Err(f) => return Err(f.into()),
            };
            let name = name.map_or_else(|| format!("to {}", p.what), str::to_string);
            match self.move_to(&name, &p.q, &SceneOptions::default()) {
                Ok(()) => {
                    self.pending = Some(p.pending);
                    return Ok(Ok(Some(p.what)));
                }
                Err(SkillError::Failed(f)) if f.reach => last = f,
                Err(e) => return Err(e),
            }
        }
        Ok(Err(last))
    }

    /// The manipulation `navigate` prepared for `step`, or, when it prepared none for it, one prepared and
    /// approached now (`name` names the move).
    fn prepared_for(
        &mut self,
        step: &BoundStep,
        rest: &[BoundStep],
        name: &str,
        is_for: impl Fn(&Pending) -> bool,
    ) -> Result<Pending, SkillError> {
        if !self.pending.as_ref().is_some_and(&is_for) {
            self.approach(Some(name), step, rest)?;
        }
        match self.pending.take() {
            Some(p) if is_for(&p) => Ok(p),
            _ => failed(format!("nothing was prepared for {step}")),
        }
    }

    fn planning(&self, opts: &SceneOptions) -> PlanningScene {
        PlanningScene::new(self.scene, &self.sim, &self.geometry, opts)
    }

    /// The scene object a PDDL item is bound to.
    fn item_of(&self, pddl: &str) -> Result<String, Failure> {
        self.world
            .items
            .get(pddl)
            .cloned()
            .ok_or_else(|| Failure::new(format!("`{pddl}` is not bound to a movable object")))
    }

    /// The drawer of a PDDL place (a drawer's interior or its handle).
    fn drawer_of(&self, place: &str) -> Option<String> {
        match &self.world.places.get(place)?.geometry {
            PlaceGeometry::Container { drawer } | PlaceGeometry::Handle { drawer } => Some(drawer.clone()),
            _ => None,
        }
    }

    /// The scene entity an item in a PDDL place rests on.
    fn support_of(&self, place: &str) -> Option<String> {
        let p = self.world.places.get(place)?;
        match &p.geometry {
            PlaceGeometry::Surface { .. } => self.scene.place(&p.name).and_then(|s| s.on.clone()),
            PlaceGeometry::Container { drawer } => Some(drawer.clone()),
            _ => None,
        }
    }

    /// Where the plan puts `item_pddl` next (the `to` of its next placement).
    fn destination(item_pddl: &str, rest: &[BoundStep]) -> Option<String> {
        rest.iter()
            .find(|s| s.skill == SkillId::Place && s.role(Role::Object) == Some(item_pddl))
            .and_then(|s| s.role(Role::To).map(str::to_string))
    }

    fn sim_tcp_offset(&self) -> Iso {
        self.sim.hand_pose().inverse() * self.sim.tcp_pose()
    }
}
