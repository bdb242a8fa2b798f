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
    ("cured", "7044d8a45923f5ded76c6be64bd294694b665d6fb03781a05ff8c6eaca5e5a0f"),
    ("compression", "d2ba5391172ed3e000d73994bd03be265864ea917c2870b738b1ddc8a790c69a"),
    ("tension", "ea6751c344376abe57fd3ed5be27bbb79586e470b7f65775510e1d2e92daf8f8"),
    ("drop", "ae11b17ac42c300c5884efd5aa494cf66225d5f1238bc06213311b3396711022"),
    ("cyclic", "a7e1e458616525addac3046224c83bd5fa083733a974639a8af3f80a39cbce8f"),
    ("triaxial", "bf9adef92b6dff8532c26f356f4cf94b0ca677d5ff8fcef08dad9657ecd530f6"),
    ("spall", "8da097827576b910181308bd33069f3d0ac981092bcbb3b1a1e85b66af625900"),
    ("splitting", "56e013bec0a61dddc1edfaa810aeb41eac6f5da63277eee135d3b8d59d9b87e9"),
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
