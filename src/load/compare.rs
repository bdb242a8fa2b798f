//! Clones compared on a load case: relative differences of peak stress and modulus.

use serde::Serialize;

/// One result in a comparison of clones on strength and stiffness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultRow {
    /// The result's id.
    pub id: String,
    /// Its specimen.
    pub specimen: String,
    /// The specimen's aggregate.
    pub aggregate: String,
    /// The specimen's shape.
    pub shape: String,
    /// The recipe key of its case.
    pub case_key: String,
    /// Peak stress, MPa.
    pub peak_stress_mpa: f64,
    /// Modulus, MPa.
    pub e_mpa: f64,
    /// Peak stress relative to the first result's, minus 1.
    pub rel_peak_diff: f64,
    /// Modulus relative to the first result's, minus 1.
    pub rel_e_diff: f64,
}

/// Clones compared on a load case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultComparison {
    /// Whether every specimen comes from one aggregate.
    pub same_aggregate: bool,
    /// Whether every result is of one case.
    pub same_case: bool,
    /// The results, the first the reference.
    pub results: Vec<ResultRow>,
    /// The largest |rel_peak_diff|.
    pub max_rel_peak_diff: f64,
    /// The largest |rel_e_diff|.
    pub max_rel_e_diff: f64,
}

/// Compares results (the first is the reference): relative differences of peak stress and E.
pub fn compare_results(mut rows: Vec<ResultRow>) -> ResultComparison {
    let (p0, e0) = rows.first().map_or((f64::NAN, f64::NAN), |r| (r.peak_stress_mpa, r.e_mpa));
    for r in &mut rows {
        r.rel_peak_diff = r.peak_stress_mpa / p0 - 1.0;
        r.rel_e_diff = r.e_mpa / e0 - 1.0;
    }
    let same = |f: fn(&ResultRow) -> &str| rows.iter().all(|r| f(r) == f(&rows[0]));
    ResultComparison {
        same_aggregate: same(|r| &r.aggregate),
        same_case: same(|r| &r.case_key),
        max_rel_peak_diff: rows.iter().map(|r| r.rel_peak_diff.abs()).fold(0.0, f64::max),
        max_rel_e_diff: rows.iter().map(|r| r.rel_e_diff.abs()).fold(0.0, f64::max),
        results: rows,
    }
}
