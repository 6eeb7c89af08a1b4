//! The geometry of a uniform grid: which cell holds a point, which cells meet a box, and
//! rings of cells outwards from a point. The containers ([`crate::grid::Grid`],
//! [`crate::state_index::StateIndex`]) keep their own items per cell index.

/// Most coordinates a grid indexes (the index points of `System`).
pub const MAX_DIMS: usize = aura_model::system::INDEX_DIMS;

/// Most cells a grid allocates when it may choose how many axes to index.
pub const MAX_CELLS: usize = 1 << 21;

/// A box cut into equal cells along its first `dims` axes.
#[derive(Debug, Clone)]
pub struct Cells {
    dims: usize,
    min: [f64; MAX_DIMS],
    /// Cell side per axis (a periodic axis divides its period into whole cells).
    cell: [f64; MAX_DIMS],
    /// The smallest side: what the ring search's distance bound uses.
    min_cell: f64,
    counts: [usize; MAX_DIMS],
    /// Index step per axis.
    strides: [usize; MAX_DIMS],
    periodic: [bool; MAX_DIMS],
    total: usize,
}

impl Cells {
    /// Cells of side `cell` over [`min`, `max`] in the first `dims` coordinates, where an
    /// axis marked periodic wraps around: [`min`, `max`) is one period, and distances
    /// along it are taken the short way round. Points outside the box fall in its border
    /// cells, which keeps every query exact.
    pub fn new(dims: usize, min: &[f64], max: &[f64], cell: f64, periodic: [bool; MAX_DIMS]) -> Self {
        assert!(cell > 0.0 && (1..=MAX_DIMS).contains(&dims));
        let mut counts = [1usize; MAX_DIMS];
        let mut lo = [0.0; MAX_DIMS];
        let mut side = [cell; MAX_DIMS];
        let mut periodic_axes = [false; MAX_DIMS];
        for i in 0..dims {
            lo[i] = min[i];
            counts[i] = (((max[i] - min[i]) / cell).ceil() as usize).max(1);
            if periodic[i] {
                periodic_axes[i] = true;
                side[i] = (max[i] - min[i]) / counts[i] as f64;
            }
        }
        let min_cell = side[..dims].iter().copied().fold(f64::INFINITY, f64::min);
        let mut strides = [0usize; MAX_DIMS];
        let mut total = 1;
        for i in 0..MAX_DIMS {
            strides[i] = total;
            total *= counts[i];
        }
        Cells { dims, min: lo, cell: side, min_cell, counts, strides, periodic: periodic_axes, total }
    }

    /// The most leading axes (at most `dims`) cells of side `cell` over [`min`, `max`]
    /// can index within [`MAX_CELLS`] cells: extra axes only sharpen the search, so a grid
    /// may drop trailing ones and stay exact.
    pub fn affordable_dims(dims: usize, min: &[f64], max: &[f64], cell: f64) -> usize {
        let mut total = 1usize;
        for i in 0..dims {
            total = total.saturating_mul((((max[i] - min[i]) / cell).ceil() as usize).max(1));
            if total > MAX_CELLS {
                return i.max(1);
            }
        }
        dims
    }

    /// How many leading axes are cut into cells.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// How many cells there are.
    pub fn count(&self) -> usize {
        self.total
    }

    /// The unclamped, unwrapped cell index of `v` along axis `i`.
    #[inline]
    fn raw(&self, i: usize, v: f64) -> isize {
        ((v - self.min[i]) / self.cell[i]).floor() as isize
    }

    /// The cell index along axis `i`: wrapped on a periodic axis, else clamped.
    #[inline]
    fn fold(&self, i: usize, k: isize) -> usize {
        let n = self.counts[i] as isize;
        if self.periodic[i] {
            k.rem_euclid(n) as usize
        } else {
            k.clamp(0, n - 1) as usize
        }
    }

    #[inline]
    fn coords(&self, p: &[f64]) -> [usize; MAX_DIMS] {
        let mut c = [0usize; MAX_DIMS];
        for i in 0..self.dims {
            c[i] = self.fold(i, self.raw(i, p[i]));
        }
        c
    }

    /// The index of the cell holding point `p`.
    #[inline]
    pub fn cell_of(&self, p: &[f64]) -> usize {
        let c = self.coords(p);
        (0..self.dims).map(|i| c[i] * self.strides[i]).sum()
    }

    /// The cell indices along axis `i` that meet [v - r, v + r], each once.
    #[inline]
    fn span(&self, i: usize, v: f64, r: f64) -> (isize, isize) {
        if i >= self.dims {
            return (0, 0);
        }
        let (a, b) = (self.raw(i, v - r), self.raw(i, v + r));
        let n = self.counts[i] as isize;
        if self.periodic[i] {
            if b - a + 1 >= n {
                (0, n - 1)
            } else {
                (a, b)
            }
        } else {
            (a.clamp(0, n - 1), b.clamp(0, n - 1))
        }
    }

    /// How far `v` lies from cell `x` along axis `i` (0 inside it). Border cells reach to
    /// infinity, as they hold the points clamped into them; a periodic axis wraps.
    #[inline]
    fn gap(&self, i: usize, x: usize, v: f64) -> f64 {
        if i >= self.dims {
            return 0.0;
        }
        let side = self.cell[i];
        let lo = self.min[i] + x as f64 * side;
        if self.periodic[i] {
            let period = side * self.counts[i] as f64;
            let off = (v - lo - 0.5 * side).rem_euclid(period);
            return (off.min(period - off) - 0.5 * side).max(0.0);
        }
        let below = if x == 0 { 0.0 } else { lo - v };
        let above = if x + 1 == self.counts[i] { 0.0 } else { v - lo - side };
        below.max(above).max(0.0)
    }

