//! `vspec spall1d`: the paper's §2 results, the output files and bad input.

use std::fs::File;

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::Value;

use crate::{tempdir, vspec, vspec_fails, vspec_json};

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

fn crack_x(v: &Value) -> Vec<f64> {
    v["cracks"].as_array().unwrap().iter().map(|c| f(&c["x_mm"])).collect()
}

#[test]
fn defaults_give_a_few_large_fragments_and_the_first_crack_at_the_reference_place_and_time() {
    let dir = tempdir();
    let v = vspec_json(dir.path(), &["spall1d"]);
    let c = &v["constants"];
    // docs/REFERENCE.md §1.2, to 6 significant digits.
    for (key, want) in [
        ("lambda0", 1.113553e-4),
        ("a_mm", 1.000111),
        ("m_s_g", 4.712389),
        ("f_max_n", 8050.33),
        ("k_n_per_mm", 7.22861e7),
        ("c_mm_per_ms", 3926.41),
    ] {
        let got = f(&c[key]);
        assert!(((got - want) / want).abs() < 5e-6, "{key} = {got}, want {want}");
    }
    assert!((f(&c["dt_crit_ms"]) - 2.5533e-4).abs() < 5e-9);
    assert_eq!(v["steps"], 28_000);
    // The reference implementation's regression target (docs/REFERENCE.md §1.6–1.7): bond 85
    // at 0.37775 ms, to the step.
    let first = &v["cracks"][0];
    assert_eq!(first["bond"], 85, "first crack {first}");
    assert!((f(&first["t_ms"]) - 0.37775).abs() < 1e-9, "first crack at {} ms", first["t_ms"]);
    let sizes: Vec<u64> =
        v["fragment_sizes"].as_array().unwrap().iter().map(|s| s.as_u64().unwrap()).collect();
    assert_eq!(sizes.iter().sum::<u64>(), 200);
    assert_eq!(v["fragments"].as_u64().unwrap() as usize, sizes.len());
    let large = sizes.iter().filter(|&&s| s >= 10).count();
    assert!((2..=3).contains(&large), "fragment sizes {sizes:?}");
    assert_eq!(v["large_fragments"].as_u64().unwrap() as usize, large);
    // Cracks are listed in time order.
    let times: Vec<f64> = v["cracks"].as_array().unwrap().iter().map(|c| f(&c["t_ms"])).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]));
    // The fragments fly apart: each is slower than the next one, towards the free end.
    let speeds: Vec<f64> = v["fragment_velocities_mm_per_ms"].as_array().unwrap().iter().map(f).collect();
    assert!(speeds.first().unwrap() < speeds.last().unwrap());
}

#[test]
fn a_slightly_shorter_ramp_gives_three_fragments_with_cracks_near_70_and_100_mm() {
    let dir = tempdir();
    let v = vspec_json(dir.path(), &["spall1d", "--ramp-ms", "0.350", "--dt-ms", "0.0001"]);
    assert_eq!(v["fragments"], 3, "{}", v["fragment_sizes"]);
    let x = crack_x(&v);
    assert_eq!(x.len(), 2, "cracks at {x:?}");
    assert!((x[0] - 70.0).abs() < 8.0 && (x[1] - 100.0).abs() < 10.0, "cracks at {x:?}");
}

#[test]
fn a_config_file_takes_the_flag_names_and_flags_win() {
    let dir = tempdir();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, "ramp-ms = 0.350\ndt-ms = 0.0001\nt-end-ms = 1.0\nn = 200\n").unwrap();
    let from_file = vspec_json(dir.path(), &["spall1d", "--config", "run.toml"]);
    let from_flags =
        vspec_json(dir.path(), &["spall1d", "--ramp-ms", "0.350", "--dt-ms", "0.0001", "--t-end-ms", "1"]);
    assert_eq!(from_file, from_flags);
    let overridden = vspec_json(dir.path(), &["spall1d", "--config", "run.toml", "--t-end-ms", "0.5"]);
    assert_eq!(overridden["params"]["t_end_ms"], 0.5);
    assert_eq!(overridden["params"]["ramp_ms"], 0.35);

    std::fs::write(&cfg, "ramp-ms = 0.35\nlenght-mm = 200\n").unwrap();
    let err = vspec_fails(dir.path(), &["spall1d", "--config", "run.toml"]);
    assert!(err.contains("lenght-mm") && err.contains(":2:"), "{err}");
    std::fs::write(&cfg, "length-mm = \"long\"\n").unwrap();
    let err = vspec_fails(dir.path(), &["spall1d", "--config", "run.toml"]);
    assert!(err.contains("length-mm"), "{err}");
}

