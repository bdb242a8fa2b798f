//! ParaView series of load cases (docs/LOAD_CASES.md, "ParaView series"): the case run with
//! snapshots, its result stored as usual. Snapshots are not stored: for a result in the store
//! the run is repeated, and since it is deterministic the series is that of the stored result.

use std::path::{Path, PathBuf};

use super::{Runner, Stored, prepare_job};
use crate::Result;
use crate::load::{self, Case};
use crate::report::paraview::{self, Bond};

/// A result and its series.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The result (stored now, or found stored).
    pub result: Stored,
    /// The series' index (`.pvd`).
    pub pvd: PathBuf,
    /// Snapshots written.
    pub frames: usize,
}

/// The folder of the series of result `id` on `store`: `<store>/vtk/<id>/`.
pub fn series_dir(store: &Runner, id: &str) -> PathBuf {
    store.root().join("vtk").join(id)
}

/// Runs `case` on the cured specimen `specimen_id` with a snapshot every `every_ms` ms, stores
/// its result unless it is stored, and writes the series into `dir` (default: [`series_dir`])
/// as `<case name>.pvd` and its `.vtp` files.
pub fn load_with_series(
    store: &mut Runner,
    specimen_id: &str,
    case: &Case,
    case_name: &str,
    every_ms: f64,
    dir: Option<&Path>,
    progress: &mut dyn FnMut(&load::Progress),
) -> Result<Recorded> {
    let job = prepare_job(store, specimen_id, case, case_name)?;
    let out = job.run_recorded(Some(every_ms), progress)?;
    let bonds: Vec<Bond> =
        job.state.contacts.iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j, c.kappa)).collect();
    let (d, m) = (job.state.d_mm.clone(), job.state.m_g.clone());
    let result = match store.lookup(&super::load_recipe(&job.specimen_id, case))? {
        Some(stored) => stored,
        None => job.finish(store, &out)?,
    };
    let dir = dir.map_or_else(|| series_dir(store, &result.id), Path::to_path_buf);
    let stem: String =
        case_name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    let pvd = paraview::write_series(&dir, &stem, &out.snapshots, (&d, &m), &bonds)?;
    Ok(Recorded { result, pvd, frames: out.snapshots.len() })
}
