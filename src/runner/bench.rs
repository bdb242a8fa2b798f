//! The cured-material benchmark (`vspec bench cured`): a specimen drawn, poured, cured as a
//! named concrete and loaded, each stage timed. The specimen's stages go through the store, so a
//! specimen made once is measured again without remaking it (its stored reports keep the times
//! it took then); the load case always runs, and its result is not stored. Units: g, mm, ms.

use serde::Serialize;

use crate::Result;
use crate::aggregate::{AggregateParams, Fill};
use crate::cure::{self, CureParams};
use crate::geometry::formwork::Formwork;
use crate::grading::GradingCurve;
use crate::load::{self, Case};
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::pack::{self, PackParams};
use crate::runner::{self, Runner, Stored};

/// The workload: which specimen, cured as which material, under which load.
#[derive(Debug, Clone)]
pub struct CuredBench {
    /// The grading curve's name (a DIN 1045-2 curve such as B16, or any `--grading` form).
    /// Default B16.
    pub grading: String,
    /// Cut-off, mm: aggregate below it goes to the mortar. Default 2.
    pub cut_mm: f64,
    /// The formwork the aggregate is poured into. Default `cube:150`.
    pub formwork: String,
    /// The volume the aggregate is drawn for, as `vspec aggregate --fill` takes it (`cube:A`,
    /// `box:WxDxH`, `cylinder:DxH`, mm). Default (`None`): the formwork's.
    pub fill: Option<String>,
    /// Seed of the draw. Default 42.
    pub seed: u64,
    /// Seed of the pour. Default 1.
    pub pack_seed: u64,
    /// The material (a stored material's id, or a name calibrated in the store or shipped).
    /// Default C30/37.
    pub material: String,
    /// The load case. Default: the calibration's compression (lubricated platens, 5 transits
    /// per bond strain, to 90 % of the peak past it or 5 bond strains past the peak).
    pub case: Case,
}

impl CuredBench {
    /// The standard specimen of docs/ENGINE.md: a 150 mm B16 cube (cut 2 mm, drawn with seed 42,
    /// poured with seed 1: 40,119 spheres) as C30/37, in compression.
    pub fn standard() -> Result<Self> {
        Ok(Self {
            grading: "B16".into(),
            cut_mm: 2.0,
            formwork: "cube:150".into(),
            fill: None,
            seed: 42,
            pack_seed: 1,
            material: "C30/37".into(),
            case: runner::calibration::cases()?.1,
        })
    }
}

/// One stage of making the specimen.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageTime {
    /// The stored object's id.
    pub id: String,
    /// True when the store had it: `wall_s` and `steps` are from the run that made it.
    pub stored: bool,
    /// Steps of the stage.
    pub steps: u64,
    /// Wall-clock time of the stage, s.
    pub wall_s: f64,
}

/// The specimen of the benchmark and the times it took.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecimenTimes {
    /// The specimen's particles.
    pub spheres: usize,
    /// Intact bonds after the cure.
    pub bonds: usize,
    /// The formwork spec.
    pub formwork: String,
    /// The aggregate's id (drawn for `fill` at φ = 0.70 of all aggregate, the `vspec aggregate`
    /// default).
    pub aggregate: String,
    /// The material and where its parameters came from (an id or `built-in NAME`).
    pub material: String,
    /// The pour (drawing the aggregate is included in neither time).
    pub pack: StageTime,
    /// The cure.
    pub cure: StageTime,
}

/// What the load case measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadTimes {
    /// The load case's kind.
    pub case: String,
    /// Steps of the load case.
    pub load_steps: u64,
    /// Wall-clock time of the load case, s.
    pub load_s: f64,
    /// spheres × load_steps / load_s.
    pub particle_steps_per_s: f64,
    /// bonds × load_steps / load_s (the bonds at the start of loading; broken ones still count).
    pub bond_steps_per_s: f64,
    /// Time step of the load case, ms.
    pub dt_ms: f64,
    /// Peak stress, MPa (compression: compressive, tension: tensile; positive).
    pub peak_stress_mpa: Option<f64>,
    /// Nominal strain at the peak.
    pub strain_at_peak: Option<f64>,
    /// Young's modulus from the gauges, MPa.
    pub e_mpa: Option<f64>,
    /// Bonds broken during loading.
    pub broken: u64,
    /// Why the load case ended.
    pub ended_by: String,
}

