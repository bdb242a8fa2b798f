//! Studies: one TOML file from grading to results (docs/STUDIES.md). A study names the
//! aggregate, the pack (a formwork, or clones on one section), the material or cure, and the
//! load cases; every list value in the first three sections is a grid axis, and the cases are
//! one more. Each cell of the grid is a chain of memoized stages, so a rerun computes nothing
//! and a grown grid computes only its new cells.
//!
//! The study layer builds parameters and calls the runner; it has no physics and no storage of
//! its own (docs/ARCHITECTURE.md).
//!
//! - [`file`](mod@file): the study file and its grid.
//! - [`plan`](mod@plan): what is stored already, what would run, and an estimate of the time.
//! - [`run`](mod@run): computing the missing stages and results.
//! - [`table`]: the study's results table and its group table (mean ± sd over seeds).
//! - [`plots`]: the study's plots.
//! - [`checks`]: the Cavalieri check of clones.
//! - [`task`]: one stage of a share of the cells, into a shard store (a cluster's array task).
//! - [`slurm`]: the sbatch scripts of a study, their submission and their jobs' states.

pub mod checks;
pub mod file;
pub mod plan;
pub mod plots;
pub mod run;
pub mod slurm;
pub mod table;
pub mod task;

use std::path::PathBuf;

use crate::aggregate::AggregateParams;
use crate::cure::CureParams;
use crate::geometry::formwork::Formwork;
use crate::load::Case;
use crate::pack::PackParams;

pub use plan::{CellPlan, Plan, plan};
pub use run::{Event, Outcome, run, write_series};

/// A study, read and resolved against a store: its axes and every cell of its grid.
#[derive(Debug, Clone)]
pub struct Study {
    /// Its name (the file's `name`, else the file's stem): it names the output folder.
    pub name: String,
    /// The file it was read from.
    pub path: PathBuf,
    /// The grid's axes, outermost first: every list value of `[aggregate]`, `[pack]` and
    /// `[cure]` (in that order, keys alphabetical within a section), then the cases.
    pub axes: Vec<Axis>,
    /// Every cell, the first axis outermost.
    pub cells: Vec<Cell>,
}

/// One axis of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// `section.key` (`aggregate.seed`, `cure.kappa`), or `case`.
    pub name: String,
    /// Its values as written (numbers in their shortest exact form).
    pub labels: Vec<String>,
}

impl Axis {
    /// Whether the axis is a seed: the group table averages over seeds.
    pub fn is_seed(&self) -> bool {
        self.name.ends_with(".seed")
    }
}

/// Where a cell's aggregate comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Drawn for a volume (`fill`, as `vspec aggregate --fill`).
    Draw {
        /// The draw.
        params: AggregateParams,
        /// The fill as written, for the aggregate's summary.
        fill: String,
    },
    /// Drawn so that its pour fills the formwork to `height_mm` (as `vspec pack --grading`):
    /// the draw's volume, φ and convention are set by the search.
    Nominal {
        /// The grading, cut, size law, density and seed of the draw.
        draw: AggregateParams,
        /// The height to fill to, mm.
        height_mm: f64,
    },
    /// A stored aggregate (its full id).
    Stored(String),
}

/// One cell: the stages of one (specimen, case).
#[derive(Debug, Clone)]
pub struct Cell {
    /// Its value on each axis (an index into the axis's labels), in the order of
    /// [`Study::axes`].
    pub at: Vec<usize>,
    /// The aggregate.
    pub source: Source,
    /// The formwork.
    pub formwork: Formwork,
    /// The shape's name (cube, cylinder, prism).
    pub shape: String,
    /// The packing protocol.
    pub pack: PackParams,
    /// The material, as written (a name or an id), if the cure names one.
    pub material: Option<String>,
    /// The curing protocol (the material's contact law, then the section's own keys).
    pub cure: CureParams,
    /// The case's name and the case.
    pub case: (String, Case),
}

impl Study {
    /// The label of `cell` on the axis named `axis`, if the study has that axis.
    pub fn label(&self, cell: &Cell, axis: &str) -> Option<&str> {
        let k = self.axes.iter().position(|a| a.name == axis)?;
        Some(self.axes[k].labels[cell.at[k]].as_str())
    }
}
