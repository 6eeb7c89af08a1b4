//! SST's selection index: the active nodes bucketed by index point, each bucket keeping its
//! nodes' costs, keys, ids and states side by side, in ascending order of cost.
//!
//! BestNear in the 6-D double integrator meets thousands of candidates per query, few of
//! them in the ball: the radius is half the velocity range, and a grid affords position axes
//! only (velocity cells as wide as the radius separate nothing). What cuts the work:
//! - reading each candidate from the tree arena is a random load; here a bucket's costs are
//!   one contiguous array, and a state is read only for candidates cheaper than the best so
//!   far;
//! - buckets are sorted by cost, so a bucket's scan stops at its first node in the ball or
//!   at the first node no cheaper than the best found so far; the query's own cell goes
//!   first, as it holds the most nodes in the ball;
//! - the metric is a sum of norms over groups of index axes (`System::index_groups`): a
//!   node in a cell at distance g from the query is in the ball only if its coordinate on an
//!   axis outside the grid's groups (the double integrator's x velocity, the key) is within
//!   r − g of the query's, a test on the key array before the state is read.
//!
//! Answers are the least cost in the ball (nearest: least distance), the first met among
//! equals in a fixed order.
//!
//! Measured before choosing (DI, 150 000 iterations, quiet machine): node ids in a grid with
//! cost and state read from the tree, 31 k it/s; costs and states inline, 68 k; cells outside
//! the ball skipped, 86–97 k; a Bentley–Saxe forest of kd-trees over all six coordinates
//! with subtree cost bounds, 35 k (≈ 60 leaves met per query: boxes prune poorly in 6-D);
//! a chunked branch-free bound over all candidates' coordinates, 40 k (memory-bound);
//! buckets sorted by the key and scanned over the key's range (two binary searches), +17%
//! over unsorted at 400 000 iterations; one bucket per key slab instead, 5–10% slower; an
//! early exit on squared partial sums, slower (mispredicted branches). Sorted by cost
//! instead of by key (paired runs, 500 000 iterations): DI serial 10.09 → 8.59 s, car
//! serial 6.67 → 6.20 s, parallel alike; cost-sorted slabs of the key inside each cell
//! (2, 4, 8) no better; cells of half the radius slower (DI 11 %, car 2.3×).
use crate::cells::Cells;
use crate::occupancy::Occupancy;
use aura_model::system::{IndexPoint, INDEX_DIMS};
use aura_model::State;

/// Relative slack on range bounds: rounding must never exclude a true neighbour.
const SLACK: f64 = 1e-9;

#[derive(Debug, Clone)]
struct Bucket<const NX: usize> {
    /// The key coordinate of each node (all 0 without a key axis).
    keys: Vec<f64>,
    /// Ascending: a scan stops at the first node in the ball.
    costs: Vec<f64>,
    ids: Vec<u32>,
    states: Vec<State<NX>>,
}

impl<const NX: usize> Bucket<NX> {
    fn new() -> Self {
        Bucket { keys: Vec::new(), costs: Vec::new(), ids: Vec::new(), states: Vec::new() }
    }

    /// Sorts the arrays by cost; equal costs keep their order, as `insert` places a node
    /// after its equals.
    fn sort_by_cost(&mut self) {
        let mut order: Vec<usize> = (0..self.costs.len()).collect();
        order.sort_by(|&i, &j| self.costs[i].total_cmp(&self.costs[j]));
        self.keys = order.iter().map(|&i| self.keys[i]).collect();
        self.costs = order.iter().map(|&i| self.costs[i]).collect();
        self.ids = order.iter().map(|&i| self.ids[i]).collect();
        self.states = order.iter().map(|&i| self.states[i]).collect();
    }

    /// Puts a node at position `at`, keeping the arrays parallel.
    fn insert_at(&mut self, at: usize, key: f64, cost: f64, id: u32, state: State<NX>) {
        self.keys.insert(at, key);
        self.costs.insert(at, cost);
        self.ids.insert(at, id);
        self.states.insert(at, state);
    }
}

