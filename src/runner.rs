//! The one place that touches the store for the stages (DESIGN.md §1): compute the recipe key,
//! return the stored object if the work was done, else run the stage and store its output.

use serde_json::{Value, json};

use crate::aggregate::{self, Aggregate, AggregateParams, Particles};
use crate::checkpoint::Checkpointer;
use crate::cure::{self, CureParams};
use crate::geometry::formwork::Formwork;
use crate::grading::Within;
use crate::load::{self, Case};
use crate::pack::{self, PackParams};
use crate::specimen::State;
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
    /// The step of the checkpoint the run resumed from, if it did.
    pub resumed_at_step: Option<u64>,
    /// Its catalog row.
    pub record: ObjectRecord,
}

/// Looks `recipe` up; if absent, runs `make` (with the run's checkpointer, for long stages)
/// and stores its object with `parents`, then drops the run's checkpoint.
pub fn memo(
    store: &mut Store,
    recipe: &Recipe,
    parents: &[(&str, &str)],
    make: impl FnOnce(&Store, &mut Checkpointer) -> Result<NewObject>,
) -> Result<Stored> {
    let key = recipe.key();
    if let Some(id) = store.recipe_object(&key)? {
        let record = store.object(&id)?;
        return Ok(Stored { id, recipe_key: key, already_stored: true, resumed_at_step: None, record });
    }
    let mut ckpt = store.checkpointer(&key, recipe.stage)?;
    // A run that fails fails again from its checkpoint: drop it. (A failure to store keeps it.)
    let object = make(store, &mut ckpt).inspect_err(|_| ckpt.finish())?;
    let id = store.put(&object, recipe, parents)?;
    ckpt.finish();
    let record = store.object(&id)?;
    Ok(Stored { id, recipe_key: key, already_stored: false, resumed_at_step: ckpt.resumed_at(), record })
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
pub fn store_perturbed(store: &mut Store, parent_id: &str, pct: f64, seed: u64) -> Result<Stored> {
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
    store: &mut Store,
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

/// A stored specimen's catalog row, refused unless its state is `state`.
pub fn specimen_in_state(store: &Store, id: &str, field: &str, state: &str) -> Result<ObjectRecord> {
    let rec = store.object(id)?;
    let have = rec.meta["state"].as_str().unwrap_or("");
    if rec.kind != "specimen" || have != state {
        let what =
            if rec.kind == "specimen" { format!("a {have} specimen") } else { format!("a {}", rec.kind) };
        return Err(Error::invalid(field, &rec.id, format!("the id of a {state} specimen, not {what}")));
    }
    Ok(rec)
}

/// Cures the stored packed specimen `packed_id` and stores the `cured` specimen (tables
/// `particles` and `contacts`, see [`State::tables`]) with the packed one as its parent, or
/// returns the stored one.
pub fn store_cured(
    store: &mut Store,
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
        Ok(NewObject { kind: "specimen", layout: SPECIMEN_LAYOUT, tables: cured.tables(), summary, meta })
    })
}

/// The layout tag of a load result.
pub const RESULT_LAYOUT: &str = "vspec/result/v1";

/// The recipe key of a resolved case on its own (the case is stored under it).
pub fn case_recipe(case: &Case) -> Recipe {
    let mut r = Recipe::new("case", 1).with("kind", RecipeValue::Str(case.kind().into()));
    for (name, v) in case.fields() {
        r = r.with(name, v);
    }
    r
}

/// The layout tag of a stored load case.
pub const CASE_LAYOUT: &str = "vspec/case/v1";

/// Stores the resolved `case` as an object of kind `case` under its own recipe key (table
/// `fields`: `kind`, `field` (list entries as `name[k]`) and `value`), or returns the stored one.
pub fn store_case(store: &mut Store, case: &Case) -> Result<Stored> {
    memo(store, &case_recipe(case), &[], |_, _| {
        let (mut field, mut value) = (Vec::new(), Vec::new());
        for (name, v) in case.fields() {
            match v {
                RecipeValue::F64(x) => {
                    field.push(name.to_string());
                    value.push(x);
                }
                RecipeValue::U64(x) => {
                    field.push(name.to_string());
                    value.push(x as f64);
                }
                RecipeValue::F64s(xs) => {
                    for (k, x) in xs.iter().enumerate() {
                        field.push(format!("{name}[{k}]"));
                        value.push(*x);
                    }
                }
                RecipeValue::Str(_) => {}
            }
        }
        let summary = format!(
            "case {}: {}",
            case.kind(),
            field.iter().zip(&value).map(|(f, v)| format!("{f} {v}")).collect::<Vec<_>>().join(", ")
        );
        Ok(NewObject {
            kind: "case",
            layout: CASE_LAYOUT,
            tables: vec![(
                "fields",
                vec![
                    ("kind", ColumnBuf::Str(vec![case.kind().to_string(); field.len()])),
                    ("field", ColumnBuf::Str(field)),
                    ("value", ColumnBuf::F64(value)),
                ],
            )],
            summary,
            meta: json!({"case": case}),
        })
    })
}

