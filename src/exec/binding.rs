//! Which skill each PDDL action runs, which action parameter fills each of the skill's roles, and which
//! domain predicate is each fact that perception reads off the simulation.
//!
//! Everything here is data: the scene's `[pddl.actions.NAME]` and `[pddl.predicates]` tables say it, and what
//! they leave out is inferred from the domain. An action runs the skill whose signature its effects show
//! (it adds `holding`: pick; it adds `in`: place; it adds `robot-at`: navigate; it deletes or adds `closed`:
//! open or close a drawer), and the roles are the parameters in those effects. So a domain that names its
//! actions `move`/`grasp`/`release` or orders their parameters differently needs no mapping at all; one whose
//! effects do not say enough names its skill and roles in the scene. Anything that cannot be bound is an
//! error when the task loads, before the robot moves, naming the action or predicate and what to write.

use std::collections::BTreeMap;

use crate::pddl::PlanStep;
use crate::pddl::ast::{Action, Domain, Literal, Term};
use crate::scene::format::{ActionMapSpec, PredicateMapSpec};

/// The skills the executor has, one per file in `exec/skills`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkillId {
    Navigate,
    Pick,
    Place,
    OpenDrawer,
    CloseDrawer,
}

impl SkillId {
    pub const ALL: [SkillId; 5] =
        [SkillId::Navigate, SkillId::Pick, SkillId::Place, SkillId::OpenDrawer, SkillId::CloseDrawer];

    /// The skill's name in scene files.
    pub fn name(self) -> &'static str {
        match self {
            SkillId::Navigate => "navigate",
            SkillId::Pick => "pick",
            SkillId::Place => "place",
            SkillId::OpenDrawer => "open-drawer",
            SkillId::CloseDrawer => "close-drawer",
        }
    }

    pub fn from_name(name: &str) -> Option<SkillId> {
        SkillId::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The roles the skill cannot do without.
    pub fn required(self) -> &'static [Role] {
        match self {
            SkillId::Navigate => &[Role::To],
            SkillId::Pick => &[Role::Object],
            SkillId::Place => &[Role::Object, Role::To],
            SkillId::OpenDrawer | SkillId::CloseDrawer => &[Role::Drawer],
        }
    }

    /// The perceived facts the skill's effects are checked against.
    pub fn needs(self) -> &'static [Fluent] {
        match self {
            SkillId::Navigate => &[Fluent::At],
            SkillId::Pick | SkillId::Place => &[Fluent::In, Fluent::Holding],
            SkillId::OpenDrawer | SkillId::CloseDrawer => &[Fluent::Closed],
        }
    }

    /// Whether the skill moves the hand to something (navigate prepares it).
    pub fn manipulates(self) -> bool {
        self != SkillId::Navigate
    }
}

/// A parameter role of a skill.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    Robot,
    /// The box picked or placed.
    Object,
    /// Where it comes from (pick) or the robot comes from (navigate).
    From,
    /// Where it goes (place) or the robot goes (navigate).
    To,
    Drawer,
    Handle,
}

impl Role {
    pub const ALL: [Role; 6] = [Role::Robot, Role::Object, Role::From, Role::To, Role::Drawer, Role::Handle];

    pub fn name(self) -> &'static str {
        match self {
            Role::Robot => "robot",
            Role::Object => "object",
            Role::From => "from",
            Role::To => "to",
            Role::Drawer => "drawer",
            Role::Handle => "handle",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// A fact perception reads off the simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Fluent {
    /// `(robot-at [robot] place)`: where the robot last went.
    At,
    /// `(hand-empty [robot])`.
    HandEmpty,
    /// `(holding [robot] item)`.
    Holding,
    /// `(in item holder)`: the item rests in or on the holder.
    In,
    /// `(full holder)`: something rests in or on it.
    Full,
    /// `(closed drawer)`.
    Closed,
}

impl Fluent {
    pub const ALL: [Fluent; 6] =
        [Fluent::At, Fluent::HandEmpty, Fluent::Holding, Fluent::In, Fluent::Full, Fluent::Closed];