#[test]
fn bad_input_is_one_line_that_names_the_parameter() {
    let dir = tempdir();
    for (args, name) in [
        (&["--length-mm", "0"][..], "length-mm"),
        (&["--length-mm", "-5"], "length-mm"),
        (&["--diameter-mm", "0"], "diameter-mm"),
        (&["--density", "0"], "density"),
        (&["--dt-ms", "-1"], "dt-ms"),
        (&["--t-end-ms", "0"], "t-end-ms"),
        (&["--ramp-ms", "-0.1"], "ramp-ms"),
        (&["--n", "1"], "n = 1"),
        (&["--n", "-3"], "n = -3"),
        (&["--sigma-max-mpa", "37000"], "sigma-max-mpa"),
        (&["--e-mpa", "abc"], "--e-mpa"),
        (&["--n", "2.5"], "--n"),
        (&["--every-ms", "0", "--out", "o"], "every-ms"),
    ] {
        let mut all = vec!["spall1d"];
        all.extend_from_slice(args);
        let err = vspec_fails(dir.path(), &all);
        assert!(err.contains(name), "{args:?}: {err}");
    }
    assert!(!dir.path().join("o").exists(), "a failed run must not leave output behind");
}

#[test]
fn a_step_at_or_above_the_stability_limit_is_refused_naming_both_values() {
    let dir = tempdir();
    let err = vspec_fails(dir.path(), &["spall1d", "--dt-ms", "0.00026"]);
    assert!(err.contains("dt-ms = 0.00026 ms") && err.contains("2.553"), "{err}");
}

#[test]
fn out_writes_the_series_and_the_spacetime_picture() {
    let dir = tempdir();
    let v = vspec_json(dir.path(), &["spall1d", "--t-end-ms", "1", "--out", "run", "--every-ms", "0.02"]);
    let series = dir.path().join("run/series.parquet");
    let reader =
        ParquetRecordBatchReaderBuilder::try_new(File::open(&series).unwrap()).unwrap().build().unwrap();
    let mut rows = 0;
    let mut names = Vec::new();
    let mut t_last = 0.0;
    for batch in reader {
        let batch = batch.unwrap();
        names = batch.schema().fields().iter().map(|f| f.name().clone()).collect();
        rows += batch.num_rows();
        let t = batch.column(0).as_any().downcast_ref::<arrow_array::Float64Array>().unwrap();
        t_last = t.value(t.len() - 1);
    }
    assert_eq!(names, ["t_ms", "segment", "x_mm", "v_mm_per_ms", "strain"]);
    assert_eq!(rows, 51 * 200, "51 samples (0, 0.02, …, 1 ms) of 200 segments");
    assert!((t_last - 1.0).abs() < 1e-9);
    let png = std::fs::read(dir.path().join("run/spacetime.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1000);
    assert_eq!(v["files"]["series"].as_str().unwrap(), "run/series.parquet");
}

#[test]
fn the_readable_summary_gives_the_same_fragments_with_units() {
    let dir = tempdir();
    let out = vspec(dir.path(), &["spall1d", "--t-end-ms", "1"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("F_max = 8050.33 N"), "{text}");
    assert!(text.contains("fragments at t = 1 ms"), "{text}");
    assert!(text.contains("mm/ms"), "{text}");
}
