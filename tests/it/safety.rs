//! "Your data is safe": runs killed after a checkpoint resume from it to the same bytes; a write
//! killed at any point of the store's write leaves a store that verifies; four writers at once
//! lose nothing; a full disk fails cleanly. Kills land at known points through the abort hook
//! (`VSPEC_TEST_ABORT`), not after a guessed delay.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use crate::{cube30_packed, spawn, tempdir, tmpfs_namespace, vspec, vspec_json};

/// The newest checkpoint step in `store/tmp`, if any.
fn checkpoint_step(store: &Path) -> Option<u64> {
    let dir = store.join("tmp");
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".ckpt"))
        .filter_map(|e| vspec::runner::checkpoints::header(&e.path()).ok())
        .map(|h| h.step)
        .max()
}

/// Runs `vspec args` in `dir` `kills` times with the abort hook `after-checkpoint:1` (each run
/// dies right after its first new checkpoint, as if killed there), then lets it finish. Returns
/// the final JSON and how many of the runs said they resumed.
fn run_with_kills(dir: &Path, args: &[&str], kills: usize, env: &[(&str, &str)]) -> (Value, usize) {
    let mut resumed = 0;
    let mut all = args.to_vec();
    all.push("--json");
    let run = |abort: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_vspec"));
        cmd.args(&all).envs(env.iter().copied()).current_dir(dir).env_remove("VSPEC_STORE");
        if let Some(point) = abort {
            cmd.env(vspec::store::TEST_ABORT_ENV, point);
        }
        cmd.output().unwrap()
    };
    for k in 0..kills {
        let out = run(Some("after-checkpoint:1"));
        assert!(!out.status.success(), "{all:?}: run {k} was to die after its first checkpoint");
        resumed += String::from_utf8_lossy(&out.stderr).contains("resuming") as usize;
    }
    let out = run(None);
    assert!(out.status.success(), "{all:?}: {}", String::from_utf8_lossy(&out.stderr));
    resumed += String::from_utf8_lossy(&out.stderr).contains("resuming") as usize;
    (serde_json::from_slice(&out.stdout).unwrap(), resumed)
}

#[test]
fn runs_killed_after_a_checkpoint_resume_to_the_same_bytes() {
    // 756 spheres (B8 cut 2) in a 30 mm cube: pack, cure, compression and a two-case campaign,
    // once straight through and once killed three times per stage.
    let (plain, killed) = (tempdir(), tempdir());
    let mut ids = Vec::new();
    for (dir, kills) in [(plain.path(), 0), (killed.path(), 3)] {
        let every = ["--checkpoint-every", "300"];
        let agg =
            vspec_json(dir, &["aggregate", "--grading", "B8", "--cut-mm", "2", "--fill", "box:30x30x60"]);
        let agg = agg["id"].as_str().unwrap().to_string();
        let mut pack = vec!["pack", "--aggregate", &agg, "--formwork", "cube:30"];
        pack.extend(every);
        let (p, rp) = run_with_kills(dir, &pack, kills, &[]);
        let packed = p["id"].as_str().unwrap().to_string();
        let mut cure = vec!["cure", &packed];
        cure.extend(every);
        let (c, rc) = run_with_kills(dir, &cure, kills, &[]);
        let cured = c["id"].as_str().unwrap().to_string();
        std::fs::write(dir.join("comp.toml"), "kind = \"compression\"\n").unwrap();
        let mut load = vec!["load", &cured, "--case", "comp.toml"];
        load.extend(every);
        let (l, rl) = run_with_kills(dir, &load, kills, &[]);
        // The campaign adds tension and a spall to the stored compression, on one thread.
        std::fs::write(
            dir.join("camp.toml"),
            format!(
                "specimens = [\"{cured}\"]\n[[cases]]\nkind = \"compression\"\n[[cases]]\nkind = \"tension\"\nmax_strain = 0.004\n[[cases]]\nkind = \"spall\"\nt_end_ms = 1\n"
            ),
        )
        .unwrap();
        let mut camp = vec!["campaign", "camp.toml"];
        camp.extend(every);
        let (k, rk) = run_with_kills(dir, &camp, kills, &[("RAYON_NUM_THREADS", "1")]);
        let results: Vec<String> =
            k["results"].as_array().unwrap().iter().map(|r| r["id"].as_str().unwrap().to_string()).collect();
        assert_eq!(results.len(), 3);
        assert_eq!(results[0], l["id"].as_str().unwrap(), "the stored compression is reused");
        if kills > 0 {
            for (stage, r) in [("pack", rp), ("cure", rc), ("load", rl), ("campaign", rk)] {
                assert!(r >= 2, "{stage}: only {r} of {} runs resumed from a checkpoint", kills + 1);
            }
        }
        // Nothing half-written: the store verifies and no checkpoint is left.
        let v = vspec_json(dir, &["verify"]);
        assert_eq!(v["consistent"], true, "{v}");
        assert_eq!(checkpoint_step(&dir.join("specimens")), None, "checkpoints are removed once stored");
        ids.push((packed, cured, results));
    }
    assert_eq!(ids[0], ids[1], "killed and resumed runs give the uninterrupted runs' ids");
}