    /// The key in `[pddl.predicates]` and the kitchen domain's predicate name.
    pub fn key(self) -> &'static str {
        match self {
            Fluent::At => "robot-at",
            Fluent::HandEmpty => "hand-empty",
            Fluent::Holding => "holding",
            Fluent::In => "in",
            Fluent::Full => "full",
            Fluent::Closed => "closed",
        }
    }

    /// The arities the fact may have: with or without the robot as its first argument.
    fn arities(self) -> &'static [usize] {
        match self {
            Fluent::At => &[1, 2],
            Fluent::HandEmpty => &[0, 1],
            Fluent::Holding => &[1, 2],
            Fluent::In => &[2],
            Fluent::Full | Fluent::Closed => &[1],
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Why the task cannot be bound to the skills.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BindingError(pub String);

/// The predicates of the domain that are the perceived facts (by fluent), with their arities.
#[derive(Clone, Debug, Default)]
pub struct PredicateBinding {
    names: [Option<(String, usize)>; 6],
}

impl PredicateBinding {
    /// The domain predicate for a fluent, with its arity.
    pub fn get(&self, f: Fluent) -> Option<(&str, usize)> {
        self.names[f.index()].as_ref().map(|(n, a)| (n.as_str(), *a))
    }

    /// The fluent a domain predicate is.
    pub fn fluent_of(&self, pred: &str) -> Option<Fluent> {
        Fluent::ALL.into_iter().find(|f| self.get(*f).is_some_and(|(n, _)| n == pred))
    }

    /// The perceived predicates' names, for messages.
    pub fn describe(&self) -> String {
        Fluent::ALL
            .iter()
            .filter_map(|f| {
                self.get(*f).map(|(n, _)| if n == f.key() { n.to_string() } else { format!("{n} ({})", f.key()) })
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// One action's skill and the parameter index of each role.
#[derive(Clone, Debug)]
pub struct ActionBinding {
    pub action: String,
    pub skill: SkillId,
    roles: [Option<usize>; 6],
}

impl ActionBinding {
    /// The parameter index of a role.
    pub fn param(&self, r: Role) -> Option<usize> {
        self.roles[r.index()]
    }
}

/// The whole task's binding.
#[derive(Clone, Debug)]
pub struct TaskBinding {
    pub actions: BTreeMap<String, ActionBinding>,
    pub predicates: PredicateBinding,
}

/// A plan step with its skill and the objects in its roles.
#[derive(Clone, Debug)]
pub struct BoundStep {
    pub step: PlanStep,
    pub skill: SkillId,
    args: [Option<String>; 6],
}

impl BoundStep {
    /// The PDDL object in a role.
    pub fn role(&self, r: Role) -> Option<&str> {
        self.args[r.index()].as_deref()
    }

    /// The object in a role, or a message naming the missing role.
    pub fn require(&self, r: Role) -> Result<&str, String> {
        self.role(r)
            .ok_or_else(|| format!("{} has no `{}` role for its {} skill", self.step, r.name(), self.skill.name()))
    }
}

impl std::fmt::Display for BoundStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.step.fmt(f)
    }
}

fn var(t: &Term) -> Option<&str> {
    match t {
        Term::Var(v) => Some(v.as_str()),
        Term::Obj(_) => None,
    }
}

impl TaskBinding {
    /// Binds the domain's predicates and actions, from the scene's tables where they say it and by inference
    /// where they do not. `file` names the scene for messages.
    pub fn new(
        domain: &Domain,
        actions: &BTreeMap<String, ActionMapSpec>,
        predicates: &PredicateMapSpec,
        file: &str,
    ) -> Result<TaskBinding, BindingError> {
        let predicates = Self::bind_predicates(domain, predicates, file)?;
        for name in actions.keys() {
            if domain.action(name).is_none() {
                return Err(BindingError(format!(
                    "{file}: [pddl.actions.{name}]: the domain has no action `{name}` (its actions: {})",
                    domain.actions.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ")
                )));
            }
        }
        // The robot executes STRIPS actions: the monitor checks literal effects against what it perceives.
        for a in &domain.actions {
            if a.is_adl() {
                return Err(BindingError(format!(
                    "{file}: the action `{}` ({}:{}) has ADL parts (a disjunctive or quantified precondition, or a `forall`/`when` effect); the robot executes actions whose precondition and effect are conjunctions of literals: `kitchen-sim plan` reads this domain, but a kitchen task needs it split into plain actions",
                    a.name, domain.file, a.pos.line
                )));
            }
        }
        // Every predicate an action changes must be one perception reads, or the monitor could not check it.
        for a in &domain.actions {
            for l in &a.eff {
                if predicates.fluent_of(&l.atom.pred).is_none() {
                    // The likeliest meaning: a perceived fact the domain has no predicate for, of this arity.
                    let arity = l.atom.args.len();
                    let guess = Fluent::ALL
                        .into_iter()
                        .find(|f| predicates.get(*f).is_none() && f.arities().contains(&arity))
                        .map(|f| format!(" (e.g. `{} = \"{}\"`)", f.key(), l.atom.pred))
                        .unwrap_or_default();
                    return Err(BindingError(format!(
                        "{file}: the action `{}` changes `{}`, which has no physical meaning here (perceived: {}): name it under [pddl.predicates] as one of {}{guess}, or make it static",
                        a.name,
                        l.atom.pred,
                        predicates.describe(),
                        Fluent::ALL.map(|f| f.key()).join(", "),
                    )));
                }
            }
        }
        let mut bound = BTreeMap::new();
        for a in &domain.actions {
            let b = Self::bind_action(a, actions.get(&a.name), &predicates, file)?;
            for f in b.skill.needs() {
                if predicates.get(*f).is_none() {
                    return Err(BindingError(format!(
                        "{file}: the action `{}` runs the {} skill, which needs a predicate for `{}` facts, and the domain has none: add one to the domain, or name it under [pddl.predicates] as `{} = \"<predicate>\"`",
                        a.name,
                        b.skill.name(),
                        f.key(),
                        f.key()
                    )));
                }
            }
            bound.insert(a.name.clone(), b);
        }
        Ok(TaskBinding { actions: bound, predicates })
    }

    fn bind_predicates(domain: &Domain, spec: &PredicateMapSpec, file: &str) -> Result<PredicateBinding, BindingError> {
        let mut out = PredicateBinding::default();
        for f in Fluent::ALL {
            let given = spec.get(f.key());
            let name = given.unwrap_or(f.key());
            match domain.predicate(name) {
                Some(p) => {
                    if !f.arities().contains(&p.params.len()) {
                        return Err(BindingError(format!(
                            "{file}: the predicate `{name}` is read as `{}` facts, which take {} argument(s), but it has {}",
                            f.key(),
                            f.arities().iter().map(|a| a.to_string()).collect::<Vec<_>>().join(" or "),
                            p.params.len()
                        )));
                    }
                    out.names[f.index()] = Some((name.to_string(), p.params.len()));
                }
                None if given.is_some() => {
                    return Err(BindingError(format!(
                        "{file}: [pddl.predicates] {} = \"{name}\": the domain has no predicate `{name}`",
                        f.key()
                    )));
                }
                None => {}
            }
        }
        // Two fluents on one predicate would make perception contradict itself.
        for f in Fluent::ALL {
            for g in Fluent::ALL {
                if f < g
                    && let (Some((a, _)), Some((b, _))) = (out.get(f), out.get(g))
                    && a == b
                {
                    return Err(BindingError(format!(
                        "{file}: the predicate `{a}` is bound both as `{}` and as `{}` facts",
                        f.key(),
                        g.key()
                    )));
                }
            }
        }
        Ok(out)
    }

    /// The variable at `pos` among a literal's arguments of fluent `f`, not counting a leading robot argument
    /// (`robot-at` and `holding` may carry the robot first).
    fn fluent_arg<'a>(l: &'a Literal, preds: &PredicateBinding, f: Fluent, pos: usize) -> Option<&'a str> {
        if preds.fluent_of(&l.atom.pred) != Some(f) {
            return None;
        }
        let skip = match f {
            Fluent::At | Fluent::Holding => usize::from(l.atom.args.len() == 2),
            _ => 0,
        };
        l.atom.args.get(skip + pos).and_then(var)
    }

    /// The robot variable of a literal, where its fluent carries one.
    fn robot_arg<'a>(l: &'a Literal, preds: &PredicateBinding) -> Option<&'a str> {
        let with_robot = match preds.fluent_of(&l.atom.pred)? {
            Fluent::At | Fluent::Holding => l.atom.args.len() == 2,
            Fluent::HandEmpty => l.atom.args.len() == 1,
            _ => false,
        };
        if with_robot { l.atom.args.first().and_then(var) } else { None }
    }

