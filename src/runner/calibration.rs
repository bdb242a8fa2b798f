//! Calibration as stored work (docs/MATERIALS.md, "Calibration"): every trial is a memoized
//! cure and tension result of one packed specimen, the search is `crate::calibrate`, and the
//! outcome is a stored `material` ([`crate::objects::material`]) that `cure --material` uses.

use super::{Runner, Stored, stages, store_loaded};
use crate::aggregate::AggregateParams;
use crate::calibrate::{self, Target, Trial};
use crate::cure::CureParams;
use crate::geometry::formwork::Formwork;
use crate::load::Case;
use crate::material::Material;
use crate::objects::material::{Achieved, MaterialMeta, TrialRecord, material_object};
use crate::objects::meta_of;
use crate::objects::result::ResultMeta;
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::pack::PackParams;
use crate::store::Store;
use crate::store::canonical::{Recipe, RecipeValue};
use crate::{Error, Result};

/// Everything a calibration needs.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The target material.
    pub material: Material,
    /// The targets and tolerances (from `material` unless changed).
    pub target: Target,
    /// The specimen's aggregate.
    pub aggregate: AggregateParams,
    /// How its volume was given, for the summary.
    pub fill: String,
    /// The formwork it is packed in.
    pub formwork: Formwork,
    /// The packing protocol.
    pub pack: PackParams,
    /// The curing protocol; its k and κ are what the search sets.
    pub cure: CureParams,
    /// The most trials before giving up. Default 12 (C40/50 takes 7 on the default cylinder).
    pub max_trials: usize,
}

/// A stored calibration's outcome.
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// The stored material.
    pub stored: Stored,
    /// Its metadata.
    pub meta: MaterialMeta,
}

/// The load cases of a calibration: direct tension at 150 transits per bond strain, and
/// compression at 5 (eight pours of the B16 cylinder gave a mean peak within 0.4 % of 20's and
/// E within 1 %, in 0.61 of 10's steps: docs/LOAD_CASES.md, "The calibration's rate"), its
/// platens started over one bond strain (the default start, 2 % of
/// `max_strain`, ends about where the material peaks; one bond strain takes a fifth fewer steps
/// for the same mean peak and E, docs/LOAD_CASES.md, "How long the start needs to be") and
/// stopped at 90 % of the peak on the way down or 5 bond strains past it, whichever comes first
/// (past its peak the material keeps a long plateau, and the end finds the peak of the run to
/// 90 % to within 0.4 %, docs/LOAD_CASES.md, "Where the compression stops"). At a small κ the
/// tensile peak comes at about 0.7 bond strains (100 transits) and the compressive one at many
/// (7.5 on the default specimen at C30/37): the tension defaults would take 200 transits to the
/// peak, and compression's 50 per bond strain 375 and far longer to 70 %. The rate study
/// (docs/LOAD_CASES.md, "Loading rate") has E unchanged from 42 transits to the peak, the
/// tensile peak within 0.7 % from 83 and the compressive within 0.7 % from 29.
pub fn cases() -> Result<(Case, Case)> {
    let source = std::path::Path::new("calibration");
    Ok((Case::parse(TENSION, source)?, Case::parse(COMPRESSION, source)?))
}

/// The case file of the calibration's tension ([`cases`]).
pub const TENSION: &str = "kind = \"tension\"\ntransits_per_bond_strain = 150\n";

/// The case file of the calibration's compression ([`cases`]).
pub const COMPRESSION: &str = "kind = \"compression\"\ntransits_per_bond_strain = 5\nstop_fraction = 0.9\n\
                               stop_bond_strains_past_peak = 5\nstart_bond_strains = 1\n";

/// A number of a stored result's report.
fn number(rec: &Stored, key: &str) -> Result<f64> {
    let m: ResultMeta = meta_of(&rec.record, "result", "result")?;
    m.number(key).ok_or_else(|| Error::Store(format!("{}: the report lacks {key}", rec.id)))
}

