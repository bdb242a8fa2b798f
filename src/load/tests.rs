//! Case files: defaults, refusals, and the line fit.

use std::path::Path;

use super::*;

fn err_of(text: &str) -> String {
    Case::parse(text, Path::new("case.toml")).unwrap_err().to_string()
}

#[test]
fn cases_parse_with_defaults_and_refuse_unknown_kinds_keys_and_bad_rates() {
    let p = Path::new("case.toml");
    let c = Case::parse("kind = \"compression\"\n", p).unwrap();
    assert_eq!(c.fields()[0], ("transits_per_bond_strain", Param::F64(50.0)));
    assert!(matches!(c.fields()[1], ("strain_rate_per_ms", Param::F64(r)) if r.is_nan()));
    assert!(matches!(c.fields()[2], ("platen_speed_mm_per_ms", Param::F64(v)) if v.is_nan()));
    assert_eq!(c.fields()[3], ("start_strain", Param::F64(0.02 * 0.06)));
    assert_eq!(c.fields()[4], ("settle_peaks", Param::U64(20)));
    assert_eq!(Case::parse("kind = \"compression\"\ntransits_per_bond_strain = 50\n", p).unwrap(), c);
    assert_ne!(Case::parse("kind = \"compression\"\nstrain_rate_per_ms = 1e-3\n", p).unwrap(), c);
    assert_ne!(Case::parse("kind = \"compression\"\nplaten_speed_mm_per_ms = 0.03\n", p).unwrap(), c);
    let t = Case::parse("kind = \"tension\"\nmax_strain = 0.02\n", p).unwrap();
    assert_eq!(t.kind(), "tension");
    assert_eq!(t.fields()[0], ("transits_per_bond_strain", Param::F64(300.0)));
    assert_eq!(t.fields()[7], ("max_strain", Param::F64(0.02)));
    assert!(err_of("kind = \"tension\"\nstart_strain = 0.5\n").contains("start_strain"));
    // The end past the peak is a field only where given, so that the cases without it keep
    // their ids; it must be a positive number of bond strains.
    assert!(c.fields().iter().all(|(name, _)| *name != "stop_bond_strains_past_peak"));
    let past = Case::parse("kind = \"compression\"\nstop_bond_strains_past_peak = 5\n", p).unwrap();
    assert_eq!(past.fields().last(), Some(&("stop_bond_strains_past_peak", Param::F64(5.0))));
    for bad in ["0", "-1", "nan"] {
        let e = err_of(&format!("kind = \"tension\"\nstop_bond_strains_past_peak = {bad}\n"));
        assert!(e.contains("stop_bond_strains_past_peak") && e.contains("> 0"), "{e}");
    }
    // So is the start in bond strains, ≥ 0.
    assert!(c.fields().iter().all(|(name, _)| *name != "start_bond_strains"));
    let start = Case::parse("kind = \"compression\"\nstart_bond_strains = 1\n", p).unwrap();
    assert_eq!(start.fields().last(), Some(&("start_bond_strains", Param::F64(1.0))));
    for bad in ["-1", "nan"] {
        let e = err_of(&format!("kind = \"compression\"\nstart_bond_strains = {bad}\n"));
        assert!(e.contains("start_bond_strains") && e.contains("≥ 0"), "{e}");
    }
    let cy = Case::parse("kind = \"cyclic\"\namplitudes = [0.002, 0.004]\n", p).unwrap();
    assert_eq!(cy.fields()[1], ("amplitudes", Param::F64s(vec![0.002, 0.004])));
    assert!(
        err_of("kind = \"compression\"\ntransits_per_bond_strain = 0\n").contains("transits_per_bond_strain")
    );
    let tri = Case::parse("kind = \"triaxial\"\n", p).unwrap();
    assert_eq!(tri.fields()[0], ("confining_mpa", Param::F64s(vec![0.0, 0.05, 0.1])));
    let err = |text: &str| Case::parse(text, p).unwrap_err().to_string();
    assert!(err("kind = \"shear\"\n").contains("shear"));
    assert!(err("kind = \"compression\"\nrate = 1\n").contains("rate"));
    assert!(err("kind = \"compression\"\nstrain_rate_per_ms = -1e-4\n").contains("strain_rate_per_ms"));
    assert!(err("kind = \"compression\"\nstrain_rate_per_ms = 0\n").contains("> 0"));
    assert!(err("kind = \"drop\"\nheight_mm = nan\n").contains("height_mm"));
    assert!(err("strain_rate_per_ms = 1e-4\n").contains("kind"));
    assert!(err("kind = \"cyclic\"\namplitudes = []\n").contains("amplitudes"));
    assert!(err("kind = \"cyclic\"\namplitudes = [0.01, -0.02]\n").contains("amplitudes[1]"));
    assert!(err("kind = \"triaxial\"\nconfining_mpa = [0.1, -1]\n").contains("confining_mpa[1]"));
    assert!(err("kind = \"tension\"\nloading = \"plates\"\n").contains("loading"));
}

