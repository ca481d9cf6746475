//! Seeded Gaussian measurement noise.
//!
//! The generator is ChaCha8 (portable, specified bit for bit), and its whole state is the seed
//! plus a word position, so an FMU state can store it explicitly and a restored state draws the
//! same samples.

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianNoise {
    seed: u64,
    /// Words of the ChaCha8 stream consumed so far.
    word_pos: u128,
}

impl GaussianNoise {
    pub fn new(seed: u64) -> Self {
        GaussianNoise { seed, word_pos: 0 }
    }

    /// Fills `out` with independent N(0, std²) samples (no draw at all when std is 0, so a
    /// noise-free run does not advance the stream).
    pub fn sample_into(&mut self, std: f64, out: &mut [f64]) {
        if std == 0.0 {
            out.fill(0.0);
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_word_pos(self.word_pos);
        for v in out.iter_mut() {
            let z: f64 = StandardNormal.sample(&mut rng);
            *v = std * z;
        }
        self.word_pos = rng.get_word_pos();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_samples_and_resumable() {
        let mut a = GaussianNoise::new(7);
        let mut b = GaussianNoise::new(7);
        let (mut x, mut y) = ([0.0; 3], [0.0; 3]);
        a.sample_into(1.0, &mut x);
        let saved = a.clone();
        a.sample_into(1.0, &mut x);
        b.sample_into(1.0, &mut y);
        b.sample_into(1.0, &mut y);
        assert_eq!(x, y);
        let mut c = saved;
        c.sample_into(1.0, &mut y);
        assert_eq!(x, y);
    }

    #[test]
    fn standard_deviation_is_right() {
        let mut n = GaussianNoise::new(1);
        let mut buf = [0.0; 20000];
        n.sample_into(0.5, &mut buf);
        let var = buf.iter().map(|v| v * v).sum::<f64>() / buf.len() as f64;
        assert!((var.sqrt() - 0.5).abs() < 0.01, "{}", var.sqrt());
    }
}
