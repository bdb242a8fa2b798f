//! The store through the CLI: catalog, show, perturbation lineage, export, verify, crash safety
//! and readability of the Parquet files by other tools.

use std::process::{Command, Stdio};

use serde_json::Value;

use crate::aggregate::worst;
use crate::{tempdir, vspec, vspec_fails, vspec_json};

fn draw(dir: &std::path::Path, seed: &str) -> Value {
    vspec_json(dir, &["aggregate", "--grading", "B16", "--cut-mm", "4", "--fill", "cube:100", "--seed", seed])
}

#[test]
fn catalog_show_perturb_and_export_work_on_prefixes() {
    let dir = tempdir();
    let a = draw(dir.path(), "1");
    let id = a["id"].as_str().unwrap();
    let p = vspec_json(dir.path(), &["aggregate", "--from", &id[..8], "--perturb", "3", "--seed", "9"]);
    assert_eq!(p["count"], a["count"], "a perturbation keeps the particles");
    assert_ne!(p["id"], a["id"]);
    assert_eq!(p["parents"][0]["id"], a["id"]);
    assert_eq!(p["parents"][0]["role"], "source");
    assert!(worst(&p) < 2.0);
    let again = vspec_json(dir.path(), &["aggregate", "--from", id, "--perturb", "3", "--seed", "9"]);
    assert_eq!(again["already_stored"], true);
    assert_eq!(again["id"], p["id"]);

    let cat = vspec_json(dir.path(), &["catalog"]);
    assert_eq!(cat.as_array().unwrap().len(), 2);
    assert_eq!(cat[0]["id"], a["id"]);
    assert_eq!(cat[0]["id_prefix"].as_str().unwrap(), &id[..12]);
    assert_eq!(cat[0]["kind"], "aggregate");
    assert!(cat[1]["summary"].as_str().unwrap().contains("perturbed"));
    assert_eq!(vspec_json(dir.path(), &["catalog", "--kind", "specimen"]), serde_json::json!([]));

    let shown = vspec_json(dir.path(), &["show", &id[..10]]);
    assert_eq!(shown["id"], a["id"]);
    assert_eq!(shown["recipes"].as_array().unwrap().len(), 1);
    assert_eq!(shown["recipes"][0]["recipe"]["inputs"]["seed"], 1);
    assert_eq!(shown["meta"]["analysis"]["count"], a["count"]);
    assert_eq!(shown["tables"][0]["name"], "particles");
    let text = String::from_utf8(vspec(dir.path(), &["show", id]).stdout).unwrap();
    assert!(text.contains("achieved %") && text.contains("recipe"), "{text}");

    let out = vspec(dir.path(), &["export", &id[..6], "--csv", "a.csv"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("a.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("id,d_mm,m_g,class"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len() as u64, a["count"].as_u64().unwrap());
    let mass: f64 = rows.iter().map(|r| r[2]).sum();
    assert!((mass / a["mass_g"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(
        rows.iter()
            .all(|r| (r[2] - 2.65e-3 * std::f64::consts::PI / 6.0 * r[1].powi(3)).abs() < 1e-12 * r[2])
    );

    for (args, needle) in [
        (&["show", "zz"][..], "id"),
        (&["show", "0000000000"], "no object"),
        (&["aggregate", "--from", "0000000000", "--perturb", "2"], "no object"),
        (&["aggregate", "--from", id, "--perturb", "0"], "perturb"),
        (&["export", id], "--csv"),
    ] {
        let err = vspec_fails(dir.path(), args);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let report = vspec_json(dir.path(), &["verify"]);
    assert_eq!(report["clean"], true);
    assert_eq!(report["ok"].as_array().unwrap().len(), 2);
}

#[test]
fn verify_exits_non_zero_on_a_tampered_file() {
    let dir = tempdir();
    let a = draw(dir.path(), "2");
    let b = draw(dir.path(), "3");
    let file_a = dir.path().join("specimens").join(a["file"].as_str().unwrap());
    let file_b = dir.path().join("specimens").join(b["file"].as_str().unwrap());
    std::fs::copy(&file_b, &file_a).unwrap(); // a's name, b's content
    let out = vspec(dir.path(), &["verify", "--json"]);
    assert_eq!(out.status.code(), Some(1), "a check that found a failure exits 1");
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["mismatch"][0]["id"], a["id"]);
    assert_eq!(r["mismatch"][0]["found"], b["id"]);
    assert_eq!(r["clean"], false);
}

/// Files of a store that exist on disk, and the catalog's view: (verify report, exit ok).
fn verify_report(dir: &std::path::Path) -> (Value, bool) {
    let out = vspec(dir, &["verify", "--json"]);
    (serde_json::from_slice(&out.stdout).expect("verify prints JSON"), out.status.success())
}

#[test]
fn a_crash_between_file_and_catalog_leaves_only_an_orphan() {
    let dir = tempdir();
    draw(dir.path(), "4");
    let out = Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(["aggregate", "--grading", "B16", "--cut-mm", "4", "--fill", "cube:100", "--seed", "5"])
        .env(vspec::store::TEST_ABORT_ENV, "after-rename")
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success(), "the process must have died");
    let (r, consistent) = verify_report(dir.path());
    assert!(consistent, "an orphan alone is harmless: {r}");
    assert_eq!(r["clean"], false);
    assert_eq!(r["orphan"].as_array().unwrap().len(), 1, "{r}");
    assert!(r["mismatch"].as_array().unwrap().is_empty() && r["missing"].as_array().unwrap().is_empty());
    assert_eq!(vspec_json(dir.path(), &["catalog"]).as_array().unwrap().len(), 1);
    // The same command again completes the write over the orphan.
    let v = draw(dir.path(), "5");
    assert_eq!(v["already_stored"], false);
    let (r, _) = verify_report(dir.path());
    assert_eq!(r["clean"], true, "{r}");
}

#[test]
fn aggregate_parquet_reads_in_pyarrow() {
    let dir = tempdir();
    let a = draw(dir.path(), "6");
    let file = dir.path().join("specimens").join(a["file"].as_str().unwrap());
    let required = std::env::var("VSPEC_REQUIRE_PYARROW").is_ok_and(|v| v == "1");
    let has = Command::new("python3").args(["-c", "import pyarrow"]).status().is_ok_and(|s| s.success());
    if !has {
        assert!(!required, "VSPEC_REQUIRE_PYARROW=1 but python3 cannot import pyarrow");
        eprintln!("skipped: python3 has no pyarrow (.ci/run installs it)");
        return;
    }
    let script = r#"
import sys, json, pyarrow.parquet as pq
t = pq.read_table(sys.argv[1])
print(json.dumps({
    "names": t.schema.names,
    "types": [str(f.type) for f in t.schema],
    "rows": t.num_rows,
    "mass": sum(t.column("m_g").to_pylist()),
    "layout": t.schema.metadata[b"vspec.layout"].decode(),
}))
"#;
    let out = Command::new("python3").args(["-c", script]).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["names"], serde_json::json!(["id", "d_mm", "m_g", "class"]));
    assert_eq!(v["types"], serde_json::json!(["uint32", "double", "double", "uint16"]));
    assert_eq!(v["rows"], a["count"]);
    assert!((v["mass"].as_f64().unwrap() / a["mass_g"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(v["layout"], "vspec/aggregate/v1");
}

#[test]
fn the_views_and_the_query_snippets_of_the_schema_document_work() {
    // A tiny cured cube with a tension and a drop result (a drop has no peak: null).
    let dir = tempdir();
    let d = dir.path();
    let (_, packed) = crate::cube30_packed(d);
    let cured = crate::vspec_json(d, &["cure", &packed]);
    let id = cured["id"].as_str().unwrap();
    for (name, body) in
        [("tension", "kind = \"tension\"\nmax_strain = 0.004\n"), ("drop", "kind = \"drop\"\n")]
    {
        std::fs::write(d.join(format!("{name}.toml")), body).unwrap();
        crate::vspec_json(d, &["load", id, "--case", &format!("{name}.toml")]);
    }
    // The views, through rusqlite.
    let db = rusqlite::Connection::open(d.join("specimens/catalog.sqlite")).unwrap();
    let (state, bonds, kappa): (String, i64, f64) = db
        .query_row("SELECT state, bonds, kappa FROM specimens_v WHERE id = ?1", [id], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?))
        })
        .unwrap();
    assert_eq!((state.as_str(), bonds), ("cured", cured["contacts_after"].as_i64().unwrap()));
    assert_eq!(kappa, cured["params"]["kappa"].as_f64().unwrap());
    let peaks: Vec<(String, Option<f64>)> = db
        .prepare("SELECT kind, peak_stress_mpa FROM results_v ORDER BY kind")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(peaks.len(), 2);
    assert!(peaks[0].0 == "drop" && peaks[0].1.is_none(), "{peaks:?}");
    assert!(peaks[1].0 == "tension" && peaks[1].1.is_some_and(|p| p > 0.0), "{peaks:?}");
    // Every ```python snippet of docs/STORE.md's "Querying it" runs (CI installs pandas,
    // duckdb and pyarrow; VSPEC_REQUIRE_DUCKDB=1 makes their absence a failure).
    let required = std::env::var("VSPEC_REQUIRE_DUCKDB").is_ok_and(|v| v == "1");
    let probe = "import duckdb, pandas, pyarrow";
    if !Command::new("python3").args(["-c", probe]).status().is_ok_and(|s| s.success()) {
        assert!(!required, "VSPEC_REQUIRE_DUCKDB=1 but python3 cannot {probe}");
        eprintln!("skipped the snippets: python3 lacks duckdb, pandas or pyarrow (.ci/run installs them)");
        return;
    }
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/STORE.md")).unwrap();
    let section = doc.split("### Querying it").nth(1).expect("the section");
    let snippets: Vec<&str> =
        section.split("```python\n").skip(1).map(|b| b.split("```").next().unwrap()).collect();
    assert_eq!(snippets.len(), 4, "sqlite3, pandas, DuckDB and pyarrow");
    for code in snippets {
        let out = Command::new("python3").args(["-c", code]).current_dir(d).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{code}\n{}", String::from_utf8_lossy(&out.stderr));
        assert!(text.contains("tension") || text.contains("vspec/result/v1"), "{code}\n{text}");
    }
}

#[test]
fn many_first_writers_open_a_new_store_at_once_and_lose_nothing() {
    // Seen once in about 50 tries before the fix: four writers on a new store, one lost to
    // "database is locked" (the switch to WAL does not wait for the busy timeout).
    for round in 0..25 {
        let dir = tempdir();
        let writers: Vec<_> = (0..8)
            .map(|seed| {
                Command::new(env!("CARGO_BIN_EXE_vspec"))
                    .args(["aggregate", "--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x30"])
                    .args(["--seed", &seed.to_string()])
                    .current_dir(dir.path())
                    .env_remove("VSPEC_STORE")
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for w in writers {
            let out = w.wait_with_output().unwrap();
            assert!(out.status.success(), "round {round}: {}", String::from_utf8_lossy(&out.stderr));
        }
        assert_eq!(vspec_json(dir.path(), &["catalog"]).as_array().unwrap().len(), 8, "round {round}");
    }
}
