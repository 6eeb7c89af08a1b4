//! The search tree: an arena of nodes with parent and child links, slot reuse, and
//! re-rooting by compaction.
use aura_model::{Control, State};

/// Index of a node slot in the arena.
pub type NodeId = u32;

/// A tree node: the state reached, the control of the edge from its parent, its cost.
#[derive(Debug, Clone)]
pub struct Node<const NX: usize, const NU: usize> {
    pub state: State<NX>,
    /// The control held for one control duration from the parent (zero for the root).
    pub control: Control<NU>,
    pub parent: Option<NodeId>,
    pub children: Vec<NodeId>,
    /// Cost-to-come from the root: the sum of metric distances along the path.
    pub cost: f64,
    /// Bumped whenever the slot is freed, so a stale id can be told apart from its reuse.
    pub generation: u32,
    pub alive: bool,
}

/// An arena tree. Ids stay valid until the node is removed or the tree is re-rooted
/// (which compacts it and returns the old → new id map).
#[derive(Debug, Clone)]
pub struct Tree<const NX: usize, const NU: usize> {
    nodes: Vec<Node<NX, NU>>,
    free: Vec<NodeId>,
    root: NodeId,
    alive: usize,
}

impl<const NX: usize, const NU: usize> Tree<NX, NU> {
    /// A tree holding only `root`.
    pub fn new(root: State<NX>) -> Self {
        let node = Node {
            state: root,
            control: Control::<NU>::zeros(),
            parent: None,
            children: Vec::new(),
            cost: 0.0,
            generation: 0,
            alive: true,
        };
        Tree { nodes: vec![node], free: Vec::new(), root: 0, alive: 1 }
    }

    pub fn root(&self) -> NodeId {
        self.root
    }

    /// Number of live nodes.
    pub fn len(&self) -> usize {
        self.alive
    }

    pub fn is_empty(&self) -> bool {
        self.alive == 0
    }

    /// The node in slot `id` (which may be dead: check [`Tree::contains`]).
    #[inline]
    pub fn node(&self, id: NodeId) -> &Node<NX, NU> {
        &self.nodes[id as usize]
    }

    #[inline]
    pub fn state(&self, id: NodeId) -> &State<NX> {
        &self.nodes[id as usize].state
    }

    #[inline]
    pub fn cost(&self, id: NodeId) -> f64 {
        self.nodes[id as usize].cost
    }

    /// Whether `id` names a live node.
    #[inline]
    pub fn contains(&self, id: NodeId) -> bool {
        (id as usize) < self.nodes.len() && self.nodes[id as usize].alive
    }

    /// Whether `id` still names the node it named at `generation`.
    #[inline]
    pub fn is_current(&self, id: NodeId, generation: u32) -> bool {
        self.contains(id) && self.nodes[id as usize].generation == generation
    }

