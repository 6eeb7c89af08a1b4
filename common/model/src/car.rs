//! The kinematic car (bicycle model) with a closed-form arc.
use crate::angle;
use crate::planar;
use crate::scene::{Checker, NoiseReach, NoiseSpec, SceneError, SceneModel, Sections};
use crate::system::{Control, IndexPoint, Jacobian, State, System, INDEX_DIMS};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Bicycle model: state (x, y, θ), control (v, δ), ω = v·tan δ / L.
///
/// Γ is the exact arc of a constant (v, δ); when the curvature times the arc length is tiny
/// a third-order series replaces the arc formula, so Γ and its Jacobians stay smooth and
/// accurate through the straight-line case.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicCar {
    pub wheelbase: f64,
    pub speed: [f64; 2],
    pub steering: [f64; 2],
    pub position_weight: f64,
    pub angle_weight: f64,
}

/// Below this |curvature · arc length| the series form is used.
const SERIES_THRESHOLD: f64 = 1e-4;

impl KinematicCar {
    /// Curvature k = tan δ / L and its derivative dk/dδ.
    #[inline]
    fn curvature(&self, delta: f64) -> (f64, f64) {
        let t = delta.tan();
        (t / self.wheelbase, (1.0 + t * t) / self.wheelbase)
    }
}

/// `[dynamics]` of a car scene.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarDynamics {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheelbase: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steering: Option<[f64; 2]>,
}

/// `[metric]`: position weight and heading weight of the SE(2) distance.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarMetric {
    pub position_weight: f64,
    pub angle_weight: Option<f64>,
}

/// `[noise]` of a planar pose (car, pushed object): σ of x and y, and of θ.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarNoise {
    pub position_sigma: Option<f64>,
    pub angle_sigma: Option<f64>,
}

impl PlanarNoise {
    pub(crate) fn spec(&self, c: &Checker) -> Result<NoiseSpec, SceneError> {
        let p = c.sigma("noise.position_sigma", self.position_sigma)?;
        let a = c.sigma("noise.angle_sigma", self.angle_sigma)?;
        Ok(NoiseSpec { sigma: vec![p, p, a], reach: NoiseReach::Position(p), field: "noise.position_sigma" })
    }
}

impl SceneModel for KinematicCar {
    const NAME: &'static str = "kinematic_car";
    const OPTION: &'static str = "car";
    const EXAMPLE_SCENE: &'static str = "config/scenes/car_two_routes.toml";
    type Dynamics = CarDynamics;
    type Metric = PlanarMetric;
    type Noise = PlanarNoise;

    fn from_sections(c: &Checker, s: &mut Sections<Self>, _dt: f64) -> Result<(Self, NoiseSpec), SceneError> {
        let d = &s.dynamics;
        let car = KinematicCar {
            wheelbase: c
                .scale("dynamics.wheelbase", d.wheelbase.ok_or_else(|| c.err("dynamics.wheelbase", "missing"))?)?,
            speed: c.range("dynamics.speed", d.speed)?,
            steering: c.range("dynamics.steering", d.steering)?,
            position_weight: c.scale("metric.position_weight", s.metric.position_weight)?,
            angle_weight: c.weight("metric.angle_weight", s.metric.angle_weight)?,
        };
        if car.steering.iter().any(|d| d.abs() >= std::f64::consts::FRAC_PI_2) {
            return Err(c.err("dynamics.steering", "steering angles must lie strictly within ±π/2"));
        }
        Ok((car, s.noise.spec(c)?))
    }
}

