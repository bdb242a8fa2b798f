//! `vspec study run|plan|status STUDY.toml`: one file from grading to results
//! (docs/STUDIES.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::{Value, json};
use vspec::runner::Runner;
use vspec::study::{Plan, Study};

use crate::progress::Progress;

/// `vspec study …`
#[derive(Subcommand)]
pub enum StudyCommand {
    /// Run a study: every stage that is not stored, then its tables (results, groups) and plots.
    #[command(allow_negative_numbers = true)]
    Run(RunArgs),
    /// What a study would run, what is stored already, and an estimate of the time.
    Plan(ReadArgs),
    /// Each cell's state (done, running, failed or pending, and the stage it waits at), from the
    /// store and, after `run --slurm`, from Slurm's squeue/sacct; and where the tables are.
    Status(ReadArgs),
    /// One stage of some cells into this store (a shard), its inputs copied from the study's
    /// store: what each task of `run --slurm` runs (docs/cluster.md).
    Task(crate::study_cluster::TaskArgs),
}

/// Arguments of `vspec study run`.
#[derive(Args)]
pub struct RunArgs {
    /// The study file
    pub file: PathBuf,
    /// Where the tables, plots and Slurm scripts go [default: STORE/studies/NAME]
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write a ParaView series of every result (OUT/vtk/ID-CASE/CASE.pvd), a snapshot every
    /// this many ms (each case is run again with snapshots)
    #[arg(long, value_name = "MS", conflicts_with = "slurm")]
    vtk_every_ms: Option<f64>,
    /// Only write the tables and plots: refuse (exit 2) if a cell is not stored, instead of
    /// computing it (the last job of `--slurm` runs this)
    #[arg(long, conflicts_with = "slurm")]
    tables_only: bool,
    /// Print JSON: {study, cells, computed: {aggregates, packs, cures, loads}, results,
    /// cavalieri: [{aggregate, reference, max_rel_height_diff, tolerance, pass}], files, wall_s};
    /// with --slurm: {study, cells, pending, stages: [{stage, tasks, job_id}], merge_job, dry_run,
    /// scripts}
    #[arg(long)]
    pub json: bool,
    /// Submit the missing cells to Slurm instead of running them here (docs/cluster.md).
    #[command(flatten)]
    pub slurm: crate::study_cluster::SlurmArgs,
}

/// Arguments of `vspec study plan` and `vspec study status`.
#[derive(Args)]
pub struct ReadArgs {
    /// The study file
    file: PathBuf,
    /// Print JSON: {study, cells, done, pending, stored, todo, estimate_s, axes, tables}; status
    /// adds {running, failed, states: [{at, state, next_stage, spheres, aggregate, packed, cured,
    /// result}], jobs}
    #[arg(long)]
    json: bool,
}

/// Runs `vspec study …`.
pub fn run(root: &Path, cmd: StudyCommand) -> Result<ExitCode> {
    match cmd {
        StudyCommand::Run(a) => run_study(root, a),
        StudyCommand::Plan(a) => plan(root, a, false),
        StudyCommand::Status(a) => plan(root, a, true),
        StudyCommand::Task(a) => crate::study_cluster::task(root, a),
    }
}

/// The folder of a study's tables and plots.
pub fn out_dir(root: &Path, study: &Study, out: Option<PathBuf>) -> PathBuf {
    out.unwrap_or_else(|| root.join("studies").join(&study.name))
}

fn stages_json(s: &vspec::study::plan::Stages<usize>) -> Value {
    json!({"aggregates": s.aggregates, "packs": s.packs, "cures": s.cures, "loads": s.loads})
}

