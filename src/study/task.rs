//! One stage of a share of a study's cells, run into a store of its own (a shard) with its
//! inputs taken from the study's store: what a cluster's array task does (docs/cluster.md).
//! The task reads the study's store once, copies the objects its cells start from (with their
//! ancestors) into the shard, and computes the stage there; the caller merges the shard back
//! ([`crate::store::Store::merge_from`]). Nothing is shared but the two stores' folders.

use std::collections::BTreeSet;

use super::run::{Event, cure_all, load_all, pours};
use super::{Cell, Source, Study, plan};
use crate::runner::Runner;
use crate::{Error, Result};

/// A stage a cluster runs as one array job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Aggregates and pours.
    Pack,
    /// Cures.
    Cure,
    /// Load cases.
    Load,
}

impl Stage {
    /// The stages in their order.
    pub const ALL: [Stage; 3] = [Stage::Pack, Stage::Cure, Stage::Load];

    /// Its name: `pack`, `cure`, `load`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pack => "pack",
            Self::Cure => "cure",
            Self::Load => "load",
        }
    }

    /// The stage named `name`.
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| Error::invalid("stage", name, "one of pack, cure, load"))
    }

    /// The stage that computes a cell whose first missing stage is `next`
    /// ([`plan::CellPlan::next_stage`]): an aggregate is drawn by its pour's task.
    pub fn of_next(next: &str) -> Option<Self> {
        match next {
            "aggregate" | "pack" => Some(Self::Pack),
            "cure" => Some(Self::Cure),
            "load" => Some(Self::Load),
            _ => None,
        }
    }

    /// The key by which cells share this stage's computation.
    pub fn key(self, c: &plan::CellPlan) -> &str {
        match self {
            Self::Pack => &c.keys.packs,
            Self::Cure => &c.keys.cures,
            Self::Load => &c.keys.loads,
        }
    }

    /// Whether `c`'s output of this stage is stored.
    pub fn done(self, c: &plan::CellPlan) -> bool {
        match self {
            Self::Pack => c.packed.is_some(),
            Self::Cure => c.cured.is_some(),
            Self::Load => c.result.is_some(),
        }
    }
}

/// What a task did.
#[derive(Debug, Clone, Default)]
pub struct TaskOutcome {
    /// Objects copied from the study's store into the shard (inputs, with their ancestors).
    pub copied: usize,
    /// The stage's distinct computations made now.
    pub computed: usize,
    /// Cells whose stage was stored already.
    pub already_done: Vec<usize>,
    /// Cells left out, and why (their input is not in the study's store).
    pub skipped: Vec<(usize, String)>,
}

/// Runs `stage` for the cells `cells` (indices into `study.cells`) into `shard`, with the
/// objects they start from copied from `inputs` (the study's store). A cell whose input is
/// not in `inputs` (its earlier task failed) is skipped, and said so.
pub fn run_task(
    shard: &mut Runner,
    inputs: &Runner,
    study: &Study,
    stage: Stage,
    cells: &[usize],
) -> Result<TaskOutcome> {
    let n = study.cells.len();
    if let Some((k, c)) = cells.iter().enumerate().find(|(_, c)| **c >= n) {
        return Err(Error::invalid_at(
            "cells",
            k,
            c,
            format!("a cell of the study (0 to {})", n.saturating_sub(1)),
        ));
    }
    let sub = Study { cells: cells.iter().map(|&c| study.cells[c].clone()).collect(), ..study.clone() };
    let found = plan::plan(inputs, &sub)?;
    let mut outcome = TaskOutcome::default();
    let mut wanted: Vec<String> = Vec::new();
    let mut keep: Vec<(&Cell, Option<String>)> = Vec::new();
    for (k, (cell, c)) in sub.cells.iter().zip(&found.cells).enumerate() {
        let index = cells[k];
        if stage.done(c) {
            outcome.already_done.push(index);
            continue;
        }
        let input: std::result::Result<Option<String>, &str> = match stage {
            Stage::Pack => Ok(match &cell.source {
                Source::Stored(id) => Some(id.clone()),
                _ => None,
            }),
            Stage::Cure => c.packed.clone().map(Some).ok_or("its pour"),
            Stage::Load => c.cured.clone().map(Some).ok_or("its cure"),
        };
        match input {
            Ok(i) => {
                wanted.extend(i.clone());
                keep.push((cell, i));
            }
            Err(what) => outcome.skipped.push((
                index,
                format!("{what} is not in the study's store (did its task fail? `vspec study status` says)"),
            )),
        }
    }
    if !wanted.is_empty() {
        let set: BTreeSet<String> = inputs.with_ancestors(&wanted)?;
        let r = shard.merge_from(inputs, Some(&set))?;
        if let Some(bad) = r.refused.first() {
            return Err(Error::Store(format!("input {} did not verify: {}", bad.id, bad.reason)));
        }
        outcome.copied = r.merged.len();
    }
    let todo: Vec<&Cell> = keep.iter().map(|(c, _)| *c).collect();
    let ids: Vec<&str> = keep.iter().map(|(_, i)| i.as_deref().unwrap_or("")).collect();
    // A task reports when it ends (its log line), not as it goes.
    let quiet = &|_: &Event| {};
    outcome.computed = match stage {
        Stage::Pack => pours(shard, &todo, 0, quiet)?.packs,
        Stage::Cure => cure_all(shard, &todo, &ids, 0, quiet)?.1,
        Stage::Load => load_all(shard, &todo, &ids, 0, quiet)?.1,
    };
    Ok(outcome)
}