impl System<3, 2> for KinematicCar {
    fn name(&self) -> &'static str {
        <Self as SceneModel>::NAME
    }

    fn propagate(&self, x: &State<3>, u: &Control<2>, dt: f64) -> State<3> {
        let (k, _) = self.curvature(u[1]);
        let a = u[0] * dt; // arc length
        let th = x[2];
        let (s0, c0) = th.sin_cos();
        let ak = a * k;
        let (dx, dy) = if ak.abs() < SERIES_THRESHOLD {
            (a * c0 - 0.5 * a * ak * s0 - a * ak * ak * c0 / 6.0, a * s0 + 0.5 * a * ak * c0 - a * ak * ak * s0 / 6.0)
        } else {
            let (s1, c1) = (th + ak).sin_cos();
            ((s1 - s0) / k, -(c1 - c0) / k)
        };
        State::<3>::new(x[0] + dx, x[1] + dy, angle::wrap(th + ak))
    }

    fn jacobian_u(&self, x: &State<3>, u: &Control<2>, dt: f64) -> Jacobian<3, 2> {
        let (k, dk) = self.curvature(u[1]);
        let a = u[0] * dt;
        let th = x[2];
        let ak = a * k;
        let th1 = th + ak;
        let (s1, c1) = th1.sin_cos();
        // ∂/∂v: the arc length a = v·dt moves the end point along the final heading.
        let (dxv, dyv, dthv) = (dt * c1, dt * s1, k * dt);
        // ∂/∂k, then chain rule with dk/dδ.
        let (dxk, dyk) = if ak.abs() < SERIES_THRESHOLD {
            let (s0, c0) = th.sin_cos();
            (-a * a * s0 / 2.0 - a * a * ak * c0 / 3.0, a * a * c0 / 2.0 - a * a * ak * s0 / 3.0)
        } else {
            let (s0, c0) = th.sin_cos();
            ((c1 * ak - (s1 - s0)) / (k * k), (s1 * ak + (c1 - c0)) / (k * k))
        };
        Jacobian::<3, 2>::new(dxv, dxk * dk, dyv, dyk * dk, dthv, a * dk)
    }

    fn jacobian_x(&self, x: &State<3>, u: &Control<2>, dt: f64) -> Jacobian<3, 3> {
        let end = self.propagate(x, u, dt);
        // Rotating the start heading rotates the whole displacement.
        let (dx, dy) = (end[0] - x[0], end[1] - x[1]);
        Jacobian::<3, 3>::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0)
    }

    fn control_lower(&self) -> Control<2> {
        Control::<2>::new(self.speed[0], self.steering[0])
    }

    fn control_upper(&self) -> Control<2> {
        Control::<2>::new(self.speed[1], self.steering[1])
    }

    #[inline]
    fn distance(&self, a: &State<3>, b: &State<3>) -> f64 {
        planar::distance(self.position_weight, self.angle_weight, a, b)
    }

    fn position_weight(&self) -> f64 {
        self.position_weight
    }

    #[inline]
    fn position(&self, x: &State<3>) -> [f64; 3] {
        planar::position(x)
    }

    fn workspace_dims(&self) -> usize {
        2
    }

    #[inline]
    fn index_point(&self, x: &State<3>) -> IndexPoint {
        planar::index_point(self.position_weight, self.angle_weight, x)
    }

    fn index_dims(&self) -> usize {
        3
    }

    fn index_bounds(&self, lo: &[f64; 3], hi: &[f64; 3]) -> (IndexPoint, IndexPoint) {
        planar::index_bounds(self.position_weight, self.angle_weight, lo, hi)
    }

    fn index_groups(&self) -> [u8; INDEX_DIMS] {
        planar::INDEX_GROUPS
    }

    fn planar_angle_weight(&self) -> Option<f64> {
        Some(self.angle_weight)
    }

    fn index_periodic(&self) -> [bool; INDEX_DIMS] {
        planar::INDEX_PERIODIC
    }

    fn sample_state<R: Rng + ?Sized>(&self, rng: &mut R, lo: &[f64; 3], hi: &[f64; 3]) -> State<3> {
        planar::sample_state(rng, lo, hi)
    }

    fn normalize(&self, x: State<3>) -> State<3> {
        planar::normalize(x)
    }

    fn difference(&self, a: &State<3>, b: &State<3>) -> State<3> {
        planar::difference(a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng;
    use crate::system::testing::*;
    use approx::assert_relative_eq;

    fn car() -> KinematicCar {
        KinematicCar {
            wheelbase: 0.2965,
            speed: [-0.2, 0.95],
            steering: [-0.3, 0.3],
            position_weight: 1.0,
            angle_weight: 0.5,
        }
    }

    #[test]
    fn straight_line_and_quarter_circle() {
        let c = car();
        let x = State::<3>::new(1.0, 2.0, 0.0);
        let e = c.propagate(&x, &Control::<2>::new(0.5, 0.0), 2.0);
        assert_relative_eq!(e, State::<3>::new(2.0, 2.0, 0.0), epsilon = 1e-12);
        // A full quarter turn: radius R = L / tan δ, arc length R·π/2.
        let delta: f64 = 0.3;
        let r = c.wheelbase / delta.tan();
        let t = r * std::f64::consts::FRAC_PI_2 / 0.9;
        let e = c.propagate(&State::<3>::zeros(), &Control::<2>::new(0.9, delta), t);
        assert_relative_eq!(e, State::<3>::new(r, r, std::f64::consts::FRAC_PI_2), epsilon = 1e-9);
    }

    #[test]
    fn series_branch_matches_the_arc_formula_at_the_threshold() {
        let c = car();
        let x = State::<3>::new(0.3, -0.2, 0.7);
        let v = 0.8;
        let k = 0.99e-4 / v; // curvature times arc length just below the switch
        let u = Control::<2>::new(v, (k * c.wheelbase).atan());
        let series = c.propagate(&x, &u, 1.0);
        let th1 = x[2] + v * k;
        let arc = State::<3>::new(x[0] + (th1.sin() - x[2].sin()) / k, x[1] - (th1.cos() - x[2].cos()) / k, th1);
        assert_relative_eq!(series, arc, epsilon = 1e-10);
    }

    #[test]
    fn jacobians_match_finite_differences_on_random_inputs() {
        let c = car();
        let mut r = rng::stream(7, 0);
        for i in 0..500 {
            let x = c.sample_state(&mut r, &[-5.0, -5.0, 0.0], &[5.0, 5.0, 0.0]);
            let mut u = c.sample_control(&mut r);
            if i % 10 == 0 {
                u[1] = 1e-7; // exercise the series branch
            }
            let dt = rand::Rng::random_range(&mut r, 0.1..2.0);
            assert_relative_eq!(c.jacobian_u(&x, &u, dt), finite_difference_u(&c, &x, &u, dt), epsilon = 1e-5);
            assert_relative_eq!(c.jacobian_x(&x, &u, dt), finite_difference_x(&c, &x, &u, dt), epsilon = 1e-5);
        }
    }

    #[test]
    fn index_points_bound_the_metric() {
        index_bound_holds(&car(), &[-5.0, -5.0, 0.0], &[5.0, 5.0, 0.0]);
    }
}