/// Where the pictures of result `id` are kept: `<store>/pictures/<id>.<what>.png`.
pub fn picture_path(store: &Store, id: &str, what: &str) -> std::path::PathBuf {
    store.root().join("pictures").join(format!("{id}.{what}.png"))
}

/// A load case to run on a stored cured specimen: everything read from the store, so that the
/// simulation ([`LoadJob::run`]) needs no store and jobs can run in parallel.
#[derive(Debug, Clone)]
pub struct LoadJob {
    /// The specimen's catalog row.
    pub specimen: ObjectRecord,
    /// The resolved case.
    pub case: Case,
    /// The case's name (its file's stem, or its kind).
    pub case_name: String,
    case_key: String,
    recipe: Recipe,
    checkpoint: std::path::PathBuf,
    policy: crate::checkpoint::Policy,
    state: State,
    cure: CureParams,
    area_mm2: f64,
}

/// A (specimen, case) pair: stored already, or to be run.
#[derive(Debug, Clone)]
pub enum LoadPair {
    /// The result was in the store.
    Stored(Box<Stored>),
    /// It must be computed.
    Todo(Box<LoadJob>),
}

/// Looks the pair up; if absent, reads what its simulation needs. Refuses a specimen that is
/// not cured and an invalid case. `case_name` labels the result (it is not part of the recipe:
/// the same case under another name is the same result).
pub fn prepare_load(store: &Store, specimen_id: &str, case: &Case, case_name: &str) -> Result<LoadPair> {
    let rec = specimen_in_state(store, specimen_id, "specimen", "cured")?;
    case.validate()?;
    let case_key = case_recipe(case).key();
    let recipe = Recipe::new("load", 5)
        .with("specimen", RecipeValue::Str(rec.id.clone()))
        .with("case", RecipeValue::Str(case_key.clone()));
    if let Some(id) = store.recipe_object(&recipe.key())? {
        let record = store.object(&id)?;
        return Ok(LoadPair::Stored(Box::new(Stored {
            id,
            recipe_key: recipe.key(),
            already_stored: true,
            resumed_at_step: None,
            record,
        })));
    }
    let id = rec.id.clone();
    let cure: CureParams = serde_json::from_value(rec.meta["cure_params"].clone())
        .map_err(|e| Error::Store(format!("{id}: meta cure_params: {e}")))?;
    let area_mm2 = rec.meta["formwork"]["area_mm2"]
        .as_f64()
        .ok_or_else(|| Error::Store(format!("{id}: meta lacks formwork.area_mm2")))?;
    let state = State::read(store, &id)?;
    Ok(LoadPair::Todo(Box::new(LoadJob {
        specimen: rec,
        case: case.clone(),
        case_name: case_name.to_string(),
        case_key,
        checkpoint: store.checkpoint_path(&recipe.key())?,
        policy: store.checkpoints().clone(),
        recipe,
        state,
        cure,
        area_mm2,
    })))
}

impl LoadJob {
    /// Runs the simulation.
    pub fn run(&self, progress: &mut dyn FnMut(&load::Progress)) -> Result<load::Loaded> {
        let mut ckpt =
            Checkpointer::new(self.checkpoint.clone(), &self.recipe.key(), "load", self.policy.clone());
        let mut out =
            load::run_with(&self.state, &self.cure, self.area_mm2, &self.case, progress, &mut ckpt)?;
        out.resumed_at_step = ckpt.resumed_at();
        Ok(out)
    }

