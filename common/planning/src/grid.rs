//! A uniform grid over workspace positions: the neighbour index of every planner.
//!
//! Why not a kd-tree crate (kiddo, ...): the metrics here are weighted sums of a position
//! norm and an angle (with SE(2) wrap) or velocity norm, not an L_p norm kd-trees prune
//! with; the workspace is a bounded box; and re-rooting needs a cheap full rebuild. Every
//! metric is bounded below by `position_weight · ‖Δpos‖`, so a grid over positions answers
//! radius and nearest queries exactly with the true metric evaluated on the candidates,
//! angle wrap included, and is rebuilt in one pass.

/// Most coordinates a grid indexes (the index points of `System`).
pub const MAX_DIMS: usize = aura_model::system::INDEX_DIMS;

/// Most cells a grid allocates when it may choose how many axes to index.
pub const MAX_CELLS: usize = 1 << 21;

/// Item ids bucketed by the grid cell of their point.
#[derive(Debug, Clone)]
pub struct Grid {
    dims: usize,
    min: [f64; MAX_DIMS],
    /// Cell side per axis (a periodic axis divides its period into whole cells).
    cell: [f64; MAX_DIMS],
    /// The smallest side: what the ring search's distance bound uses.
    min_cell: f64,
    counts: [usize; MAX_DIMS],
    /// Index step per axis in `cells`.
    strides: [usize; MAX_DIMS],
    periodic: [bool; MAX_DIMS],
    cells: Vec<Vec<u32>>,
    len: usize,
}

impl Grid {
    /// A grid over the box [`min`, `max`] in the first `dims` coordinates with cells of
    /// side `cell`. Points outside the box are clamped into its border cells, which keeps
    /// every query exact.
    pub fn new(dims: usize, min: &[f64], max: &[f64], cell: f64) -> Self {
        Self::with_periodic(dims, min, max, cell, [false; MAX_DIMS])
    }

    /// The most leading axes (at most `dims`) a grid of side `cell` over [`min`, `max`]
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

    /// As [`Grid::new`], where an axis marked periodic wraps around: [`min`, `max`) is
    /// one period, and distances along it are taken the short way round.
    pub fn with_periodic(dims: usize, min: &[f64], max: &[f64], cell: f64, periodic: [bool; MAX_DIMS]) -> Self {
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
        Grid {
            dims,
            min: lo,
            cell: side,
            min_cell,
            counts,
            strides,
            periodic: periodic_axes,
            cells: vec![Vec::new(); total],
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties every cell, keeping the allocation.
    pub fn clear(&mut self) {
        for c in &mut self.cells {
            c.clear();
        }
        self.len = 0;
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

    #[inline]
    fn index(&self, c: [usize; MAX_DIMS]) -> usize {
        (0..self.dims).map(|i| c[i] * self.strides[i]).sum()
    }

    /// The index of the cell holding point `p`.
    #[inline]
    pub fn cell_of(&self, p: &[f64]) -> usize {
        self.index(self.coords(p))
    }

    pub fn insert(&mut self, id: u32, p: &[f64]) {
        let i = self.cell_of(p);
        self.cells[i].push(id);
        self.len += 1;
    }

    /// Removes `id`, which must have been inserted at `p`.
    pub fn remove(&mut self, id: u32, p: &[f64]) {
        let i = self.cell_of(p);
        let cell = &mut self.cells[i];
        let at = cell.iter().position(|&x| x == id).expect("removing an id that is not in the grid");
        cell.remove(at); // keep insertion order: iteration order stays deterministic
        self.len -= 1;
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

    /// Calls `f` for every id whose cell meets the box of half-width `r` around `p`
    /// (a superset of the ids within distance `r`), each once.
    #[inline]
    pub fn for_each_near(&self, p: &[f64], r: f64, mut f: impl FnMut(u32)) {
        let s: [(isize, isize); MAX_DIMS] = std::array::from_fn(|i| self.span(i, p.get(i).copied().unwrap_or(0.0), r));
        // An odometer over the outer axes; the innermost axis is a contiguous run.
        let mut at: [isize; MAX_DIMS] = std::array::from_fn(|i| s[i].0);
        loop {
            let row: usize = (1..self.dims).map(|i| self.fold(i, at[i]) * self.strides[i]).sum();
            for x in s[0].0..=s[0].1 {
                for &id in &self.cells[row + self.fold(0, x)] {
                    f(id);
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

    /// The id minimising `dist`, searching rings of cells outwards from `p` until no
    /// unvisited cell can hold anything closer. `weight` must satisfy
    /// `dist(id) >= weight · ‖p - point(id)‖` for every id (periodic axes the short way).
    pub fn nearest(&self, p: &[f64], weight: f64, mut dist: impl FnMut(u32) -> f64) -> Option<(u32, f64)> {
        if self.len == 0 {
            return None;
        }
        let c = self.coords(p);
        let max_ring = (0..self.dims)
            .map(|i| if self.periodic[i] { self.counts[i] / 2 } else { c[i].max(self.counts[i] - 1 - c[i]) })
            .max()
            .unwrap_or(0);
        let mut best: Option<(u32, f64)> = None;
        for ring in 0..=max_ring {
            // A cell `ring` steps away is at least `ring - 1` cell widths from `p`, which
            // lies somewhere inside its own cell.
            if let Some((_, d)) = best {
                if ring > 0 && d <= weight * self.min_cell * (ring - 1) as f64 {
                    break;
                }
            }
            self.for_each_in_ring(c, ring, |id| {
                let d = dist(id);
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((id, d));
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
    fn for_each_in_ring(&self, c: [usize; MAX_DIMS], ring: usize, mut f: impl FnMut(u32)) {
        let axes: [Vec<(usize, usize)>; MAX_DIMS] = std::array::from_fn(|i| self.ring_axis(i, c[i], ring));
        let mut at = [0usize; MAX_DIMS];
        loop {
            let outer = (1..self.dims).map(|i| axes[i][at[i]].1).max().unwrap_or(0);
            let row: usize = (1..self.dims).map(|i| axes[i][at[i]].0 * self.strides[i]).sum();
            for &(x, dx) in &axes[0] {
                if outer.max(dx) == ring {
                    for &id in &self.cells[row + x] {
                        f(id);
                    }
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