#[test]
fn a_write_killed_at_every_point_leaves_a_consistent_store_and_a_rerun_completes() {
    // A cure stores two tables (particles, contacts): the kill lands, through the abort hook,
    // while a table's temporary is written, before any file, after the first file, after every
    // rename, and before the catalog's commit.
    for point in ["temp-written", "before-files", "after-first-file", "after-rename", "before-commit"] {
        let dir = tempdir();
        let d = dir.path();
        let agg =
            vspec_json(d, &["aggregate", "--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x100"]);
        let agg = agg["id"].as_str().unwrap().to_string();
        let packed = vspec_json(d, &["pack", "--aggregate", &agg, "--formwork", "cube:30"]);
        let packed = packed["id"].as_str().unwrap().to_string();
        let before = vspec_json(d, &["catalog"]);
        // No checkpoint (0 steps and a minute of wall time): the hook meets the store's write.
        let cure = ["cure", packed.as_str(), "--checkpoint-every", "0"];
        let out = Command::new(env!("CARGO_BIN_EXE_vspec"))
            .args(cure)
            .env(vspec::store::TEST_ABORT_ENV, point)
            .current_dir(d)
            .env_remove("VSPEC_STORE")
            .output()
            .unwrap();
        assert!(!out.status.success(), "{point}: the process must have died");
        let v = vspec_json(d, &["verify"]);
        assert_eq!(v["consistent"], true, "{point}: {v}");
        assert_eq!(vspec_json(d, &["catalog"]), before, "{point}: nothing half-stored is listed");
        // The same command again stores the object; gc takes any orphan, and the store is clean.
        let c = vspec_json(d, &cure);
        assert_eq!(c["already_stored"], false, "{point}");
        vspec_json(d, &["gc"]);
        let v = vspec_json(d, &["verify"]);
        assert_eq!(v["clean"], true, "{point}: {v}");
        assert_eq!(v["ok"].as_array().unwrap().len(), 3, "{point}: {v}");
    }
}

#[test]
fn four_writers_at_once_lose_no_row_and_never_see_a_locked_database() {
    let dir = tempdir();
    for round in 0..3 {
        let children: Vec<_> = (0..4)
            .map(|w| {
                let seed = (100 + 4 * round + w).to_string();
                let args =
                    ["aggregate", "--grading", "B16", "--cut-mm", "4", "--fill", "cube:100", "--seed", &seed];
                spawn(dir.path(), &args, &[])
            })
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            assert!(out.status.success(), "a writer failed: {}", String::from_utf8_lossy(&out.stderr));
        }
    }
    assert_eq!(vspec_json(dir.path(), &["catalog"]).as_array().unwrap().len(), 12);
    assert_eq!(vspec_json(dir.path(), &["verify"])["clean"], true);
}

