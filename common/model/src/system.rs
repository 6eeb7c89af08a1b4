//! The one trait every robot model implements.
use nalgebra::{SMatrix, SVector};
use rand::Rng;

/// A state vector of dimension `NX`.
pub type State<const NX: usize> = SVector<f64, NX>;
/// A control vector of dimension `NU`.
pub type Control<const NU: usize> = SVector<f64, NU>;
/// Most coordinates of an index point ([`System::index_point`]).
pub const INDEX_DIMS: usize = 6;
/// A point for neighbour indices.
pub type IndexPoint = [f64; INDEX_DIMS];

/// A Jacobian of an `R`-vector with respect to a `C`-vector.
pub type Jacobian<const R: usize, const C: usize> = SMatrix<f64, R, C>;

/// A kinodynamic system: the nominal transition Γ(x, u, Δt) of one constant control held
/// for Δt, its Jacobians, the control bounds, the state metric and state sampling.
///
/// Dimensions are const generics so that a 3-D car and a 6-D integrator share planner and
/// optimiser code without boxing in the hot loops.
pub trait System<const NX: usize, const NU: usize>: Clone + Send + Sync + std::fmt::Debug + 'static {
    /// A short name for logs and outputs (`kinematic_car`, `double_integrator`).
    fn name(&self) -> &'static str;

    /// Γ(x, u, dt): the state reached from `x` holding `u` for `dt` seconds.
    /// `dt` may be any fraction of an edge: partial propagation is how edges are
    /// interpolated for collision checks, exactly, for the closed-form models.
    fn propagate(&self, x: &State<NX>, u: &Control<NU>, dt: f64) -> State<NX>;

    /// ∂Γ/∂u at (x, u, dt).
    fn jacobian_u(&self, x: &State<NX>, u: &Control<NU>, dt: f64) -> Jacobian<NX, NU>;

    /// ∂Γ/∂x at (x, u, dt).
    fn jacobian_x(&self, x: &State<NX>, u: &Control<NU>, dt: f64) -> Jacobian<NX, NX>;

    /// Walks an edge for collision checks: the states at `duration · k / steps` for
    /// k = 1..=steps (the last exactly at `duration`), in order, while `keep` returns true;
    /// whether all were kept. A model that computes an edge once (a learned one: one network
    /// pass, then its fractions) overrides it rather than paying for every step.
    fn walk_edge(
        &self,
        x: &State<NX>,
        u: &Control<NU>,
        duration: f64,
        steps: usize,
        mut keep: impl FnMut(&State<NX>) -> bool,
    ) -> bool {
        (1..=steps).all(|k| {
            let t = if k == steps { duration } else { duration * k as f64 / steps as f64 };
            keep(&self.propagate(x, u, t))
        })
    }

    /// Whether [`System::propagate_batch`] and [`System::vjp_u_batch`] beat row-by-row calls
    /// (a learned model: one pass of matrix products). The optimiser then runs its steps in
    /// batched passes; otherwise row by row, where Γ and ∂Γ/∂u of one row share their work
    /// once inlined (measured: the car's rows 20% faster fused).
    const BATCHED: bool = false;

    /// Γ for a batch of rows, `out[k] = propagate(xs[k], us[k], dt)`: the optimiser's inner
    /// loop. A learned model overrides it with one batched pass.
    fn propagate_batch(&self, xs: &[State<NX>], us: &[Control<NU>], dt: f64, out: &mut [State<NX>]) {
        for k in 0..xs.len() {
            out[k] = self.propagate(&xs[k], &us[k], dt);
        }
    }

    /// (∂Γ/∂u)ᵀ · `upstream` for a batch of rows: the gradient of a loss of the end states
    /// with respect to the controls. A learned model overrides it with one backward pass.
    fn vjp_u_batch(
        &self,
        xs: &[State<NX>],
        us: &[Control<NU>],
        dt: f64,
        upstream: &[State<NX>],
        out: &mut [Control<NU>],
    ) {
        for k in 0..xs.len() {
            out[k] = self.jacobian_u(&xs[k], &us[k], dt).tr_mul(&upstream[k]);
        }
    }

    /// How far the optimiser may move each control component from its initial guess (0:
    /// held fixed, such as a discrete choice); `None`: anywhere within the bounds.
    fn control_trust_region(&self) -> Option<Control<NU>> {
        None
    }

    /// Lower control bounds, component by component.
    fn control_lower(&self) -> Control<NU>;

    /// Upper control bounds, component by component.
    fn control_upper(&self) -> Control<NU>;

    /// The state metric (used for costs, neighbours and the goal region).
    fn distance(&self, a: &State<NX>, b: &State<NX>) -> f64;

    /// A lower bound on [`System::distance`] per unit of workspace distance between the
    /// positions of two states: `distance(a, b) >= position_weight() * |pos(a) - pos(b)|`.
    /// Neighbour indices over positions rely on it.
    fn position_weight(&self) -> f64;

    /// Coordinates for neighbour indices: `distance(a, b) >= ‖index_point(a) −
    /// index_point(b)‖₂` (differences on [`System::index_periodic`] axes taken the short
    /// way round), so a grid over these points answers metric queries exactly. The first
    /// [`System::index_dims`] entries are used.
    fn index_point(&self, x: &State<NX>) -> IndexPoint;

    /// How many coordinates [`System::index_point`] fills.
    fn index_dims(&self) -> usize;

    /// The box of index points of states whose position lies in [`lo`, `hi`]; a periodic
    /// axis spans exactly one period.
    fn index_bounds(&self, lo: &[f64; 3], hi: &[f64; 3]) -> (IndexPoint, IndexPoint);

    /// A group number per index axis such that `distance(a, b)` is at least the sum over
    /// groups of the Euclidean norm of the index-point differences in each group (a
    /// stronger bound than the one in [`System::index_point`]: the double integrator's
    /// metric is exactly its position norm plus its velocity norm). One group by default.
    fn index_groups(&self) -> [u8; INDEX_DIMS] {
        [0; INDEX_DIMS]
    }

    /// `Some(w)` for a planar pose state (x, y, θ, …) whose metric is ‖Δxy‖ + w·|wrap Δθ|:
    /// the optimiser's loss is then that metric squared (the reference's car and pushing
    /// loss); `None` (the default): the squared Euclidean distance.
    fn planar_angle_weight(&self) -> Option<f64> {
        None
    }

    /// Which index axes wrap around (an angle).
    fn index_periodic(&self) -> [bool; INDEX_DIMS] {
        [false; INDEX_DIMS]
    }

    /// The workspace position of a state (z = 0 for planar systems).
    fn position(&self, x: &State<NX>) -> [f64; 3];

    /// The box of workspace positions the robot passes through when it brakes from `x` to a
    /// stop at full effort: `(lo, hi)`. A system whose speed is a control (the car) or that
    /// moves only while pushed stops at once, so the default is its own position. A braking
    /// margin (`Problem::stop_margin`) keeps this box clear of obstacles at every planned
    /// state, so that noise cannot carry the robot into a state with no way out.
    fn stopping_box(&self, x: &State<NX>) -> ([f64; 3], [f64; 3]) {
        let p = self.position(x);
        (p, p)
    }

    /// Number of workspace dimensions (2 for planar, 3 for spatial systems).
    fn workspace_dims(&self) -> usize;

    /// Validity that belongs to the system rather than the scene, such as velocity bounds.
    fn intrinsically_valid(&self, _x: &State<NX>) -> bool {
        true
    }

    /// A uniformly sampled state whose position lies in the box [`lo`, `hi`].
    fn sample_state<R: Rng + ?Sized>(&self, rng: &mut R, lo: &[f64; 3], hi: &[f64; 3]) -> State<NX>;

    /// Brings a state into canonical form (angles wrapped).
    fn normalize(&self, x: State<NX>) -> State<NX> {
        x
    }

    /// `a - b` component by component, angles as shortest signed differences.
    fn difference(&self, a: &State<NX>, b: &State<NX>) -> State<NX> {
        a - b
    }

    /// Clamps a control into its bounds.
    fn clamp_control(&self, u: &Control<NU>) -> Control<NU> {
        u.sup(&self.control_lower()).inf(&self.control_upper())
    }

    /// A control drawn uniformly from the bounds.
    fn sample_control<R: Rng + ?Sized>(&self, rng: &mut R) -> Control<NU> {
        let (lo, hi) = (self.control_lower(), self.control_upper());
        Control::<NU>::from_fn(|i, _| if hi[i] > lo[i] { rng.random_range(lo[i]..=hi[i]) } else { lo[i] })
    }
}

