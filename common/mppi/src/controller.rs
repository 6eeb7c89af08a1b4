//! The controller: a warm-started nominal control sequence improved by batched,
//! importance-weighted random rollouts.
use crate::cost::SceneCost;
use crate::settings::{MppiSettings, SettingsError};
use aura_model::{rng, Control, Scene, State, System};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Rollouts handed to one rayon task at least (a rollout is tens of microseconds).
const MIN_SAMPLES_PER_TASK: usize = 8;

/// What one iteration (sample, weigh, update) found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationStats {
    /// The cost of the nominal sequence before the update (sample 0 of the batch).
    pub nominal_cost_before: f64,
    /// The noise-free cost of the updated nominal sequence from the same state.
    pub nominal_cost: f64,
    /// min S over the batch.
    pub min_cost: f64,
    /// Σ w·S: the importance-weighted cost of the batch.
    pub weighted_cost: f64,
    /// 1 / Σ w²: how many rollouts the update effectively rests on (1 … K).
    pub effective_samples: f64,
}

/// What one call of [`Mppi::control`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct MppiStep<const NU: usize> {
    /// The first control of the updated sequence, within the system's control bounds:
    /// hold it for `settings.dt`.
    pub control: Control<NU>,
    /// The noise-free cost (state cost plus terminal cost) of the updated sequence from
    /// the given state, before the shift.
    pub cost: f64,
    /// Iterations run (fewer than `settings.iterations` when the deadline came first).
    pub iterations: usize,
    /// Whether the deadline stopped the iterations early.
    pub deadline_hit: bool,
    /// Whether a stop request ended the iterations early.
    pub stopped: bool,
    /// The last iteration's statistics.
    pub last: IterationStats,
    /// Wall time of the call.
    pub elapsed: Duration,
}

