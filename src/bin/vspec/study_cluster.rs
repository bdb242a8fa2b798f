//! `vspec study run --slurm`, `vspec study task` and the cluster's side of `vspec study status`
//! (docs/cluster.md).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{Value, json};
use vspec::study::Study;
use vspec::study::slurm::{self, Jobs, Options};
use vspec::study::task::{Stage, run_task};

use crate::study::{RunArgs, out_dir};

/// The `--slurm` flags of `vspec study run`.
#[derive(Args)]
pub struct SlurmArgs {
    /// Submit the study's missing cells to Slurm as array jobs (pours, then cures, then load
    /// cases, then a merge job) instead of running them here; writes the sbatch scripts into
    /// OUT/slurm/
    #[arg(long)]
    pub slurm: bool,
    /// The partition to run in [default: the cluster's default]
    #[arg(long, value_name = "P", requires = "slurm")]
    partition: Option<String>,
    /// At most this many tasks of a stage at once (sbatch --array=…%N) [default: no limit]
    #[arg(long, value_name = "N", requires = "slurm", value_parser = clap::value_parser!(u64).range(1..))]
    max_parallel: Option<u64>,
    /// Node-local scratch folder for the tasks' shard stores [default: $TMPDIR, else /tmp, on
    /// the node]
    #[arg(long, value_name = "DIR", requires = "slurm")]
    scratch: Option<PathBuf>,
    /// Write the scripts (and OUT/slurm/submit.sh, which submits them) but submit nothing
    #[arg(long, requires = "slurm")]
    dry_run: bool,
    /// Distinct computations per task [default: 1; more where a stage would have over 1,000 tasks]
    #[arg(long, value_name = "N", requires = "slurm", value_parser = clap::value_parser!(u64).range(1..))]
    cells_per_task: Option<u64>,
    /// Cores per task (sbatch --cpus-per-task, and vspec --threads) [default: 1]
    #[arg(long, value_name = "N", requires = "slurm", value_parser = clap::value_parser!(u64).range(1..))]
    cpus_per_task: Option<u64>,
    /// One more #SBATCH line for every script, verbatim (repeatable): --sbatch-arg=--time=2:00:00
    #[arg(long = "sbatch-arg", value_name = "ARG", requires = "slurm", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
}

/// Arguments of `vspec study task`.
#[derive(Args)]
pub struct TaskArgs {
    /// The study file
    file: PathBuf,
    /// The stage: pack (aggregates and pours), cure or load
    #[arg(long)]
    stage: String,
    /// The cells (0-based indices into the study's grid, as `vspec study status` numbers them),
    /// comma-separated
    #[arg(long, value_name = "LIST")]
    cells: String,
    /// The study's store, where the cells' inputs are (read; the task writes into --store)
    #[arg(long, value_name = "DIR")]
    inputs: PathBuf,
    /// Print JSON: {stage, cells, copied, computed, already_done, skipped: [{cell, reason}], wall_s}
    #[arg(long)]
    json: bool,
}

/// The cells of `--cells`.
fn cell_list(text: &str) -> Result<Vec<usize>> {
    let cells: Option<Vec<usize>> = text.split(',').map(|c| c.trim().parse().ok()).collect();
    match cells {
        Some(c) if !c.is_empty() => Ok(c),
        _ => Err(vspec::Error::invalid("cells", text, "cell indices separated by commas, e.g. 0,4,7").into()),
    }
}