/// Node ids with their cost and state, bucketed by the cell of their index point.
#[derive(Debug, Clone)]
pub struct StateIndex<const NX: usize> {
    cells: Cells,
    /// The index axis buckets are sorted by, if one lies outside the grid's norm groups.
    key: Option<usize>,
    buckets: Vec<Bucket<NX>>,
    /// Which cells and blocks of cells hold nodes: the nearest fallback skips empty space.
    occupancy: Occupancy,
    len: usize,
}

impl<const NX: usize> StateIndex<NX> {
    /// An index over `cells`, whose axes are the leading index axes. `groups` (see
    /// `System::index_groups`) and `varies` (which index axes are not constant) choose the
    /// key: the first varying axis past the grid's whose group no grid axis shares.
    pub fn new(cells: Cells, groups: [u8; INDEX_DIMS], varies: [bool; INDEX_DIMS]) -> Self {
        let grid = &groups[..cells.dims()];
        let key = (cells.dims()..INDEX_DIMS).find(|&k| varies[k] && !grid.contains(&groups[k]));
        StateIndex {
            buckets: vec![Bucket::new(); cells.count()],
            occupancy: Occupancy::new(&cells),
            cells,
            key,
            len: 0,
        }
    }

    /// Empties every bucket, keeping the allocation, in time that follows the occupied cells.
    pub fn clear(&mut self) {
        let buckets = &mut self.buckets;
        self.occupancy.drain(self.len, |c| {
            let b = &mut buckets[c];
            b.keys.clear();
            b.costs.clear();
            b.ids.clear();
            b.states.clear();
        });
        self.len = 0;
    }

    fn key_of(&self, point: &IndexPoint) -> f64 {
        self.key.map_or(0.0, |k| point[k])
    }

    /// Adds `id` with its index point, cost and state. Costs must stay as given until
    /// it is removed (SST never rewires; re-rooting rebuilds the index).
    pub fn insert(&mut self, id: u32, point: &IndexPoint, cost: f64, state: State<NX>) {
        let key = self.key_of(point);
        let c = self.cells.coords(point);
        let b = &mut self.buckets[self.cells.index(&c)];
        // After equal costs: among equals, insertion order is kept.
        let at = b.costs.partition_point(|&c| c <= cost);
        b.insert_at(at, key, cost, id, state);
        self.occupancy.add(&c);
        self.len += 1;
    }

    /// Renumbers the nodes in place after a re-root: `f` gives each node's new id and cost,
    /// or `None` for a node that left the index. A bucket is re-sorted only where the new
    /// costs changed its order; time follows the nodes, with no allocation per bucket.
    pub fn remap(&mut self, mut f: impl FnMut(u32) -> Option<(u32, f64)>) {
        for c in self.occupancy.occupied(self.len) {
            let b = &mut self.buckets[c];
            let mut kept = 0;
            for i in 0..b.ids.len() {
                if let Some((id, cost)) = f(b.ids[i]) {
                    (b.ids[kept], b.costs[kept], b.keys[kept], b.states[kept]) = (id, cost, b.keys[i], b.states[i]);
                    kept += 1;
                }
            }
            let gone = b.ids.len() - kept;
            b.keys.truncate(kept);
            b.costs.truncate(kept);
            b.ids.truncate(kept);
            b.states.truncate(kept);
            if !b.costs.is_sorted() {
                b.sort_by_cost();
            }
            if gone > 0 {
                self.occupancy.remove_n(&self.occupancy.coords_of(c), gone as u32);
                self.len -= gone;
            }
        }
    }

    /// Removes `id`, which must have been inserted at `point` with `cost`.
    pub fn remove(&mut self, id: u32, point: &IndexPoint, cost: f64) {
        let c = self.cells.coords(point);
        self.occupancy.remove(&c);
        let b = &mut self.buckets[self.cells.index(&c)];
        let from = b.costs.partition_point(|&c| c < cost);
        let at = from + b.ids[from..].iter().position(|&x| x == id).expect("removing an id that is not in the index");
        b.keys.remove(at);
        b.costs.remove(at);
        b.ids.remove(at);
        b.states.remove(at);
        self.len -= 1;
    }