/// MPPI (Williams et al.) for a system `S` in a scene.
///
/// Each iteration draws K perturbed copies of the nominal sequence (copy 0 unperturbed;
/// copy k from its own random stream, so results depend on the seeds only, never on the
/// number of rayon threads), clamps every control into the bounds, rolls all of them out
/// in parallel on the current rayon pool, scores them with the [`SceneCost`] plus the
/// path-integral control cost γλ·uᵀΣ⁻¹ε, and replaces the nominal sequence by the
/// rollouts' controls averaged with weights exp(−(S − min S)/λ). The average is taken in
/// sample order on one thread, so it too is the same bit for bit on any pool.
#[derive(Debug, Clone)]
pub struct Mppi<const NX: usize, const NU: usize, S> {
    system: S,
    cost: SceneCost<NX>,
    settings: MppiSettings,
    /// Σ⁻¹ diagonal, zero for the discrete components: the control cost's weights.
    inv_var: Control<NU>,
    /// The discrete components (indices), in order; empty for a continuous control.
    discrete: Vec<usize>,
    sigma: Control<NU>,
    nominal: Vec<Control<NU>>,
    /// Per-sample perturbations actually applied (clamped control − nominal), K·H.
    perturbations: Vec<Control<NU>>,
    costs: Vec<f64>,
    weights: Vec<f64>,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Mppi<NX, NU, S> {
    /// A controller with validated settings and the nominal sequence at rest (every
    /// control the zero control clamped into the bounds).
    pub fn new(system: S, scene: &Scene, settings: MppiSettings) -> Result<Self, SettingsError> {
        settings.validate()?;
        if settings.sigma.len() != NU {
            return Err(SettingsError::new(
                "sigma",
                format!("{} components but the system `{}` has {NU} controls", settings.sigma.len(), system.name()),
            ));
        }
        let cost = SceneCost::new(scene, settings.cost)?;
        let sigma = Control::<NU>::from_column_slice(&settings.sigma);
        let discrete: Vec<usize> = (0..NU).filter(|&i| settings.discrete.get(i).copied().unwrap_or(false)).collect();
        let mut inv_var = sigma.map(|s| 1.0 / (s * s));
        for &i in &discrete {
            inv_var[i] = 0.0;
        }
        let rest = system.clamp_control(&Control::<NU>::zeros());
        let (k, h) = (settings.samples, settings.horizon);
        Ok(Mppi {
            nominal: vec![rest; h],
            perturbations: vec![Control::<NU>::zeros(); k * h],
            costs: vec![0.0; k],
            weights: vec![0.0; k],
            system,
            cost,
            settings,
            inv_var,
            discrete,
            sigma,
        })
    }

    pub fn settings(&self) -> &MppiSettings {
        &self.settings
    }

    pub fn system(&self) -> &S {
        &self.system
    }

    pub fn cost(&self) -> &SceneCost<NX> {
        &self.cost
    }

    /// The nominal control sequence (H controls, within the bounds).
    pub fn nominal(&self) -> &[Control<NU>] {
        &self.nominal
    }

    /// Replaces the nominal sequence (e.g. with a planner's controls); each control is
    /// clamped into the bounds, a shorter sequence is padded with its last control (or
    /// the rest control), a longer one cut.
    pub fn set_nominal(&mut self, controls: &[Control<NU>]) {
        let rest = self.system.clamp_control(&Control::<NU>::zeros());
        let mut last = rest;
        for t in 0..self.settings.horizon {
            if let Some(u) = controls.get(t) {
                last = self.system.clamp_control(u);
            }
            self.nominal[t] = last;
        }
    }

    /// Forgets the warm start: the nominal sequence back at rest.
    pub fn reset(&mut self) {
        self.set_nominal(&[]);
    }

    /// The states the nominal sequence visits from `x0` (H + 1 of them, `x0` first).
    pub fn nominal_trajectory(&self, x0: &State<NX>) -> Vec<State<NX>> {
        let dt = self.settings.dt;
        let mut out = Vec::with_capacity(self.nominal.len() + 1);
        out.push(*x0);
        for u in &self.nominal {
            let x = self.system.propagate(out.last().expect("x0 is there"), u, dt);
            out.push(x);
        }
        out
    }

    /// The noise-free state cost of the nominal sequence from `x0`.
    pub fn nominal_cost(&self, x0: &State<NX>) -> f64 {
        self.cost.sequence_cost(&self.system, x0, &self.nominal, self.settings.dt)
    }

    /// One MPPI iteration from `state` with perturbations seeded by `seed` (sample k uses
    /// stream k): updates the nominal sequence in place, does not shift it. Runs on the
    /// current rayon pool. A rollout whose cost is not finite gets weight 0; if none is
    /// finite the sequence is left as it was.
    pub fn iterate(&mut self, state: &State<NX>, seed: u64) -> IterationStats {
        let (h, dt, lambda) = (self.settings.horizon, self.settings.dt, self.settings.lambda);
        let gamma_lambda = self.settings.control_cost * lambda;
        let (system, cost, nominal) = (&self.system, &self.cost, &self.nominal);
        let (sigma, inv_var) = (&self.sigma, &self.inv_var);
        self.costs
            .par_iter_mut()
            .zip(self.perturbations.par_chunks_mut(h))
            .enumerate()
            .with_min_len(MIN_SAMPLES_PER_TASK)
            .for_each(|(k, (total, eps))| {
                let mut r = rng::stream(seed, k as u64);
                let mut x = *state;
                let mut s = 0.0;
                for t in 0..h {
                    let u = &nominal[t];
                    let v = if k == 0 {
                        *u
                    } else {
                        let noise = Control::<NU>::from_fn(|_, _| StandardNormal.sample(&mut r));
                        system.clamp_control(&(u + sigma.component_mul(&noise)))
                    };
                    let e = v - u;
                    eps[t] = e;
                    if gamma_lambda > 0.0 {
                        s += gamma_lambda * u.component_mul(inv_var).dot(&e);
                    }
                    let end = system.propagate(&x, &v, dt);
                    s += cost.step_cost(system, &x, &v, dt, &end);
                    x = end;
                }
                *total = s + cost.terminal_cost(system, &x);
            });

        let nominal_cost_before = self.costs[0]; // sample 0 is the nominal, ε = 0
        let min_cost = self.costs.iter().copied().filter(|c| c.is_finite()).fold(f64::INFINITY, f64::min);
        if !min_cost.is_finite() {
            return IterationStats {
                nominal_cost_before,
                nominal_cost: nominal_cost_before,
                min_cost,
                weighted_cost: f64::NAN,
                effective_samples: 0.0,
            };
        }
        let mut total = 0.0;
        for (w, &c) in self.weights.iter_mut().zip(&self.costs) {
            *w = if c.is_finite() { (-(c - min_cost) / lambda).exp() } else { 0.0 };
            total += *w;
        }
        let (mut weighted_cost, mut sum_sq) = (0.0, 0.0);
        for (w, &c) in self.weights.iter_mut().zip(&self.costs) {
            *w /= total;
            if *w > 0.0 {
                weighted_cost += *w * c;
                sum_sq += *w * *w;
            }
        }
        if self.discrete.is_empty() {
            // u ← u + Σ_k w_k ε_k: a convex combination of in-bounds controls, so in bounds.
            for (k, &w) in self.weights.iter().enumerate() {
                if w == 0.0 {
                    continue;
                }
                for (u, e) in self.nominal.iter_mut().zip(&self.perturbations[k * h..(k + 1) * h]) {
                    *u += e * w;
                }
            }
        } else {
            for t in 0..h {
                self.nominal[t] = self.discrete_update(t);
            }
        }
        for u in &mut self.nominal {
            *u = self.system.clamp_control(u); // rounding only
        }
        IterationStats {
            nominal_cost_before,
            nominal_cost: self.nominal_cost(state),
            min_cost,
            weighted_cost,
            effective_samples: 1.0 / sum_sq,
        }
    }

    /// The update of step `t` with discrete components: the discrete values with the
    /// largest total weight (ties: the first in sample order), the continuous components
    /// averaged over the rollouts with those values (weights renormalised). A convex
    /// combination of in-bounds controls again. Runs in sample order on one thread.
    fn discrete_update(&self, t: usize) -> Control<NU> {
        let h = self.settings.horizon;
        let u = self.nominal[t];
        let values = |k: usize| -> Control<NU> { u + self.perturbations[k * h + t] };
        let same = |a: &Control<NU>, b: &Control<NU>| self.discrete.iter().all(|&i| a[i] == b[i]);
        // Total weight per distinct discrete value, in order of first appearance.
        let mut groups: Vec<(Control<NU>, f64)> = Vec::new();
        for (k, &w) in self.weights.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let v = values(k);
            match groups.iter_mut().find(|(g, _)| same(g, &v)) {
                Some((_, total)) => *total += w,
                None => groups.push((v, w)),
            }
        }
        let Some(&(mode, total)) = groups.iter().reduce(|a, b| if b.1 > a.1 { b } else { a }) else {
            return u;
        };
        let mut mean = Control::<NU>::zeros();
        for (k, &w) in self.weights.iter().enumerate() {
            if w > 0.0 {
                let v = values(k);
                if same(&mode, &v) {
                    mean += self.perturbations[k * h + t] * (w / total);
                }
            }
        }
        let mut out = u + mean;
        for &i in &self.discrete {
            out[i] = mode[i];
        }
        out
    }

