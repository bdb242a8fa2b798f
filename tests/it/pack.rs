//! Packing through the CLI: the three B16 clones of issue 5 (inside, Cavalieri within 1 %,
//! φ_bulk, the same ids on 1 and 2 threads), bad input that stores nothing, and export.

use std::path::Path;

use serde_json::Value;

use crate::{tempdir, vspec, vspec_fails, vspec_json};

/// B16, cut 4 mm, enough for a 100 × 100 × 200 mm box at φ 0.70: about 4,000 spheres.
fn b16_cut4(dir: &Path) -> String {
    let a = vspec_json(
        dir,
        &["aggregate", "--grading", "B16", "--cut-mm", "4", "--fill", "box:100x100x200", "--seed", "42"],
    );
    a["id"].as_str().unwrap().to_string()
}

fn clones_on(threads: &str) -> (tempfile::TempDir, String, Value) {
    let dir = tempdir();
    let agg = b16_cut4(dir.path());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(["clones", "--aggregate", &agg, "--area-mm2", "10000", "--seed", "1", "--json"])
        .current_dir(dir.path())
        .env_remove("VSPEC_STORE")
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    (dir, agg, v)
}

#[test]
fn three_b16_clones_stay_inside_fill_to_one_height_and_repeat_on_any_thread_count() {
    let (dir, agg, one) = clones_on("1");
    let ids: Vec<String> =
        ["cube", "cylinder", "prism"].iter().map(|s| one["ids"][s].as_str().unwrap().to_string()).collect();
    for s in one["specimens"].as_array().unwrap() {
        assert_eq!(s["lost"], 0);
        assert_eq!(s["aggregate"], agg.as_str());
        let phi = s["phi_bulk"].as_f64().unwrap();
        assert!((0.62..=0.72).contains(&phi), "{}: φ_bulk {phi}", s["formwork"]["spec"]);
        assert!((s["formwork"]["area_mm2"].as_f64().unwrap() - 1e4).abs() < 1e-6);
        // h/d: the fill height over the narrowest width (the cube's side, the cylinder's diameter).
        let fill = s["fill_height_mm"].as_f64().unwrap();
        let width = match s["formwork"]["shape"].as_str().unwrap() {
            "cube" => 100.0,
            "cylinder" => (4e4 / std::f64::consts::PI).sqrt(),
            _ => fill / s["h_over_d"].as_f64().unwrap(),
        };
        assert!((s["h_over_d"].as_f64().unwrap() - fill / width).abs() < 1e-9, "{s}");
        for key in [
            "fill_height_mm",
            "phi_global",
            "coordination",
            "max_overlap_rel",
            "settle_ms",
            "steps",
            "wall_s",
        ] {
            assert!(s[key].is_number(), "{key}");
        }
    }
    // Every particle inside its formwork, read back from the stored positions.
    for (id, shape) in ids.iter().zip(["cube", "cylinder", "prism"]) {
        let csv = dir.path().join(format!("{shape}.csv"));
        let out = vspec(dir.path(), &["export", id, "--csv", csv.to_str().unwrap()]);
        assert!(out.status.success());
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), "id,x_mm,y_mm,z_mm,d_mm,m_g");
        let f = vspec::geometry::formwork::Formwork::parse(
            one["specimens"].as_array().unwrap().iter().find(|s| s["id"] == id.as_str()).unwrap()["formwork"]
                ["spec"]
                .as_str()
                .unwrap(),
        )
        .unwrap();
        let mut n = 0;
        for l in lines {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            assert!(f.section.inside_distance(v[1], v[2]) > 0.0 && v[3] > 0.0, "{shape}: {l}");
            n += 1;
        }
        assert_eq!(n, one["specimens"][0]["count"].as_u64().unwrap());
    }
    let cmp = vspec_json(dir.path(), &["compare", &ids[0], &ids[1], &ids[2]]);
    assert_eq!(cmp["same_aggregate"], true);
    assert!(cmp["max_rel_height_diff"].as_f64().unwrap() <= 0.01, "{cmp}");
    assert_eq!(cmp["pass"], true);
    assert_eq!(cmp["specimens"].as_array().unwrap().len(), 3);
    // The tolerance is on each height against the first's (docs/REFERENCE.md §5); the spread
    // between any two is reported beside it.
    let h: Vec<f64> =
        cmp["specimens"].as_array().unwrap().iter().map(|s| s["fill_height_mm"].as_f64().unwrap()).collect();
    let from_first = h.iter().map(|x| (x / h[0] - 1.0).abs()).fold(0.0, f64::max);
    let (lo, hi) = (h.iter().copied().fold(f64::INFINITY, f64::min), h.iter().copied().fold(0.0, f64::max));
    assert!((cmp["max_rel_height_diff"].as_f64().unwrap() - from_first).abs() < 1e-12, "{cmp}");
    assert!((cmp["rel_height_range"].as_f64().unwrap() - (hi / lo - 1.0)).abs() < 1e-12, "{cmp}");
    assert_eq!(cmp["reference"], ids[0].as_str());
    // One specimen per section: the statistics come from the sub-slabs, the systematic part is
    // the whole difference.
    assert_eq!(cmp["shapes"].as_array().unwrap().len(), 3);
    assert_eq!(cmp["statistical_basis"], "sub-slabs");
    // The wiring: compare reads each report's φ_slab error and core margin and propagates the
    // error to the height (m/H). Whether that estimate is right is a question for replicates,
    // which this 756-sphere fixture is too small to answer (docs/PACKING.md, "Clones over six
    // seeds", checks it on 18 B16 specimens against six seeds' spread).
    let worst = cmp["specimens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let rel = s["phi_slab_stat_rel"].as_f64().unwrap() * s["core_margin_mm"].as_f64().unwrap()
                / s["fill_height_mm"].as_f64().unwrap();
            assert!((s["height_stat_rel"].as_f64().unwrap() - rel).abs() < 1e-15, "{s}");
            rel
        })
        .fold(0.0, f64::max);
    assert!((cmp["statistical_rel"].as_f64().unwrap() - 2f64.sqrt() * worst).abs() < 1e-15, "{cmp}");
    assert_eq!(cmp["systematic_rel"], cmp["max_rel_height_diff"]);
    // The same ids on two threads, in another store.
    let (_dir2, _, two) = clones_on("2");
    assert_eq!(one["ids"], two["ids"]);
}

