//! Running a study: the cells' stages in order (aggregates and pours, then cures, then the load
//! cases in parallel), each through the runner's memo, so that what is stored is not computed
//! again; then the study's tables and plots.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{Cell, Source, Study, plan};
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
    let cells: Vec<&Cell> = study.cells.iter().collect();
    let Poured { cells: poured, aggregates, packs } = pours(store, &cells, todo.packs, progress)?;
    let packed: Vec<&str> = poured.iter().map(|(_, p)| p.id.as_str()).collect();
    let (cured, cures) = cure_all(store, &cells, &packed, todo.cures, progress)?;
    let cured_ids: Vec<&str> = cured.iter().map(|c| c.id.as_str()).collect();
    let (results, loads) = load_all(store, &cells, &cured_ids, todo.loads, progress)?;
    let computed = plan::Stages { aggregates, packs, cures, loads };
    let cells: Vec<CellOutcome> = poured
        .into_iter()
        .zip(cured)
        .zip(results)
        .map(|(((aggregate, packed), cured), result)| CellOutcome { aggregate, packed, cured, result })
        .collect();
    let mut files = super::table::write(study, &cells, out)?;
    let cavalieri = super::checks::cavalieri(store, &cells)?;
    if !cavalieri.is_empty() {
        files.extend(super::checks::write(&cavalieri, &out.join("cavalieri"))?);
    }
    Ok(Outcome { cells, computed, files, cavalieri })
}

/// What [`pours`] gave.
#[derive(Debug, Clone)]
pub struct Poured {
    /// Each cell's (aggregate, packed specimen).
    pub cells: Vec<(Stored, Stored)>,
    /// Aggregates drawn now (the rest were stored).
    pub aggregates: usize,
    /// Pours computed now.
    pub packs: usize,
}

/// The aggregate and packed specimen of each of `cells`, each distinct pour once.
/// `total`: the pours this run makes, for `progress`.
pub fn pours(
    store: &mut Runner,
    cells: &[&Cell],
    total: usize,
    progress: &(dyn Fn(&Event) + Sync),
) -> Result<Poured> {
    let (mut aggregates, mut packs) = (0, 0);
    let mut pours: HashMap<String, (Stored, Stored)> = HashMap::new();
    let mut out = Vec::with_capacity(cells.len());
    for cell in cells {
        let key = format!("{:?} {} {:?}", cell.source, cell.formwork.spec, cell.pack);
        if let Some(p) = pours.get(&key) {
            out.push(p.clone());
            continue;
        }
        let (aggregate, packed) = match &cell.source {
            Source::Stored(id) => {
                let aggregate = store.lookup_id(id)?;
                let packed = runner::store_packed(store, id, &cell.formwork, &cell.pack, &mut |_| {})?;
                (aggregate, packed)
            }
            Source::Draw { params, fill } => {
                let aggregate = runner::store_aggregate(store, params, fill)?;
                aggregates += usize::from(!aggregate.already_stored);
                let packed =
                    runner::store_packed(store, &aggregate.id, &cell.formwork, &cell.pack, &mut |_| {})?;
                (aggregate, packed)
            }
            Source::Nominal { draw, height_mm } => {
                let n =
                    runner::pour_to_height(store, draw, &cell.formwork, *height_mm, &cell.pack, &mut |_| {})?;
                aggregates += usize::from(!n.aggregate.already_stored);
                (n.aggregate, n.packed)
            }
        };
        if !packed.already_stored {
            packs += 1;
            progress(&Event { stage: "pack", done: packs, total });
        }
        pours.insert(key, (aggregate.clone(), packed.clone()));
        out.push((aggregate, packed));
    }
    Ok(Poured { cells: out, aggregates, packs })
}

/// Each of `cells` cured from its packed specimen (`packed`, one per cell), each distinct cure
/// once; with the number computed. `total`: the cures this run makes, for `progress`.
pub fn cure_all(
    store: &mut Runner,
    cells: &[&Cell],
    packed: &[&str],
    total: usize,
    progress: &(dyn Fn(&Event) + Sync),
) -> Result<(Vec<Stored>, usize)> {
    let mut computed = 0;
    let mut cures: HashMap<String, Stored> = HashMap::new();
    let mut out = Vec::with_capacity(cells.len());
    for (cell, packed) in cells.iter().zip(packed) {
        let key = runner::cure_recipe(packed, &cell.cure).key();
        if let Some(c) = cures.get(&key) {
            out.push(c.clone());
            continue;
        }
        let cured = runner::store_cured(store, packed, &cell.cure, &mut |_| {})?;
        if !cured.already_stored {
            computed += 1;
            progress(&Event { stage: "cure", done: computed, total });
        }
        cures.insert(key, cured.clone());
        out.push(cured);
    }
    Ok((out, computed))
}

/// Each of `cells`' case run on its cured specimen (`cured`, one per cell), distinct pairs once
/// and in parallel; with the number computed. `total`: the cases this run makes.
pub fn load_all(
    store: &mut Runner,
    cells: &[&Cell],
    cured: &[&str],
    total: usize,
    progress: &(dyn Fn(&Event) + Sync),
) -> Result<(Vec<Stored>, usize)> {
    let mut pair_of: HashMap<String, usize> = HashMap::new();
    let mut pairs = Vec::new();
    let mut result_of = Vec::with_capacity(cells.len());
    for (cell, cured) in cells.iter().zip(cured) {
        let key = runner::load_recipe(cured, &cell.case.1).key();
        let k = match pair_of.get(&key) {
            Some(k) => *k,
            None => {
                pairs.push(runner::prepare_load(store, cured, &cell.case.1, &cell.case.0)?);
                pair_of.insert(key, pairs.len() - 1);
                pairs.len() - 1
            }
        };
        result_of.push(k);
    }
    let first_todo = pairs.iter().filter(|p| matches!(p, LoadPair::Stored(_))).count();
    let results = crate::campaign::run_pairs(store, pairs, &|done, _| {
        if done > first_todo {
            progress(&Event { stage: "load", done: done - first_todo, total });
        }
    })?;
    let computed = results.iter().filter(|s| !s.already_stored).count();
    Ok((result_of.into_iter().map(|k| results[k].clone()).collect(), computed))
}