    /// Calls `f` with every cell that meets the ball of radius `r` around `p`, each once,
    /// in a fixed order (the first axis innermost).
    #[inline]
    pub fn for_each_near(&self, p: &[f64], r: f64, mut f: impl FnMut(usize)) {
        self.for_each_near_with_gap(p, r, |c, _| f(c));
    }

    /// As [`Cells::for_each_near`], also giving the Euclidean distance from `p` to each cell.
    #[inline]
    pub fn for_each_near_with_gap(&self, p: &[f64], r: f64, mut f: impl FnMut(usize, f64)) {
        let v = |i: usize| p.get(i).copied().unwrap_or(0.0);
        let s: [(isize, isize); MAX_DIMS] = std::array::from_fn(|i| self.span(i, v(i), r));
        let r2 = r * r;
        // An odometer over the outer axes; the innermost axis is a contiguous run.
        let mut at: [isize; MAX_DIMS] = std::array::from_fn(|i| s[i].0);
        loop {
            let mut row = 0;
            let mut outer2 = 0.0;
            for i in 1..self.dims {
                let x = self.fold(i, at[i]);
                row += x * self.strides[i];
                outer2 += self.gap(i, x, v(i)).powi(2);
            }
            if outer2 <= r2 {
                for x in s[0].0..=s[0].1 {
                    let x = self.fold(0, x);
                    let gap2 = outer2 + self.gap(0, x, v(0)).powi(2);
                    if gap2 <= r2 {
                        f(row + x, gap2.sqrt());
                    }
                }
            }
            let mut i = 1;
            loop {
                if i >= self.dims {
                    return;
                }
                if at[i] < s[i].1 {
                    at[i] += 1;
                    break;
                }
                at[i] = s[i].0;
                i += 1;
            }
        }
    }

    /// The squared distance from `p` to cell `c` (as [`Cells::cell_of`] numbers it).
    #[inline]
    fn gap2(&self, c: usize, p: &[f64]) -> f64 {
        (0..self.dims).map(|i| self.gap(i, (c / self.strides[i]) % self.counts[i], p[i]).powi(2)).sum()
    }

    /// A nearest-item search: `scan` looks at the items of one cell (given with its
    /// Euclidean distance from `p`) and keeps the best `(item, distance)` so far; cells are visited in rings outwards from `p` until no
    /// unvisited cell can hold anything closer. Distances must satisfy
    /// `distance >= weight · ‖p - point‖` (periodic axes the short way).
    pub fn nearest<T>(
        &self,
        p: &[f64],
        weight: f64,
        mut scan: impl FnMut(usize, f64, &mut Option<(T, f64)>),
    ) -> Option<(T, f64)> {
        let c = self.coords(p);
        let max_ring = (0..self.dims)
            .map(|i| if self.periodic[i] { self.counts[i] / 2 } else { c[i].max(self.counts[i] - 1 - c[i]) })
            .max()
            .unwrap_or(0);
        let mut best: Option<(T, f64)> = None;
        for ring in 0..=max_ring {
            // A cell `ring` steps away is at least `ring - 1` cell widths from `p`, which
            // lies somewhere inside its own cell.
            if let Some((_, d)) = &best {
                if ring > 0 && *d <= weight * self.min_cell * (ring - 1) as f64 {
                    break;
                }
            }
            self.for_each_in_ring(c, ring, |cell| {
                // Skip a cell that cannot hold anything closer than the best so far.
                let gap2 = self.gap2(cell, p);
                if best.as_ref().is_none_or(|(_, d)| (d / weight).powi(2) > gap2) {
                    scan(cell, gap2.sqrt(), &mut best)
                }
            });
        }
        best
    }

    /// The cells along axis `i` at (wrapped) index distance at most `r` from `c`, each once,
    /// with that distance.
    fn ring_axis(&self, i: usize, c: usize, r: usize) -> Vec<(usize, usize)> {
        let n = self.counts[i];
        if i >= self.dims {
            return vec![(0, 0)];
        }
        if self.periodic[i] {
            if 2 * r + 1 >= n {
                (0..n)
                    .map(|k| {
                        let d = k.abs_diff(c);
                        (k, d.min(n - d))
                    })
                    .filter(|&(_, d)| d <= r)
                    .collect()
            } else {
                (-(r as isize)..=r as isize).map(|o| (self.fold(i, c as isize + o), o.unsigned_abs())).collect()
            }
        } else {
            (c.saturating_sub(r)..=(c + r).min(n - 1)).map(|k| (k, k.abs_diff(c))).collect()
        }
    }

    /// Visits the cells at Chebyshev distance exactly `ring` from cell `c`.
    fn for_each_in_ring(&self, c: [usize; MAX_DIMS], ring: usize, mut f: impl FnMut(usize)) {
        let axes: [Vec<(usize, usize)>; MAX_DIMS] = std::array::from_fn(|i| self.ring_axis(i, c[i], ring));
        let mut at = [0usize; MAX_DIMS];
        loop {
            let outer = (1..self.dims).map(|i| axes[i][at[i]].1).max().unwrap_or(0);
            let row: usize = (1..self.dims).map(|i| axes[i][at[i]].0 * self.strides[i]).sum();
            for &(x, dx) in &axes[0] {
                if outer.max(dx) == ring {
                    f(row + x);
                }
            }
            let mut i = 1;
            loop {
                if i >= self.dims {
                    return;
                }
                if at[i] + 1 < axes[i].len() {
                    at[i] += 1;
                    break;
                }
                at[i] = 0;
                i += 1;
            }
        }
    }
}
