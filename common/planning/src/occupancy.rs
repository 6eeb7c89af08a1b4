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
        Occupancy { levels }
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
        for (shift, level) in self.levels.iter_mut().enumerate() {
            let at = level.index(coords, shift);
            level.items[at] -= 1;
        }
    }

    /// Whether no cell holds an item.
    pub fn is_empty(&self) -> bool {
        self.levels.last().is_none_or(|top| top.items[0] == 0)
    }

    /// Calls `f` with every occupied cell and resets every count to zero, in time that
    /// follows the occupied cells rather than all cells.
    pub fn drain(&mut self, mut f: impl FnMut(usize)) {
        let top = self.levels.len() - 1;
        self.drain_block(top, [0; MAX_DIMS], &mut f);
    }

    fn drain_block(&mut self, level: usize, block: [usize; MAX_DIMS], f: &mut impl FnMut(usize)) {
        let at = self.levels[level].index(&block, 0);
        if self.levels[level].items[at] == 0 {
            return;
        }
        self.levels[level].items[at] = 0;
        if level == 0 {
            return f(at);
        }
        let below = &self.levels[level - 1];
        let mut children = [[0usize; MAX_DIMS]; MAX_CHILDREN];
        let n = children_of(&block, &below.counts, &mut children);
        for child in &children[..n] {
            self.drain_block(level - 1, *child, f);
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

/// The children of `block` one level down (whose blocks per axis are `counts`): written
/// into `out`, their number returned.
fn children_of(
    block: &[usize; MAX_DIMS],
    counts: &[usize; MAX_DIMS],
    out: &mut [[usize; MAX_DIMS]; MAX_CHILDREN],
) -> usize {
    out[0] = std::array::from_fn(|i| 2 * block[i]);
    let mut n = 1;
    for i in 0..MAX_DIMS {
        if 2 * block[i] + 1 < counts[i] {
            for k in 0..n {
                out[n + k] = out[k];
                out[n + k][i] += 1;
            }
            n *= 2;
        }
    }
    n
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

    #[allow(clippy::too_many_arguments)]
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
        let below = &occupancy.levels[level - 1];
        let mut children = [[0usize; MAX_DIMS]; MAX_CHILDREN];
        let n = children_of(&block, &below.counts, &mut children);
        // Per axis, the squared gap to the lower and to the upper half of the block.
        let shift = level - 1;
        let fine = self.cells.axis_counts();
        let mut halves = [[0.0f64; 2]; MAX_DIMS];
        for i in 0..self.cells.dims() {
            for (h, half) in halves[i].iter_mut().enumerate() {
                let x = 2 * block[i] + h;
                if x < below.counts[i] {
                    let b = ((x + 1) << shift).min(fine[i]) - 1;
                    *half = self.cells.range_gap(i, x << shift, b, self.p[i]).powi(2);
                }
            }
        }
        // (squared gap, child) of the occupied children, nearest first.
        let mut order = [(0.0f64, 0usize); MAX_CHILDREN];
        let mut m = 0;
        for (k, child) in children[..n].iter().enumerate() {
            if below.items[below.index(child, 0)] == 0 {
                continue;
            }
            let g2 = (0..self.cells.dims()).map(|i| halves[i][child[i] - 2 * block[i]]).sum::<f64>();
            order[m] = (g2, k);
            m += 1;
        }
        let order = &mut order[..m];
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(g2, k) in order.iter() {
            if !self.promising(g2, best) {
                return; // the rest are no nearer
            }
            self.descend(occupancy, level - 1, children[k], g2, best, scan);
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
        occ.drain(|c| seen.push(c));
        seen.sort();
        assert_eq!(seen, vec![cells.cell_of(&[0.5, 0.5]), cells.cell_of(&[9.5, 2.5])]);
        assert!(occ.is_empty());
        assert!(occ.levels.iter().all(|l| l.items.iter().all(|&n| n == 0)));
    }
}
