//! Load cases on stored cured specimens: the case's own object, the job that runs it without
//! the store, and the result's stored form.

use super::pictures::write_pictures;
use super::{Checkpointer, Policy, Runner, Stored, memo, specimen_meta};
use crate::cure::CureParams;
use crate::load::{self, Case, Param, Spall, SpallReport};
use crate::objects::case::case_object;
use crate::objects::meta_of;
use crate::objects::result::{ResultMeta, result_object};
use crate::objects::specimen::{SpecimenMeta, SpecimenState, read_state};
use crate::specimen::State;
use crate::store::Store;
use crate::store::canonical::{Recipe, RecipeValue};
use crate::{Error, Result};

/// The recipe key of a resolved case on its own (the case is stored under it).
pub fn case_recipe(case: &Case) -> Recipe {
    let mut r = Recipe::new("case", 1).with("kind", RecipeValue::Str(case.kind().into()));
    for (name, v) in case.fields() {
        r = r.with(name, recipe_value(v));
    }
    r
}

/// A case parameter as a recipe value (the same bits).
fn recipe_value(p: Param) -> RecipeValue {
    match p {
        Param::F64(x) => RecipeValue::F64(x),
        Param::U64(x) => RecipeValue::U64(x),
        Param::F64s(x) => RecipeValue::F64s(x),
    }
}

/// Stores the resolved `case` as an object of kind `case` under its own recipe key
/// ([`crate::objects::case`]), or returns the stored one.
pub fn store_case(store: &mut Runner, case: &Case) -> Result<Stored> {
    memo(store, &case_recipe(case), &[], |_, _| Ok(case_object(case)))
}

/// The recipe of `case` on the cured specimen `specimen_id` (its full id).
pub fn load_recipe(specimen_id: &str, case: &Case) -> Recipe {
    Recipe::new("load", 5)
        .with("engine", RecipeValue::U64(crate::dem::ENGINE_VERSION))
        .with("specimen", RecipeValue::Str(specimen_id.to_string()))
        .with("case", RecipeValue::Str(case_recipe(case).key()))
}

/// A load case to run on a stored cured specimen: everything read from the store, so that the
/// simulation ([`LoadJob::run`]) needs no store and jobs can run in parallel.
#[derive(Debug, Clone)]
pub struct LoadJob {
    /// The specimen's id.
    pub specimen_id: String,
    /// Its catalog metadata.
    pub specimen: SpecimenMeta,
    /// The resolved case.
    pub case: Case,
    /// The case's name (its file's stem, or its kind).
    pub case_name: String,
    case_key: String,
    recipe: Recipe,
    checkpoint: std::path::PathBuf,
    policy: Policy,
    pub(super) state: State,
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
pub fn prepare_load(store: &Runner, specimen_id: &str, case: &Case, case_name: &str) -> Result<LoadPair> {
    let (id, _) = specimen_meta(store, specimen_id, "specimen", SpecimenState::Cured)?;
    let recipe = load_recipe(&id, case);
    if let Some(stored) = store.lookup(&recipe)? {
        return Ok(LoadPair::Stored(Box::new(stored)));
    }
    Ok(LoadPair::Todo(Box::new(prepare_job(store, &id, case, case_name)?)))
}

/// The job of a (specimen, case) pair, whether or not its result is stored (for a repeat run
/// that records snapshots, see [`super::series`]).
pub fn prepare_job(store: &Runner, specimen_id: &str, case: &Case, case_name: &str) -> Result<LoadJob> {
    let (id, specimen) = specimen_meta(store, specimen_id, "specimen", SpecimenState::Cured)?;
    let case_key = case_recipe(case).key();
    let recipe = load_recipe(&id, case);
    let cure = *specimen.cure(&id)?;
    let area_mm2 = specimen.formwork.area_mm2;
    let state = read_state(store, &id)?;
    Ok(LoadJob {
        specimen_id: id,
        specimen,
        case: case.clone(),
        case_name: case_name.to_string(),
        case_key,
        checkpoint: store.checkpoint_path(&recipe.key())?,
        policy: store.checkpoints().clone(),
        recipe,
        state,
        cure,
        area_mm2,
    })
}

impl LoadJob {
    /// Runs the simulation.
    pub fn run(&self, progress: &mut dyn FnMut(&load::Progress)) -> Result<load::Loaded> {
        self.run_recorded(None, progress)
    }

