//! `vspec calibrate` and `cure --material` on the 203-sphere B8 cube (cut 4 mm, `cube:30`,
//! seed 3): the search meets the class's E and f_ct, the material is stored and found again at
//! once, a second target reuses the first trial, and bad targets store nothing.

use std::path::Path;

use serde_json::Value;
use vspec::runner::calibration;

use crate::{tempdir, vspec_fails, vspec_json};

const TINY: [&str; 10] =
    ["--grading", "B8", "--cut-mm", "4", "--shape", "cube:30", "--fill-height-mm", "100", "--seed", "3"];

fn calibrate(d: &Path, target: &str) -> Value {
    vspec_json(d, &[&["calibrate", "--target", target][..], &TINY].concat())
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64().unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}

#[test]
fn calibration_meets_the_class_stores_a_material_and_reruns_at_once() {
    let dir = tempdir();
    let d = dir.path();
    let c30 = vspec_json(d, &["material", "show", "C30/37"]);
    let cal = calibrate(d, "C30/37");
    // The targets are the class's, and the last trial meets them.
    assert_eq!(num(&cal, &["target", "e_mpa"]), num(&c30, &["ecm_mpa"]));
    assert_eq!(num(&cal, &["target", "fct_mpa"]), num(&c30, &["fctm_mpa"]));
    let e = num(&cal, &["achieved", "e_mpa"]) / num(&c30, &["ecm_mpa"]);
    let ft = num(&cal, &["achieved", "fct_mpa"]) / num(&c30, &["fctm_mpa"]);
    assert!((e - 1.0).abs() <= 0.03 && (ft - 1.0).abs() <= 0.05, "E ratio {e}, f_ct ratio {ft}: {cal}");
    let trials = cal["trials"].as_array().unwrap();
    assert_eq!(trials.len() as f64, num(&cal, &["iterations"]));
    assert!(trials.len() <= 8);
    // Brittle in tension: the gauges' strain at the peak is at least f_ct/E (a secant can only
    // fall) and not much more.
    let eps = num(&cal, &["achieved", "strain_at_peak_tension"]);
    let linear = num(&cal, &["achieved", "fct_mpa"]) / num(&cal, &["achieved", "e_mpa"]);
    assert!(eps >= 0.99 * linear && eps < 2.0 * linear, "ε at peak {eps} vs f_ct/E {linear}");
    // A bond's strain range √(2κ/3) is of the order of the tensile strain at the peak.
    let bond = (2.0 * num(&cal, &["params", "kappa"]) / 3.0).sqrt();
    assert!(bond > eps && bond < 10.0 * eps, "bond strain {bond} vs ε at peak {eps}");
    // Stored: the rerun computes nothing.
    let again = calibrate(d, "C30/37");
    assert_eq!(again["material_id"], cal["material_id"]);
    assert_eq!(again["already_stored"], true);
    assert!(num(&again, &["wall_s"]) < 5.0, "{again}");
    // f_c against the class: its ratio, and in the text where it falls short, by how much.
    let fc = num(&cal, &["achieved", "fc_mpa"]) / num(&c30, &["fcm_mpa"]);
    assert!((num(&cal, &["fc_ratio"]) - fc).abs() < 1e-12, "{cal}");
    let text = crate::vspec(d, &[&["calibrate", "--target", "C30/37"][..], &TINY].concat());
    let text = String::from_utf8_lossy(&text.stdout).to_string();
    assert_eq!(text.contains(&format!("f_c reaches {fc:.2} of the class's 38.0 MPa")), fc < 0.95, "{text}");
    let shown = vspec_json(d, &["show", cal["material_id"].as_str().unwrap()]);
    assert_eq!(shown["kind"], "material", "{shown}");
    // cure --material gives the calibrated specimen again, by name or id.
    let packed = vspec_json(d, &["show", cal["specimen"].as_str().unwrap()])["meta"]["packed"].clone();
    let packed = packed.as_str().expect("the calibrated specimen's packed parent");
    for which in ["C30/37", cal["material_id"].as_str().unwrap()] {
        let cured = vspec_json(d, &["cure", packed, "--material", which]);
        assert_eq!(cured["id"], cal["specimen"], "{cured}");
        assert_eq!(cured["already_stored"], true);
    }
    // The material is the contact law; a protocol flag beside it is a new cure, not dropped.
    let damped = vspec_json(d, &["cure", packed, "--material", "C30/37", "--damping-ratio", "0.05"]);
    assert_ne!(damped["id"], cal["specimen"], "{damped}");
    assert_eq!(damped["params"]["damping_ratio"], 0.05, "{damped}");
    assert_eq!(damped["params"]["k_mpa"], cal["params"]["k_mpa"], "{damped}");
    // A second target starts from the same first trial, which is stored.
    let c50 = calibrate(d, "C50/60");
    assert_eq!(c50["trials"][0]["specimen"], cal["trials"][0]["specimen"]);
    assert_ne!(c50["material_id"], cal["material_id"]);
    // C50/60's f_ct/E is higher (1.09e-4 against 8.8e-5): a larger κ, whose bonds stretch further.
    assert!(num(&c50, &["params", "kappa"]) > num(&cal, &["params", "kappa"]), "{c50}");
    // Two calibrations in the store: a name now matches one of each, an unknown one none.
    assert!(vspec_fails(d, &["cure", packed, "--material", "C12/15"]).contains("material"));
}

