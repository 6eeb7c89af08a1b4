//! One trial: a reference, its open-loop execution and AURA's, under the same noise.
use super::plant::{Environment, GaussianPlant, MujocoPlant, Plant};
use super::reference::{random_reference, ATTEMPTS};
use super::TrackingError;
use aura_model::{rng, Control, Scene, State, System};
use aura_optimise::{choose_control, edge_valid, Child, ChoiceSource, RecoveryOptimiser, TerminalLoss};
use rand_distr::{Distribution, StandardNormal};

/// Everything one trial produced. Index k of the per-step vectors is step k + 1 (the state
/// after k + 1 controls); the start is exact for both methods and not listed.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial<const NX: usize, const NU: usize> {
    pub reference: Vec<State<NX>>,
    pub nominal: Vec<Control<NU>>,
    pub open_loop: Vec<State<NX>>,
    pub aura: Vec<State<NX>>,
    /// The controls AURA executed (the first is always the nominal one).
    pub aura_controls: Vec<Control<NU>>,
    /// Whether AURA's control k came from the optimiser (decisions for controls 1..T).
    pub optimised: Vec<bool>,
    pub open_loop_error: Vec<f64>,
    pub aura_error: Vec<f64>,
    pub open_loop_error_euclidean: Vec<f64>,
    pub aura_error_euclidean: Vec<f64>,
    /// A diagnostic bound, not a method: the same noise, but every control optimised from
    /// the observed state itself after it is known (long Adam run, one row). How close
    /// AURA's precomputed candidates come to the best one-step recovery.
    pub oracle_error: Vec<f64>,
}

/// The oracle's optimiser: one row (the observed state), many small Adam steps.
pub(crate) fn oracle_settings(control_duration: f64, nx: usize) -> aura_optimise::OptimiserSettings {
    aura_optimise::OptimiserSettings {
        samples: 1,
        sigma: vec![0.0; nx],
        iterations: 300,
        adam: aura_optimise::AdamSettings { learning_rate: 0.005, ..Default::default() },
        control_duration,
    }
}

/// Seeds of the random streams of trial `t` (stream numbers within the user seed).
fn streams(t: usize) -> (u64, u64) {
    (3 * t as u64, 3 * t as u64 + 1)
}

/// The optimiser's seed at `step` of trial `t`: a SplitMix64 mix, so that every call
/// draws its own samples.
fn optimiser_seed(seed: u64, t: usize, step: usize) -> u64 {
    let mut z = seed ^ ((t as u64) << 20 | step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn run_trial<const NX: usize, const NU: usize, S, L>(
    opt: &RecoveryOptimiser<NX, NU, S, L>,
    oracle: &RecoveryOptimiser<NX, NU, S, L>,
    scene: &Scene,
    environment: &Environment,
    steps: usize,
    seed: u64,
    t: usize,
) -> Result<Trial<NX, NU>, TrackingError>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX>,
{
    let (sys, loss) = (opt.system(), opt.loss());
    let dt = scene.control_duration;
    let (ref_stream, noise_stream) = streams(t);
    let (xs, us) = random_reference(sys, scene, steps, &mut rng::stream(seed, ref_stream))
        .ok_or_else(|| TrackingError::NoReference { trial: t, steps, scene: scene.name.clone(), attempts: ATTEMPTS })?;
    let mut plant: Box<dyn Plant<NX, NU>> = match environment {
        Environment::Gaussian => {
            // One noise draw per control interval, shared by every method.
            let sigma = scene.noise_sigma_state::<NX>();
            let mut nr = rng::stream(seed, noise_stream);
            let noise = (0..steps)
                .map(|_| sigma.component_mul(&State::<NX>::from_fn(|_, _| StandardNormal.sample(&mut nr))))
                .collect();
            Box::new(GaussianPlant { system: sys, dt, noise, x: xs[0] })
        }
        Environment::Mujoco { python, server } => Box::new(MujocoPlant::start(python, server, scene)?),
    };
    let valid = |x: &State<NX>, u: &Control<NU>| edge_valid(sys, &scene.world, x, u, dt, scene.collision_step);
    let child = |k: usize| Child { state: xs[k + 2], control: us[k + 1] };

    // Open loop: the nominal controls.
    let mut open_loop = Vec::with_capacity(steps);
    plant.reset(&xs[0])?;
    for u in &us {
        open_loop.push(plant.step(u, open_loop.len())?);
    }
    // AURA: while u_exec runs, optimise from around its predicted end towards the
    // reference's next state; then choose from the observed state.
    let mut cur = plant.reset(&xs[0])?;
    let mut u_exec = us[0];
    let (mut aura, mut aura_controls, mut optimised) = (Vec::new(), vec![u_exec], Vec::new());
    for k in 0..steps {
        let predicted = sys.propagate(&cur, &u_exec, dt);
        let cand = if k + 1 < steps {
            Some(opt.optimise(&predicted, &[child(k)], optimiser_seed(seed, t, k), None)?)
        } else {
            None
        };
        cur = plant.step(&u_exec, k)?;
        if let Some(cand) = cand {
            let choice = choose_control(sys, loss, dt, &cand, 0, &child(k), &cur, valid)?;
            u_exec = choice.control;
            aura_controls.push(u_exec);
            optimised.push(matches!(choice.source, ChoiceSource::Optimised { .. }));
        }
        aura.push(cur);
    }
    // The oracle: every control optimised from the observed state itself.
    plant.reset(&xs[0])?;
    let mut u_orc = us[0];
    let mut oracle_error = Vec::with_capacity(steps);
    for k in 0..steps {
        let orc = plant.step(&u_orc, k)?;
        if k + 1 < steps {
            let cand = oracle.optimise_samples(vec![orc], &[child(k)], None)?;
            u_orc = choose_control(sys, loss, dt, &cand, 0, &child(k), &orc, valid)?.control;
        }
        oracle_error.push(loss.distance(&orc, &xs[k + 1]));
    }
    let errors = |path: &[State<NX>]| -> (Vec<f64>, Vec<f64>) {
        path.iter()
            .zip(&xs[1..])
            .map(|(x, target)| (loss.distance(x, target), sys.difference(x, target).norm()))
            .unzip()
    };
    let (open_loop_error, open_loop_error_euclidean) = errors(&open_loop);
    let (aura_error, aura_error_euclidean) = errors(&aura);
    Ok(Trial {
        reference: xs.clone(),
        nominal: us.clone(),
        open_loop,
        aura,
        aura_controls,
        optimised,
        open_loop_error,
        aura_error,
        open_loop_error_euclidean,
        aura_error_euclidean,
        oracle_error,
    })
}
