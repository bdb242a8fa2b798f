//! Grading (sieve) curves: cumulative % passing by mass over sieve openings, the built-in
//! DIN 1045-2, Fuller/Andreasen and Funk–Dinger curves, user curves from TOML or CSV files, the
//! fineness modulus, and the shape of the size distribution inside a sieve class.

mod builtin;
mod file;
mod within;

pub use builtin::{BUILTIN_NAMES, STANDARD_SIEVES_MM, builtin, describe_builtin};
pub use file::parse as parse_file;
pub use within::Within;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// The sieves of the fineness modulus (Körnungsziffer k), mm.
pub const K_VALUE_SIEVES_MM: [f64; 9] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 31.5, 63.0];

/// A grading curve: `passing_pct[i]` % of the aggregate mass passes the sieve `sieves_mm[i]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradingCurve {
    /// Name (a built-in name, a `fuller:`/`funk-dinger:` spec, or the file's stem).
    pub name: String,
    /// Sieve openings, mm, strictly increasing.
    pub sieves_mm: Vec<f64>,
    /// Cumulative % passing by mass at each sieve, non-decreasing within 0–100, 100 at the last.
    pub passing_pct: Vec<f64>,
}

impl GradingCurve {
    /// A validated curve. Errors name the offending entry and what was expected.
    pub fn new(name: impl Into<String>, sieves_mm: Vec<f64>, passing_pct: Vec<f64>) -> Result<Self> {
        let name = name.into();
        if sieves_mm.len() != passing_pct.len() {
            return Err(Error::invalid(
                "passing_pct",
                format!("{} values", passing_pct.len()),
                format!("one value per sieve ({} sieves)", sieves_mm.len()),
            ));
        }
        if sieves_mm.len() < 2 {
            return Err(Error::invalid(
                "sieves_mm",
                format!("{} sieves", sieves_mm.len()),
                "at least 2 sieves",
            ));
        }
        for (i, &s) in sieves_mm.iter().enumerate() {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::invalid_at("sieves_mm", i, format!("{s} mm"), "a finite size > 0"));
            }
            if i > 0 && s <= sieves_mm[i - 1] {
                return Err(Error::invalid_at(
                    "sieves_mm",
                    i,
                    format!("{s} mm"),
                    format!("a size above the previous sieve {} mm (strictly increasing)", sieves_mm[i - 1]),
                ));
            }
        }
        for (i, &p) in passing_pct.iter().enumerate() {
            if !(p.is_finite() && (0.0..=100.0).contains(&p)) {
                return Err(Error::invalid_at("passing_pct", i, format!("{p} %"), "a value within 0–100 %"));
            }
            if i > 0 && p < passing_pct[i - 1] {
                return Err(Error::invalid_at(
                    "passing_pct",
                    i,
                    format!("{p} %"),
                    format!("at least the previous value {} % (non-decreasing)", passing_pct[i - 1]),
                ));
            }
        }
        let last = *passing_pct.last().unwrap_or(&0.0);
        if last != 100.0 {
            return Err(Error::invalid_at(
                "passing_pct",
                passing_pct.len() - 1,
                format!("{last} %"),
                "100 % at the last sieve",
            ));
        }
        Ok(Self { name, sieves_mm, passing_pct })
    }

    /// Resolves a curve from a built-in name (`B16`), a spec (`fuller:16:0.5`,
    /// `funk-dinger:0.063:16:0.37`) or a file path ending in `.toml` or `.csv`.
    pub fn resolve(spec: &str) -> Result<Self> {
        if spec.ends_with(".toml") || spec.ends_with(".csv") {
            return file::read(std::path::Path::new(spec));
        }
        builtin(spec)
    }

    /// The largest sieve (the maximum aggregate size D_max), mm.
    pub fn d_max_mm(&self) -> f64 {
        *self.sieves_mm.last().expect("validated: at least two sieves")
    }

    /// Percentage passing a sieve of `d_mm` on the curve, interpolating inside a class with the
    /// mass shape `within`. Below the first sieve the curve says nothing about the fines; the
    /// value of the first sieve is returned there.
    pub fn passing_at(&self, d_mm: f64, within: Within) -> f64 {
        let s = &self.sieves_mm;
        if d_mm <= s[0] {
            return self.passing_pct[0];
        }
        if d_mm >= self.d_max_mm() {
            return 100.0;
        }
        let j = s.partition_point(|&x| x < d_mm); // s[j-1] < d ≤ s[j]
        let (a, b) = (s[j - 1], s[j]);
        let (pa, pb) = (self.passing_pct[j - 1], self.passing_pct[j]);
        pa + (pb - pa) * within.mass_fraction_below(a, b, d_mm)
    }

    /// The fineness modulus (Körnungsziffer) k: the sum of the % retained on the sieves 0.25,
    /// 0.5, 1, 2, 4, 8, 16, 31.5 and 63 mm, over 100. Between the curve's sieves the passing is
    /// interpolated log-linearly.
    pub fn k_value(&self) -> f64 {
        K_VALUE_SIEVES_MM.iter().map(|&s| 100.0 - self.passing_at(s, Within::LogUniform)).sum::<f64>() / 100.0
    }

    /// The D-sum: the sum of the % passing on the k-value sieves.
    pub fn d_sum(&self) -> f64 {
        K_VALUE_SIEVES_MM.iter().map(|&s| self.passing_at(s, Within::LogUniform)).sum()
    }
}

#[cfg(test)]
mod tests;
