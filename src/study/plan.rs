//! What a study would do: each cell's stages looked up by recipe key (nothing is computed), the
//! distinct stages stored and to run, and an estimate of the time to run them.

use std::collections::{HashMap, HashSet};

use serde::Serialize;

use super::{Cell, Source, Study};
use crate::Result;
use crate::aggregate::{AggregateParams, Convention};
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::runner::{self, Runner, Stored};

/// Seconds of a draw, pour, cure and load case per unit of work, the work of a specimen being
/// its spheres times its height in smallest diameters (H/d_min: the steps of a protocol timed in
/// wave transits grow with it). Fitted to the shipped recipes on this project's 2-vCPU machine
/// (docs/STUDIES.md, "The estimate"); a draw's is per sphere. A guide to the order of magnitude:
/// a compression test costs more than a tension test, and a small κ more than a large one.
pub const SECONDS_PER_UNIT: Stages<f64> =
    Stages { aggregates: 2e-5, packs: 3e-4, cures: 4.5e-4, loads: 2.5e-3 };

/// The solid fraction assumed for a fill height not yet measured.
const PHI_ESTIMATE: f64 = 0.62;

/// A count (or rate) per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stages<T> {
    /// Aggregate draws.
    pub aggregates: T,
    /// Pours (a pour to a nominal height counts once, whatever its passes).
    pub packs: T,
    /// Cures.
    pub cures: T,
    /// Load cases.
    pub loads: T,
}

/// One cell's stages as stored: the ids of those that are.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CellPlan {
    /// The aggregate's id.
    pub aggregate: Option<String>,
    /// The packed specimen's id.
    pub packed: Option<String>,
    /// The cured specimen's id.
    pub cured: Option<String>,
    /// The result's id.
    pub result: Option<String>,
    /// Spheres in the specimen: the stored count, else the draw's expected count.
    pub spheres: f64,
    /// The specimen's height in smallest diameters, H/d_min (measured where the pour is stored,
    /// else estimated at φ 0.62): with `spheres`, the work the estimate counts.
    pub layers: f64,
    /// The key of each stage's computation: cells with equal keys share it (a recipe key, or
    /// where a parent is not stored yet a key built on the parent's).
    pub keys: Stages<String>,
}

impl CellPlan {
    /// The first stage that is not stored, or `None` when the result is.
    pub fn next_stage(&self) -> Option<&'static str> {
        match (&self.aggregate, &self.packed, &self.cured, &self.result) {
            (None, ..) => Some("aggregate"),
            (_, None, ..) => Some("pack"),
            (_, _, None, _) => Some("cure"),
            (_, _, _, None) => Some("load"),
            _ => None,
        }
    }
}

/// What a study would do.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// Every cell, in the study's order.
    pub cells: Vec<CellPlan>,
    /// Distinct stages stored already.
    pub stored: Stages<usize>,
    /// Distinct stages to run.
    pub todo: Stages<usize>,
    /// The estimated time of the stages to run, s ([`SECONDS_PER_UNIT`]).
    pub estimate_s: f64,
}

impl Plan {
    /// Cells whose result is stored.
    pub fn done(&self) -> usize {
        self.cells.iter().filter(|c| c.result.is_some()).count()
    }
}

/// The draw a cell starts from (for a pour to a height, its first pass).
fn first_draw(cell: &Cell) -> Option<AggregateParams> {
    match &cell.source {
        Source::Draw { params, .. } => Some(params.clone()),
        Source::Nominal { draw, height_mm } => Some(AggregateParams {
            volume_mm3: cell.formwork.area_mm2() * height_mm,
            phi: runner::nominal::PHI_FIRST,
            convention: Convention::Spheres,
            ..draw.clone()
        }),
        Source::Stored(_) => None,
    }
}

