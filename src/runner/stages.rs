//! Aggregates, packs and cures: their recipes and the memoized calls. Their stored forms are in
//! `crate::objects`.

use super::{Runner, Stored, memo, specimen_meta};
use crate::Result;
use crate::aggregate::{self, AggregateParams};
use crate::cure::{self, CureParams};
use crate::dem::ENGINE_VERSION;
use crate::geometry::formwork::Formwork;
use crate::grading::Within;
use crate::objects::aggregate::{AggregateMeta, Perturb, aggregate_object, read_particles};
use crate::objects::meta_of;
use crate::objects::specimen::{
    FormworkMeta, SpecimenMeta, SpecimenState, cured_object, packed_object, read_packed, shape_name,
};
use crate::pack::{self, PackParams};
use crate::store::ObjectRecord;
use crate::store::canonical::{Recipe, RecipeValue};

/// The recipe of a draw: every input that changes the particles.
pub fn aggregate_recipe(p: &AggregateParams) -> Recipe {
    let q = if let Within::Fuller { q } = p.within { q } else { 0.0 };
    Recipe::new("aggregate", 1)
        .with("grading_sieves_mm", RecipeValue::F64s(p.grading.sieves_mm.clone()))
        .with("grading_passing_pct", RecipeValue::F64s(p.grading.passing_pct.clone()))
        .with("cut_mm", RecipeValue::F64(p.cut_mm))
        .with("volume_mm3", RecipeValue::F64(p.volume_mm3))
        .with("phi", RecipeValue::F64(p.phi))
        .with("convention", RecipeValue::Str(p.convention.name().into()))
        .with("within", RecipeValue::Str(p.within.name().into()))
        .with("within_q", RecipeValue::F64(q))
        .with("density_g_per_mm3", RecipeValue::F64(p.density_g_per_mm3))
        .with("seed", RecipeValue::U64(p.seed))
}

/// Draws an aggregate set and stores it, or returns the stored one. `fill` says how the volume
/// was given (e.g. `cube:150`), for the summary.
pub fn store_aggregate(store: &mut Runner, params: &AggregateParams, fill: &str) -> Result<Stored> {
    params.validate()?;
    memo(store, &aggregate_recipe(params), &[], |_, _| {
        let a = aggregate::draw(params)?;
        let meta = AggregateMeta {
            params: params.clone(),
            fill: fill.to_string(),
            analysis: a.analysis.clone(),
            perturb: None,
        };
        Ok(aggregate_object(&a, &meta))
    })
}

/// The catalog metadata of a stored aggregate (`field` names the argument that gave its id).
pub fn aggregate_meta(record: &ObjectRecord, field: &str) -> Result<AggregateMeta> {
    meta_of(record, "aggregate", field)
}

/// A perturbed copy of the stored aggregate `parent_id` (see [`aggregate::perturb`]), stored
/// with the parent as its `source`.
pub fn store_perturbed(store: &mut Runner, parent_id: &str, pct: f64, seed: u64) -> Result<Stored> {
    let parent = store.object(parent_id)?;
    let source = aggregate_meta(&parent, "from")?;
    aggregate::check_perturb(pct)?;
    let recipe = Recipe::new("perturb", 1)
        .with("source", RecipeValue::Str(parent_id.to_string()))
        .with("pct", RecipeValue::F64(pct))
        .with("seed", RecipeValue::U64(seed));
    memo(store, &recipe, &[("source", parent_id)], |store, _| {
        let particles = read_particles(store, parent_id)?;
        let a = aggregate::perturb(&particles, &source.params, pct, seed)?;
        let perturb = Some(Perturb { pct, seed, source: parent_id.to_string() });
        let meta = AggregateMeta { analysis: a.analysis.clone(), perturb, ..source.clone() };
        Ok(aggregate_object(&a, &meta))
    })
}

