//! Studies through the CLI (docs/STUDIES.md): one file from grading to results, memoized stage
//! by stage; its tables, plots and Cavalieri check; bad files refused before anything runs.

use std::path::Path;

use serde_json::Value;

use crate::{TINY_AGGREGATE, tempdir, vspec, vspec_fails, vspec_json};

/// A study of `seeds` × compression and tension on 30 mm cubes of B8 cut 4 mm (about 200
/// spheres), cured as C30/37.
pub fn small(seeds: &str) -> String {
    format!(
        "[aggregate]\ngrading = \"B8\"\ncut_mm = 4\nfill = \"box:30x30x100\"\nseed = {seeds}\n\n\
         [pack]\nformwork = \"cube:30\"\n\n[cure]\nmaterial = \"C30/37\"\n\n\
         [[cases]]\nkind = \"compression\"\n\n[[cases]]\nkind = \"tension\"\n"
    )
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::write(dir.join(name), text).unwrap();
    name.to_string()
}

/// The rows of a CSV file as header → field maps.
fn rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    r.records()
        .map(|rec| header.iter().cloned().zip(rec.unwrap().iter().map(str::to_string)).collect())
        .collect()
}

fn num(row: &std::collections::HashMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = {:?} is not a number", row[key]))
}

#[test]
fn a_study_gives_the_ids_of_the_commands_by_hand_and_a_rerun_computes_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let file = write(d, "s.toml", &small("[3, 4]"));
    let plan = vspec_json(d, &["study", "plan", &file]);
    assert_eq!((plan["cells"].as_u64(), plan["done"].as_u64()), (Some(4), Some(0)));
    assert_eq!(plan["todo"], serde_json::json!({"aggregates": 2, "packs": 2, "cures": 2, "loads": 4}));
    assert!(!d.join("specimens").exists(), "plan created a store");

    let run = vspec_json(d, &["study", "run", &file]);
    assert_eq!(run["computed"], serde_json::json!({"aggregates": 2, "packs": 2, "cures": 2, "loads": 4}));
    let ids: Vec<String> =
        run["results"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().into()).collect();
    assert_eq!(ids.len(), 4);

    // The first cell (seed 3, compression) by hand, each stage with its own command: the same ids.
    let agg = vspec_json(d, &TINY_AGGREGATE);
    assert_eq!(agg["already_stored"], true, "the study's aggregate is the command's");
    let packed =
        vspec_json(d, &["pack", "--aggregate", agg["id"].as_str().unwrap(), "--formwork", "cube:30"]);
    assert_eq!(packed["already_stored"], true);
    let cured = vspec_json(d, &["cure", packed["id"].as_str().unwrap(), "--material", "C30/37"]);
    assert_eq!(cured["already_stored"], true);
    write(d, "compression.toml", "kind = \"compression\"\n");
    let loaded = vspec_json(d, &["load", cured["id"].as_str().unwrap(), "--case", "compression.toml"]);
    assert_eq!(loaded["id"].as_str(), Some(ids[0].as_str()));

    // A rerun computes nothing and gives the same ids; a grown grid computes only its new cells.
    let again = vspec_json(d, &["study", "run", &file]);
    assert_eq!(again["computed"], serde_json::json!({"aggregates": 0, "packs": 0, "cures": 0, "loads": 0}));
    assert_eq!(again["results"], run["results"]);
    let grown = write(d, "s.toml", &small("[3, 4, 5]"));
    let status = vspec_json(d, &["study", "status", &grown]);
    assert_eq!((status["done"].as_u64(), status["pending"].as_u64()), (Some(4), Some(2)));
    let states: Vec<&str> =
        status["states"].as_array().unwrap().iter().map(|s| s["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["done", "done", "done", "done", "pending", "pending"]);
    assert_eq!(status["states"][4]["next_stage"], "aggregate");
    let more = vspec_json(d, &["study", "run", &grown]);
    assert_eq!(more["computed"], serde_json::json!({"aggregates": 1, "packs": 1, "cures": 1, "loads": 2}));
    assert_eq!(more["results"].as_array().unwrap()[..4], run["results"].as_array().unwrap()[..]);

    // The tables: one row per cell with its inputs and outputs; the groups are the means and
    // sample deviations of the rows over the seeds.
    let out = d.join("specimens/studies/s");
    let r = rows(&out.join("results.csv"));
    assert_eq!(r.len(), 6);
    for (row, (seed, case)) in r.iter().zip([(3, "compression"), (3, "tension"), (4, "compression")]) {
        assert_eq!((num(row, "aggregate_seed") as u64, row["case"].as_str()), (seed, case));
        assert_eq!(
            (row["grading"].as_str(), num(row, "cut_mm"), row["material"].as_str()),
            ("B8", 4.0, "C30/37")
        );
        assert_eq!(row["largest_fragment_mass_share"], "", "a value that does not apply is empty");
        assert!(
            num(row, "peak_stress_mpa") > 0.0 && num(row, "cure_kappa") > 0.0 && num(row, "spheres") > 100.0
        );
    }
    let g = rows(&out.join("groups.csv"));
    assert_eq!(g.len(), 2);
    for group in &g {
        let x: Vec<f64> = r
            .iter()
            .filter(|row| row["case"] == group["case"])
            .map(|row| num(row, "peak_stress_mpa"))
            .collect();
        let mean = x.iter().sum::<f64>() / 3.0;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        assert_eq!(num(group, "n"), 3.0);
        assert!((num(group, "peak_stress_mpa_mean") / mean - 1.0).abs() < 1e-12);
        assert!((num(group, "peak_stress_mpa_sd") / sd - 1.0).abs() < 1e-9);
    }
    let svg = std::fs::read_to_string(out.join("peak_stress_mpa.svg")).unwrap();
    assert!(svg.contains("peak stress, MPa") && svg.contains("compression") && svg.contains("<circle"));
    assert!(std::fs::metadata(out.join("e_mpa.png")).unwrap().len() > 5_000);
}

#[test]
fn a_clone_study_writes_its_cavalieri_check_and_a_nominal_cube_fills_to_its_edge() {
    let dir = tempdir();
    let d = dir.path();
    let file = write(
        d,
        "clones.toml",
        "[aggregate]\ngrading = \"B8\"\ncut_mm = 4\nfill = \"box:30x30x100\"\nseed = 3\n\n\
         [pack]\nclones = [\"cube\", \"cylinder\"]\nsection_mm2 = 900\n\n[cure]\nmaterial = \"C30/37\"\n\n\
         [[cases]]\nkind = \"tension\"\n",
    );
    let run = vspec_json(d, &["study", "run", &file]);
    assert_eq!(run["computed"]["aggregates"], 1);
    assert_eq!(run["computed"]["packs"], 2, "two clones of one set");
    let check = rows(&d.join("specimens/studies/clones/cavalieri.csv"));
    // The study's check is `vspec compare` of the same clones.
    let compare = vspec(d, &["compare", "--json", &check[0]["packed"], &check[1]["packed"]]);
    let compare: Value = serde_json::from_slice(&compare.stdout).unwrap();
    let c = &run["cavalieri"][0];
    assert_eq!(c["max_rel_height_diff"], compare["max_rel_height_diff"]);
    assert_eq!((&c["pass"], &c["tolerance"]), (&compare["pass"], &compare["tolerance"]));
    assert_eq!(check.iter().map(|r| r["shape"].as_str()).collect::<Vec<_>>(), ["cube", "cylinder"]);
    assert_eq!(check[0]["aggregate"], check[1]["aggregate"]);
    assert_eq!(num(&check[0], "rel_height_diff"), 0.0, "the cube is the reference");
    let (h0, h1) = (num(&check[0], "fill_height_mm"), num(&check[1], "fill_height_mm"));
    assert!((num(&check[1], "rel_height_diff") - (h1 / h0 - 1.0)).abs() < 1e-12);

    // No fill: the set is drawn to fill the cube to its edge (within D_max/2 = 4 mm).
    let nominal = write(
        d,
        "nominal.toml",
        "[aggregate]\ngrading = \"B8\"\ncut_mm = 4\nseed = 3\n\n[pack]\nformwork = \"cube:30\"\n\n\
         [[cases]]\nkind = \"tension\"\n",
    );
    vspec_json(d, &["study", "run", &nominal]);
    let row = &rows(&d.join("specimens/studies/nominal/results.csv"))[0];
    assert_eq!(num(row, "height_mm"), 30.0);
    assert!((num(row, "fill_height_mm") - 30.0).abs() <= 4.0, "fill {}", row["fill_height_mm"]);
    assert_eq!(row["material"], "", "no material named");
}

#[test]
fn the_shipped_recipes_plan_their_grids() {
    let dir = tempdir();
    let recipes = Path::new(env!("CARGO_MANIFEST_DIR")).join("specimens/recipes");
    for (name, cells, axes) in [
        ("fig6-clones", 9, vec!["aggregate.seed", "pack.clones", "case"]),
        ("c30-cylinders", 9, vec!["aggregate.seed", "case"]),
        ("kappa-sweep", 24, vec!["aggregate.seed", "cure.kappa", "case"]),
    ] {
        let path = recipes.join(format!("{name}.toml"));
        let plan = vspec_json(dir.path(), &["study", "plan", path.to_str().unwrap()]);
        assert_eq!(plan["study"], name);
        assert_eq!(plan["cells"].as_u64(), Some(cells), "{name}");
        let names: Vec<&str> =
            plan["axes"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
        assert_eq!(names, axes, "{name}");
        assert!(plan["estimate_s"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn bad_study_files_are_refused_in_one_line_before_anything_runs() {
    let dir = tempdir();
    let d = dir.path();
    let good = small("[3, 4]");
    for (text, field) in [
        (good.replace("formwork =", "formwrk ="), "pack.formwrk"),
        (good.replace("seed = [3, 4]", "seed = []"), "aggregate.seed"),
        (good.replace("material = \"C30/37\"", "material = \"C99/115\""), "cure.material"),
        (good.replace("material = \"C30/37\"", "kappa = [1e-7, -1.0]"), "cure.kappa"),
        (good.replace("material = \"C30/37\"", "kappa = \"small\""), "cure.kappa"),
        (good.replace("cut_mm = 4", "cut_mm = 40"), "aggregate.cut"),
        (good.replace("[[cases]]\nkind = \"tension\"", "[[cases]]\nkind = \"tensile\""), "cases[1]"),
        (
            format!("[aggregate]\nid = \"0123abcd\"\n{}", &good[good.find("[pack]").unwrap()..]),
            "aggregate.id",
        ),
        (good.replace("[cure]", "[curing]"), "curing"),
        (good.replace("formwork = \"cube:30\"", "formwork = \"cube:30\"\nclones = \"cube\""), "pack.clones"),
        (
            good.replace("formwork = \"cube:30\"", "clones = [\"cube\", \"sphere\"]\nsection_mm2 = 900"),
            "pack.clones",
        ),
    ] {
        let file = write(d, "bad.toml", &text);
        let err = vspec_fails(d, &["study", "run", &file]);
        assert!(err.contains(field), "{field}: {err}");
        let out = vspec(d, &["study", "plan", &file]);
        assert_eq!(out.status.code(), Some(2), "{field}");
        assert!(!d.join("specimens").exists(), "{field}: a store was created");
        let out = vspec(d, &["study", "run", &file, "--slurm", "--dry-run"]);
        assert_eq!(out.status.code(), Some(2), "{field}");
        assert!(!d.join("specimens").exists(), "{field}: --slurm created a store");
    }
    // A snapshot interval that is not a time, a file that is not there, and a grid over the limit.
    let file = write(d, "good.toml", &good);
    assert!(
        vspec_fails(d, &["study", "run", &file, "--vtk-every-ms", "-1"]).contains("vtk-every-ms = -1 ms")
    );
    assert!(!d.join("specimens").exists());
    assert!(vspec_fails(d, &["study", "run", "nothere.toml"]).contains("nothere.toml"));
    let huge = good.replace("seed = [3, 4]", &format!("seed = {:?}", (0..800).collect::<Vec<u32>>()))
        .replace("[cure]", "[cure]\nkappa = [1e-7, 2e-7, 3e-7, 4e-7, 5e-7, 6e-7, 7e-7, 8e-7, 9e-7, 1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6, 7e-6, 8e-6, 9e-6, 1e-5, 2e-5, 3e-5, 4e-5, 5e-5, 6e-5, 7e-5, 8e-5, 9e-5, 1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4, 7e-4, 8e-4, 9e-4, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3, 7e-3, 8e-3, 9e-3, 1e-2, 2e-2, 3e-2, 4e-2, 5e-2, 6e-2, 7e-2, 8e-2, 9e-2, 1e-1, 2e-1, 3e-1, 4e-1, 5e-1, 6e-1, 7e-1, 8e-1, 9e-1, 1.0]");
    let file = write(d, "huge.toml", &huge);
    assert!(vspec_fails(d, &["study", "plan", &file]).contains("cells"));
}
