//! The pose metric and neighbour index of planar systems whose state is a pose (x, y, θ):
//! the car and the pushed object. Their `System` impls delegate here, so the metric, its
//! index bound and the angle handling are written once.
use crate::angle;
use crate::system::{IndexPoint, State, INDEX_DIMS};
use rand::Rng;

/// w_p‖Δxy‖ + w_a|wrap Δθ|.
#[inline]
pub fn distance(position_weight: f64, angle_weight: f64, a: &State<3>, b: &State<3>) -> f64 {
    // sqrt of the sum, not hypot: the planners' hot loop (hypot guards against an overflow
    // that workspace coordinates cannot reach, at several times the cost).
    let dxy = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    position_weight * dxy + angle_weight * angle::diff(a[2], b[2]).abs()
}

/// (w_p·x, w_p·y, w_a·θ): since a + b ≥ √(a² + b²), the metric is at least the Euclidean
/// distance of these points, θ wrapping.
#[inline]
pub fn index_point(position_weight: f64, angle_weight: f64, x: &State<3>) -> IndexPoint {
    [position_weight * x[0], position_weight * x[1], angle_weight * x[2], 0.0, 0.0, 0.0]
}

/// The index box of poses whose position lies in [`lo`, `hi`]; θ spans one period.
pub fn index_bounds(position_weight: f64, angle_weight: f64, lo: &[f64; 3], hi: &[f64; 3]) -> (IndexPoint, IndexPoint) {
    let (p, a, pi) = (position_weight, angle_weight, std::f64::consts::PI);
    ([p * lo[0], p * lo[1], -a * pi, 0.0, 0.0, 0.0], [p * hi[0], p * hi[1], a * pi, 0.0, 0.0, 0.0])
}

/// Position and angle are separate norms of the metric.
pub const INDEX_GROUPS: [u8; INDEX_DIMS] = [0, 0, 1, 1, 1, 1];
/// θ wraps.
pub const INDEX_PERIODIC: [bool; INDEX_DIMS] = [false, false, true, false, false, false];

#[inline]
pub fn position(x: &State<3>) -> [f64; 3] {
    [x[0], x[1], 0.0]
}

/// A pose with its position uniform in the box and θ uniform in [−π, π).
pub fn sample_state<R: Rng + ?Sized>(rng: &mut R, lo: &[f64; 3], hi: &[f64; 3]) -> State<3> {
    State::<3>::new(
        rng.random_range(lo[0]..hi[0]),
        rng.random_range(lo[1]..hi[1]),
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
    )
}

pub fn normalize(x: State<3>) -> State<3> {
    State::<3>::new(x[0], x[1], angle::wrap(x[2]))
}

/// `a − b` with θ the shortest signed difference.
pub fn difference(a: &State<3>, b: &State<3>) -> State<3> {
    State::<3>::new(a[0] - b[0], a[1] - b[1], angle::diff(a[2], b[2]))
}
