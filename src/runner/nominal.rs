//! Specimens of their nominal shape: an aggregate drawn so that its pour fills the formwork to a
//! stated height (docs/PACKING.md, "Nominal height").
//!
//! A gravity pour does not let one choose its solid fraction: the spheres settle to the
//! fraction φ_slab of their grading, cut and section. So the set is drawn for the formwork's
//! volume A·H at an estimate of φ_slab (counting the spheres alone), poured, and its fill height
//! measured. Where it misses H by more than half of D_max, the estimate is corrected to
//! φ·h/H and the set is drawn again from the same seed. Each draw is an ordinary seeded,
//! mass-correct draw, and each pass an ordinary memoized pack, so a rerun computes nothing and
//! clones poured from the final set still share one aggregate.

use serde::Serialize;

use super::{Runner, Stored, store_aggregate, store_packed};
use crate::aggregate::{AggregateParams, Convention};
use crate::geometry::formwork::Formwork;
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::pack::{PackParams, Progress};
use crate::{Error, Result};

/// The first estimate of the solid fraction a gravity pour reaches, counting the spheres alone.
/// Measured φ_slab: 0.64–0.65 for B8 cut 2 mm in sections of 36–56 mm, 0.57–0.61 for B8 cut
/// 4 mm, 0.71 for B16 cut 2 mm (docs/PACKING.md, "Nominal height").
pub const PHI_FIRST: f64 = 0.62;

/// The most passes before the search gives up.
pub const MAX_PASSES: usize = 4;

/// One pass: the fraction drawn for, and the fill height its pour reached.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pass {
    /// Sphere volume over A·H, the draw's φ (convention `spheres`).
    pub phi: f64,
    /// The pour's fill height, mm.
    pub fill_height_mm: f64,
    /// The aggregate's id.
    pub aggregate: String,
    /// The packed specimen's id.
    pub packed: String,
}

/// A specimen poured to its nominal height.
#[derive(Debug, Clone)]
pub struct Nominal {
    /// The height asked for, mm.
    pub height_mm: f64,
    /// The largest sieve of the curve, D_max, mm: the tolerance is D_max/2.
    pub d_max_mm: f64,
    /// The final aggregate.
    pub aggregate: Stored,
    /// The final packed specimen.
    pub packed: Stored,
    /// Every pass, the last one the final.
    pub passes: Vec<Pass>,
}

impl Nominal {
    /// The final fill height, mm.
    pub fn fill_height_mm(&self) -> f64 {
        self.passes.last().map_or(f64::NAN, |p| p.fill_height_mm)
    }
}

/// The nominal height of `formwork` when none is given: a cube's edge, else `None`.
pub fn default_height_mm(formwork: &Formwork) -> Option<f64> {
    (super::shape_name(formwork) == "cube").then(|| formwork.min_width_mm())
}

/// Refuses a height that is not finite and positive.
pub fn check_height(height_mm: f64) -> Result<()> {
    if height_mm.is_finite() && height_mm > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid("height-mm", format!("{height_mm} mm"), "a height > 0 mm"))
    }
}

/// Draws the aggregate of `draw` (its grading, cut, size law, density and seed; its volume, φ
/// and convention are set here) for `formwork` filled to `height_mm`, pours it with `p`, and
/// corrects the draw until the fill height is within D_max/2 of `height_mm`. `progress` sees
/// each pour.
pub fn pour_to_height(
    store: &mut Runner,
    draw: &AggregateParams,
    formwork: &Formwork,
    height_mm: f64,
    p: &PackParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Nominal> {
    let found = search(draw, formwork, height_mm, &mut |params, fill| {
        let aggregate = store_aggregate(store, params, fill)?;
        let packed = store_packed(store, &aggregate.id, formwork, p, progress)?;
        Ok(Some((aggregate, packed)))
    })?;
    found.ok_or_else(|| Error::Store("a pour to a nominal height stopped without a result".into()))
}

/// The specimen [`pour_to_height`] would give, if every pass of its search is stored already;
/// `None` (computing nothing) if one is not.
pub fn stored_pour(
    store: &Runner,
    draw: &AggregateParams,
    formwork: &Formwork,
    height_mm: f64,
    p: &PackParams,
) -> Result<Option<Nominal>> {
    search(draw, formwork, height_mm, &mut |params, _| {
        let Some(aggregate) = store.lookup(&super::aggregate_recipe(params))? else { return Ok(None) };
        let packed = store.lookup(&super::pack_recipe(&aggregate.id, formwork, p))?;
        Ok(packed.map(|packed| (aggregate, packed)))
    })
}

/// One pass of the search: the aggregate and packed specimen of a draw, or `None`.
type PassFn<'a> = dyn FnMut(&AggregateParams, &str) -> Result<Option<(Stored, Stored)>> + 'a;

/// The search of [`pour_to_height`]: `pass(draw, fill)` gives each pass's aggregate and packed
/// specimen (or `None`, which ends the search with `None`).
fn search(
    draw: &AggregateParams,
    formwork: &Formwork,
    height_mm: f64,
    pass: &mut PassFn<'_>,
) -> Result<Option<Nominal>> {
    check_height(height_mm)?;
    let d_max = draw.grading.sieves_mm.last().copied().unwrap_or(f64::NAN);
    let volume = formwork.area_mm2() * height_mm;
    let mut phi = PHI_FIRST;
    let mut passes: Vec<Pass> = Vec::new();
    loop {
        let params =
            AggregateParams { volume_mm3: volume, phi, convention: Convention::Spheres, ..draw.clone() };
        let fill = format!("{} to {height_mm} mm", formwork.spec);
        let Some((aggregate, packed)) = pass(&params, &fill)? else { return Ok(None) };
        let h =
            SpecimenMeta::of(&packed.record, "packed", SpecimenState::Packed)?.report.measures.fill_height_mm;
        passes.push(Pass {
            phi,
            fill_height_mm: h,
            aggregate: aggregate.id.clone(),
            packed: packed.id.clone(),
        });
        if (h - height_mm).abs() <= 0.5 * d_max {
            return Ok(Some(Nominal { height_mm, d_max_mm: d_max, aggregate, packed, passes }));
        }
        if passes.len() == MAX_PASSES {
            let tried: Vec<String> =
                passes.iter().map(|p| format!("φ {:.4} → {:.1} mm", p.phi, p.fill_height_mm)).collect();
            return Err(Error::invalid(
                "height-mm",
                format!("{height_mm} mm"),
                format!(
                    "a height the pour reaches within D_max/2 = {:.1} mm in {MAX_PASSES} passes (tried {})",
                    0.5 * d_max,
                    tried.join(", ")
                ),
            ));
        }
        // The fill height is V_s/(A φ_slab): scaling the set's volume by H/h lands on H where
        // φ_slab stays as it was.
        phi = (phi * height_mm / h).clamp(0.3, 0.74);
    }
}
