//! The batch of states around the prediction where the plant may end up.
use aura_model::State;
use aura_model::{rng, System};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Samples are drawn in fixed-size chunks, each from its own random stream, so the batch
/// depends on the seed only, never on how many threads draw it.
const SAMPLE_CHUNK: usize = 1024;

/// `b` states: row 0 is `predicted` itself, the others add N(0, σᵢ²) to each component.
pub(crate) fn sample_around<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    predicted: &State<NX>,
    sigma: &State<NX>,
    b: usize,
    seed: u64,
) -> Vec<State<NX>> {
    let mut out = vec![*predicted; b];
    out.par_chunks_mut(SAMPLE_CHUNK).enumerate().for_each(|(k, chunk)| {
        let mut r = rng::stream(seed, k as u64);
        for (i, s) in chunk.iter_mut().enumerate() {
            if k == 0 && i == 0 {
                continue; // the prediction itself
            }
            let noise = State::<NX>::from_fn(|_, _| StandardNormal.sample(&mut r));
            *s = system.normalize(predicted + sigma.component_mul(&noise));
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::DoubleIntegrator;

    fn di() -> DoubleIntegrator {
        DoubleIntegrator {
            velocity: [-0.5, 0.5],
            acceleration: [-0.2, 0.2],
            position_weight: 1.0,
            velocity_weight: 1.0,
        }
    }

    #[test]
    fn row_zero_is_the_prediction_and_spread_follows_sigma() {
        let p = State::<6>::from_column_slice(&[1.0, 2.0, 0.5, 0.1, 0.0, -0.1]);
        let sigma = State::<6>::from_column_slice(&[0.0, 0.0, 0.0, 0.01, 0.02, 0.0]);
        let s = sample_around(&di(), &p, &sigma, 3000, 5);
        assert_eq!(s[0], p);
        for x in &s {
            assert_eq!(x.fixed_rows::<3>(0), p.fixed_rows::<3>(0));
            assert_eq!(x[5], p[5]);
        }
        let sd = |i: usize| {
            let m = s.iter().map(|x| x[i]).sum::<f64>() / s.len() as f64;
            (s.iter().map(|x| (x[i] - m).powi(2)).sum::<f64>() / s.len() as f64).sqrt()
        };
        assert!((sd(3) - 0.01).abs() < 0.001, "{}", sd(3));
        assert!((sd(4) - 0.02).abs() < 0.002, "{}", sd(4));
    }

    #[test]
    fn same_seed_same_batch_whatever_the_thread_count() {
        let p = State::<6>::zeros();
        let sigma = State::<6>::repeat(0.1);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let a = one.install(|| sample_around(&di(), &p, &sigma, 2500, 9));
        let b = sample_around(&di(), &p, &sigma, 2500, 9);
        assert_eq!(a, b);
        assert_ne!(a, sample_around(&di(), &p, &sigma, 2500, 10));
    }
}
