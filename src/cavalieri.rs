//! The Cavalieri check for clones (reference.md §5): specimens packed from one aggregate set
//! into sections of equal area hold the same solid volume, so their fill heights agree when
//! the packing fraction does not depend on the shape. Two known sources of deviation are
//! reported beside the measured difference: the wall layer, ΔH/H ≈ (1 − k_w)(d_w/2)ΔP/A with
//! k_w = 0.88, and the statistics of the bulk fraction.

use serde::Serialize;

/// Packing fraction of the wall layer relative to the bulk, de Larrard's model (reference.md §5).
pub const K_WALL: f64 = 0.88;

/// Tolerance on the relative difference of fill heights.
pub const TOLERANCE: f64 = 0.01;

/// One specimen as the check reads it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Specimen {
    /// Content id.
    pub id: String,
    /// The aggregate it was packed from.
    #[serde(skip)]
    pub aggregate: String,
    /// `cube`, `box`, `cylinder` or `prism`.
    pub shape: String,
    /// Cross-section area, mm².
    pub area_mm2: f64,
    /// Section perimeter, mm.
    pub perimeter_mm: f64,
    /// Fill height, mm.
    pub fill_height_mm: f64,
    /// Core solid fraction.
    pub phi_bulk: f64,
    /// Relative standard error of the bulk-slab fraction (statistics).
    pub phi_slab_stat_rel: f64,
}

/// A specimen with its differences from the first one compared.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Compared {
    /// The specimen.
    #[serde(flatten)]
    pub specimen: Specimen,
    /// Height difference from the first specimen over its height.
    pub rel_height_diff: f64,
    /// Area difference from the first specimen over its area.
    pub rel_area_diff: f64,
    /// φ_bulk difference from the first specimen over its φ_bulk.
    pub rel_phi_bulk_diff: f64,
    /// The wall-layer model's prediction of `rel_height_diff`.
    pub wall_effect_rel: f64,
}

/// The result of the check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// True if every specimen comes from the same aggregate.
    pub same_aggregate: bool,
    /// The specimens, the first one the reference of the differences.
    pub specimens: Vec<Compared>,
    /// (largest − smallest fill height) / smallest.
    pub max_rel_height_diff: f64,
    /// The largest |difference| the wall-layer model predicts between any two.
    pub wall_effect_rel: f64,
    /// The statistical uncertainty of a height difference: √2 × the largest relative standard
    /// error of φ_slab.
    pub statistical_rel: f64,
    /// The effective wall-layer diameter used, mm (the aggregate's volume-weighted mean).
    pub d_wall_mm: f64,
    /// The tolerance, relative.
    pub tolerance: f64,
    /// Same aggregate and heights within the tolerance.
    pub pass: bool,
}

/// Compares specimens; `d_wall_mm` is the wall layer's effective diameter.
pub fn compare(specimens: Vec<Specimen>, d_wall_mm: f64) -> Comparison {
    let same_aggregate = specimens.windows(2).all(|w| w[0].aggregate == w[1].aggregate);
    let first = specimens.first().cloned();
    let specimens: Vec<Compared> = specimens
        .into_iter()
        .map(|s| {
            let f = first.as_ref().expect("a first specimen when there is any");
            Compared {
                rel_height_diff: s.fill_height_mm / f.fill_height_mm - 1.0,
                rel_area_diff: s.area_mm2 / f.area_mm2 - 1.0,
                rel_phi_bulk_diff: s.phi_bulk / f.phi_bulk - 1.0,
                wall_effect_rel: wall_effect(d_wall_mm, s.perimeter_mm - f.perimeter_mm, s.area_mm2),
                specimen: s,
            }
        })
        .collect();
    let h = specimens.iter().map(|s| s.specimen.fill_height_mm);
    let (lo, hi) = h.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let max_rel_height_diff = if specimens.is_empty() { 0.0 } else { hi / lo - 1.0 };
    let w = specimens.iter().map(|s| s.wall_effect_rel);
    let wall_effect_rel = w.clone().fold(f64::NEG_INFINITY, f64::max) - w.fold(f64::INFINITY, f64::min);
    let statistical_rel =
        2f64.sqrt() * specimens.iter().map(|s| s.specimen.phi_slab_stat_rel).fold(0.0, f64::max);
    Comparison {
        same_aggregate,
        pass: same_aggregate && specimens.len() >= 2 && max_rel_height_diff <= TOLERANCE,
        specimens,
        max_rel_height_diff,
        wall_effect_rel: if wall_effect_rel.is_finite() { wall_effect_rel } else { 0.0 },
        statistical_rel,
        d_wall_mm,
        tolerance: TOLERANCE,
    }
}

/// The wall-layer model: ΔH/H ≈ (1 − k_w)(d_w/2)ΔP/A.
pub fn wall_effect(d_wall_mm: f64, delta_perimeter_mm: f64, area_mm2: f64) -> f64 {
    (1.0 - K_WALL) * (d_wall_mm / 2.0) * delta_perimeter_mm / area_mm2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_model_reproduces_the_reference_table() {
        // reference.md §5, A = 150² mm²: circle −0.07/−0.15/−0.29 %, triangle +0.09/+0.18/+0.36 %
        // for d_w = 4/8/16 mm, against the square (P/√A = 4).
        let a: f64 = 150.0 * 150.0;
        let p = |ratio: f64| ratio * a.sqrt();
        for (d, circle, triangle) in [(4.0, -0.07, 0.09), (8.0, -0.15, 0.18), (16.0, -0.29, 0.36)] {
            let c = 100.0 * wall_effect(d, p(2.0 * std::f64::consts::PI.sqrt()) - p(4.0), a);
            let t = 100.0 * wall_effect(d, p(4.5590) - p(4.0), a);
            assert!((c - circle).abs() < 0.006 && (t - triangle).abs() < 0.006, "d_w {d}: {c} {t}");
        }
    }

    fn spec(id: &str, agg: &str, h: f64) -> Specimen {
        Specimen {
            id: id.into(),
            aggregate: agg.into(),
            shape: "cube".into(),
            area_mm2: 1e4,
            perimeter_mm: 400.0,
            fill_height_mm: h,
            phi_bulk: 0.65,
            phi_slab_stat_rel: 0.002,
        }
    }

    #[test]
    fn heights_within_one_percent_of_one_aggregate_pass_and_nothing_else_does() {
        let c = compare(vec![spec("a", "x", 100.0), spec("b", "x", 100.9)], 8.0);
        assert!(c.pass && c.same_aggregate && (c.max_rel_height_diff - 0.009).abs() < 1e-12);
        assert!((c.specimens[1].rel_height_diff - 0.009).abs() < 1e-12);
        assert!(!compare(vec![spec("a", "x", 100.0), spec("b", "x", 101.1)], 8.0).pass);
        let other = compare(vec![spec("a", "x", 100.0), spec("b", "y", 100.0)], 8.0);
        assert!(!other.pass && !other.same_aggregate);
        assert!((other.statistical_rel - 0.002 * 2f64.sqrt()).abs() < 1e-12);
    }
}
