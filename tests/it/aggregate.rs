//! `vspec grading` and `vspec aggregate`: curves, draws on the curve, memoization, determinism.

use std::path::Path;

use serde_json::Value;

use crate::{tempdir, vspec, vspec_fails, vspec_json};

/// The reference command of the issue, in store `store`, with extra arguments.
fn b16(dir: &Path, store: &str, extra: &[&str]) -> Value {
    let mut args = vec![
        "--store",
        store,
        "aggregate",
        "--grading",
        "B16",
        "--cut-mm",
        "2",
        "--fill",
        "cube:150",
        "--phi",
        "0.70",
    ];
    args.extend_from_slice(extra);
    vspec_json(dir, &args)
}

/// Largest |achieved − target| over the modelled sieves, percentage points.
pub fn worst(v: &Value) -> f64 {
    v["sieve"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["achieved_pct"].as_f64().map(|a| (a - r["target_pct"].as_f64().unwrap()).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn grading_list_and_show_give_the_din_curves_with_their_k_values() {
    let dir = tempdir();
    let list = vspec_json(dir.path(), &["grading", "list"]);
    let names: Vec<&str> = list.as_array().unwrap().iter().map(|r| r["name"].as_str().unwrap()).collect();
    for n in ["A8", "B8", "C8", "A16", "B16", "C16", "A32", "B32", "C32"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let b16 = vspec_json(dir.path(), &["grading", "show", "B16"]);
    assert_eq!(b16["name"], "B16");
    assert_eq!(b16["sieves_mm"], serde_json::json!([0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0]));
    assert_eq!(b16["passing_pct"], serde_json::json!([8.0, 20.0, 32.0, 42.0, 56.0, 76.0, 100.0]));
    assert!((b16["k_value"].as_f64().unwrap() - 3.66).abs() < 1e-9);
    let a32 = vspec_json(dir.path(), &["grading", "show", "A32"]);
    assert!((a32["k_value"].as_f64().unwrap() - 5.48).abs() < 1e-9);
    let fuller = vspec_json(dir.path(), &["grading", "show", "fuller:16"]);
    assert_eq!(fuller["passing_pct"].as_array().unwrap().last().unwrap(), 100.0);
    let text = vspec(dir.path(), &["grading", "show", "B16"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("k-value = 3.66"));
}

#[test]
fn b16_in_a_150_cube_is_about_40000_spheres_on_the_curve() {
    let dir = tempdir();
    let v = b16(dir.path(), "s", &["--seed", "42"]);
    let n = v["count"].as_f64().unwrap();
    assert!((n / 40_049.0 - 1.0).abs() < 0.015, "count {n}");
    assert!(worst(&v) < 0.5, "{}", v["sieve"]);
    assert_eq!(v["already_stored"], false);
    let vol = v["volume_mm3"].as_f64().unwrap();
    assert!((vol / 3.375e6 - 0.406).abs() < 0.001, "sphere volume {vol}");
    assert_eq!(v["id"].as_str().unwrap().len(), 64);
}

#[test]
fn the_same_inputs_give_the_same_id_everywhere_and_another_seed_another() {
    let dir = tempdir();
    let first = b16(dir.path(), "one", &["--seed", "42"]);
    let again = b16(dir.path(), "one", &["--seed", "42"]);
    assert_eq!(again["already_stored"], true);
    assert_eq!(first["id"], again["id"]);
    let fresh = b16(dir.path(), "two", &["--seed", "42"]);
    assert_eq!(fresh["already_stored"], false);
    assert_eq!(first["id"], fresh["id"]);
    for threads in ["1", "2"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_vspec"))
            .args(["--store", &format!("t{threads}"), "aggregate", "--grading", "B16", "--cut-mm", "2"])
            .args(["--fill", "cube:150", "--phi", "0.70", "--seed", "42", "--json"])
            .env("RAYON_NUM_THREADS", threads)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["id"], first["id"], "RAYON_NUM_THREADS={threads}");
    }
    let other = b16(dir.path(), "one", &["--seed", "43"]);
    assert_ne!(other["id"], first["id"]);
    // --volume-mm3 with the cube's volume is the same recipe as --fill cube:150.
    let by_volume = vspec_json(
        dir.path(),
        &["--store", "one", "aggregate", "--grading", "B16", "--volume-mm3", "3375000", "--seed", "42"],
    );
    assert_eq!(by_volume["id"], first["id"]);
    assert_eq!(by_volume["already_stored"], true);
}

#[test]
fn a_set_of_a_quarter_million_hits_the_curve_within_a_fifth_of_a_point() {
    let dir = tempdir();
    let v = vspec_json(
        dir.path(),
        &["aggregate", "--grading", "B16", "--cut-mm", "1", "--fill", "cube:150", "--seed", "3"],
    );
    assert!(v["count"].as_u64().unwrap() >= 100_000);
    assert!(worst(&v) < 0.2, "{}", v["sieve"]);
    assert!(dir.path().join("specimens/catalog.sqlite").is_file(), "the default store is ./specimens");
}

#[test]
fn user_curves_with_unusual_sieves_from_toml_and_csv() {
    let dir = tempdir();
    std::fs::write(
        dir.path().join("odd.toml"),
        "name = \"odd\"\nsieves_mm = [0.7, 1.3, 2.9, 5.1, 9.7, 14.3]\npassing_pct = [3, 11, 29, 47, 80, 100]\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("odd.csv"),
        "sieve_mm,passing_pct\n0.7,3\n1.3,11\n2.9,29\n5.1,47\n9.7,80\n14.3,100\n",
    )
    .unwrap();
    let shown = vspec_json(dir.path(), &["grading", "show", "odd.csv"]);
    assert_eq!(shown["sieves_mm"], serde_json::json!([0.7, 1.3, 2.9, 5.1, 9.7, 14.3]));
    let mut ids = Vec::new();
    for file in ["odd.toml", "odd.csv"] {
        let v = vspec_json(
            dir.path(),
            &["aggregate", "--grading", file, "--cut-mm", "1.3", "--fill", "box:100x100x100", "--seed", "5"],
        );
        assert!(worst(&v) < 0.5, "{file}: {}", v["sieve"]);
        ids.push(v["id"].clone());
    }
    assert_eq!(ids[0], ids[1], "the same curve from TOML and CSV is the same recipe");
}

#[test]
fn invalid_curves_and_arguments_are_one_line_and_leave_no_store() {
    let dir = tempdir();
    std::fs::write(dir.path().join("bad1.csv"), "1,10\n1,50\n4,100\n").unwrap();
    std::fs::write(dir.path().join("bad2.csv"), "1,10\n2,5\n4,100\n").unwrap();
    std::fs::write(dir.path().join("bad3.csv"), "1,10\n2,50\n4,90\n").unwrap();
    std::fs::write(dir.path().join("bad4.toml"), "sieves_mm = [1, 2]\npassing_pct = [5, 100]\ncolour = 3\n")
        .unwrap();
    std::fs::write(dir.path().join("bad5.csv"), "1,10\n2,abc\n").unwrap();
    for (args, needle) in [
        (&["grading", "show", "bad1.csv"][..], "sieves_mm[1]"),
        (&["grading", "show", "bad2.csv"], "passing_pct[1]"),
        (&["grading", "show", "bad3.csv"], "passing_pct[2]"),
        (&["grading", "show", "bad4.toml"], "colour"),
        (&["grading", "show", "bad5.csv"], "bad5.csv:2"),
        (&["grading", "show", "B17"], "grading"),
        (&["grading", "show", "missing.csv"], "missing.csv"),
        (&["aggregate", "--grading", "bad2.csv", "--fill", "cube:100"], "passing_pct[1]"),
        (&["aggregate", "--fill", "cube:0"], "fill"),
        (&["aggregate", "--fill", "sphere:10"], "fill"),
        (&["aggregate", "--fill", "cube:100", "--phi", "1.2"], "phi"),
        (&["aggregate", "--fill", "cube:100", "--cut-mm", "0.1"], "cut-mm"),
        (&["aggregate", "--fill", "cube:100", "--density", "0"], "density"),
        (&["aggregate", "--fill", "cube:100", "--seed", "-1"], "--seed"),
        (&["aggregate", "--grading", "B16"], "--fill"),
        (&["aggregate", "--fill", "cube:100", "--volume-mm3", "5"], "--volume-mm3"),
    ] {
        let err = vspec_fails(dir.path(), args);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert!(!dir.path().join("specimens").exists(), "a refused command must not create a store");
}
