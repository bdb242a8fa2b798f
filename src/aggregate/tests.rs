//! Aggregate draws against docs/REFERENCE.md §3.5–3.6 and the closed-form expectations.

use super::*;
use crate::grading::builtin;

fn b16(cut_mm: f64, convention: Convention, within: Within) -> AggregateParams {
    AggregateParams {
        grading: builtin("B16").unwrap(),
        cut_mm,
        volume_mm3: 150.0f64.powi(3),
        phi: 0.70,
        convention,
        within,
        density_g_per_mm3: 2.65e-3,
        seed: 42,
    }
}

/// Largest |achieved − target| over the modelled sieves, percentage points.
fn worst_sieve_error(a: &SieveAnalysis) -> f64 {
    a.sieve.iter().filter_map(|r| r.achieved_pct.map(|x| (x - r.target_pct).abs())).fold(0.0, f64::max)
}

/// The expected count: Σ_j V_j / ((π/6)⟨d³⟩_j) (docs/REFERENCE.md §3.6).
fn expected_count(p: &AggregateParams) -> f64 {
    p.classes()
        .iter()
        .map(|&(_, lo, hi, v)| v / (std::f64::consts::PI / 6.0 * p.within.mean_d3(lo, hi)))
        .sum()
}

#[test]
fn b16_cut_2_in_a_150_cube_gives_about_40000_spheres_on_the_curve() {
    let p = b16(2.0, Convention::Total, Within::LogUniform);
    let a = draw(&p).unwrap();
    let n = a.particles.len() as f64;
    // docs/REFERENCE.md §3.6: 40 049 expected; 2–4 / 4–8 / 8–16 mm: 33 226 / 5 933 / 890.
    assert!((n / 40_049.0 - 1.0).abs() < 0.01, "count {n}");
    let counts: Vec<usize> = a.analysis.classes.iter().map(|c| c.count).collect();
    for (got, want, tol) in
        [(counts[2], 33_226.0, 0.015), (counts[1], 5_933.0, 0.04), (counts[0], 890.0, 0.12)]
    {
        assert!((got as f64 / want - 1.0).abs() < tol, "class counts {counts:?}");
    }
    assert!((a.analysis.sphere_fraction - 0.406).abs() < 0.001, "{}", a.analysis.sphere_fraction);
    assert!(worst_sieve_error(&a.analysis) < 0.5, "{:?}", a.analysis.sieve);
    assert!(a.analysis.d_min_mm >= 2.0 && a.analysis.d_max_mm <= 16.0);
    // Masses are the density times the sphere volume.
    let m = a.particles.m_g[0];
    assert!((m - 2.65e-3 * sphere_volume(a.particles.d_mm[0])).abs() < 1e-15);
}

#[test]
fn the_spheres_convention_fills_phi_with_spheres() {
    let p = b16(2.0, Convention::Spheres, Within::LogUniform);
    let a = draw(&p).unwrap();
    assert!((a.particles.len() as f64 / 69_049.0 - 1.0).abs() < 0.01, "count {}", a.particles.len());
    assert!((a.analysis.sphere_fraction - 0.70).abs() < 0.001);
    assert_eq!(a.analysis.fines_to_mortar_fraction, 0.0);
    assert!(worst_sieve_error(&a.analysis) < 0.5);
}

#[test]
fn counts_follow_the_closed_form_for_every_within_class_shape() {
    // docs/REFERENCE.md §3.6, cut 2 mm (i): 40 049 / 37 831 / 35 691.
    for (w, want) in
        [(Within::LogUniform, 40_049.0), (Within::Fuller { q: 0.5 }, 37_831.0), (Within::Linear, 35_691.0)]
    {
        let p = b16(2.0, Convention::Total, w);
        let expected = expected_count(&p);
        assert!((expected / want - 1.0).abs() < 1e-3, "{}: closed form {expected}", w.name());
        let n = draw(&p).unwrap().particles.len() as f64;
        assert!((n / expected - 1.0).abs() < 0.01, "{}: drew {n}, expected {expected}", w.name());
    }
}

