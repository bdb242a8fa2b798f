//! `vspec bench`: the pour workload and the neighbour-search scaling benchmark, small.

use crate::{tempdir, vspec_fails, vspec_json};

#[test]
fn a_small_pour_reports_every_key_and_the_same_state_on_one_and_two_threads() {
    let dir = tempdir();
    let args = ["bench", "pour", "--n", "400", "--steps", "400"];
    let one = vspec_json(dir.path(), &[&args[..], &["--threads", "1"]].concat());
    for key in [
        "n",
        "steps",
        "loop_s",
        "particle_steps_per_s",
        "rebuilds",
        "peak_rss_mib",
        "kib_per_particle",
        "z95_mm",
        "phi_core",
        "contacts_per_particle",
        "ke_per_particle_mj",
        "state_sha256",
    ] {
        assert!(!one[key].is_null(), "missing {key}: {one}");
    }
    assert_eq!(one["n"], 400);
    assert_eq!(one["steps"], 400);
    let two = vspec_json(dir.path(), &[&args[..], &["--threads", "2"]].concat());
    assert_eq!(one["state_sha256"], two["state_sha256"]);
    let volume = vspec_json(dir.path(), &[&args[..], &["--law", "volume"]].concat());
    assert_ne!(volume["state_sha256"], one["state_sha256"]);
    let err = vspec_fails(dir.path(), &[&args[..], &["--dt-ms", "1"]].concat());
    assert!(err.contains("dt-ms"), "{err}");
    let err = vspec_fails(dir.path(), &["bench", "pour", "--init", "missing.txt"]);
    assert!(err.contains("missing.txt"), "{err}");
}

#[test]
fn the_grid_benchmark_lists_each_n() {
    let dir = tempdir();
    let v = vspec_json(dir.path(), &["bench", "grid", "--n", "1000,4000", "--repeats", "1"]);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["n"], 4000);
    assert!(rows[1]["pairs_per_particle"].as_f64().unwrap() > 0.5);
    assert!(rows[0]["d_max_mm"].as_f64().unwrap() <= 16.0);
}
