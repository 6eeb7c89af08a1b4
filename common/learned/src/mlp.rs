//! A fully connected network with LeakyReLU between layers and a linear output, evaluated
//! on batches: one column per sample. Inputs and outputs are normalised inside the network
//! (per-component mean and standard deviation from the training data), so callers work in
//! physical units and the gradients they get are with respect to physical inputs.
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file format's tag (the first field of a weight file).
pub const FORMAT: &str = "aura-mlp-1";

#[derive(Debug, thiserror::Error)]
pub enum MlpError {
    #[error("{path}: {reason}")]
    File { path: String, reason: String },
    #[error("{0}")]
    Shape(String),
}

/// Per-component affine map to and from the network's normalised units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Normaliser {
    pub fn identity(n: usize) -> Self {
        Normaliser { mean: vec![0.0; n], std: vec![1.0; n] }
    }

    /// From the columns of `data` (one row per component); a constant component keeps
    /// std 1 so that it never divides by zero.
    pub fn fit(data: &DMatrix<f64>) -> Self {
        let n = data.ncols().max(1) as f64;
        let mean: Vec<f64> = data.row_iter().map(|r| r.sum() / n).collect();
        let std = data
            .row_iter()
            .zip(&mean)
            .map(|(r, m)| {
                let s = (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt();
                if s > 1e-12 {
                    s
                } else {
                    1.0
                }
            })
            .collect();
        Normaliser { mean, std }
    }
}

/// One affine layer: `weight` is outputs × inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub weight: DMatrix<f64>,
    pub bias: DVector<f64>,
}

/// The network.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<Layer>,
    /// LeakyReLU's slope for negative inputs (0.01 in the paper).
    pub negative_slope: f64,
    pub input: Normaliser,
    pub output: Normaliser,
}

/// What a forward pass keeps for the backward pass.
#[derive(Debug, Clone)]
pub struct Tape {
    /// The input of every layer (normalised units; the first is the normalised input).
    inputs: Vec<DMatrix<f64>>,
    /// Every layer's pre-activation.
    pre: Vec<DMatrix<f64>>,
}

/// Gradients of a scalar loss with respect to every layer's weight and bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients {
    pub layers: Vec<Layer>,
}

impl Gradients {
    pub fn zeros_like(m: &Mlp) -> Self {
        Gradients {
            layers: m
                .layers
                .iter()
                .map(|l| Layer {
                    weight: DMatrix::zeros(l.weight.nrows(), l.weight.ncols()),
                    bias: DVector::zeros(l.bias.len()),
                })
                .collect(),
        }
    }
}