    /// The skill an action's effects show, with the roles read off them.
    fn infer(a: &Action, preds: &PredicateBinding) -> Option<(SkillId, BTreeMap<Role, String>)> {
        let adds = |f: Fluent, pos: usize| {
            a.eff.iter().filter(|l| l.positive).find_map(|l| Self::fluent_arg(l, preds, f, pos))
        };
        let dels = |f: Fluent, pos: usize| {
            a.eff.iter().filter(|l| !l.positive).find_map(|l| Self::fluent_arg(l, preds, f, pos))
        };
        let pre = |f: Fluent, pos: usize| {
            a.pre.iter().filter(|l| l.positive).find_map(|l| Self::fluent_arg(l, preds, f, pos))
        };
        let robot = a.eff.iter().chain(&a.pre).find_map(|l| Self::robot_arg(l, preds));
        let mut roles = BTreeMap::new();
        let mut put = |r: Role, v: Option<&str>| {
            if let Some(v) = v {
                roles.insert(r, v.to_string());
            }
        };
        put(Role::Robot, robot);
        let skill = if let Some(o) = adds(Fluent::Holding, 0) {
            put(Role::Object, Some(o));
            // From: where the precondition or the deleted `in` says the item is.
            let from = a
                .eff
                .iter()
                .filter(|l| !l.positive)
                .chain(a.pre.iter().filter(|l| l.positive))
                .find(|l| Self::fluent_arg(l, preds, Fluent::In, 0) == Some(o))
                .and_then(|l| Self::fluent_arg(l, preds, Fluent::In, 1));
            put(Role::From, from);
            SkillId::Pick
        } else if let Some(o) = adds(Fluent::In, 0) {
            put(Role::Object, Some(o));
            put(Role::To, adds(Fluent::In, 1));
            SkillId::Place
        } else if let Some(to) = adds(Fluent::At, 0) {
            put(Role::To, Some(to));
            put(Role::From, dels(Fluent::At, 0));
            SkillId::Navigate
        } else if let Some(d) = dels(Fluent::Closed, 0).or_else(|| adds(Fluent::Closed, 0)) {
            put(Role::Drawer, Some(d));
            let open = dels(Fluent::Closed, 0).is_some();
            // The handle: where the robot must be for it, unless that is the drawer itself.
            put(Role::Handle, pre(Fluent::At, 0).filter(|h| *h != d));
            if open { SkillId::OpenDrawer } else { SkillId::CloseDrawer }
        } else {
            return None;
        };
        Some((skill, roles))
    }