#[test]
fn bad_formworks_areas_shapes_and_ids_fail_in_one_line_and_store_nothing() {
    let dir = tempdir();
    let a = vspec_json(
        dir.path(),
        &["aggregate", "--grading", "B16", "--cut-mm", "4", "--fill", "cube:60", "--seed", "1"],
    );
    let agg = a["id"].as_str().unwrap();
    let count = || vspec_json(dir.path(), &["catalog"]).as_array().unwrap().len();
    for (args, needle) in [
        (vec!["pack", "--aggregate", agg, "--formwork", "cube:40"], "3 D_max"),
        (vec!["pack", "--aggregate", agg, "--formwork", "sphere:50"], "formwork"),
        (
            vec!["pack", "--aggregate", agg, "--formwork", "prism:poly:0,0;100,0;50,20;100,100;0,100"],
            "convex",
        ),
        (vec!["pack", "--aggregate", "0123456789abcdef", "--formwork", "cube:100"], "0123456789abcdef"),
        (vec!["pack", "--aggregate", agg, "--formwork", "cube:100", "--k-mpa", "-1"], "k-mpa"),
        (vec!["pack", "--aggregate", agg, "--formwork", "cube:100"], "3 D_max"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "0"], "area-mm2"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "-100"], "area-mm2"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "10000", "--shapes", "cube,blob"], "blob"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "10000", "--prism", "star:5"], "regular:N"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "1000"], "3 D_max"),
        (vec!["clones", "--aggregate", agg, "--area-mm2", "10000", "--replicates", "0"], "replicates = 0"),
        (
            vec![
                "clones",
                "--aggregate",
                agg,
                "--area-mm2",
                "10000",
                "--seed",
                "18446744073709551615",
                "--replicates",
                "2",
            ],
            "overflows",
        ),
        (vec!["compare", agg, agg], "packed specimen"),
    ] {
        let err = vspec_fails(dir.path(), &args);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(count(), 1, "{args:?} stored something");
    }
}

#[test]
fn replicate_clone_sets_give_compare_the_statistics_of_each_section() {
    let dir = tempdir();
    let (agg, _) = crate::cube30_packed(dir.path());
    let args =
        ["clones", "--aggregate", &agg, "--area-mm2", "900", "--shapes", "cube,cylinder", "--seed", "1"];
    let mut more = args.to_vec();
    more.extend(["--replicates", "2"]);
    let r = vspec_json(dir.path(), &more);
    let reps = r["replicates"].as_array().unwrap();
    assert_eq!(reps.len(), 2);
    assert_eq!((reps[0]["seed"].as_u64(), reps[1]["seed"].as_u64()), (Some(1), Some(2)));
    // The first set is the plain command's (the cube's pack is the fixture's, found again).
    assert_eq!(r["ids"], reps[0]["ids"]);
    assert_eq!(vspec_json(dir.path(), &args)["ids"], r["ids"]);
    assert_ne!(reps[0]["ids"]["cube"], reps[1]["ids"]["cube"]);
    let ids: Vec<&str> = reps
        .iter()
        .flat_map(|s| [s["ids"]["cube"].as_str().unwrap(), s["ids"]["cylinder"].as_str().unwrap()])
        .collect();
    let mut cmp_args = vec!["compare"];
    cmp_args.extend(&ids);
    cmp_args.push("--json");
    // Exit 1 on FAIL: 756 spheres in a 30 mm section may well differ by more than 1 %.
    let out = crate::vspec(dir.path(), &cmp_args);
    let cmp: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(out.status.success(), cmp["pass"] == true);
    assert_eq!(cmp["statistical_basis"], "replicates");
    let heights: Vec<f64> =
        cmp["specimens"].as_array().unwrap().iter().map(|s| s["fill_height_mm"].as_f64().unwrap()).collect();
    let shapes = cmp["shapes"].as_array().unwrap();
    assert_eq!(shapes.len(), 2);
    // Cube then cylinder, each the mean and sample spread of its two heights.
    for (k, g) in shapes.iter().enumerate() {
        let (a, b) = (heights[k], heights[k + 2]);
        assert_eq!(g["count"], 2);
        assert!((g["fill_height_mm"].as_f64().unwrap() - (a + b) / 2.0).abs() < 1e-9, "{g}");
        let sd = (a - b).abs() / 2f64.sqrt() / ((a + b) / 2.0);
        assert!((g["sd_rel"].as_f64().unwrap() - sd).abs() < 1e-12, "{g}");
    }
    // Seeds differ, so the spread is real, and small against the fill (a few tenths of a %
    // for 756 spheres is expected; a bug that packed one seed twice would give 0).
    let stat = cmp["statistical_rel"].as_f64().unwrap();
    assert!(stat > 0.0 && stat < 0.05, "{cmp}");
}

