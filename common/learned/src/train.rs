//! Training the pushing network: Adam on minibatches of a seeded training split, the
//! paper's loss mean ‖Δp‖ + 0.2·|Δθ| (of the prediction's error), and the same error on a
//! held-out validation split, which picks the epoch whose weights are kept.
use crate::dataset::Dataset;
use crate::mlp::{Gradients, Mlp, Normaliser};
use nalgebra::DMatrix;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainSettings {
    pub sizes: Vec<usize>,
    pub negative_slope: f64,
    pub learning_rate: f64,
    pub epochs: usize,
    pub batch: usize,
    pub validation_fraction: f64,
    /// The weight of |Δθ| against ‖Δp‖ in the loss and the reported error.
    pub theta_weight: f64,
    pub seed: u64,
}

impl Default for TrainSettings {
    /// The paper's network and optimiser (Adam, 1e-3).
    fn default() -> Self {
        TrainSettings {
            sizes: vec![3, 32, 64, 64, 32, 32, 3],
            negative_slope: 0.01,
            learning_rate: 1e-3,
            epochs: 1500,
            batch: 32,
            validation_fraction: 0.2,
            theta_weight: 0.2,
            seed: 0,
        }
    }
}

/// What training measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    pub settings: TrainSettings,
    pub training_pushes: usize,
    pub validation_pushes: usize,
    /// The untrained network's validation error (the same seed's initial weights).
    pub initial_validation_error: f64,
    pub validation_error: f64,
    pub training_error: f64,
    /// The epoch whose weights were kept (lowest validation error).
    pub best_epoch: usize,
    /// Mean ‖(dx, dy)‖ of the validation pushes, and how many times the error it is.
    pub mean_displacement: f64,
    pub displacement_over_error: f64,
    /// Validation error after every epoch.
    pub curve: Vec<f64>,
}

/// Trains a network; `progress(epoch, validation_error)` after every epoch.
pub fn train(data: &Dataset, s: &TrainSettings, progress: &dyn Fn(usize, f64)) -> Result<(Mlp, TrainReport), String> {
    if s.batch == 0 || s.epochs == 0 || !(s.learning_rate > 0.0 && s.learning_rate.is_finite()) {
        return Err(format!("batch, epochs and learning rate must be positive, got {s:?}"));
    }
    if !(0.0..1.0).contains(&s.validation_fraction) || data.pushes.len() < 2 {
        return Err("training needs at least two pushes and a validation fraction in [0, 1)".into());
    }
    let (training, validation) = data.split(s.validation_fraction, s.seed);
    let (x, y) = (training.inputs(), training.outputs());
    let (vx, vy) = (validation.inputs(), validation.outputs());
    let mut net = Mlp::new(&s.sizes, s.negative_slope, s.seed).map_err(|e| e.to_string())?;
    if net.inputs() != 3 || net.outputs() != 3 {
        return Err(format!("a pushing network maps 3 inputs to 3 outputs, got sizes {:?}", s.sizes));
    }
    net.input = Normaliser::fit(&x);
    net.output = Normaliser::fit(&y);
    let initial = error(&net, &vx, &vy, s.theta_weight);
    let mut adam = Adam::new(&net, s.learning_rate);
    let mut order: Vec<usize> = (0..x.ncols()).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed.wrapping_add(1));
    let (mut best, mut best_epoch, mut curve) = (net.clone(), 0, Vec::with_capacity(s.epochs));
    let mut best_error = initial;
    for epoch in 1..=s.epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(s.batch) {
            let bx = DMatrix::from_fn(3, chunk.len(), |r, k| x[(r, chunk[k])]);
            let by = DMatrix::from_fn(3, chunk.len(), |r, k| y[(r, chunk[k])]);
            let (pred, tape) = net.forward_tape(&bx);
            let (_, dy) = loss(&pred, &by, s.theta_weight);
            let mut g = Gradients::zeros_like(&net);
            net.backward(&tape, &dy, Some(&mut g));
            adam.step(&mut net, &g);
        }
        let e = error(&net, &vx, &vy, s.theta_weight);
        curve.push(e);
        if e < best_error {
            (best, best_epoch, best_error) = (net.clone(), epoch, e);
        }
        progress(epoch, e);
    }
    let mean_displacement = validation.mean_displacement();
    let report = TrainReport {
        settings: s.clone(),
        training_pushes: training.pushes.len(),
        validation_pushes: validation.pushes.len(),
        initial_validation_error: initial,
        validation_error: best_error,
        training_error: error(&best, &x, &y, s.theta_weight),
        best_epoch,
        mean_displacement,
        displacement_over_error: mean_displacement / best_error,
        curve,
    };
    Ok((best, report))
}

/// Mean over samples of ‖Δp̂ − Δp‖ + w·|wrap(Δθ̂ − Δθ)|.
pub fn error(net: &Mlp, x: &DMatrix<f64>, y: &DMatrix<f64>, theta_weight: f64) -> f64 {
    loss(&net.forward(x), y, theta_weight).0
}