/// Runs the calibration `c` (or returns the stored material), telling `say` about each trial.
pub fn calibrate(run: &mut Runner, c: &Calibration, say: &mut dyn FnMut(&str)) -> Result<Calibrated> {
    c.target.validate(&c.material.name)?;
    c.cure.validate()?;
    if c.max_trials == 0 {
        return Err(Error::invalid("max-trials", 0, "at least 1"));
    }
    let agg = stages::store_aggregate(run, &c.aggregate, &c.fill)?;
    let packed = stages::store_packed(run, &agg.id, &c.formwork, &c.pack, &mut |_| {})?;
    let pm = SpecimenMeta::of(&packed.record, "packed", SpecimenState::Packed)?;
    let (tension, compression) = cases()?;
    let f = RecipeValue::F64;
    let recipe = Recipe::new("calibrate", 1)
        .with("packed", RecipeValue::Str(packed.id.clone()))
        .with("material", RecipeValue::Str(c.material.name.clone()))
        .with("e_mpa", f(c.target.e_mpa))
        .with("fct_mpa", f(c.target.fct_mpa))
        .with("fc_mpa", f(c.target.fc_mpa))
        .with("e_tol", f(c.target.e_tol))
        .with("fct_tol", f(c.target.fct_tol))
        .with("cure", RecipeValue::Str(stages::cure_recipe(&packed.id, &c.cure).key()))
        .with("tension", RecipeValue::Str(super::case_recipe(&tension).key()))
        .with("compression", RecipeValue::Str(super::case_recipe(&compression).key()))
        .with("max_trials", RecipeValue::U64(c.max_trials as u64));
    if let Some(stored) = run.lookup(&recipe)? {
        let meta = meta_of(&stored.record, "material", "material")?;
        return Ok(Calibrated { stored, meta });
    }
    let specimen_summary = format!(
        "{} cut {} mm in {}, {} spheres",
        c.aggregate.grading.name, c.aggregate.cut_mm, c.formwork.spec, pm.report.count
    );
    say(&format!(
        "calibrating to {}: E {:.0} MPa (±{:.0} %), f_ct {:.2} MPa (±{:.0} %), on {specimen_summary}",
        c.material.name,
        c.target.e_mpa,
        100.0 * c.target.e_tol,
        c.target.fct_mpa,
        100.0 * c.target.fct_tol
    ));
    let mut records: Vec<TrialRecord> = Vec::new();
    let (mut k, mut kappa) = calibrate::FIRST;
    let (cured, tension_result) = loop {
        let p = CureParams { k_mpa: k, kappa, ..c.cure };
        let cured = stages::store_cured(run, &packed.id, &p, &mut |_| {})?;
        let t = store_loaded(run, &cured.id, &tension, "tension", &mut |_| {})?;
        let trial =
            Trial { k_mpa: k, kappa, e_mpa: number(&t, "e_mpa")?, fct_mpa: number(&t, "peak_stress_mpa")? };
        let lost = SpecimenMeta::of(&cured.record, "cured", SpecimenState::Cured)?
            .cure_report
            .map_or(0, |r| r.contacts_lost);
        say(&format!(
            "trial {}: k {:.4e} MPa, κ {:.4e}: E {:.0} MPa ({:+.1} %), f_ct {:.3} MPa ({:+.1} %), {lost} bonds lost in curing{}",
            records.len() + 1,
            k,
            kappa,
            trial.e_mpa,
            100.0 * (trial.e_mpa / c.target.e_mpa - 1.0),
            trial.fct_mpa,
            100.0 * (trial.fct_mpa / c.target.fct_mpa - 1.0),
            if t.already_stored { " (stored)" } else { "" }
        ));
        records.push(TrialRecord { trial, specimen: cured.id.clone(), tension: t.id.clone() });
        if trial.meets(&c.target) {
            break (cured, t);
        }
        if records.len() == c.max_trials {
            return Err(Error::invalid(
                "calibration",
                format!("{} trials", records.len()),
                format!(
                    "E within {:.0} % and f_ct within {:.0} % of {} (last: E {:.0} MPa, f_ct {:.3} MPa); raise --max-trials",
                    100.0 * c.target.e_tol,
                    100.0 * c.target.fct_tol,
                    c.material.name,
                    trial.e_mpa,
                    trial.fct_mpa
                ),
            ));
        }
        let trials: Vec<Trial> = records.iter().map(|r| r.trial).collect();
        (k, kappa) = calibrate::next(&trials, &c.target);
    };
    let comp = store_loaded(run, &cured.id, &compression, "compression", &mut |_| {})?;
    let last = records.last().expect("a trial").trial;
    let achieved = Achieved {
        e_mpa: last.e_mpa,
        fct_mpa: last.fct_mpa,
        fc_mpa: number(&comp, "peak_stress_mpa")?,
        e_compression_mpa: number(&comp, "e_mpa")?,
        poisson_ratio: number(&comp, "poisson_ratio")?,
        strain_at_peak: number(&comp, "strain_at_peak")?,
        strain_at_peak_tension: number(&tension_result, "strain_at_peak")?,
    };
    let cm = SpecimenMeta::of(&cured.record, "cured", SpecimenState::Cured)?;
    let meta = MaterialMeta {
        material: c.material.clone(),
        target: c.target,
        params: CureParams { k_mpa: last.k_mpa, kappa: last.kappa, ..c.cure },
        pack_k_mpa: c.pack.k_mpa,
        bond_k_mpa: cm.cure_report.map_or(f64::NAN, |r| r.bond_k_mpa),
        achieved,
        trials: records,
        packed: packed.id.clone(),
        specimen: cured.id.clone(),
        tension: tension_result.id.clone(),
        compression: comp.id.clone(),
        specimen_summary,
    };
    let object = material_object(&meta);
    let parents = [
        ("specimen", cured.id.as_str()),
        ("tension", tension_result.id.as_str()),
        ("compression", comp.id.as_str()),
    ];
    let stored = run.commit(&recipe, &parents, &object, None)?;
    Ok(Calibrated { stored, meta })
}

