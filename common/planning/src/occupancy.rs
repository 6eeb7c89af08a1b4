//! How many items each cell of a grid holds, and each block of 2, 4, 8, … cells per axis
//! up to one block over the whole grid: a nearest search descends from that top block into
//! occupied blocks only, nearest first, so its cost follows the items, not the empty cells
//! between them (a ring search outwards from the query cell visits every empty cell on the
//! way, which is what made small trees in big workspaces slow).
//!
//! Level 0 numbers its cells as [`Cells::cell_of`] does. A block at level l covers the
//! cells whose coordinates shifted right by l equal its own; its distance from a query
//! point is the distance to the union of those cells, border cells reaching to infinity and
//! periodic axes wrapping, so a block bound never exceeds the distance of any item inside.
use crate::cells::{Cells, MAX_DIMS};

/// One level of the pyramid: item counts per block.
#[derive(Debug, Clone)]
struct Level {
    /// Blocks per axis.
    counts: [usize; MAX_DIMS],
    strides: [usize; MAX_DIMS],
    items: Vec<u32>,
}

impl Level {
    fn index(&self, coords: &[usize; MAX_DIMS], shift: usize) -> usize {
        (0..MAX_DIMS).map(|i| (coords[i] >> shift) * self.strides[i]).sum()
    }
}

/// Occupancy counts of a grid at every power-of-two coarsening.
#[derive(Debug, Clone)]
pub struct Occupancy {
    /// How many leading axes are cut into cells (a block has up to 2^dims children).
    dims: usize,
    levels: Vec<Level>,
}

/// Most children a block has: two per grid axis.
const MAX_CHILDREN: usize = 1 << MAX_DIMS;

impl Occupancy {
    /// Empty counts for the cells of `cells`.
    pub fn new(cells: &Cells) -> Self {
        let fine = cells.axis_counts();
        let mut levels = Vec::new();
        for shift in 0.. {
            let counts: [usize; MAX_DIMS] = std::array::from_fn(|i| ((fine[i] - 1) >> shift) + 1);
            let mut strides = [0; MAX_DIMS];
            let mut total = 1;
            for i in 0..MAX_DIMS {
                strides[i] = total;
                total *= counts[i];
            }
            levels.push(Level { counts, strides, items: vec![0; total] });
            if total == 1 {
                break;
            }
        }
        Occupancy { dims: cells.dims(), levels }
    }

    /// Counts one more item in the cell at `coords` (from [`Cells::coords`]).
    pub fn add(&mut self, coords: &[usize; MAX_DIMS]) {
        for (shift, level) in self.levels.iter_mut().enumerate() {
            let at = level.index(coords, shift);
            level.items[at] += 1;
        }
    }

    /// Counts one item less in the cell at `coords`, which must hold one.
    pub fn remove(&mut self, coords: &[usize; MAX_DIMS]) {
        self.remove_n(coords, 1);
    }

    /// Whether cell `cell` holds an item: a 4-byte read, where a container's own bucket
    /// header may be a cache line (radius queries in sparse grids skip empty cells on it).
    #[inline]
    pub fn holds(&self, cell: usize) -> bool {
        self.levels[0].items[cell] != 0
    }

    /// Whether no cell holds an item.
    pub fn is_empty(&self) -> bool {
        self.levels.last().is_none_or(|top| top.items[0] == 0)
    }

    /// The occupied cells, in cell order. With few `items` the search descends into
    /// occupied blocks only; with many, a linear pass over the cells is cheaper (a descent
    /// costs levels × 2^dims steps per item).
    pub fn occupied(&self, items: usize) -> Vec<usize> {
        let mut cells = Vec::new();
        if self.descends(items) {
            self.collect_block(self.levels.len() - 1, [0; MAX_DIMS], &mut cells);
        } else {
            cells.extend(self.levels[0].items.iter().enumerate().filter(|(_, &n)| n != 0).map(|(c, _)| c));
        }
        cells
    }

    fn descends(&self, items: usize) -> bool {
        items.saturating_mul(self.levels.len() << self.dims) < self.levels[0].items.len() / 4
    }

    fn collect_block(&self, level: usize, block: [usize; MAX_DIMS], cells: &mut Vec<usize>) {
        let at = self.levels[level].index(&block, 0);
        if self.levels[level].items[at] == 0 {
            return;
        }
        if level == 0 {
            return cells.push(at);
        }
        for k in 0..1 << self.dims {
            if let Some(child) = child(&block, k, &self.levels[level - 1].counts) {
                self.collect_block(level - 1, child, cells);
            }
        }
    }

    /// The coordinates of cell `cell`.
    pub fn coords_of(&self, cell: usize) -> [usize; MAX_DIMS] {
        let l = &self.levels[0];
        std::array::from_fn(|i| (cell / l.strides[i]) % l.counts[i])
    }

    /// Calls `f` with every occupied cell and resets every count to zero, in time that
    /// follows the occupied cells (or a linear pass, when most are).
    pub fn drain(&mut self, items: usize, mut f: impl FnMut(usize)) {
        let cells = self.occupied(items);
        cells.iter().for_each(|&c| f(c));
        if self.descends(items) {
            for &c in &cells {
                let coords = self.coords_of(c);
                for (shift, level) in self.levels.iter_mut().enumerate() {
                    let at = level.index(&coords, shift);
                    level.items[at] = 0;
                }
            }
        } else {
            self.levels.iter_mut().for_each(|l| l.items.fill(0));
        }
    }

