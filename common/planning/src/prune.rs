//! The bound of AO-X ([`crate::ao_x`]): a node is worth keeping only while its cost
//! plus an admissible cost-to-go bound can still beat the best solution.
use crate::search::{Proposal, Search};
use crate::tree::NodeId;
use aura_model::System;

/// Adds the proposal if its parent still exists and it can still improve on the best
/// solution; returns the new node.
pub(crate) fn insert_if_promising<const NX: usize, const NU: usize, S: System<NX, NU>>(
    s: &mut Search<NX, NU, S>,
    p: &Proposal<NX, NU>,
) -> Option<NodeId> {
    if !s.tree.is_current(p.parent, p.parent_generation) {
        return None;
    }
    let edge = s.edge_cost(s.tree.state(p.parent), &p.state);
    let cost = s.tree.cost(p.parent) + edge;
    if cost + s.problem.cost_to_go_lower_bound(&p.state) >= s.best_cost() {
        return None;
    }
    let id = s.tree.add(p.parent, p.state, p.control, edge);
    s.note_new_node(id);
    Some(id)
}

/// Removes every node whose cost plus cost-to-go bound exceeds the best cost (with its
/// subtree: descendants can only be worse), calling `on_remove` for each one.
pub(crate) fn by_bound<const NX: usize, const NU: usize, S: System<NX, NU>>(
    s: &mut Search<NX, NU, S>,
    mut on_remove: impl FnMut(NodeId, &aura_model::State<NX>, f64),
) {
    let best = s.best_cost();
    if !best.is_finite() {
        return;
    }
    let hopeless = |s: &Search<NX, NU, S>, id: NodeId| {
        s.tree.cost(id) + s.problem.cost_to_go_lower_bound(s.tree.state(id)) > best + 1e-12
    };
    let tops: Vec<NodeId> =
        s.tree.ids().filter(|&id| hopeless(s, id) && s.tree.node(id).parent.is_some_and(|p| !hopeless(s, p))).collect();
    for top in tops {
        let mut removed = Vec::new();
        s.tree.remove_subtree(top, |id, n| removed.push((id, n.state, n.cost)));
        for (id, state, cost) in removed {
            s.forget_node(id);
            on_remove(id, &state, cost);
        }
    }
}
