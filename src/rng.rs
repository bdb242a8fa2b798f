//! The one random source: ChaCha20, seeded per named stream (docs/ARCHITECTURE.md, "Determinism").
//!
//! A stream's 256-bit key is SHA-256 of `"vspec/rng/v1\0"`, the seed (u64, little-endian) and the
//! stream's name, so streams such as `"grading"` and `"perturb"` are independent for one seed, and
//! the numbers depend on nothing but (seed, name): no clock, no thread, no platform.

use rand_chacha::ChaCha20Rng;
use rand_core::{Rng, SeedableRng};
use sha2::{Digest, Sha256};

/// A named, seeded stream of random numbers.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Stream(ChaCha20Rng);

impl Stream {
    /// The stream `name` of `seed`.
    pub fn new(seed: u64, name: &str) -> Self {
        let mut h = Sha256::new();
        h.update(b"vspec/rng/v1\0");
        h.update(seed.to_le_bytes());
        h.update(name.as_bytes());
        let key: [u8; 32] = h.finalize().into();
        Self(ChaCha20Rng::from_seed(key))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// A uniform number in the open interval (0, 1), with 53 random bits.
    pub fn uniform_open(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform number in [−1, 1).
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform_open() - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_depend_on_seed_and_name_only() {
        let a: Vec<u64> = (0..4)
            .map({
                let mut s = Stream::new(42, "grading");
                move |_| s.next_u64()
            })
            .collect();
        let mut again = Stream::new(42, "grading");
        assert!(a.iter().all(|&x| x == again.next_u64()));
        assert_ne!(Stream::new(43, "grading").next_u64(), a[0]);
        assert_ne!(Stream::new(42, "insertion").next_u64(), a[0]);
    }

    #[test]
    fn uniform_numbers_are_inside_the_open_interval_with_the_right_moments() {
        let mut s = Stream::new(7, "test");
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let u = s.uniform_open();
            assert!(u > 0.0 && u < 1.0);
            sum += u;
            sum2 += u * u;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Mean 1/2 with standard error √(1/12n) ≈ 6.5e-4; variance 1/12.
        assert!((mean - 0.5).abs() < 4.0 * (1.0 / (12.0 * n as f64)).sqrt(), "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 2e-3, "variance {var}");
    }
}
