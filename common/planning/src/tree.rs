//! The search tree: an arena of nodes with parent and child links, slot reuse, and
//! re-rooting by compaction.
use aura_model::{Control, State};

/// Index of a node slot in the arena.
pub type NodeId = u32;

/// A node's name for other processes: unique among the nodes a tree ever held since its
/// last reset, and kept by a re-root (which renumbers the slots). `(Tree::epoch, key)` names
/// one node for the tree's whole life.
pub type NodeKey = u64;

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
    /// The node's stable name ([`NodeKey`]); the root of a fresh tree has key 0.
    pub key: NodeKey,
}

/// An arena tree. Ids stay valid until the node is removed or the tree is re-rooted
/// (which compacts it and returns the old → new id map).
#[derive(Debug, Clone)]
pub struct Tree<const NX: usize, const NU: usize> {
    nodes: Vec<Node<NX, NU>>,
    free: Vec<NodeId>,
    root: NodeId,
    alive: usize,
    /// The key the next added node gets.
    next_key: NodeKey,
    /// How many times the tree was reset: keys of an earlier epoch name nothing here.
    epoch: u64,
}

impl<const NX: usize, const NU: usize> Tree<NX, NU> {
    /// A tree holding only `root`.
    pub fn new(root: State<NX>) -> Self {
        Tree { nodes: vec![Self::root_node(root)], free: Vec::new(), root: 0, alive: 1, next_key: 1, epoch: 0 }
    }

    fn root_node(state: State<NX>) -> Node<NX, NU> {
        Node {
            state,
            control: Control::<NU>::zeros(),
            parent: None,
            children: Vec::new(),
            cost: 0.0,
            generation: 0,
            alive: true,
            key: 0,
        }
    }

    pub fn root(&self) -> NodeId {
        self.root
    }

