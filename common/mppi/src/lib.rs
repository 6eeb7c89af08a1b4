//! MPPI (Model Predictive Path Integral control, Williams et al.) over AURA's systems and
//! scenes: the receding-horizon baseline of the paper's wall-time comparison (issue 12).
//! A library only; the process that runs it in place of replanner, optimiser and
//! synchroniser is built on top of it.
//!
//! # What it does
//! [`Mppi`] keeps a nominal sequence of H controls. Every cycle,
//! [`Mppi::control`] takes the observed state and runs one or more iterations of:
//! 1. draw K perturbed copies of the sequence, u + ε with ε ~ N(0, diag σ²) per step;
//!    copy 0 is the sequence itself; every control is clamped into the system's bounds
//!    (a discrete component such as the pushing face snapped to its nearest value) and
//!    ε is taken as the clamped control minus the nominal one;
//! 2. roll all K copies out through the system's nominal Γ for `dt` per step, in
//!    parallel on the current rayon pool, and score each with S = the [`SceneCost`]
//!    (goal distance in the scene's metric per step and at the end, penalties for
//!    collisions, leaving the workspace and coming close to obstacles, all from the
//!    scene's own collision check) + γλ·Σ_t uₜᵀΣ⁻¹εₜ (the path-integral control cost);
//! 3. weigh copy k by w_k ∝ exp(−(S_k − min S)/λ) and set u ← u + Σ_k w_k ε_k (with
//!    discrete components: per step the discrete values of largest total weight, and
//!    the average over the copies that have them; such components have no control cost).
//!
//! It then returns the first control (within the bounds) and shifts the sequence by one
//! step, its last control repeated: the warm start of the next cycle. Between
//! iterations a deadline is honoured (the next iteration starts only if the slowest so
//! far still fits), so the process can keep its compute per cycle inside Δt. Sample k of
//! an iteration draws from its own ChaCha8 stream ([`aura_model::rng::stream`]) under a
//! seed mixed from the settings' seed, the cycle's seed and the iteration
//! ([`seed_of`]), and the weighted sum runs in sample order on one thread: the same seeds
//! and states give bit-identical controls on any number of threads.
//!
//! # Parameters and where they come from
//! [`MppiSettings::car`], [`MppiSettings::double_integrator`] and [`MppiSettings::pushing`]:
//!
//! | parameter | car | double integrator | pushing | source |
//! |---|---|---|---|---|
//! | horizon H | 15 | 5 | 2 | paper's MPPI baseline (`aura-reference.md`, Experiments) |
//! | samples K | 512 | 512 | 2048 | same |
//! | λ | 2 | 2 | 0.5 | same |
//! | σ | (0.23, 0.12) | 0.18 per axis | (0.25, 0.16, 0.026) | car, DI: same; pushing: ours, the reference gives none (see [`MppiSettings::pushing`]) |
//! | discrete components | – | – | the face | ours: weighted mode, no control cost (see [`MppiSettings::discrete`]) |
//! | step `dt` | 1.0 s | 1.0 s | 1.0 s | the reference's propagation step (1.0 s); its MPPI holds each action one step; pass the scene's `control_duration` |
//! | iterations per call | 1 | 1 | 1 | the authors' MPPI (one update per command) |
//! | control cost γ | 1 | 1 | 1 | the authors' MPPI (`control_cost_scale`) |
//! | goal running / terminal | 4 / 30 | 6 / 40 | 4 / 30 | the authors' MPPI, on d rather than d² (see [`CostWeights`]); pushing: the car's, the same pose metric |
//! | bounds, clearance | 250; 60, margin 0.10 m, softness 0.08 m | same | same | the authors' MPPI |
//! | collision | 10⁶ per refused step | same | same | ours (see [`CostWeights`]) |
//!
//! # Behaviour on the shipped scenes (noise-free closed loops, reference settings)
//! - `di_boxes` from its start: reaches the goal without a collision, going over the
//!   central box (15–27 steps over seeds 0–7; a test checks seed 0).
//! - `car_two_routes` from its start (below the walls): stalls against the wall under
//!   the goal, a local minimum of the horizon cost; the paper reports MPPI's local
//!   minima too. Started under the 1 m gap, (3.1, −1.5, π/2), it threads the gap and
//!   reaches the goal in 13–22 steps over seeds 0–5; from (2, 1.5, 0) above the walls in
//!   14–31 steps (tests check both with seed 0).
//! - `push_table` from its start: goes round the stand on its +y side and reaches the
//!   goal in 44–58 steps over seeds 0–4, the face changing along the way (a test checks
//!   the first six pushes of seed 0).
//!
//! # Cost of one call
//! `cargo run --release -p aura-mppi --example per_call`: 200 calls from the scene's
//! start, reference settings, one iteration per call, on this project's 2-core
//! development VM (Intel Xeon) while other builds shared it (load average 2.5–4), two
//! runs:
//!
//! | scene (H, K) | 1 thread: min / median | 2 threads: min / median |
//! |---|---|---|
//! | `car_two_routes` (15, 512) | 6.6–8.3 / 11.7–14.4 ms | 4.8–5.2 / 8.5–11.3 ms |
//! | `di_boxes` (5, 512) | 1.0 / 1.3 ms | 0.6 / 1.2–1.4 ms |
//! | `push_table` (2, 2048; one run, load average 2.4) | 20.8 / 24.1 ms | 11.1 / 18.1 ms |
//!
//! The minimum is the nearest to an idle machine. Either way one iteration is about 1%
//! (pushing: 2%, two network passes per rollout step) of the 1 s control duration, so a deadline of Δt less a guard leaves room for tens
//! of iterations per cycle. Most of the car's time is the scene's edge check: 20 points
//! per step (collision step 0.05 s over 1 s), 153 600 per iteration.
//!
//! # Why written by hand
//! Searching crates.io (through the documentation index) for MPPI found `oxictl` (a
//! general real-time control framework with an `mpc::mppi` module) and the
//! `rust_robotics` family (`MppiController2D`, a planar point controller). Neither runs
//! over our [`aura_model::System`] trait and [`aura_model::Scene`] collision check,
//! neither batches rollouts over rayon with per-sample seeded streams (the project's
//! determinism rule), and each would bring a framework's dependencies for what is about
//! 500 lines here, docs included. The PyTorch and ROS implementations (pytorch-mppi, Nav2's MPPI
//! controller) are not Rust.

mod controller;
mod cost;
mod settings;

pub use controller::{seed_of, IterationStats, Mppi, MppiStep};
pub use cost::SceneCost;
pub use settings::{
    CostWeights, GoalShape, MppiSettings, SettingsError, MAX_CALL_STEPS, MAX_HORIZON, MAX_ITERATIONS, MAX_SAMPLES,
    MAX_SAMPLE_STEPS,
};

#[cfg(test)]
mod tests;