    /// Stores the outcome `out` of [`LoadJob::run`] as a `result` (tables `series`: `t_ms`,
    /// `strain`, `stress_mpa`, `lateral_strain`, `broken`; and `broken`: the bonds that broke,
    /// `i`, `j`) with the specimen as its parent, and writes its stress–strain and crack PNGs.
    pub fn finish(self, store: &mut Store, out: &load::Loaded) -> Result<Stored> {
        let (rec, case) = (&self.specimen, &self.case);
        let id = rec.id.clone();
        let r = &out.report;
        let shape = rec.meta["formwork"]["shape"].as_str().unwrap_or("").to_string();
        let summary = match case {
            Case::Drop(_) => format!(
                "drop of {} ({shape}): {} bonds broken, largest fragment {:.1} % of the mass",
                &id[..12],
                r.broken,
                100.0 * r.largest_fragment_mass_share
            ),
            _ => format!(
                "{} of {} ({shape}): peak {:.4} MPa at strain {:.4}, E {:.1} MPa (R² {:.4}), {} bonds broken",
                r.kind,
                &id[..12],
                r.peak_stress_mpa,
                r.strain_at_peak,
                r.e_mpa,
                r.r2_linear,
                r.broken
            ),
        };
        let s = &out.series;
        let col = |f: fn(&load::Sample) -> f64| ColumnBuf::F64(s.iter().map(f).collect());
        let object = NewObject {
            kind: "result",
            layout: RESULT_LAYOUT,
            tables: vec![
                (
                    "series",
                    vec![
                        ("t_ms", col(|s| s.t_ms)),
                        ("strain", col(|s| s.strain)),
                        ("stress_mpa", col(|s| s.stress_mpa)),
                        ("lateral_strain", col(|s| s.lateral_strain)),
                        ("broken", ColumnBuf::U32(s.iter().map(|s| s.broken as u32).collect())),
                        ("stage", ColumnBuf::U32(s.iter().map(|s| s.stage).collect())),
                    ],
                ),
                (
                    "broken",
                    vec![
                        ("i", ColumnBuf::U32(out.broken_pairs.iter().map(|p| p.0).collect())),
                        ("j", ColumnBuf::U32(out.broken_pairs.iter().map(|p| p.1).collect())),
                    ],
                ),
            ],
            summary,
            meta: json!({
                "specimen": id,
                "shape": shape,
                "aggregate": rec.meta["aggregate"],
                "case": case,
                "case_name": self.case_name,
                "case_key": self.case_key,
                "report": r,
            }),
        };
        let case_id = store_case(store, case)?.id;
        let mut object = object;
        if let Some(sp) = &out.spall {
            let (mut t, mut g, mut z, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let gauges = &sp.gauges_mm;
            for (ti, row) in sp.t_ms.iter().zip(&sp.gauge_mpa) {
                for (k, sg) in row.iter().enumerate() {
                    t.push(*ti);
                    g.push(k as u32);
                    z.push(gauges[k]);
                    v.push(*sg);
                }
            }
            object.tables.push((
                "gauges",
                vec![
                    ("t_ms", ColumnBuf::F64(t)),
                    ("gauge", ColumnBuf::U32(g)),
                    ("z_mm", ColumnBuf::F64(z)),
                    ("stress_mpa", ColumnBuf::F64(v)),
                ],
            ));
            let (mut t, mut z, mut v) = (Vec::new(), Vec::new(), Vec::new());
            for (ti, row) in sp.t_ms.iter().zip(&sp.profile_mpa) {
                for (zk, sk) in sp.profile_z_mm.iter().zip(row) {
                    t.push(*ti);
                    z.push(*zk);
                    v.push(*sk);
                }
            }
            object.tables.push((
                "profile",
                vec![
                    ("t_ms", ColumnBuf::F64(t)),
                    ("z_mm", ColumnBuf::F64(z)),
                    ("stress_mpa", ColumnBuf::F64(v)),
                ],
            ));
            object.tables.push(("fragments", vec![("fragment", ColumnBuf::U32(sp.fragment_of.clone()))]));
        }
        object.meta["case_id"] = json!(case_id);
        let result_id = store.put(&object, &self.recipe, &[("specimen", &id), ("case", &case_id)])?;
        let record = store.object(&result_id)?;
        write_pictures(store, &result_id, case, out, &self.state.d_mm, &shape)?;
        let _ = std::fs::remove_file(&self.checkpoint);
        Ok(Stored {
            id: result_id,
            recipe_key: self.recipe.key(),
            already_stored: false,
            resumed_at_step: out.resumed_at_step,
            record,
        })
    }
}

/// Runs the resolved `case` on the stored cured specimen `specimen_id` and stores the result
/// (see [`LoadJob::finish`]), or returns the stored one.
pub fn store_loaded(
    store: &mut Store,
    specimen_id: &str,
    case: &Case,
    case_name: &str,
    progress: &mut dyn FnMut(&load::Progress),
) -> Result<Stored> {
    match prepare_load(store, specimen_id, case, case_name)? {
        LoadPair::Stored(s) => Ok(*s),
        LoadPair::Todo(job) => {
            let out = job.run(progress)?;
            job.finish(store, &out)
        }
    }
}

/// The space–time picture of axial stress and the fragments picture of a spall result.
fn spall_pictures(
    store: &Store,
    id: &str,
    sp: &crate::spall3d::SpallRun,
    d: &[f64],
    shape: &str,
) -> Result<()> {
    use crate::report::render::{View, render_colors};
    use crate::report::spacetime::{self, SpacetimeStyle};
    let planes = sp.profile_z_mm.len();
    let mut series = crate::spall1d::Series::default();
    for (t, row) in sp.t_ms.iter().zip(&sp.profile_mpa) {
        for (k, (z, s)) in sp.profile_z_mm.iter().zip(row).enumerate() {
            series.t_ms.push(*t);
            series.segment.push(k as u32);
            series.x_mm.push(*z);
            series.v_mm_per_ms.push(0.0);
            series.strain.push(*s);
        }
    }
    let full = sp.profile_mpa.iter().flatten().fold(0.0f64, |m, s| m.max(s.abs())).max(1e-12);
    let style = SpacetimeStyle {
        title: "spall: axial stress over position and time",
        quantity: "stress, MPa",
        width: 1000,
        height: 800,
        tension_full: 0.5 * full,
        compression_full: full,
    };
    let dz = sp.profile_z_mm.get(1).map_or(1.0, |z1| z1 - sp.profile_z_mm[0]);
    spacetime::draw(&picture_path(store, id, "spacetime"), &series, planes, dz, &[], &style)?;
    let palette = [
        [0.85, 0.2, 0.15],
        [0.17, 0.42, 0.8],
        [0.25, 0.65, 0.3],
        [0.9, 0.7, 0.1],
        [0.55, 0.3, 0.7],
        [0.2, 0.7, 0.75],
    ];
    let colors: Vec<[f64; 3]> = sp
        .fragment_of
        .iter()
        .map(|&f| if f == u32::MAX { [0.75, 0.75, 0.75] } else { palette[f as usize % palette.len()] })
        .collect();
    let legend = format!(
        "{} spall of a {shape}: {} fragments (colours), debris grey",
        &id[..12],
        sp.report.fragments.len()
    );
    render_colors(&picture_path(store, id, "fragments"), &sp.x_mm, d, &colors, View::Side, &legend, 700)?;
    crate::report::vtk::write_series(
        &store.root().join("pictures").join(format!("{id}.vtk")),
        "spall",
        &sp.frames,
        d,
    )?;
    Ok(())
}

/// The stress–strain (or plate-force) plot and the crack picture of a result.
fn write_pictures(
    store: &Store,
    id: &str,
    case: &Case,
    out: &load::Loaded,
    d: &[f64],
    shape: &str,
) -> Result<()> {
    use crate::report::plot::{Line, Plot, line_plot};
    use crate::report::render::{View, render_marked};
    let dir = store.root().join("pictures");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let r = &out.report;
    let title = format!("{} {} of a {shape}, {} particles", &id[..12], r.kind, r.count);
    let broken: Vec<(f64, f64)> = out
        .series
        .iter()
        .map(|s| {
            (
                if matches!(case, Case::Drop(_) | Case::Spall(_)) { s.t_ms } else { 1000.0 * s.strain },
                s.broken as f64,
            )
        })
        .collect();
    let (x_label, y_label, pts): (&str, &str, Vec<(f64, f64)>) = match case {
        Case::Drop(_) => (
            "time after impact, ms",
            "plate force / area, MPa",
            out.series.iter().map(|s| (s.t_ms, s.stress_mpa)).collect(),
        ),
        Case::Spall(_) => (
            "time, ms",
            "stress at the first gauge, MPa (tension +)",
            out.series.iter().map(|s| (s.t_ms, s.stress_mpa)).collect(),
        ),
        _ => (
            "strain, per mille",
            "stress, MPa",
            out.series.iter().map(|s| (1000.0 * s.strain, s.stress_mpa)).collect(),
        ),
    };
    let lines = [Line { name: "stress", color: [30, 80, 180], points: &pts }];
    let plot = Plot {
        title: &title,
        x_label,
        y_label,
        lines: &lines,
        right: Some((Line { name: "broken bonds", color: [200, 60, 30], points: &broken }, "broken bonds")),
    };
    line_plot(&picture_path(store, id, "stress_strain"), &plot, 800, 500)?;
    if let Some(sp) = &out.spall {
        spall_pictures(store, id, sp, d, shape)?;
    }
    let legend =
        format!("{} {} of a {shape}: {} bonds broken (red), load zone white", &id[..12], r.kind, r.broken);
    render_marked(&picture_path(store, id, "cracks"), &out.x_mm, d, &out.marks, View::Side, &legend, 700)
}