    /// Runs the simulation without checkpoints: nothing resumes and nothing is written (a
    /// benchmark's run, which must time the whole case).
    pub fn run_once(&self, progress: &mut dyn FnMut(&load::Progress)) -> Result<load::Loaded> {
        self.case.run(&self.state, &self.cure, self.area_mm2, progress)
    }

    /// Runs the simulation, taking a snapshot every `every_ms` ms ([`load::Case::run_recorded`]).
    pub fn run_recorded(
        &self,
        every_ms: Option<f64>,
        progress: &mut dyn FnMut(&load::Progress),
    ) -> Result<load::Loaded> {
        let mut ckpt =
            Checkpointer::new(self.checkpoint.clone(), &self.recipe.key(), "load", self.policy.clone());
        let (state, cure, area) = (&self.state, &self.cure, self.area_mm2);
        let mut out = self.case.run_recorded(state, cure, area, every_ms, progress, &mut ckpt)?;
        out.resumed_at_step = ckpt.resumed_at();
        Ok(out)
    }

    /// Stores the outcome `out` of [`LoadJob::run`] as a `result` (tables `series`: `t_ms`,
    /// `strain`, `stress_mpa`, `lateral_strain`, `broken`; and `broken`: the bonds that broke,
    /// `i`, `j`) with the specimen as its parent, and writes its stress–strain and crack PNGs.
    pub fn finish(self, store: &mut Runner, out: &load::Loaded) -> Result<Stored> {
        let (specimen, case, id) = (&self.specimen, &self.case, self.specimen_id.clone());
        let r = &out.report;
        let shape = specimen.formwork.shape.clone();
        let summary = r.summary(&format!("{} ({shape})", &id[..12]));
        let case_id = store_case(store, case)?.id;
        let meta = ResultMeta {
            specimen: id.clone(),
            shape: shape.clone(),
            aggregate: specimen.aggregate.clone(),
            case: case.clone(),
            case_name: self.case_name.clone(),
            case_key: self.case_key.clone(),
            report: r.to_json(),
            case_id: case_id.clone(),
        };
        let object = result_object(out, &meta, summary);
        let parents = [("specimen", id.as_str()), ("case", case_id.as_str())];
        let stored = store.commit(&self.recipe, &parents, &object, out.resumed_at_step)?;
        write_pictures(store, &stored.id, case, out, &self.state.d_mm, &shape)?;
        Ok(stored)
    }
}

/// Runs the resolved `case` on the stored cured specimen `specimen_id` and stores the result
/// (see [`LoadJob::finish`]), or returns the stored one.
pub fn store_loaded(
    store: &mut Runner,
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

/// The 1D model of paper §2 matched to a stored 3D spall result: the same length, diameter,
/// effective density, loading and end time; E given (`e_mpa`, e.g. the material's), else
/// E = ρ_eff c² from the measured 3D wave speed; σ_max given (`sigma_max_mpa`), else from a
/// tension result of the same specimen (the lowest result id if several); the dashpot δ scaled from Table 1's 10 g/ms by √(Eρ/(E₁ρ₁)) so that its
/// ratio to the bonds' critical damping stays Table 1's; Δt a quarter of the segment transit
/// time a/c.
#[derive(Debug, Clone)]
pub struct Matched {
    /// The 1D parameters.
    pub params: crate::spall1d::Spall1dParams,
    /// Where σ_max came from: a tension result's id, or `flag`.
    pub sigma_source: String,
    /// Where E came from: `flag`, or `wave speed` (ρ_eff c²).
    pub e_source: String,
    /// The 3D report's `spall` block.
    pub spall: SpallReport,
}

/// Matches the 1D model to the stored spall result `result_id` (see [`Matched`]).
pub fn match_1d(
    store: &Store,
    result_id: &str,
    sigma_max_mpa: Option<f64>,
    e_mpa: Option<f64>,
) -> Result<Matched> {
    use crate::spall1d::{AfterRamp, Spall1dParams};
    let rec = store.object(result_id)?;
    if rec.kind != "result" {
        return Err(Error::invalid(
            "match",
            &rec.id,
            format!("the id of a spall result, not a {}", rec.kind),
        ));
    }
    let m: ResultMeta = meta_of(&rec, "result", "match")?;
    if m.case.kind() != "spall" {
        return Err(Error::invalid(
            "match",
            &rec.id,
            format!("the id of a spall result, not a {} one", m.case.kind()),
        ));
    }
    let spall: SpallReport = serde_json::from_value(m.report["spall"].clone())
        .map_err(|e| Error::Store(format!("{}: meta report.spall: {e}", rec.id)))?;
    let case: Spall = serde_json::from_value(m.case.to_json())
        .map_err(|e| Error::Store(format!("{}: meta case: {e}", rec.id)))?;
    let num = |k: &str| m.number(k).ok_or_else(|| Error::Store(format!("{}: meta report lacks {k}", rec.id)));
    let (length, area, rho) = (num("h0_mm")?, num("area_mm2")?, num("rho_eff_g_per_mm3")?);
    let c = match spall.wave_speed_mm_per_ms {
        Some(c) if c > 0.0 => c,
        _ => return Err(Error::invalid("match", &rec.id, "a spall result with a measured wave speed")),
    };
    let specimen = m.specimen.as_str();
    let mut tension: Vec<(String, f64)> = Vec::new();
    for t in store.list(Some("result"))? {
        let tm: ResultMeta = meta_of(&t, "result", "result")?;
        if tm.specimen == specimen
            && tm.case.kind() == "tension"
            && let Some(p) = tm.number("peak_stress_mpa")
        {
            tension.push((t.id.clone(), p));
        }
    }
    tension.sort_by(|a, b| a.0.cmp(&b.0));
    let (sigma, sigma_source) = match (tension.first(), sigma_max_mpa) {
        (_, Some(s)) => (s, "flag".to_string()),
        (Some((id, p)), None) => (*p, id.clone()),
        (None, None) => {
            return Err(Error::invalid(
                "sigma-max-mpa",
                "missing",
                format!(
                    "a tensile strength in MPa: specimen {} has no tension result",
                    &specimen[..specimen.len().min(12)]
                ),
            ));
        }
    };
    let d = Spall1dParams::default();
    let (e, e_source) = match e_mpa {
        Some(e) => (e, "flag"),
        None => (rho * c * c, "wave speed"),
    };
    let c1 = (e / rho).sqrt();
    let n = d.n;
    let params = Spall1dParams {
        length_mm: length,
        diameter_mm: (4.0 * area / std::f64::consts::PI).sqrt(),
        density_g_per_mm3: rho,
        e_mpa: e,
        sigma_max_mpa: sigma,
        delta_g_per_ms: d.delta_g_per_ms * ((e * rho) / (d.e_mpa * d.density_g_per_mm3)).sqrt(),
        dt_ms: 0.25 * (length / n as f64) / c1,
        t_end_ms: case.t_end_ms,
        ramp_ms: case.ramp_ms,
        v_mm_per_ms: case.v_mm_per_ms,
        after_ramp: if case.release { AfterRamp::Release } else { AfterRamp::Hold },
        ..d
    };
    Ok(Matched { params, sigma_source, e_source: e_source.to_string(), spall })
}
