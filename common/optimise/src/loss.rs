//! Terminal losses: how far the end of an edge lands from its target, with the gradient
//! with respect to the end state (the optimiser chains it through ∂Γ/∂u).
use aura_model::angle;
use aura_model::State;
use std::f64::consts::PI;

/// The signed shortest angle `a - b`; skips the floating-point remainder in the common case
/// of a difference already in (-π, π] (the hot loop evaluates this for every row and step).
#[inline(always)]
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = a - b;
    if d > -PI && d <= PI {
        d
    } else {
        angle::wrap(d)
    }
}

/// A differentiable distance-like loss L(end, target) ≥ 0, zero when they coincide.
pub trait TerminalLoss<const NX: usize>: Send + Sync + std::fmt::Debug {
    /// L(end, target).
    fn value(&self, end: &State<NX>, target: &State<NX>) -> f64;

    /// L(end, target) and ∂L/∂end. Where L is not differentiable (a norm at zero) any
    /// subgradient will do; zero is used here.
    fn value_and_gradient(&self, end: &State<NX>, target: &State<NX>) -> (f64, State<NX>);

    /// The distance this loss squares (for reporting errors in state units): √L for both
    /// losses here.
    fn distance(&self, end: &State<NX>, target: &State<NX>) -> f64 {
        self.value(end, target).sqrt()
    }
}

/// The car's loss (‖Δxy‖ + w·|wrap Δθ|)², w = 0.5 in the reference: the square of the
/// SE(2) metric with the angle weighed by `angle_weight`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarLoss {
    pub angle_weight: f64,
}

impl Default for CarLoss {
    fn default() -> Self {
        CarLoss { angle_weight: 0.5 }
    }
}

impl TerminalLoss<3> for CarLoss {
    #[inline]
    fn value(&self, end: &State<3>, target: &State<3>) -> f64 {
        // The same arithmetic as value_and_gradient, so both give identical values.
        let (dx, dy) = (end[0] - target[0], end[1] - target[1]);
        let r = (dx * dx + dy * dy).sqrt();
        let s = r + self.angle_weight * angle_diff(end[2], target[2]).abs();
        s * s
    }

    #[inline]
    fn value_and_gradient(&self, end: &State<3>, target: &State<3>) -> (f64, State<3>) {
        let (dx, dy) = (end[0] - target[0], end[1] - target[1]);
        let dth = angle_diff(end[2], target[2]);
        let r = (dx * dx + dy * dy).sqrt();
        let s = r + self.angle_weight * dth.abs();
        // d(s²) = 2s·ds; ds/dΔxy = Δxy / r, ds/dΔθ = w·sign(Δθ).
        let gr = if r > 0.0 { 2.0 * s / r } else { 0.0 };
        let gth = if dth != 0.0 { 2.0 * s * self.angle_weight * dth.signum() } else { 0.0 };
        (s * s, State::<3>::new(gr * dx, gr * dy, gth))
    }
}

/// ‖end − target‖², the double integrator's loss in R⁶ (any Euclidean state).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SquaredEuclidean;

impl<const NX: usize> TerminalLoss<NX> for SquaredEuclidean {
    #[inline]
    fn value(&self, end: &State<NX>, target: &State<NX>) -> f64 {
        (end - target).norm_squared()
    }

    #[inline]
    fn value_and_gradient(&self, end: &State<NX>, target: &State<NX>) -> (f64, State<NX>) {
        let d = end - target;
        (d.norm_squared(), 2.0 * d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Central differences of the loss with respect to the end state.
    fn numeric<const NX: usize, L: TerminalLoss<NX>>(l: &L, e: &State<NX>, t: &State<NX>) -> State<NX> {
        let h = 1e-7;
        State::<NX>::from_fn(|i, _| {
            let (mut p, mut m) = (*e, *e);
            p[i] += h;
            m[i] -= h;
            (l.value(&p, t) - l.value(&m, t)) / (2.0 * h)
        })
    }

    #[test]
    fn car_gradient_matches_finite_differences_and_wraps() {
        let l = CarLoss::default();
        let t = State::<3>::new(1.0, -2.0, 3.1);
        for e in [
            State::<3>::new(1.3, -1.6, -3.0), // Δθ wraps across ±π
            State::<3>::new(0.2, -2.1, 2.0),
            State::<3>::new(1.0001, -2.0, 3.0),
        ] {
            let (v, g) = l.value_and_gradient(&e, &t);
            assert_relative_eq!(v, l.value(&e, &t), epsilon = 1e-15);
            assert_relative_eq!(g, numeric(&l, &e, &t), epsilon = 1e-5);
        }
        // Across the wrap the angular part is the short way round: 2π − 6.1.
        let e = State::<3>::new(1.0, -2.0, -3.1);
        assert_relative_eq!(l.value(&e, &t), (0.5f64 * (std::f64::consts::TAU - 6.2)).powi(2), epsilon = 1e-12);
        assert_eq!(l.value_and_gradient(&t, &t), (0.0, State::<3>::zeros()));
    }

    #[test]
    fn euclidean_gradient_matches_finite_differences() {
        let t = State::<6>::from_column_slice(&[0.1, 0.2, 0.3, -0.1, 0.0, 0.05]);
        let e = State::<6>::from_column_slice(&[0.0, 0.25, 0.1, 0.1, -0.2, 0.05]);
        let (v, g) = SquaredEuclidean.value_and_gradient(&e, &t);
        assert_relative_eq!(v, (e - t).norm_squared());
        assert_relative_eq!(g, numeric(&SquaredEuclidean, &e, &t), epsilon = 1e-6);
        assert_relative_eq!(TerminalLoss::<6>::distance(&SquaredEuclidean, &e, &t), (e - t).norm());
    }
}
