//! Running a study: the cells' stages in order (aggregates and pours, then cures, then the load
//! cases in parallel), each through the runner's memo, so that what is stored is not computed
//! again; then the study's tables and plots.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{Source, Study, plan};
use crate::Result;
use crate::runner::{self, LoadPair, Runner, Stored};

/// Progress of a study's run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// The stage running: `pack`, `cure` or `load`.
    pub stage: &'static str,
    /// Distinct computations of the stage done so far in this run.
    pub done: usize,
    /// Distinct computations of the stage this run makes.
    pub total: usize,
}

/// One cell's stored stages.
#[derive(Debug, Clone)]
pub struct CellOutcome {
    /// The aggregate.
    pub aggregate: Stored,
    /// The packed specimen.
    pub packed: Stored,
    /// The cured specimen.
    pub cured: Stored,
    /// The result.
    pub result: Stored,
}

/// What a study's run did.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Every cell's stages, in the study's order.
    pub cells: Vec<CellOutcome>,
    /// The distinct stages computed now (the rest were stored).
    pub computed: plan::Stages<usize>,
    /// The tables and plots written.
    pub files: Vec<PathBuf>,
    /// The Cavalieri check of each aggregate packed as clones.
    pub cavalieri: Vec<crate::cavalieri::Comparison>,
}

/// Writes a ParaView series of every distinct result of `cells` (the outcome of [`run`]) into
/// `<out>/vtk/`, a snapshot every `every_ms` ms: `<result id prefix>-<case>.pvd`. Each case is
/// run again with snapshots (snapshots are not stored; the runs are deterministic).
pub fn write_series(
    store: &mut Runner,
    study: &Study,
    cells: &[CellOutcome],
    every_ms: f64,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let mut done: Vec<&str> = Vec::new();
    let mut files = Vec::new();
    for (cell, o) in study.cells.iter().zip(cells) {
        if done.contains(&o.result.id.as_str()) {
            continue;
        }
        done.push(&o.result.id);
        let dir = out.join("vtk").join(format!("{}-{}", &o.result.id[..12], cell.case.0));
        let r = runner::load_with_series(
            store,
            &o.cured.id,
            &cell.case.1,
            &cell.case.0,
            every_ms,
            Some(&dir),
            &mut |_| {},
        )?;
        files.push(r.pvd);
    }
    Ok(files)
}

/// Runs every cell of `study` on `store` and writes the study's tables and plots into `out`;
/// `plan` is the study's [`plan::plan`] on `store`, whose counts the progress reports against.
/// `progress` sees each stage's computations as they finish.
pub fn run(
    store: &mut Runner,
    study: &Study,
    plan: &plan::Plan,
    out: &Path,
    progress: &(dyn Fn(&Event) + Sync),
) -> Result<Outcome> {
    let todo = plan.todo;
    let mut computed = plan::Stages::default();
    // Aggregates and pours, each distinct one once.
    let mut pours: HashMap<String, (Stored, Stored)> = HashMap::new();
    let mut specimens = Vec::with_capacity(study.cells.len());
    for cell in &study.cells {
        let key = format!("{:?} {} {:?}", cell.source, cell.formwork.spec, cell.pack);
        if !pours.contains_key(&key) {
            let (aggregate, packed) = match &cell.source {
                Source::Stored(id) => {
                    let aggregate = store.lookup_id(id)?;
                    let packed = runner::store_packed(store, id, &cell.formwork, &cell.pack, &mut |_| {})?;
                    (aggregate, packed)
                }
                Source::Draw { params, fill } => {
                    let aggregate = runner::store_aggregate(store, params, fill)?;
                    computed.aggregates += usize::from(!aggregate.already_stored);
                    let packed =
                        runner::store_packed(store, &aggregate.id, &cell.formwork, &cell.pack, &mut |_| {})?;
                    (aggregate, packed)
                }
                Source::Nominal { draw, height_mm } => {
                    let n = runner::pour_to_height(
                        store,
                        draw,
                        &cell.formwork,
                        *height_mm,
                        &cell.pack,
                        &mut |_| {},
                    )?;
                    computed.aggregates += usize::from(!n.aggregate.already_stored);
                    (n.aggregate, n.packed)
                }
            };
            if !packed.already_stored {
                computed.packs += 1;
                progress(&Event { stage: "pack", done: computed.packs, total: todo.packs });
            }
            pours.insert(key.clone(), (aggregate, packed));
        }
        specimens.push(key);
    }
    // Cures.
    let mut cures: HashMap<String, Stored> = HashMap::new();
    let mut cured_of = Vec::with_capacity(study.cells.len());
    for (cell, key) in study.cells.iter().zip(&specimens) {
        let packed = &pours[key].1;
        let cure_key = runner::cure_recipe(&packed.id, &cell.cure).key();
        if !cures.contains_key(&cure_key) {
            let cured = runner::store_cured(store, &packed.id, &cell.cure, &mut |_| {})?;
            if !cured.already_stored {
                computed.cures += 1;
                progress(&Event { stage: "cure", done: computed.cures, total: todo.cures });
            }
            cures.insert(cure_key.clone(), cured);
        }
        cured_of.push(cure_key);
    }
    // Load cases, distinct pairs once, in parallel.
    let mut pair_of: HashMap<String, usize> = HashMap::new();
    let mut pairs = Vec::new();
    let mut result_of = Vec::with_capacity(study.cells.len());
    for (cell, key) in study.cells.iter().zip(&cured_of) {
        let cured = &cures[key];
        let load_key = runner::load_recipe(&cured.id, &cell.case.1).key();
        let k = match pair_of.get(&load_key) {
            Some(k) => *k,
            None => {
                pairs.push(runner::prepare_load(store, &cured.id, &cell.case.1, &cell.case.0)?);
                pair_of.insert(load_key, pairs.len() - 1);
                pairs.len() - 1
            }
        };
        result_of.push(k);
    }
    let first_todo = pairs.iter().filter(|p| matches!(p, LoadPair::Stored(_))).count();
    let results = crate::campaign::run_pairs(store, pairs, &|done, _| {
        if done > first_todo {
            progress(&Event { stage: "load", done: done - first_todo, total: todo.loads });
        }
    })?;
    computed.loads = results.iter().filter(|s| !s.already_stored).count();
    let cells: Vec<CellOutcome> = (0..study.cells.len())
        .map(|k| {
            let (aggregate, packed) = pours[&specimens[k]].clone();
            CellOutcome {
                aggregate,
                packed,
                cured: cures[&cured_of[k]].clone(),
                result: results[result_of[k]].clone(),
            }
        })
        .collect();
    let mut files = super::table::write(study, &cells, out)?;
    let cavalieri = super::checks::cavalieri(store, &cells)?;
    if !cavalieri.is_empty() {
        files.extend(super::checks::write(&cavalieri, &out.join("cavalieri"))?);
    }
    Ok(Outcome { cells, computed, files, cavalieri })
}