/// Looks every stage of every cell of `study` up in `store`.
pub fn plan(store: &Runner, study: &Study) -> Result<Plan> {
    let mut found: HashMap<String, Option<Stored>> = HashMap::new();
    let mut look =
        |key: String, recipe: &dyn Fn() -> crate::store::canonical::Recipe| -> Result<Option<Stored>> {
            if let Some(hit) = found.get(&key) {
                return Ok(hit.clone());
            }
            let hit = store.lookup(&recipe())?;
            found.insert(key, hit.clone());
            Ok(hit)
        };
    let mut seen: Stages<HashSet<String>> = Stages::default();
    let (mut stored, mut todo) = (Stages::default(), Stages::default());
    let mut estimate_s = 0.0;
    let mut counts: HashMap<String, (f64, f64, f64)> = HashMap::new();
    let mut cells = Vec::with_capacity(study.cells.len());
    for cell in &study.cells {
        let mut c = CellPlan::default();
        // The aggregate and the pour: each stage's key is its recipe key, or (where a parent is
        // not stored) a key built on the parent's.
        let (agg_key, pack_key) = match &cell.source {
            Source::Stored(id) => {
                c.aggregate = Some(id.clone());
                let r = runner::pack_recipe(id, &cell.formwork, &cell.pack);
                c.packed = look(r.key(), &|| r.clone())?.map(|s| s.id);
                (format!("stored {id}"), r.key())
            }
            Source::Draw { params, .. } => {
                let r = runner::aggregate_recipe(params);
                c.aggregate = look(r.key(), &|| r.clone())?.map(|s| s.id);
                let parent = c.aggregate.clone().unwrap_or_else(|| format!("pending {}", r.key()));
                let p = runner::pack_recipe(&parent, &cell.formwork, &cell.pack);
                c.packed = match &c.aggregate {
                    Some(_) => look(p.key(), &|| p.clone())?.map(|s| s.id),
                    None => None,
                };
                (r.key(), p.key())
            }
            Source::Nominal { draw, height_mm } => {
                let first = first_draw(cell).expect("a draw");
                let key = format!(
                    "{} to {height_mm} {}",
                    runner::pack_recipe(&runner::aggregate_recipe(&first).key(), &cell.formwork, &cell.pack)
                        .key(),
                    cell.formwork.spec
                );
                if let Some(n) = runner::stored_pour(store, draw, &cell.formwork, *height_mm, &cell.pack)? {
                    c.aggregate = Some(n.aggregate.id.clone());
                    c.packed = Some(n.packed.id.clone());
                }
                (key.clone(), key)
            }
        };
        // Spheres, their volume and the smallest diameter: stored, else the draw's.
        let (n, volume, d_min) = match (&c.aggregate, first_draw(cell)) {
            (Some(id), _) => match counts.get(id) {
                Some(v) => *v,
                None => {
                    let a = runner::aggregate_meta(&store.object(id)?, "aggregate")?.analysis;
                    let v = (a.count as f64, a.volume_mm3, a.d_min_mm);
                    counts.insert(id.clone(), v);
                    v
                }
            },
            (None, Some(draw)) => (draw.expected_count(), draw.expected_volume_mm3(), draw.cut_mm),
            (None, None) => (0.0, 0.0, 1.0),
        };
        let height = match (&c.packed, &cell.source, cell.formwork.height_mm) {
            (Some(id), ..) => {
                SpecimenMeta::of(&store.object(id)?, "packed", SpecimenState::Packed)?
                    .report
                    .measures
                    .fill_height_mm
            }
            (None, Source::Nominal { height_mm, .. }, _) => *height_mm,
            (None, _, fixed) => {
                let h = volume / (cell.formwork.area_mm2() * PHI_ESTIMATE);
                fixed.map_or(h, |f| h.min(f))
            }
        };
        c.spheres = n;
        c.layers = height / d_min.max(1e-9);
        let cure_r =
            runner::cure_recipe(c.packed.as_deref().unwrap_or(&format!("pending {pack_key}")), &cell.cure);
        if c.packed.is_some() {
            c.cured = look(cure_r.key(), &|| cure_r.clone())?.map(|s| s.id);
        }
        let load_r = runner::load_recipe(
            c.cured.as_deref().unwrap_or(&format!("pending {}", cure_r.key())),
            &cell.case.1,
        );
        if c.cured.is_some() {
            c.result = look(load_r.key(), &|| load_r.clone())?.map(|s| s.id);
        }
        let work = c.spheres * c.layers;
        let rate = SECONDS_PER_UNIT;
        let mut count =
            |set: &mut HashSet<String>, key: String, done: bool, s: &mut usize, t: &mut usize, cost: f64| {
                if set.insert(key) {
                    if done {
                        *s += 1;
                    } else {
                        *t += 1;
                        estimate_s += cost;
                    }
                }
            };
        if !matches!(cell.source, Source::Stored(_)) {
            let done = c.aggregate.is_some();
            count(
                &mut seen.aggregates,
                agg_key.clone(),
                done,
                &mut stored.aggregates,
                &mut todo.aggregates,
                c.spheres * rate.aggregates,
            );
        }
        c.keys =
            Stages { aggregates: agg_key, packs: pack_key.clone(), cures: cure_r.key(), loads: load_r.key() };
        count(
            &mut seen.packs,
            pack_key,
            c.packed.is_some(),
            &mut stored.packs,
            &mut todo.packs,
            work * rate.packs,
        );
        count(
            &mut seen.cures,
            cure_r.key(),
            c.cured.is_some(),
            &mut stored.cures,
            &mut todo.cures,
            work * rate.cures,
        );
        count(
            &mut seen.loads,
            load_r.key(),
            c.result.is_some(),
            &mut stored.loads,
            &mut todo.loads,
            work * rate.loads,
        );
        cells.push(c);
    }
    Ok(Plan { cells, stored, todo, estimate_s })
}
