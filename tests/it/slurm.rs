//! Studies on a real Slurm (docs/cluster.md): `.ci/run` starts a one-node cluster with
//! `scripts/slurm-local.sh up`. A study through `--slurm` gives the ids of a plain run byte for
//! byte; a killed task leaves a hole that a rerun fills, submitting only that cell. Without
//! Slurm the test fails with the line that says how to start it.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::study::small;
use crate::{catalog_ids, tempdir, vspec, vspec_json};

/// Fails unless a Slurm node is up and accepting jobs.
fn slurm_is_up() {
    let up = Command::new("sinfo").args(["-h", "-o", "%T"]).output().is_ok_and(|o| {
        o.status.success()
            && String::from_utf8_lossy(&o.stdout).lines().any(|l| {
                ["idle", "mixed", "alloc", "allocated", "completing"].contains(&l.trim_end_matches('*'))
            })
    });
    assert!(
        up,
        "Slurm is not running here: start a one-node cluster with `sudo scripts/slurm-local.sh up` (.ci/run does)"
    );
}

/// Waits until Slurm's job `id` has ended (it depends on all the others of its submission).
fn wait_for(id: &str, limit: Duration) {
    let start = Instant::now();
    loop {
        let out = Command::new("scontrol").args(["show", "job", "-o", id]).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        let state = text.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("GONE");
        if !["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED"].contains(&state) {
            return;
        }
        if start.elapsed() > limit {
            let q = Command::new("squeue").output().unwrap();
            panic!("job {id} still {state} after {limit:?}:\n{}", String::from_utf8_lossy(&q.stdout));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn job_of<'a>(submitted: &'a Value, stage: &str) -> &'a str {
    let stages = submitted["stages"].as_array().unwrap();
    stages.iter().find(|s| s["stage"] == stage).and_then(|s| s["job_id"].as_str()).unwrap()
}

#[test]
fn a_study_on_slurm_gives_the_plain_runs_ids_and_a_rerun_fills_a_killed_tasks_hole() {
    slurm_is_up();
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), small("[3, 4]")).unwrap();
    let scratch = d.join("scratch");
    std::fs::create_dir_all(&scratch).unwrap();
    let scratch = scratch.to_str().unwrap();
    let limit = Duration::from_secs(600);

    let sub =
        vspec_json(d, &["study", "run", "s.toml", "--slurm", "--scratch", scratch, "--max-parallel", "2"]);
    let tasks: Vec<(&str, u64)> = sub["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["stage"].as_str().unwrap(), s["tasks"].as_u64().unwrap()))
        .collect();
    assert_eq!(tasks, [("pack", 2), ("cure", 2), ("load", 4)], "{sub}");
    // Kill the load task of cell 1 (seed 3, tension) while it waits for the cures.
    let load = job_of(&sub, "load").to_string();
    let cancel = Command::new("scancel").arg(format!("{load}_1")).status().unwrap();
    assert!(cancel.success());
    // A second submission while the first runs is refused.
    let busy = vspec(d, &["study", "run", "s.toml", "--slurm"]);
    assert_eq!(busy.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&busy.stderr).contains("still queued or running"));
    wait_for(sub["merge_job"].as_str().unwrap(), limit);

    let status = vspec_json(d, &["study", "status", "s.toml"]);
    assert_eq!((status["done"].as_u64(), status["failed"].as_u64()), (Some(3), Some(1)), "{status}");
    assert_eq!(status["states"][1]["state"], "failed");
    assert_eq!(status["states"][1]["next_stage"], "load");
    assert_eq!(status["jobs"]["stages"][2]["job_id"].as_str(), Some(load.as_str()));
    assert!(!d.join("specimens/studies/s/results.csv").exists(), "no tables of a study with a hole");

    // The rerun submits that one cell's case, and nothing else.
    let again = vspec_json(d, &["study", "run", "s.toml", "--slurm", "--scratch", scratch]);
    assert_eq!(again["pending"].as_u64(), Some(1));
    let stages = again["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 1, "{again}");
    assert_eq!((stages[0]["stage"].as_str(), stages[0]["tasks"].as_u64()), (Some("load"), Some(1)));
    wait_for(again["merge_job"].as_str().unwrap(), limit);
    let status = vspec_json(d, &["study", "status", "s.toml"]);
    assert_eq!(status["done"].as_u64(), Some(4), "{status}");
    assert!(d.join("specimens/studies/s/results.csv").exists(), "the merge job wrote the tables");

    // Byte for byte the plain run's objects: the same result ids, the same catalog.
    let plain = vspec_json(d, &["--store", "plain", "study", "run", "s.toml"]);
    let merged: Vec<&Value> = status["states"].as_array().unwrap().iter().map(|s| &s["result"]).collect();
    let plain_results: Vec<&Value> = plain["results"].as_array().unwrap().iter().collect();
    assert_eq!(merged, plain_results);
    assert_eq!(catalog_ids(d, "specimens"), catalog_ids(d, "plain"));
    assert_eq!(vspec_json(d, &["verify"])["clean"], true);
    assert_eq!(std::fs::read_dir(scratch).unwrap().count(), 0, "the tasks removed their shards");
}

