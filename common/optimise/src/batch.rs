//! The batched recovery optimisation: b samples × c children rows, Adam on each row.
use crate::adam::AdamStep;
use crate::error::{check_finite, OptimiseError};
use crate::loss::TerminalLoss;
use crate::sampling::sample_around;
use crate::settings::OptimiserSettings;
use aura_model::{Control, State, System};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// When the optimisation stops before its iterations are done: at a deadline, or once a
/// flag is raised (a module told to stop while it optimises).
#[derive(Debug, Clone, Copy, Default)]
pub struct Until<'a> {
    pub deadline: Option<Instant>,
    pub cancel: Option<&'a AtomicBool>,
}

impl Until<'_> {
    fn reached(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d) || self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }
}

/// A child of the next planned node: its state and the control of the edge that reaches it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Child<const NX: usize, const NU: usize> {
    pub state: State<NX>,
    pub control: Control<NU>,
}

/// The optimiser's answer, as plain vectors. Row `s·c + j` pairs sample `s` with child `j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidates<const NX: usize, const NU: usize> {
    /// c: the number of children the rows were paired with.
    pub children: usize,
    /// The b sampled start states; `samples[0]` is the predicted state itself.
    pub samples: Vec<State<NX>>,
    /// The best iterate of every row (b·c of them).
    pub controls: Vec<Control<NU>>,
    /// The loss of each row's best iterate, predicted from its sample.
    pub errors: Vec<f64>,
    /// Adam steps that every row completed (fewer than asked if the deadline came first).
    pub iterations: usize,
}

impl<const NX: usize, const NU: usize> Candidates<NX, NU> {
    /// The row of (sample, child).
    #[inline]
    pub fn row(&self, sample: usize, child: usize) -> usize {
        sample * self.children + child
    }

    /// The rows that target `child`, with their controls, in sample order.
    pub fn for_child(&self, child: usize) -> impl Iterator<Item = (usize, &Control<NU>)> + '_ {
        (child..self.controls.len()).step_by(self.children.max(1)).map(move |r| (r, &self.controls[r]))
    }
}

/// Below this many rows a chunk is not worth a rayon task.
const MIN_CHUNK_ROWS: usize = 64;
/// Chunks per thread: a few, so that a thread slowed by other work is helped out. Not
/// under a deadline: there every chunk descends until the deadline, so a chunk that
/// waits for a thread would start after it and get a single step (measured on the
/// pushing model, b = 1000 × 8 children at a 0.2 s budget: half the rows had one step,
/// and that step and the final scoring ran past the deadline); one chunk per thread
/// then, all descending side by side.
const CHUNKS_PER_THREAD: usize = 2;

/// Paper Alg. 3 for a system `S` and a loss `L`, with validated settings.
#[derive(Debug, Clone)]
pub struct RecoveryOptimiser<const NX: usize, const NU: usize, S, L> {
    system: S,
    loss: L,
    settings: OptimiserSettings,
    sigma: State<NX>,
}

impl<const NX: usize, const NU: usize, S, L> RecoveryOptimiser<NX, NU, S, L>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX>,
{
    /// An optimiser, or the first bad setting.
    pub fn new(system: S, loss: L, settings: OptimiserSettings) -> Result<Self, OptimiseError> {
        let sigma = settings.validate::<NX>()?;
        Ok(RecoveryOptimiser { system, loss, settings, sigma })
    }

    pub fn settings(&self) -> &OptimiserSettings {
        &self.settings
    }

    pub fn system(&self) -> &S {
        &self.system
    }

    pub fn loss(&self) -> &L {
        &self.loss
    }

    /// Samples b states around `predicted` (seeded by `seed`) and optimises every
    /// (sample, child) row. Stops after the configured iterations or at `deadline`,
    /// whichever comes first; without a deadline the result depends only on the inputs and
    /// the seed, not on the number of threads. Runs on the current rayon pool.
    pub fn optimise(
        &self,
        predicted: &State<NX>,
        children: &[Child<NX, NU>],
        seed: u64,
        deadline: Option<Instant>,
    ) -> Result<Candidates<NX, NU>, OptimiseError> {
        self.optimise_until(predicted, children, seed, Until { deadline, cancel: None })
    }

    /// As [`RecoveryOptimiser::optimise`], stopping at `until`.
    pub fn optimise_until(
        &self,
        predicted: &State<NX>,
        children: &[Child<NX, NU>],
        seed: u64,
        until: Until<'_>,
    ) -> Result<Candidates<NX, NU>, OptimiseError> {
        check_finite(|| "the predicted state".into(), predicted.as_slice())?;
        let samples = sample_around(&self.system, predicted, &self.sigma, self.settings.samples, seed);
        self.optimise_samples_until(samples, children, until)
    }

    /// As [`RecoveryOptimiser::optimise`] from start states chosen by the caller.
    pub fn optimise_samples(
        &self,
        samples: Vec<State<NX>>,
        children: &[Child<NX, NU>],
        deadline: Option<Instant>,
    ) -> Result<Candidates<NX, NU>, OptimiseError> {
        self.optimise_samples_until(samples, children, Until { deadline, cancel: None })
    }