/// Shared checks for implementations: Jacobians against central finite differences.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;

    pub fn finite_difference_u<const NX: usize, const NU: usize, S: System<NX, NU>>(
        s: &S,
        x: &State<NX>,
        u: &Control<NU>,
        dt: f64,
    ) -> Jacobian<NX, NU> {
        let h = 1e-6;
        let mut j = Jacobian::<NX, NU>::zeros();
        for c in 0..NU {
            let mut up = *u;
            let mut um = *u;
            up[c] += h;
            um[c] -= h;
            let d = s.difference(&s.propagate(x, &up, dt), &s.propagate(x, &um, dt)) / (2.0 * h);
            j.set_column(c, &d);
        }
        j
    }

    /// Checks `distance >= ‖Δ index_point‖` (periodic axes the short way) on random pairs,
    /// and that index points of states in the box lie in `index_bounds`.
    pub fn index_bound_holds<const NX: usize, const NU: usize, S: System<NX, NU>>(s: &S, lo: &[f64; 3], hi: &[f64; 3]) {
        let mut r = crate::rng::stream(21, 0);
        let (ilo, ihi) = s.index_bounds(lo, hi);
        let (per, groups) = (s.index_periodic(), s.index_groups());
        for _ in 0..2000 {
            let (a, b) = (s.sample_state(&mut r, lo, hi), s.sample_state(&mut r, lo, hi));
            let (pa, pb) = (s.index_point(&a), s.index_point(&b));
            let mut per_group = [0.0; INDEX_DIMS];
            for i in 0..INDEX_DIMS {
                assert!(pa[i] >= ilo[i] - 1e-12 && pa[i] <= ihi[i] + 1e-12, "axis {i} out of the index bounds");
                let mut d = (pa[i] - pb[i]).abs();
                if per[i] {
                    let period = ihi[i] - ilo[i];
                    d = d.rem_euclid(period);
                    d = d.min(period - d);
                }
                per_group[groups[i] as usize] += d * d;
            }
            // The group bound is the stronger one (it implies the Euclidean bound).
            let bound: f64 = per_group.iter().map(|s| s.sqrt()).sum();
            assert!(s.distance(&a, &b) >= bound - 1e-12, "distance below the sum of group norms");
        }
    }

    pub fn finite_difference_x<const NX: usize, const NU: usize, S: System<NX, NU>>(
        s: &S,
        x: &State<NX>,
        u: &Control<NU>,
        dt: f64,
    ) -> Jacobian<NX, NX> {
        let h = 1e-6;
        let mut j = Jacobian::<NX, NX>::zeros();
        for c in 0..NX {
            let mut xp = *x;
            let mut xm = *x;
            xp[c] += h;
            xm[c] -= h;
            let d = s.difference(&s.propagate(&xp, u, dt), &s.propagate(&xm, u, dt)) / (2.0 * h);
            j.set_column(c, &d);
        }
        j
    }
}
