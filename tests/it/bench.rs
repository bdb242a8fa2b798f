//! `vspec bench`: the pour workload, the neighbour-search scaling benchmark and the cured
//! material, small.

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
        "split_s",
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
    // vspec runs with its allocator settings (src/bin/vspec/main.rs, TUNABLES).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    assert_eq!(one["glibc_tunables"], "glibc.malloc.mmap_threshold=65536:glibc.malloc.trim_threshold=65536");
    assert_eq!(one["steps"], 400);
    // One split a run of 1,000 steps, the last the loop's time.
    assert_eq!(one["split_s"].as_array().map(Vec::len), Some(1), "{one}");
    assert_eq!(one["split_s"][0], one["loop_s"]);
    let longer =
        vspec_json(dir.path(), &["bench", "pour", "--n", "100", "--steps", "2500", "--threads", "1"]);
    let split: Vec<f64> = longer["split_s"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    assert_eq!(split.len(), 3, "{longer}");
    assert!(split.windows(2).all(|w| w[0] <= w[1]) && split[0] > 0.0, "{split:?}");
    assert_eq!(longer["split_s"][2], longer["loop_s"]);
    let none = vspec_json(dir.path(), &["bench", "pour", "--n", "100", "--steps", "0", "--threads", "1"]);
    assert_eq!(none["split_s"].as_array().map(Vec::len), Some(0), "{none}");
    assert_eq!(none["particle_steps_per_s"], 0.0, "{none}");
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

#[test]
fn bench_cured_times_the_stages_reuses_the_stored_specimen_and_stores_no_result() {
    let dir = tempdir();
    let small = ["--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x100", "--seed", "3"];
    let args = [&["bench", "cured", "--formwork", "cube:30", "--case", "tension"], &small[..]].concat();
    let first = vspec_json(dir.path(), &args);
    assert_eq!(first["pack"]["stored"], false, "{first}");
    assert_eq!(first["cure"]["stored"], false, "{first}");
    // The specimen is the ordinary pipeline's: the same draw gives the same aggregate id.
    let agg = vspec_json(dir.path(), &[&["aggregate"], &small[..]].concat());
    assert_eq!(first["aggregate"], agg["id"], "{first}");
    let n = first["spheres"].as_f64().unwrap();
    let bonds = first["bonds"].as_f64().unwrap();
    let (steps, load_s) = (first["load_steps"].as_f64().unwrap(), first["load_s"].as_f64().unwrap());
    assert!(n > 100.0 && bonds > n && steps > 1000.0 && load_s > 0.0, "{first}");
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(first["particle_steps_per_s"].as_f64().unwrap(), n * steps / load_s) < 1e-12);
    // `bonds` are the cure's; the load's bond-steps count its own bonds at the start: the same.
    assert!(rel(first["bond_steps_per_s"].as_f64().unwrap(), bonds * steps / load_s) < 1e-12);
    let peak = first["peak_stress_mpa"].as_f64().unwrap();
    assert!(peak > 0.0 && first["strain_at_peak"].as_f64().unwrap() > 0.0, "{first}");
    assert_eq!(first["case"], "tension");
    assert_eq!(first["threads"], 1);
    // Again on two threads: the stored specimen, and the same load run to the bit.
    let again = vspec_json(dir.path(), &[&args[..], &["--threads", "2"]].concat());
    assert_eq!(again["pack"]["stored"], true, "{again}");
    assert_eq!(again["cure"]["stored"], true, "{again}");
    for key in ["aggregate", "bonds", "load_steps", "peak_stress_mpa", "strain_at_peak", "broken"] {
        assert_eq!(first[key], again[key], "{key}");
    }
    assert_eq!(first["cure"]["id"], again["cure"]["id"]);
    assert_eq!(again["threads"], 2);
    // Only the specimen: found, and no load's keys.
    let only = vspec_json(dir.path(), &[&args[..], &["--specimen-only"]].concat());
    assert_eq!(only["cure"]["id"], first["cure"]["id"]);
    assert!(only.get("load_steps").is_none() && only.get("case").is_none(), "{only}");
    let rel_total = rel(only["total_s"].as_f64().unwrap(), first["total_s"].as_f64().unwrap() - load_s);
    assert!(rel_total < 1e-9, "{only}");
    let results = vspec_json(dir.path(), &["catalog", "--kind", "result"]);
    assert_eq!(results.as_array().map(Vec::len), Some(0), "a benchmark stores no result: {results}");
    let err = vspec_fails(dir.path(), &["bench", "cured", "--cut-mm", "0"]);
    assert!(err.contains("cut-mm"), "{err}");
    let err = vspec_fails(dir.path(), &["bench", "cured", "--case", "nothere.toml"]);
    assert!(err.contains("nothere.toml"), "{err}");
    let err = vspec_fails(dir.path(), &["bench", "cured", "--material", "C99/99"]);
    assert!(err.contains("C99/99"), "{err}");
}

#[test]
fn a_monotonic_load_reports_progress_from_its_first_two_thousand_steps_on() {
    use vspec::runner::bench::{self, CuredBench, Progress};
    let dir = tempdir();
    let store = vspec::store::Store::open(dir.path()).unwrap();
    let mut runner = vspec::runner::Runner::new(store, vspec::runner::Policy::default());
    let b = CuredBench {
        grading: "B8".into(),
        cut_mm: 4.0,
        formwork: "cube:30".into(),
        fill: Some("box:30x30x100".into()),
        seed: 3,
        case: vspec::runner::calibration::cases().unwrap().0,
        ..CuredBench::standard().unwrap()
    };
    let (mut times, mut first) = (Vec::new(), None);
    let (mut pack, mut cure) = (|_: &vspec::pack::Progress| {}, |_: &vspec::cure::Progress| {});
    let mut load = |p: &vspec::load::Progress| {
        first.get_or_insert(p.fraction);
        times.push(p.sample.t_ms)
    };
    let r = bench::run(&mut runner, &b, true, Progress { pack: &mut pack, cure: &mut cure, load: &mut load })
        .unwrap();
    let l = r.load.unwrap();
    // The load says it has begun before its settling, at 0.
    assert_eq!((first, times[0]), (Some(0.0), 0.0));
    // The branch's clock starts after the settling: its first own report is at most 2,000
    // steps in, and there is one at least every 2,000 steps of the run.
    let step_ms = 2000.0 * l.dt_ms * (1.0 + 1e-9);
    assert!(times[1] > 0.0 && times[1] <= step_ms, "first report of the branch at {} ms", times[1]);
    for w in times.windows(2) {
        assert!(w[1] > w[0] && w[1] - w[0] <= step_ms, "reports at {} and {} ms", w[0], w[1]);
    }
    assert!(times.len() >= 5, "{} reports", times.len());
}
