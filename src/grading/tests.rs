//! Grading curves against docs/REFERENCE.md §3.2–3.3.

use super::*;

#[test]
fn din_curves_reproduce_the_published_k_values_and_d_sums() {
    // docs/REFERENCE.md §3.2 (VDZ Zement-Merkblatt B 20, Tafel 3).
    let table = [
        ("A8", 3.63, 537.0),
        ("B8", 2.90, 610.0),
        ("C8", 2.27, 673.0),
        ("A16", 4.60, 440.0),
        ("B16", 3.66, 534.0),
        ("C16", 2.75, 625.0),
        ("A32", 5.48, 352.0),
        ("B32", 4.20, 480.0),
        ("C32", 3.30, 570.0),
    ];
    for (name, k, d_sum) in table {
        let c = builtin(name).unwrap();
        assert!((c.k_value() - k).abs() < 1e-9, "{name}: k = {}", c.k_value());
        assert!((c.d_sum() - d_sum).abs() < 1e-9, "{name}: D-sum = {}", c.d_sum());
        assert_eq!(c.passing_pct.last(), Some(&100.0));
    }
}

#[test]
fn fuller_and_funk_dinger_match_the_closed_forms() {
    // docs/REFERENCE.md §3.3: Fuller D = 16 at 0.25…16 mm; Funk–Dinger 0.063/16/0.37.
    let f = builtin("fuller:16").unwrap();
    let want = [12.5, 17.7, 25.0, 35.4, 50.0, 70.7, 100.0];
    for (s, w) in [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0].iter().zip(want) {
        assert!((f.passing_at(*s, Within::LogUniform) - w).abs() < 0.05, "fuller at {s}");
    }
    let fd = builtin("funk-dinger:0.063:16:0.37").unwrap();
    let want = [9.8, 17.0, 26.4, 38.4, 53.9, 74.0, 100.0];
    for (s, w) in [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0].iter().zip(want) {
        assert!((fd.passing_at(*s, Within::LogUniform) - w).abs() < 0.05, "funk-dinger at {s}");
    }
    assert_eq!(fd.passing_pct[0], 0.0);
    assert_eq!(fd.sieves_mm[0], 0.063);
    let q = builtin("fuller:31.5:0.4").unwrap();
    assert!((q.passing_at(8.0, Within::LogUniform) - 100.0 * (8.0f64 / 31.5).powf(0.4)).abs() < 1e-9);
}

#[test]
fn invalid_curves_are_refused_with_the_field_named() {
    let cases: [(&[f64], &[f64], &str); 6] = [
        (&[1.0, 1.0, 4.0], &[0.0, 50.0, 100.0], "sieves_mm[1]"),
        (&[-1.0, 2.0], &[0.0, 100.0], "sieves_mm[0]"),
        (&[1.0, 2.0, 4.0], &[10.0, 5.0, 100.0], "passing_pct[1]"),
        (&[1.0, 2.0, 4.0], &[10.0, 50.0, 90.0], "passing_pct[2]"),
        (&[1.0, 2.0], &[-5.0, 100.0], "passing_pct[0]"),
        (&[1.0, 2.0], &[50.0], "passing_pct"),
    ];
    for (s, p, field) in cases {
        match GradingCurve::new("x", s.to_vec(), p.to_vec()) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{s:?} {p:?}: {other:?}"),
        }
    }
    for spec in ["B17", "fuller:", "fuller:abc", "fuller:16:0", "funk-dinger:16:1:0.3", "funk-dinger:1:16"] {
        assert!(builtin(spec).is_err(), "{spec}");
    }
}

#[test]
fn interpolation_inside_a_class_follows_the_assumed_shape() {
    let b16 = builtin("B16").unwrap();
    // 2–4 mm: 42 → 56 %. Log-uniform at the geometric middle √8 gives the arithmetic middle.
    assert!((b16.passing_at(8f64.sqrt(), Within::LogUniform) - 49.0).abs() < 1e-12);
    assert!((b16.passing_at(3.0, Within::Linear) - 49.0).abs() < 1e-12);
    assert_eq!(b16.passing_at(0.1, Within::LogUniform), 8.0);
    assert_eq!(b16.passing_at(20.0, Within::LogUniform), 100.0);
}
