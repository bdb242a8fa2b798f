//! Curing and load cases through the CLI on a small B8 specimen (about 2,100 spheres), made
//! once and copied into each test: shape after stripping and Fig. 7's abrupt activation, then
//! one test per load kind, the same ids on 1 and 2 threads, and bad input that stores nothing.

use std::path::Path;

use serde_json::Value;
use vspec::runner::calibration;

use crate::{tempdir, vspec, vspec_fails, vspec_json};

/// B8 cut 2 on a 50 × 50 mm² section, packed: about 2,100 spheres, 28 mm high.
fn small_packed(dir: &Path) -> String {
    let a = vspec_json(
        dir,
        &["aggregate", "--grading", "B8", "--cut-mm", "2", "--fill", "box:50x50x60", "--seed", "1"],
    );
    let agg = a["id"].as_str().unwrap();
    let p = vspec_json(dir, &["pack", "--aggregate", agg, "--formwork", "cube:50", "--seed", "1"]);
    p["id"].as_str().unwrap().to_string()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// `vspec … --json` in `dir` with RAYON_NUM_THREADS = `threads`.
fn json_on(dir: &Path, threads: &str, args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(&all)
        .current_dir(dir)
        .env_remove("VSPEC_STORE")
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap();
    assert!(out.status.success(), "{all:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"))
}

fn catalog_len(dir: &Path) -> usize {
    vspec_json(dir, &["catalog"]).as_array().unwrap().len()
}

/// The shared specimen of the tests below, made once: the packed id, the cured id, a store
/// with both, and a copy of the store from before curing.
struct Fixture {
    packed: String,
    cured: String,
    cure_json: Value,
    store: tempfile::TempDir,
    uncured: tempfile::TempDir,
}

fn fixture() -> &'static Fixture {
    static F: std::sync::OnceLock<Fixture> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let store = tempdir();
        let packed = small_packed(store.path());
        let uncured = tempdir();
        copy_dir(&store.path().join("specimens"), &uncured.path().join("specimens"));
        let cure_json = json_on(store.path(), "1", &["cure", &packed]);
        let cured = cure_json["id"].as_str().unwrap().to_string();
        Fixture { packed, cured, cure_json, store, uncured }
    })
}

/// A private copy of the fixture's store (cured specimen included), and the cured id.
fn cured_copy() -> (tempfile::TempDir, String) {
    let f = fixture();
    let dir = tempdir();
    copy_dir(&f.store.path().join("specimens"), &dir.path().join("specimens"));
    (dir, f.cured.clone())
}

/// Runs the case `toml` (written to `name`.toml) on `id` in `dir` on `threads` threads.
fn load_case(dir: &Path, threads: &str, id: &str, name: &str, toml: &str) -> Value {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, toml).unwrap();
    json_on(dir, threads, &["load", id, "--case", file.to_str().unwrap()])
}

#[test]
fn curing_keeps_the_shape_abrupt_activation_cracks_and_the_id_repeats_on_two_threads() {
    let f = fixture();
    let (d, cured) = (f.store.path(), &f.cure_json);
    // Curing with the default slow ramp: bonds form, the specimen shrinks and keeps its shape.
    assert_eq!(cured["keeps_shape"], true, "{cured}");
    assert!(num(cured, "max_deformation_mm") < 0.01 * num(cured, "d_min_mm"));
    let (before, after, lost) =
        (num(cured, "contacts_before"), num(cured, "contacts_after"), num(cured, "contacts_lost"));
    assert!(after > before && lost < 0.05 * after, "{cured}");
    assert!(num(cured, "shrinkage_axial") > 0.0 && num(cured, "shrinkage_lateral") > 0.0);
    // Fig. 7: switching cohesion on at once cracks the specimen: several times the losses.
    let scratch = tempdir();
    copy_dir(&d.join("specimens"), &scratch.path().join("specimens"));
    let abrupt = json_on(scratch.path(), "1", &["cure", &f.packed, "--ramp-ms", "0"]);
    assert!(num(&abrupt, "contacts_lost") > 3.0 * lost, "abrupt {} vs slow {lost}", abrupt["contacts_lost"]);
    // keeps_shape judges the held body (≥ 3 bonds); the loose rest is a small share of a well
    // cured specimen and far larger in the cracked one.
    let loose = num(cured, "loose_particles");
    assert!(loose > 0.0 && loose < 0.1 * num(cured, "count"), "{cured}");
    assert!(num(&abrupt, "loose_particles") > 1.5 * loose, "{abrupt}");
    // The same cured id on two threads, in a copy of the store made before curing.
    let twin = tempdir();
    copy_dir(&f.uncured.path().join("specimens"), &twin.path().join("specimens"));
    let cured2 = json_on(twin.path(), "2", &["cure", &f.packed]);
    assert_eq!(cured2["id"], f.cure_json["id"]);
    assert_eq!(cured2["already_stored"], false);
}