pub fn duration(s: f64) -> String {
    match s {
        s if s < 90.0 => format!("{s:.0} s"),
        s if s < 5400.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// The study and its plan, on the store at `root` (an absent store is an empty one: everything
/// runs, and nothing is created).
fn read(root: &Path, file: &Path) -> Result<(Study, Plan)> {
    if root.join(vspec::store::CATALOG).exists() {
        let store = crate::open_existing_store(root)?;
        let study = Study::load(file, &store)?;
        let plan = vspec::study::plan(&store, &study)?;
        return Ok((study, plan));
    }
    let empty = std::env::temp_dir().join(format!("vspec-empty-store-{}", std::process::id()));
    let result = (|| -> Result<(Study, Plan)> {
        let store = Runner::new(vspec::store::Store::open(&empty)?, Default::default());
        let study = Study::load(file, &store)?;
        let plan = vspec::study::plan(&store, &study)?;
        Ok((study, plan))
    })();
    let _ = std::fs::remove_dir_all(&empty);
    result
}

/// Reads the study file against an empty store where the store at `root` does not exist yet, so
/// that a bad file is refused before a command that writes creates the store.
pub fn refuse_bad_file_first(root: &Path, file: &Path) -> Result<()> {
    if !root.join(vspec::store::CATALOG).exists() {
        read(root, file)?;
    }
    Ok(())
}

fn plan(root: &Path, a: ReadArgs, status: bool) -> Result<ExitCode> {
    let (study, plan) = read(root, &a.file)?;
    let out = out_dir(root, &study, None);
    let cluster = if status { crate::study_cluster::Cluster::read(&out)? } else { Default::default() };
    let states: Vec<Value> = study
        .cells
        .iter()
        .zip(&plan.cells)
        .enumerate()
        .map(|(k, (cell, c))| {
            let at: serde_json::Map<String, Value> = study
                .axes
                .iter()
                .zip(&cell.at)
                .map(|(axis, &k)| (axis.name.clone(), Value::from(axis.labels[k].clone())))
                .collect();
            json!({
                "at": at,
                "state": cluster.state(c.next_stage(), k),
                "next_stage": c.next_stage(),
                "spheres": c.spheres.round(),
                "aggregate": c.aggregate, "packed": c.packed, "cured": c.cured, "result": c.result,
            })
        })
        .collect();
    if a.json {
        let axes: Vec<Value> =
            study.axes.iter().map(|x| json!({"name": x.name, "values": x.labels})).collect();
        let mut o = json!({
            "study": study.name,
            "cells": study.cells.len(),
            "done": plan.done(),
            "pending": study.cells.len() - plan.done(),
            "stored": stages_json(&plan.stored),
            "todo": stages_json(&plan.todo),
            "estimate_s": plan.estimate_s,
            "axes": axes,
            "tables": out.join("results.parquet"),
        });
        if status {
            let count = |s: &str| states.iter().filter(|v| v["state"] == s).count();
            o["pending"] = json!(count("pending"));
            o["running"] = json!(count("running"));
            o["failed"] = json!(count("failed"));
            o["jobs"] = cluster.jobs_json();
            o["states"] = Value::from(states);
        }
        println!("{}", serde_json::to_string_pretty(&o)?);
        return Ok(ExitCode::SUCCESS);
    }
    let grid: Vec<String> = study.axes.iter().map(|x| format!("{} ({})", x.name, x.labels.len())).collect();
    println!("study {}: {} cells = {}", study.name, study.cells.len(), grid.join(" × "));
    println!("{:<12} {:>8} {:>8}", "stage", "stored", "to run");
    for (name, s, t) in [
        ("aggregates", plan.stored.aggregates, plan.todo.aggregates),
        ("pours", plan.stored.packs, plan.todo.packs),
        ("cures", plan.stored.cures, plan.todo.cures),
        ("load cases", plan.stored.loads, plan.todo.loads),
    ] {
        println!("{name:<12} {s:>8} {t:>8}");
    }
    println!(
        "{} of {} cells done; the rest takes about {} on this machine (a rough estimate: docs/STUDIES.md)",
        plan.done(),
        study.cells.len(),
        duration(plan.estimate_s)
    );
    if status {
        let count = |s: &str| states.iter().filter(|v| v["state"] == s).count();
        print!("{}", cluster.describe());
        println!(
            "cells: {} done, {} running, {} failed, {} pending",
            count("done"),
            count("running"),
            count("failed"),
            count("pending")
        );
        println!("\n{:<6} {:<8} {:<10} where on the grid", "cell", "state", "waits at");
        for (k, s) in states.iter().enumerate() {
            let at: Vec<String> = s["at"]
                .as_object()
                .map(|m| m.iter().map(|(a, v)| format!("{a}={}", v.as_str().unwrap_or(""))).collect())
                .unwrap_or_default();
            println!(
                "{k:<6} {:<8} {:<10} {}",
                s["state"].as_str().unwrap_or(""),
                s["next_stage"].as_str().unwrap_or("—"),
                at.join(" ")
            );
        }
        if out.join("results.parquet").exists() {
            println!("\ntables: {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn run_study(root: &Path, a: RunArgs) -> Result<ExitCode> {
    if a.slurm.slurm {
        return crate::study_cluster::submit(root, a);
    }
    let start = Instant::now();
    if let Some(e) = a.vtk_every_ms.filter(|e| !(e.is_finite() && *e > 0.0)) {
        return Err(vspec::Error::invalid("vtk-every-ms", format!("{e} ms"), "a time > 0 ms").into());
    }
    refuse_bad_file_first(root, &a.file)?;
    let mut store = crate::open_store(root)?;
    let study = Study::load(&a.file, &store)?;
    let plan = vspec::study::plan(&store, &study)?;
    let out = out_dir(root, &study, a.out);
    if a.tables_only && plan.done() < study.cells.len() {
        return Err(vspec::Error::Store(format!(
            "--tables-only: {} of {} cells of study {} are not stored; `vspec study status {}` shows \
             which, and `vspec study run {} --slurm` submits them",
            study.cells.len() - plan.done(),
            study.cells.len(),
            study.name,
            a.file.display(),
            a.file.display()
        ))
        .into());
    }
    let t = plan.todo;
    let total = (t.packs + t.cures + t.loads) as u64;
    if !a.json {
        eprintln!(
            "study {}: {} cells; to run: {} pours, {} cures, {} load cases (about {})",
            study.name,
            study.cells.len(),
            t.packs,
            t.cures,
            t.loads,
            duration(plan.estimate_s)
        );
    }
    let bar = Progress::new(&format!("study {}", study.name), total, false);
    let progress = |e: &vspec::study::Event| {
        let before = match e.stage {
            "pack" => 0,
            "cure" => t.packs,
            _ => t.packs + t.cures,
        };
        bar.set((before + e.done) as u64, &format!("{} {}/{}", e.stage, e.done, e.total));
    };
    let mut o = vspec::study::run(&mut store, &study, &plan, &out, &progress)?;
    drop(bar);
    if let Some(every) = a.vtk_every_ms {
        o.files.extend(vspec::study::write_series(&mut store, &study, &o.cells, every, &out)?);
    }
    let wall_s = start.elapsed().as_secs_f64();
    let cavalieri: Vec<Value> = o
        .cavalieri
        .iter()
        .map(|c| {
            json!({
                "aggregate": c.specimens.first().map(|s| s.specimen.aggregate.clone()),
                "reference": c.reference,
                "max_rel_height_diff": c.max_rel_height_diff,
                "tolerance": c.tolerance,
                "pass": c.pass,
            })
        })
        .collect();
    if a.json {
        let results: Vec<&str> = o.cells.iter().map(|c| c.result.id.as_str()).collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "study": study.name,
                "cells": study.cells.len(),
                "computed": stages_json(&o.computed),
                "results": results,
                "cavalieri": cavalieri,
                "files": o.files,
                "wall_s": wall_s,
            }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    let c = o.computed;
    println!(
        "study {}: {} cells in {:.1} s; computed {} aggregates, {} pours, {} cures, {} load cases (the rest was stored)",
        study.name,
        study.cells.len(),
        wall_s,
        c.aggregates,
        c.packs,
        c.cures,
        c.loads
    );
    for c in &cavalieri {
        println!(
            "Cavalieri check of the clones of {}: largest height difference {:.3} % (tolerance {:.1} %): {}",
            &c["aggregate"].as_str().unwrap_or("")[..12],
            100.0 * c["max_rel_height_diff"].as_f64().unwrap_or(f64::NAN),
            100.0 * c["tolerance"].as_f64().unwrap_or(f64::NAN),
            if c["pass"].as_bool() == Some(true) { "PASS" } else { "FAIL" }
        );
    }
    for f in &o.files {
        println!("  {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
