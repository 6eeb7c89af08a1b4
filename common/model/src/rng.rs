//! Seeded, reproducible randomness.
//!
//! Every random stream in the project is a ChaCha8 generator derived from a user seed and a
//! stream number, so that results do not depend on thread count or scheduling: a planner
//! iteration, an optimiser sample or a simulator step each draw from their own stream.
use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as Rng;

/// The generator for `stream` under `seed`.
pub fn stream(seed: u64, stream: u64) -> Rng {
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