    /// One control cycle from the observed `state`: up to `settings.iterations`
    /// iterations (the first always; each further one only if the slowest iteration so
    /// far still fits before `deadline`), then the first control of the sequence, and the
    /// sequence shifted by one step (its last control repeated) for the next call.
    ///
    /// Iteration i draws its perturbations from `seed_of(settings.seed, cycle_seed, i)`,
    /// so equal seeds and states give equal controls on any rayon pool. Runs on the
    /// current rayon pool.
    pub fn control(&mut self, state: &State<NX>, cycle_seed: u64, deadline: Option<Instant>) -> MppiStep<NU> {
        self.control_until(state, cycle_seed, deadline, &AtomicBool::new(false))
    }

    /// As [`Mppi::control`], and stops before any further iteration once `stop` is set (a
    /// stop order or SIGTERM): a long iteration budget cannot hold a process past its end.
    pub fn control_until(
        &mut self,
        state: &State<NX>,
        cycle_seed: u64,
        deadline: Option<Instant>,
        stop: &AtomicBool,
    ) -> MppiStep<NU> {
        let start = Instant::now();
        let mut slowest = Duration::ZERO;
        let mut last = None;
        let mut iterations = 0;
        let (mut deadline_hit, mut stopped) = (false, false);
        while iterations < self.settings.iterations {
            if iterations > 0 {
                if stop.load(Ordering::Relaxed) {
                    stopped = true;
                    break;
                }
                if let Some(d) = deadline {
                    if Instant::now() + slowest > d {
                        deadline_hit = true;
                        break;
                    }
                }
            }
            let t0 = Instant::now();
            last = Some(self.iterate(state, seed_of(self.settings.seed, cycle_seed, iterations as u64)));
            slowest = slowest.max(t0.elapsed());
            iterations += 1;
        }
        let last = last.expect("at least one iteration runs");
        let control = self.system.clamp_control(&self.nominal[0]);
        self.shift();
        MppiStep { control, cost: last.nominal_cost, iterations, deadline_hit, stopped, last, elapsed: start.elapsed() }
    }

    /// Drops the first control (executed) and repeats the last one at the end.
    pub fn shift(&mut self) {
        self.nominal.rotate_left(1);
        let h = self.nominal.len();
        if h > 1 {
            self.nominal[h - 1] = self.nominal[h - 2];
        }
    }
}

/// The perturbation seed of iteration `iteration` of the cycle `cycle_seed` under the
/// controller seed `seed` (SplitMix64 finalisers over the three, so neighbouring cycles
/// and iterations get unrelated seeds).
pub fn seed_of(seed: u64, cycle_seed: u64, iteration: u64) -> u64 {
    let mut z = mix(seed ^ 0x4D50_5049_0000_0000);
    z = mix(z ^ cycle_seed);
    mix(z ^ iteration.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
