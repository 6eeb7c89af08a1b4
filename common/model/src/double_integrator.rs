//! The 6-D double integrator: p, v ∈ R³, control a ∈ R³, exact update.
use crate::scene::{Checker, NoiseReach, NoiseSpec, SceneError, SceneModel, Sections};
use crate::system::{Control, IndexPoint, Jacobian, State, System, INDEX_DIMS};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// p' = p + v·t + ½·a·t², v' = v + a·t. Velocity bounds are a validity condition, checked
/// along every edge, not a saturation.
#[derive(Debug, Clone, PartialEq)]
pub struct DoubleIntegrator {
    pub velocity: [f64; 2],
    pub acceleration: [f64; 2],
    pub position_weight: f64,
    pub velocity_weight: f64,
}

/// `[dynamics]` of a double-integrator scene: velocity and acceleration bounds per axis.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiDynamics {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<[f64; 2]>,
}

/// `[metric]`: position weight and velocity weight of the sum of norms.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiMetric {
    pub position_weight: f64,
    pub velocity_weight: Option<f64>,
}

/// `[noise]`: σ of each velocity component (the position follows through Δt).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiNoise {
    pub velocity_sigma: Option<f64>,
}

impl SceneModel for DoubleIntegrator {
    const NAME: &'static str = "double_integrator";
    const OPTION: &'static str = "double-integrator";
    const EXAMPLE_SCENE: &'static str = "config/scenes/di_boxes.toml";
    type Dynamics = DiDynamics;
    type Metric = DiMetric;
    type Noise = DiNoise;

    fn from_sections(c: &Checker, s: &mut Sections<Self>, _dt: f64) -> Result<(Self, NoiseSpec), SceneError> {
        let di = DoubleIntegrator {
            velocity: c.range("dynamics.velocity", s.dynamics.velocity)?,
            acceleration: c.range("dynamics.acceleration", s.dynamics.acceleration)?,
            position_weight: c.scale("metric.position_weight", s.metric.position_weight)?,
            velocity_weight: c.weight("metric.velocity_weight", s.metric.velocity_weight)?,
        };
        let v = c.sigma("noise.velocity_sigma", s.noise.velocity_sigma)?;
        let noise = NoiseSpec {
            sigma: vec![0.0, 0.0, 0.0, v, v, v],
            reach: NoiseReach::Velocity(v),
            field: "noise.velocity_sigma",
        };
        Ok((di, noise))
    }
}

