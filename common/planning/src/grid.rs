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

/// Items (ids, or ids with data a query reads) bucketed by the grid cell of their point.
#[derive(Debug, Clone)]
pub struct Grid<T = u32> {
    cells: Cells,
    items: Vec<Vec<T>>,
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
        Grid { items: vec![Vec::new(); cells.count()], cells, len: 0 }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties every cell, keeping the allocation.
    pub fn clear(&mut self) {
        for c in &mut self.items {
            c.clear();
        }
        self.len = 0;
    }

    /// The index of the cell holding point `p`.
    #[inline]
    pub fn cell_of(&self, p: &[f64]) -> usize {
        self.cells.cell_of(p)
    }

    pub fn insert(&mut self, item: T, p: &[f64]) {
        let i = self.cells.cell_of(p);
        self.items[i].push(item);
        self.len += 1;
    }

    /// Removes the first item `is` accepts in the cell of `p`, which must hold one.
    pub fn remove_where(&mut self, p: &[f64], is: impl Fn(&T) -> bool) {
        let cell = &mut self.items[self.cells.cell_of(p)];
        let at = cell.iter().position(is).expect("removing an item that is not in the grid");
        cell.remove(at); // keep insertion order: iteration order stays deterministic
        self.len -= 1;
    }

    /// Calls `f` for every item whose cell meets the ball of radius `r` around `p` (a
    /// superset of the items within distance `r`), each once.
    #[inline]
    pub fn for_each_near(&self, p: &[f64], r: f64, mut f: impl FnMut(T)) {
        self.cells.for_each_near(p, r, |c| self.items[c].iter().for_each(|&item| f(item)));
    }

    /// The item minimising `dist`, searching rings of cells outwards from `p` until no
    /// unvisited cell can hold anything closer. `weight` must satisfy
    /// `dist(item) >= weight · ‖p - point(item)‖` for every item (periodic axes the short way).
    pub fn nearest(&self, p: &[f64], weight: f64, mut dist: impl FnMut(T) -> f64) -> Option<(T, f64)> {
        if self.len == 0 {
            return None;
        }
        self.cells.nearest(p, weight, |c, _, best| {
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

    /// Oracle test: grid answers equal brute force on seeded random data, 2-D to 4-D,
    /// points outside the box included.
    #[test]
    fn nearest_and_radius_match_brute_force() {
        for dims in [2usize, 3, 4, 6] {
            let mut rng = aura_model::rng::stream(11, dims as u64);
            let min = [-3.0, -2.0, 0.0, 0.0, -1.0, -1.0];
            let max = [3.0, 2.0, 3.0, 2.0, 1.0, 1.0];
            let mut g = Grid::new(dims, &min, &max, 0.37);
            let mut pts = Vec::new();
            let sample = |rng: &mut aura_model::rng::Rng| {
                let mut p = [0.0; MAX_DIMS];
                for i in 0..dims {
                    p[i] = rng.random_range(min[i] - 0.5..max[i] + 0.5); // some outside: clamped
                }
                p
            };
            for id in 0..400u32 {
                let p = sample(&mut rng);
                g.insert(id, &p);
                pts.push(p);
            }
            for id in (0..400u32).step_by(3) {
                g.remove(id, &pts[id as usize]);
            }
            let alive = |id: u32| !id.is_multiple_of(3);
            for _ in 0..300 {
                let q = sample(&mut rng);
                let (id, d) = g.nearest(&q, 1.0, |id| dist(&q, &pts[id as usize])).unwrap();
                let brute =
                    (0..400u32).filter(|&i| alive(i)).map(|i| dist(&q, &pts[i as usize])).fold(f64::INFINITY, f64::min);
                assert_eq!(d, brute);
                assert!(alive(id));
                let mut near = Vec::new();
                g.for_each_near(&q, 0.5, |id| {
                    if dist(&q, &pts[id as usize]) <= 0.5 {
                        near.push(id)
                    }
                });
                near.sort();
                let expect: Vec<u32> = (0..400u32).filter(|&i| alive(i) && dist(&q, &pts[i as usize]) <= 0.5).collect();
                assert_eq!(near, expect);
            }
        }
    }

    /// The same oracle with a periodic third axis (an angle), distances the short way.
    #[test]
    fn periodic_axis_matches_brute_force() {
        let period = std::f64::consts::TAU * 0.5;
        let (min, max) = ([-2.0, -1.0, -0.5 * period], [2.0, 1.0, 0.5 * period]);
        let mut g = Grid::with_periodic(3, &min, &max, 0.3, [false, false, true, false, false, false]);
        let dist = |a: &[f64; 3], b: &[f64; 3]| {
            let mut d = (a[2] - b[2]).abs() % period;
            d = d.min(period - d);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + d * d).sqrt()
        };
        let mut rng = aura_model::rng::stream(12, 0);
        let sample = |rng: &mut aura_model::rng::Rng| {
            [rng.random_range(-2.5..2.5), rng.random_range(-1.5..1.5), rng.random_range(-0.5 * period..0.5 * period)]
        };
        let pts: Vec<[f64; 3]> = (0..300).map(|_| sample(&mut rng)).collect();
        for (id, p) in pts.iter().enumerate() {
            g.insert(id as u32, p);
        }
        for _ in 0..300 {
            let q = sample(&mut rng);
            let (_, d) = g.nearest(&q, 1.0, |id| dist(&q, &pts[id as usize])).unwrap();
            let brute = pts.iter().map(|p| dist(&q, p)).fold(f64::INFINITY, f64::min);
            assert_eq!(d, brute);
            let mut near = Vec::new();
            g.for_each_near(&q, 0.4, |id| {
                if dist(&q, &pts[id as usize]) <= 0.4 {
                    near.push(id)
                }
            });
            near.sort();
            let expect: Vec<u32> = (0..300u32).filter(|&i| dist(&q, &pts[i as usize]) <= 0.4).collect();
            assert_eq!(near, expect, "each id once, none missed");
        }
    }
}