#[test]
fn tension_is_linear_then_softens_quasi_statically_and_repeats_on_two_threads() {
    let (dir, id) = cured_copy();
    let d = dir.path();
    let t = load_case(d, "1", &id, "tension", "kind = \"tension\"\n");
    assert!(num(&t, "peak_stress_mpa") > 0.0 && num(&t, "r2_linear") >= 0.99, "{t}");
    assert_eq!(t["ended_by"], "stop_fraction");
    assert!(num(&t, "broken") > num(&t, "broken_at_peak"));
    // Quasi-static: on a 934-sphere box the peak moves by < 0.7 % and E by < 0.1 % beyond 80
    // transits (docs/LOAD_CASES.md, "Rate convergence").
    assert!(num(&t, "transits_to_peak") >= 50.0, "the default rate is not quasi-static: {t}");
    for key in ["keeps_shape", "fragments", "stages"] {
        assert!(t.get(key).is_none(), "tension reports {key}, which does not apply: {t}");
    }
    for png in ["stress_strain_png", "cracks_png"] {
        assert!(d.join(t[png].as_str().unwrap()).exists(), "{png}");
    }
    let (twin, _) = cured_copy();
    let t2 = load_case(twin.path(), "2", &id, "tension", "kind = \"tension\"\n");
    assert_eq!(t2["id"], t["id"]);
    // A second run is a lookup.
    assert_eq!(load_case(d, "1", &id, "tension", "kind = \"tension\"\n")["already_stored"], true);
}

#[test]
fn splitting_cracks_the_loaded_plane_at_about_the_tensile_strength() {
    let (dir, id) = cured_copy();
    let d = dir.path();
    // The cube on its side between strips on two opposite faces (EN 12390-6 allows cubes).
    // Twice the default rate and to 3 % only, to keep the test short: the peak comes at 2.5 %.
    let case = "kind = \"splitting\"\ntransits_per_bond_strain = 100\nmax_strain = 0.03\n";
    let s = load_case(d, "1", &id, "splitting", case);
    let (l, dia) = (num(&s, "length_mm"), num(&s, "diameter_mm"));
    let fsp = num(&s, "splitting_strength_mpa");
    // The strips hold particles; turned on its side, the 50 mm cube is 50 mm across, and its
    // length along the strips is the height the axial cases measure upright.
    assert!(num(&s, "strip_particles") >= 4.0 && (dia - 50.0).abs() < 1.0, "{s}");
    // The split: most broken bonds lie in the middle third across the loaded plane, away from
    // the strips, a band of under a third of the specimen.
    assert!(num(&s, "broken") > 0.0 && num(&s, "broken_in_split_share") > 0.5, "{s}");
    // Brazilian theory: the centre's tension is 2F/(π L d), so the splitting strength is close
    // to the direct tensile strength (concrete: f_ct ≈ 0.9 f_ct,sp, EN 1992-1-1 3.1.2(8)).
    let t = load_case(d, "1", &id, "tension", "kind = \"tension\"\n");
    assert!((l - num(&t, "h0_mm")).abs() < 1e-9, "L {l} mm against the height {}", t["h0_mm"]);
    let ratio = num(&t, "peak_stress_mpa") / fsp;
    assert!((0.5..1.5).contains(&ratio), "f_t / f_ct,sp = {ratio}");
}

