//! Planar pushing with a learned model: the object's pose (x, y, θ) on a table, a push
//! u = (face, side, distance), and Γ(x, u) = x ⊕ f(u), where the MLP f predicts the
//! object-frame SE(2) change of one whole push (it depends on the control only).
//!
//! The network knows whole pushes only. A fraction s of a push is the same motion at
//! constant body velocity: exp(s · log f(u)) on SE(2). It is what collision checks
//! interpolate, and k fractions of 1/k compose to exactly the whole push.
//!
//! The face is discrete ({0, ¼, ½, ¾} of a turn of its outward normal): it is sampled
//! from those four values, snapped to the nearest by `clamp_control`, and its column of
//! ∂Γ/∂u is zero, so that gradient descent moves the side and the distance only.
use crate::angle;
use crate::car::{PlanarMetric, PlanarNoise};
use crate::planar;
use crate::scene::{Checker, NoiseSpec, SceneError, SceneModel, Sections};
use crate::system::{Control, IndexPoint, Jacobian, State, System, INDEX_DIMS};
use aura_learned::Mlp;
use nalgebra::{DMatrix, Matrix2, Vector2};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// The push faces.
pub const FACES: [f64; 4] = [0.0, 0.25, 0.5, 0.75];

#[derive(Debug, Clone, PartialEq)]
pub struct Pushing {
    pub model: Arc<Mlp>,
    /// Seconds of one whole push (the interval the network was trained on).
    pub push_duration: f64,
    pub side: [f64; 2],
    pub distance: [f64; 2],
    pub position_weight: f64,
    pub angle_weight: f64,
}

impl Pushing {
    /// The paper's bounds (side ±0.4 of the face, distance 0–0.13 m) and metric (‖Δxy‖ +
    /// 0.5·|Δθ|), for a model of `push_duration` seconds per push.
    pub fn new(model: Arc<Mlp>, push_duration: f64) -> Self {
        Pushing {
            model,
            push_duration,
            side: [-0.4, 0.4],
            distance: [0.0, 0.13],
            position_weight: 1.0,
            angle_weight: 0.5,
        }
    }

    /// f(u) for a batch of pushes: the object-frame changes (dx, dy, dθ).
    pub fn push_changes(&self, us: &[Control<3>]) -> Vec<[f64; 3]> {
        let y = self.model.forward(&inputs(us));
        (0..us.len()).map(|k| [y[(0, k)], y[(1, k)], y[(2, k)]]).collect()
    }

    /// f(u) and ∂f/∂u for a batch, in one forward and one backward pass over 3 columns per
    /// push (one per output component): what a batched optimiser calls.
    pub fn push_jacobians(&self, us: &[Control<3>]) -> Vec<([f64; 3], Jacobian<3, 3>)> {
        let n = us.len();
        let tripled: Vec<Control<3>> = us.iter().flat_map(|u| [*u; 3]).collect();
        let (y, tape) = self.model.forward_tape(&inputs(&tripled));
        let dy = DMatrix::from_fn(3, 3 * n, |r, c| if r == c % 3 { 1.0 } else { 0.0 });
        let dx = self.model.backward(&tape, &dy, None);
        (0..n)
            .map(|k| {
                let f = [y[(0, 3 * k)], y[(1, 3 * k)], y[(2, 3 * k)]];
                // Row i of ∂f/∂u is the input gradient of output i; the face's column is
                // zero (it is discrete).
                let j = Jacobian::<3, 3>::from_fn(|i, c| if c == 0 { 0.0 } else { dx[(c, 3 * k + i)] });
                (f, j)
            })
            .collect()
    }

    /// f(u) and the vector–Jacobian products `upstreamₖ · ∂f/∂u` for a batch, in one
    /// forward and one backward pass of n columns: what a descent on a scalar loss of the
    /// pushes' changes needs (a third of the work of [`Pushing::push_jacobians`]). The
    /// face's component of each product is zero.
    pub fn push_vjp(&self, us: &[Control<3>], upstream: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<Control<3>>) {
        assert_eq!(us.len(), upstream.len(), "one upstream gradient per push");
        let (y, tape) = self.model.forward_tape(&inputs(us));
        let dy = DMatrix::from_fn(3, us.len(), |r, k| upstream[k][r]);
        let dx = self.model.backward(&tape, &dy, None);
        let f = (0..us.len()).map(|k| [y[(0, k)], y[(1, k)], y[(2, k)]]).collect();
        let g = (0..us.len()).map(|k| Control::<3>::new(0.0, dx[(1, k)], dx[(2, k)])).collect();
        (f, g)
    }

