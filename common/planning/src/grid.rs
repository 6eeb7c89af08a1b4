//! A uniform grid over index points holding item ids: the neighbour index of every planner.
//!
//! Why not a kd-tree crate (kiddo, ...): the metrics here are weighted sums of a position
//! norm and an angle (with SE(2) wrap) or velocity norm, not an L_p norm kd-trees prune
//! with; the workspace is a bounded box; and re-rooting needs a cheap full rebuild. Every
//! metric is bounded below by `position_weight · ‖Δpos‖`, so a grid over positions answers
//! radius and nearest queries exactly with the true metric evaluated on the candidates,
//! angle wrap included, and is rebuilt in one pass.
use crate::cells::Cells;
pub use crate::cells::{MAX_CELLS, MAX_DIMS};
use crate::occupancy::Occupancy;

/// Items (ids, or ids with data a query reads) bucketed by the grid cell of their point.
#[derive(Debug, Clone)]
pub struct Grid<T = u32> {
    cells: Cells,
    items: Vec<Vec<T>>,
    /// Which cells and blocks of cells hold items: nearest searches skip empty space.
    occupancy: Occupancy,
    len: usize,
}

impl Grid<u32> {
    /// Removes `id`, which must have been inserted at `p`.
    pub fn remove(&mut self, id: u32, p: &[f64]) {
        self.remove_where(p, |&x| x == id);
    }
}

impl<T: Copy> Grid<T> {
    /// A grid over the box [`min`, `max`] in the first `dims` coordinates with cells of
    /// side `cell`. Points outside the box are clamped into its border cells, which keeps
    /// every query exact.
    pub fn new(dims: usize, min: &[f64], max: &[f64], cell: f64) -> Self {
        Self::with_periodic(dims, min, max, cell, [false; MAX_DIMS])
    }

    /// As [`Grid::new`], where an axis marked periodic wraps around: [`min`, `max`) is
    /// one period, and distances along it are taken the short way round.
    pub fn with_periodic(dims: usize, min: &[f64], max: &[f64], cell: f64, periodic: [bool; MAX_DIMS]) -> Self {
        Self::from_cells(Cells::new(dims, min, max, cell, periodic))
    }