    /// As [`RecoveryOptimiser::optimise_samples`], stopping at `until`.
    pub fn optimise_samples_until(
        &self,
        samples: Vec<State<NX>>,
        children: &[Child<NX, NU>],
        until: Until<'_>,
    ) -> Result<Candidates<NX, NU>, OptimiseError> {
        if samples.is_empty() {
            return Err(OptimiseError::NoSamples);
        }
        if children.is_empty() {
            return Err(OptimiseError::NoChildren);
        }
        for (i, s) in samples.iter().enumerate() {
            check_finite(|| format!("sample {i}"), s.as_slice())?;
        }
        for (j, ch) in children.iter().enumerate() {
            check_finite(|| format!("the state of child {j}"), ch.state.as_slice())?;
            check_finite(|| format!("the edge control of child {j}"), ch.control.as_slice())?;
        }
        let c = children.len();
        let rows = samples.len() * c;
        let mut controls = vec![Control::<NU>::zeros(); rows];
        let mut errors = vec![f64::INFINITY; rows];
        let threads = rayon::current_num_threads().max(1);
        let per_thread = if until.deadline.is_some() { 1 } else { CHUNKS_PER_THREAD };
        let chunk = rows.div_ceil(threads * per_thread).max(MIN_CHUNK_ROWS);
        let iterations = controls
            .par_chunks_mut(chunk)
            .zip(errors.par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, (u, e))| self.run_chunk(k * chunk, &samples, children, u, e, until))
            .min()
            .unwrap_or(0);
        Ok(Candidates { children: c, samples, controls, errors, iterations })
    }

    /// Optimises the rows `first..first + best_u.len()`, all rows one Adam step at a time
    /// (so a deadline leaves every row of the chunk with the same number of steps).
    /// Returns the number of steps completed.
    fn run_chunk(
        &self,
        first: usize,
        samples: &[State<NX>],
        children: &[Child<NX, NU>],
        best_u: &mut [Control<NU>],
        best_l: &mut [f64],
        until: Until<'_>,
    ) -> usize {
        let n = best_u.len();
        let c = children.len();
        let dt = self.settings.control_duration;
        let sys = &self.system;
        // The rows' start states and targets, and working buffers reused by every step.
        let xs: Vec<State<NX>> = (first..first + n).map(|r| samples[r / c]).collect();
        let targets: Vec<State<NX>> = (first..first + n).map(|r| children[r % c].state).collect();
        let mut u: Vec<Control<NU>> = (0..n).map(|i| sys.clamp_control(&children[(first + i) % c].control)).collect();
        let initial = u.clone();
        let trust = sys.control_trust_region();
        let mut m = vec![Control::<NU>::zeros(); n];
        let mut v = vec![Control::<NU>::zeros(); n];
        let (mut ends, mut g_end, mut g) =
            (vec![State::<NX>::zeros(); n], vec![State::<NX>::zeros(); n], vec![Control::<NU>::zeros(); n]);
        best_u.copy_from_slice(&u);

        let mut done = 0;
        for t in 1..=self.settings.iterations {
            let step = AdamStep::new(&self.settings.adam, t);
            if S::BATCHED {
                // Through the model in passes: ends, the loss and its gradient per row,
                // then ∂L/∂u = Jᵤᵀ·∂L/∂x_end for all rows at once.
                sys.propagate_batch(&xs, &u, dt, &mut ends);
                for i in 0..n {
                    let (l, ge) = self.loss.value_and_gradient(&ends[i], &targets[i]);
                    if l < best_l[i] {
                        best_l[i] = l;
                        best_u[i] = u[i];
                    }
                    g_end[i] = ge;
                }
                sys.vjp_u_batch(&xs, &u, dt, &g_end, &mut g);
            } else {
                for i in 0..n {
                    let (l, gi) = row_gradient(sys, &self.loss, &xs[i], &u[i], &targets[i], dt);
                    if l < best_l[i] {
                        best_l[i] = l;
                        best_u[i] = u[i];
                    }
                    g[i] = gi;
                }
            }
            for i in 0..n {
                step.apply(&mut u[i], &mut m[i], &mut v[i], &g[i]);
                if let Some(r) = &trust {
                    u[i] = u[i].sup(&(initial[i] - r)).inf(&(initial[i] + r));
                }
                u[i] = sys.clamp_control(&u[i]);
            }
            done = t;
            if until.reached() {
                break;
            }
        }
        // The last update is scored too, so every completed step can be the best (a
        // learned model in one pass: row by row it cost more than a descent step).
        sys.propagate_batch(&xs, &u, dt, &mut ends);
        for i in 0..n {
            let l = self.loss.value(&ends[i], &targets[i]);
            if l < best_l[i] {
                best_l[i] = l;
                best_u[i] = u[i];
            }
        }
        done
    }
}

/// L(Γ(x0, u), target) and its gradient ∂L/∂u = Jᵤᵀ · ∂L/∂x_end.
#[inline(always)]
pub(crate) fn row_gradient<const NX: usize, const NU: usize, S, L>(
    sys: &S,
    loss: &L,
    x0: &State<NX>,
    u: &Control<NU>,
    target: &State<NX>,
    dt: f64,
) -> (f64, Control<NU>)
where
    S: System<NX, NU>,
    L: TerminalLoss<NX>,
{
    let end = sys.propagate(x0, u, dt);
    let (l, g_end) = loss.value_and_gradient(&end, target);
    (l, sys.jacobian_u(x0, u, dt).tr_mul(&g_end))
}

#[cfg(test)]
pub(crate) mod tests;