    /// The cheapest node within `radius` of `q` by the exact test `within`. The metric must
    /// be at least the sum of the group norms of index-point differences.
    #[inline]
    pub fn best_near(&self, q: &IndexPoint, radius: f64, within: impl Fn(&State<NX>) -> bool) -> Option<(u32, f64)> {
        let mut best: Option<(u32, f64)> = None;
        let key = self.key_of(q);
        // The query's own cell first: it holds the most nodes in the ball, and the cheaper
        // its best, the sooner the scans of the other cells stop.
        let home = self.cells.cell_of(q);
        // Without a key axis (the car) the key test is skipped, and its array never read.
        let keyed = self.key.is_some();
        let mut scan = |c: usize, gap: f64| {
            let b = &self.buckets[c];
            // A node in the ball lies within `half` of the query on the key axis.
            let half = radius - gap + SLACK * (1.0 + radius + key.abs());
            let bound = best.map_or(f64::INFINITY, |(_, bc)| bc);
            for (i, &cost) in b.costs.iter().enumerate() {
                if cost >= bound {
                    return;
                }
                if (!keyed || (b.keys[i] - key).abs() <= half) && within(&b.states[i]) {
                    best = Some((b.ids[i], cost));
                    return; // the rest of the bucket costs no less
                }
            }
        };
        scan(home, 0.0);
        self.cells.for_each_near_with_gap(q, radius, |c, gap| {
            if c != home && self.occupancy.holds(c) {
                scan(c, gap)
            }
        });
        best
    }

