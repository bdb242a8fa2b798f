//! Measured as a laboratory measures (docs/LOAD_CASES.md, "Measurement"): the same material at
//! two heights gives the same modulus and Poisson ratio from the gauges on the middle third,
//! while the platen strain, which counts the rigid load zones, does not.

use std::path::Path;

use serde_json::Value;

use crate::{tempdir, vspec_json};

/// A cured B8 (cut 4 mm) box of 60 × 60 mm² filled from `fill_mm` of height, seed 5.
fn cured_box(dir: &Path, fill_mm: u32) -> String {
    let fill = format!("box:60x60x{fill_mm}");
    let a =
        vspec_json(dir, &["aggregate", "--grading", "B8", "--cut-mm", "4", "--fill", &fill, "--seed", "5"]);
    let p = vspec_json(dir, &["pack", "--aggregate", a["id"].as_str().unwrap(), "--formwork", "box:60x60"]);
    let c = vspec_json(dir, &["cure", p["id"].as_str().unwrap()]);
    c["id"].as_str().unwrap().to_string()
}

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"))
}

#[test]
fn gauges_give_one_modulus_and_poisson_ratio_at_two_heights() {
    let dir = tempdir();
    let d = dir.path();
    let case = d.join("tension.toml");
    std::fs::write(&case, "kind = \"tension\"\n").unwrap();
    let mut reports = Vec::new();
    for fill in [190, 380] {
        let id = cured_box(d, fill);
        let r = vspec_json(d, &["load", &id, "--case", case.to_str().unwrap()]);
        reports.push(r);
    }
    let (short, tall) = (&reports[0], &reports[1]);
    let hd = |r: &Value| num(r, "h0_mm") / 60.0;
    assert!(
        (0.9..1.2).contains(&hd(short)) && (1.8..2.2).contains(&hd(tall)),
        "h/d {} and {}",
        hd(short),
        hd(tall)
    );
    for r in &reports {
        assert!(num(r, "gauge_particles") >= 300.0 && num(r, "r2_linear") >= 0.999, "{r}");
        // The load zones do not strain: the gauges see more strain than the platens.
        assert!(num(r, "strain_at_peak") > num(r, "strain_at_peak_platen"), "{r}");
        assert!(num(r, "e_platen_mpa") > num(r, "e_mpa"), "{r}");
    }
    let rel = |k: &str| (num(short, k) / num(tall, k) - 1.0).abs();
    assert!(rel("e_mpa") < 0.05, "gauge E {} vs {} MPa", num(short, "e_mpa"), num(tall, "e_mpa"));
    let dnu = (num(short, "poisson_ratio") - num(tall, "poisson_ratio")).abs();
    assert!(dnu < 0.03, "ν {} vs {}", num(short, "poisson_ratio"), num(tall, "poisson_ratio"));
    // The platens' modulus depends on the height; that is what the gauges remove.
    assert!(
        rel("e_platen_mpa") > 0.1,
        "platen E {} vs {} MPa",
        num(short, "e_platen_mpa"),
        num(tall, "e_platen_mpa")
    );
}
