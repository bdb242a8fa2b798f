//! Integration tests: they drive the real `vspec` binary in temporary directories.

mod aggregate;
mod bad_input;
mod bench;
mod calibrate;
mod cure;
mod gauges;
mod help;
mod imports;
mod load_end;
mod material;
mod merge;
mod pack;
mod paraview;
mod peers;
mod pins;
mod recipes;
mod safety;
mod scale;
mod slurm;
mod spall1d;
mod store;
mod study;

use std::path::Path;
use std::process::{Command, Output, Stdio};

/// Runs `vspec` with `args` in `dir` and returns its output.
pub fn vspec(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(args)
        .current_dir(dir)
        .env_remove("VSPEC_STORE")
        .output()
        .expect("vspec runs")
}

/// Runs `vspec` with `args` and `--json`, expects success and parses stdout.
pub fn vspec_json(dir: &Path, args: &[&str]) -> serde_json::Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = vspec(dir, &all);
    assert!(out.status.success(), "vspec {all:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// Runs `vspec` with `args`, expects failure with exactly one line on stderr, returns it.
pub fn vspec_fails(dir: &Path, args: &[&str]) -> String {
    let out = vspec(dir, args);
    assert!(!out.status.success(), "vspec {args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim_end().lines().count(), 1, "vspec {args:?}: not one line: {err}");
    assert!(out.stdout.is_empty(), "vspec {args:?} printed to stdout on failure");
    err
}

/// The small specimen of the safety and bad-input tests: B8 cut 2 mm for a 30 × 30 × 60 mm³
/// fill (756 spheres) packed in `cube:30`. Returns (aggregate id, packed id).
pub fn cube30_packed(dir: &Path) -> (String, String) {
    let agg = vspec_json(dir, &["aggregate", "--grading", "B8", "--cut-mm", "2", "--fill", "box:30x30x60"]);
    let agg = agg["id"].as_str().expect("an id").to_string();
    let packed = vspec_json(dir, &["pack", "--aggregate", &agg, "--formwork", "cube:30"]);
    (agg, packed["id"].as_str().expect("an id").to_string())
}

/// The pins' tiny recipe (tests/it/pins.rs): B8 cut 4 mm for a 30 × 30 × 100 mm³ fill (203
/// spheres, seed 3), packed in `cube:30` (seed 3) with every particle at rest at the end
/// (`--settle-moving-fraction 0`, the pour's end before its default let 1 % move) and cured with
/// the phases of the cure before its stiffening, hold and stand were halved ([`EARLIER_CURE`]),
/// so that the pins also show that such recipes keep their ids. Returns the aggregate, packed
/// and cured ids.
pub fn tiny_cured(dir: &Path) -> [String; 3] {
    let id = |v: serde_json::Value| v["id"].as_str().expect("an id").to_string();
    let agg = id(vspec_json(dir, &TINY_AGGREGATE));
    let packed =
        id(tiny_pack(dir, &agg, &[&["--settle-moving-fraction", "0"][..], &EARLIER_DAMPING].concat()));
    let mut cure = vec!["cure", packed.as_str()];
    cure.extend(EARLIER_CURE);
    let cured = id(vspec_json(dir, &cure));
    [agg, packed, cured]
}

/// The tiny recipe's aggregate command: B8 cut 4 mm for a 30 × 30 × 100 mm³ fill, seed 3 (203
/// spheres).
pub const TINY_AGGREGATE: [&str; 9] =
    ["aggregate", "--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x100", "--seed", "3"];

/// The tiny recipe's pack of the aggregate `agg` into `cube:30` (seed 3) with the `extra`
/// flags; its JSON.
pub fn tiny_pack(dir: &Path, agg: &str, extra: &[&str]) -> serde_json::Value {
    let pack = ["pack", "--aggregate", agg, "--formwork", "cube:30", "--seed", "3"];
    vspec_json(dir, &[&pack[..], extra].concat())
}

/// The pour's damping before the scaled damping became its default (docs/PACKING.md, "Damping
/// that scales with the grain").
pub const EARLIER_DAMPING: [&str; 4] = ["--gamma-n", "5", "--zeta-n", "0"];

/// The cure's phases before the stiffening, hold and stand were halved (docs/LOAD_CASES.md, "How
/// long the cure needs").
pub const EARLIER_CURE: [&str; 6] =
    ["--stiffen-transits", "25", "--hold-transits", "25", "--relax-transits", "50"];

/// A fresh temporary directory.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// `vspec args` in `dir` (no `VSPEC_STORE`), stdout discarded, stderr piped: for runs that are
/// killed or watched.
pub fn spawn(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .env_remove("VSPEC_STORE")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The `unshare` flags that let this process mount a tmpfs in a private mount namespace: `-m`
/// as root, `-rm` in an unprivileged user namespace; `None` (after saying so) where neither
/// can, unless CI requires it (VSPEC_REQUIRE_TMPFS=1, set by .ci/run): then the test fails.
pub fn tmpfs_namespace(dir: &Path) -> Option<&'static str> {
    let probe = "mkdir -p probe && mount -t tmpfs -o size=16k tmpfs probe";
    let can = |flags: &str| {
        Command::new("unshare")
            .args([flags, "sh", "-c", probe])
            .current_dir(dir)
            .status()
            .is_ok_and(|s| s.success())
    };
    let found = ["-m", "-rm"].into_iter().find(|f| can(f));
    if found.is_none() {
        let required = std::env::var("VSPEC_REQUIRE_TMPFS").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "VSPEC_REQUIRE_TMPFS=1 but neither `unshare -m` nor `unshare -rm` can mount a tmpfs here"
        );
        eprintln!("skipped: cannot mount a tmpfs here (.ci/run requires it)");
    }
    found
}

/// The ids in the catalog of the store `store` (relative to `dir`), sorted.
pub fn catalog_ids(dir: &Path, store: &str) -> Vec<String> {
    let mut v: Vec<String> = vspec_json(dir, &["--store", store, "catalog"])
        .as_array()
        .expect("a list")
        .iter()
        .map(|o| o["id"].as_str().expect("an id").to_string())
        .collect();
    v.sort();
    v
}
