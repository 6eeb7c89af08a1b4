//! Plan sets between the replanner and the synchroniser: solutions as path entries, plus
//! the children (state, edge control) of each plan's next state, which the synchroniser
//! forwards to the optimiser once it has picked π*.
use crate::convert::{from_bus, to_bus};
use aura_bus::{PlanEntry, NODE_NONE, ROLE_NEXT_CHILD, ROLE_PATH};
use aura_model::{Control, State};
use aura_optimise::Child;

/// One solution from the current root.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan<const NX: usize, const NU: usize> {
    /// Root first.
    pub states: Vec<State<NX>>,
    /// `controls[i]` drives `states[i]` to `states[i + 1]`.
    pub controls: Vec<Control<NU>>,
    /// J from the root.
    pub cost: f64,
    /// The children of `states[1]` in the tree, with their edge controls.
    pub next_children: Vec<Child<NX, NU>>,
    /// The tree node of each state (its key in the plan set's epoch; [`NODE_NONE`] for a
    /// state that is no tree node), and of each next child: how the synchroniser names a
    /// node to the replanner and matches candidates to a plan, never by comparing states.
    pub nodes: Vec<u64>,
    pub next_child_nodes: Vec<u64>,
}

impl<const NX: usize, const NU: usize> Plan<NX, NU> {
    /// The same plan one step further along (the first edge executed).
    pub fn advanced(&self, first_edge_cost: f64) -> Option<Self> {
        if self.states.len() < 2 {
            return None;
        }
        Some(Plan {
            states: self.states[1..].to_vec(),
            controls: self.controls[1..].to_vec(),
            cost: self.cost - first_edge_cost,
            // Unknown: the tree's children of states[2] were never sent.
            next_children: Vec::new(),
            nodes: self.nodes.get(1..).unwrap_or_default().to_vec(),
            next_child_nodes: Vec::new(),
        })
    }

    /// A plan that is no part of a tree (the final approach, tests): no node keys.
    pub fn loose(states: Vec<State<NX>>, controls: Vec<Control<NU>>, cost: f64) -> Self {
        let nodes = vec![NODE_NONE; states.len()];
        Plan { states, controls, cost, next_children: Vec::new(), nodes, next_child_nodes: Vec::new() }
    }

    /// The key of `states[i]`'s node ([`NODE_NONE`] if unknown).
    pub fn node(&self, i: usize) -> u64 {
        self.nodes.get(i).copied().unwrap_or(NODE_NONE)
    }
}

/// The slice length a plan set needs: every plan's path and next children.
pub fn slice_len(plans: usize, max_path: usize, max_children: usize) -> usize {
    plans * (max_path + max_children)
}

/// Encodes plans (cheapest first) as records; a plan longer than `max_path` states is left
/// out (with its index gap closed), children beyond `max_children` are cut.
pub fn encode<const NX: usize, const NU: usize>(
    plans: &[Plan<NX, NU>],
    max_path: usize,
    max_children: usize,
) -> (u32, Vec<PlanEntry>) {
    let mut out = Vec::new();
    let mut n = 0u32;
    for p in plans.iter().filter(|p| p.states.len() <= max_path) {
        for (i, s) in p.states.iter().enumerate() {
            let control = p.controls.get(i).map(to_bus).unwrap_or_default();
            out.push(PlanEntry { plan: n, role: ROLE_PATH, cost: p.cost, state: to_bus(s), control, node: p.node(i) });
        }
        for (i, c) in p.next_children.iter().take(max_children).enumerate() {
            out.push(PlanEntry {
                plan: n,
                role: ROLE_NEXT_CHILD,
                cost: p.cost,
                state: to_bus(&c.state),
                control: to_bus(&c.control),
                node: p.next_child_nodes.get(i).copied().unwrap_or(NODE_NONE),
            });
        }
        n += 1;
    }
    (n, out)
}

/// Decodes `plans` plans from records (in the order [`encode`] wrote them).
pub fn decode<const NX: usize, const NU: usize>(plans: u32, entries: &[PlanEntry]) -> Vec<Plan<NX, NU>> {
    let mut out: Vec<Plan<NX, NU>> = (0..plans).map(|_| Plan::loose(Vec::new(), Vec::new(), 0.0)).collect();
    for e in entries {
        let Some(p) = out.get_mut(e.plan as usize) else { continue };
        p.cost = e.cost;
        match e.role {
            ROLE_PATH => {
                p.states.push(from_bus::<NX>(&e.state));
                p.controls.push(from_bus::<NU>(&e.control));
                p.nodes.push(e.node);
            }
            ROLE_NEXT_CHILD => {
                p.next_children.push(Child { state: from_bus::<NX>(&e.state), control: from_bus::<NU>(&e.control) });
                p.next_child_nodes.push(e.node);
            }
            _ => {}
        }
    }
    for p in &mut out {
        // The last path entry has no outgoing edge.
        p.controls.truncate(p.states.len().saturating_sub(1));
    }
    out.retain(|p| !p.states.is_empty());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip_and_length_limit() {
        let plan = |n: usize, cost: f64| Plan::<2, 1> {
            states: (0..n).map(|i| State::<2>::new(i as f64, 0.0)).collect(),
            controls: (0..n - 1).map(|i| Control::<1>::new(i as f64)).collect(),
            cost,
            next_children: vec![Child { state: State::<2>::new(9.0, 9.0), control: Control::<1>::new(3.0) }],
            nodes: (0..n as u64).map(|i| 100 + i).collect(),
            next_child_nodes: vec![7],
        };
        let plans = vec![plan(3, 2.0), plan(10, 3.0), plan(4, 5.0)];
        let (n, entries) = encode(&plans, 5, 8);
        assert_eq!(n, 2, "the 10-state plan is too long");
        let back = decode::<2, 1>(n, &entries);
        assert_eq!(back, vec![plans[0].clone(), plans[2].clone()]);
        let adv = back[0].advanced(1.0).unwrap();
        assert_eq!(adv.states.len(), 2);
        assert_eq!(adv.cost, 1.0);
        assert_eq!(adv.nodes, vec![101, 102], "the nodes move on with the states");
    }
}
