//! Built-in curves: DIN 1045-2 (Anhang L) A/B/C 8, 16, 32 (docs/REFERENCE.md §3.2), Fuller/Andreasen
//! `fuller:DMAX[:Q]` and Funk–Dinger `funk-dinger:DMIN:DMAX:Q`. The continuous curves are
//! tabulated at the standard test sieves (EN 933-2) below D_max, plus D_max itself.

use super::GradingCurve;
use crate::{Error, Result};

/// The standard test sieves for concrete aggregate (EN 933-2 / ISO 3310), mm.
pub const STANDARD_SIEVES_MM: [f64; 11] = [0.063, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 31.5, 63.0];

/// The sieves of the DIN curves, mm ("32" is the 31.5 mm sieve).
const DIN_SIEVES_MM: [f64; 8] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 31.5];

/// DIN 1045-2 curves: name, number of sieves used, % passing (docs/REFERENCE.md §3.2).
const DIN: [(&str, usize, [f64; 8]); 9] = [
    ("A8", 6, [5.0, 14.0, 21.0, 36.0, 61.0, 100.0, 0.0, 0.0]),
    ("B8", 6, [11.0, 26.0, 42.0, 57.0, 74.0, 100.0, 0.0, 0.0]),
    ("C8", 6, [21.0, 39.0, 57.0, 71.0, 85.0, 100.0, 0.0, 0.0]),
    ("A16", 7, [3.0, 8.0, 12.0, 21.0, 36.0, 60.0, 100.0, 0.0]),
    ("B16", 7, [8.0, 20.0, 32.0, 42.0, 56.0, 76.0, 100.0, 0.0]),
    ("C16", 7, [18.0, 34.0, 49.0, 62.0, 74.0, 88.0, 100.0, 0.0]),
    ("A32", 8, [2.0, 5.0, 8.0, 14.0, 23.0, 38.0, 62.0, 100.0]),
    ("B32", 8, [8.0, 18.0, 28.0, 37.0, 47.0, 62.0, 80.0, 100.0]),
    ("C32", 8, [15.0, 29.0, 42.0, 53.0, 65.0, 77.0, 89.0, 100.0]),
];

/// The built-in names and spec forms, for listings.
pub const BUILTIN_NAMES: [&str; 11] = [
    "A8",
    "B8",
    "C8",
    "A16",
    "B16",
    "C16",
    "A32",
    "B32",
    "C32",
    "fuller:DMAX[:Q]",
    "funk-dinger:DMIN:DMAX:Q",
];

/// A one-line description of a built-in curve.
pub fn describe_builtin(name: &str) -> String {
    match name.chars().next() {
        Some('A') => format!("DIN 1045-2 {name}: coarse limit curve"),
        Some('B') => format!("DIN 1045-2 {name}: middle curve"),
        Some('C') => format!("DIN 1045-2 {name}: fine limit curve"),
        _ if name.starts_with("fuller") => "Fuller/Andreasen: P = 100 (d/DMAX)^Q, Q = 0.5 by default".into(),
        _ => "Funk–Dinger: P = 100 (d^Q − DMIN^Q)/(DMAX^Q − DMIN^Q)".into(),
    }
}

fn unknown(spec: &str) -> Error {
    Error::invalid(
        "grading",
        spec,
        "A8, B8, C8, A16, B16, C16, A32, B32, C32, fuller:DMAX[:Q], funk-dinger:DMIN:DMAX:Q or a .toml/.csv file",
    )
}

/// Parses the numeric fields of a spec.
fn numbers(spec: &str, fields: &[&str]) -> Result<Vec<f64>> {
    fields
        .iter()
        .map(|f| {
            f.trim()
                .parse::<f64>()
                .map_err(|_| Error::invalid("grading", spec, format!("a number, not `{f}`")))
        })
        .collect()
}

/// A curve `P(d)` tabulated at the standard sieves inside (d_lo, d_max) plus d_max.
fn tabulate(
    name: &str,
    d_lo: f64,
    d_max: f64,
    first: Option<f64>,
    p: impl Fn(f64) -> f64,
) -> Result<GradingCurve> {
    let mut sieves: Vec<f64> = first.into_iter().collect();
    sieves.extend(STANDARD_SIEVES_MM.iter().copied().filter(|&s| s > d_lo && s < d_max));
    sieves.push(d_max);
    let passing = sieves.iter().map(|&s| if s == d_max { 100.0 } else { p(s) }).collect();
    GradingCurve::new(name, sieves, passing)
}

/// The built-in curve `spec`.
pub fn builtin(spec: &str) -> Result<GradingCurve> {
    if let Some((name, n, p)) = DIN.iter().find(|(name, ..)| *name == spec) {
        return GradingCurve::new(*name, DIN_SIEVES_MM[..*n].to_vec(), p[..*n].to_vec());
    }
    let parts: Vec<&str> = spec.split(':').collect();
    match parts[0] {
        "fuller" if (2..=3).contains(&parts.len()) => {
            let v = numbers(spec, &parts[1..])?;
            let (d_max, q) = (v[0], v.get(1).copied().unwrap_or(0.5));
            if !(d_max.is_finite() && d_max > STANDARD_SIEVES_MM[0]) {
                return Err(Error::invalid("grading", spec, "DMAX above 0.063 mm"));
            }
            if !(q.is_finite() && q > 0.0 && q < 3.0) {
                return Err(Error::invalid("grading", spec, "an exponent Q with 0 < Q < 3"));
            }
            tabulate(spec, 0.0, d_max, None, |d| 100.0 * libm::pow(d / d_max, q))
        }
        "funk-dinger" if parts.len() == 4 => {
            let v = numbers(spec, &parts[1..])?;
            let (d_min, d_max, q) = (v[0], v[1], v[2]);
            if !(d_min.is_finite() && d_min > 0.0 && d_max.is_finite() && d_max > d_min) {
                return Err(Error::invalid("grading", spec, "0 < DMIN < DMAX"));
            }
            if !(q.is_finite() && q > 0.0 && q < 3.0) {
                return Err(Error::invalid("grading", spec, "an exponent Q with 0 < Q < 3"));
            }
            let (lo, hi) = (libm::pow(d_min, q), libm::pow(d_max, q));
            tabulate(spec, d_min, d_max, Some(d_min), |d| 100.0 * (libm::pow(d, q) - lo) / (hi - lo))
        }
        _ => Err(unknown(spec)),
    }
}
