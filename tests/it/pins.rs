//! Guard rails: the content ids of one tiny recipe per stage, and the state hash of a small pour,
//! pinned. A change that moves one of these changes stored bits; it must update the pin in the
//! same commit and say why (docs/ARCHITECTURE.md, "Determinism").
//!
//! The workload: B8 cut 4 mm for a 30 × 30 × 100 mm³ fill (203 spheres), packed in `cube:30`, cured with the
//! defaults, then one short case of every kind.

use std::path::Path;

use crate::{tempdir, vspec_json};

/// The id of `vspec ARGS --json` in `dir`.
fn id_of(dir: &Path, args: &[&str]) -> String {
    vspec_json(dir, args)["id"].as_str().expect("an id").to_string()
}

/// The short case of each kind: (kind, TOML).
const CASES: [(&str, &str); 7] = [
    ("compression", "kind = \"compression\"\nmax_strain = 0.004\nsettle_peaks = 2\n"),
    ("tension", "kind = \"tension\"\nmax_strain = 0.002\nsettle_peaks = 2\n"),
    ("drop", "kind = \"drop\"\nheight_mm = 50\nafter_ms = 0.5\n"),
    ("cyclic", "kind = \"cyclic\"\namplitudes = [0.001]\n"),
    ("triaxial", "kind = \"triaxial\"\nconfining_mpa = [0.01]\nmax_strain = 0.002\nconfine_ms = 0.5\n"),
    ("spall", "kind = \"spall\"\nt_end_ms = 0.5\n"),
    ("splitting", "kind = \"splitting\"\nmax_strain = 0.004\nsettle_peaks = 2\n"),
];

/// Pinned ids: (stage, content id).
const PINNED: [(&str, &str); 10] = [
    ("aggregate", "de8244c0272383521be5299edb6f58369d072b547dfcd00559b5eb7d0c09d689"),
    ("packed", "5d9a8df8ffad444630281579aaa564bb72e9a8270e8e510f3238f60abd578bfa"),
    ("cured", "b59cc58592f7b6bcb362e5765cf39f3c2f363e042e5ab018a71fe0a05aa5fcd1"),
    ("compression", "6261f11a960b138174a27604267f1dfa8d1c35136c0205579956551d2495e317"),
    ("tension", "5fb4700e36f3e28754b626b7705fe639ff5b1b98639acf7134d0e8184d44fe6f"),
    ("drop", "c885bad7d47ba04c6f8f0703650142b77f2b9904a0b55d0b8e596431be6c997c"),
    ("cyclic", "aa593fce8ad9fd09b7887fa5cd5611ad326a03058c4c1889f7fe257c090a9d63"),
    ("triaxial", "01d2fa7da4830dac33888b220c9aabfbe010450abb428d65cd16c6efc77f7636"),
    ("spall", "0fea9e6f0a22c3d445b99c19bc8e2bdebd6e27aab0577c87d1a5ba2cf66158b0"),
    ("splitting", "e0a28e453074f28561a5d69f0def608b4621d9f8f69b122a89e35eff1847e474"),
];

#[test]
fn every_stage_of_a_tiny_recipe_keeps_its_pinned_content_id() {
    let dir = tempdir();
    let d = dir.path();
    let mut got = Vec::new();
    let agg = id_of(
        d,
        &["aggregate", "--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x100", "--seed", "3"],
    );
    got.push(("aggregate", agg.clone()));
    let packed = id_of(d, &["pack", "--aggregate", &agg, "--formwork", "cube:30", "--seed", "3"]);
    got.push(("packed", packed.clone()));
    let cured = id_of(d, &["cure", &packed]);
    got.push(("cured", cured.clone()));
    for (kind, toml) in CASES {
        let file = d.join(format!("{kind}.toml"));
        std::fs::write(&file, toml).unwrap();
        got.push((kind, id_of(d, &["load", &cured, "--case", file.to_str().unwrap()])));
    }
    let table: Vec<String> = got.iter().map(|(s, id)| format!("(\"{s}\", \"{id}\"),")).collect();
    let want: Vec<(&str, String)> = PINNED.iter().map(|(s, id)| (*s, id.to_string())).collect();
    assert_eq!(got, want, "ids moved; the new table:\n{}", table.join("\n"));
}

#[test]
fn a_small_pour_keeps_its_pinned_state_hash() {
    let dir = tempdir();
    for threads in ["1", "2"] {
        let v =
            vspec_json(dir.path(), &["bench", "pour", "--n", "600", "--steps", "1500", "--threads", threads]);
        assert_eq!(
            v["state_sha256"], "a3a6abc735a826dfc11feb0da801d1d03d01b999a2057132631c9bbdf41bd6b0",
            "{v}"
        );
    }
}
