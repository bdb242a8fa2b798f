//! Aggregates, packs and cures: their recipes, their stored forms, and the memoized calls.

use serde_json::{Value, json};

use super::{Runner, Stored, memo, specimen_in_state};
use crate::aggregate::{self, Aggregate, AggregateParams, Particles};
use crate::cure::{self, CureParams};
use crate::geometry::formwork::Formwork;
use crate::grading::Within;
use crate::pack::{self, PackParams};
use crate::specimen::State;
use crate::store::canonical::{Recipe, RecipeValue};
use crate::store::parquet::ColumnBuf;
use crate::store::{NewObject, ObjectRecord, Store};
use crate::{Error, Result};

/// The layout tag of an aggregate's canonical bytes and Parquet metadata.
pub const AGGREGATE_LAYOUT: &str = "vspec/aggregate/v1";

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

/// The stored form of an aggregate: table `particles` (`id` u32, `d_mm`, `m_g` f64, `class` u16).
fn aggregate_object(
    params: &AggregateParams,
    a: &Aggregate,
    fill: &str,
    perturb: Option<Value>,
) -> NewObject {
    let p = &a.particles;
    let n = p.len();
    let an = &a.analysis;
    let mut summary = format!(
        "{} cut {} mm, {fill}, φ {} {}, {}, seed {}: {n} spheres, {:.2}–{:.2} mm",
        params.grading.name,
        params.cut_mm,
        params.phi,
        params.convention.name(),
        params.within.name(),
        params.seed,
        an.d_min_mm,
        an.d_max_mm
    );
    if let Some(pt) = &perturb {
        summary.push_str(&format!(", perturbed ±{}% (seed {})", pt["pct"], pt["seed"]));
    }
    let meta = json!({
        "params": params,
        "fill": fill,
        "analysis": an,
        "perturb": perturb,
    });
    NewObject {
        kind: "aggregate",
        layout: AGGREGATE_LAYOUT,
        tables: vec![(
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..n as u32).collect())),
                ("d_mm", ColumnBuf::F64(p.d_mm.clone())),
                ("m_g", ColumnBuf::F64(p.m_g.clone())),
                ("class", ColumnBuf::U16(p.class.clone())),
            ],
        )],
        summary,
        meta,
    }
}

/// Draws an aggregate set and stores it, or returns the stored one. `fill` says how the volume
/// was given (e.g. `cube:150`), for the summary.
pub fn store_aggregate(store: &mut Runner, params: &AggregateParams, fill: &str) -> Result<Stored> {
    params.validate()?;
    memo(store, &aggregate_recipe(params), &[], |_, _| {
        let a = aggregate::draw(params)?;
        Ok(aggregate_object(params, &a, fill, None))
    })
}

/// The parameters an aggregate was drawn with, from its catalog row.
pub fn aggregate_params(record: &ObjectRecord) -> Result<AggregateParams> {
    if record.kind != "aggregate" {
        return Err(Error::invalid("from", &record.id, format!("an aggregate, not a {}", record.kind)));
    }
    serde_json::from_value(record.meta["params"].clone())
        .map_err(|e| Error::Store(format!("{}: meta params: {e}", record.id)))
}

/// The particles of a stored aggregate.
pub fn aggregate_particles(store: &Store, id: &str) -> Result<Particles> {
    let t = store.read(id, "particles")?;
    match (t.column("d_mm"), t.column("m_g"), t.column("class")) {
        (Some(ColumnBuf::F64(d)), Some(ColumnBuf::F64(m)), Some(ColumnBuf::U16(c))) => {
            Ok(Particles { d_mm: d.clone(), m_g: m.clone(), class: c.clone() })
        }
        _ => Err(Error::Store(format!("{id}: particles table lacks d_mm, m_g or class"))),
    }
}

/// A perturbed copy of the stored aggregate `parent_id` (see [`aggregate::perturb`]), stored
/// with the parent as its `source`.
pub fn store_perturbed(store: &mut Runner, parent_id: &str, pct: f64, seed: u64) -> Result<Stored> {
    let parent = store.object(parent_id)?;
    let params = aggregate_params(&parent)?;
    aggregate::check_perturb(pct)?;
    let recipe = Recipe::new("perturb", 1)
        .with("source", RecipeValue::Str(parent_id.to_string()))
        .with("pct", RecipeValue::F64(pct))
        .with("seed", RecipeValue::U64(seed));
    let fill = parent.meta["fill"].as_str().unwrap_or("").to_string();
    memo(store, &recipe, &[("source", parent_id)], |store, _| {
        let particles = aggregate_particles(store, parent_id)?;
        let a = aggregate::perturb(&particles, &params, pct, seed)?;
        Ok(aggregate_object(&params, &a, &fill, Some(json!({"pct": pct, "seed": seed, "source": parent_id}))))
    })
}