    fn bind_action(
        a: &Action,
        spec: Option<&ActionMapSpec>,
        preds: &PredicateBinding,
        file: &str,
    ) -> Result<ActionBinding, BindingError> {
        let table = format!("[pddl.actions.{}]", a.name);
        let skills = SkillId::ALL.map(|s| s.name()).join(", ");
        let inferred = Self::infer(a, preds);
        let skill = match spec {
            Some(s) => SkillId::from_name(&s.skill).ok_or_else(|| {
                BindingError(format!(
                    "{file}: {table} skill = \"{}\": there is no such skill (skills: {skills})",
                    s.skill
                ))
            })?,
            None => match &inferred {
                Some((s, _)) => *s,
                None => {
                    return Err(BindingError(format!(
                        "{file}: the action `{}` has no skill: its effects show none of them (perceived: {}); add {table} with `skill = \"<one of {skills}>\"` and its roles, e.g. `object = \"?i\"`",
                        a.name,
                        preds.describe()
                    )));
                }
            },
        };
        let mut roles: BTreeMap<Role, String> = match &inferred {
            Some((s, r)) if *s == skill => r.clone(),
            _ => BTreeMap::new(),
        };
        if let Some(s) = spec {
            for (name, v) in s.roles() {
                // The spec's fields are the roles, by name.
                if let Some(r) = Role::ALL.into_iter().find(|r| r.name() == name) {
                    roles.insert(r, v.trim_start_matches('?').to_string());
                }
            }
        }
        let mut idx = [None; 6];
        for (r, v) in &roles {
            let i = a.params.iter().position(|p| p.name == *v).ok_or_else(|| {
                BindingError(format!(
                    "{file}: {table} {} = \"?{v}\": the action has no parameter ?{v} (parameters: {})",
                    r.name(),
                    a.params.iter().map(|p| format!("?{}", p.name)).collect::<Vec<_>>().join(" ")
                ))
            })?;
            idx[r.index()] = Some(i);
        }
        for r in skill.required() {
            if idx[r.index()].is_none() {
                return Err(BindingError(format!(
                    "{file}: the action `{}` runs the {} skill, but none of its parameters is the `{}`: add `{} = \"?<parameter>\"` under {table}",
                    a.name,
                    skill.name(),
                    r.name(),
                    r.name()
                )));
            }
        }
        Ok(ActionBinding { action: a.name.clone(), skill, roles: idx })
    }

