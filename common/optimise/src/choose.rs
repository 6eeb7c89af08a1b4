//! Choosing the control to execute once the plant's state is observed.
use crate::batch::{Candidates, Child};
use crate::error::{check_finite, OptimiseError};
use crate::loss::TerminalLoss;
use aura_model::{CollisionWorld, Control, State, System};
use rayon::prelude::*;

/// Where the chosen control came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChoiceSource {
    /// An optimised control, by its row in the [`Candidates`].
    Optimised { row: usize },
    /// The planner's own edge control: no candidate was better and collision-free.
    Nominal,
}

/// The control to execute and how it compares with the nominal one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice<const NU: usize> {
    pub control: Control<NU>,
    pub source: ChoiceSource,
    /// The loss of the chosen control, propagated from the observed state.
    pub loss: f64,
    /// The loss of the nominal edge control from the observed state.
    pub nominal_loss: f64,
    /// Whether the nominal control's edge from the observed state is valid (when it is not
    /// and it is chosen, the caller may want a fresh plan).
    pub nominal_valid: bool,
}

/// Forward-propagates every optimised control for child `child_index` from `observed` and
/// keeps the one that lands closest to the child, provided it beats the nominal edge
/// control and its edge is valid (`valid(start, control)` checks one edge of the
/// optimiser's control duration); otherwise the nominal control. Ties go to the lower row,
/// so the choice is deterministic.
pub fn choose_control<const NX: usize, const NU: usize, S, L, V>(
    system: &S,
    loss: &L,
    duration: f64,
    candidates: &Candidates<NX, NU>,
    child_index: usize,
    child: &Child<NX, NU>,
    observed: &State<NX>,
    valid: V,
) -> Result<Choice<NU>, OptimiseError>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX>,
    V: Fn(&State<NX>, &Control<NU>) -> bool,
{
    if child_index >= candidates.children {
        return Err(OptimiseError::ChildOutOfRange { index: child_index, children: candidates.children });
    }
    check_finite(|| "the observed state".into(), observed.as_slice())?;
    let score = |u: &Control<NU>| loss.value(&system.propagate(observed, u, duration), &child.state);
    let nominal_loss = score(&child.control);
    let nominal_valid = valid(observed, &child.control);

    // Every candidate that beats the nominal control, best first.
    let rows: Vec<usize> = candidates.for_child(child_index).map(|(r, _)| r).collect();
    let mut better: Vec<(f64, usize)> =
        rows.par_iter().map(|&r| (score(&candidates.controls[r]), r)).filter(|(l, _)| *l < nominal_loss).collect();
    better.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

    let pick = better.into_iter().find(|&(_, r)| valid(observed, &candidates.controls[r]));
    Ok(match pick {
        Some((l, row)) => Choice {
            control: candidates.controls[row],
            source: ChoiceSource::Optimised { row },
            loss: l,
            nominal_loss,
            nominal_valid,
        },
        None => Choice {
            control: child.control,
            source: ChoiceSource::Nominal,
            loss: nominal_loss,
            nominal_loss,
            nominal_valid,
        },
    })
}