impl System<6, 3> for DoubleIntegrator {
    fn name(&self) -> &'static str {
        <Self as SceneModel>::NAME
    }

    #[inline]
    fn propagate(&self, x: &State<6>, u: &Control<3>, dt: f64) -> State<6> {
        let mut e = *x;
        for i in 0..3 {
            e[i] = x[i] + x[i + 3] * dt + 0.5 * u[i] * dt * dt;
            e[i + 3] = x[i + 3] + u[i] * dt;
        }
        e
    }

    fn jacobian_u(&self, _x: &State<6>, _u: &Control<3>, dt: f64) -> Jacobian<6, 3> {
        let mut j = Jacobian::<6, 3>::zeros();
        for i in 0..3 {
            j[(i, i)] = 0.5 * dt * dt;
            j[(i + 3, i)] = dt;
        }
        j
    }

    fn jacobian_x(&self, _x: &State<6>, _u: &Control<3>, dt: f64) -> Jacobian<6, 6> {
        let mut j = Jacobian::<6, 6>::identity();
        for i in 0..3 {
            j[(i, i + 3)] = dt;
        }
        j
    }

    fn control_lower(&self) -> Control<3> {
        Control::<3>::repeat(self.acceleration[0])
    }

    fn control_upper(&self) -> Control<3> {
        Control::<3>::repeat(self.acceleration[1])
    }

    #[inline]
    fn distance(&self, a: &State<6>, b: &State<6>) -> f64 {
        let d = a - b;
        let dp = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let dv = (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]).sqrt();
        self.position_weight * dp + self.velocity_weight * dv
    }

    fn position_weight(&self) -> f64 {
        self.position_weight
    }

    #[inline]
    fn position(&self, x: &State<6>) -> [f64; 3] {
        [x[0], x[1], x[2]]
    }

    fn workspace_dims(&self) -> usize {
        3
    }

    /// Each axis brakes on its own at the full deceleration its bounds allow, so it moves
    /// monotonically by v·|v| / 2a: the path stays in the box between here and the stop.
    /// An axis that cannot decelerate (a bound that excludes braking) never stops.
    fn stopping_box(&self, x: &State<6>) -> ([f64; 3], [f64; 3]) {
        let (mut lo, mut hi) = ([x[0], x[1], x[2]], [x[0], x[1], x[2]]);
        for i in 0..3 {
            let v = x[i + 3];
            let brake = if v > 0.0 { -self.acceleration[0] } else { self.acceleration[1] };
            let travel = if v == 0.0 {
                0.0
            } else if brake > 0.0 {
                v * v / (2.0 * brake)
            } else {
                f64::INFINITY
            };
            if v > 0.0 {
                hi[i] += travel;
            } else {
                lo[i] -= travel;
            }
        }
        (lo, hi)
    }

    /// (w_p·p, w_v·v): w_p‖Δp‖ + w_v‖Δv‖ ≥ √((w_p‖Δp‖)² + (w_v‖Δv‖)²), the Euclidean
    /// distance of these points.
    #[inline]
    fn index_point(&self, x: &State<6>) -> IndexPoint {
        let (p, v) = (self.position_weight, self.velocity_weight);
        [p * x[0], p * x[1], p * x[2], v * x[3], v * x[4], v * x[5]]
    }

    /// Position only: SST's selection radius (0.5) is half the velocity range, so velocity
    /// cells do not prune its queries and only cost time (measured: 26 k vs 31 k it/s).
    fn index_dims(&self) -> usize {
        3
    }

    fn index_groups(&self) -> [u8; INDEX_DIMS] {
        [0, 0, 0, 1, 1, 1]
    }

    fn index_bounds(&self, lo: &[f64; 3], hi: &[f64; 3]) -> (IndexPoint, IndexPoint) {
        let (p, v, [vl, vh]) = (self.position_weight, self.velocity_weight, self.velocity);
        (
            [p * lo[0], p * lo[1], p * lo[2], v * vl, v * vl, v * vl],
            [p * hi[0], p * hi[1], p * hi[2], v * vh, v * vh, v * vh],
        )
    }

    #[inline]
    fn intrinsically_valid(&self, x: &State<6>) -> bool {
        (3..6).all(|i| x[i] >= self.velocity[0] && x[i] <= self.velocity[1])
    }

    fn sample_state<R: Rng + ?Sized>(&self, rng: &mut R, lo: &[f64; 3], hi: &[f64; 3]) -> State<6> {
        State::<6>::from_fn(|i, _| {
            if i < 3 {
                rng.random_range(lo[i]..hi[i])
            } else {
                rng.random_range(self.velocity[0]..self.velocity[1])
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng;
    use crate::system::testing::*;
    use approx::assert_relative_eq;

    fn di() -> DoubleIntegrator {
        DoubleIntegrator {
            velocity: [-0.5, 0.5],
            acceleration: [-0.2, 0.2],
            position_weight: 1.0,
            velocity_weight: 1.0,
        }
    }

    #[test]
    fn stopping_box_holds_the_braking_path() {
        // Braking each axis at the full deceleration: every point of the path, sampled
        // finely, lies in the box, and its far corner is the stop itself.
        let d = di();
        let mut r = rng::stream(4, 0);
        for _ in 0..200 {
            let x = d.sample_state(&mut r, &[-1.0; 3], &[1.0; 3]);
            let (lo, hi) = d.stopping_box(&x);
            let mut p = x;
            for _ in 0..4000 {
                let u = Control::<3>::from_fn(|i, _| match p[i + 3] {
                    v if v > 0.0 => -0.2,
                    v if v < 0.0 => 0.2,
                    _ => 0.0,
                });
                // Stop an axis exactly rather than overshoot zero velocity.
                let mut next = d.propagate(&p, &u, 1e-3);
                for i in 0..3 {
                    if next[i + 3] * p[i + 3] < 0.0 {
                        next[i + 3] = 0.0;
                    }
                }
                p = next;
                for i in 0..3 {
                    assert!(p[i] >= lo[i] - 1e-6 && p[i] <= hi[i] + 1e-6, "{x} left its stopping box at {p}");
                }
            }
            for i in 0..3 {
                let stop = if x[i + 3] > 0.0 { hi[i] } else { lo[i] };
                assert_relative_eq!(p[i], stop, epsilon = 2e-4);
            }
        }
        let at_rest = State::<6>::from_column_slice(&[0.3, 0.2, 0.1, 0.0, 0.0, 0.0]);
        assert_eq!(d.stopping_box(&at_rest), ([0.3, 0.2, 0.1], [0.3, 0.2, 0.1]));
    }

    #[test]
    fn exact_update_composes() {
        // Holding a for t1 then t2 equals holding it for t1 + t2.
        let d = di();
        let x = State::<6>::from_column_slice(&[0.1, -0.2, 0.3, 0.05, -0.1, 0.2]);
        let u = Control::<3>::new(0.1, -0.2, 0.05);
        let two = d.propagate(&d.propagate(&x, &u, 0.4), &u, 0.6);
        assert_relative_eq!(two, d.propagate(&x, &u, 1.0), epsilon = 1e-12);
    }

    #[test]
    fn jacobians_match_finite_differences_on_random_inputs() {
        let d = di();
        let mut r = rng::stream(3, 0);
        for _ in 0..200 {
            let x = d.sample_state(&mut r, &[-3.0; 3], &[3.0; 3]);
            let u = d.sample_control(&mut r);
            let dt = rand::Rng::random_range(&mut r, 0.1..2.0);
            assert_relative_eq!(d.jacobian_u(&x, &u, dt), finite_difference_u(&d, &x, &u, dt), epsilon = 1e-6);
            assert_relative_eq!(d.jacobian_x(&x, &u, dt), finite_difference_x(&d, &x, &u, dt), epsilon = 1e-6);
        }
    }

    #[test]
    fn velocity_bound_is_validity() {
        let d = di();
        let mut x = State::<6>::zeros();
        assert!(d.intrinsically_valid(&x));
        x[4] = 0.51;
        assert!(!d.intrinsically_valid(&x));
    }

    #[test]
    fn index_points_bound_the_metric() {
        index_bound_holds(&di(), &[-3.0; 3], &[3.0; 3]);
    }
}
