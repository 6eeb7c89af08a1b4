//! Random reference trajectories: a valid start and nominal controls whose edges are valid.
use aura_model::{rng, Control, Scene, State, System};
use aura_optimise::edge_valid;

/// Tries per step before a trajectory is abandoned and a new start drawn.
const CONTROL_TRIES: usize = 200;
/// Start states drawn before giving up.
pub(crate) const ATTEMPTS: usize = 200;

/// States x₀..x_T and controls u₀..u_{T−1}, x_{k+1} = Γ(x_k, u_k), every edge valid.
pub(crate) type Reference<const NX: usize, const NU: usize> = (Vec<State<NX>>, Vec<Control<NU>>);

/// A random reference of `steps` controls in `scene`, or `None` after [`ATTEMPTS`] starts.
pub(crate) fn random_reference<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    scene: &Scene,
    steps: usize,
    r: &mut rng::Rng,
) -> Option<Reference<NX, NU>> {
    let (lo, hi) = (&scene.world.min, &scene.world.max);
    let dt = scene.control_duration;
    'start: for _ in 0..ATTEMPTS {
        let x0 = system.sample_state(r, lo, hi);
        if !scene.state_valid(system, &x0) {
            continue;
        }
        let (mut xs, mut us) = (vec![x0], Vec::with_capacity(steps));
        for _ in 0..steps {
            let x = *xs.last().expect("the start is there");
            let next = (0..CONTROL_TRIES).find_map(|_| {
                let u = system.sample_control(r);
                edge_valid(system, &scene.world, &x, &u, dt, scene.collision_step).then_some(u)
            });
            match next {
                Some(u) => {
                    xs.push(system.propagate(&x, &u, dt));
                    us.push(u);
                }
                None => continue 'start,
            }
        }
        return Some((xs, us));
    }
    None
}