    /// How many times the tree was reset (0 for a new tree): with [`Node::key`], the name
    /// of a node across processes.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The live node with `key` within `depth` levels below the root (breadth-first): the
    /// replanner's re-root target is a child of the root, or deeper when it fell behind.
    pub fn find_key(&self, key: NodeKey, depth: usize) -> Option<NodeId> {
        let mut level = vec![self.root];
        for _ in 0..=depth {
            if level.is_empty() {
                break;
            }
            if let Some(&id) = level.iter().find(|&&id| self.nodes[id as usize].key == key) {
                return Some(id);
            }
            level = level.iter().flat_map(|&id| self.nodes[id as usize].children.iter().copied()).collect();
        }
        None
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
        let key = self.next_key;
        self.next_key += 1;
        let id = match self.free.pop() {
            Some(id) => {
                let n = &mut self.nodes[id as usize];
                n.key = key;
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
                    key,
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

    /// Back to a single root at `root`, keeping the arena's allocation (a replanner that
    /// restarts every lap should not give its memory back and take it again).
    pub fn reset(&mut self, root: State<NX>) {
        self.nodes.clear();
        self.nodes.push(Self::root_node(root));
        self.free.clear();
        self.root = 0;
        self.alive = 1;
        self.next_key = 1;
        self.epoch += 1;
    }

    /// Makes `new_root` the root: keeps only its descendants, compacted in breadth-first
    /// order, with costs recomputed by `edge_cost(parent_state, child_state)`. Returns the
    /// map from old slot to new id (`None` for deleted nodes).
    ///
    /// The compaction moves nodes within the arena, so a re-root allocates 12 bytes per
    /// slot of bookkeeping, never a second arena: the replanner's peak memory is one tree.
    pub fn reroot(
        &mut self,
        new_root: NodeId,
        edge_cost: impl Fn(&State<NX>, &State<NX>) -> f64,
    ) -> Vec<Option<NodeId>> {
        assert!(self.contains(new_root));
        let slots = self.nodes.len();
        let mut map = vec![None; slots];
        // The kept nodes in breadth-first order: their new ids.
        let mut order = vec![new_root];
        map[new_root as usize] = Some(0);
        let mut head = 0;
        while let Some(&o) = order.get(head) {
            head += 1;
            for &c in &self.nodes[o as usize].children {
                map[c as usize] = Some(order.len() as NodeId);
                order.push(c);
            }
        }
        // Each kept node swaps into its new slot: `at[slot]` is the old id now held in
        // `slot`, `pos[old]` the slot now holding old node `old`.
        let mut at: Vec<NodeId> = (0..slots as NodeId).collect();
        let mut pos = at.clone();
        for (i, &o) in order.iter().enumerate() {
            let from = pos[o as usize] as usize;
            if from != i {
                self.nodes.swap(i, from);
                let displaced = at[i];
                at[from] = displaced;
                pos[displaced as usize] = from as NodeId;
                at[i] = o;
                pos[o as usize] = i as NodeId;
            }
        }
        self.nodes.truncate(order.len());
        // Links renumbered and costs recomputed, parents before children (breadth-first).
        for i in 0..self.nodes.len() {
            let (before, rest) = self.nodes.split_at_mut(i);
            let n = &mut rest[0];
            for c in &mut n.children {
                *c = map[*c as usize].expect("a kept node's children are kept");
            }
            n.generation = 0;
            if i == 0 {
                n.parent = None;
                n.cost = 0.0;
                n.control = Control::<NU>::zeros();
            } else {
                let p = n.parent.and_then(|p| map[p as usize]).expect("a kept node's parent is kept");
                n.parent = Some(p);
                let parent = &before[p as usize];
                n.cost = parent.cost + edge_cost(&parent.state, &n.state);
            }
        }
        self.alive = self.nodes.len();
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

    /// The in-place compaction against breadth-first order read off a copy of the tree:
    /// random trees with freed slots reused, re-rooted at random nodes, many times over.
    #[test]
    fn reroot_in_place_matches_breadth_first_order() {
        use rand::Rng;
        let mut rng = aura_model::rng::stream(7, 0);
        let mut t = Tree::<1, 1>::new(s(0.0));
        for round in 0..200 {
            for _ in 0..rng.random_range(1..60) {
                let ids: Vec<NodeId> = t.ids().collect();
                let parent = ids[rng.random_range(0..ids.len())];
                let x = rng.random_range(-10.0..10.0);
                t.add(parent, s(x), Control::<1>::new(x), 1.0);
            }
            for _ in 0..rng.random_range(0..10) {
                let leaves: Vec<NodeId> = t.ids().filter(|&i| i != t.root() && t.node(i).children.is_empty()).collect();
                if let Some(&leaf) = leaves.get(rng.random_range(0..leaves.len().max(1))) {
                    t.remove_leaf(leaf);
                }
            }
            let before = t.clone();
            let ids: Vec<NodeId> = before.ids().collect();
            let new_root = ids[rng.random_range(0..ids.len())];
            let mut order = vec![new_root];
            let mut head = 0;
            while let Some(&o) = order.get(head) {
                head += 1;
                order.extend(before.node(o).children.iter().copied());
            }
            let map = t.reroot(new_root, line);
            assert_eq!(t.len(), order.len(), "round {round}");
            assert_eq!(t.slots(), order.len(), "round {round}: compacted");
            for (new, &old) in order.iter().enumerate() {
                assert_eq!(map[old as usize], Some(new as NodeId));
                let (n, o) = (t.node(new as NodeId), before.node(old));
                assert_eq!(n.state, o.state);
                assert_eq!(n.key, o.key, "round {round}: a re-root keeps every node's key");
                assert_eq!(t.find_key(o.key, usize::MAX), Some(new as NodeId));
                let children: Vec<_> = o.children.iter().map(|&c| map[c as usize].unwrap()).collect();
                assert_eq!(n.children, children, "round {round}: children in order");
                match n.parent {
                    None => assert_eq!((new, n.cost), (0, 0.0)),
                    Some(p) => {
                        assert_eq!(Some(p), map[o.parent.unwrap() as usize]);
                        assert_eq!(n.control, o.control);
                        assert_eq!(n.cost, t.cost(p) + line(t.state(p), &n.state));
                    }
                }
            }
            assert_eq!(map.iter().flatten().count(), order.len());
        }
    }

    #[test]
    fn reset_keeps_the_arena() {
        let mut t = Tree::<1, 1>::new(s(0.0));
        for i in 0..100 {
            t.add(0, s(i as f64), Control::<1>::zeros(), 1.0);
        }
        let capacity = t.nodes.capacity();
        t.reset(s(5.0));
        assert_eq!((t.len(), t.slots(), t.root()), (1, 1, 0));
        assert_eq!(t.state(0), &s(5.0));
        assert_eq!(t.nodes.capacity(), capacity);
        assert_eq!((t.epoch(), t.node(0).key), (1, 0), "a reset begins a new epoch of keys");
    }

    #[test]
    fn keys_are_never_reused_within_an_epoch() {
        let mut t = Tree::<1, 1>::new(s(0.0));
        let a = t.add(0, s(1.0), Control::<1>::zeros(), 1.0);
        let b = t.add(a, s(2.0), Control::<1>::zeros(), 1.0);
        let kb = t.node(b).key;
        t.remove_leaf(b);
        let c = t.add(a, s(3.0), Control::<1>::zeros(), 1.0);
        assert_eq!(c, b, "the slot is reused");
        assert_ne!(t.node(c).key, kb, "its key is not");
        assert_eq!(t.find_key(kb, 5), None);
        assert_eq!(t.find_key(t.node(c).key, 5), Some(c));
        assert_eq!(t.find_key(t.node(c).key, 0), None, "deeper than asked");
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