/// Runs `vspec study task`: exit 1 if a cell was skipped (its input is missing).
pub fn task(root: &Path, a: TaskArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let stage = Stage::parse(&a.stage)?;
    let cells = cell_list(&a.cells)?;
    let inputs = crate::open_existing_store(&a.inputs)?;
    let study = Study::load(&a.file, &inputs)?;
    let mut shard = crate::open_store(root)?;
    let o = run_task(&mut shard, &inputs, &study, stage, &cells)?;
    let wall_s = start.elapsed().as_secs_f64();
    if a.json {
        let skipped: Vec<Value> = o.skipped.iter().map(|(c, r)| json!({"cell": c, "reason": r})).collect();
        let v = json!({
            "stage": stage.name(), "cells": cells, "copied": o.copied, "computed": o.computed,
            "already_done": o.already_done, "skipped": skipped, "wall_s": wall_s,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for (c, r) in &o.skipped {
            eprintln!("cell {c} skipped: {r}");
        }
        println!(
            "study {} {} of cells {}: {} computed, {} stored already, {} skipped; {} inputs copied; {:.1} s",
            study.name,
            stage.name(),
            a.cells,
            o.computed,
            o.already_done.len(),
            o.skipped.len(),
            o.copied,
            wall_s
        );
    }
    Ok(if o.skipped.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// The absolute form of `path` (which exists).
fn absolute(path: &Path, what: &str) -> Result<PathBuf> {
    path.canonicalize().with_context(|| format!("{what} {}", path.display()))
}

/// Runs `vspec study run --slurm`.
pub fn submit(root: &Path, a: RunArgs) -> Result<ExitCode> {
    let s = &a.slurm;
    if !s.dry_run {
        // Before anything is written.
        slurm::require_sbatch()?;
    }
    crate::study::refuse_bad_file_first(root, &a.file)?;
    let store = crate::open_store(root)?;
    let study = Study::load(&a.file, &store)?;
    let plan = vspec::study::plan(&store, &study)?;
    let out = out_dir(root, &study, a.out.clone());
    let dir = slurm::folder(&out);
    if !s.dry_run {
        let cluster = Cluster::read(&out)?;
        if cluster.jobs.is_some() {
            let busy = slurm::active(&cluster.states);
            if !busy.is_empty() {
                anyhow::bail!(
                    "the study's jobs {} are still queued or running (`vspec study status {}`): wait for \
                     them, or scancel them, before submitting again",
                    busy.join(", "),
                    a.file.display()
                );
            }
        }
    }
    let opts = Options {
        partition: s.partition.clone(),
        max_parallel: s.max_parallel.map(|m| m as usize),
        scratch: s.scratch.clone(),
        cells_per_task: s.cells_per_task.unwrap_or(1) as usize,
        cpus_per_task: s.cpus_per_task.unwrap_or(1) as usize,
        sbatch_args: s.sbatch_args.clone(),
    };
    let shares = slurm::share_out(&plan, opts.cells_per_task);
    let pending = study.cells.len() - plan.done();
    let stages_json = |jobs: Option<&Jobs>| -> Vec<Value> {
        shares
            .iter()
            .map(|t| {
                let id =
                    jobs.and_then(|j| j.stages.iter().find(|(_, s)| s.stage == t.stage)).map(|(id, _)| id);
                let cells = t.cell_task.iter().filter(|c| c.is_some()).count();
                json!({"stage": t.stage, "tasks": t.tasks.len(), "cells": cells, "job_id": id})
            })
            .collect()
    };
    if shares.is_empty() {
        if a.json {
            let v = json!({"study": study.name, "cells": study.cells.len(), "pending": 0, "stages": [],
                "merge_job": null, "dry_run": s.dry_run, "scripts": []});
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            println!(
                "study {}: all {} cells are stored; nothing to submit (`vspec study run {} --tables-only` writes the tables)",
                study.name,
                study.cells.len(),
                a.file.display()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let vspec = absolute(&std::env::current_exe()?, "the vspec binary")?;
    let paths = (vspec.as_path(), absolute(root, "the store")?, absolute(&a.file, "the study file")?);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
    let dir = absolute(&dir, "the study's folder")?;
    let scripts = slurm::write_scripts(&dir, &study, &shares, &opts, (paths.0, &paths.1, &paths.2))?;
    let jobs = if s.dry_run { None } else { Some(slurm::submit(&dir, &shares)?) };
    if a.json {
        let v = json!({
            "study": study.name, "cells": study.cells.len(), "pending": pending,
            "stages": stages_json(jobs.as_ref()), "merge_job": jobs.as_ref().map(|j| &j.merge),
            "dry_run": s.dry_run, "scripts": scripts,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("study {}: {pending} of {} cells to run", study.name, study.cells.len());
    for t in stages_json(jobs.as_ref()) {
        println!(
            "  {:<5} {:>5} tasks for {:>5} cells{}",
            t["stage"].as_str().unwrap_or(""),
            t["tasks"],
            t["cells"],
            t["job_id"].as_str().map(|j| format!("   job {j}")).unwrap_or_default()
        );
    }
    match &jobs {
        Some(j) => println!(
            "  merge job {}; follow with `vspec study status {}`; logs in {}",
            j.merge,
            a.file.display(),
            dir.join("logs").display()
        ),
        None => println!(
            "dry run: scripts in {}; submit them with `bash {}`",
            dir.display(),
            dir.join("submit.sh").display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}

/// The last submission of a study and its tasks' states, where Slurm is there.
#[derive(Default)]
pub struct Cluster {
    jobs: Option<Jobs>,
    states: HashMap<(String, usize), String>,
}

impl Cluster {
    /// The submission recorded in the study folder `out`, with Slurm's states of its tasks.
    pub fn read(out: &Path) -> Result<Self> {
        let jobs = slurm::read_jobs(&slurm::folder(out))?;
        let states = jobs.as_ref().map(slurm::task_states).unwrap_or_default();
        Ok(Self { jobs, states })
    }

    /// A cell's state (done, running, failed, pending) from its next stage.
    pub fn state(&self, next: Option<&str>, cell: usize) -> &'static str {
        slurm::cell_state(self.jobs.as_ref(), &self.states, next, cell)
    }

    /// The jobs for JSON: {submitted_utc, stages: [{stage, job_id, tasks}], merge_job}, or null.
    pub fn jobs_json(&self) -> Value {
        self.jobs.as_ref().map_or(Value::Null, |j| {
            let stages: Vec<Value> = j
                .stages
                .iter()
                .map(|(id, s)| json!({"stage": s.stage, "job_id": id, "tasks": s.tasks.len()}))
                .collect();
            json!({"submitted_utc": j.submitted_utc, "stages": stages, "merge_job": j.merge})
        })
    }

    /// A line per job of the last submission, or nothing.
    pub fn describe(&self) -> String {
        let Some(j) = &self.jobs else { return String::new() };
        let mut s = format!("submitted to Slurm {}:", j.submitted_utc);
        for (id, t) in &j.stages {
            s += &format!(" {} job {id} ({} tasks);", t.stage, t.tasks.len());
        }
        s + &format!(" merge job {}\n", j.merge)
    }
}