/// The recipe of a pack: the aggregate, the formwork spec and every protocol parameter.
pub fn pack_recipe(aggregate_id: &str, formwork: &Formwork, p: &PackParams) -> Recipe {
    let f = RecipeValue::F64;
    let recipe = Recipe::new("pack", 1)
        .with("engine", RecipeValue::U64(ENGINE_VERSION))
        .with("aggregate", RecipeValue::Str(aggregate_id.to_string()))
        .with("formwork", RecipeValue::Str(formwork.spec.clone()))
        .with("k_mpa", f(p.k_mpa))
        .with("gamma_n_per_ms", f(p.gamma_n_per_ms))
        .with("gamma_t_per_ms", f(p.gamma_t_per_ms))
        .with("mu", f(p.mu))
        .with("kt_n_per_mm", f(p.kt_n_per_mm))
        .with("wall_mu", f(p.wall_mu))
        .with("s_max", f(p.s_max))
        .with("dt_ms", f(p.dt_ms))
        .with("skin_dmin", f(p.skin_dmin))
        .with("gravity_mm_per_ms2", f(p.gravity_mm_per_ms2))
        .with("layer_height_dmax", f(p.layer_height_dmax))
        .with("insert_speed_mm_per_ms", f(p.insert_speed_mm_per_ms))
        .with("layer_phi", f(p.layer_phi))
        .with("placement_tries", RecipeValue::U64(p.placement_tries.into()))
        .with("phi_estimate", f(p.phi_estimate))
        .with("settle_ke_per_particle_mj", f(p.settle_ke_per_particle_mj))
        .with("settle_v_max_mm_per_ms", f(p.settle_v_max_mm_per_ms))
        .with("max_ms", f(p.max_ms))
        .with("seed", RecipeValue::U64(p.seed));
    // Only where some may still move: the packs made before it (every particle at rest) keep
    // their recipes, and so their ids.
    let recipe = if p.settle_moving_fraction > 0.0 {
        recipe.with("settle_moving_fraction", f(p.settle_moving_fraction))
    } else {
        recipe
    };
    // Only where above 0, for the same reason: `--gamma-n 5 --zeta-n 0` gives the packs made
    // before it was the default.
    if p.zeta_n > 0.0 { recipe.with("zeta_n", f(p.zeta_n)) } else { recipe }
}

/// Packs the stored aggregate `aggregate_id` into `formwork` and stores the `packed` specimen
/// ([`crate::objects::specimen`]), or returns the stored one. `progress` sees the pour as it runs.
pub fn store_packed(
    store: &mut Runner,
    aggregate_id: &str,
    formwork: &Formwork,
    p: &PackParams,
    progress: &mut dyn FnMut(&pack::Progress),
) -> Result<Stored> {
    let parent = store.object(aggregate_id)?;
    aggregate_meta(&parent, "aggregate")?;
    p.validate()?;
    let recipe = pack_recipe(&parent.id, formwork, p);
    let agg_id = parent.id.clone();
    memo(store, &recipe, &[("aggregate", &agg_id)], |store, ckpt| {
        let particles = read_particles(store, &agg_id)?;
        let packed = pack::pack_with(&particles.d_mm, &particles.m_g, formwork, p, progress, ckpt)?;
        let r = &packed.report;
        let summary = format!(
            "packed {} ({}) of {}: {} spheres, fill height {:.2} mm (h/d {:.2}), φ_bulk {:.4}, seed {}",
            formwork.spec,
            shape_name(formwork),
            &agg_id[..12],
            packed.x_mm.len(),
            r.measures.fill_height_mm,
            r.measures.fill_height_mm / formwork.min_width_mm(),
            r.measures.phi_bulk,
            p.seed
        );
        let meta = SpecimenMeta {
            state: SpecimenState::Packed,
            aggregate: agg_id.clone(),
            formwork: FormworkMeta::of(formwork),
            params: *p,
            report: r.clone(),
            packed: None,
            cure_params: None,
            cure_report: None,
        };
        Ok(packed_object(&packed, &meta, summary))
    })
}