/// The loss and its gradient with respect to the prediction (already divided by n).
fn loss(pred: &DMatrix<f64>, truth: &DMatrix<f64>, w: f64) -> (f64, DMatrix<f64>) {
    let n = pred.ncols() as f64;
    let mut grad = DMatrix::zeros(3, pred.ncols());
    let mut total = 0.0;
    for k in 0..pred.ncols() {
        let (ex, ey) = (pred[(0, k)] - truth[(0, k)], pred[(1, k)] - truth[(1, k)]);
        let et = wrap(pred[(2, k)] - truth[(2, k)]);
        let d = ex.hypot(ey);
        total += d + w * et.abs();
        // ‖·‖ has no gradient at 0: any unit vector is a subgradient, zero is one too.
        if d > 1e-12 {
            grad[(0, k)] = ex / d / n;
            grad[(1, k)] = ey / d / n;
        }
        grad[(2, k)] = w * et.signum() / n;
    }
    (total / n, grad)
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

/// Adam over every weight and bias, in the network's own shapes.
struct Adam {
    lr: f64,
    t: i32,
    m: Gradients,
    v: Gradients,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPS: f64 = 1e-8;

    fn new(net: &Mlp, lr: f64) -> Self {
        Adam { lr, t: 0, m: Gradients::zeros_like(net), v: Gradients::zeros_like(net) }
    }

    fn step(&mut self, net: &mut Mlp, g: &Gradients) {
        self.t += 1;
        let (c1, c2) = (1.0 - Self::BETA1.powi(self.t), 1.0 - Self::BETA2.powi(self.t));
        for (((layer, g), m), v) in net.layers.iter_mut().zip(&g.layers).zip(&mut self.m.layers).zip(&mut self.v.layers)
        {
            let pairs = [
                (layer.weight.as_mut_slice(), g.weight.as_slice(), m.weight.as_mut_slice(), v.weight.as_mut_slice()),
                (layer.bias.as_mut_slice(), g.bias.as_slice(), m.bias.as_mut_slice(), v.bias.as_mut_slice()),
            ];
            for (p, g, m, v) in pairs {
                for i in 0..p.len() {
                    m[i] = Self::BETA1 * m[i] + (1.0 - Self::BETA1) * g[i];
                    v[i] = Self::BETA2 * v[i] + (1.0 - Self::BETA2) * g[i] * g[i];
                    p[i] -= self.lr * (m[i] / c1) / ((v[i] / c2).sqrt() + Self::EPS);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Push, FACES};
    use rand::Rng;

    /// Pushes of a smooth made-up law (not physics: a check that training learns a map).
    fn synthetic(n: usize, seed: u64) -> Dataset {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pushes = (0..n)
            .map(|_| {
                let face = FACES[rng.random_range(0..4)];
                let side: f64 = rng.random_range(-0.4..0.4);
                let distance: f64 = rng.random_range(0.0..0.13);
                let a = std::f64::consts::TAU * face + std::f64::consts::PI;
                let reach = distance * (1.0 - 0.8 * side * side);
                Push { face, side, distance, dx: reach * a.cos(), dy: reach * a.sin(), dtheta: -2.0 * side * distance }
            })
            .collect();
        Dataset { pushes }
    }

    #[test]
    fn training_learns_a_smooth_push_law_well_below_the_displacement() {
        let s = TrainSettings { epochs: 150, ..TrainSettings::default() };
        let (net, r) = train(&synthetic(600, 1), &s, &|_, _| ()).unwrap();
        assert!(r.validation_error < 0.25 * r.initial_validation_error, "{r:?}");
        assert!(r.displacement_over_error > 5.0, "mean displacement / error = {}", r.displacement_over_error);
        assert_eq!(r.curve.len(), 150);
        // The kept weights are the best epoch's.
        assert_eq!(r.validation_error, r.curve[r.best_epoch - 1]);
        assert_eq!(net.sizes(), s.sizes);
    }

    #[test]
    fn training_is_deterministic_for_a_seed() {
        let s = TrainSettings { epochs: 5, ..TrainSettings::default() };
        let d = synthetic(100, 2);
        let (a, ra) = train(&d, &s, &|_, _| ()).unwrap();
        let (b, rb) = train(&d, &s, &|_, _| ()).unwrap();
        assert_eq!((a, ra.curve), (b, rb.curve));
    }

    #[test]
    fn the_loss_gradient_matches_finite_differences() {
        let pred = DMatrix::from_column_slice(3, 2, &[0.1, -0.2, 0.3, 0.05, 0.02, -3.0]);
        let truth = DMatrix::from_column_slice(3, 2, &[0.0, 0.1, 0.1, 0.01, 0.0, 3.0]);
        let (_, g) = loss(&pred, &truth, 0.2);
        for i in 0..6 {
            let (mut p, mut m) = (pred.clone(), pred.clone());
            p[i] += 1e-7;
            m[i] -= 1e-7;
            let fd = (loss(&p, &truth, 0.2).0 - loss(&m, &truth, 0.2).0) / 2e-7;
            assert!((fd - g[i]).abs() < 1e-6, "{i}: {fd} vs {}", g[i]);
        }
        // The angle error wraps: −3 against 3 is 0.28 apart, not 6.
        assert!((wrap(-3.0 - 3.0) - (std::f64::consts::TAU - 6.0)).abs() < 1e-12);
    }
}