#[test]
fn a_full_disk_gives_one_clear_line_and_leaves_the_store_as_it_was() {
    // A 200 kB tmpfs in a private mount namespace: as root (`unshare -m`), or in an unprivileged
    // user namespace (`unshare -rm`). Where CI requires it (VSPEC_REQUIRE_TMPFS=1, set by
    // .ci/run) a machine that can do neither fails the test instead of skipping it.
    let dir = tempdir();
    let Some(flags) = tmpfs_namespace(dir.path()) else {
        return;
    };
    let bin = env!("CARGO_BIN_EXE_vspec");
    let script = format!(
        "set -e; mkdir -p disk; mount -t tmpfs -o size=200k tmpfs disk; cd disk
         {bin} aggregate --grading B16 --cut-mm 4 --fill cube:100 --seed 1 --json > ../small.json
         {bin} catalog --json > ../before.json
         set +e; {bin} aggregate --grading B16 --cut-mm 1 --fill cube:150 --seed 2 > ../big.out 2> ../big.err; echo $? > ../big.rc; set -e
         {bin} catalog --json > ../after.json
         {bin} verify --json > ../verify.json
         find specimens -type f | sort > ../files.txt"
    );
    let out =
        Command::new("unshare").args([flags, "sh", "-c", &script]).current_dir(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    assert_ne!(read("big.rc").trim(), "0", "the big write must fail");
    let err = read("big.err");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains("disk is full") && err.contains("nothing was stored"), "{err}");
    assert_eq!(read("before.json"), read("after.json"), "the catalog is unchanged");
    let v: Value = serde_json::from_str(&read("verify.json")).unwrap();
    assert_eq!(v["clean"], true, "no orphan, no temporary file: {v}\n{}", read("files.txt"));
}

#[test]
fn every_load_kind_resumed_from_a_checkpoint_ends_in_the_same_bits() {
    use vspec::runner::{LoadPair, prepare_load};
    let dir = tempdir();
    let d = dir.path();
    let (_, packed) = cube30_packed(d);
    let cured = vspec_json(d, &["cure", &packed])["id"].as_str().unwrap().to_string();
    let store = vspec::store::Store::open_existing(&d.join("specimens")).unwrap();
    let policy = vspec::runner::Policy { every_steps: 700, ..Default::default() };
    let mut store = vspec::runner::Runner::new(store, policy);
    let cases = [
        "kind = \"compression\"\nmax_strain = 0.01\n",
        "kind = \"tension\"\nmax_strain = 0.004\n",
        "kind = \"drop\"\n",
        "kind = \"cyclic\"\namplitudes = [0.005, 0.01]\n",
        "kind = \"triaxial\"\nconfining_mpa = [0, 0.05]\nmax_strain = 0.01\n",
        "kind = \"spall\"\nt_end_ms = 2.5\n",
    ];
    for text in cases {
        let case = vspec::load::Case::parse(text, Path::new("case.toml")).unwrap();
        let LoadPair::Todo(job) = prepare_load(&store, &cured, &case, "c").unwrap() else {
            panic!("not stored yet")
        };
        // The first run leaves its last checkpoint (the runner drops it only once stored); the
        // second resumes from it.
        let a = job.run(&mut |_| {}).unwrap();
        let b = job.run(&mut |_| {}).unwrap();
        assert!(
            a.resumed_at_step.is_none() && b.resumed_at_step.is_some(),
            "{text}: {:?}",
            b.resumed_at_step
        );
        assert_eq!(a.series, b.series, "{text}");
        assert_eq!(a.broken_pairs, b.broken_pairs, "{text}");
        let bits = |x: &[[f64; 3]]| x.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.x_mm), bits(&b.x_mm), "{text}");
        let stored = job.finish(&mut store, &b).unwrap();
        assert!(!stored.already_stored);
    }
    assert_eq!(checkpoint_step(&d.join("specimens")), None);
}

#[test]
fn fresh_ignores_the_checkpoint_of_a_killed_run() {
    let dir = tempdir();
    let d = dir.path();
    let (_, packed) = cube30_packed(d);
    let out = spawn(
        d,
        &["cure", &packed, "--checkpoint-every", "300"],
        &[(vspec::store::TEST_ABORT_ENV, "after-checkpoint:1")],
    )
    .wait_with_output()
    .unwrap();
    assert!(!out.status.success(), "the run was to die after its first checkpoint");
    assert!(checkpoint_step(&d.join("specimens")).is_some(), "the killed run left a checkpoint");
    let out = vspec(d, &["cure", &packed, "--fresh", "--json"]);
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("resuming"));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["resumed_at_step"], Value::Null);
    assert_eq!(checkpoint_step(&d.join("specimens")), None, "the stale checkpoint was replaced and removed");
}