#[test]
fn a_packed_specimen_exports_to_vtk_for_paraview() {
    let dir = tempdir();
    let a = vspec_json(
        dir.path(),
        &["aggregate", "--grading", "A8", "--cut-mm", "2", "--fill", "cylinder:40x60", "--seed", "3"],
    );
    let p = vspec_json(
        dir.path(),
        &["pack", "--aggregate", a["id"].as_str().unwrap(), "--formwork", "cylinder:40"],
    );
    let id = p["id"].as_str().unwrap();
    let n = p["count"].as_u64().unwrap() as usize;
    let vtk = dir.path().join("s.vtk");
    let out = vspec(dir.path(), &["export", &id[..10], "--vtk", vtk.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&vtk).unwrap();
    assert!(text.contains(&format!("POINTS {n} double")) && text.contains("SCALARS diameter_mm double 1"));
    // Packing it again finds the stored specimen.
    let again = vspec_json(
        dir.path(),
        &["pack", "--aggregate", a["id"].as_str().unwrap(), "--formwork", "cylinder:40"],
    );
    assert_eq!((again["id"].as_str(), again["already_stored"].as_bool()), (Some(id), Some(true)));
}

#[test]
fn a_set_drawn_for_the_formwork_fills_it_to_its_nominal_height() {
    let dir = tempdir();
    // docs/PACKING.md, "Nominal height": within D_max/2 of the height, D_max = 8 mm for B8.
    let args = ["pack", "--grading", "B8", "--cut-mm", "4", "--formwork", "cube:40", "--aggregate-seed", "3"];
    let cube = vspec_json(dir.path(), &args);
    let h = cube["fill_height_mm"].as_f64().unwrap();
    assert!((h - 40.0).abs() <= 4.0, "a cube:40 filled to {h} mm");
    assert!((cube["h_over_d"].as_f64().unwrap() - h / 40.0).abs() < 1e-12);
    let passes = cube["nominal"]["passes"].as_array().unwrap();
    assert_eq!(passes.last().unwrap()["packed"], cube["id"]);
    // The draw is the ordinary seeded, mass-correct one: its sphere volume is φ·A·H.
    let agg = passes.last().unwrap()["aggregate"].as_str().unwrap();
    let shown = vspec_json(dir.path(), &["show", agg]);
    let a = &shown["meta"]["analysis"];
    let phi = passes.last().unwrap()["phi"].as_f64().unwrap();
    let target = phi * 40.0 * 40.0 * 40.0;
    let got = a["volume_mm3"].as_f64().unwrap();
    assert!(got >= target && got < target + 4.0 / 3.0 * std::f64::consts::PI * 64.0, "{got} vs {target}");
    // A rerun computes nothing.
    let again = vspec_json(dir.path(), &args);
    assert_eq!(again["id"], cube["id"]);
    assert_eq!(again["already_stored"], true);
    // A cylinder says how tall; a taller one is filled to it too.
    let err =
        vspec_fails(dir.path(), &["pack", "--grading", "B8", "--cut-mm", "4", "--formwork", "cylinder:40"]);
    assert!(err.contains("height-mm") && err.contains("cylinder:40"), "{err}");
    let tall = vspec_json(
        dir.path(),
        &["pack", "--grading", "B8", "--cut-mm", "4", "--formwork", "cylinder:40", "--height-mm", "70"],
    );
    let h = tall["fill_height_mm"].as_f64().unwrap();
    assert!((h - 70.0).abs() <= 4.0, "a cylinder:40 filled to {h} mm of 70");
}
