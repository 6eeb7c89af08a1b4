//! Workspace validity: the robot is a disc/ball that must stay inside the bounds and
//! farther than its radius from every obstacle.
use serde::{Deserialize, Serialize};

/// An obstacle in workspace coordinates (2-D or 3-D; unused coordinates are zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Obstacle {
    /// An axis-aligned box between two corners.
    Box { min: [f64; 3], max: [f64; 3] },
    /// A circle (2-D) or sphere (3-D).
    Ball { center: [f64; 3], radius: f64 },
}

impl Obstacle {
    /// Distance from `p` to the obstacle (zero inside), over the first `dims` coordinates.
    #[inline]
    pub fn distance(&self, p: &[f64; 3], dims: usize) -> f64 {
        self.box_distance(p, p, dims)
    }

    /// Distance from the axis-aligned box [`lo`, `hi`] to the obstacle (zero where they
    /// meet), over the first `dims` coordinates.
    #[inline]
    pub fn box_distance(&self, lo: &[f64; 3], hi: &[f64; 3], dims: usize) -> f64 {
        match self {
            Obstacle::Box { min, max } => {
                let mut s = 0.0;
                for i in 0..dims {
                    let d = (min[i] - hi[i]).max(lo[i] - max[i]).max(0.0);
                    s += d * d;
                }
                s.sqrt()
            }
            Obstacle::Ball { center, radius } => {
                let mut s = 0.0;
                for i in 0..dims {
                    let d = (lo[i] - center[i]).max(center[i] - hi[i]).max(0.0);
                    s += d * d;
                }
                (s.sqrt() - radius).max(0.0)
            }
        }
    }
}

/// The static world a robot moves in.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionWorld {
    pub dims: usize,
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub robot_radius: f64,
    pub obstacles: Vec<Obstacle>,
}

impl CollisionWorld {
    /// Whether the robot centred at `p` is inside the bounds and clear of every obstacle.
    #[inline]
    pub fn position_valid(&self, p: &[f64; 3]) -> bool {
        for i in 0..self.dims {
            if p[i] < self.min[i] || p[i] > self.max[i] {
                return false;
            }
        }
        self.obstacles.iter().all(|o| o.distance(p, self.dims) > self.robot_radius)
    }

    /// Whether the robot may pass through `p` on an edge that starts at `from`: `p` is valid,
    /// or `from` is not (noise carried the observed robot within its radius of an obstacle,
    /// or out of the bounds) and `p` is no deeper than `from` with its centre outside every
    /// obstacle. Without this, no edge from such a state is valid: a restart plan from it
    /// finds nothing and the robot holds there for good. An edge from a valid state is
    /// checked exactly as [`CollisionWorld::position_valid`] checks it.
    #[inline]
    pub fn position_valid_from(&self, from: &[f64; 3], p: &[f64; 3]) -> bool {
        self.position_valid(p) || self.leads_out(from, p)
    }

    #[cold]
    fn leads_out(&self, from: &[f64; 3], p: &[f64; 3]) -> bool {
        let depth = self.box_spare(from, from);
        // A spare of −radius or below: the centre itself is inside an obstacle (or far out
        // of the bounds), a collision no edge is allowed to continue.
        depth < 0.0 && depth > -self.robot_radius && self.box_spare(p, p) >= depth
    }

    /// How far the robot's centre may be from the box [`lo`, `hi`] before it leaves the
    /// bounds or comes within its radius of an obstacle: the least of the box's distances
    /// to each bound (negative outside) and to each obstacle less the radius (at most −radius
    /// where they meet).
    pub fn box_spare(&self, lo: &[f64; 3], hi: &[f64; 3]) -> f64 {
        let bounds =
            (0..self.dims).map(|i| (lo[i] - self.min[i]).min(self.max[i] - hi[i])).fold(f64::INFINITY, f64::min);
        self.obstacles.iter().map(|o| o.box_distance(lo, hi, self.dims) - self.robot_radius).fold(bounds, f64::min)
    }