/// The recipe of a cure: the packed specimen and every protocol parameter.
pub fn cure_recipe(packed_id: &str, p: &CureParams) -> Recipe {
    let f = RecipeValue::F64;
    let ms = |v: Option<f64>| f(v.unwrap_or(f64::NAN));
    Recipe::new("cure", 3)
        .with("engine", RecipeValue::U64(ENGINE_VERSION))
        .with("packed", RecipeValue::Str(packed_id.to_string()))
        .with("k_mpa", f(p.k_mpa))
        .with("kappa", f(p.kappa))
        .with("stiffen_transits", f(p.stiffen_transits))
        .with("bond_k_mpa", ms(p.bond_k_mpa))
        .with("prestiffen_transits", f(p.prestiffen_transits))
        .with("ramp_transits", f(p.ramp_transits))
        .with("hold_transits", f(p.hold_transits))
        .with("relax_transits", f(p.relax_transits))
        .with("stiffen_ms", ms(p.stiffen_ms))
        .with("ramp_ms", ms(p.ramp_ms))
        .with("hold_ms", ms(p.hold_ms))
        .with("relax_ms", ms(p.relax_ms))
        .with("damping_ratio", f(p.damping_ratio))
        .with("damping_ratio_t", f(p.damping_ratio_t))
        .with("mu", f(p.mu))
        .with("kt_ratio", f(p.kt_ratio))
        .with("s_max_per_sqrt_kappa", f(p.s_max_per_sqrt_kappa))
        .with("rotations", RecipeValue::U64(p.rotations.into()))
        .with("gravity_mm_per_ms2", f(p.gravity_mm_per_ms2))
        .with("skin_dmin", f(p.skin_dmin))
}

/// Cures the stored packed specimen `packed_id` and stores the `cured` specimen (tables
/// `particles` and `contacts`) with the packed one as its parent, or returns the stored one.
pub fn store_cured(
    store: &mut Runner,
    packed_id: &str,
    p: &CureParams,
    progress: &mut dyn FnMut(&cure::Progress),
) -> Result<Stored> {
    let (id, packed_meta) = specimen_meta(store, packed_id, "specimen", SpecimenState::Packed)?;
    p.validate()?;
    let recipe = cure_recipe(&id, p);
    memo(store, &recipe, &[("packed", &id)], |store, ckpt| {
        let formwork = Formwork::parse(&packed_meta.formwork.spec)?;
        let packed = read_packed(store, &id)?;
        let n = packed.len();
        let (cured, report) =
            cure::cure_with(&packed, packed_meta.params.k_mpa, &formwork, p, progress, ckpt)?;
        let summary = format!(
            "cured {} ({}) k {} MPa κ {} ramp {:.3} ms: {n} spheres, {} bonds, {} lost, keeps shape: {}",
            formwork.spec,
            shape_name(&formwork),
            p.k_mpa,
            p.kappa,
            p.ramp_ms_at(report.bond_k_mpa, report.transit_ms),
            report.contacts_after,
            report.contacts_lost,
            report.keeps_shape
        );
        let meta = SpecimenMeta {
            state: SpecimenState::Cured,
            packed: Some(id.clone()),
            cure_params: Some(*p),
            cure_report: Some(report),
            ..packed_meta.clone()
        };
        Ok(cured_object(&cured, &meta, summary))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pours_scaled_damping_enters_the_recipe_only_where_above_zero() {
        // So that the packs made before it keep their ids with their γ⊥ and no ζ⊥.
        let f = Formwork::parse("cube:100").unwrap();
        let recipe = |p: &PackParams| pack_recipe("agg", &f, p).to_json().to_string();
        let before = recipe(&PackParams { gamma_n_per_ms: 5.0, zeta_n: 0.0, ..Default::default() });
        assert!(before.contains("gamma_n_per_ms") && !before.contains("zeta_n"), "{before}");
        assert!(recipe(&PackParams::default()).contains("\"zeta_n\""));
    }
}
