//! SST's selection index: the active nodes bucketed by index point, each bucket keeping its
//! nodes' costs, ids and states side by side.
//!
//! BestNear in the 6-D double integrator meets thousands of candidates per query (the
//! radius is half the velocity range and the grid can only afford position axes). Reading
//! each candidate's cost and state from the tree arena is a random load; here the costs of
//! a bucket are one contiguous array, scanned first, and a state is read only for the few
//! candidates cheaper than the best so far. Items and their order are those of a
//! [`crate::grid::Grid`] over the same cells, so results are the same.
use crate::cells::Cells;
use aura_model::State;

#[derive(Debug, Clone)]
struct Bucket<const NX: usize> {
    costs: Vec<f64>,
    ids: Vec<u32>,
    states: Vec<State<NX>>,
}

impl<const NX: usize> Bucket<NX> {
    fn new() -> Self {
        Bucket { costs: Vec::new(), ids: Vec::new(), states: Vec::new() }
    }
}

/// Node ids with their cost and state, bucketed by the cell of their index point.
#[derive(Debug, Clone)]
pub struct StateIndex<const NX: usize> {
    cells: Cells,
    buckets: Vec<Bucket<NX>>,
    len: usize,
}

impl<const NX: usize> StateIndex<NX> {
    pub fn new(cells: Cells) -> Self {
        StateIndex { buckets: vec![Bucket::new(); cells.count()], cells, len: 0 }
    }

    /// Empties every bucket, keeping the allocation.
    pub fn clear(&mut self) {
        for b in &mut self.buckets {
            b.costs.clear();
            b.ids.clear();
            b.states.clear();
        }
        self.len = 0;
    }

    /// Adds `id` with its index point, cost and state. Costs must stay as given until
    /// it is removed (SST never rewires; re-rooting rebuilds the index).
    pub fn insert(&mut self, id: u32, point: &[f64], cost: f64, state: State<NX>) {
        let b = &mut self.buckets[self.cells.cell_of(point)];
        b.costs.push(cost);
        b.ids.push(id);
        b.states.push(state);
        self.len += 1;
    }

    /// Removes `id`, which must have been inserted at `point`.
    pub fn remove(&mut self, id: u32, point: &[f64]) {
        let b = &mut self.buckets[self.cells.cell_of(point)];
        let at = b.ids.iter().position(|&x| x == id).expect("removing an id that is not in the index");
        // Keep insertion order: iteration order, hence ties, stay deterministic.
        b.costs.remove(at);
        b.ids.remove(at);
        b.states.remove(at);
        self.len -= 1;
    }

    /// The cheapest node whose `distance` is at most `radius` (among equal costs the first
    /// visited, in a fixed order); `distance` must be bounded below by the Euclidean distance of index points.
    #[inline]
    pub fn best_near(&self, p: &[f64], radius: f64, distance: impl Fn(&State<NX>) -> f64) -> Option<(u32, f64)> {
        let mut best: Option<(u32, f64)> = None;
        self.cells.for_each_near(p, radius, |c| {
            let b = &self.buckets[c];
            for (i, &cost) in b.costs.iter().enumerate() {
                if best.is_none_or(|(_, bc)| cost < bc) && distance(&b.states[i]) <= radius {
                    best = Some((b.ids[i], cost));
                }
            }
        });
        best
    }

    /// The item minimising `distance`, which must be at least `weight` times the Euclidean
    /// distance of index points.
    pub fn nearest(&self, p: &[f64], weight: f64, distance: impl Fn(&State<NX>) -> f64) -> Option<(u32, f64)> {
        if self.len == 0 {
            return None;
        }
        self.cells.nearest(p, weight, |c, best| {
            let b = &self.buckets[c];
            for (i, s) in b.states.iter().enumerate() {
                let d = distance(s);
                if best.is_none_or(|(_, bd)| d < bd) {
                    *best = Some((b.ids[i], d));
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::MAX_DIMS;
    use aura_model::rng::stream;
    use rand::Rng;

    /// Oracle: best_near and nearest equal brute force over the live items, with removals.
    #[test]
    fn matches_brute_force() {
        let (min, max) = ([-3.0, -3.0, 0.0], [3.0, 3.0, 3.0]);
        let cells = Cells::new(3, &min, &max, 0.5, [false; MAX_DIMS]);
        let mut index = StateIndex::<6>::new(cells);
        let mut rng = stream(21, 0);
        let mut rng2 = stream(21, 1);
        let mut sample = || {
            State::<6>::from_fn(|i, _| if i < 3 { rng.random_range(min[i] - 0.3..max[i] + 0.3) } else { rng.random_range(-0.5..0.5) })
        };
        let items: Vec<(State<6>, f64)> = (0..2000).map(|_| (sample(), 0.0)).collect();
        let items: Vec<(State<6>, f64)> = items.into_iter().map(|(s, _)| (s, rng2.random::<f64>())).collect();
        for (id, (s, c)) in items.iter().enumerate() {
            index.insert(id as u32, &s.as_slice()[..3], *c, *s);
        }
        for id in (0..2000).step_by(5) {
            index.remove(id as u32, &items[id].0.as_slice()[..3]);
        }
        assert_eq!(index.len, 1600);
        let live = || (0..2000usize).filter(|id| id % 5 != 0);
        for _ in 0..200 {
            let q = sample();
            let dist = |s: &State<6>| (s - q).norm();
            let p = &q.as_slice()[..3];
            let brute = live()
                .filter(|&i| dist(&items[i].0) <= 0.5)
                .min_by(|&a, &b| items[a].1.total_cmp(&items[b].1));
            assert_eq!(index.best_near(p, 0.5, dist).map(|(id, _)| id as usize), brute);
            let nearest = live().map(|i| dist(&items[i].0)).fold(f64::INFINITY, f64::min);
            assert_eq!(index.nearest(p, 1.0, dist).unwrap().1, nearest);
        }
    }
}
