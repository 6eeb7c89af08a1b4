//! The geometry of a uniform grid: which cell holds a point, which cells meet a ball, and
//! how far a point lies from a run of cells. The containers ([`crate::grid::Grid`],
//! [`crate::state_index::StateIndex`]) keep their own items per cell index.

/// Most coordinates a grid indexes (the index points of `System`).
pub const MAX_DIMS: usize = aura_model::system::INDEX_DIMS;

/// Most cells a grid allocates: larger boxes get coarser cells (see [`Cells::new`]), and a
/// grid that may choose how many axes to index drops trailing ones first.
pub const MAX_CELLS: usize = 1 << 21;

/// A box cut into equal cells along its first `dims` axes.
#[derive(Debug, Clone)]
pub struct Cells {
    dims: usize,
    min: [f64; MAX_DIMS],
    /// Cell side per axis (a periodic axis divides its period into whole cells).
    cell: [f64; MAX_DIMS],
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
    /// cells, which keeps every query exact. Where cells of side `cell` would number more
    /// than [`MAX_CELLS`], they are made coarser until they do not: queries stay exact, only
    /// memory is bounded (an axis without a finite extent gets one cell).
    pub fn new(dims: usize, min: &[f64], max: &[f64], cell: f64, periodic: [bool; MAX_DIMS]) -> Self {
        assert!(cell > 0.0 && (1..=MAX_DIMS).contains(&dims));
        let extent = |i: usize| {
            let e = max[i] - min[i];
            if e.is_finite() && e > 0.0 {
                e
            } else {
                0.0
            }
        };
        let count = |i: usize, side: f64| (extent(i) / side).ceil().max(1.0);
        let total_for = |side: f64| (0..dims).map(|i| count(i, side)).product::<f64>();
        let mut cell = cell;
        if total_for(cell) > MAX_CELLS as f64 {
            let volume: f64 = (0..dims).map(|i| extent(i).max(cell)).product();
            cell = cell.max((volume / MAX_CELLS as f64).powf(1.0 / dims as f64));
            while total_for(cell) > MAX_CELLS as f64 {
                cell *= 1.01; // the ceilings may still round the count over
            }
        }
        let mut counts = [1usize; MAX_DIMS];
        let mut lo = [0.0; MAX_DIMS];
        let mut side = [cell; MAX_DIMS];
        let mut periodic_axes = [false; MAX_DIMS];
        for i in 0..dims {
            lo[i] = if min[i].is_finite() { min[i] } else { 0.0 };
            counts[i] = count(i, cell) as usize;
            if periodic[i] && extent(i) > 0.0 {
                periodic_axes[i] = true;
                side[i] = extent(i) / counts[i] as f64;
            }
        }
        let mut strides = [0usize; MAX_DIMS];
        let mut total = 1;
        for i in 0..MAX_DIMS {
            strides[i] = total;
            total *= counts[i];
        }
        Cells { dims, min: lo, cell: side, counts, strides, periodic: periodic_axes, total }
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

    /// Cells per axis (1 past the grid's axes).
    pub(crate) fn axis_counts(&self) -> [usize; MAX_DIMS] {
        self.counts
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

    /// The cell coordinates of point `p`, one per axis (0 past the grid's axes).
    #[inline]
    pub(crate) fn coords(&self, p: &[f64]) -> [usize; MAX_DIMS] {
        let mut c = [0usize; MAX_DIMS];
        for i in 0..self.dims {
            c[i] = self.fold(i, self.raw(i, p[i]));
        }
        c
    }

    /// The index of the cell holding point `p`.
    #[inline]
    pub fn cell_of(&self, p: &[f64]) -> usize {
        self.index(&self.coords(p))
    }

    /// The index of the cell at `coords`.
    #[inline]
    pub(crate) fn index(&self, c: &[usize; MAX_DIMS]) -> usize {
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

    /// How far `v` lies from cell `x` along axis `i` (0 inside it).
    #[inline]
    fn gap(&self, i: usize, x: usize, v: f64) -> f64 {
        if i >= self.dims {
            return 0.0;
        }
        self.range_gap(i, x, x, v)
    }

    /// How far `v` lies from the cells `a..=b` along axis `i` (0 inside them). Border
    /// cells reach to infinity, as they hold the points clamped into them; a periodic axis
    /// wraps.
    #[inline]
    pub(crate) fn range_gap(&self, i: usize, a: usize, b: usize, v: f64) -> f64 {
        let side = self.cell[i];
        let lo = self.min[i] + a as f64 * side;
        let width = (b + 1 - a) as f64 * side;
        if self.periodic[i] {
            let period = side * self.counts[i] as f64;
            if width >= period {
                return 0.0;
            }
            // Index points arrive wrapped into [min, min + period) (states are normalised),
            // so the short way round is one of two differences; rem_euclid (an fmod call
            // per block) only for a point outside.
            let base = self.min[i];
            let v = if v >= base && v < base + period { v } else { base + (v - base).rem_euclid(period) };
            let hi = lo + width;
            return if v < lo {
                (lo - v).min(v + period - hi)
            } else if v > hi {
                (v - hi).min(lo + period - v)
            } else {
                0.0
            };
        }
        let below = if a == 0 { 0.0 } else { lo - v };
        let above = if b + 1 == self.counts[i] { 0.0 } else { v - lo - width };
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
}