    /// Counts `n` items less in the cell at `coords`, which must hold them.
    pub fn remove_n(&mut self, coords: &[usize; MAX_DIMS], n: u32) {
        for (shift, level) in self.levels.iter_mut().enumerate() {
            let at = level.index(coords, shift);
            level.items[at] -= n;
        }
    }

    /// A nearest-item search: `scan` looks at the items of one cell (given with its
    /// Euclidean distance from `p`) and keeps the best `(item, distance)` so far. Blocks are
    /// visited depth first, nearest child first, skipping every block that cannot hold
    /// anything closer. Distances must satisfy `distance >= weight · ‖p - point‖`
    /// (periodic axes the short way).
    pub fn nearest<T>(
        &self,
        cells: &Cells,
        p: &[f64],
        weight: f64,
        mut scan: impl FnMut(usize, f64, &mut Option<(T, f64)>),
    ) -> Option<(T, f64)> {
        let mut best = None;
        if !self.is_empty() {
            let search = Search { cells, p, weight };
            search.descend(self, self.levels.len() - 1, [0; MAX_DIMS], 0.0, &mut best, &mut scan);
        }
        best
    }
}

/// Child `k` of `block` one level down (whose blocks per axis are `counts`): bit i of `k`
/// picks the lower or upper half along axis i; `None` past the grid's edge.
#[inline]
fn child(block: &[usize; MAX_DIMS], k: usize, counts: &[usize; MAX_DIMS]) -> Option<[usize; MAX_DIMS]> {
    let mut c = [0; MAX_DIMS];
    for i in 0..MAX_DIMS {
        c[i] = 2 * block[i] + ((k >> i) & 1);
        if c[i] >= counts[i] {
            return None;
        }
    }
    Some(c)
}

/// One nearest query's fixed inputs.
struct Search<'a> {
    cells: &'a Cells,
    p: &'a [f64],
    weight: f64,
}

impl Search<'_> {
    /// Whether a block `gap2` (squared) from the query may hold something closer than `best`.
    fn promising<T>(&self, gap2: f64, best: &Option<(T, f64)>) -> bool {
        best.as_ref().is_none_or(|(_, d)| gap2 < (d / self.weight).powi(2))
    }

    fn descend<T>(
        &self,
        occupancy: &Occupancy,
        level: usize,
        block: [usize; MAX_DIMS],
        gap2: f64,
        best: &mut Option<(T, f64)>,
        scan: &mut impl FnMut(usize, f64, &mut Option<(T, f64)>),
    ) {
        if level == 0 {
            return scan(occupancy.levels[0].index(&block, 0), gap2.sqrt(), best);
        }
        // The children's order lives on the stack: 8 slots cover grids of up to 3 axes.
        if occupancy.dims <= 3 {
            self.descend_children::<8, T>(occupancy, level, block, best, scan)
        } else {
            self.descend_children::<MAX_CHILDREN, T>(occupancy, level, block, best, scan)
        }
    }

    /// Visits the occupied children of `block` (at most `N`) nearest first.
    fn descend_children<const N: usize, T>(
        &self,
        occupancy: &Occupancy,
        level: usize,
        block: [usize; MAX_DIMS],
        best: &mut Option<(T, f64)>,
        scan: &mut impl FnMut(usize, f64, &mut Option<(T, f64)>),
    ) {
        let below = &occupancy.levels[level - 1];
        // Per axis, the squared gap to the lower and to the upper half of the block.
        let shift = level - 1;
        let fine = self.cells.axis_counts();
        let dims = occupancy.dims;
        let mut halves = [[0.0f64; 2]; MAX_DIMS];
        for i in 0..dims {
            for (h, half) in halves[i].iter_mut().enumerate() {
                let x = 2 * block[i] + h;
                if x < below.counts[i] {
                    let b = ((x + 1) << shift).min(fine[i]) - 1;
                    *half = self.cells.range_gap(i, x << shift, b, self.p[i]).powi(2);
                }
            }
        }
        // (squared gap, child number) of the occupied children, nearest first.
        let mut order = [(0.0f64, 0u8); N];
        let mut m = 0;
        for k in 0..1usize << dims {
            let Some(c) = child(&block, k, &below.counts) else { continue };
            if below.items[below.index(&c, 0)] == 0 {
                continue;
            }
            let g2 = (0..dims).map(|i| halves[i][(k >> i) & 1]).sum::<f64>();
            order[m] = (g2, k as u8);
            m += 1;
        }
        let order = &mut order[..m];
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(g2, k) in order.iter() {
            if !self.promising(g2, best) {
                return; // the rest are no nearer
            }
            let c = child(&block, k as usize, &below.counts).expect("an occupied child exists");
            self.descend(occupancy, level - 1, c, g2, best, scan);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_drain_and_emptiness() {
        let cells = Cells::new(2, &[0.0, 0.0], &[10.0, 3.0], 1.0, [false; MAX_DIMS]);
        let mut occ = Occupancy::new(&cells);
        assert!(occ.is_empty());
        let a = cells.coords(&[0.5, 0.5]);
        let b = cells.coords(&[9.5, 2.5]);
        occ.add(&a);
        occ.add(&b);
        occ.add(&b);
        occ.remove(&b);
        assert!(!occ.is_empty());
        let mut seen = Vec::new();
        occ.drain(2, |c| seen.push(c));
        seen.sort();
        assert_eq!(seen, vec![cells.cell_of(&[0.5, 0.5]), cells.cell_of(&[9.5, 2.5])]);
        assert!(occ.is_empty());
        assert!(occ.levels.iter().all(|l| l.items.iter().all(|&n| n == 0)));
    }
}
