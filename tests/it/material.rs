//! `vspec material`: the named concretes, through the CLI.

use crate::{tempdir, vspec_fails, vspec_json};

#[test]
fn material_list_and_show_give_the_en_classes_and_refuse_unknown_names() {
    let dir = tempdir();
    let d = dir.path();
    let all = vspec_json(d, &["material", "list"]);
    let names: Vec<&str> = all.as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names.first(), Some(&"C12/15"));
    assert!(names.contains(&"C90/105") && names.contains(&"paper-1d"), "{names:?}");
    let c30 = vspec_json(d, &["material", "show", "C30/37"]);
    for key in ["name", "fck_mpa", "fcm_mpa", "fctm_mpa", "ecm_mpa", "eps_c1"] {
        assert!(!c30[key].is_null(), "{key} missing: {c30}");
    }
    // EN 1992-1-1 Table 3.1: f_cm 38, f_ctm 2.9, E_cm 33 GPa, ε_c1 2.2 ‰ (as rounded there).
    assert_eq!(c30["fcm_mpa"], 38.0);
    assert!((c30["fctm_mpa"].as_f64().unwrap() - 2.9).abs() < 0.05, "{c30}");
    assert!((c30["ecm_mpa"].as_f64().unwrap() / 1000.0 - 33.0).abs() < 0.5, "{c30}");
    assert_eq!(vspec_json(d, &["material", "show", "c30"])["name"], "C30/37");
    let paper = vspec_json(d, &["material", "show", "paper-1d"]);
    assert_eq!((paper["ecm_mpa"].as_f64(), paper["fctm_mpa"].as_f64()), (Some(37_000.0), Some(4.1)));
    std::fs::write(d.join("mix.toml"), "fcm_mpa = 41\nfctm_mpa = 3.1\necm_mpa = 31500\neps_c1 = 0.0023\n")
        .unwrap();
    assert_eq!(vspec_json(d, &["material", "show", "mix.toml"])["name"], "mix");
    assert!(vspec_fails(d, &["material", "show", "C33/40"]).contains("C33/40"));
    std::fs::write(d.join("bad.toml"), "fcm_mpa = 3\nfctm_mpa = 3.1\necm_mpa = 31500\neps_c1 = 0.0023\n")
        .unwrap();
    assert!(vspec_fails(d, &["material", "show", "bad.toml"]).contains("fctm_mpa"));
}
