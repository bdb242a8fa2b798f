//! Where a monotonic load case starts and ends: `stop_bond_strains_past_peak` ends a compression
//! once the platen strain has gone that many bond strains (√(2κ/3)) past the peak's with no
//! higher stress, and changes nothing before (docs/LOAD_CASES.md, "Where the compression
//! stops"); `start_bond_strains` is the platens' start over that many bond strains.

use std::path::Path;

use crate::{tempdir, tiny_cured, vspec, vspec_json};

/// The series of stored result `id`: (platen strain, stress MPa, bonds broken) per sample.
fn series(dir: &Path, id: &str) -> Vec<(f64, f64, u64)> {
    let csv = dir.join(format!("{id}.csv"));
    let out = vspec(dir, &["export", id, "--table", "series", "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut rows = csv::Reader::from_path(&csv).unwrap();
    let head = rows.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap_or_else(|| panic!("no {name}"));
    let (e, s, b) = (col("strain"), col("stress_mpa"), col("broken"));
    rows.records()
        .map(|r| {
            let r = r.unwrap();
            (r[e].parse().unwrap(), r[s].parse().unwrap(), r[b].parse().unwrap())
        })
        .collect()
}

#[test]
fn a_compression_ends_past_its_peak_by_the_given_bond_strains_and_keeps_its_history() {
    let dir = tempdir();
    let d = dir.path();
    let [_, _, cured] = tiny_cured(d);
    let cured = cured.as_str();
    // The cure's default κ, 1e-4: one bond strain is √(2κ/3).
    let bond_strain = (2.0 * 1e-4 / 3.0f64).sqrt();
    let base = "kind = \"compression\"\ntransits_per_bond_strain = 10\nstop_fraction = 0.5\n";
    let run = |name: &str, extra: &str| {
        let file = d.join(format!("{name}.toml"));
        std::fs::write(&file, format!("{base}{extra}")).unwrap();
        let r = vspec_json(d, &["load", cured, "--case", file.to_str().unwrap()]);
        let s = series(d, r["id"].as_str().unwrap());
        (r, s)
    };
    // This specimen keeps a plateau: to 50 % of its peak it runs to max_strain.
    let (long, long_s) = run("long", "");
    let (short, short_s) = run("short", "stop_bond_strains_past_peak = 1\n");
    assert_eq!(short["ended_by"], "past_peak", "{short}");
    assert_ne!(long["ended_by"], "past_peak", "{long}");
    assert!(short["steps"].as_u64() < long["steps"].as_u64());
    // The same history up to the end: the new end changes nothing before it.
    assert!(short_s.len() < long_s.len());
    assert_eq!(short_s[..], long_s[..short_s.len()]);
    assert_eq!(short["peak_stress_mpa"], long["peak_stress_mpa"]);
    // It ends at the first sample one bond strain past the peak's, bonds breaking, none higher.
    let k = short_s.iter().enumerate().max_by(|a, b| a.1.1.total_cmp(&b.1.1)).unwrap().0;
    let (e_peak, s_peak, b_peak) = short_s[k];
    assert_eq!(Some(s_peak), short["peak_stress_mpa"].as_f64());
    let (last, before) = (short_s[short_s.len() - 1], short_s[short_s.len() - 2]);
    assert!(last.0 >= e_peak + bond_strain, "ended at {} with the peak at {e_peak}", last.0);
    assert!(before.0 < e_peak + bond_strain || before.2 == b_peak, "should have ended at {}", before.0);
    assert!(last.2 > b_peak, "bonds broke since the peak");
    assert!(short_s[k + 1..].iter().all(|s| s.1 < s_peak));
}

#[test]
fn a_start_in_bond_strains_is_the_start_strain_of_that_many_bond_strains() {
    let dir = tempdir();
    let d = dir.path();
    let [_, _, cured] = tiny_cured(d);
    // The cure's default κ, 1e-4: one bond strain is √(2κ/3), as the cure computes it.
    let start = 0.25 * (2.0 * 1e-4 / 3.0f64).sqrt();
    let base = "kind = \"compression\"\nmax_strain = 0.004\nsettle_peaks = 2\n";
    let run = |name: &str, extra: String| {
        let file = d.join(format!("{name}.toml"));
        std::fs::write(&file, format!("{base}{extra}")).unwrap();
        vspec_json(d, &["load", &cured, "--case", file.to_str().unwrap()])
    };
    let by_bonds = run("bonds", "start_bond_strains = 0.25\n".into());
    let by_strain = run("strain", format!("start_strain = {start:?}\n"));
    // Given beside start_strain, the start in bond strains takes its place.
    let both = run("both", format!("start_bond_strains = 0.25\nstart_strain = {}\n", 1.5 * start));
    let default = run("default", String::new());
    // Two recipes, one history: the same content, so the same id.
    assert_eq!(by_bonds["id"], by_strain["id"], "{by_bonds}\n{by_strain}");
    assert_eq!(both["id"], by_bonds["id"], "{both}");
    assert_ne!(by_bonds["id"], default["id"], "the default start is 2 % of max_strain, not {start}");
    // A start past max_strain is refused by name, and nothing is stored.
    let file = d.join("far.toml");
    std::fs::write(&file, format!("{base}start_bond_strains = 100\n")).unwrap();
    let out = vspec(d, &["load", &cured, "--case", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("start_bond_strains") && err.lines().count() == 1, "{err}");
}
