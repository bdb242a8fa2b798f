//! The one place that touches the store for the stages (docs/ARCHITECTURE.md): compute the
//! recipe key, return the stored object if the work was done, else load the parents, run the
//! stage and store its output. Every stage, load cases and campaigns included, goes through
//! [`Runner::lookup`] and [`Runner::commit`]; [`memo`] is the two in one.
//!
//! - [`stages`]: aggregates, packs and cures.
//! - [`loads`]: load cases and their results.
//! - [`pictures`]: the PNG and VTK files of a result.
//! - [`checkpoints`]: the files that let a killed run resume.
//! - [`calibration`]: calibrating to a named concrete, trial by stored trial.
//! - [`nominal`]: specimens poured to their nominal height.
//! - [`series`]: ParaView series of load cases.
//! - [`bench`](mod@bench): the cured-material benchmark, each stage timed.

pub mod bench;
pub mod calibration;
pub mod checkpoints;
pub mod loads;
pub mod nominal;
pub mod pictures;
pub mod series;
pub mod stages;

use std::ops::{Deref, DerefMut};

use crate::Result;
use crate::checkpoint::Checkpoints;
pub use crate::objects::aggregate::read_particles as aggregate_particles;
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
pub use crate::objects::specimen::{shape_name, specimen_spheres};
use crate::store::canonical::Recipe;
use crate::store::{GcReport, NewObject, ObjectRecord, Store};
pub use calibration::{Calibrated, Calibration, calibrate, material_params, shipped_params};
pub use checkpoints::{Checkpointer, Policy};
pub use loads::{
    LoadJob, LoadPair, Matched, case_recipe, load_recipe, match_1d, prepare_job, prepare_load, store_case,
    store_loaded,
};
pub use nominal::{Nominal, pour_to_height, stored_pour};
pub use pictures::picture_path;
pub use series::{Recorded, load_with_series, series_dir};
pub use stages::*;

/// A store and the checkpoint policy of the runs made on it.
pub struct Runner {
    store: Store,
    checkpoints: Policy,
}

impl Deref for Runner {
    type Target = Store;
    fn deref(&self) -> &Store {
        &self.store
    }
}

impl DerefMut for Runner {
    fn deref_mut(&mut self) -> &mut Store {
        &mut self.store
    }
}

impl Runner {
    /// Runs on `store`, checkpointing by `checkpoints`.
    pub fn new(store: Store, checkpoints: Policy) -> Self {
        Self { store, checkpoints }
    }

    /// The checkpoint policy of the runs.
    pub fn checkpoints(&self) -> &Policy {
        &self.checkpoints
    }

    /// The checkpointer of the run of `stage` with recipe key `key`.
    pub fn checkpointer(&self, key: &str, stage: &'static str) -> Result<Checkpointer> {
        Ok(Checkpointer::new(self.store.checkpoint_path(key)?, key, stage, self.checkpoints.clone()))
    }

    /// The stored object of `recipe`, if the work was done already.
    pub fn lookup(&self, recipe: &Recipe) -> Result<Option<Stored>> {
        let key = recipe.key();
        let Some(id) = self.store.recipe_object(&key)? else { return Ok(None) };
        let record = self.store.object(&id)?;
        Ok(Some(Stored { id, recipe_key: key, already_stored: true, resumed_at_step: None, record }))
    }

    /// The stored object `id` (its full id, or a unique prefix) as a stage's result.
    pub fn lookup_id(&self, id: &str) -> Result<Stored> {
        let record = self.store.object(id)?;
        let recipe_key = record.recipes.first().map(|r| r.key.clone()).unwrap_or_default();
        Ok(Stored { id: record.id.clone(), recipe_key, already_stored: true, resumed_at_step: None, record })
    }