    fn fraction(&self, dt: f64) -> f64 {
        dt / self.push_duration
    }
}

fn inputs(us: &[Control<3>]) -> DMatrix<f64> {
    DMatrix::from_fn(3, us.len(), |r, k| us[k][r])
}

/// sin θ / θ and (1 − cos θ) / θ, by series near 0.
fn ab(theta: f64) -> (f64, f64) {
    if theta.abs() < 1e-5 {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, theta / 2.0 - theta * t2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta)
    }
}

/// V(θ): the translation of exp(t·(v, ω)) is V(ωt)·v·t.
fn v_matrix(theta: f64) -> Matrix2<f64> {
    let (a, b) = ab(theta);
    Matrix2::new(a, -b, b, a)
}

/// The fraction `s` of the SE(2) change `f` (object frame), along its one-parameter
/// subgroup: exp(s · log f).
fn partial(f: &[f64; 3], s: f64) -> [f64; 3] {
    if s == 1.0 {
        return *f;
    }
    let p = Vector2::new(f[0], f[1]);
    let twist = v_matrix(f[2]).try_inverse().unwrap_or_else(Matrix2::identity) * p;
    let q = v_matrix(s * f[2]) * twist * s;
    [q[0], q[1], s * f[2]]
}

/// x ⊕ g: `g` (object frame) applied at the pose `x`.
fn compose(x: &State<3>, g: &[f64; 3]) -> State<3> {
    let (s, c) = x[2].sin_cos();
    State::<3>::new(x[0] + c * g[0] - s * g[1], x[1] + s * g[0] + c * g[1], angle::wrap(x[2] + g[2]))
}

/// `[dynamics]` of a pushing scene.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushDynamics {
    /// The learned model's weight file, relative to the scene file (absolute in a resolved
    /// scene, so that a copy written elsewhere still finds it).
    pub model: Option<String>,
    /// The contact offset along the face, as a fraction of its length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<[f64; 2]>,
    /// The pusher's travel per push, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<[f64; 2]>,
}

impl SceneModel for Pushing {
    const NAME: &'static str = "pushing";
    const OPTION: &'static str = "pushing";
    const EXAMPLE_SCENE: &'static str = "config/scenes/push_table.toml";
    type Dynamics = PushDynamics;
    type Metric = PlanarMetric;
    type Noise = PlanarNoise;

    /// Loads the model, and keeps the control ranges within those it was trained on.
    fn from_sections(c: &Checker, s: &mut Sections<Self>, dt: f64) -> Result<(Self, NoiseSpec), SceneError> {
        let d = &mut s.dynamics;
        let rel =
            d.model.as_deref().ok_or_else(|| c.err("dynamics.model", "missing (the learned model's weight file)"))?;
        let path = c.file().parent().unwrap_or(Path::new(".")).join(rel);
        let mlp = Mlp::load(&path).map_err(|e| c.err("dynamics.model", e.to_string()))?;
        if (mlp.inputs(), mlp.outputs()) != (3, 3) {
            return Err(c.err(
                "dynamics.model",
                format!("a pushing model maps 3 inputs to 3 outputs, this one {} to {}", mlp.inputs(), mlp.outputs()),
            ));
        }
        let mut p = Pushing::new(Arc::new(mlp), dt);
        // The model was trained on side ±0.4 and distance 0–0.13 m: no extrapolation.
        let within = |field: &str, r: Option<[f64; 2]>, trained: [f64; 2]| {
            let r = c.range(field, r)?;
            if r[0] < trained[0] || r[1] > trained[1] {
                return Err(c.err(field, format!("{r:?} leaves the range the model was trained on, {trained:?}")));
            }
            Ok(r)
        };
        p.side = within("dynamics.side", d.side, p.side)?;
        p.distance = within("dynamics.distance", d.distance, p.distance)?;
        p.position_weight = c.scale("metric.position_weight", s.metric.position_weight)?;
        p.angle_weight = c.weight("metric.angle_weight", s.metric.angle_weight)?;
        d.model = Some(std::fs::canonicalize(&path).unwrap_or(path).display().to_string());
        Ok((p, s.noise.spec(c)?))
    }
}