#[test]
fn compression_peaks_softens_and_is_stronger_than_tension_and_compare_takes_results() {
    let (dir, id) = cured_copy();
    let d = dir.path();
    // Defaults: lubricated bonded platens. Linear to 30 % of the peak, a peak, softening; bonds
    // break before and after the peak; stronger than in tension.
    let c = load_case(d, "1", &id, "compression", "kind = \"compression\"\n");
    assert!(num(&c, "r2_linear") >= 0.99 && num(&c, "e_mpa") > 0.0, "{c}");
    assert_eq!(c["ended_by"], "stop_fraction", "no softening: {c}");
    assert!(num(&c, "broken_at_peak") > 0.0 && num(&c, "broken") > num(&c, "broken_at_peak"));
    assert!(num(&c, "transits_to_peak") >= 50.0, "{c}");
    let t = load_case(d, "1", &id, "tension", "kind = \"tension\"\n");
    let ratio = num(&c, "peak_stress_mpa") / num(&t, "peak_stress_mpa");
    assert!(ratio > 2.0, "compression/tension = {ratio}");
    // compare takes results too: clones on strength and stiffness (here two cases of one).
    let cmp = vspec_json(d, &["compare", t["id"].as_str().unwrap(), c["id"].as_str().unwrap()]);
    assert_eq!(
        (cmp["same_aggregate"].clone(), cmp["same_case"].clone()),
        (Value::Bool(true), Value::Bool(false))
    );
    let rel = num(&cmp, "max_rel_peak_diff");
    let want = num(&c, "peak_stress_mpa") / num(&t, "peak_stress_mpa") - 1.0;
    assert!((rel - want.abs()).abs() < 1e-9, "{cmp}");
}

#[test]
fn cyclic_compression_leaves_growing_residual_strains() {
    let (dir, id) = cured_copy();
    let cy = load_case(dir.path(), "1", &id, "cyclic", "kind = \"cyclic\"\namplitudes = [0.004, 0.008]\n");
    let st = cy["stages"].as_array().unwrap();
    assert_eq!(st.len(), 2);
    let (r0, r1) = (num(&st[0], "residual_strain"), num(&st[1], "residual_strain"));
    assert!(r0 >= 0.0 && r1 > r0 && r1 < 0.008, "{cy}");
    assert!(num(&st[1], "peak_stress_mpa") > num(&st[0], "peak_stress_mpa"));
    assert_eq!(num(&cy, "residual_strain"), r1);
}

#[test]
fn triaxial_confinement_raises_the_peak() {
    let (dir, id) = cured_copy();
    let toml = "kind = \"triaxial\"\nconfining_mpa = [0.0, 0.05]\nmax_strain = 0.01\n";
    let tr = load_case(dir.path(), "1", &id, "triaxial", toml);
    let st = tr["stages"].as_array().unwrap();
    assert!(num(&st[1], "peak_stress_mpa") > num(&st[0], "peak_stress_mpa") + 0.05, "{tr}");
    assert!(num(&st[0], "loading_modulus_mpa") > 0.0, "{tr}");
}

#[test]
fn a_drop_from_100_mm_leaves_one_piece_with_most_of_the_mass() {
    let (dir, id) = cured_copy();
    let dr = load_case(dir.path(), "1", &id, "drop", "kind = \"drop\"\nheight_mm = 100\n");
    assert!(num(&dr, "largest_fragment_mass_share") >= 0.95, "{dr}");
    assert!(dr["keeps_shape"].is_boolean() && dr.get("peak_stress_mpa").is_none(), "{dr}");
}