/// `vspec args` in `dir` with a PATH that has no Slurm.
fn without_slurm(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(args)
        .current_dir(dir)
        .env_remove("VSPEC_STORE")
        .env("PATH", "/nonexistent")
        .output()
        .unwrap()
}

#[test]
fn without_sbatch_a_submission_is_one_line_naming_it_and_a_dry_run_writes_the_scripts() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), small("[3, 4]")).unwrap();
    let out = without_slurm(d, &["study", "run", "s.toml", "--slurm"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("sbatch is not on PATH") && err.contains("--dry-run"), "{err}");
    assert!(!d.join("specimens").exists(), "nothing written");

    let args = [
        "study",
        "run",
        "s.toml",
        "--slurm",
        "--dry-run",
        "--json",
        "--partition",
        "debug",
        "--max-parallel",
        "3",
        "--cells-per-task",
        "2",
        "--sbatch-arg=--time=1:00:00",
    ];
    let out = without_slurm(d, &args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dry_run"], true);
    assert!(v["merge_job"].is_null());
    let tasks: Vec<u64> =
        v["stages"].as_array().unwrap().iter().map(|s| s["tasks"].as_u64().unwrap()).collect();
    assert_eq!(tasks, [1, 1, 2], "2 pours, 2 cures and 4 cases, two a task");
    let slurm = d.join("specimens/studies/s/slurm");
    for f in v["scripts"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(Path::new(f).is_absolute(), "{f}");
        let syntax = Command::new("bash").args(["-n", f]).status().unwrap();
        assert!(syntax.success(), "{f} is not valid bash");
    }
    let load = std::fs::read_to_string(slurm.join("3-load.sbatch")).unwrap();
    for line in
        ["#SBATCH --partition=debug", "#SBATCH --array=0-1%3", "#SBATCH --time=1:00:00", "CELLS=(0,1 2,3)"]
    {
        assert!(load.lines().any(|l| l == line), "no line {line:?} in:\n{load}");
    }
    let merge = std::fs::read_to_string(slurm.join("merge.sbatch")).unwrap();
    assert!(merge.contains("study run \"$STUDY\" --tables-only"), "{merge}");
    assert!(!slurm.join("jobs.json").exists(), "a dry run submits nothing");
    let status = vspec_json(d, &["study", "status", "s.toml"]);
    assert_eq!((status["pending"].as_u64(), status["jobs"].is_null()), (Some(4), true));
    // The cluster flags need --slurm.
    let out = without_slurm(d, &["study", "run", "s.toml", "--partition", "debug"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--slurm"));
}

#[test]
fn a_task_skips_a_cell_whose_input_is_missing_and_refuses_bad_cells() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), small("[3]")).unwrap();
    vspec_json(
        d,
        &["--store", "study", "aggregate", "--grading", "B8", "--cut-mm", "1", "--fill", "box:1x1x1"],
    );
    let out = vspec(
        d,
        &[
            "--store", "shard", "study", "task", "s.toml", "--stage", "cure", "--cells", "0,1", "--inputs",
            "study", "--json",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["skipped"].as_array().unwrap().len(), 2, "{v}");
    assert!(
        v["skipped"][0]["reason"].as_str().unwrap().contains("its pour is not in the study's store"),
        "{v}"
    );
    // The pour's task, then the cure's: each a shard merged into the study's store.
    let pack = vspec_json(
        d,
        &[
            "--store", "shard1", "study", "task", "s.toml", "--stage", "pack", "--cells", "0", "--inputs",
            "study",
        ],
    );
    assert_eq!(pack["computed"].as_u64(), Some(1));
    vspec_json(d, &["store", "merge", "shard1", "--into", "study"]);
    let cure = vspec_json(
        d,
        &[
            "--store", "shard2", "study", "task", "s.toml", "--stage", "cure", "--cells", "0,1", "--inputs",
            "study",
        ],
    );
    assert_eq!((cure["computed"].as_u64(), cure["copied"].as_u64()), (Some(1), Some(2)), "{cure}");
    for (cells, expected) in
        [("x", "cell indices separated by commas"), ("7", "a cell of the study (0 to 1)")]
    {
        let err = crate::vspec_fails(
            d,
            &[
                "--store", "shard3", "study", "task", "s.toml", "--stage", "load", "--cells", cells,
                "--inputs", "study",
            ],
        );
        assert!(err.contains(expected), "{err}");
    }
    let err = crate::vspec_fails(
        d,
        &[
            "--store", "shard3", "study", "task", "s.toml", "--stage", "crush", "--cells", "0", "--inputs",
            "study",
        ],
    );
    assert!(err.contains("stage = crush: expected one of pack, cure, load"), "{err}");
}