impl System<3, 3> for Pushing {
    fn name(&self) -> &'static str {
        <Self as SceneModel>::NAME
    }

    fn propagate(&self, x: &State<3>, u: &Control<3>, dt: f64) -> State<3> {
        let f = self.push_changes(&[*u])[0];
        compose(x, &partial(&f, self.fraction(dt)))
    }

    fn jacobian_u(&self, x: &State<3>, u: &Control<3>, dt: f64) -> Jacobian<3, 3> {
        let (f, df) = self.push_jacobians(&[*u])[0];
        let s = self.fraction(dt);
        // ∂partial/∂f by central differences (a closed form of three numbers; exact
        // identity for a whole push), then the rotation into the world frame.
        let dg = if s == 1.0 {
            Jacobian::<3, 3>::identity()
        } else {
            let h = 1e-7;
            Jacobian::<3, 3>::from_fn(|r, c| {
                let (mut fp, mut fm) = (f, f);
                fp[c] += h;
                fm[c] -= h;
                (partial(&fp, s)[r] - partial(&fm, s)[r]) / (2.0 * h)
            })
        };
        let (sn, cs) = x[2].sin_cos();
        let rot = Jacobian::<3, 3>::new(cs, -sn, 0.0, sn, cs, 0.0, 0.0, 0.0, 1.0);
        rot * dg * df
    }

    fn jacobian_x(&self, x: &State<3>, u: &Control<3>, dt: f64) -> Jacobian<3, 3> {
        let end = self.propagate(x, u, dt);
        let (dx, dy) = (end[0] - x[0], end[1] - x[1]);
        Jacobian::<3, 3>::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0)
    }

    const BATCHED: bool = true;

    /// One network pass for the whole edge, then its fractions.
    fn walk_edge(
        &self,
        x: &State<3>,
        u: &Control<3>,
        duration: f64,
        steps: usize,
        mut keep: impl FnMut(&State<3>) -> bool,
    ) -> bool {
        let f = self.push_changes(&[*u])[0];
        (1..=steps).all(|k| {
            let t = if k == steps { duration } else { duration * k as f64 / steps as f64 };
            keep(&compose(x, &partial(&f, self.fraction(t))))
        })
    }

    /// One forward pass for the batch when it holds whole pushes.
    fn propagate_batch(&self, xs: &[State<3>], us: &[Control<3>], dt: f64, out: &mut [State<3>]) {
        let s = self.fraction(dt);
        for (k, f) in self.push_changes(us).iter().enumerate() {
            out[k] = compose(&xs[k], &partial(f, s));
        }
    }

    /// One backward pass for the batch when it holds whole pushes: x' = x ⊕ f(u) moves by
    /// R(θ)·f_xy and f_θ, so the gradient on f is (Rᵀ·g_xy, g_θ).
    fn vjp_u_batch(&self, xs: &[State<3>], us: &[Control<3>], dt: f64, upstream: &[State<3>], out: &mut [Control<3>]) {
        if self.fraction(dt) != 1.0 {
            for k in 0..xs.len() {
                out[k] = self.jacobian_u(&xs[k], &us[k], dt).tr_mul(&upstream[k]);
            }
            return;
        }
        let on_f: Vec<[f64; 3]> = xs
            .iter()
            .zip(upstream)
            .map(|(x, g)| {
                let (s, c) = x[2].sin_cos();
                [c * g[0] + s * g[1], -s * g[0] + c * g[1], g[2]]
            })
            .collect();
        let (_, grads) = self.push_vjp(us, &on_f);
        out[..grads.len()].copy_from_slice(&grads);
    }

    /// The reference's descent: the face fixed, the side within ±0.08 and the distance
    /// within ±0.01 m of the initial guess.
    fn control_trust_region(&self) -> Option<Control<3>> {
        Some(Control::<3>::new(0.0, 0.08, 0.01))
    }

    fn control_lower(&self) -> Control<3> {
        Control::<3>::new(FACES[0], self.side[0], self.distance[0])
    }

    fn control_upper(&self) -> Control<3> {
        Control::<3>::new(FACES[3], self.side[1], self.distance[1])
    }

    fn clamp_control(&self, u: &Control<3>) -> Control<3> {
        let c = u.sup(&self.control_lower()).inf(&self.control_upper());
        let face =
            FACES.iter().copied().min_by(|a, b| (a - c[0]).abs().total_cmp(&(b - c[0]).abs())).expect("four faces");
        Control::<3>::new(face, c[1], c[2])
    }

    fn sample_control<R: Rng + ?Sized>(&self, rng: &mut R) -> Control<3> {
        Control::<3>::new(
            FACES[rng.random_range(0..FACES.len())],
            rng.random_range(self.side[0]..=self.side[1]),
            rng.random_range(self.distance[0]..=self.distance[1]),
        )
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
    use crate::system::testing::*;

    /// The shipped model (config/models/pushing/mlp.json).
    fn shipped() -> Pushing {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/pushing/mlp.json");
        Pushing::new(Arc::new(Mlp::load(&path).expect("the shipped pushing model")), 1.0)
    }

    #[test]
    fn the_control_jacobian_matches_finite_differences_in_side_and_distance() {
        let p = shipped();
        let x = State::<3>::new(0.1, -0.5, 0.7);
        for u in
            [Control::<3>::new(0.25, 0.1, 0.08), Control::<3>::new(0.5, -0.3, 0.05), Control::<3>::new(0.0, 0.2, 0.12)]
        {
            for dt in [1.0, 0.4] {
                let (an, fd) = (p.jacobian_u(&x, &u, dt), finite_difference_u(&p, &x, &u, dt));
                for r in 0..3 {
                    assert_eq!(an[(r, 0)], 0.0, "the face's column is zero");
                    for c in 1..3 {
                        assert!(
                            (an[(r, c)] - fd[(r, c)]).abs() < 1e-5 * (1.0 + fd[(r, c)].abs()),
                            "{u:?} dt {dt} [{r},{c}]: {an} vs {fd}"
                        );
                    }
                }
                let (anx, fdx) = (p.jacobian_x(&x, &u, dt), finite_difference_x(&p, &x, &u, dt));
                assert!((anx - fdx).abs().max() < 1e-6, "{anx} vs {fdx}");
            }
        }
    }

    #[test]
    fn the_batched_vector_jacobian_product_is_the_jacobians() {
        let p = shipped();
        let us = [Control::<3>::new(0.25, 0.1, 0.08), Control::<3>::new(0.75, -0.3, 0.02)];
        let up = [[1.0, -2.0, 0.5], [0.3, 0.0, -1.0]];
        let (f, g) = p.push_vjp(&us, &up);
        for (k, (fk, jk)) in p.push_jacobians(&us).into_iter().enumerate() {
            // Equal up to rounding (the matrix kernels block batches of other widths apart).
            assert!((0..3).all(|i| (f[k][i] - fk[i]).abs() < 1e-12), "{:?} vs {fk:?}", f[k]);
            let expected = jk.transpose() * nalgebra::Vector3::from(up[k]);
            assert!((g[k] - expected).abs().max() < 1e-12, "{} vs {expected}", g[k]);
        }
    }

    #[test]
    fn the_batched_passes_equal_the_row_by_row_ones() {
        let p = shipped();
        let xs = [State::<3>::new(0.1, -0.5, 0.7), State::<3>::new(-0.3, -0.6, -2.5)];
        let us = [Control::<3>::new(0.25, 0.1, 0.08), Control::<3>::new(0.75, -0.3, 0.02)];
        let up = [State::<3>::new(1.0, -2.0, 0.5), State::<3>::new(0.3, 0.0, -1.0)];
        for dt in [1.0, 0.5] {
            let (mut ends, mut grads) = ([State::<3>::zeros(); 2], [Control::<3>::zeros(); 2]);
            p.propagate_batch(&xs, &us, dt, &mut ends);
            p.vjp_u_batch(&xs, &us, dt, &up, &mut grads);
            for k in 0..2 {
                assert!(p.distance(&ends[k], &p.propagate(&xs[k], &us[k], dt)) < 1e-12);
                let row = p.jacobian_u(&xs[k], &us[k], dt).tr_mul(&up[k]);
                assert!((grads[k] - row).abs().max() < 1e-9, "dt {dt}: {} vs {row}", grads[k]);
            }
        }
    }

    #[test]
    fn walking_an_edge_gives_the_propagated_states() {
        let p = shipped();
        let (x, u) = (State::<3>::new(0.2, -0.5, 1.0), Control::<3>::new(0.5, -0.2, 0.1));
        let mut seen = Vec::new();
        assert!(p.walk_edge(&x, &u, 1.0, 10, |s| {
            seen.push(*s);
            true
        }));
        assert_eq!(seen.len(), 10);
        for (k, s) in seen.iter().enumerate() {
            let t = if k == 9 { 1.0 } else { (k + 1) as f64 / 10.0 };
            assert!(p.distance(s, &p.propagate(&x, &u, t)) < 1e-12, "step {k}");
        }
        // Stops at the first refusal.
        let mut n = 0;
        assert!(!p.walk_edge(&x, &u, 1.0, 10, |_| {
            n += 1;
            n < 3
        }));
        assert_eq!(n, 3);
    }

    #[test]
    fn fractions_of_a_push_compose_to_the_whole_push() {
        let p = shipped();
        let (x, u) = (State::<3>::new(0.0, -0.6, -2.0), Control::<3>::new(0.75, 0.35, 0.13));
        let whole = p.propagate(&x, &u, 1.0);
        let mut y = x;
        for _ in 0..8 {
            y = p.propagate(&y, &u, 0.125);
        }
        assert!(p.distance(&whole, &y) < 1e-12, "{whole} vs {y}");
        assert!(p.distance(&x, &p.propagate(&x, &u, 0.0)) < 1e-15);
        // The whole push is the network's change applied in the object's frame.
        let f = p.push_changes(&[u])[0];
        let (s, c) = x[2].sin_cos();
        assert!((whole[0] - (x[0] + c * f[0] - s * f[1])).abs() < 1e-15);
    }

    #[test]
    fn the_model_pushes_the_box_away_from_the_pushed_face() {
        let p = shipped();
        let x = State::<3>::zeros();
        // Face 0 is the +x face, pushed towards −x; face 0.25 the +y face, towards −y.
        let a = p.propagate(&x, &Control::<3>::new(0.0, 0.0, 0.13), 1.0);
        let b = p.propagate(&x, &Control::<3>::new(0.25, 0.0, 0.13), 1.0);
        assert!(a[0] < -0.08 && a[1].abs() < 0.02, "{a}");
        assert!(b[1] < -0.08 && b[0].abs() < 0.02, "{b}");
        assert!(p.distance(&x, &p.propagate(&x, &Control::<3>::new(0.5, 0.0, 0.0), 1.0)) < 0.01);
    }

    #[test]
    fn faces_are_discrete_in_sampling_and_clamping() {
        let p = shipped();
        let mut rng = crate::rng::stream(3, 0);
        for _ in 0..200 {
            let u = p.sample_control(&mut rng);
            assert!(FACES.contains(&u[0]) && u[1].abs() <= 0.4 && (0.0..=0.13).contains(&u[2]), "{u}");
        }
        assert_eq!(p.clamp_control(&Control::<3>::new(0.3, 0.9, -1.0)), Control::<3>::new(0.25, 0.4, 0.0));
        assert_eq!(p.clamp_control(&Control::<3>::new(2.0, 0.0, 0.05))[0], 0.75);
    }

    #[test]
    fn the_index_bound_holds() {
        index_bound_holds(&shipped(), &[-0.9, -0.9, 0.0], &[0.76, -0.3, 0.0]);
    }
}