    /// Why `p` is invalid, or `None` if it is valid (for error messages).
    pub fn explain(&self, p: &[f64; 3]) -> Option<String> {
        for i in 0..self.dims {
            if p[i] < self.min[i] || p[i] > self.max[i] {
                return Some(format!(
                    "coordinate {i} = {} is outside the bounds [{}, {}]",
                    p[i], self.min[i], self.max[i]
                ));
            }
        }
        self.obstacles.iter().enumerate().find_map(|(k, o)| {
            let d = o.distance(p, self.dims);
            (d <= self.robot_radius).then(|| {
                format!("the robot (radius {}) collides with obstacle {k} (clearance {d:.4})", self.robot_radius)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D world over [−1, 1]², robot radius 0.1.
    fn square(obstacles: Vec<Obstacle>) -> CollisionWorld {
        CollisionWorld { dims: 2, min: [-1.0, -1.0, 0.0], max: [1.0, 1.0, 0.0], robot_radius: 0.1, obstacles }
    }

    #[test]
    fn box_and_ball_distances() {
        let b = Obstacle::Box { min: [0.0, 0.0, 0.0], max: [1.0, 1.0, 0.0] };
        assert_eq!(b.distance(&[0.5, 0.5, 0.0], 2), 0.0);
        assert!((b.distance(&[2.0, 0.5, 0.0], 2) - 1.0).abs() < 1e-12);
        assert!((b.distance(&[2.0, 2.0, 0.0], 2) - 2f64.sqrt()).abs() < 1e-12);
        let c = Obstacle::Ball { center: [0.0, 0.0, 1.0], radius: 0.5 };
        assert!((c.distance(&[0.0, 0.0, 2.0], 3) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn box_distance_is_the_nearest_point_of_the_box() {
        // Against points sampled in the box: the box's distance is their minimum.
        let obstacles = [
            Obstacle::Box { min: [0.0, 0.0, 0.0], max: [1.0, 1.0, 1.0] },
            Obstacle::Ball { center: [0.5, -1.0, 0.2], radius: 0.3 },
        ];
        let (lo, hi) = ([1.2, -0.4, 0.3], [1.9, 0.6, 0.8]);
        for o in &obstacles {
            let mut nearest = f64::INFINITY;
            for a in 0..=20 {
                for b in 0..=20 {
                    for c in 0..=20 {
                        let t = |k: usize, i: usize| lo[i] + (hi[i] - lo[i]) * k as f64 / 20.0;
                        nearest = nearest.min(o.distance(&[t(a, 0), t(b, 1), t(c, 2)], 3));
                    }
                }
            }
            assert!((o.box_distance(&lo, &hi, 3) - nearest).abs() < 1e-9, "{o:?}");
        }
    }

    #[test]
    fn box_spare_is_the_nearest_bound_or_obstacle_less_the_radius() {
        let w = square(vec![Obstacle::Box { min: [0.5, -0.2, 0.0], max: [0.7, 0.2, 0.0] }]);
        let spare = |lo: [f64; 3], hi: [f64; 3]| w.box_spare(&lo, &hi);
        assert!((spare([0.0, 0.0, 0.0], [0.35, 0.0, 0.0]) - 0.05).abs() < 1e-12, "the obstacle, 0.15 away");
        assert!((spare([0.0, 0.0, 0.0], [0.42, 0.0, 0.0]) + 0.02).abs() < 1e-12, "within the radius");
        assert!((spare([0.5, 0.5, 0.0], [0.6, 0.5, 0.0]) - 0.2).abs() < 1e-12, "past the obstacle: 0.3 above it");
        assert!((spare([-1.2, 0.9, 0.0], [-0.5, 0.9, 0.0]) + 0.2).abs() < 1e-12, "outside the bounds");
        assert!((spare([-0.2, 0.95, 0.0], [-0.1, 0.95, 0.0]) - 0.05).abs() < 1e-12, "the upper bound");
    }

    #[test]
    fn radius_and_bounds_make_positions_invalid() {
        let w = square(vec![Obstacle::Ball { center: [0.5, 0.0, 0.0], radius: 0.2 }]);
        assert!(w.position_valid(&[0.0, 0.0, 0.0]));
        assert!(!w.position_valid(&[0.25, 0.0, 0.0]));
        assert!(!w.position_valid(&[1.5, 0.0, 0.0]));
        assert!(w.explain(&[0.25, 0.0, 0.0]).unwrap().contains("obstacle 0"));
    }

    #[test]
    fn from_within_the_radius_an_edge_may_lead_out_but_never_deeper() {
        let w = square(vec![Obstacle::Box { min: [0.5, -0.2, 0.0], max: [0.7, 0.2, 0.0] }]);
        // 2 mm inside the radius, left of the box.
        let from = [0.402, 0.0, 0.0];
        assert!(!w.position_valid(&from));
        assert!(w.position_valid_from(&from, &[0.401, 0.05, 0.0]), "farther from the box");
        assert!(w.position_valid_from(&from, &[0.402, 0.1, 0.0]), "as deep, along the box");
        assert!(!w.position_valid_from(&from, &[0.41, 0.0, 0.0]), "deeper");
        assert!(!w.position_valid_from(&from, &[0.6, 0.0, 0.0]), "through the box");
        // Out of the bounds by 1 cm: back towards them, not farther out.
        let out = [1.01, 0.8, 0.0];
        assert!(w.position_valid_from(&out, &[1.005, 0.8, 0.0]));
        assert!(!w.position_valid_from(&out, &[1.02, 0.8, 0.0]));
        // A centre inside the box: no edge continues that collision.
        assert!(!w.position_valid_from(&[0.55, 0.0, 0.0], &[0.55, 0.0, 0.0]));
    }

    #[test]
    fn from_a_valid_position_the_check_is_the_plain_one() {
        let w = square(vec![
            Obstacle::Box { min: [0.5, -0.2, 0.0], max: [0.7, 0.2, 0.0] },
            Obstacle::Ball { center: [-0.5, 0.5, 0.0], radius: 0.2 },
        ]);
        let grid = |k: usize| -1.1 + 2.2 * k as f64 / 60.0;
        let points: Vec<[f64; 3]> = (0..=60).flat_map(|i| (0..=60).map(move |j| [grid(i), grid(j), 0.0])).collect();
        let from = [0.0, 0.0, 0.0];
        assert!(w.position_valid(&from));
        for p in &points {
            assert_eq!(w.position_valid_from(&from, p), w.position_valid(p), "{p:?}");
        }
    }
}