/// The curing protocol of the material `which`, and where it came from (a stored material's id,
/// or `built-in NAME`): the stored `material` object of that id (or unique prefix); else the one
/// calibration of the material of that name (`C30/37`) in the store; else vspec's shipped
/// calibration of it ([`crate::material::shipped`]).
pub fn material_params(store: &Store, which: &str) -> Result<(String, CureParams)> {
    if let Ok(id) = store.resolve(which) {
        let rec = store.object(&id)?;
        let m: MaterialMeta = meta_of(&rec, "material", "material")?;
        return Ok((rec.id, m.params));
    }
    // The canonical name of a built-in (C30 is C30/37), else the name as given.
    let want = crate::material::find(which).map_or_else(|_| which.trim().to_string(), |m| m.name);
    let mut hits = Vec::new();
    for rec in store.list(Some("material"))? {
        let m: MaterialMeta = meta_of(&rec, "material", "material")?;
        if m.material.name.eq_ignore_ascii_case(&want) {
            hits.push((rec.id.clone(), m.params));
        }
    }
    match hits.len() {
        1 => Ok(hits.remove(0)),
        0 => match crate::material::shipped(which) {
            Some(s) => Ok((format!("built-in {}", s.name), shipped_params(&s))),
            None => Err(Error::invalid(
                "material",
                which,
                "the id of a stored material, or the name of one calibrated in this store or shipped (C30/37)",
            )),
        },
        n => Err(Error::invalid(
            "material",
            which,
            format!(
                "one calibration: the store has {n} ({}); give an id",
                hits.iter().map(|h| &h.0[..12]).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// The curing protocol of a shipped calibration: the cure's defaults with its k, κ and μ.
pub fn shipped_params(s: &crate::material::Shipped) -> CureParams {
    CureParams { k_mpa: s.k_mpa, kappa: s.kappa, mu: s.mu, ..CureParams::default() }
}
