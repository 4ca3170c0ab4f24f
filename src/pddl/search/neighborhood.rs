//! Plan neighborhood graph search (Nakhost & Müller, ICAPS 2010, the "PNGS" half of Aras): the states of a
//! plan and every state within a few steps of them, grown breadth-first in layers around the whole plan at
//! once up to a budget of transitions, form a graph; the shortest path from the initial state to a goal state
//! in that graph is a plan no longer than the input, often much shorter (blocksworld plans that loop through
//! unstack/stack detours). No heuristic is evaluated: the cost is successor generation and hashing.

use std::collections::VecDeque;

use super::{NO_PARENT, Registry};
use crate::pddl::task::{OpId, State, SuccessorGenerator, Task};

/// The shortest plan in the neighborhood graph of `plan`, grown until it has about `max_transitions` edges
/// (the cost of growing it is proportional to them), if it is shorter than `plan`. `plan` must be a valid plan
/// of `task`.
pub fn shortest_in_neighborhood(
    task: &Task,
    succ: &SuccessorGenerator,
    plan: &[OpId],
    max_transitions: usize,
) -> Option<Vec<OpId>> {
    neighborhood_search(task, succ, plan, max_transitions).0
}

/// As [`shortest_in_neighborhood`], and whether the graph is the whole reachable state space (it stopped
/// growing before the budget): then the plan it gives (or `plan`, when it gives none) is optimal, in length, or
/// in cost under a metric.
pub fn neighborhood_search(
    task: &Task,
    succ: &SuccessorGenerator,
    plan: &[OpId],
    max_transitions: usize,
) -> (Option<Vec<OpId>>, bool) {
    NeighborhoodGraphs::new(task, max_transitions).search(task, succ, plan, max_transitions)
}

/// Plan neighborhood graphs of one task, searched one after another (each round of post-processing searches
/// the graph around the plan the last round found). The states and the expanded states' successor lists are
/// kept from graph to graph: the next plan's states lie in the last graph, so most of the next graph is
/// already expanded. A graph is the same as if it were grown alone (the same states, edges and budget), so
/// the plan it gives is too; only the work of expanding its states again is saved.
pub struct NeighborhoodGraphs {
    reg: Registry,
    /// Per state: whether it is a goal state; the graph (round) it last belonged to, and the last it was
    /// expanded in; under a cost metric, its place in that graph's order of joining (a graph grown alone would
    /// number its states so); and its successors `edges[span.0..span.1]`, or [`NOT_EXPANDED`].
    goal: Vec<bool>,
    member: Vec<u32>,
    expanded_in: Vec<u32>,
    order: Vec<u32>,
    span: Vec<(u32, u32)>,
    joined: u32,
    /// Successor states; under a cost metric also the operators (`edge_ops`) that Dijkstra's costs need.
    /// Without one, the operators of the path found are recomputed (half the edges' memory).
    edges: Vec<u32>,
    edge_ops: Vec<OpId>,
    metric: bool,
    round: u32,
}

/// One graph's edges, for the search under a cost metric.
struct Graph<'g> {
    out_of: &'g dyn Fn(u32) -> (u32, u32),
    edges: &'g [u32],
    ops: &'g [OpId],
    order: &'g [u32],
}

/// Buffers of an expansion.
struct Scratch {
    ops: Vec<OpId>,
    cur: State,
    t: State,
}

/// Successor lists kept beyond this many edges are dropped before the next graph (memory stays bounded
/// over many rounds on long plans; the results do not change).
const KEPT_EDGES: usize = 1 << 20;

const NOT_EXPANDED: (u32, u32) = (u32::MAX, u32::MAX);

impl NeighborhoodGraphs {
    /// Room for graphs of about `max_transitions` edges.
    pub fn new(task: &Task, max_transitions: usize) -> Self {
        // A state has a few successors: the graph's transitions bound its states well.
        let room = max_transitions.min(1 << 16);
        NeighborhoodGraphs {
            reg: Registry::with_capacity(task, room / 4),
            goal: Vec::with_capacity(room / 4),
            member: Vec::with_capacity(room / 4),
            expanded_in: Vec::with_capacity(room / 4),
            order: Vec::new(),
            joined: 0,
            span: Vec::with_capacity(room / 4),
            edges: Vec::with_capacity(room + room / 8),
            edge_ops: if task.metric { Vec::with_capacity(room + room / 8) } else { Vec::new() },
            metric: task.metric,
            round: 0,
        }
    }

