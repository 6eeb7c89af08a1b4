//! A uniform grid over workspace positions: the neighbour index of every planner.
//!
//! Why not a kd-tree crate (kiddo, ...): the metrics here are weighted sums of a position
//! norm and an angle (with SE(2) wrap) or velocity norm, not an L_p norm kd-trees prune
//! with; the workspace is a bounded box; and re-rooting needs a cheap full rebuild. Every
//! metric is bounded below by `position_weight · ‖Δpos‖`, so a grid over positions answers
//! radius and nearest queries exactly with the true metric evaluated on the candidates,
//! angle wrap included, and is rebuilt in one pass.

/// Most coordinates a grid indexes (a 3-D position plus a cost coordinate).
pub const MAX_DIMS: usize = 4;

/// Item ids bucketed by the grid cell of their position.
#[derive(Debug, Clone)]
pub struct Grid {
    dims: usize,
    min: [f64; MAX_DIMS],
    cell: f64,
    counts: [usize; MAX_DIMS],
    cells: Vec<Vec<u32>>,
    len: usize,
}

impl Grid {
    /// A grid over the box [`min`, `max`] in the first `dims` coordinates with cubic
    /// cells of side `cell`. Points outside the box are clamped into its border cells,
    /// which keeps every query exact.
    pub fn new(dims: usize, min: &[f64], max: &[f64], cell: f64) -> Self {
        assert!(cell > 0.0 && (1..=MAX_DIMS).contains(&dims));
        let mut counts = [1usize; MAX_DIMS];
        let mut lo = [0.0; MAX_DIMS];
        for i in 0..dims {
            lo[i] = min[i];
            counts[i] = (((max[i] - min[i]) / cell).ceil() as usize).max(1);
        }
        let total = counts.iter().product();
        Grid { dims, min: lo, cell, counts, cells: vec![Vec::new(); total], len: 0 }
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

    #[inline]
    fn coord(&self, i: usize, v: f64) -> usize {
        let k = ((v - self.min[i]) / self.cell).floor();
        (k.max(0.0) as usize).min(self.counts[i] - 1)
    }

    #[inline]
    fn coords(&self, p: &[f64]) -> [usize; MAX_DIMS] {
        let mut c = [0usize; MAX_DIMS];
        for i in 0..self.dims {
            c[i] = self.coord(i, p[i]);
        }
        c
    }

    #[inline]
    fn index(&self, c: [usize; MAX_DIMS]) -> usize {
        ((c[3] * self.counts[2] + c[2]) * self.counts[1] + c[1]) * self.counts[0] + c[0]
    }

    /// The index of the cell holding position `p` (positions outside are clamped in).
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

    /// Calls `f` for every id whose cell meets the box of half-width `r` around `p`
    /// (a superset of the ids within distance `r`).
    #[inline]
    pub fn for_each_near(&self, p: &[f64], r: f64, mut f: impl FnMut(u32)) {
        let mut lo = [0usize; MAX_DIMS];
        let mut hi = [0usize; MAX_DIMS];
        for i in 0..self.dims {
            lo[i] = self.coord(i, p[i] - r);
            hi[i] = self.coord(i, p[i] + r);
        }
        for w in lo[3]..=hi[3] {
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let row = ((w * self.counts[2] + z) * self.counts[1] + y) * self.counts[0];
                    for x in lo[0]..=hi[0] {
                        for &id in &self.cells[row + x] {
                            f(id);
                        }
                    }
                }
            }
        }
    }

    /// The id minimising `dist`, searching rings of cells outwards from `p` until no
    /// unvisited cell can hold anything closer. `weight` must satisfy
    /// `dist(id) >= weight · ‖p - point(id)‖` for every id.
    pub fn nearest(&self, p: &[f64], weight: f64, mut dist: impl FnMut(u32) -> f64) -> Option<(u32, f64)> {
        if self.len == 0 {
            return None;
        }
        let c = self.coords(p);
        let max_ring = (0..self.dims).map(|i| c[i].max(self.counts[i] - 1 - c[i])).max().unwrap_or(0);
        let mut best: Option<(u32, f64)> = None;
        for ring in 0..=max_ring {
            // A cell `ring` steps away is at least `ring - 1` cell widths from `p`, which
            // lies somewhere inside its own cell.
            if let Some((_, d)) = best {
                if ring > 0 && d <= weight * self.cell * (ring - 1) as f64 {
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

    /// Visits the cells at Chebyshev distance exactly `ring` from cell `c`.
    fn for_each_in_ring(&self, c: [usize; MAX_DIMS], ring: usize, mut f: impl FnMut(u32)) {
        let r = ring as isize;
        let mut lo = [0isize; MAX_DIMS];
        let mut hi = [0isize; MAX_DIMS];
        for i in 0..self.dims {
            lo[i] = (c[i] as isize - r).max(0);
            hi[i] = (c[i] as isize + r).min(self.counts[i] as isize - 1);
        }
        let off = |i: usize, v: isize| (v - c[i] as isize).abs();
        for w in lo[3]..=hi[3] {
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let on_shell = off(3, w) == r || off(2, z) == r || off(1, y) == r;
                    let row =
                        (((w as usize * self.counts[2] + z as usize) * self.counts[1]) + y as usize) * self.counts[0];
                    let mut visit = |x: isize| {
                        for &id in &self.cells[row + x as usize] {
                            f(id);
                        }
                    };
                    if on_shell {
                        (lo[0]..=hi[0]).for_each(&mut visit);
                    } else {
                        // Only the two end cells of this row lie on the shell (r > 0 here:
                        // at r = 0 every row is on the shell).
                        for x in [c[0] as isize - r, c[0] as isize + r] {
                            if x >= lo[0] && x <= hi[0] {
                                visit(x);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn dist(a: &[f64; 4], b: &[f64; 4]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
    }

    /// Oracle test: grid answers equal brute force on seeded random data, 2-D to 4-D,
    /// points outside the box included.
    #[test]
    fn nearest_and_radius_match_brute_force() {
        for dims in [2usize, 3, 4] {
            let mut rng = aura_model::rng::stream(11, dims as u64);
            let min = [-3.0, -2.0, 0.0, 0.0];
            let max = [3.0, 2.0, 3.0, 2.0];
            let mut g = Grid::new(dims, &min, &max, 0.37);
            let mut pts = Vec::new();
            let sample = |rng: &mut aura_model::rng::Rng| {
                let mut p = [0.0; 4];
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
}