/// The layout tag of a specimen's canonical bytes.
pub const SPECIMEN_LAYOUT: &str = "vspec/specimen/v1";

/// The recipe of a pack: the aggregate, the formwork spec and every protocol parameter.
pub fn pack_recipe(aggregate_id: &str, formwork: &Formwork, p: &PackParams) -> Recipe {
    let f = RecipeValue::F64;
    Recipe::new("pack", 1)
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
        .with("seed", RecipeValue::U64(p.seed))
}

/// The shape name of a formwork (`cube`, `box`, `cylinder`, `prism`).
pub fn shape_name(formwork: &Formwork) -> &'static str {
    let head = formwork.spec.split(':').next().unwrap_or("");
    match head {
        "cube" => "cube",
        "box" => "box",
        "cylinder" => "cylinder",
        _ => "prism",
    }
}

/// Packs the stored aggregate `aggregate_id` into `formwork` and stores the `packed`
/// specimen (table `particles`: `id` u32 = the aggregate's particle id, `x_mm`, `y_mm`, `z_mm`,
/// `d_mm`, `m_g`), or returns the stored one. `progress` sees the pour as it runs.
pub fn store_packed(
    store: &mut Runner,
    aggregate_id: &str,
    formwork: &Formwork,
    p: &PackParams,
    progress: &mut dyn FnMut(&pack::Progress),
) -> Result<Stored> {
    let parent = store.object(aggregate_id)?;
    if parent.kind != "aggregate" {
        return Err(Error::invalid(
            "aggregate",
            aggregate_id,
            format!("an aggregate id, not a {}", parent.kind),
        ));
    }
    p.validate()?;
    let recipe = pack_recipe(&parent.id, formwork, p);
    let agg_id = parent.id.clone();
    memo(store, &recipe, &[("aggregate", &agg_id)], |store, ckpt| {
        let particles = aggregate_particles(store, &agg_id)?;
        let packed = pack::pack_with(&particles.d_mm, &particles.m_g, formwork, p, progress, ckpt)?;
        let n = packed.x_mm.len();
        let r = &packed.report;
        let summary = format!(
            "packed {} ({}) of {}: {n} spheres, fill height {:.2} mm, φ_bulk {:.4}, seed {}",
            formwork.spec,
            shape_name(formwork),
            &agg_id[..12],
            r.measures.fill_height_mm,
            r.measures.phi_bulk,
            p.seed
        );
        let meta = json!({
            "state": "packed",
            "aggregate": agg_id,
            "formwork": {
                "spec": formwork.spec,
                "shape": shape_name(formwork),
                "area_mm2": formwork.area_mm2(),
                "perimeter_mm": formwork.perimeter_mm(),
                "height_mm": formwork.height_mm,
            },
            "params": p,
            "report": r,
        });
        let col = |a: usize| ColumnBuf::F64(packed.x_mm.iter().map(|x| x[a]).collect());
        Ok(NewObject {
            kind: "specimen",
            layout: SPECIMEN_LAYOUT,
            tables: vec![(
                "particles",
                vec![
                    ("id", ColumnBuf::U32((0..n as u32).collect())),
                    ("x_mm", col(0)),
                    ("y_mm", col(1)),
                    ("z_mm", col(2)),
                    ("d_mm", ColumnBuf::F64(packed.d_mm.clone())),
                    ("m_g", ColumnBuf::F64(packed.m_g.clone())),
                ],
            )],
            summary,
            meta,
        })
    })
}

/// Centres (mm) and diameters (mm) of a stored specimen, in particle id order.
pub fn specimen_spheres(store: &Store, id: &str) -> Result<(Vec<[f64; 3]>, Vec<f64>)> {
    sphere_columns(&store.read(id, "particles")?, id)
}

