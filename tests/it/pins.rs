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
    ("cured", "e924567946d756799d602adc62df4760dd9414923fcd1fb5e698b739f7a2521d"),
    ("compression", "b981718b3c867b2049f313bb8e84bffb1cf222d07611408364ab41dedb91c552"),
    ("tension", "24bdc3f9d94e3c38ed73a68ed1fb9404ed90007815fbc5d504e0964e88888c99"),
    ("drop", "4ac828850816d326e072dfb688aaf085b281b6b16f5cb29290bc676b3694ac09"),
    ("cyclic", "ed5f4679f8d3924b87af01af8f9894f7787579cb51604f653d394bf53c73996d"),
    ("triaxial", "5306c4ec10ed56313e0642328b1c98c2614a31c365b6f502cc037ea95d175fab"),
    ("spall", "e5a3d6795beabedc76d0e46a9f43c5cd80de269e62ec5e60ece898cd6756d3a0"),
    ("splitting", "a8d98aa62951b7a3364149e5a1579e9ec9b4d049e832542ae94d7aae6e831731"),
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