    /// The parameter type of a role of an action, if bound.
    pub fn role_type<'d>(&self, domain: &'d Domain, action: &str, r: Role) -> Option<(&'d str, &'d str)> {
        let b = self.actions.get(action)?;
        let p = &domain.action(action)?.params[b.param(r)?];
        Some((p.name.as_str(), p.ty.as_str()))
    }

    /// A plan step with its roles filled in.
    pub fn bind(&self, step: &PlanStep) -> Result<BoundStep, String> {
        let b =
            self.actions.get(&step.name).ok_or_else(|| format!("{step}: the domain has no action `{}`", step.name))?;
        let mut args: [Option<String>; 6] = Default::default();
        for r in Role::ALL {
            if let Some(i) = b.param(r) {
                args[r.index()] =
                    Some(step.args.get(i).cloned().ok_or_else(|| format!("{step} has too few arguments"))?);
            }
        }
        Ok(BoundStep { step: step.clone(), skill: b.skill, args })
    }

    /// The action and roles of a skill, for building exclusions: the actions that run `skill`, each with the
    /// argument pattern that puts `fill` objects in their roles.
    pub fn patterns(
        &self,
        domain: &Domain,
        skill: SkillId,
        fill: &[(Role, &str)],
    ) -> Vec<crate::pddl::ground::Exclusion> {
        let mut out = Vec::new();
        for b in self.actions.values().filter(|b| b.skill == skill) {
            let Some(a) = domain.action(&b.action) else { continue };
            let mut args = vec![None; a.params.len()];
            let mut ok = true;
            for (r, o) in fill {
                match b.param(*r) {
                    Some(i) => args[i] = Some(o.to_string()),
                    None => ok = false,
                }
            }
            if ok {
                out.push(crate::pddl::ground::Exclusion { action: b.action.clone(), args });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pddl::parse::parse_domain;

    const RENAMED: &str = "(define (domain d) (:requirements :strips :typing)
      (:types robot place item - object)
      (:predicates (robot-at ?r - robot ?p - place) (hand-empty ?r - robot) (holding ?r - robot ?i - item)
                   (in ?i - item ?p - place) (closed ?p - place))
      (:action go :parameters (?to - place ?r - robot ?from - place)
        :precondition (robot-at ?r ?from) :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
      (:action grab :parameters (?p - place ?i - item ?r - robot)
        :precondition (and (robot-at ?r ?p) (in ?i ?p) (hand-empty ?r))
        :effect (and (holding ?r ?i) (not (in ?i ?p)) (not (hand-empty ?r))))
      (:action drop :parameters (?r - robot ?i - item ?p - place)
        :precondition (and (robot-at ?r ?p) (holding ?r ?i))
        :effect (and (in ?i ?p) (not (holding ?r ?i)) (hand-empty ?r)))
      (:action unlatch :parameters (?r - robot ?d - place) :precondition (closed ?d) :effect (not (closed ?d))))";

    fn bind(text: &str, actions: &BTreeMap<String, ActionMapSpec>) -> Result<TaskBinding, BindingError> {
        let d = parse_domain(text, "d.pddl").unwrap();
        TaskBinding::new(&d, actions, &PredicateMapSpec::default(), "scene.toml")
    }

    #[test]
    fn skills_and_roles_are_read_off_the_effects_whatever_the_names_and_order() {
        let b = bind(RENAMED, &BTreeMap::new()).unwrap();
        let step = |s: &str| b.bind(&PlanStep::from_operator_name(s)).unwrap();
        let go = step("go kitchen franka hall");
        assert_eq!(go.skill, SkillId::Navigate);
        assert_eq!(
            (go.role(Role::To), go.role(Role::From), go.role(Role::Robot)),
            (Some("kitchen"), Some("hall"), Some("franka"))
        );
        let grab = step("grab shelf cup franka");
        assert_eq!(grab.skill, SkillId::Pick);
        assert_eq!((grab.role(Role::Object), grab.role(Role::From)), (Some("cup"), Some("shelf")));
        let drop = step("drop franka cup table");
        assert_eq!(drop.skill, SkillId::Place);
        assert_eq!((drop.role(Role::Object), drop.role(Role::To)), (Some("cup"), Some("table")));
        assert_eq!(step("unlatch franka box").skill, SkillId::OpenDrawer);
    }

    #[test]
    fn the_scene_overrides_and_mistakes_are_named() {
        let mut m = BTreeMap::new();
        m.insert(
            "grab".to_string(),
            ActionMapSpec { skill: "pick".into(), object: Some("?nope".into()), ..Default::default() },
        );
        let e = bind(RENAMED, &m).unwrap_err().to_string();
        assert!(e.contains("[pddl.actions.grab] object = \"?nope\": the action has no parameter ?nope"), "{e}");
        let mut m = BTreeMap::new();
        m.insert("grab".to_string(), ActionMapSpec { skill: "teleport".into(), ..Default::default() });
        let e = bind(RENAMED, &m).unwrap_err().to_string();
        assert!(e.contains("there is no such skill (skills: navigate, pick, place, open-drawer, close-drawer)"), "{e}");
        let mut m = BTreeMap::new();
        m.insert("fly".to_string(), ActionMapSpec { skill: "pick".into(), ..Default::default() });
        let e = bind(RENAMED, &m).unwrap_err().to_string();
        assert!(e.contains("the domain has no action `fly`"), "{e}");
        // A wrong arity for a perceived fact.
        let bad = RENAMED
            .replace("(closed ?p - place))", "(closed ?p - place ?q - place))")
            .replace("(closed ?d)", "(closed ?d ?d)");
        let e = bind(&bad, &BTreeMap::new()).unwrap_err().to_string();
        assert!(
            e.contains("the predicate `closed` is read as `closed` facts, which take 1 argument(s), but it has 2"),
            "{e}"
        );
    }

    #[test]
    fn exclusions_follow_the_roles_to_the_parameters() {
        let d = parse_domain(RENAMED, "d.pddl").unwrap();
        let b = bind(RENAMED, &BTreeMap::new()).unwrap();
        let e = b.patterns(&d, SkillId::Pick, &[(Role::Object, "cup")]);
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].to_string(), "(grab * cup *)");
    }
}