/// Whether holding `u` from `x` for `duration` stays valid (system-intrinsic validity and
/// a clear workspace), checked every `collision_step` seconds along the edge and at its
/// end. The start is not checked: the plant is already there, and from a start that noise
/// carried within the robot's radius of an obstacle an edge that leads out is valid
/// ([`CollisionWorld::position_valid_from`]).
pub fn edge_valid<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    world: &CollisionWorld,
    x: &State<NX>,
    u: &Control<NU>,
    duration: f64,
    collision_step: f64,
) -> bool {
    let steps = (duration / collision_step - 1e-9).ceil().max(1.0) as usize;
    let from = system.position(x);
    system.walk_edge(x, u, duration, steps, |p| {
        system.intrinsically_valid(p) && world.position_valid_from(&from, &system.position(p))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::tests::{car, di, settings};
    use crate::batch::RecoveryOptimiser;
    use crate::loss::{CarLoss, SquaredEuclidean};
    use aura_model::{rng, Obstacle};
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_chosen_control_is_never_worse_than_the_nominal_one() {
        let c = car();
        let loss = CarLoss::default();
        let opt = RecoveryOptimiser::new(c.clone(), loss, settings(200, vec![0.0025, 0.0025, 0.025], 10)).unwrap();
        let mut r = rng::stream(21, 0);
        let mut optimised = 0;
        for t in 0..60 {
            let x = c.sample_state(&mut r, &[-3.0, -3.0, 0.0], &[3.0, 3.0, 0.0]);
            let u = c.sample_control(&mut r);
            let child = Child { state: c.propagate(&x, &u, 1.0), control: u };
            let cand = opt.optimise(&x, &[child], t, None).unwrap();
            let n = Normal::new(0.0, 1.0).unwrap();
            let observed =
                x + State::<3>::new(0.0025 * n.sample(&mut r), 0.0025 * n.sample(&mut r), 0.025 * n.sample(&mut r));
            let ch = choose_control(&c, &loss, 1.0, &cand, 0, &child, &observed, |_, _| true).unwrap();
            let nominal = loss.value(&c.propagate(&observed, &u, 1.0), &child.state);
            assert_eq!(ch.nominal_loss, nominal);
            assert!(ch.loss <= nominal);
            assert_eq!(ch.loss, loss.value(&c.propagate(&observed, &ch.control, 1.0), &child.state));
            if let ChoiceSource::Optimised { row } = ch.source {
                assert_eq!(ch.control, cand.controls[row]);
                optimised += 1;
            }
        }
        assert!(optimised > 50, "only {optimised} of 60 picks were optimised controls");
    }

    #[test]
    fn colliding_candidates_fall_back_to_the_nominal_control() {
        let d = di();
        let mut s = settings(50, vec![0.0, 0.0, 0.0, 0.003, 0.003, 0.003], 10);
        s.adam.learning_rate = 0.002; // the scale of the corrections
        let opt = RecoveryOptimiser::new(d.clone(), SquaredEuclidean, s).unwrap();
        let x = State::<6>::from_column_slice(&[0.0, 0.0, 1.0, 0.1, 0.0, 0.0]);
        let u = Control::<3>::new(0.0, 0.1, 0.0);
        let child = Child { state: d.propagate(&x, &u, 1.0), control: u };
        let cand = opt.optimise(&x, &[child], 0, None).unwrap();
        let mut observed = x;
        observed[4] += 0.006;
        let nominal_only = |_: &State<6>, v: &Control<3>| *v == u;
        let ch = choose_control(&d, &SquaredEuclidean, 1.0, &cand, 0, &child, &observed, nominal_only).unwrap();
        assert_eq!(ch.source, ChoiceSource::Nominal);
        assert_eq!(ch.control, u);
        assert!(ch.nominal_valid);
        // With every edge valid an optimised control wins.
        let ch = choose_control(&d, &SquaredEuclidean, 1.0, &cand, 0, &child, &observed, |_, _| true).unwrap();
        assert!(matches!(ch.source, ChoiceSource::Optimised { .. }) && ch.loss < ch.nominal_loss);
        let e = choose_control(&d, &SquaredEuclidean, 1.0, &cand, 1, &child, &observed, |_, _| true).unwrap_err();
        assert_eq!(e, OptimiseError::ChildOutOfRange { index: 1, children: 1 });
    }

    #[test]
    fn edges_are_checked_along_their_length() {
        let c = car();
        let world = CollisionWorld {
            dims: 2,
            min: [-5.0, -5.0, 0.0],
            max: [5.0, 5.0, 0.0],
            robot_radius: 0.1,
            obstacles: vec![Obstacle::Ball { center: [0.5, 0.0, 0.0], radius: 0.1 }],
        };
        let x = State::<3>::new(0.0, 0.0, 0.0);
        // Drives through the obstacle and out again: only the middle of the edge collides.
        assert!(!edge_valid(&c, &world, &x, &Control::<2>::new(0.95, 0.0), 1.0, 0.05));
        assert!(edge_valid(&c, &world, &x, &Control::<2>::new(-0.2, 0.0), 1.0, 0.05));
        let far = State::<3>::new(4.9, 0.0, 0.0);
        assert!(!edge_valid(&c, &world, &far, &Control::<2>::new(0.5, 0.0), 1.0, 0.05));
        // Observed 2 mm inside the radius, facing the obstacle: backing away leads out and is
        // valid, driving on goes deeper and is not.
        let close = State::<3>::new(0.302, 0.0, 0.0);
        assert!(!world.position_valid(&[0.302, 0.0, 0.0]));
        assert!(edge_valid(&c, &world, &close, &Control::<2>::new(-0.2, 0.0), 1.0, 0.05));
        assert!(!edge_valid(&c, &world, &close, &Control::<2>::new(0.3, 0.0), 1.0, 0.05));
    }
}
