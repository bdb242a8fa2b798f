//! The one place that touches the store for the stages (DESIGN.md §1): compute the recipe key,
//! return the stored object if the work was done, else run the stage and store its output.

use serde_json::{Value, json};

use crate::aggregate::{self, Aggregate, AggregateParams, Particles};
use crate::grading::Within;
use crate::store::canonical::{Recipe, RecipeValue};
use crate::store::parquet::ColumnBuf;
use crate::store::{NewObject, ObjectRecord, Store};
use crate::{Error, Result};

/// The layout tag of an aggregate's canonical bytes and Parquet metadata.
pub const AGGREGATE_LAYOUT: &str = "vspec/aggregate/v1";

/// The result of a memoized stage.
#[derive(Debug, Clone)]
pub struct Stored {
    /// The object's content id.
    pub id: String,
    /// The recipe key it was looked up or stored under.
    pub recipe_key: String,
    /// True if the work had been done before and nothing was computed.
    pub already_stored: bool,
    /// Its catalog row.
    pub record: ObjectRecord,
}

/// Looks `recipe` up; if absent, runs `make` and stores its object with `parents`.
pub fn memo(
    store: &mut Store,
    recipe: &Recipe,
    parents: &[(&str, &str)],
    make: impl FnOnce(&Store) -> Result<NewObject>,
) -> Result<Stored> {
    let key = recipe.key();
    if let Some(id) = store.recipe_object(&key)? {
        let record = store.object(&id)?;
        return Ok(Stored { id, recipe_key: key, already_stored: true, record });
    }
    let object = make(store)?;
    let id = store.put(&object, recipe, parents)?;
    let record = store.object(&id)?;
    Ok(Stored { id, recipe_key: key, already_stored: false, record })
}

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
pub fn store_aggregate(store: &mut Store, params: &AggregateParams, fill: &str) -> Result<Stored> {
    params.validate()?;
    memo(store, &aggregate_recipe(params), &[], |_| {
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
pub fn store_perturbed(store: &mut Store, parent_id: &str, pct: f64, seed: u64) -> Result<Stored> {
    let parent = store.object(parent_id)?;
    let params = aggregate_params(&parent)?;
    aggregate::check_perturb(pct)?;
    let recipe = Recipe::new("perturb", 1)
        .with("source", RecipeValue::Str(parent_id.to_string()))
        .with("pct", RecipeValue::F64(pct))
        .with("seed", RecipeValue::U64(seed));
    let fill = parent.meta["fill"].as_str().unwrap_or("").to_string();
    memo(store, &recipe, &[("source", parent_id)], |store| {
        let particles = aggregate_particles(store, parent_id)?;
        let a = aggregate::perturb(&particles, &params, pct, seed)?;
        Ok(aggregate_object(&params, &a, &fill, Some(json!({"pct": pct, "seed": seed, "source": parent_id}))))
    })
}