impl Mlp {
    /// A network of the given layer widths (`sizes[0]` inputs, the last outputs), weights
    /// uniform in ±1/√fan-in from `seed`, identity normalisers.
    pub fn new(sizes: &[usize], negative_slope: f64, seed: u64) -> Result<Self, MlpError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(MlpError::Shape(format!("layer sizes must be at least two positive widths, got {sizes:?}")));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let layers = sizes
            .windows(2)
            .map(|w| {
                let bound = 1.0 / (w[0] as f64).sqrt();
                Layer {
                    weight: DMatrix::from_fn(w[1], w[0], |_, _| rng.random_range(-bound..bound)),
                    bias: DVector::from_fn(w[1], |_, _| rng.random_range(-bound..bound)),
                }
            })
            .collect();
        Ok(Mlp {
            layers,
            negative_slope,
            input: Normaliser::identity(sizes[0]),
            output: Normaliser::identity(sizes[sizes.len() - 1]),
        })
    }

    pub fn inputs(&self) -> usize {
        self.layers[0].weight.ncols()
    }

    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].weight.nrows()
    }

    /// The layer widths, input first.
    pub fn sizes(&self) -> Vec<usize> {
        std::iter::once(self.inputs()).chain(self.layers.iter().map(|l| l.weight.nrows())).collect()
    }

    pub fn parameter_count(&self) -> usize {
        self.layers.iter().map(|l| l.weight.len() + l.bias.len()).sum()
    }

    /// Outputs (physical units) of the inputs `x` (inputs × samples).
    pub fn forward(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        self.forward_tape(x).0
    }

    /// The outputs and the tape for [`Mlp::backward`].
    pub fn forward_tape(&self, x: &DMatrix<f64>) -> (DMatrix<f64>, Tape) {
        assert_eq!(x.nrows(), self.inputs(), "input rows");
        let mut a = x.clone();
        normalise(&mut a, &self.input);
        let mut tape =
            Tape { inputs: Vec::with_capacity(self.layers.len()), pre: Vec::with_capacity(self.layers.len()) };
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            let mut z = &l.weight * &a;
            for mut c in z.column_iter_mut() {
                c += &l.bias;
            }
            let next = if i < last { z.map(|v| if v > 0.0 { v } else { self.negative_slope * v }) } else { z.clone() };
            tape.inputs.push(a);
            tape.pre.push(z);
            a = next;
        }
        denormalise(&mut a, &self.output);
        (a, tape)
    }

    /// Back-propagates `dy` (∂loss/∂output per sample, physical units): returns ∂loss/∂input
    /// (physical units) and, when `grads` is given, adds the parameter gradients to it.
    pub fn backward(&self, tape: &Tape, dy: &DMatrix<f64>, mut grads: Option<&mut Gradients>) -> DMatrix<f64> {
        let mut d = dy.clone();
        for (mut row, s) in d.row_iter_mut().zip(&self.output.std) {
            row *= *s;
        }
        let last = self.layers.len() - 1;
        for i in (0..self.layers.len()).rev() {
            if i < last {
                // Through the activation: LeakyReLU's slope at the pre-activation.
                d.zip_apply(&tape.pre[i], |g, z| {
                    if z <= 0.0 {
                        *g *= self.negative_slope
                    }
                });
            }
            if let Some(g) = grads.as_deref_mut() {
                g.layers[i].weight += &d * tape.inputs[i].transpose();
                for c in d.column_iter() {
                    g.layers[i].bias += c;
                }
            }
            d = self.layers[i].weight.transpose() * &d;
        }
        for (mut row, s) in d.row_iter_mut().zip(&self.input.std) {
            row /= *s;
        }
        d
    }

    /// Writes the weight file (JSON).
    pub fn save(&self, path: &Path) -> Result<(), MlpError> {
        let text = serde_json::to_string_pretty(&MlpFile::from(self)).expect("a network always serialises") + "\n";
        std::fs::write(path, text)
            .map_err(|e| MlpError::File { path: path.display().to_string(), reason: e.to_string() })
    }

    /// Reads and checks a weight file: the format tag, every layer's shape against its
    /// neighbours, finite numbers, positive standard deviations.
    pub fn load(path: &Path) -> Result<Self, MlpError> {
        let fail = |reason: String| MlpError::File { path: path.display().to_string(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
        let file: MlpFile = serde_json::from_str(&text).map_err(|e| fail(format!("not a weight file: {e}")))?;
        file.into_mlp().map_err(fail)
    }
}

fn normalise(a: &mut DMatrix<f64>, n: &Normaliser) {
    for ((mut row, m), s) in a.row_iter_mut().zip(&n.mean).zip(&n.std) {
        row.apply(|v| *v = (*v - m) / s);
    }
}

fn denormalise(a: &mut DMatrix<f64>, n: &Normaliser) {
    for ((mut row, m), s) in a.row_iter_mut().zip(&n.mean).zip(&n.std) {
        row.apply(|v| *v = *v * s + m);
    }
}

/// The weight file: rows of every weight matrix, so that it reads like the maths.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MlpFile {
    format: String,
    sizes: Vec<usize>,
    negative_slope: f64,
    input: Normaliser,
    output: Normaliser,
    layers: Vec<LayerFile>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerFile {
    weight: Vec<Vec<f64>>,
    bias: Vec<f64>,
}

impl From<&Mlp> for MlpFile {
    fn from(m: &Mlp) -> Self {
        MlpFile {
            format: FORMAT.into(),
            sizes: m.sizes(),
            negative_slope: m.negative_slope,
            input: m.input.clone(),
            output: m.output.clone(),
            layers: m
                .layers
                .iter()
                .map(|l| LayerFile {
                    weight: l.weight.row_iter().map(|r| r.iter().copied().collect()).collect(),
                    bias: l.bias.iter().copied().collect(),
                })
                .collect(),
        }
    }
}

impl MlpFile {
    fn into_mlp(self) -> Result<Mlp, String> {
        if self.format != FORMAT {
            return Err(format!("field `format`: expected \"{FORMAT}\", got \"{}\"", self.format));
        }
        if self.sizes.len() < 2 || self.sizes.contains(&0) || self.layers.len() != self.sizes.len() - 1 {
            return Err(format!("field `sizes`: {:?} does not match {} layers", self.sizes, self.layers.len()));
        }
        if !self.negative_slope.is_finite() {
            return Err("field `negative_slope`: not a finite number".into());
        }
        let (n_in, n_out) = (self.sizes[0], self.sizes[self.sizes.len() - 1]);
        for (name, n, len) in [("input", &self.input, n_in), ("output", &self.output, n_out)] {
            if n.mean.len() != len || n.std.len() != len {
                return Err(format!("field `{name}`: mean and std need {len} values"));
            }
            if n.mean.iter().any(|v| !v.is_finite()) || n.std.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("field `{name}`: means must be finite and stds positive"));
            }
        }
        let mut layers = Vec::new();
        for (i, (l, w)) in self.layers.into_iter().zip(self.sizes.windows(2)).enumerate() {
            let (rows, cols) = (w[1], w[0]);
            if l.weight.len() != rows || l.weight.iter().any(|r| r.len() != cols) || l.bias.len() != rows {
                return Err(format!("field `layers[{i}]`: weight must be {rows} × {cols} and bias {rows} long"));
            }
            if l.weight.iter().flatten().chain(&l.bias).any(|v| !v.is_finite()) {
                return Err(format!("field `layers[{i}]`: a weight or bias is not a finite number"));
            }
            layers.push(Layer {
                weight: DMatrix::from_fn(rows, cols, |r, c| l.weight[r][c]),
                bias: DVector::from_vec(l.bias),
            });
        }
        Ok(Mlp { layers, negative_slope: self.negative_slope, input: self.input, output: self.output })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's pushing network, with non-trivial normalisers.
    fn network() -> Mlp {
        let mut m = Mlp::new(&[3, 32, 64, 64, 32, 32, 3], 0.01, 3).unwrap();
        m.input = Normaliser { mean: vec![0.4, 0.0, 0.06], std: vec![0.3, 0.2, 0.04] };
        m.output = Normaliser { mean: vec![0.01, -0.02, 0.0], std: vec![0.05, 0.03, 0.2] };
        m
    }

    fn inputs(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        DMatrix::from_fn(3, n, |r, _| match r {
            0 => [0.0, 0.25, 0.5, 0.75][rng.random_range(0..4)],
            1 => rng.random_range(-0.4..0.4),
            _ => rng.random_range(0.0..0.13),
        })
    }

    /// A scalar loss of the outputs with a non-uniform gradient: Σ cᵢⱼ yᵢⱼ².
    fn loss(y: &DMatrix<f64>) -> (f64, DMatrix<f64>) {
        let c = DMatrix::from_fn(y.nrows(), y.ncols(), |r, k| 1.0 + r as f64 + 0.1 * k as f64);
        (y.component_mul(y).component_mul(&c).sum(), 2.0 * y.component_mul(&c))
    }

    #[test]
    fn has_the_papers_shape() {
        let m = network();
        assert_eq!(m.sizes(), [3, 32, 64, 64, 32, 32, 3]);
        assert_eq!(m.parameter_count(), 9635);
        assert_eq!(m.forward(&inputs(7, 1)).shape(), (3, 7));
    }

    #[test]
    fn input_gradient_matches_finite_differences() {
        let m = network();
        let x = inputs(5, 2);
        let (y, tape) = m.forward_tape(&x);
        let dx = m.backward(&tape, &loss(&y).1, None);
        let h = 1e-6;
        for r in 0..3 {
            for k in 0..5 {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[(r, k)] += h;
                xm[(r, k)] -= h;
                let fd = (loss(&m.forward(&xp)).0 - loss(&m.forward(&xm)).0) / (2.0 * h);
                assert!((fd - dx[(r, k)]).abs() <= 1e-6 * (1.0 + fd.abs()), "x[{r},{k}]: fd {fd} vs {}", dx[(r, k)]);
            }
        }
    }

    #[test]
    fn parameter_gradients_match_finite_differences() {
        let m = network();
        let x = inputs(4, 3);
        let (y, tape) = m.forward_tape(&x);
        let mut g = Gradients::zeros_like(&m);
        m.backward(&tape, &loss(&y).1, Some(&mut g));
        let h = 1e-6;
        // A few entries of every layer's weight and bias.
        for (i, l) in m.layers.iter().enumerate() {
            for (r, c) in [(0, 0), (l.weight.nrows() - 1, l.weight.ncols() - 1), (l.weight.nrows() / 2, 1)] {
                let at = |delta: f64| {
                    let mut p = m.clone();
                    p.layers[i].weight[(r, c)] += delta;
                    loss(&p.forward(&x)).0
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                let an = g.layers[i].weight[(r, c)];
                assert!((fd - an).abs() <= 1e-5 * (1.0 + fd.abs()), "layer {i} w[{r},{c}]: fd {fd} vs {an}");
            }
            let at = |delta: f64| {
                let mut p = m.clone();
                p.layers[i].bias[0] += delta;
                loss(&p.forward(&x)).0
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!((fd - g.layers[i].bias[0]).abs() <= 1e-5 * (1.0 + fd.abs()), "layer {i} bias");
        }
    }

    #[test]
    fn a_batch_is_the_samples_one_by_one() {
        let m = network();
        let x = inputs(6, 4);
        let y = m.forward(&x);
        for k in 0..6 {
            let one = m.forward(&x.columns(k, 1).into_owned());
            assert!((one - y.columns(k, 1)).norm() < 1e-12);
        }
    }

    #[test]
    fn the_weight_file_round_trips_and_bad_files_are_refused() {
        let dir = std::env::temp_dir().join(format!("aura-mlp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("w.json");
        let m = network();
        m.save(&path).unwrap();
        assert_eq!(Mlp::load(&path).unwrap(), m);
        let text = std::fs::read_to_string(&path).unwrap();
        for (from, to, says) in [
            ("\"aura-mlp-1\"", "\"other\"", "field `format`"),
            ("\"sizes\": [\n    3,", "\"sizes\": [\n    4,", "field `input`"),
            ("\"negative_slope\": 0.01", "\"negative_slope\": 0.01, \"extra\": 1", "unknown field"),
        ] {
            std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
            let e = Mlp::load(&path).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("w.json"), "{e}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