/// What `vspec bench cured` measured; its JSON is flat (the load's keys absent without a load).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CuredReport {
    /// The specimen.
    #[serde(flatten)]
    pub specimen: SpecimenTimes,
    /// The load case, unless only the specimen was asked for.
    #[serde(flatten)]
    pub load: Option<LoadTimes>,
    /// pack + cure (+ load) wall-clock times, s (stored stages count with the time they took).
    pub total_s: f64,
}

/// Progress of each stage.
pub struct Progress<'a> {
    /// The pour.
    pub pack: &'a mut dyn FnMut(&pack::Progress),
    /// The cure.
    pub cure: &'a mut dyn FnMut(&cure::Progress),
    /// The load case.
    pub load: &'a mut dyn FnMut(&load::Progress),
}

/// Makes (or finds) the specimen of `b` in `store` and, with `load`, runs its load case,
/// timing each stage.
pub fn run(store: &mut Runner, b: &CuredBench, load: bool, progress: Progress<'_>) -> Result<CuredReport> {
    let (specimen, cured_id) = specimen(store, b, progress.pack, progress.cure)?;
    let load = if load {
        let job = runner::prepare_job(store, &cured_id, &b.case, b.case.kind())?;
        // The case's first report comes after its settling (minutes on a large specimen): one
        // at 0 says at once that the load has begun, so that the cure does not seem to go on.
        (progress.load)(&load::Progress { fraction: 0.0, sample: load::Sample::default(), peak_mpa: 0.0 });
        let out = job.run_once(progress.load)?;
        let c = out.report.common();
        let peak = out.report.peak();
        let per_s = |count: usize| count as f64 * c.steps as f64 / c.wall_s;
        Some(LoadTimes {
            case: c.kind.clone(),
            load_steps: c.steps,
            load_s: c.wall_s,
            particle_steps_per_s: per_s(c.count),
            bond_steps_per_s: per_s(c.bonds_before),
            dt_ms: c.dt_ms,
            peak_stress_mpa: peak.map(|p| p.stress_mpa),
            strain_at_peak: peak.map(|p| p.strain),
            e_mpa: peak.and_then(|p| p.e_mpa),
            broken: c.broken,
            ended_by: c.ended_by.clone(),
        })
    } else {
        None
    };
    let total_s = specimen.pack.wall_s + specimen.cure.wall_s + load.as_ref().map_or(0.0, |l| l.load_s);
    Ok(CuredReport { specimen, load, total_s })
}

/// The specimen of `b`, made or found, and its cured id.
fn specimen(
    store: &mut Runner,
    b: &CuredBench,
    pack_progress: &mut dyn FnMut(&pack::Progress),
    cure_progress: &mut dyn FnMut(&cure::Progress),
) -> Result<(SpecimenTimes, String)> {
    let formwork = Formwork::parse(&b.formwork)?;
    let fill = b.fill.as_deref().unwrap_or(&b.formwork);
    let (material, cure_p): (String, CureParams) = runner::material_params(store, &b.material)?;
    cure_p.validate()?;
    let volume = Fill::parse(fill)?.volume_mm3();
    let draw = AggregateParams::with_defaults(GradingCurve::resolve(&b.grading)?, b.cut_mm, volume, b.seed);
    let aggregate = runner::store_aggregate(store, &draw, fill)?;
    let pack_p = PackParams { seed: b.pack_seed, ..PackParams::default() };
    let packed = runner::store_packed(store, &aggregate.id, &formwork, &pack_p, pack_progress)?;
    let pm = SpecimenMeta::of(&packed.record, "packed", SpecimenState::Packed)?;
    let cured = runner::store_cured(store, &packed.id, &cure_p, cure_progress)?;
    let cr =
        SpecimenMeta::of(&cured.record, "cured", SpecimenState::Cured)?.cure_report.ok_or_else(|| {
            crate::Error::Store(format!("{}: a cured specimen without its cure report", cured.id))
        })?;
    let times = SpecimenTimes {
        spheres: cr.count,
        bonds: cr.contacts_after,
        formwork: formwork.spec.clone(),
        aggregate: aggregate.id.clone(),
        material,
        pack: stage(&packed, pm.report.steps, pm.report.wall_s),
        cure: stage(&cured, cr.steps, cr.wall_s),
    };
    Ok((times, cured.id))
}

/// The time of a stage from its stored report.
fn stage(s: &Stored, steps: u64, wall_s: f64) -> StageTime {
    StageTime { id: s.id.clone(), stored: s.already_stored, steps, wall_s }
}