    /// An empty grid over the given cells.
    pub fn from_cells(cells: Cells) -> Self {
        Grid { items: vec![Vec::new(); cells.count()], occupancy: Occupancy::new(&cells), cells, len: 0 }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties every cell, keeping the allocation, in time that follows the occupied cells.
    pub fn clear(&mut self) {
        let items = &mut self.items;
        self.occupancy.drain(self.len, |c| items[c].clear());
        self.len = 0;
    }

    /// The index of the cell holding point `p`.
    #[inline]
    pub fn cell_of(&self, p: &[f64]) -> usize {
        self.cells.cell_of(p)
    }

    pub fn insert(&mut self, item: T, p: &[f64]) {
        let c = self.cells.coords(p);
        self.items[self.cells.index(&c)].push(item);
        self.occupancy.add(&c);
        self.len += 1;
    }

    /// Removes the first item `is` accepts in the cell of `p`, which must hold one.
    pub fn remove_where(&mut self, p: &[f64], is: impl Fn(&T) -> bool) {
        let c = self.cells.coords(p);
        let cell = &mut self.items[self.cells.index(&c)];
        let at = cell.iter().position(is).expect("removing an item that is not in the grid");
        cell.remove(at); // keep insertion order: iteration order stays deterministic
        self.occupancy.remove(&c);
        self.len -= 1;
    }

    /// Calls `f` for every item whose cell meets the ball of radius `r` around `p` (a
    /// superset of the items within distance `r`), each once.
    #[inline]
    pub fn for_each_near(&self, p: &[f64], r: f64, mut f: impl FnMut(T)) {
        self.cells.for_each_near(p, r, |c| {
            if self.occupancy.holds(c) {
                self.items[c].iter().for_each(|&item| f(item))
            }
        });
    }

    /// The item minimising `dist`, searching occupied blocks of cells nearest first until
    /// no unvisited one can hold anything closer. `weight` must satisfy
    /// `dist(item) >= weight · ‖p - point(item)‖` for every item (periodic axes the short way).
    pub fn nearest(&self, p: &[f64], weight: f64, mut dist: impl FnMut(T) -> f64) -> Option<(T, f64)> {
        if self.len == 0 {
            return None;
        }
        self.occupancy.nearest(&self.cells, p, weight, |c, _, best| {
            for &item in &self.items[c] {
                let d = dist(item);
                if best.as_ref().is_none_or(|(_, b)| d < *b) {
                    *best = Some((item, d));
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn dist(a: &[f64; MAX_DIMS], b: &[f64; MAX_DIMS]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
    }

    /// Item counts of the oracle tests: a lone root, small trees (where a search must not
    /// walk the empty space between them), a crowded grid.
    const COUNTS: [usize; 4] = [1, 10, 100, 400];

    /// Oracle test: grid answers equal brute force on seeded random data, 2-D to 6-D,
    /// points outside the box included, on the box and on one of 4× the area.
    #[test]
    fn nearest_and_radius_match_brute_force() {
        for (dims, n, scale) in [2usize, 3, 4, 6]
            .into_iter()
            .flat_map(|d| COUNTS.map(|n| (d, n)))
            .flat_map(|(d, n)| [(d, n, 1.0), (d, n, 2.0)])
        {
            let mut rng = aura_model::rng::stream(11, (dims * 1000 + n) as u64 + scale as u64);
            let mut min = [-3.0, -2.0, 0.0, 0.0, -1.0, -1.0];
            let mut max = [3.0, 2.0, 3.0, 2.0, 1.0, 1.0];
            for i in 0..2 {
                (min[i], max[i]) = (min[i] * scale, max[i] * scale);
            }
            let mut g = Grid::new(dims, &min, &max, 0.37);
            let sample = |rng: &mut aura_model::rng::Rng| {
                let mut p = [0.0; MAX_DIMS];
                for i in 0..dims {
                    p[i] = rng.random_range(min[i] - 0.5..max[i] + 0.5); // some outside: clamped
                }
                p
            };
            let pts: Vec<_> = (0..n).map(|_| sample(&mut rng)).collect();
            for (id, p) in pts.iter().enumerate() {
                g.insert(id as u32, p);
            }
            // Remove every third item of the larger sets (never the last one standing).
            let alive = |id: u32| n < 10 || !id.is_multiple_of(3);
            for id in (0..n as u32).filter(|&id| !alive(id)) {
                g.remove(id, &pts[id as usize]);
            }
            for _ in 0..200 {
                let q = sample(&mut rng);
                let (id, d) = g.nearest(&q, 1.0, |id| dist(&q, &pts[id as usize])).unwrap();
                let live = || (0..n as u32).filter(|&i| alive(i));
                let brute = live().map(|i| dist(&q, &pts[i as usize])).fold(f64::INFINITY, f64::min);
                assert_eq!(d, brute, "{dims}-D, {n} items, scale {scale}");
                assert!(alive(id));
                let mut near = Vec::new();
                g.for_each_near(&q, 0.5, |id| {
                    if dist(&q, &pts[id as usize]) <= 0.5 {
                        near.push(id)
                    }
                });
                near.sort();
                let expect: Vec<u32> = live().filter(|&i| dist(&q, &pts[i as usize]) <= 0.5).collect();
                assert_eq!(near, expect);
            }
            // Cleared, the grid answers nothing, and fills again.
            g.clear();
            assert!(g.is_empty() && g.nearest(&pts[0], 1.0, |_| 0.0).is_none());
            g.insert(7, &pts[0]);
            assert_eq!(g.nearest(&sample(&mut rng), 1.0, |_| 1.0), Some((7, 1.0)));
        }
    }

    /// The same oracle with a periodic third axis (an angle), distances the short way.
    #[test]
    fn periodic_axis_matches_brute_force() {
        let period = std::f64::consts::TAU * 0.5;
        for (n, scale) in COUNTS.into_iter().flat_map(|n| [(n, 1.0), (n, 2.0)]) {
            let (min, max) = ([-2.0 * scale, -scale, -0.5 * period], [2.0 * scale, scale, 0.5 * period]);
            let mut g = Grid::with_periodic(3, &min, &max, 0.3, [false, false, true, false, false, false]);
            let dist = |a: &[f64; 3], b: &[f64; 3]| {
                let mut d = (a[2] - b[2]).abs() % period;
                d = d.min(period - d);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + d * d).sqrt()
            };
            let mut rng = aura_model::rng::stream(12, n as u64 + scale as u64);
            let sample = |rng: &mut aura_model::rng::Rng| {
                [
                    rng.random_range(min[0] - 0.5..max[0] + 0.5),
                    rng.random_range(min[1] - 0.5..max[1] + 0.5),
                    rng.random_range(-0.5 * period..0.5 * period),
                ]
            };
            let pts: Vec<[f64; 3]> = (0..n).map(|_| sample(&mut rng)).collect();
            for (id, p) in pts.iter().enumerate() {
                g.insert(id as u32, p);
            }
            for _ in 0..200 {
                let q = sample(&mut rng);
                let (_, d) = g.nearest(&q, 1.0, |id| dist(&q, &pts[id as usize])).unwrap();
                let brute = pts.iter().map(|p| dist(&q, p)).fold(f64::INFINITY, f64::min);
                assert_eq!(d, brute, "{n} items, scale {scale}");
                let mut near = Vec::new();
                g.for_each_near(&q, 0.4, |id| {
                    if dist(&q, &pts[id as usize]) <= 0.4 {
                        near.push(id)
                    }
                });
                near.sort();
                let expect: Vec<u32> = (0..n as u32).filter(|&i| dist(&q, &pts[i as usize]) <= 0.4).collect();
                assert_eq!(near, expect, "each id once, none missed");
            }
        }
    }

    /// A box too big for cells of the asked side gets coarser cells (never more than
    /// `MAX_CELLS`), and stays exact.
    #[test]
    fn huge_boxes_get_coarser_cells_and_stay_exact() {
        for (extent, cell) in [(1e9, 0.3), (1e300, 0.3), (6.0, 1e-300), (f64::INFINITY, 0.3)] {
            let (min, max) = ([-extent, -extent, 0.0], [extent, extent, 3.0]);
            let mut g = Grid::new(3, &min, &max, cell);
            assert!(g.cells.count() <= MAX_CELLS, "{extent} / {cell}: {} cells", g.cells.count());
            let pts = [[0.0, 0.0, 1.0], [1.0, -2.0, 2.0], [5.0, 5.0, 0.5]];
            for (id, p) in pts.iter().enumerate() {
                g.insert(id as u32, p);
            }
            let q = [4.0, 4.0, 0.0];
            let d = |id: u32| {
                dist(
                    &[q[0], q[1], q[2], 0.0, 0.0, 0.0],
                    &[pts[id as usize][0], pts[id as usize][1], pts[id as usize][2], 0.0, 0.0, 0.0],
                )
            };
            assert_eq!(g.nearest(&q, 1.0, d).map(|(id, _)| id), Some(2));
        }
    }
}
