//! Guard rails: the content ids of one tiny recipe per stage, and the state hash of a small pour,
//! pinned. A change that moves one of these changes stored bits; it must update the pin in the
//! same commit and say why (docs/ARCHITECTURE.md, "Determinism").
//!
//! The workload: B8 cut 4 mm for a 30 × 30 × 100 mm³ fill (203 spheres), packed in `cube:30`
//! with every particle at rest and the earlier damping, cured with the earlier phases
//! (`crate::tiny_cured`), then one short case of every kind; and the same pack with the pour's
//! defaults, cured with the default cure.

use std::path::Path;

use crate::{TINY_AGGREGATE, tempdir, tiny_pack, vspec_json};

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
    ("packed", "9e986963c96e53e85717caa22336ec0d7bb8bdf8f5e78829191136b91b6029d3"),
    ("cured", "f222530e5023fe3a4d73b9f8ff1ee500d6a3bbbcae147118eb6e208dbaa10820"),
    ("compression", "8c43eb0a608f705e3d77504ae919952436fba61e495e9f9b73f87724c7b34777"),
    ("tension", "d14841baa4bcf62d546a5945aa7422cbb18d9400ed399f3306e78447b768144c"),
    ("drop", "7529e562658a8a474124c3b1c019282f4b523589ca6b179bb7c003e499cbd1ab"),
    ("cyclic", "6e3452de2490716495ff73ebf1339ce29f4fd49641563f2119aacd5f114614ae"),
    ("triaxial", "0db30f79d7ffcf0329a906d022c37e7cc029249124eb1fffc0baf413f7582010"),
    ("spall", "aa8a687025c51ee0ef40099b1465a32c7236baba2ed43165cf5fb18902165347"),
    ("splitting", "d139c2d4abdacfc790f7910056488b3dec388a255df8a2f400b189403f2a24e2"),
];

/// The pinned id of the tiny recipe's pack with the pour's defaults (1 % may still move, the
/// scaled damping).
const PACKED_DEFAULT: &str = "c6ac81de506d9b56cc213cfe94f01936020dbb07ee9ffa76237ca228c374c3cf";

/// The pinned id of that pack cured with the default cure.
const CURED_DEFAULT: &str = "8eafc032d59b6c17d8d44e8a89441454f2814ce8eea1bc7566623d3c137fd815";

/// The pinned state hash of the small pour (`bench pour --n 600 --steps 1500`).
const POUR_STATE: &str = "a3a6abc735a826dfc11feb0da801d1d03d01b999a2057132631c9bbdf41bd6b0";

/// The engine's pins under each `dem::ENGINE_VERSION`: the SHA-256 of the engine stages' pinned
/// ids (every [`PINNED`] row but the aggregate's, in order, then [`POUR_STATE`]), each followed
/// by a newline. A commit that moves these pins raises `ENGINE_VERSION` and appends its row
/// (docs/ARCHITECTURE.md, "Pinned ids"); a row, once landed, is never edited.
const ENGINE_PINS: [(u64, &str); 2] = [
    (1, "643d4759db3057b9531dfa17c49f1a639cb4421e0015a40197f5fe9d47d619d7"),
    (2, "cf993ab9c83bcd67291338b3a64fae836ea3d4b11cc50a34ba9433545ced6f92"),
];

#[test]
fn the_engines_pins_belong_to_its_version() {
    let text: String = PINNED
        .iter()
        .filter(|(stage, _)| *stage != "aggregate")
        .map(|(_, id)| *id)
        .chain([POUR_STATE])
        .map(|id| format!("{id}\n"))
        .collect();
    let digest = vspec::digest::sha256_hex(text.as_bytes());
    let version = vspec::dem::ENGINE_VERSION;
    let &(last, pinned) = ENGINE_PINS.last().unwrap();
    assert_eq!(
        last, version,
        "ENGINE_PINS ends at version {last}, dem::ENGINE_VERSION is {version}: append its row ({version}, \"{digest}\")"
    );
    assert_eq!(
        digest,
        pinned,
        "the engine's pinned bits moved: raise dem::ENGINE_VERSION to {} and append ({}, \"{digest}\") to ENGINE_PINS",
        version + 1,
        version + 1
    );
    // A version may also be raised without moving these pins (bits that only larger worlds
    // show); its row then repeats the digest.
    for (k, w) in ENGINE_PINS.windows(2).enumerate() {
        assert_eq!(w[1].0, w[0].0 + 1, "ENGINE_PINS row {}: versions go up by one", k + 1);
    }
}

#[test]
fn every_stage_of_a_tiny_recipe_keeps_its_pinned_content_id() {
    let dir = tempdir();
    let d = dir.path();
    let [agg, packed, cured] = crate::tiny_cured(d);
    let mut got = vec![("aggregate", agg), ("packed", packed), ("cured", cured.clone())];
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
fn the_tiny_pack_with_the_default_end_and_cure_keeps_its_pinned_content_ids() {
    let dir = tempdir();
    let d = dir.path();
    let agg = id_of(d, &TINY_AGGREGATE);
    let packed = tiny_pack(d, &agg, &[]);
    assert_eq!(packed["id"], PACKED_DEFAULT, "{packed}");
    assert!(packed["moving_at_end"].as_u64().unwrap() <= 2, "1 % of 203: {packed}");
    let cured = vspec_json(d, &["cure", packed["id"].as_str().unwrap()]);
    assert_eq!(cured["id"], CURED_DEFAULT, "{cured}");
}

#[test]
fn a_small_pour_keeps_its_pinned_state_hash() {
    let dir = tempdir();
    for threads in ["1", "2"] {
        let v =
            vspec_json(dir.path(), &["bench", "pour", "--n", "600", "--steps", "1500", "--threads", threads]);
        assert_eq!(v["state_sha256"], POUR_STATE, "{v}");
    }
}