    fn register(&mut self, task: &Task, s: &State) -> u32 {
        let (id, new) = self.reg.insert(s, NO_PARENT, 0);
        if new {
            self.add_state(task.is_goal(s));
        }
        id
    }

    /// [`Self::register`] for a one-word state (`scratch.t` holds it for the goal test).
    fn register_word(&mut self, task: &Task, x: u64, scratch: &mut Scratch) -> u32 {
        let (id, new) = self.reg.insert_word(x, NO_PARENT, 0);
        if new {
            scratch.t.bits[0] = x;
            self.add_state(task.is_goal(&scratch.t));
        }
        id
    }

    /// The per-state entries of a state just registered.
    fn add_state(&mut self, goal: bool) {
        self.goal.push(goal);
        self.member.push(0);
        self.expanded_in.push(0);
        if self.metric {
            self.order.push(0);
        }
        self.span.push(NOT_EXPANDED);
    }

    /// Adds state `id` to the current graph; whether it was not in it yet.
    fn join(&mut self, id: u32) -> bool {
        if self.member[id as usize] == self.round {
            return false;
        }
        self.member[id as usize] = self.round;
        if self.metric {
            self.order[id as usize] = self.joined;
        }
        self.joined += 1;
        true
    }

    fn push_edge(&mut self, to: u32, op: OpId) {
        self.edges.push(to);
        if self.metric {
            self.edge_ops.push(op);
        }
    }

    /// The successor list of state `id`, expanded now if it never was.
    fn expand(&mut self, task: &Task, succ: &SuccessorGenerator, id: u32, scratch: &mut Scratch) -> (u32, u32) {
        let span = self.span[id as usize];
        if span != NOT_EXPANDED {
            return span;
        }
        let start = self.edges.len() as u32;
        if let Some(masks) = succ.one_word() {
            // One pass over the operators, each successor one masked word: no state copies.
            let x = self.reg.word(id);
            for (op, &(pre, del, add)) in masks.iter().enumerate() {
                if x & pre == pre {
                    let to = self.register_word(task, (x & !del) | add, scratch);
                    self.push_edge(to, op as OpId);
                }
            }
        } else {
            let Scratch { ops, cur, t } = scratch;
            self.reg.load(id, cur);
            succ.applicable(cur, ops);
            for &op in ops.iter() {
                succ.apply_into(task, cur, op, t);
                let to = self.register(task, t);
                self.push_edge(to, op);
            }
        }
        let span = (start, self.edges.len() as u32);
        self.span[id as usize] = span;
        span
    }

