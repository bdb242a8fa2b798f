//! The Cavalieri check for clones (docs/REFERENCE.md §5): specimens packed from one aggregate set
//! into sections of equal area hold the same solid volume, so their fill heights agree when
//! the packing fraction does not depend on the shape. Two known sources of deviation are
//! reported beside the measured difference: the wall layer, ΔH/H ≈ (1 − k_w)(d_w/2)ΔP/A with
//! k_w = 0.88, and the statistics of the packing. Given replicates (several specimens of one
//! shape, packed with different seeds), the statistics come from their spread, and the
//! shapes' mean heights separate the systematic (wall) part from the random one.

use serde::Serialize;

/// Packing fraction of the wall layer relative to the bulk, de Larrard's model (docs/REFERENCE.md §5).
pub const K_WALL: f64 = 0.88;

/// Tolerance on |H − H_ref|/H_ref, the fill height of each specimen against the reference's
/// (docs/REFERENCE.md §5: |H_shape − H_cube|/H_cube ≤ 1 %).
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
    /// The core margin m, mm: the top m of the pack is converted into height with φ_slab.
    pub core_margin_mm: f64,
}

impl Specimen {
    /// The statistical error of the fill height from one specimen: φ_slab's standard error
    /// propagated to H = z_c + V_above/(A φ_slab), where only the top m (z_c = H − m) is
    /// converted with φ_slab, so δH/H = (m/H)·δφ/φ. Checked against replicates
    /// (docs/PACKING.md, "Clones over six seeds").
    pub fn height_stat_rel(&self) -> f64 {
        self.phi_slab_stat_rel * self.core_margin_mm / self.fill_height_mm
    }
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
    /// The statistical error of this specimen's height from itself, relative
    /// ([`Specimen::height_stat_rel`]).
    pub height_stat_rel: f64,
}

/// The specimens of one section (same shape, area and perimeter): their mean height and spread.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeGroup {
    /// `cube`, `box`, `cylinder` or `prism`.
    pub shape: String,
    /// Section perimeter, mm.
    pub perimeter_mm: f64,
    /// Section area, mm².
    pub area_mm2: f64,
    /// How many specimens.
    pub count: usize,
    /// Mean fill height, mm.
    pub fill_height_mm: f64,
    /// Sample standard deviation of the heights over their mean (0 for one specimen).
    pub sd_rel: f64,
    /// Standard error of the mean over the mean: `sd_rel`/√count.
    pub se_rel: f64,
    /// Mean height over the first group's mean, minus 1.
    pub rel_height_diff: f64,
    /// The standard error of `rel_height_diff`, from both groups' spreads (0 without replicates).
    pub rel_height_diff_se: f64,
    /// The wall-layer model's prediction of `rel_height_diff`.
    pub wall_effect_rel: f64,
}

/// The result of the check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// True if every specimen comes from the same aggregate.
    pub same_aggregate: bool,
    /// The specimens, the first one the reference of the differences (`vspec clones` lists
    /// the cube first, so the differences are docs/REFERENCE.md §5's H_shape/H_cube − 1).
    pub specimens: Vec<Compared>,
    /// The id of the reference specimen (the first).
    pub reference: String,
    /// The largest |H/H_ref − 1| over the specimens: what the tolerance applies to.
    pub max_rel_height_diff: f64,
    /// (largest − smallest fill height) / smallest, between any two specimens (for a cylinder
    /// and a triangular prism about the sum of their differences from the cube).
    pub rel_height_range: f64,
    /// The largest |H/H_ref − 1| the wall-layer model predicts over the specimens.
    pub wall_effect_rel: f64,
    /// The specimens grouped by aggregate and section, in order of first appearance.
    pub shapes: Vec<ShapeGroup>,
    /// The largest |mean/mean_ref − 1| of a section's mean height against the first section's:
    /// the systematic difference between shapes once replicates average the statistics out
    /// (equal to `max_rel_height_diff` with one specimen per shape).
    pub systematic_rel: f64,
    /// The statistical uncertainty (one standard deviation) of one specimen's height difference
    /// from another's: with replicates of every section √2 × the pooled relative standard
    /// deviation of their heights (`statistical_basis` = `replicates`); otherwise √2 × the
    /// largest [`Specimen::height_stat_rel`], φ_slab's standard error between four sub-slabs
    /// propagated to the height (`sub-slabs`; docs/PACKING.md, "Clones over six seeds", compares
    /// it with replicates).
    pub statistical_rel: f64,
    /// `replicates` or `sub-slabs`, see `statistical_rel`.
    pub statistical_basis: &'static str,
    /// The effective wall-layer diameter used, mm (the aggregate's volume-weighted mean).
    pub d_wall_mm: f64,
    /// The wall layer measured: the coefficient c of ΔH/H = c·ΔP/A fitted (least squares
    /// through the origin) to the sections' mean heights against the first section's, mm;
    /// `null` when no section differs in perimeter. The model's is (1 − k_w)·d_w/2.
    pub wall_coefficient_mm: Option<f64>,
    /// The wall-layer model's coefficient (1 − k_w)·d_w/2, mm.
    pub wall_coefficient_model_mm: f64,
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
                height_stat_rel: s.height_stat_rel(),
                specimen: s,
            }
        })
        .collect();
    let max_rel_height_diff = max_abs(specimens.iter().map(|s| s.rel_height_diff));
    let rel_height_range = rel_range(specimens.iter().map(|s| s.specimen.fill_height_mm));
    let wall_effect_rel = max_abs(specimens.iter().map(|s| s.wall_effect_rel));
    let shapes = groups(&specimens);
    let wall_coefficient_mm = shapes.first().and_then(|g0| {
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for g in &shapes[1..] {
            let x = (g.perimeter_mm - g0.perimeter_mm) / g.area_mm2;
            sxy += x * g.rel_height_diff;
            sxx += x * x;
        }
        (sxx > 0.0).then(|| sxy / sxx)
    });
    let systematic_rel = max_abs(shapes.iter().map(|g| g.rel_height_diff));
    let replicated = !shapes.is_empty() && shapes.iter().all(|g| g.count >= 2);
    let (statistical_rel, statistical_basis) = if replicated {
        // Pooled variance: Σ (n_g − 1) s_g² / Σ (n_g − 1).
        let (ss, dof) = shapes.iter().fold((0.0, 0.0), |(ss, dof), g| {
            (ss + (g.count - 1) as f64 * g.sd_rel * g.sd_rel, dof + (g.count - 1) as f64)
        });
        (2f64.sqrt() * (ss / dof).sqrt(), "replicates")
    } else {
        (2f64.sqrt() * specimens.iter().map(|s| s.height_stat_rel).fold(0.0, f64::max), "sub-slabs")
    };
    Comparison {
        same_aggregate,
        shapes,
        systematic_rel,
        statistical_basis,
        pass: same_aggregate && specimens.len() >= 2 && max_rel_height_diff <= TOLERANCE,
        reference: specimens.first().map(|s| s.specimen.id.clone()).unwrap_or_default(),
        specimens,
        max_rel_height_diff,
        rel_height_range,
        wall_effect_rel,
        statistical_rel,
        d_wall_mm,
        wall_coefficient_mm,
        wall_coefficient_model_mm: (1.0 - K_WALL) * d_wall_mm / 2.0,
        tolerance: TOLERANCE,
    }
}