#[test]
fn spall_fronts_pass_the_gauges_in_order_a_striker_slows_and_the_1d_model_matches() {
    let (dir, id) = cured_copy();
    let d = dir.path();
    // The compressive front passes the gauges in order; the id repeats on two threads.
    let toml = "kind = \"spall\"\nv_mm_per_ms = 1.0\nramp_ms = 0.05\nt_end_ms = 1.0\n";
    let s1 = load_case(d, "1", &id, "spall", toml);
    let arrivals: Vec<f64> =
        s1["spall"]["arrival_ms"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    assert!(arrivals.windows(2).all(|w| w[1] > w[0]), "{arrivals:?}");
    assert!(num(&s1["spall"], "wave_speed_mm_per_ms") > 0.0);
    assert!(!s1["spall"]["fragments"].as_array().unwrap().is_empty());
    for png in ["spacetime", "fragments"] {
        let path = s1["cracks_png"].as_str().unwrap().replace("cracks", png);
        assert!(d.join(&path).is_file(), "{path}");
    }
    let pvd = d.join("specimens/pictures").join(format!("{}.vtk/spall.pvd", s1["id"].as_str().unwrap()));
    let index = std::fs::read_to_string(&pvd).unwrap_or_else(|e| panic!("{}: {e}", pvd.display()));
    assert!(index.matches("<DataSet").count() >= 20, "{index}");
    // Striker mode: a 100 g plate at 2 m/s is slowed by the specimen.
    let toml = "kind = \"spall\"\nstriker_mass_g = 100\nv_mm_per_ms = 2.0\nt_end_ms = 0.5\n";
    let sk = load_case(d, "1", &id, "striker", toml);
    let v_end = num(&sk["spall"], "striker_v_end_mm_per_ms");
    assert!(v_end < 2.0 && v_end > -2.0, "{sk}");
    // The 1D model matched to it: E from the 3D wave speed, σ_max from a tension result.
    let t = load_case(d, "1", &id, "tension", "kind = \"tension\"\nmax_strain = 0.004\n");
    let side = vspec_json(d, &["spall1d", "--match", s1["id"].as_str().unwrap()]);
    assert_eq!(side["sigma_max_source"], t["id"], "{side}");
    let (c3, c1) = (num(&side["wave_speed_mm_per_ms"], "3d"), num(&side["wave_speed_mm_per_ms"], "1d"));
    assert!((c3 - c1).abs() < 1e-6 * c3, "{side}");
    assert!((num(&side["params_1d"], "sigma_max_mpa") - num(&t, "peak_stress_mpa")).abs() < 1e-12);
    // The front runs at about the bar speed √(E/ρ_eff) of the gauges' E in tension.
    let bar = (num(&t, "e_mpa") / num(&s1, "rho_eff_g_per_mm3")).sqrt();
    assert!((c3 / bar - 1.0).abs() < 0.25, "front {c3} mm/ms against √(E/ρ) = {bar} mm/ms");
    // At a given E and σ_max the 1D bar runs at its own √(E/ρ).
    let id1 = s1["id"].as_str().unwrap();
    let given = vspec_json(d, &["spall1d", "--match", id1, "--e-mpa", "20", "--sigma-max-mpa", "0.05"]);
    assert_eq!(
        (given["e_source"].as_str(), given["sigma_max_source"].as_str()),
        (Some("flag"), Some("flag"))
    );
    let c_given = (20.0 / num(&given["params_1d"], "density_g_per_mm3")).sqrt();
    assert!((num(&given["wave_speed_mm_per_ms"], "1d") / c_given - 1.0).abs() < 1e-9, "{given}");
    assert!(vspec_fails(d, &["spall1d", "--match", t["id"].as_str().unwrap()]).contains("spall result"));
    let (twin, _) = cured_copy();
    let s2 = load_case(
        twin.path(),
        "2",
        &id,
        "spall",
        "kind = \"spall\"\nv_mm_per_ms = 1.0\nramp_ms = 0.05\nt_end_ms = 1.0\n",
    );
    assert_eq!(s2["id"], s1["id"]);
}

#[test]
fn results_list_by_specimen_and_case_cases_are_parents_and_bad_input_stores_nothing() {
    let (dir, id) = cured_copy();
    let d = dir.path();
    let packed = fixture().packed.clone();
    let t = load_case(d, "1", &id, "tension", "kind = \"tension\"\nmax_strain = 0.004\n");
    load_case(d, "1", &id, "drop", "kind = \"drop\"\nafter_ms = 1\n");
    assert_eq!(vspec_json(d, &["results", "--specimen", &id]).as_array().unwrap().len(), 2);
    assert_eq!(vspec_json(d, &["results", "--case", "tension"]).as_array().unwrap().len(), 1);
    // Bad input: one line, non-zero exit, nothing stored.
    let bad = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let kind = bad("kind.toml", "kind = \"shear\"\n");
    let key = bad("key.toml", "kind = \"compression\"\nrate = 1e-3\n");
    let rate = bad("rate.toml", "kind = \"compression\"\nstrain_rate_per_ms = 0\n");
    let ten = d.join("tension.toml");
    let n = catalog_len(d);
    for (args, expect) in [
        (vec!["load", id.as_str(), "--case", kind.as_str()], "shear"),
        (vec!["load", id.as_str(), "--case", key.as_str()], "rate"),
        (vec!["load", id.as_str(), "--case", rate.as_str()], "strain_rate_per_ms"),
        (vec!["load", packed.as_str(), "--case", ten.to_str().unwrap()], "cured"),
        (vec!["load", "0123456789abcdef", "--case", ten.to_str().unwrap()], "0123456789abcdef"),
        (vec!["cure", id.as_str()], "packed"),
        (vec!["cure", packed.as_str(), "--kappa", "-1"], "kappa"),
        (vec!["cure", packed.as_str(), "--ramp-ms", "nan"], "ramp-ms"),
    ] {
        let err = vspec_fails(d, &args);
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    assert_eq!(catalog_len(d), n, "a refused command stored something");
    // Each case is stored once under its own recipe key and is a parent of its results.
    let cases = vspec_json(d, &["catalog", "--kind", "case"]);
    assert_eq!(cases.as_array().unwrap().len(), 2, "{cases}");
    let shown = vspec_json(d, &["show", t["id"].as_str().unwrap()]);
    let parents = shown["parents"].as_array().unwrap();
    assert!(
        parents.iter().any(|p| p["role"] == "case" && p["id"] == shown["meta"]["case_id"]),
        "{parents:?}"
    );
    assert!(parents.iter().any(|p| p["role"] == "specimen" && p["id"] == id.as_str()), "{parents:?}");
    let v = vspec_json(d, &["verify"]);
    assert_eq!(v["mismatch"].as_array().map(Vec::len), Some(0), "{v}");
    assert_eq!(v["missing"].as_array().map(Vec::len), Some(0), "{v}");
}

#[test]
fn quickstart_runs_the_whole_pipeline_and_a_rerun_finds_everything_stored() {
    let dir = tempdir();
    let d = dir.path();
    let q = vspec_json(d, &["quickstart"]);
    assert_eq!(q["material"]["name"], "C30/37", "{q}");
    let clones = q["clones"].as_object().unwrap();
    assert_eq!(clones.len(), 3);
    for (shape, c) in clones {
        for key in ["packed", "cured", "compression", "tension"] {
            assert!(c[key].is_string(), "{shape}: {key}");
        }
        let show = vspec_json(d, &["show", c["cured"].as_str().unwrap()]);
        assert_eq!(show["meta"]["cure_report"]["keeps_shape"], true, "{shape}");
    }
    for p in q["pictures"].as_array().unwrap() {
        assert!(d.join(p.as_str().unwrap()).is_file(), "{p}");
    }
    // A second run finds every object in the store: the same ids, nothing new.
    let n = catalog_len(d);
    let again = vspec_json(d, &["quickstart"]);
    assert_eq!(again["clones"], q["clones"]);
    assert_eq!(catalog_len(d), n);
    // A campaign over the clones of the aggregate: the compression and tension pairs are the
    // quickstart's (no simulation), the drops are new; a rerun simulates nothing.
    let agg =
        vspec_json(d, &["show", clones["cube"]["packed"].as_str().unwrap()])["meta"]["aggregate"].clone();
    std::fs::write(d.join("ten.toml"), calibration::TENSION).unwrap();
    std::fs::write(d.join("comp.toml"), calibration::COMPRESSION).unwrap();
    let camp = d.join("camp.toml");
    std::fs::write(
        &camp,
        format!(
            "clones_of = [{agg}]\n[[cases]]\nfile = \"comp.toml\"\n[[cases]]\nfile = \"ten.toml\"\n[[cases]]\nkind = \"drop\"\n"
        ),
    )
    .unwrap();
    let c1 = vspec_json(d, &["campaign", camp.to_str().unwrap()]);
    assert_eq!((c1["computed"].as_u64(), c1["stored"].as_u64()), (Some(3), Some(6)), "{c1}");
    let tension_ids: Vec<&Value> = c1["results"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["kind"] == "tension")
        .map(|r| &r["id"])
        .collect();
    assert!(clones.values().all(|c| tension_ids.contains(&&c["tension"])));
    let c2 = vspec_json(d, &["campaign", camp.to_str().unwrap()]);
    assert_eq!((c2["computed"].as_u64(), c2["stored"].as_u64()), (Some(0), Some(9)));
    for t in c2["tables"].as_array().unwrap() {
        assert!(d.join(t.as_str().unwrap()).is_file(), "{t}");
    }
    let csv = std::fs::read_to_string(d.join("camp.results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 10);
    // A value that does not apply is empty (null), not NaN; bonds broken are a count.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert!(!csv.contains("NaN"), "{csv}");
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[col("peak_stress_mpa")].is_empty(), f[col("case")] == "drop", "{line}");
        assert!(f[col("broken")].parse::<u64>().is_ok(), "{line}");
    }
    let bad = d.join("bad.toml");
    std::fs::write(&bad, format!("clones_of = [{agg}]\n[[cases]]\nkind = \"compression\"\nrate = 1\n"))
        .unwrap();
    let n = catalog_len(d);
    assert!(vspec_fails(d, &["campaign", bad.to_str().unwrap()]).contains("rate"));
    assert_eq!(catalog_len(d), n);

    // The readable form prints the tables.
    let out = vspec(d, &["quickstart"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("the strength table") && text.contains("same aggregate: yes")
    );
    assert!(text.contains("beside C30/37") && text.contains("shipped calibration"), "{text}");
}