#[test]
fn results_compare_relative_to_the_first() {
    let row = |id: &str, agg: &str, peak: f64, e: f64| ResultRow {
        id: id.into(),
        specimen: id.into(),
        aggregate: agg.into(),
        shape: "cube".into(),
        case_key: "k".into(),
        peak_stress_mpa: peak,
        e_mpa: e,
        rel_peak_diff: 0.0,
        rel_e_diff: 0.0,
    };
    let c = compare_results(vec![row("a", "x", 2.0, 100.0), row("b", "x", 2.2, 95.0)]);
    assert!(c.same_aggregate && c.same_case);
    assert!((c.max_rel_peak_diff - 0.1).abs() < 1e-12 && (c.max_rel_e_diff - 0.05).abs() < 1e-12);
    assert!(!compare_results(vec![row("a", "x", 1.0, 1.0), row("b", "y", 1.0, 1.0)]).same_aggregate);
}

#[test]
fn a_line_fits_exactly_and_noise_lowers_r2() {
    let pts: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 3.0 + 2.0 * k as f64)).collect();
    let (b, r2) = fit_line(&pts, 3);
    assert!((b - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
    let noisy: Vec<(f64, f64)> =
        pts.iter().enumerate().map(|(k, p)| (p.0, p.1 + if k % 2 == 0 { 3.0 } else { -3.0 })).collect();
    assert!(fit_line(&noisy, 3).1 < 0.95);
    assert!(fit_line(&pts[..2], 3).0.is_nan() && (fit_line(&pts[..2], 2).0 - 2.0).abs() < 1e-12);
}

#[test]
fn every_registered_kind_parses_with_defaults_and_round_trips_through_its_json() {
    let names: std::collections::BTreeSet<&str> = KINDS.iter().map(|k| k.name).collect();
    assert_eq!(names.len(), KINDS.len(), "two kinds share a name");
    for k in &KINDS {
        let c = Case::parse(&format!("kind = \"{}\"\n", k.name), Path::new("case.toml")).unwrap();
        assert_eq!(c.kind(), k.name);
        let json = c.to_json();
        assert_eq!(json["kind"], k.name);
        let back = Case::from_json(&json).unwrap();
        assert_eq!(back, c, "{json}");
        let bits = |c: &Case| format!("{:?}", c.fields());
        assert_eq!(bits(&back), bits(&c));
        assert!(kind_names().contains(k.name));
    }
}

#[test]
fn a_vibration_peaks_each_half_period_and_a_fall_peaks_after_the_rise_limit() {
    use super::rig::Peaks;
    // A vibration's kinetic energy, zeroed at each peak as the settling does (the velocities
    // stopped, the energy starts again from 0 and rises for a quarter period): sin² of a
    // 100-step quarter period peaks at step 100 of each rise, whatever the limit above it.
    let mut p = Peaks::new(0.0, 250);
    let mut peaks = Vec::new();
    let mut t = 0u64;
    for step in 1..=1000u64 {
        t += 1;
        let ke = (std::f64::consts::FRAC_PI_2 * t as f64 / 100.0).sin().powi(2);
        if p.after(ke) {
            peaks.push(step);
            t = 0;
        }
    }
    assert_eq!(peaks, [101, 202, 303, 404, 505, 606, 707, 808, 909], "{peaks:?}");
    // A grain falling from rest: ½ m (g t)², rising for as long as it falls. Without the limit
    // it never peaks; with it, a rise of `rise_steps` (250) steps past the one that starts it
    // ends in a peak: every 251 steps.
    let mut p = Peaks::new(0.0, 250);
    let mut t = 0u64;
    let mut peaks = Vec::new();
    for step in 1..=1000u64 {
        t += 1;
        if p.after(0.5 * (9.81e-3 * t as f64).powi(2)) {
            peaks.push(step);
            t = 0;
        }
    }
    assert_eq!(peaks, [251, 502, 753], "{peaks:?}");
    assert_eq!(p.seen, 3);
}