    /// The children of a node with their edge controls (what the optimiser targets).
    pub fn children(&self, id: NodeId) -> impl Iterator<Item = (NodeId, &State<NX>, &Control<NU>)> + '_ {
        self.nodes[id as usize].children.iter().map(move |&c| {
            let n = &self.nodes[c as usize];
            (c, &n.state, &n.control)
        })
    }

    /// Live node ids in slot order.
    pub fn ids(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.nodes.iter().enumerate().filter(|(_, n)| n.alive).map(|(i, _)| i as NodeId)
    }

    /// Capacity of the arena (highest slot + 1): the size per-slot side tables need.
    pub fn slots(&self) -> usize {
        self.nodes.len()
    }

    /// Adds a child of `parent` reached by `control`; its cost is the parent's plus `edge_cost`.
    pub fn add(&mut self, parent: NodeId, state: State<NX>, control: Control<NU>, edge_cost: f64) -> NodeId {
        debug_assert!(self.contains(parent));
        let cost = self.nodes[parent as usize].cost + edge_cost;
        let id = match self.free.pop() {
            Some(id) => {
                let n = &mut self.nodes[id as usize];
                n.state = state;
                n.control = control;
                n.parent = Some(parent);
                n.children.clear();
                n.cost = cost;
                n.alive = true;
                id
            }
            None => {
                self.nodes.push(Node {
                    state,
                    control,
                    parent: Some(parent),
                    children: Vec::new(),
                    cost,
                    generation: 0,
                    alive: true,
                });
                (self.nodes.len() - 1) as NodeId
            }
        };
        self.nodes[parent as usize].children.push(id);
        self.alive += 1;
        id
    }

    /// Removes a leaf (not the root) and returns its parent.
    pub fn remove_leaf(&mut self, id: NodeId) -> NodeId {
        let n = &mut self.nodes[id as usize];
        assert!(n.alive && n.children.is_empty() && n.parent.is_some(), "remove_leaf on a non-leaf");
        let parent = n.parent.take().expect("checked above");
        n.alive = false;
        n.generation = n.generation.wrapping_add(1);
        self.free.push(id);
        self.alive -= 1;
        let siblings = &mut self.nodes[parent as usize].children;
        let at = siblings.iter().position(|&c| c == id).expect("a child is in its parent's list");
        siblings.remove(at); // keep order: determinism of child iteration
        parent
    }

    /// Removes `id` and its whole subtree (not the root); calls `on_remove` for each node.
    pub fn remove_subtree(&mut self, id: NodeId, mut on_remove: impl FnMut(NodeId, &Node<NX, NU>)) {
        let mut stack = vec![id];
        let mut order = Vec::new();
        while let Some(n) = stack.pop() {
            order.push(n);
            stack.extend(self.nodes[n as usize].children.iter().copied());
        }
        for &n in order.iter().rev() {
            on_remove(n, &self.nodes[n as usize]);
            self.remove_leaf(n);
        }
    }

    /// Root-to-node path of ids.
    pub fn path_to(&self, id: NodeId) -> Vec<NodeId> {
        let mut path = vec![id];
        let mut at = id;
        while let Some(p) = self.nodes[at as usize].parent {
            path.push(p);
            at = p;
        }
        path.reverse();
        path
    }

    /// Whether `id` is `ancestor` or one of its descendants.
    pub fn descends_from(&self, id: NodeId, ancestor: NodeId) -> bool {
        let mut at = Some(id);
        while let Some(a) = at {
            if a == ancestor {
                return true;
            }
            at = self.nodes[a as usize].parent;
        }
        false
    }

    /// Makes `new_root` the root: keeps only its descendants, compacted in breadth-first
    /// order, with costs recomputed by `edge_cost(parent_state, child_state)`. Returns the
    /// map from old slot to new id (`None` for deleted nodes).
    pub fn reroot(
        &mut self,
        new_root: NodeId,
        edge_cost: impl Fn(&State<NX>, &State<NX>) -> f64,
    ) -> Vec<Option<NodeId>> {
        assert!(self.contains(new_root));
        let mut map = vec![None; self.nodes.len()];
        let mut old = std::mem::take(&mut self.nodes);
        // The kept nodes in breadth-first order: their new ids.
        let mut order = vec![new_root];
        map[new_root as usize] = Some(0);
        let mut head = 0;
        while let Some(&o) = order.get(head) {
            head += 1;
            for &c in &old[o as usize].children {
                map[c as usize] = Some(order.len() as NodeId);
                order.push(c);
            }
        }
        // Each kept node moves into place with its own child list, renumbered: no
        // allocation per node (re-rooting a tree of 10⁴ nodes every cycle adds up).
        let mut nodes: Vec<Node<NX, NU>> = Vec::with_capacity(order.len());
        for &o in &order {
            let on = &mut old[o as usize];
            let mut children = std::mem::take(&mut on.children);
            for c in &mut children {
                *c = map[*c as usize].expect("a kept node's children are kept");
            }
            let parent = on.parent.and_then(|p| map[p as usize]).filter(|_| o != new_root);
            let (cost, control) = match parent {
                Some(p) => (nodes[p as usize].cost + edge_cost(&nodes[p as usize].state, &on.state), on.control),
                None => (0.0, Control::<NU>::zeros()),
            };
            nodes.push(Node { state: on.state, control, parent, children, cost, generation: 0, alive: true });
        }
        self.alive = nodes.len();
        self.nodes = nodes;
        self.free.clear();
        self.root = 0;
        map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: f64) -> State<1> {
        State::<1>::new(x)
    }

    fn line(a: &State<1>, b: &State<1>) -> f64 {
        (a[0] - b[0]).abs()
    }

    #[test]
    fn add_remove_and_reuse_slots() {
        let mut t = Tree::<1, 1>::new(s(0.0));
        let a = t.add(0, s(1.0), Control::<1>::new(1.0), 1.0);
        let b = t.add(a, s(3.0), Control::<1>::new(2.0), 2.0);
        assert_eq!(t.cost(b), 3.0);
        assert_eq!(t.path_to(b), vec![0, a, b]);
        let gen = t.node(b).generation;
        assert_eq!(t.remove_leaf(b), a);
        let c = t.add(0, s(-1.0), Control::<1>::new(-1.0), 1.0);
        assert_eq!(c, b, "the freed slot is reused");
        assert!(!t.is_current(c, gen));
        assert_eq!(t.len(), 3);
    }

    #[test]
    fn reroot_keeps_descendants_and_recomputes_costs() {
        let mut t = Tree::<1, 1>::new(s(0.0));
        let a = t.add(0, s(1.0), Control::<1>::zeros(), 1.0);
        let b = t.add(0, s(-1.0), Control::<1>::zeros(), 1.0);
        let a1 = t.add(a, s(2.0), Control::<1>::new(5.0), 1.0);
        let a2 = t.add(a1, s(4.0), Control::<1>::new(6.0), 2.0);
        let _b1 = t.add(b, s(-2.0), Control::<1>::zeros(), 1.0);
        let map = t.reroot(a, line);
        assert_eq!(t.len(), 3);
        assert_eq!(map[b as usize], None);
        let (na1, na2) = (map[a1 as usize].unwrap(), map[a2 as usize].unwrap());
        assert_eq!(t.root(), 0);
        assert_eq!(t.node(0).parent, None);
        assert_eq!(t.cost(na1), 1.0);
        assert_eq!(t.cost(na2), 3.0);
        assert_eq!(t.node(na2).control, Control::<1>::new(6.0));
        assert!(t.descends_from(na2, 0));
    }

    #[test]
    fn remove_subtree_removes_everything_below() {
        let mut t = Tree::<1, 1>::new(s(0.0));
        let a = t.add(0, s(1.0), Control::<1>::zeros(), 1.0);
        t.add(a, s(2.0), Control::<1>::zeros(), 1.0);
        t.add(a, s(3.0), Control::<1>::zeros(), 1.0);
        let mut seen = 0;
        t.remove_subtree(a, |_, _| seen += 1);
        assert_eq!((seen, t.len()), (3, 1));
    }
}
