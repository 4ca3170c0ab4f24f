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
    // A state has a few successors: the graph's transitions bound its states well.
    let mut reg = Registry::with_capacity(task, max_transitions.min(1 << 16) / 4);
    let mut goal: Vec<bool> = Vec::new();
    let register = |reg: &mut Registry, goal: &mut Vec<bool>, s: &State| {
        let (id, new) = reg.insert(s, NO_PARENT, 0);
        if new {
            goal.push(task.is_goal(s));
        }
        (id, new)
    };
    // Layer 0: the plan's states.
    let mut layer: Vec<u32> = Vec::with_capacity(plan.len() + 1);
    let mut s = task.init.clone();
    layer.push(register(&mut reg, &mut goal, &s).0);
    for &op in plan {
        s = task.apply(&s, op);
        let (id, new) = register(&mut reg, &mut goal, &s);
        if new {
            layer.push(id);
        }
    }
    // Grow the graph layer by layer, keeping the edges of expanded nodes only: node `id`'s are
    // `edges[span[id].0..span[id].1]` (none if it was never expanded).
    let mut edges: Vec<(u32, OpId)> = Vec::new();
    let mut span: Vec<(u32, u32)> = Vec::new();
    let mut ops = Vec::new();
    let (mut cur, mut t) = (task.init.clone(), task.init.clone());
    let mut depth = 0;
    let mut complete = true;
    'grow: while !layer.is_empty() {
        let mut next = Vec::new();
        for &id in &layer {
            // The plan's own states are always expanded (their edges include the plan's).
            if depth > 0 && edges.len() >= max_transitions {
                complete = false;
                break 'grow;
            }
            reg.load(id, &mut cur);
            succ.applicable(&cur, &mut ops);
            let start = edges.len() as u32;
            for &op in &ops {
                succ.apply_into(task, &cur, op, &mut t);
                let (to, new) = register(&mut reg, &mut goal, &t);
                if new {
                    next.push(to);
                }
                edges.push((to, op));
            }
            if span.len() <= id as usize {
                span.resize(id as usize + 1, (0, 0));
            }
            span[id as usize] = (start, edges.len() as u32);
        }
        layer = next;
        depth += 1;
    }
    if task.metric {
        return (cheapest(task, &mut reg, &goal, &edges, &span, plan), complete);
    }
    // Breadth-first search from the initial state (id 0) to the nearest goal state; the registry keeps the
    // search tree.
    let mut seen = vec![false; reg.len()];
    seen[0] = true;
    let mut queue = VecDeque::from([0u32]);
    let mut reached = goal[0].then_some(0);
    while reached.is_none()
        && let Some(id) = queue.pop_front()
    {
        let (a, b) = span.get(id as usize).copied().unwrap_or((0, 0));
        for &(to, op) in &edges[a as usize..b as usize] {
            if !seen[to as usize] {
                seen[to as usize] = true;
                reg.set_parent(to, id, op);
                if goal[to as usize] {
                    reached = Some(to);
                    break;
                }
                queue.push_back(to);
            }
        }
    }
    let Some(reached) = reached else { return (None, complete) };
    let path = reg.path(reached);
    tracing::debug!(
        "plan neighborhood graph: {} states, {} transitions, plan of {} steps -> {}",
        reg.len(),
        edges.len(),
        plan.len(),
        path.len()
    );
    ((path.len() < plan.len()).then_some(path), complete)
}

/// Under a cost metric: the cheapest plan in the graph (Dijkstra, ties to fewer steps), if it is cheaper than
/// `plan`, or as cheap and shorter.
fn cheapest(
    task: &Task,
    reg: &mut Registry,
    goal: &[bool],
    edges: &[(u32, OpId)],
    span: &[(u32, u32)],
    plan: &[OpId],
) -> Option<Vec<OpId>> {
    use std::cmp::Reverse;
    let mut best: Vec<(u64, u32)> = vec![(u64::MAX, u32::MAX); reg.len()];
    let mut done = vec![false; reg.len()];
    best[0] = (0, 0);
    let mut open = std::collections::BinaryHeap::from([Reverse((0u64, 0u32, 0u32))]);
    let mut reached = None;
    while let Some(Reverse((c, l, id))) = open.pop() {
        if done[id as usize] {
            continue;
        }
        done[id as usize] = true;
        if goal[id as usize] {
            reached = Some(id);
            break;
        }
        let (a, b) = span.get(id as usize).copied().unwrap_or((0, 0));
        for &(to, op) in &edges[a as usize..b as usize] {
            let next = (c + task.cost(op) as u64, l + 1);
            if !done[to as usize] && next < best[to as usize] {
                best[to as usize] = next;
                reg.set_parent(to, id, op);
                open.push(Reverse((next.0, next.1, to)));
            }
        }
    }
    let path = reg.path(reached?);
    ((task.plan_cost(&path), path.len()) < (task.plan_cost(plan), plan.len())).then_some(path)
}