    /// Grows the neighborhood graph of `plan` (a valid plan of `task`) to about `max_transitions` edges and
    /// searches it, as [`neighborhood_search`] does.
    pub fn search(
        &mut self,
        task: &Task,
        succ: &SuccessorGenerator,
        plan: &[OpId],
        max_transitions: usize,
    ) -> (Option<Vec<OpId>>, bool) {
        if self.edges.len() > KEPT_EDGES {
            *self = NeighborhoodGraphs::new(task, max_transitions);
        }
        self.round += 1;
        self.joined = 0;
        // Layer 0: the plan's states.
        let mut layer: Vec<u32> = Vec::with_capacity(plan.len() + 1);
        let mut s = task.init.clone();
        let root = self.register(task, &s);
        self.join(root);
        layer.push(root);
        for &op in plan {
            s = task.apply(&s, op);
            let id = self.register(task, &s);
            if self.join(id) {
                layer.push(id);
            }
        }
        // Grow the graph layer by layer; the graph's edges are those of its expanded states.
        let mut transitions = 0usize;
        let mut scratch = Scratch { ops: Vec::new(), cur: task.init.clone(), t: task.init.clone() };
        let mut depth = 0;
        let mut complete = true;
        'grow: while !layer.is_empty() {
            let mut next = Vec::new();
            for &id in &layer {
                // The plan's own states are always expanded (their edges include the plan's).
                if depth > 0 && transitions >= max_transitions {
                    complete = false;
                    break 'grow;
                }
                let (a, b) = self.expand(task, succ, id, &mut scratch);
                self.expanded_in[id as usize] = self.round;
                transitions += (b - a) as usize;
                for k in a..b {
                    let to = self.edges[k as usize];
                    if self.join(to) {
                        next.push(to);
                    }
                }
            }
            layer = next;
            depth += 1;
        }
        // Only the states expanded in this graph have edges in it.
        let (round, expanded_in, span) = (self.round, &self.expanded_in, &self.span);
        let out_of = |id: u32| if expanded_in[id as usize] == round { span[id as usize] } else { (0, 0) };
        let (reg, goal, edges) = (&mut self.reg, &self.goal, &self.edges);
        if task.metric {
            let graph = Graph { out_of: &out_of, edges, ops: &self.edge_ops, order: &self.order };
            return (cheapest(task, reg, goal, &graph, root, plan), complete);
        }
        // Breadth-first search from the initial state to the nearest goal state; the registry keeps the
        // search tree.
        let mut seen = vec![false; reg.len()];
        seen[root as usize] = true;
        let mut queue = VecDeque::from([root]);
        let mut reached = goal[root as usize].then_some(root);
        while reached.is_none()
            && let Some(id) = queue.pop_front()
        {
            let (a, b) = out_of(id);
            for &to in &edges[a as usize..b as usize] {
                if !seen[to as usize] {
                    seen[to as usize] = true;
                    reg.set_parent(to, id, 0);
                    if goal[to as usize] {
                        reached = Some(to);
                        break;
                    }
                    queue.push_back(to);
                }
            }
        }
        let Some(reached) = reached else { return (None, complete) };
        // The operator of each step: the first (lowest) one from the parent that reaches the child, as the
        // search took the parent's first edge to it.
        let mut id = reached;
        let (mut parent_state, mut child_state) = (task.init.clone(), task.init.clone());
        let mut ops = Vec::new();
        while let (p, _) = reg.parent(id)
            && p != NO_PARENT
        {
            reg.load(p, &mut parent_state);
            reg.load(id, &mut child_state);
            succ.applicable(&parent_state, &mut ops);
            let op = ops.iter().copied().find(|&op| {
                succ.apply_into(task, &parent_state, op, &mut scratch.t);
                scratch.t == child_state
            });
            reg.set_parent(id, p, op.expect("an edge of the graph"));
            id = p;
        }
        let path = reg.path(reached);
        tracing::debug!(
            "plan neighborhood graph: {} states, {} transitions, plan of {} steps -> {}",
            self.member.iter().filter(|&&m| m == self.round).count(),
            transitions,
            plan.len(),
            path.len()
        );
        ((path.len() < plan.len()).then_some(path), complete)
    }
}

/// Under a cost metric: the cheapest plan in the graph from `root` (Dijkstra, ties to fewer steps, then to the
/// state that joined the graph first), if it is cheaper than `plan`, or as cheap and shorter.
fn cheapest(
    task: &Task,
    reg: &mut Registry,
    goal: &[bool],
    graph: &Graph<'_>,
    root: u32,
    plan: &[OpId],
) -> Option<Vec<OpId>> {
    use std::cmp::Reverse;
    let mut best: Vec<(u64, u32)> = vec![(u64::MAX, u32::MAX); reg.len()];
    let mut done = vec![false; reg.len()];
    best[root as usize] = (0, 0);
    let mut open = std::collections::BinaryHeap::from([Reverse((0u64, 0u32, graph.order[root as usize], root))]);
    let mut reached = None;
    while let Some(Reverse((c, l, _, id))) = open.pop() {
        if done[id as usize] {
            continue;
        }
        done[id as usize] = true;
        if goal[id as usize] {
            reached = Some(id);
            break;
        }
        let (a, b) = (graph.out_of)(id);
        for (&to, &op) in graph.edges[a as usize..b as usize].iter().zip(&graph.ops[a as usize..b as usize]) {
            let next = (c + task.cost(op) as u64, l + 1);
            if !done[to as usize] && next < best[to as usize] {
                best[to as usize] = next;
                reg.set_parent(to, id, op);
                open.push(Reverse((next.0, next.1, graph.order[to as usize], to)));
            }
        }
    }
    let path = reg.path(reached?);
    ((task.plan_cost(&path), path.len()) < (task.plan_cost(plan), plan.len())).then_some(path)
}
