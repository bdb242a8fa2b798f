//! The size distribution inside one sieve class [a, b]: sieve data fix only the mass per
//! class, so the shape inside has to be assumed (docs/REFERENCE.md §3.5). Each shape gives the mass
//! fraction below d and, for sampling, the inverse CDF of the *number* distribution
//! n(d) ∝ p_m(d)/d³, since a generator draws particles, not mass.

use serde::{Deserialize, Serialize};

/// The assumed mass distribution inside a sieve class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "shape")]
pub enum Within {
    /// Passing linear in log d (straight lines on the usual sieve chart): p_m ∝ 1/d, n ∝ d⁻⁴.
    LogUniform,
    /// Fuller-shaped with exponent q: p_m ∝ d^(q−1), n ∝ d^(q−4).
    Fuller {
        /// The exponent q (0.5 for Fuller's parabola), 0 < q < 3.
        q: f64,
    },
    /// Passing linear in d: p_m constant, n ∝ d⁻³.
    Linear,
}

impl Within {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::LogUniform => "loguniform",
            Self::Fuller { .. } => "fuller",
            Self::Linear => "linear",
        }
    }

    /// Fraction of the class mass in [a, d], for a ≤ d ≤ b.
    pub fn mass_fraction_below(&self, a: f64, b: f64, d: f64) -> f64 {
        match *self {
            Self::LogUniform => libm::log(d / a) / libm::log(b / a),
            Self::Fuller { q } => (libm::pow(d, q) - libm::pow(a, q)) / (libm::pow(b, q) - libm::pow(a, q)),
            Self::Linear => (d - a) / (b - a),
        }
    }

    /// A diameter in [a, b] drawn from the number distribution by its inverse CDF at u ∈ (0, 1).
    pub fn sample(&self, a: f64, b: f64, u: f64) -> f64 {
        let d = match *self {
            Self::LogUniform => {
                let (ia, ib) = (1.0 / (a * a * a), 1.0 / (b * b * b));
                1.0 / libm::cbrt(ia + u * (ib - ia))
            }
            Self::Fuller { q } => {
                let e = q - 3.0;
                let (pa, pb) = (libm::pow(a, e), libm::pow(b, e));
                libm::pow(pa + u * (pb - pa), 1.0 / e)
            }
            Self::Linear => {
                let (ia, ib) = (1.0 / (a * a), 1.0 / (b * b));
                1.0 / (ia + u * (ib - ia)).sqrt()
            }
        };
        d.clamp(a, b)
    }

    /// The expected d³ of the number distribution on [a, b], mm³ (docs/REFERENCE.md §3.5).
    pub fn mean_d3(&self, a: f64, b: f64) -> f64 {
        match *self {
            Self::LogUniform => 3.0 * libm::log(b / a) / (1.0 / (a * a * a) - 1.0 / (b * b * b)),
            Self::Fuller { q } => {
                ((3.0 - q) / q) * (libm::pow(b, q) - libm::pow(a, q))
                    / (libm::pow(a, q - 3.0) - libm::pow(b, q - 3.0))
            }
            Self::Linear => 2.0 * (b - a) / (1.0 / (a * a) - 1.0 / (b * b)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    const SHAPES: [Within; 3] = [Within::LogUniform, Within::Fuller { q: 0.5 }, Within::Linear];

    #[test]
    fn mean_d3_of_a_factor_two_class_matches_reference() {
        // docs/REFERENCE.md §3.5: ⟨d³⟩ = 2.376 a³ (log-uniform), 2.515 a³ (Fuller ½), 2.667 a³ (linear).
        for (w, want) in SHAPES.iter().zip([2.376, 2.515, 2.667]) {
            let got = w.mean_d3(1.0, 2.0);
            assert!((got - want).abs() < 1e-3, "{}: {got}", w.name());
        }
    }

    #[test]
    fn sampled_diameters_have_the_closed_form_mean_d3_and_mass_curve() {
        // Monte Carlo against the closed forms: ⟨d³⟩ and the mass fraction below the mid-size.
        let (a, b) = (2.0, 4.0);
        for w in SHAPES {
            let mut rng = Stream::new(1, w.name());
            let n = 400_000;
            let d: Vec<f64> = (0..n).map(|_| w.sample(a, b, rng.uniform_open())).collect();
            assert!(d.iter().all(|&x| (a..=b).contains(&x)));
            let d3: Vec<f64> = d.iter().map(|x| x * x * x).collect();
            let mean = d3.iter().sum::<f64>() / n as f64;
            let want = w.mean_d3(a, b);
            assert!((mean / want - 1.0).abs() < 3e-3, "{}: ⟨d³⟩ {mean} vs {want}", w.name());
            let mid = 3.0;
            let below: f64 = d3.iter().zip(&d).filter(|(_, x)| **x <= mid).map(|(v, _)| v).sum();
            let frac = below / d3.iter().sum::<f64>();
            let want = w.mass_fraction_below(a, b, mid);
            assert!((frac - want).abs() < 3e-3, "{}: mass below {mid}: {frac} vs {want}", w.name());
        }
    }

    #[test]
    fn inverse_cdfs_hit_the_class_ends() {
        for w in SHAPES {
            assert!((w.sample(1.0, 2.0, 1e-15) - 1.0).abs() < 1e-9);
            assert!((w.sample(1.0, 2.0, 1.0 - 1e-15) - 2.0).abs() < 1e-9);
            assert!((w.mass_fraction_below(1.0, 2.0, 2.0) - 1.0).abs() < 1e-15);
            assert_eq!(w.mass_fraction_below(1.0, 2.0, 1.0), 0.0);
        }
    }
}