    /// Stores `object`, made by `recipe` from `parents` ((role, id)), and drops the run's
    /// checkpoint. `resumed_at_step` says whether the run had resumed.
    pub fn commit(
        &mut self,
        recipe: &Recipe,
        parents: &[(&str, &str)],
        object: &NewObject,
        resumed_at_step: Option<u64>,
    ) -> Result<Stored> {
        let id = self.store.put(object, recipe, parents)?;
        let _ = std::fs::remove_file(self.store.checkpoint_path(&recipe.key())?);
        let record = self.store.object(&id)?;
        Ok(Stored { id, recipe_key: recipe.key(), already_stored: false, resumed_at_step, record })
    }

    /// Removes orphan files and stale checkpoints ([`Store::gc`]); a checkpoint is resumable
    /// when its header reads.
    pub fn gc(&mut self, dry_run: bool, all_checkpoints: bool) -> Result<GcReport> {
        self.store.gc(dry_run, all_checkpoints, &|p| checkpoints::header(p).is_ok())
    }
}

/// The result of a memoized stage.
#[derive(Debug, Clone)]
pub struct Stored {
    /// The object's content id.
    pub id: String,
    /// The recipe key it was looked up or stored under.
    pub recipe_key: String,
    /// True if the work had been done before and nothing was computed.
    pub already_stored: bool,
    /// The step of the checkpoint the run resumed from, if it did.
    pub resumed_at_step: Option<u64>,
    /// Its catalog row.
    pub record: ObjectRecord,
}

/// Looks `recipe` up; if absent, runs `make` (with the run's checkpoints, for long stages)
/// and stores its object with `parents`, then drops the run's checkpoint. A run that fails
/// drops its checkpoint too: it would fail again from there. (A failure to store keeps it.)
pub fn memo(
    run: &mut Runner,
    recipe: &Recipe,
    parents: &[(&str, &str)],
    make: impl FnOnce(&Store, &mut dyn Checkpoints) -> Result<NewObject>,
) -> Result<Stored> {
    if let Some(stored) = run.lookup(recipe)? {
        return Ok(stored);
    }
    let mut ckpt = run.checkpointer(&recipe.key(), recipe.stage)?;
    let object = make(&run.store, &mut ckpt).inspect_err(|_| ckpt.finish())?;
    run.commit(recipe, parents, &object, ckpt.resumed_at())
}

/// The Cavalieri check ([`crate::cavalieri::compare`]) of the stored packed specimens `ids`
/// (full ids or unique prefixes; the first is the reference). The wall layer's effective
/// diameter is the first specimen's volume-weighted mean diameter.
pub fn cavalieri_check(store: &Store, ids: &[String]) -> Result<crate::cavalieri::Comparison> {
    let mut specimens = Vec::new();
    let mut d_wall: f64 = 0.0;
    for given in ids {
        let id = store.resolve(given)?;
        let m = SpecimenMeta::of(&store.object(&id)?, "id", SpecimenState::Packed)?;
        if d_wall == 0.0 {
            let (_, d) = specimen_spheres(store, &id)?;
            let (sv, svd) = d.iter().fold((0.0, 0.0), |(a, b), &x| (a + x * x * x, b + x * x * x * x));
            d_wall = svd / sv;
        }
        specimens.push(crate::cavalieri::Specimen {
            id: id.clone(),
            aggregate: m.aggregate.clone(),
            shape: m.formwork.shape.clone(),
            area_mm2: m.formwork.area_mm2,
            perimeter_mm: m.formwork.perimeter_mm,
            fill_height_mm: m.report.measures.fill_height_mm,
            phi_bulk: m.report.measures.phi_bulk,
            phi_slab_stat_rel: m.report.measures.phi_slab_stat_rel,
            core_margin_mm: m.report.measures.core_margin_mm,
        });
    }
    Ok(crate::cavalieri::compare(specimens, d_wall))
}

/// The full id and metadata of the stored specimen `id` (a prefix will do), refused (naming
/// `field`) unless it is a specimen in `state`.
pub fn specimen_meta(
    store: &Store,
    id: &str,
    field: &str,
    state: SpecimenState,
) -> Result<(String, SpecimenMeta)> {
    let rec = store.object(id)?;
    let meta = SpecimenMeta::of(&rec, field, state)?;
    Ok((rec.id, meta))
}