#[test]
fn bad_targets_are_refused_in_one_line_and_store_nothing() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("soft.toml"), "fcm_mpa = 30\nfctm_mpa = 3\necm_mpa = 0\neps_c1 = 0.002\n").unwrap();
    std::fs::write(d.join("odd.toml"), "fcm_mpa = 3\nfctm_mpa = 3.5\necm_mpa = 30000\neps_c1 = 0.002\n")
        .unwrap();
    for (target, field) in [("C33/40", "C33/40"), ("soft.toml", "ecm_mpa"), ("odd.toml", "fctm_mpa")] {
        let err = vspec_fails(d, &[&["calibrate", "--target", target][..], &TINY].concat());
        assert!(err.contains(field) && err.lines().count() == 1, "{target}: {err}");
    }
    let err = vspec_fails(d, &[&["calibrate", "--target", "C30/37", "--e-tol", "0"][..], &TINY].concat());
    assert!(err.contains("e-tol"), "{err}");
    assert!(!d.join("specimens").exists() || vspec_json(d, &["catalog"]).as_array().unwrap().is_empty());
}

#[test]
fn the_shipped_c30_calibration_meets_the_class_on_the_default_specimen() {
    // The last trial of `vspec calibrate --target C30/37` with its defaults, by hand: B8 cut 2
    // for cylinder:36 × 4.2 × 36 mm, seed 1, cured with the shipped parameters, in tension at
    // the calibration's rate.
    let dir = tempdir();
    let d = dir.path();
    let volume = std::f64::consts::PI * 36.0 * 36.0 / 4.0 * (4.2 * 36.0);
    let agg = vspec_json(
        d,
        &[
            "aggregate",
            "--grading",
            "B8",
            "--cut-mm",
            "2",
            "--volume-mm3",
            &format!("{volume:?}"),
            "--seed",
            "1",
        ],
    );
    let packed =
        vspec_json(d, &["pack", "--aggregate", agg["id"].as_str().unwrap(), "--formwork", "cylinder:36"]);
    let cured = vspec_json(d, &["cure", packed["id"].as_str().unwrap(), "--material", "C30/37"]);
    assert_eq!(cured["params"]["mu"], 0.4, "{cured}");
    let case = d.join("tension.toml");
    std::fs::write(&case, calibration::TENSION).unwrap();
    let t = vspec_json(d, &["load", cured["id"].as_str().unwrap(), "--case", case.to_str().unwrap()]);
    let c30 = vspec_json(d, &["material", "show", "C30/37"]);
    let e = num(&t, &["e_mpa"]) / num(&c30, &["ecm_mpa"]);
    let ft = num(&t, &["peak_stress_mpa"]) / num(&c30, &["fctm_mpa"]);
    assert!((e - 1.0).abs() <= 0.03 && (ft - 1.0).abs() <= 0.05, "E ratio {e}, f_ct ratio {ft}");
}