#[test]
fn large_sets_hit_the_curve_within_a_fifth_of_a_point() {
    let p = b16(1.0, Convention::Total, Within::LogUniform);
    let a = draw(&p).unwrap();
    assert!(a.particles.len() >= 100_000, "{}", a.particles.len());
    assert!((a.particles.len() as f64 / 229_909.0 - 1.0).abs() < 0.01);
    assert!(worst_sieve_error(&a.analysis) < 0.2, "{:?}", a.analysis.sieve);
}

#[test]
fn a_user_curve_with_unusual_sieves_and_a_cut_inside_a_class() {
    let grading = GradingCurve::new(
        "odd",
        vec![0.7, 1.3, 2.9, 5.1, 9.7, 14.3],
        vec![3.0, 11.0, 29.0, 47.0, 80.0, 100.0],
    )
    .unwrap();
    for cut in [1.3, 2.0] {
        let p = AggregateParams {
            grading: grading.clone(),
            cut_mm: cut,
            ..b16(2.0, Convention::Total, Within::Linear)
        };
        let a = draw(&p).unwrap();
        assert!(worst_sieve_error(&a.analysis) < 0.5, "cut {cut}: {:?}", a.analysis.sieve);
        assert!(a.analysis.d_min_mm >= cut);
        // P(cut) by the linear shape inside 1.3–2.9 mm.
        let p_cut = 11.0 + 18.0 * (cut - 1.3) / 1.6;
        assert!((a.analysis.passing_at_cut_pct - p_cut).abs() < 1e-9);
    }
}

#[test]
fn the_same_seed_gives_the_same_set_and_another_seed_another() {
    let p = b16(4.0, Convention::Total, Within::LogUniform);
    let a = draw(&p).unwrap();
    assert_eq!(a, draw(&p).unwrap());
    let other = draw(&AggregateParams { seed: 43, ..p }).unwrap();
    assert_ne!(a.particles.d_mm, other.particles.d_mm);
}

#[test]
fn perturbing_keeps_the_count_and_moves_each_diameter_by_at_most_pct() {
    let p = b16(4.0, Convention::Total, Within::LogUniform);
    let a = draw(&p).unwrap();
    let b = perturb(&a.particles, &p, 5.0, 7).unwrap();
    assert_eq!(a.particles.len(), b.particles.len());
    let mut moved = 0;
    for (d0, d1) in a.particles.d_mm.iter().zip(&b.particles.d_mm) {
        assert!((d1 / d0 - 1.0).abs() <= 0.05 + 1e-12);
        moved += usize::from(d0 != d1);
    }
    assert_eq!(moved, a.particles.len());
    assert_eq!(b, perturb(&a.particles, &p, 5.0, 7).unwrap());
    assert!(perturb(&a.particles, &p, 0.0, 7).is_err());
    // A symmetric ±5 % change keeps the curve within about a point.
    assert!(worst_sieve_error(&b.analysis) < 2.0);
}

#[test]
fn bad_parameters_are_named() {
    let base = b16(2.0, Convention::Total, Within::LogUniform);
    let cases = [
        ("cut-mm", AggregateParams { cut_mm: 0.1, ..base.clone() }),
        ("cut-mm", AggregateParams { cut_mm: 16.0, ..base.clone() }),
        ("volume-mm3", AggregateParams { volume_mm3: 0.0, ..base.clone() }),
        ("phi", AggregateParams { phi: 1.0, ..base.clone() }),
        ("density", AggregateParams { density_g_per_mm3: -1.0, ..base.clone() }),
    ];
    for (field, p) in cases {
        match p.validate() {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}

#[test]
fn fill_specs_give_closed_form_volumes_and_clear_errors() {
    assert_eq!(Fill::parse("cube:150").unwrap().volume_mm3(), 3_375_000.0);
    assert_eq!(Fill::parse("box:100x200x50").unwrap().volume_mm3(), 1_000_000.0);
    let cyl = Fill::parse("cylinder:150x300").unwrap().volume_mm3();
    assert!((cyl - std::f64::consts::PI * 75.0 * 75.0 * 300.0).abs() < 1e-6);
    for bad in ["cube", "cube:0", "cube:1x2", "box:1x2", "sphere:3", "cylinder:-1x3", "cube:abc"] {
        match Fill::parse(bad) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, "fill"),
            other => panic!("{bad}: {other:?}"),
        }
    }
}