/// The largest absolute value; 0 for none.
fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |m, v| m.max(v.abs()))
}

/// (largest − smallest) / smallest of positive heights; 0 for none.
fn rel_range(heights: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = heights.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo.is_finite() { hi / lo - 1.0 } else { 0.0 }
}

/// Groups the specimens by aggregate and section (shape and perimeter), in order of first
/// appearance.
fn groups(specimens: &[Compared]) -> Vec<ShapeGroup> {
    let mut members: Vec<(&Compared, Vec<f64>)> = Vec::new();
    for c in specimens {
        let s = &c.specimen;
        let same = |g: &Specimen| {
            g.aggregate == s.aggregate
                && g.shape == s.shape
                && (g.perimeter_mm - s.perimeter_mm).abs() <= 1e-9 * s.perimeter_mm
        };
        match members.iter_mut().find(|(g, _)| same(&g.specimen)) {
            Some((_, h)) => h.push(s.fill_height_mm),
            None => members.push((c, vec![s.fill_height_mm])),
        }
    }
    let stats: Vec<(f64, f64)> = members
        .iter()
        .map(|(_, h)| {
            let n = h.len() as f64;
            let mean = h.iter().sum::<f64>() / n;
            let var =
                if h.len() > 1 { h.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
            (mean, var.sqrt() / mean)
        })
        .collect();
    let Some(&(m0, sd0)) = stats.first() else { return Vec::new() };
    let n0 = members[0].1.len() as f64;
    members
        .iter()
        .zip(&stats)
        .enumerate()
        .map(|(k, ((c, h), &(mean, sd)))| {
            let s = &c.specimen;
            let n = h.len() as f64;
            let se = sd / n.sqrt();
            ShapeGroup {
                shape: s.shape.clone(),
                perimeter_mm: s.perimeter_mm,
                area_mm2: s.area_mm2,
                count: h.len(),
                fill_height_mm: mean,
                sd_rel: sd,
                se_rel: se,
                rel_height_diff: mean / m0 - 1.0,
                rel_height_diff_se: if k == 0 { 0.0 } else { (se * se + sd0 * sd0 / n0).sqrt() },
                // The section's model value is its specimens' (all against the first id).
                wall_effect_rel: c.wall_effect_rel,
            }
        })
        .collect()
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
        // docs/REFERENCE.md §5, A = 150² mm²: circle −0.07/−0.15/−0.29 %, triangle +0.09/+0.18/+0.36 %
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
            core_margin_mm: 25.0,
        }
    }

    #[test]
    fn heights_within_one_percent_of_one_aggregate_pass_and_nothing_else_does() {
        let c = compare(vec![spec("a", "x", 100.0), spec("b", "x", 100.9)], 8.0);
        assert!(c.pass && c.same_aggregate && (c.max_rel_height_diff - 0.009).abs() < 1e-12);
        assert!((c.specimens[1].rel_height_diff - 0.009).abs() < 1e-12);
        assert!(!compare(vec![spec("a", "x", 100.0), spec("b", "x", 101.1)], 8.0).pass);
        // docs/REFERENCE.md §5's tolerance is on each height against the reference (the first): a
        // cylinder 0.6 % below and a prism 0.7 % above the cube pass, though they differ by 1.3 %.
        let c = compare(vec![spec("a", "x", 100.0), spec("b", "x", 99.4), spec("c", "x", 100.7)], 8.0);
        assert!(c.pass && c.reference == "a" && (c.max_rel_height_diff - 0.007).abs() < 1e-12);
        assert!((c.rel_height_range - (100.7 / 99.4 - 1.0)).abs() < 1e-12);
        assert!(!compare(vec![spec("a", "x", 100.0), spec("b", "x", 98.9), spec("c", "x", 100.5)], 8.0).pass);
        let other = compare(vec![spec("a", "x", 100.0), spec("b", "y", 100.0)], 8.0);
        assert!(!other.pass && !other.same_aggregate);
        // φ_slab's error 0.2 % propagated: the top m = 25 mm of H = 100 mm is converted with it.
        assert!((other.statistical_rel - 0.002 * 0.25 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(other.statistical_basis, "sub-slabs");
    }

    #[test]
    fn replicates_give_each_section_its_mean_and_spread_and_the_statistics() {
        let cyl = |id: &str, h: f64| Specimen {
            shape: "cylinder".into(),
            perimeter_mm: 354.49,
            ..spec(id, "x", h)
        };
        // Cube heights 99, 100, 101 (mean 100, sd 1 %), cylinders 99.5 and 100.5 (mean 100,
        // sd 0.5·√2 = 0.7071 %), in mixed order.
        let c = compare(
            vec![
                spec("a", "x", 99.0),
                cyl("b", 99.5),
                spec("c", "x", 101.0),
                cyl("d", 100.5),
                spec("e", "x", 100.0),
            ],
            8.0,
        );
        assert_eq!(c.shapes.len(), 2);
        let (cube, round) = (&c.shapes[0], &c.shapes[1]);
        assert_eq!((cube.shape.as_str(), cube.count, round.count), ("cube", 3, 2));
        assert!((cube.fill_height_mm - 100.0).abs() < 1e-12 && (round.fill_height_mm - 100.0).abs() < 1e-12);
        assert!((cube.sd_rel - 0.01).abs() < 1e-12 && (round.sd_rel - 0.5f64.sqrt() / 100.0).abs() < 1e-12);
        assert!((cube.se_rel - 0.01 / 3f64.sqrt()).abs() < 1e-12);
        let se = (0.01f64.powi(2) / 3.0 + 0.5e-4 / 2.0).sqrt();
        assert!(round.rel_height_diff.abs() < 1e-12 && (round.rel_height_diff_se - se).abs() < 1e-12);
        assert!(round.wall_effect_rel < 0.0 && cube.wall_effect_rel == 0.0);
        // Pooled variance (2·1e-4 + 1·0.5e-4)/3; a difference of two specimens has √2 of it.
        assert_eq!(c.statistical_basis, "replicates");
        assert!((c.statistical_rel - (2.0 * 2.5e-4 / 3.0f64).sqrt()).abs() < 1e-12);
        assert!(c.systematic_rel.abs() < 1e-12 && (c.max_rel_height_diff - 101.0 / 99.0 + 1.0).abs() < 1e-12);
        assert!((c.rel_height_range - c.max_rel_height_diff).abs() < 1e-12);
        // Equal means: no wall layer measured (c = 0), while the model has one.
        assert!(c.wall_coefficient_mm.unwrap().abs() < 1e-12);
        assert!((c.wall_coefficient_model_mm - 0.12 * 4.0).abs() < 1e-12);
    }

    #[test]
    fn the_measured_wall_coefficient_recovers_a_wall_layer_put_into_the_heights() {
        // Heights built from H = H0 (1 + c P/A) with c = 1.1 mm: the fit gives c back exactly,
        // for a circle (P/√A = 2√π) and a triangle (4.5590) against the square.
        let (a, c, h0) = (1e4, 1.1, 95.0);
        let sec = |id: &str, shape: &str, ratio: f64| {
            let p = ratio * 100.0;
            Specimen { shape: shape.into(), perimeter_mm: p, ..spec(id, "x", h0 * (1.0 + c * p / a)) }
        };
        let cmp = compare(
            vec![
                sec("a", "cube", 4.0),
                sec("b", "cylinder", 2.0 * std::f64::consts::PI.sqrt()),
                sec("c", "prism", 4.5590),
            ],
            8.0,
        );
        // Relative to the cube: (1 + c P/A)/(1 + c P0/A) − 1 = c ΔP/A / (1 + c P0/A).
        let fitted = cmp.wall_coefficient_mm.unwrap();
        assert!((fitted - c / (1.0 + c * 400.0 / a)).abs() < 1e-9, "{fitted}");
        // One section alone measures nothing.
        assert!(compare(vec![spec("a", "x", 95.0)], 8.0).wall_coefficient_mm.is_none());
    }
}