/// Centres and diameters from a specimen's `particles` table (`id` names it in errors).
fn sphere_columns(t: &crate::store::parquet::TableBuf, id: &str) -> Result<(Vec<[f64; 3]>, Vec<f64>)> {
    match (t.column("x_mm"), t.column("y_mm"), t.column("z_mm"), t.column("d_mm")) {
        (
            Some(ColumnBuf::F64(x)),
            Some(ColumnBuf::F64(y)),
            Some(ColumnBuf::F64(z)),
            Some(ColumnBuf::F64(d)),
        ) => Ok((x.iter().zip(y).zip(z).map(|((a, b), c)| [*a, *b, *c]).collect(), d.clone())),
        _ => Err(Error::Store(format!("{id}: particles table lacks x_mm, y_mm, z_mm or d_mm"))),
    }
}

/// The recipe of a cure: the packed specimen and every protocol parameter.
pub fn cure_recipe(packed_id: &str, p: &CureParams) -> Recipe {
    let f = RecipeValue::F64;
    Recipe::new("cure", 1)
        .with("packed", RecipeValue::Str(packed_id.to_string()))
        .with("k_mpa", f(p.k_mpa))
        .with("kappa", f(p.kappa))
        .with("ramp_ms", f(p.ramp_ms))
        .with("stiffen_ms", f(p.stiffen_ms))
        .with("hold_ms", f(p.hold_ms))
        .with("relax_ms", f(p.relax_ms))
        .with("gamma_n_per_ms", f(p.gamma_n_per_ms))
        .with("gamma_t_per_ms", f(p.gamma_t_per_ms))
        .with("mu", f(p.mu))
        .with("kt_n_per_mm", f(p.kt_n_per_mm))
        .with("s_max", f(p.s_max))
        .with("rotations", RecipeValue::U64(p.rotations.into()))
        .with("gravity_mm_per_ms2", f(p.gravity_mm_per_ms2))
        .with("skin_dmin", f(p.skin_dmin))
}

/// Cures the stored packed specimen `packed_id` and stores the `cured` specimen (tables
/// `particles` and `contacts`, see [`State::tables`]) with the packed one as its parent, or
/// returns the stored one.
pub fn store_cured(
    store: &mut Runner,
    packed_id: &str,
    p: &CureParams,
    progress: &mut dyn FnMut(&cure::Progress),
) -> Result<Stored> {
    let rec = specimen_in_state(store, packed_id, "specimen", "packed")?;
    p.validate()?;
    let recipe = cure_recipe(&rec.id, p);
    let id = rec.id.clone();
    memo(store, &recipe, &[("packed", &id)], |store, ckpt| {
        let formwork = Formwork::parse(rec.meta["formwork"]["spec"].as_str().unwrap_or(""))?;
        let pack_k = rec.meta["params"]["k_mpa"]
            .as_f64()
            .ok_or_else(|| Error::Store(format!("{id}: meta lacks params.k_mpa")))?;
        let table = store.read(&id, "particles")?;
        let (x, d) = sphere_columns(&table, &id)?;
        let m = match table.column("m_g") {
            Some(ColumnBuf::F64(m)) => m.clone(),
            _ => return Err(Error::Store(format!("{id}: particles table lacks m_g"))),
        };
        let n = x.len();
        let packed = State {
            x_mm: x,
            d_mm: d,
            m_g: m,
            v: vec![[0.0; 3]; n],
            w: vec![[0.0; 3]; n],
            contacts: Vec::new(),
        };
        let (cured, report) = cure::cure_with(&packed, pack_k, &formwork, p, progress, ckpt)?;
        let summary = format!(
            "cured {} ({}) k {} MPa κ {} ramp {} ms: {n} spheres, {} bonds, {} lost, keeps shape: {}",
            formwork.spec,
            shape_name(&formwork),
            p.k_mpa,
            p.kappa,
            p.ramp_ms,
            report.contacts_after,
            report.contacts_lost,
            report.keeps_shape
        );
        let mut meta = rec.meta.clone();
        meta["state"] = json!("cured");
        meta["packed"] = json!(id);
        meta["cure_params"] = json!(p);
        meta["cure_report"] = json!(report);
        Ok(NewObject {
            kind: "specimen",
            layout: SPECIMEN_LAYOUT,
            tables: crate::objects::specimen::state_tables(&cured),
            summary,
            meta,
        })
    })
}
