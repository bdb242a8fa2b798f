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
    ("packed", "7ef83755a52b4a1de20f8c2026edbf0d65eae307775845c915aeb715078b34d2"),
    ("cured", "6dc117f8e31af8960628db795720059c40f7b28a9cdf7ba34ff3139e98e24778"),
    ("compression", "15deba896b5e5adfbb63abe7791bc60e750122e8b6227c160366a50d6c31a677"),
    ("tension", "b4f7a5c2a263e14e58d16997658b082a5326fb1d44f929d0134fb9c45af75f79"),
    ("drop", "d047c661a63aa85e8a9edf38d8082b48181cecd533d36d941c443a53dfbf5cac"),
    ("cyclic", "996105e826145802c65b9634a379edf98a9d550dd85a6a6e405db97e37ea411f"),
    ("triaxial", "eee5d257cf4b6f5edb52857deab13d8d57e14322614a18c5a0c53aa897e026c4"),
    ("spall", "dc5711cca2e85f5c450283de3c35bc1308c353ad1856a84e2087a138a4dac040"),
    ("splitting", "a21f722c0106a76d4d80154e092ef0e6da3a51cf3a7c587c113afe1c15244121"),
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