    /// The node minimising `distance`, which must be at least `weight` times the Euclidean
    /// distance of index points and (when `weight` is 1) at least the sum of group norms.
    pub fn nearest(&self, q: &IndexPoint, weight: f64, distance: impl Fn(&State<NX>) -> f64) -> Option<(u32, f64)> {
        if self.len == 0 {
            return None;
        }
        let key = self.key_of(q);
        // With the sum of group norms, a node is no nearer than its cell's gap plus its
        // distance on the key axis: most are passed over without reading their state.
        let narrow = self.key.is_some() && weight == 1.0;
        self.occupancy.nearest(&self.cells, q, weight, |c, gap, best| {
            let b = &self.buckets[c];
            for (i, s) in b.states.iter().enumerate() {
                if narrow && best.is_some_and(|(_, bd)| gap + (b.keys[i] - key).abs() > bd * (1.0 + SLACK)) {
                    continue;
                }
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

    /// Oracle: best_near and nearest equal brute force over the live items, with removals,
    /// for a two-group metric (position norm + velocity norm, as the double integrator's)
    /// indexed by position cells and sorted by x velocity; from a lone node to a crowd, on
    /// the box and on one of 4× the area.
    #[test]
    fn matches_brute_force() {
        for (n, scale) in [1usize, 10, 100, 3000].into_iter().flat_map(|n| [(n, 1.0), (n, 2.0)]) {
            let mut lo = [-3.0, -3.0, 0.0, -0.5, -0.5, -0.5];
            let mut hi = [3.0, 3.0, 3.0, 0.5, 0.5, 0.5];
            for i in 0..2 {
                (lo[i], hi[i]) = (lo[i] * scale, hi[i] * scale);
            }
            let cells = Cells::new(3, &lo, &hi, 0.5, [false; MAX_DIMS]);
            let mut index = StateIndex::<6>::new(cells, [0, 0, 0, 1, 1, 1], [true; 6]);
            assert_eq!(index.key, Some(3));
            let mut rng = stream(21, n as u64 + scale as u64);
            let sample = |rng: &mut aura_model::rng::Rng| {
                State::<6>::from_fn(|i, _| {
                    if i < 3 {
                        rng.random_range(lo[i] - 0.3..hi[i] + 0.3)
                    } else {
                        rng.random_range(-0.5..0.5)
                    }
                })
            };
            let point = |s: &State<6>| -> IndexPoint { std::array::from_fn(|i| s[i]) };
            let items: Vec<(State<6>, f64)> = (0..n).map(|_| (sample(&mut rng), rng.random::<f64>())).collect();
            for (id, (s, c)) in items.iter().enumerate() {
                index.insert(id as u32, &point(s), *c, *s);
            }
            let removed = |id: usize| n >= 10 && id.is_multiple_of(5);
            // The same removals by an in-place remap that also renumbers (id + 1) and shifts
            // every cost (as a re-root does): the same nodes in the same order.
            let mut remapped = index.clone();
            remapped.remap(|id| (!removed(id as usize)).then(|| (id + 1, items[id as usize].1 - 0.25)));
            for id in (0..n).filter(|&id| removed(id)) {
                index.remove(id as u32, &point(&items[id].0), items[id].1);
            }
            let live = || (0..n).filter(|&id| !removed(id));
            assert_eq!(index.len, live().count());
            assert_eq!(remapped.len, index.len);
            for (a, b) in remapped.buckets.iter().zip(&index.buckets) {
                assert_eq!(a.ids, b.ids.iter().map(|id| id + 1).collect::<Vec<_>>());
                assert_eq!(a.costs, b.costs.iter().map(|c| c - 0.25).collect::<Vec<_>>());
                assert_eq!(a.keys, b.keys);
            }
            assert_eq!(remapped.occupancy.occupied(1 << 30), index.occupancy.occupied(1 << 30));
            for _ in 0..300 {
                let q = sample(&mut rng);
                let dist = |s: &State<6>| {
                    let d = s - q;
                    d.fixed_rows::<3>(0).norm() + d.fixed_rows::<3>(3).norm()
                };
                let brute =
                    live().filter(|&i| dist(&items[i].0) <= 0.5).min_by(|&a, &b| items[a].1.total_cmp(&items[b].1));
                assert_eq!(index.best_near(&point(&q), 0.5, |s| dist(s) <= 0.5).map(|(id, _)| id as usize), brute);
                let nearest = live().map(|i| dist(&items[i].0)).fold(f64::INFINITY, f64::min);
                assert_eq!(index.nearest(&point(&q), 1.0, dist).unwrap().1, nearest, "{n} nodes, scale {scale}");
            }
        }
    }

    /// The car's layout: every varying axis is a grid axis (the angle periodic), so there
    /// is no key and buckets are scanned whole.
    #[test]
    fn periodic_grid_without_key_matches_brute_force() {
        let period = std::f64::consts::TAU;
        let lo = [-2.0, -2.0, -0.5 * period, 0.0, 0.0, 0.0];
        let hi = [2.0, 2.0, 0.5 * period, 0.0, 0.0, 0.0];
        let per = [false, false, true, false, false, false];
        let cells = Cells::new(3, &lo, &hi, 0.4, per);
        let mut index = StateIndex::<3>::new(cells, [0, 0, 1, 1, 1, 1], [true, true, true, false, false, false]);
        assert_eq!(index.key, None);
        let dist = |a: &State<3>, b: &State<3>| {
            let mut d = (a[2] - b[2]).abs() % period;
            d = d.min(period - d);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() + d
        };
        let mut rng = stream(22, 0);
        let sample = |rng: &mut aura_model::rng::Rng| {
            State::<3>::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(lo[2]..hi[2]))
        };
        let point = |s: &State<3>| -> IndexPoint { [s[0], s[1], s[2], 0.0, 0.0, 0.0] };
        let items: Vec<(State<3>, f64)> = (0..2000).map(|_| (sample(&mut rng), rng.random::<f64>())).collect();
        for (id, (s, c)) in items.iter().enumerate() {
            index.insert(id as u32, &point(s), *c, *s);
        }
        for _ in 0..300 {
            let q = sample(&mut rng);
            let brute =
                (0..2000).filter(|&i| dist(&items[i].0, &q) <= 0.4).min_by(|&a, &b| items[a].1.total_cmp(&items[b].1));
            let got = index.best_near(&point(&q), 0.4, |s| dist(s, &q) <= 0.4);
            assert_eq!(got.map(|(id, _)| id as usize), brute);
            let nearest = items.iter().map(|(s, _)| dist(s, &q)).fold(f64::INFINITY, f64::min);
            assert_eq!(index.nearest(&point(&q), 1.0, |s| dist(s, &q)).unwrap().1, nearest);
        }
    }
}
