//! Load cases on cured specimens: uniaxial compression between rigid plates, uniaxial tension
//! with the end layers glued to grips, and a drop onto a rigid plate (paper §5.2, Figs 8–9).
//!
//! A case is a TOML table with `kind` and the parameters of that kind; omitted parameters take
//! the defaults below, and the resolved case (every parameter) goes into the recipe. The
//! specimen's material law is the one it was cured with (from its catalog row), restarted from
//! the stored state: positions, velocities, and every contact's κ and spring.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::Checkpointer;
use crate::cure::{CureParams, check};
use crate::dem::vec3::Vec3;
use crate::dem::{Tangential, VolumeLaw, Wall, World, WorldParams};
use crate::report::render::Mark;
use crate::spall3d::{Spall, SpallReport, SpallRun};
use crate::specimen::{State, fragments, rigid_fit};
use crate::store::canonical::RecipeValue;
use crate::{Error, Result};

/// Parameters of compression and tension. `None` takes the kind's default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axial {
    /// Nominal strain rate: plate (grip) speed over the initial length, 1/ms. Default: none —
    /// the speed is `platen_speed_mm_per_ms`, whatever the specimen's height.
    pub strain_rate_per_ms: Option<f64>,
    /// Platen (grip) speed, mm/ms, when no `strain_rate_per_ms` is given. Default 0.03 for
    /// compression, 0.0021 for tension: a nominal 1e-3 and 7e-5 per ms on a 30 mm specimen,
    /// and quasi-static at any height, because the number of wave transits to a given strain
    /// is (strain · h0 / speed) / (h0 / c) = strain · c / speed (see the README; reported as
    /// `transits_to_peak`).
    pub platen_speed_mm_per_ms: Option<f64>,
    /// Nominal strain over which the platens accelerate linearly from rest to full speed; a
    /// sudden start rings the specimen (its stress oscillates with the period of two axial
    /// transits, which on tall specimens can look like a peak). Default: 2 % of `max_strain`.
    pub start_strain: Option<f64>,
    /// Before loading, the specimen is brought to rest with the platens held: kinetic damping
    /// (every free velocity set to zero at each peak of the kinetic energy) for this many
    /// peaks. A cured specimen still rings from its stripping; on a tall one the ringing is as
    /// large as the early load. Default 20; 0 loads the cured state as it is.
    pub settle_peaks: Option<u32>,
    /// How the load is applied. `"lubricated"` (default): the particles within one D_max of
    /// each end move axially with the platens (grips) and freely sideways (bonded, lubricated
    /// platens; the white zone of the paper's Fig. 9). `"glued"`: they move rigidly with them
    /// (fully rough platens, which confine the ends). `"plates"` (compression only): rigid wall
    /// plates with Coulomb friction `mu_plate`; their contacts with the rough end faces seat
    /// gradually (the volume law's wall contact stiffens with the overlap), which gives a toe
    /// at the start of the curve.
    pub loading: Option<Loading>,
    /// Coulomb friction μ between the specimen and the compression plates (`loading =
    /// "plates"`). Default 0.
    pub mu_plate: Option<f64>,
    /// The run ends at this nominal strain. Default 0.06 (compression), 0.01 (tension).
    pub max_strain: Option<f64>,
    /// … or once, past the peak and with bonds breaking, the stress has fallen to this
    /// fraction of the peak. Default 0.7 (compression), 0.5 (tension).
    pub stop_fraction: Option<f64>,
}

/// How a compression load is applied (see [`Axial::loading`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loading {
    /// The end layers move with the platens.
    Glued,
    /// The end layers move axially with the platens and freely sideways.
    Lubricated,
    /// Rigid frictional wall plates.
    Plates,
}

/// Parameters of a drop. `None` takes the default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DropCase {
    /// Drop height of the specimen's base above the plate, mm. Default 100. The free fall is
    /// not simulated: the specimen starts just above the plate at the impact speed √(2 g h).
    pub height_mm: Option<f64>,
    /// Simulated time after the impact, ms. Default 10.
    pub after_ms: Option<f64>,
}

/// Parameters of cyclic loading. `None` takes the default.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cyclic {
    /// `"compression"` (default) or `"tension"`.
    pub direction: Option<Direction>,
    /// The strain amplitudes of the cycles, in order. Default [0.005, 0.01, 0.02, 0.03].
    pub amplitudes: Option<Vec<f64>>,
    /// Strain rate of loading and unloading, 1/ms. Default: the direction's monotonic default.
    pub strain_rate_per_ms: Option<f64>,
    /// `"lubricated"` (default) or `"glued"` platens (see [`Axial::loading`]).
    pub loading: Option<Loading>,
}

/// Parameters of a triaxial test: lateral walls servo-controlled to a confining stress, then
/// axial compression. `None` takes the default.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Triaxial {
    /// Confining stresses, one run each, MPa. Default [0.0, 0.05, 0.1].
    pub confining_mpa: Option<Vec<f64>>,
    /// Axial strain rate, 1/ms. Default 1e-3.
    pub strain_rate_per_ms: Option<f64>,
    /// Time to bring the confinement up before the axial loading, ms. Default 5.
    pub confine_ms: Option<f64>,
    /// Each run ends at this axial strain … Default 0.06.
    pub max_strain: Option<f64>,
    /// … or when, past the peak, the stress has fallen to this fraction of it. Default 0.8.
    pub stop_fraction: Option<f64>,
}

/// The direction of cyclic loading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Shortening.
    Compression,
    /// Elongation.
    Tension,
}

/// A load case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Case {
    /// Rigid plates at top and bottom, the top one displacement-controlled.
    Compression(Axial),
    /// The particles within one D_max of each end glued to grips, the top grip pulled.
    Tension(Axial),
    /// A fall onto a rigid plate.
    Drop(DropCase),
    /// Strain-controlled loading and unloading to a list of amplitudes.
    Cyclic(Cyclic),
    /// Servo-controlled lateral confinement, then axial compression (box sections).
    Triaxial(Triaxial),
    /// A velocity-ramped plate at one end of a free specimen (paper Fig. 4).
    Spall(Spall),
}

impl Case {
    /// Parses a case from TOML text (`source` names it in errors).
    pub fn parse(text: &str, source: &Path) -> Result<Self> {
        let case: Case = toml::from_str(text).map_err(|e| match e.span() {
            Some(_) => crate::files::toml_error(source, text, &e),
            // The tagged enum loses the position of a bad value: read the table again as the
            // kind's own parameter record, which keeps it.
            None => Self::locate(text, source).unwrap_or_else(|| crate::files::toml_error(source, text, &e)),
        })?;
        let case = case.resolved();
        case.validate()?;
        Ok(case)
    }

    /// The error of `text` read as its kind's parameter record, with the key that is wrong.
    fn locate(text: &str, source: &Path) -> Option<Error> {
        fn probe<T: serde::de::DeserializeOwned>(body: &str, source: &Path) -> Option<Error> {
            toml::from_str::<T>(body).err().map(|e| crate::files::toml_error(source, body, &e))
        }
        let mut table: toml::Table = toml::from_str(text).ok()?;
        let kind = table.remove("kind")?;
        let body = toml::to_string(&table).ok()?;
        let err = match kind.as_str()? {
            "compression" | "tension" => probe::<Axial>(&body, source),
            "drop" => probe::<DropCase>(&body, source),
            "cyclic" => probe::<Cyclic>(&body, source),
            "triaxial" => probe::<Triaxial>(&body, source),
            "spall" => probe::<Spall>(&body, source),
            _ => None,
        }?;
        // Point at the key's line in the original text.
        match err {
            Error::File { path, message, .. } => {
                let key = message.split(':').next().unwrap_or("").trim().to_string();
                let line = text
                    .lines()
                    .position(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == key))
                    .map_or(0, |i| i + 1);
                Some(Error::File { path, line, message })
            }
            other => Some(other),
        }
    }

    /// Reads a case file (at most 1 MiB).
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::files::read_text_at_most(path, "case", 1 << 20)?;
        Self::parse(&text, path)
    }

    /// The kind's name.
    pub fn kind(&self) -> &'static str {
        match self {
            Case::Compression(_) => "compression",
            Case::Tension(_) => "tension",
            Case::Drop(_) => "drop",
            Case::Cyclic(_) => "cyclic",
            Case::Triaxial(_) => "triaxial",
            Case::Spall(_) => "spall",
        }
    }

    /// The case with every default filled in.
    pub fn resolved(self) -> Self {
        let axial = |a: Axial, speed: f64, max_strain: f64, stop: f64| {
            let max_strain = a.max_strain.unwrap_or(max_strain);
            Axial {
                strain_rate_per_ms: a.strain_rate_per_ms,
                platen_speed_mm_per_ms: Some(a.platen_speed_mm_per_ms.unwrap_or(speed)),
                start_strain: Some(a.start_strain.unwrap_or(0.02 * max_strain)),
                settle_peaks: Some(a.settle_peaks.unwrap_or(20)),
                loading: Some(a.loading.unwrap_or(Loading::Lubricated)),
                mu_plate: Some(a.mu_plate.unwrap_or(0.0)),
                max_strain: Some(max_strain),
                stop_fraction: Some(a.stop_fraction.unwrap_or(stop)),
            }
        };
        match self {
            Case::Compression(a) => Case::Compression(axial(a, 0.03, 0.06, 0.7)),
            Case::Tension(a) => Case::Tension(axial(a, 0.0021, 0.01, 0.5)),
            Case::Drop(d) => Case::Drop(DropCase {
                height_mm: Some(d.height_mm.unwrap_or(100.0)),
                after_ms: Some(d.after_ms.unwrap_or(10.0)),
            }),
            Case::Cyclic(c) => {
                let direction = c.direction.unwrap_or(Direction::Compression);
                let rate = if direction == Direction::Compression { 1e-3 } else { 7e-5 };
                Case::Cyclic(Cyclic {
                    direction: Some(direction),
                    amplitudes: Some(c.amplitudes.unwrap_or_else(|| vec![0.005, 0.01, 0.02, 0.03])),
                    strain_rate_per_ms: Some(c.strain_rate_per_ms.unwrap_or(rate)),
                    loading: Some(c.loading.unwrap_or(Loading::Lubricated)),
                })
            }
            Case::Spall(c) => Case::Spall(c.resolved()),
            Case::Triaxial(t) => Case::Triaxial(Triaxial {
                confining_mpa: Some(t.confining_mpa.unwrap_or_else(|| vec![0.0, 0.05, 0.1])),
                strain_rate_per_ms: Some(t.strain_rate_per_ms.unwrap_or(1e-3)),
                confine_ms: Some(t.confine_ms.unwrap_or(5.0)),
                max_strain: Some(t.max_strain.unwrap_or(0.06)),
                stop_fraction: Some(t.stop_fraction.unwrap_or(0.8)),
            }),
        }
    }

    /// Checks a resolved case.
    pub fn validate(&self) -> Result<()> {
        let get = |v: Option<f64>| v.unwrap_or(f64::NAN);
        match self {
            Case::Compression(a) | Case::Tension(a) => {
                if matches!(self, Case::Tension(_)) && a.loading == Some(Loading::Plates) {
                    return Err(Error::invalid("loading", "plates", "glued or lubricated grips in tension"));
                }
                if let Some(rate) = a.strain_rate_per_ms {
                    check("strain_rate_per_ms", rate, "1/ms", true)?;
                }
                check("platen_speed_mm_per_ms", get(a.platen_speed_mm_per_ms), "mm/ms", true)?;
                check("mu_plate", get(a.mu_plate), "", false)?;
                check_end(get(a.max_strain), get(a.stop_fraction))?;
                let start = get(a.start_strain);
                if !(start >= 0.0 && start < get(a.max_strain)) {
                    return Err(Error::invalid("start_strain", start, "a strain ≥ 0 below max_strain"));
                }
            }
            Case::Drop(d) => {
                check("height_mm", get(d.height_mm), "mm", true)?;
                check("after_ms", get(d.after_ms), "ms", true)?;
            }
            Case::Cyclic(c) => {
                check("strain_rate_per_ms", get(c.strain_rate_per_ms), "1/ms", true)?;
                if c.loading == Some(Loading::Plates) {
                    return Err(Error::invalid(
                        "loading",
                        "plates",
                        "glued or lubricated platens in cyclic loading",
                    ));
                }
                let amps = c.amplitudes.as_deref().unwrap_or(&[]);
                if amps.is_empty() {
                    return Err(Error::invalid("amplitudes", "[]", "at least one strain amplitude"));
                }
                for (k, &a) in amps.iter().enumerate() {
                    if !(a > 0.0 && a <= 0.5) {
                        return Err(Error::invalid_at("amplitudes", k, a, "a strain in (0, 0.5]"));
                    }
                }
            }
            Case::Spall(c) => c.validate()?,
            Case::Triaxial(t) => {
                check("strain_rate_per_ms", get(t.strain_rate_per_ms), "1/ms", true)?;
                check("confine_ms", get(t.confine_ms), "ms", true)?;
                check_end(get(t.max_strain), get(t.stop_fraction))?;
                let conf = t.confining_mpa.as_deref().unwrap_or(&[]);
                if conf.is_empty() {
                    return Err(Error::invalid("confining_mpa", "[]", "at least one confining stress"));
                }
                for (k, &c) in conf.iter().enumerate() {
                    check(&format!("confining_mpa[{k}]"), c, "MPa", false)?;
                }
            }
        }
        Ok(())
    }

    /// The resolved parameters as (name, value) pairs in a fixed order, for recipes.
    pub fn fields(&self) -> Vec<(&'static str, RecipeValue)> {
        let f = |v: Option<f64>| RecipeValue::F64(v.unwrap_or(f64::NAN));
        let loading = |l: Option<Loading>| {
            RecipeValue::F64(match l {
                Some(Loading::Glued) | None => 0.0,
                Some(Loading::Lubricated) => 1.0,
                Some(Loading::Plates) => 2.0,
            })
        };
        match self {
            Case::Compression(a) | Case::Tension(a) => vec![
                ("strain_rate_per_ms", f(a.strain_rate_per_ms)),
                ("platen_speed_mm_per_ms", f(a.platen_speed_mm_per_ms)),
                ("start_strain", f(a.start_strain)),
                ("settle_peaks", RecipeValue::U64(a.settle_peaks.unwrap_or(20).into())),
                ("loading", loading(a.loading)),
                ("mu_plate", f(a.mu_plate)),
                ("max_strain", f(a.max_strain)),
                ("stop_fraction", f(a.stop_fraction)),
            ],
            Case::Drop(d) => vec![("height_mm", f(d.height_mm)), ("after_ms", f(d.after_ms))],
            Case::Cyclic(c) => vec![
                ("tension", RecipeValue::U64((c.direction == Some(Direction::Tension)).into())),
                ("amplitudes", RecipeValue::F64s(c.amplitudes.clone().unwrap_or_default())),
                ("strain_rate_per_ms", f(c.strain_rate_per_ms)),
                ("loading", loading(c.loading)),
            ],
            Case::Spall(c) => vec![
                ("ramp_ms", f(c.ramp_ms)),
                ("v_mm_per_ms", f(c.v_mm_per_ms)),
                ("release", RecipeValue::U64(c.release.unwrap_or(true).into())),
                ("t_end_ms", f(c.t_end_ms)),
                ("gauges_mm", RecipeValue::F64s(c.gauges_mm.clone().unwrap_or_default())),
                ("min_fragment_particles", RecipeValue::U64(c.min_fragment_particles.unwrap_or(10).into())),
                ("striker_mass_g", f(c.striker_mass_g)),
            ],
            Case::Triaxial(t) => vec![
                ("confining_mpa", RecipeValue::F64s(t.confining_mpa.clone().unwrap_or_default())),
                ("strain_rate_per_ms", f(t.strain_rate_per_ms)),
                ("confine_ms", f(t.confine_ms)),
                ("max_strain", f(t.max_strain)),
                ("stop_fraction", f(t.stop_fraction)),
            ],
        }
    }
}

/// Checks the end of a monotonic run: a strain in (0, 0.5] and a stop fraction in (0, 1).
fn check_end(max_strain: f64, stop_fraction: f64) -> Result<()> {
    if !(max_strain > 0.0 && max_strain <= 0.5) {
        return Err(Error::invalid("max_strain", max_strain, "a strain in (0, 0.5]"));
    }
    if !(stop_fraction > 0.0 && stop_fraction < 1.0) {
        return Err(Error::invalid("stop_fraction", stop_fraction, "a fraction in (0, 1)"));
    }
    Ok(())
}

/// One sample of a load history.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sample {
    /// Time since the start of loading, ms.
    pub t_ms: f64,
    /// Nominal axial strain Δh/h0 (compression: shortening; tension: elongation); drop: 0.
    pub strain: f64,
    /// Nominal axial stress, plate force over the initial area, MPa (compression: compressive,
    /// tension: tensile, positive); drop: the plate force over the area.
    pub stress_mpa: f64,
    /// Lateral strain of the middle third (mean distance from the axis), positive outwards.
    pub lateral_strain: f64,
    /// Bonds broken since the start of loading.
    pub broken: u64,
    /// The cycle (cyclic) or the run (triaxial) the sample belongs to; 0 otherwise.
    pub stage: u32,
}

/// One cycle of a cyclic case or one run of a triaxial case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Its index.
    pub stage: u32,
    /// Cyclic: the strain amplitude.
    pub amplitude: f64,
    /// Triaxial: the confining stress, MPa.
    pub confining_mpa: f64,
    /// The largest axial stress of the stage, MPa.
    pub peak_stress_mpa: f64,
    /// The strain there.
    pub strain_at_peak: f64,
    /// Cyclic: the modulus of the first 30 % of the unloading, MPa; triaxial: the loading
    /// modulus below 30 % of the peak.
    pub unloading_modulus_mpa: f64,
    /// Cyclic: that modulus over the first cycle's (stiffness degradation).
    pub stiffness_ratio: f64,
    /// Cyclic: the strain left when the stress is gone after unloading.
    pub residual_strain: f64,
    /// Bonds broken since the start, at the end of the stage.
    pub broken: u64,
}

/// The report of a load case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadReport {
    /// The case's kind.
    pub kind: String,
    /// Particles.
    pub count: usize,
    /// Initial length (height), mm.
    pub h0_mm: f64,
    /// Initial cross-section area, mm².
    pub area_mm2: f64,
    /// Peak stress, MPa (axial cases).
    pub peak_stress_mpa: f64,
    /// Strain at the peak.
    pub strain_at_peak: f64,
    /// Young's modulus from a linear fit of stress against strain below 30 % of the peak, MPa.
    pub e_mpa: f64,
    /// R² of that fit.
    pub r2_linear: f64,
    /// Lateral over axial strain in the elastic range, at 30 % of the peak (a Poisson ratio:
    /// positive when the section widens in compression or narrows in tension).
    pub strain_ratio: f64,
    /// Bonds at the start of loading.
    pub bonds_before: usize,
    /// Bonds broken during loading.
    pub broken: u64,
    /// Bonds broken up to the peak.
    pub broken_at_peak: u64,
    /// Effective density mass/(A h0), g/mm³.
    pub rho_eff_g_per_mm3: f64,
    /// Wave speed √(E/ρ_eff), mm/ms (= m/s).
    pub wave_speed_mm_per_ms: f64,
    /// Time to the peak over the wave transit time h0/c (quasi-static if ≥ 100).
    pub transits_to_peak: f64,
    /// Drop: the largest fragment's share of the mass.
    pub largest_fragment_mass_share: f64,
    /// Drop: the number of fragments (connected components of intact bonds) with ≥ 2 particles.
    pub fragments: usize,
    /// Drop: the largest displacement in the largest fragment left after its best rigid-body
    /// motion, mm.
    pub max_deformation_mm: f64,
    /// Drop: whether that is below 1 % of d_min.
    pub keeps_shape: bool,
    /// Cyclic: the residual strain after the last cycle.
    pub residual_strain: f64,
    /// Cyclic: one entry per cycle; triaxial: one per confining stress (peak stress against
    /// confinement).
    pub stages: Vec<StageReport>,
    /// Spall: gauges, wave speed, fragments and cracks.
    pub spall: Option<SpallReport>,
    /// Why the run ended.
    pub ended_by: String,
    /// Simulated time, ms.
    pub t_end_ms: f64,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Steps.
    pub steps: u64,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// The outputs of a load case.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The report.
    pub report: LoadReport,
    /// The history.
    pub series: Vec<Sample>,
    /// Bonds that broke during loading (ids i < j).
    pub broken_pairs: Vec<(u32, u32)>,
    /// The final positions, mm.
    pub x_mm: Vec<Vec3>,
    /// Each particle's mark for the crack picture.
    pub marks: Vec<Mark>,
    /// The spall histories (gauges, stress profile, fragments), for a spall case.
    pub spall: Option<SpallRun>,
    /// The step of the checkpoint the run resumed from, if it did (set by the runner).
    pub resumed_at_step: Option<u64>,
}

/// Progress of a load case.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Done, 0–1 (of the longest the run may take).
    pub fraction: f64,
    /// The last sample.
    pub sample: Sample,
    /// The peak stress so far, MPa.
    pub peak_mpa: f64,
}

/// Least-squares line y = a + b x through at least `min` points: (b, R²); NaN with fewer.
pub(crate) fn fit_line(points: &[(f64, f64)], min: usize) -> (f64, f64) {
    let n = points.len() as f64;
    if points.len() < min.max(2) {
        return (f64::NAN, f64::NAN);
    }
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        sxx += (p.0 - mx) * (p.0 - mx);
        sxy += (p.0 - mx) * (p.1 - my);
        syy += (p.1 - my) * (p.1 - my);
    }
    let b = sxy / sxx;
    (b, if syy > 0.0 { sxy * sxy / (sxx * syy) } else { 1.0 })
}

fn world_of(state: &State, cure: &CureParams) -> Result<World<VolumeLaw>> {
    let d_min = state.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let params = WorldParams {
        dt_ms: cure.dt_ms(&state.d_mm, &state.m_g),
        gravity: [0.0, 0.0, -cure.gravity_mm_per_ms2],
        skin_mm: cure.skin_dmin * d_min,
        kappa_new: 0.0,
    };
    let mut world = World::new(state.bodies(), &[], cure.law(), cure.tangential(), params)?;
    world.restore_contacts(&state.contacts)?;
    if !cure.rotations {
        world.freeze_rotations();
    }
    Ok(world)
}

/// Runs `case` (resolved) on the cured `state` (cured with `cure`, cross-section `area_mm2`).
pub fn run(
    state: &State,
    cure: &CureParams,
    area_mm2: f64,
    case: &Case,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Loaded> {
    run_with(state, cure, area_mm2, case, progress, &mut Checkpointer::none())
}

/// [`run`], writing checkpoints through `ckpt` and resuming from its last one (every kind).
pub fn run_with(
    state: &State,
    cure: &CureParams,
    area_mm2: f64,
    case: &Case,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    case.validate()?;
    check("area", area_mm2, "mm²", true)?;
    if state.bonds().is_empty() {
        return Err(Error::invalid("specimen", "no bonds", "a cured specimen (one with bonds)"));
    }
    match case {
        Case::Compression(a) => axial(state, cure, area_mm2, a, true, progress, ckpt),
        Case::Tension(a) => axial(state, cure, area_mm2, a, false, progress, ckpt),
        Case::Drop(d) => drop(state, cure, area_mm2, d, progress, ckpt),
        Case::Cyclic(c) => cyclic(state, cure, area_mm2, c, progress, ckpt),
        Case::Triaxial(t) => triaxial(state, cure, area_mm2, t, progress, ckpt),
        Case::Spall(c) => spall(state, cure, area_mm2, c, progress, ckpt),
    }
}

fn spall(
    state: &State,
    cure: &CureParams,
    area: f64,
    c: &Spall,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    let start = Instant::now();
    let run = crate::spall3d::run(
        state,
        cure,
        area,
        c,
        world_of,
        &mut |f, broken| {
            progress(&Progress {
                fraction: f,
                sample: Sample { broken, ..Default::default() },
                peak_mpa: 0.0,
            })
        },
        ckpt,
    )?;
    let series: Vec<Sample> = run
        .t_ms
        .iter()
        .zip(&run.gauge_mpa)
        .zip(&run.broken)
        .map(|((t, g), b)| Sample { t_ms: *t, stress_mpa: g[0], broken: *b, ..Default::default() })
        .collect();
    let r = &run.report;
    let h0 = run.length_mm;
    let mass: f64 = state.m_g.iter().sum();
    let report = LoadReport {
        broken: run.broken.last().copied().unwrap_or(0),
        rho_eff_g_per_mm3: mass / (area * h0),
        wave_speed_mm_per_ms: r.wave_speed_mm_per_ms,
        fragments: r.fragments.len(),
        largest_fragment_mass_share: r.fragments.first().map_or(0.0, |f| f.mass_g / mass),
        spall: Some(r.clone()),
        ended_by: "t_end_ms".into(),
        t_end_ms: run.t_ms.last().copied().unwrap_or(0.0),
        steps: run.steps,
        wall_s: start.elapsed().as_secs_f64(),
        ..empty_report("spall", state.len(), h0, area, state.bonds().len(), run.dt_ms)
    };
    Ok(Loaded {
        report,
        series,
        broken_pairs: run.broken_pairs.clone(),
        x_mm: run.x_mm.clone(),
        marks: run.marks.clone(),
        spall: Some(run),
        resumed_at_step: None,
    })
}

/// Bonds at the start that are not intact at the end, and the particles they touch.
pub(crate) fn broken_between(before: &[(u32, u32)], world: &World<VolumeLaw>) -> Vec<(u32, u32)> {
    // Contact states come sorted by ids.
    let after: Vec<(u32, u32)> =
        world.contact_states().iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j)).collect();
    before.iter().copied().filter(|b| after.binary_search(b).is_err()).collect()
}

pub(crate) fn marks(n: usize, broken: &[(u32, u32)], loaded: &[bool]) -> Vec<Mark> {
    let mut m = vec![Mark::Intact; n];
    for &(i, j) in broken {
        m[i as usize] = Mark::Cracked;
        m[j as usize] = Mark::Cracked;
    }
    for (k, &l) in loaded.iter().enumerate() {
        if l {
            m[k] = Mark::Loaded;
        }
    }
    m
}

fn empty_report(kind: &str, n: usize, h0: f64, area: f64, bonds: usize, dt: f64) -> LoadReport {
    LoadReport {
        kind: kind.to_string(),
        count: n,
        h0_mm: h0,
        area_mm2: area,
        peak_stress_mpa: 0.0,
        strain_at_peak: 0.0,
        e_mpa: f64::NAN,
        r2_linear: f64::NAN,
        strain_ratio: f64::NAN,
        bonds_before: bonds,
        broken: 0,
        broken_at_peak: 0,
        rho_eff_g_per_mm3: 0.0,
        wave_speed_mm_per_ms: f64::NAN,
        transits_to_peak: f64::NAN,
        largest_fragment_mass_share: f64::NAN,
        fragments: 0,
        max_deformation_mm: f64::NAN,
        keeps_shape: false,
        residual_strain: f64::NAN,
        stages: Vec::new(),
        spall: None,
        ended_by: String::new(),
        t_end_ms: 0.0,
        dt_ms: dt,
        steps: 0,
        wall_s: 0.0,
    }
}

/// A specimen between platens (or grips): the world, the load zones and the measurements.
#[derive(Serialize, Deserialize)]
struct Rig {
    world: World<VolumeLaw>,
    compression: bool,
    plates: bool,
    lubricated: bool,
    low: Vec<bool>,
    high: Vec<bool>,
    h0: f64,
    area: f64,
    /// Platen displacement in the loading direction, mm, and its speed, mm/ms.
    disp: f64,
    speed: f64,
    t: f64,
    mid: Vec<usize>,
    axis: (f64, f64),
    r0: f64,
    stage: u32,
}

impl Rig {
    fn new(
        state: &State,
        cure: &CureParams,
        area: f64,
        loading: Loading,
        compression: bool,
        a: &Axial,
    ) -> Result<Self> {
        let d_max = state.d_mm.iter().copied().fold(0.0, f64::max);
        let top =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0).fold(f64::NEG_INFINITY, f64::max);
        let bottom =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0).fold(f64::INFINITY, f64::min);
        let h0 = top - bottom;
        let mut world = world_of(state, cure)?;
        // The load-application zones: one D_max at each end.
        let low: Vec<bool> =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0 < bottom + d_max).collect();
        let high: Vec<bool> =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0 > top - d_max).collect();
        let plates = compression && loading == Loading::Plates;
        if plates {
            world.set_walls(&[
                Wall::plane([0.0, 0.0, bottom], [0.0, 0.0, 1.0]),
                Wall::plane([0.0, 0.0, top], [0.0, 0.0, -1.0]),
            ])?;
            let mu = a.mu_plate.unwrap_or(0.0);
            world.set_wall_tangential(Tangential {
                mu,
                kt_n_per_mm: if mu > 0.0 { cure.kt_n_per_mm } else { 0.0 },
                gamma_t_per_ms: cure.gamma_t_per_ms,
                ..Default::default()
            })?;
        } else {
            world.set_walls(&[])?;
        }
        // Lateral strain: the middle third's mean distance from the initial axis.
        let mass: f64 = state.m_g.iter().sum();
        let axis = state
            .x_mm
            .iter()
            .zip(&state.m_g)
            .fold((0.0, 0.0), |(a, b), (x, m)| (a + x[0] * m / mass, b + x[1] * m / mass));
        let mid: Vec<usize> = (0..state.len())
            .filter(|&k| {
                (state.x_mm[k][2] - bottom - h0 / 3.0) * (state.x_mm[k][2] - bottom - 2.0 * h0 / 3.0) < 0.0
            })
            .collect();
        let mut rig = Self {
            world,
            compression,
            plates,
            lubricated: loading == Loading::Lubricated,
            low,
            high,
            h0,
            area,
            disp: 0.0,
            speed: 0.0,
            t: 0.0,
            mid,
            axis,
            r0: 0.0,
            stage: 0,
        };
        rig.r0 = rig.radius(&state.x_mm);
        rig.set_speed(0.0)?;
        Ok(rig)
    }

    /// Kinetic damping with the platens held: steps until the kinetic energy has peaked
    /// `peaks` times (at most `max_steps`), stopping every free particle at each peak. The
    /// load's clock and displacement do not run.
    fn settle(&mut self, peaks: u32, max_steps: u64) -> Result<()> {
        let (mut prev, mut rising, mut seen) = (self.world.kinetic_energy(), false, 0);
        for _ in 0..max_steps {
            if seen >= peaks {
                break;
            }
            self.world.step()?;
            let ke = self.world.kinetic_energy();
            if rising && ke < prev {
                self.world.stop_free_particles();
                seen += 1;
                (prev, rising) = (0.0, false);
            } else {
                (prev, rising) = (ke, ke > prev);
            }
        }
        Ok(())
    }

    fn radius(&self, x: &[Vec3]) -> f64 {
        let (cx, cy) = self.axis;
        self.mid.iter().map(|&k| libm::hypot(x[k][0] - cx, x[k][1] - cy)).sum::<f64>()
            / self.mid.len().max(1) as f64
    }

    /// Sets the platen speed in the loading direction (negative: unloading), mm/ms.
    fn set_speed(&mut self, speed: f64) -> Result<()> {
        self.speed = speed;
        let v = if self.compression { -speed } else { speed };
        if self.plates {
            self.world.set_wall_velocity(1, [0.0, 0.0, v])?;
        } else if self.lubricated {
            self.world.drive_axial(&self.low, 0.0);
            self.world.drive_axial(&self.high, v);
        } else {
            self.world.drive(&self.low, [0.0; 3]);
            self.world.drive(&self.high, [0.0, 0.0, v]);
        }
        Ok(())
    }

    fn step(&mut self) -> Result<()> {
        self.world.step()?;
        let dt = self.world.params.dt_ms;
        self.t += dt;
        self.disp += self.speed * dt;
        Ok(())
    }

    fn dt(&self) -> f64 {
        self.world.params.dt_ms
    }

    /// The axial stress in the loading direction, MPa.
    fn stress(&self) -> f64 {
        match (self.plates, self.compression) {
            (true, _) => self.world.wall_forces()[1][2] / self.area,
            (false, true) => self.world.force_on(&self.high)[2] / self.area,
            (false, false) => -self.world.force_on(&self.high)[2] / self.area,
        }
    }

    fn sample(&self) -> Sample {
        let lateral = if self.mid.is_empty() {
            0.0
        } else {
            let x: Vec<Vec3> = self.world.bodies().iter().map(|b| b.x).collect();
            self.radius(&x) / self.r0 - 1.0
        };
        Sample {
            t_ms: self.t,
            strain: self.disp / self.h0,
            stress_mpa: self.stress(),
            lateral_strain: lateral,
            broken: self.world.diagnostics().broken,
            stage: self.stage,
        }
    }

    fn sample_if(&self, yes: bool) -> Option<Sample> {
        yes.then(|| self.sample())
    }

    fn loaded(&self) -> Vec<bool> {
        self.low.iter().zip(&self.high).map(|(a, b)| *a || *b).collect()
    }
}

/// Peak, modulus (below 30 % of the peak) and the strain ratio of a monotonic branch.
struct Branch {
    peak_k: usize,
    e: f64,
    r2: f64,
    ratio: f64,
}

fn branch(series: &[Sample], compression: bool) -> Branch {
    let peak_k = series
        .iter()
        .enumerate()
        .fold(0, |best, (k, s)| if s.stress_mpa > series[best].stress_mpa { k } else { best });
    let peak = series[peak_k].stress_mpa;
    let pre = &series[..=peak_k];
    let elastic: Vec<(f64, f64)> = pre
        .iter()
        .filter(|s| s.stress_mpa <= 0.3 * peak)
        .map(|s| (s.strain - series[0].strain, s.stress_mpa))
        .collect();
    let (e, r2) = fit_line(&elastic, 3);
    let at = pre.iter().rev().find(|s| s.stress_mpa <= 0.3 * peak).copied().unwrap_or(series[peak_k]);
    let de = at.strain - series[0].strain;
    // Positive when the section widens in compression or narrows in tension.
    let sign = if compression { 1.0 } else { -1.0 };
    let ratio = if de > 0.0 { sign * (at.lateral_strain - series[0].lateral_strain) / de } else { f64::NAN };
    Branch { peak_k, e, r2, ratio }
}

/// A monotonic branch in progress: `rig` loaded at constant speed until the strain reaches
/// `max_strain` or, past the peak and with bonds breaking, the stress falls to `stop` × peak.
#[derive(Serialize, Deserialize)]
struct Monotonic {
    peak: f64,
    peak_k: usize,
    step: u64,
    /// Full speed, mm/ms, reached after `ramp_steps` of linear acceleration.
    speed: f64,
    ramp_steps: u64,
    /// The platen displacement (from the rig's start) that ends the branch, mm.
    max_disp: f64,
    stop: f64,
    every: u64,
}

impl Monotonic {
    /// Starts the branch: the platens accelerate from rest to `speed` (mm/ms) over the nominal
    /// strain `start_strain`, then load until `max_strain`; the first sample goes into
    /// `series`.
    fn start(
        rig: &mut Rig,
        speed: f64,
        start_strain: f64,
        max_strain: f64,
        stop: f64,
        series: &mut Vec<Sample>,
        every: u64,
    ) -> Result<Self> {
        // Over a linear ramp of n steps the platen travels speed · dt · (n + 1) / 2.
        let ramp_steps = (2.0 * start_strain * rig.h0 / (speed * rig.dt())).round() as u64;
        rig.set_speed(if ramp_steps == 0 { speed } else { 0.0 })?;
        let peak_k = series.len();
        series.push(rig.sample());
        let max_disp = max_strain * rig.h0;
        Ok(Self { peak: 0.0, peak_k, step: 0, speed, ramp_steps, max_disp, stop, every })
    }

    /// One step (then `servo`); `Some(why)` once the branch has ended.
    fn advance(
        &mut self,
        rig: &mut Rig,
        series: &mut Vec<Sample>,
        progress: &mut dyn FnMut(&Progress),
        servo: &mut dyn FnMut(&mut Rig) -> Result<()>,
    ) -> Result<Option<&'static str>> {
        if rig.disp >= self.max_disp {
            return Ok(Some("max_strain"));
        }
        if self.step < self.ramp_steps {
            rig.set_speed(self.speed * (self.step + 1) as f64 / self.ramp_steps as f64)?;
        }
        rig.step()?;
        servo(rig)?;
        self.step += 1;
        let (step, every) = (self.step, self.every);
        let last = rig.disp >= self.max_disp;
        if !step.is_multiple_of(every) && !last {
            return Ok(None);
        }
        let s = rig.sample();
        series.push(s);
        if s.stress_mpa > self.peak {
            self.peak = s.stress_mpa;
            self.peak_k = series.len() - 1;
        }
        if step.is_multiple_of(every * 20) {
            let fraction = rig.disp / self.max_disp;
            progress(&Progress { fraction, sample: s, peak_mpa: self.peak });
        }
        // Softening: past the peak, bonds breaking, and the stress down to the stop fraction.
        if self.peak > 0.0
            && series.len() - 1 > self.peak_k
            && s.broken > series[self.peak_k].broken
            && s.stress_mpa <= self.stop * self.peak
        {
            return Ok(Some("stop_fraction"));
        }
        Ok(if last { Some("max_strain") } else { None })
    }
}

fn axial(
    state: &State,
    cure: &CureParams,
    area: f64,
    a: &Axial,
    compression: bool,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    let start = Instant::now();
    let max_strain = a.max_strain.unwrap_or(f64::NAN);
    /// The whole state at the top of a step, as checkpoints keep it.
    type Axing = (Rig, Vec<Sample>, Monotonic);
    let (mut rig, mut series, mut branch) = match ckpt.resume::<Axing>() {
        Some(saved) => saved,
        None => {
            let mut rig =
                Rig::new(state, cure, area, a.loading.unwrap_or(Loading::Lubricated), compression, a)?;
            rig.settle(a.settle_peaks.unwrap_or(0), 200_000)?;
            let speed = match a.strain_rate_per_ms {
                Some(rate) => rate * rig.h0,
                None => a.platen_speed_mm_per_ms.unwrap_or(f64::NAN),
            };
            let every = ((max_strain * rig.h0 / speed / rig.dt()) as u64 / 2000).max(1);
            let mut series = Vec::new();
            let stop = a.stop_fraction.unwrap_or(f64::NAN);
            let start_strain = a.start_strain.unwrap_or(0.0);
            let branch =
                Monotonic::start(&mut rig, speed, start_strain, max_strain, stop, &mut series, every)?;
            (rig, series, branch)
        }
    };
    let ended_by = loop {
        if ckpt.due(branch.step) {
            ckpt.save(branch.step, &(&rig, &series, &branch))?;
        }
        if let Some(why) = branch.advance(&mut rig, &mut series, progress, &mut |_| Ok(()))? {
            break why;
        }
    };
    let kind = if compression { "compression" } else { "tension" };
    finish_axial(state, rig, series, kind, ended_by, start, Vec::new())
}

/// The report and outputs of an axial run.
fn finish_axial(
    state: &State,
    rig: Rig,
    series: Vec<Sample>,
    kind: &str,
    ended_by: &str,
    start: Instant,
    stages: Vec<StageReport>,
) -> Result<Loaded> {
    let b = branch(&series, rig.compression);
    let at_peak = series[b.peak_k];
    let mass: f64 = state.m_g.iter().sum();
    let rho = mass / (rig.area * rig.h0);
    let c = (b.e / rho).sqrt();
    let broken_pairs = broken_between(&state.bonds(), &rig.world);
    let last = *series.last().unwrap_or(&at_peak);
    let n = state.len();
    let report = LoadReport {
        peak_stress_mpa: at_peak.stress_mpa,
        strain_at_peak: at_peak.strain,
        e_mpa: b.e,
        r2_linear: b.r2,
        strain_ratio: b.ratio,
        broken: rig.world.diagnostics().broken,
        broken_at_peak: at_peak.broken,
        rho_eff_g_per_mm3: rho,
        wave_speed_mm_per_ms: c,
        transits_to_peak: at_peak.t_ms * c / rig.h0,
        ended_by: ended_by.to_string(),
        t_end_ms: last.t_ms,
        steps: rig.world.diagnostics().steps,
        wall_s: start.elapsed().as_secs_f64(),
        stages,
        ..empty_report(kind, n, rig.h0, rig.area, state.bonds().len(), rig.dt())
    };
    let x_mm = rig.world.bodies().iter().map(|b| b.x).collect();
    Ok(Loaded {
        report,
        series,
        marks: marks(n, &broken_pairs, &rig.loaded()),
        broken_pairs,
        x_mm,
        spall: None,
        resumed_at_step: None,
    })
}

/// A cyclic case in progress, as checkpoints keep it.
#[derive(Serialize, Deserialize)]
struct Cycling {
    rig: Rig,
    series: Vec<Sample>,
    stages: Vec<StageReport>,
    first_modulus: f64,
    /// The cycle, and whether it has started and is unloading.
    k: usize,
    started: bool,
    unloading: bool,
    /// Steps into the cycle.
    step: u64,
    /// The sample at the turning point, and its index.
    top: Sample,
    turn: usize,
}

fn cyclic(
    state: &State,
    cure: &CureParams,
    area: f64,
    c: &Cyclic,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    let start = Instant::now();
    let compression = c.direction != Some(Direction::Tension);
    let rate = c.strain_rate_per_ms.unwrap_or(f64::NAN);
    let amps = c.amplitudes.clone().unwrap_or_default();
    let total: f64 = amps.iter().sum::<f64>() * 2.0;
    let mut cy = match ckpt.resume::<Cycling>() {
        Some(saved) => saved,
        None => {
            let axial = Axial::default();
            let rig =
                Rig::new(state, cure, area, c.loading.unwrap_or(Loading::Lubricated), compression, &axial)?;
            let series = vec![rig.sample()];
            Cycling {
                rig,
                series,
                stages: Vec::new(),
                first_modulus: f64::NAN,
                k: 0,
                started: false,
                unloading: false,
                step: 0,
                top: Sample::default(),
                turn: 0,
            }
        }
    };
    let speed = rate * cy.rig.h0;
    let every = ((total / rate / cy.rig.dt()) as u64 / 4000).max(1);
    while cy.k < amps.len() {
        let global = cy.rig.world.diagnostics().steps;
        if ckpt.due(global) {
            ckpt.save(global, &cy)?;
        }
        let (k, amp) = (cy.k, amps[cy.k]);
        let rig = &mut cy.rig;
        if !cy.started {
            // Load to the amplitude.
            rig.stage = k as u32;
            rig.set_speed(speed)?;
            (cy.started, cy.unloading, cy.step) = (true, false, 0);
            continue;
        }
        if !cy.unloading {
            if rig.disp < amp * rig.h0 {
                rig.step()?;
                cy.step += 1;
                if cy.step.is_multiple_of(every) {
                    let s = rig.sample();
                    cy.series.push(s);
                    if cy.step.is_multiple_of(every * 20) {
                        let f = (cy.series.len() as f64 * every as f64 * rig.dt() * rate / total).min(1.0);
                        progress(&Progress { fraction: f, sample: s, peak_mpa: s.stress_mpa });
                    }
                }
                continue;
            }
            cy.top = rig.sample();
            cy.series.push(cy.top);
            cy.turn = cy.series.len() - 1;
            // Unload until the stress is gone (or the strain is back to zero).
            rig.set_speed(-speed)?;
            cy.unloading = true;
            continue;
        }
        rig.step()?;
        cy.step += 1;
        if let Some(s) = rig.sample_if(cy.step.is_multiple_of(every)) {
            cy.series.push(s);
        }
        if !(rig.stress() <= 0.0 || rig.disp <= 0.0) {
            continue;
        }
        cy.series.push(rig.sample());
        let residual = rig.disp / rig.h0;
        let (series, turn, top) = (&cy.series, cy.turn, cy.top);
        // The unloading modulus: a line through the first 30 % of the stress drop.
        let pts: Vec<(f64, f64)> = series[turn..]
            .iter()
            .take_while(|s| s.stress_mpa >= 0.7 * top.stress_mpa)
            .map(|s| (s.strain, s.stress_mpa))
            .collect();
        let (modulus, _) = fit_line(&pts, 3);
        if k == 0 {
            cy.first_modulus = modulus;
        }
        cy.stages.push(StageReport {
            stage: k as u32,
            amplitude: amp,
            confining_mpa: f64::NAN,
            // The largest stress of this cycle's loading branch (which ends at `turn`).
            peak_stress_mpa: series[..=turn]
                .iter()
                .rev()
                .take_while(|s| s.stage == k as u32)
                .map(|s| s.stress_mpa)
                .fold(f64::NEG_INFINITY, f64::max),
            strain_at_peak: amp,
            unloading_modulus_mpa: modulus,
            stiffness_ratio: modulus / cy.first_modulus,
            residual_strain: residual,
            broken: rig.world.diagnostics().broken,
        });
        (cy.k, cy.started) = (k + 1, false);
    }
    let mut out = finish_axial(state, cy.rig, cy.series, "cyclic", "amplitudes", start, cy.stages)?;
    out.report.residual_strain = out.report.stages.last().map_or(f64::NAN, |s| s.residual_strain);
    Ok(out)
}

/// A triaxial case in progress, as checkpoints keep it.
#[derive(Serialize, Deserialize)]
struct Triaxing {
    /// The run (one per confining stress), its rig once built, confinement steps left and the
    /// axial branch once started.
    k: usize,
    rig: Option<Rig>,
    confine_left: u64,
    branch: Option<Monotonic>,
    /// The run's first sample.
    first: usize,
    series: Vec<Sample>,
    stages: Vec<StageReport>,
    ended: String,
    /// Steps over all runs.
    steps: u64,
}

/// The lateral servo of a triaxial run: each of the four walls moves along its normal at up to
/// `v_max`, in proportion to the error of its pressure against `sigma3`.
fn triaxial_servo(
    rig: &mut Rig,
    sigma3: f64,
    v_max: f64,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Result<()> {
    if sigma3 <= 0.0 {
        return Ok(());
    }
    let h = rig.h0 - rig.disp;
    for w in 0..4 {
        let n = match rig.world.faces()[w] {
            crate::dem::Face::Plane(p) => p.normal,
            _ => continue,
        };
        let width = if w < 2 { y1 - y0 } else { x1 - x0 };
        let f = rig.world.wall_forces()[w];
        let pressure = -(f[0] * n[0] + f[1] * n[1]) / (width * h);
        let v = (v_max * (sigma3 - pressure) / sigma3).clamp(-v_max, v_max);
        rig.world.set_wall_velocity(w, [n[0] * v, n[1] * v, 0.0])?;
    }
    Ok(())
}

fn triaxial(
    state: &State,
    cure: &CureParams,
    area: f64,
    t: &Triaxial,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    let start = Instant::now();
    let rate = t.strain_rate_per_ms.unwrap_or(f64::NAN);
    let max_strain = t.max_strain.unwrap_or(f64::NAN);
    let stop = t.stop_fraction.unwrap_or(f64::NAN);
    let confine_ms = t.confine_ms.unwrap_or(f64::NAN);
    let confining = t.confining_mpa.clone().unwrap_or_default();
    if confining.is_empty() {
        return Err(Error::invalid("confining_mpa", "[]", "at least one confining stress"));
    }
    // The lateral walls: the four faces of the specimen's bounding box.
    let r = |k: usize| state.d_mm[k] / 2.0;
    let lo = |a: usize| (0..state.len()).map(|k| state.x_mm[k][a] - r(k)).fold(f64::INFINITY, f64::min);
    let hi = |a: usize| (0..state.len()).map(|k| state.x_mm[k][a] + r(k)).fold(f64::NEG_INFINITY, f64::max);
    let bounds = (lo(0), hi(0), lo(1), hi(1));
    let (x0, x1, y0, y1) = bounds;
    let mut tx = ckpt.resume::<Triaxing>().unwrap_or(Triaxing {
        k: 0,
        rig: None,
        confine_left: 0,
        branch: None,
        first: 0,
        series: Vec::new(),
        stages: Vec::new(),
        ended: String::new(),
        steps: 0,
    });
    let rig = loop {
        if ckpt.due(tx.steps) {
            ckpt.save(tx.steps, &tx)?;
        }
        let (k, sigma3) = (tx.k, confining[tx.k]);
        let Some(rig) = tx.rig.as_mut() else {
            let axial = Axial::default();
            let mut rig = Rig::new(state, cure, area, Loading::Lubricated, true, &axial)?;
            rig.stage = k as u32;
            if sigma3 > 0.0 {
                rig.world.set_walls(&[
                    Wall::plane([x0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                    Wall::plane([x1, 0.0, 0.0], [-1.0, 0.0, 0.0]),
                    Wall::plane([0.0, y0, 0.0], [0.0, 1.0, 0.0]),
                    Wall::plane([0.0, y1, 0.0], [0.0, -1.0, 0.0]),
                ])?;
                rig.world.set_wall_tangential(Tangential {
                    gamma_t_per_ms: cure.gamma_t_per_ms,
                    ..Default::default()
                })?;
            }
            tx.confine_left = (confine_ms / rig.dt()).ceil() as u64;
            tx.rig = Some(rig);
            continue;
        };
        // The servo's top speed is twice the axial platen speed.
        let speed = rate * rig.h0;
        let mut servo = |rig: &mut Rig| triaxial_servo(rig, sigma3, 2.0 * speed, bounds);
        // Confinement first, then axial compression with the servo running.
        if tx.confine_left > 0 {
            rig.step()?;
            servo(rig)?;
            tx.confine_left -= 1;
            tx.steps += 1;
            continue;
        }
        let Some(branch) = tx.branch.as_mut() else {
            rig.t = 0.0;
            let every = ((max_strain / rate / rig.dt()) as u64 / 1000).max(1);
            tx.first = tx.series.len();
            tx.branch = Some(Monotonic::start(rig, speed, 0.0, max_strain, stop, &mut tx.series, every)?);
            continue;
        };
        tx.steps += 1;
        let Some(ended) = branch.advance(rig, &mut tx.series, progress, &mut servo)? else { continue };
        let b = self::branch(&tx.series[tx.first..], true);
        let at = tx.series[tx.first + b.peak_k];
        tx.stages.push(StageReport {
            stage: k as u32,
            amplitude: f64::NAN,
            confining_mpa: sigma3,
            peak_stress_mpa: at.stress_mpa,
            strain_at_peak: at.strain,
            unloading_modulus_mpa: b.e,
            stiffness_ratio: f64::NAN,
            residual_strain: f64::NAN,
            broken: rig.world.diagnostics().broken,
        });
        tx.ended = ended.to_string();
        tx.k += 1;
        tx.branch = None;
        let rig = tx.rig.take();
        if tx.k == confining.len() {
            break rig;
        }
    };
    let rig = rig.ok_or_else(|| Error::Store("triaxial: the last run has no rig".into()))?;
    // The report's peak and modulus are those of the last run (its series is the last stage).
    let tail: Vec<Sample> = tx.series.iter().filter(|s| s.stage == rig.stage).copied().collect();
    let mut out = finish_axial(state, rig, tail, "triaxial", &tx.ended, start, tx.stages)?;
    out.series = tx.series;
    Ok(out)
}

fn drop(
    state: &State,
    cure: &CureParams,
    area: f64,
    d: &DropCase,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut Checkpointer,
) -> Result<Loaded> {
    let start = Instant::now();
    let n = state.len();
    let height = d.height_mm.unwrap_or(f64::NAN);
    let after = d.after_ms.unwrap_or(f64::NAN);
    let d_min = state.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let bottom =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0).fold(f64::INFINITY, f64::min);
    let top =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0).fold(f64::NEG_INFINITY, f64::max);
    let v_impact = (2.0 * cure.gravity_mm_per_ms2 * height).sqrt();
    // Just above the plate (a gap of 1 % of d_min), at the impact speed.
    let lift = 0.01 * d_min - bottom;
    let mut dropped = state.clone();
    for (x, v) in dropped.x_mm.iter_mut().zip(&mut dropped.v) {
        x[2] += lift;
        v[2] -= v_impact;
    }
    /// The whole state at the top of a step, as checkpoints keep it.
    type Dropping = (World<VolumeLaw>, Vec<Sample>, u64);
    let (mut world, mut series, first) = match ckpt.resume::<Dropping>() {
        Some(saved) => saved,
        None => {
            let mut world = world_of(&dropped, cure)?;
            world.set_walls(&[Wall::plane([0.0; 3], [0.0, 0.0, 1.0])])?;
            (world, vec![Sample::default()], 1)
        }
    };
    let dt = world.params.dt_ms;
    let steps = (after / dt).ceil() as u64;
    let every = (steps / 2000).max(1);
    for step in first..=steps {
        if ckpt.due(step) {
            ckpt.save(step, &(&world, &series, step))?;
        }
        world.step()?;
        if step.is_multiple_of(every) || step == steps {
            let s = Sample {
                t_ms: step as f64 * dt,
                stress_mpa: world.wall_forces()[0][2] / area,
                broken: world.diagnostics().broken,
                ..Default::default()
            };
            series.push(s);
            if step.is_multiple_of(every * 20) {
                progress(&Progress { fraction: step as f64 / steps as f64, sample: s, peak_mpa: 0.0 });
            }
        }
    }
    let broken_pairs = broken_between(&state.bonds(), &world);
    let end = State::of_world(&world);
    let pieces = fragments(&end.m_g, &end.bonds());
    let mass: f64 = end.m_g.iter().sum();
    // The shape check is on the largest fragment (debris that chipped off flies away).
    let main: &[u32] = pieces.first().map_or(&[], |f| &f.particles);
    let pick = |x: &[Vec3]| main.iter().map(|&k| x[k as usize]).collect::<Vec<_>>();
    let masses: Vec<f64> = main.iter().map(|&k| end.m_g[k as usize]).collect();
    let fit = rigid_fit(&pick(&dropped.x_mm), &pick(&end.x_mm), &masses);
    let touched: Vec<bool> = end.x_mm.iter().zip(&end.d_mm).map(|(x, d)| x[2] - d / 2.0 <= 0.0).collect();
    let report = LoadReport {
        broken: world.diagnostics().broken,
        largest_fragment_mass_share: pieces.first().map_or(0.0, |f| f.mass_g / mass),
        fragments: pieces.iter().filter(|f| f.particles.len() >= 2).count(),
        max_deformation_mm: fit.max_deformation_mm,
        keeps_shape: fit.max_deformation_mm < 0.01 * d_min,
        ended_by: "after_ms".into(),
        t_end_ms: steps as f64 * dt,
        steps,
        wall_s: start.elapsed().as_secs_f64(),
        ..empty_report("drop", n, top - bottom, area, state.bonds().len(), dt)
    };
    Ok(Loaded {
        report,
        series,
        marks: marks(n, &broken_pairs, &touched),
        broken_pairs,
        x_mm: end.x_mm,
        spall: None,
        resumed_at_step: None,
    })
}

/// One result in a comparison of clones on strength and stiffness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultRow {
    /// The result's id.
    pub id: String,
    /// Its specimen.
    pub specimen: String,
    /// The specimen's aggregate.
    pub aggregate: String,
    /// The specimen's shape.
    pub shape: String,
    /// The recipe key of its case.
    pub case_key: String,
    /// Peak stress, MPa.
    pub peak_stress_mpa: f64,
    /// Modulus, MPa.
    pub e_mpa: f64,
    /// Peak stress relative to the first result's, minus 1.
    pub rel_peak_diff: f64,
    /// Modulus relative to the first result's, minus 1.
    pub rel_e_diff: f64,
}

/// Clones compared on a load case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultComparison {
    /// Whether every specimen comes from one aggregate.
    pub same_aggregate: bool,
    /// Whether every result is of one case.
    pub same_case: bool,
    /// The results, the first the reference.
    pub results: Vec<ResultRow>,
    /// The largest |rel_peak_diff|.
    pub max_rel_peak_diff: f64,
    /// The largest |rel_e_diff|.
    pub max_rel_e_diff: f64,
}

/// Compares results (the first is the reference): relative differences of peak stress and E.
pub fn compare_results(mut rows: Vec<ResultRow>) -> ResultComparison {
    let (p0, e0) = rows.first().map_or((f64::NAN, f64::NAN), |r| (r.peak_stress_mpa, r.e_mpa));
    for r in &mut rows {
        r.rel_peak_diff = r.peak_stress_mpa / p0 - 1.0;
        r.rel_e_diff = r.e_mpa / e0 - 1.0;
    }
    let same = |f: fn(&ResultRow) -> &str| rows.iter().all(|r| f(r) == f(&rows[0]));
    ResultComparison {
        same_aggregate: same(|r| &r.aggregate),
        same_case: same(|r| &r.case_key),
        max_rel_peak_diff: rows.iter().map(|r| r.rel_peak_diff.abs()).fold(0.0, f64::max),
        max_rel_e_diff: rows.iter().map(|r| r.rel_e_diff.abs()).fold(0.0, f64::max),
        results: rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(text: &str) -> String {
        Case::parse(text, Path::new("case.toml")).unwrap_err().to_string()
    }

    #[test]
    fn cases_parse_with_defaults_and_refuse_unknown_kinds_keys_and_bad_rates() {
        let p = Path::new("case.toml");
        let c = Case::parse("kind = \"compression\"\n", p).unwrap();
        assert!(matches!(c.fields()[0], ("strain_rate_per_ms", RecipeValue::F64(r)) if r.is_nan()));
        assert_eq!(c.fields()[1], ("platen_speed_mm_per_ms", RecipeValue::F64(0.03)));
        assert_eq!(c.fields()[2], ("start_strain", RecipeValue::F64(0.02 * 0.06)));
        assert_eq!(c.fields()[3], ("settle_peaks", RecipeValue::U64(20)));
        assert_eq!(Case::parse("kind = \"compression\"\nplaten_speed_mm_per_ms = 0.03\n", p).unwrap(), c);
        assert_ne!(Case::parse("kind = \"compression\"\nstrain_rate_per_ms = 1e-3\n", p).unwrap(), c);
        let t = Case::parse("kind = \"tension\"\nmax_strain = 0.02\n", p).unwrap();
        assert_eq!(t.kind(), "tension");
        assert_eq!(t.fields()[1], ("platen_speed_mm_per_ms", RecipeValue::F64(0.0021)));
        assert_eq!(t.fields()[6], ("max_strain", RecipeValue::F64(0.02)));
        assert!(err_of("kind = \"tension\"\nstart_strain = 0.5\n").contains("start_strain"));
        let cy = Case::parse("kind = \"cyclic\"\namplitudes = [0.002, 0.004]\n", p).unwrap();
        assert_eq!(cy.fields()[1], ("amplitudes", RecipeValue::F64s(vec![0.002, 0.004])));
        let tri = Case::parse("kind = \"triaxial\"\n", p).unwrap();
        assert_eq!(tri.fields()[0], ("confining_mpa", RecipeValue::F64s(vec![0.0, 0.05, 0.1])));
        let err = |text: &str| Case::parse(text, p).unwrap_err().to_string();
        assert!(err("kind = \"shear\"\n").contains("shear"));
        assert!(err("kind = \"compression\"\nrate = 1\n").contains("rate"));
        assert!(err("kind = \"compression\"\nstrain_rate_per_ms = -1e-4\n").contains("strain_rate_per_ms"));
        assert!(err("kind = \"compression\"\nstrain_rate_per_ms = 0\n").contains("> 0"));
        assert!(err("kind = \"drop\"\nheight_mm = nan\n").contains("height_mm"));
        assert!(err("strain_rate_per_ms = 1e-4\n").contains("kind"));
        assert!(err("kind = \"cyclic\"\namplitudes = []\n").contains("amplitudes"));
        assert!(err("kind = \"cyclic\"\namplitudes = [0.01, -0.02]\n").contains("amplitudes[1]"));
        assert!(err("kind = \"triaxial\"\nconfining_mpa = [0.1, -1]\n").contains("confining_mpa[1]"));
        assert!(err("kind = \"tension\"\nloading = \"plates\"\n").contains("loading"));
    }

    #[test]
    fn results_compare_relative_to_the_first() {
        let row = |id: &str, agg: &str, peak: f64, e: f64| ResultRow {
            id: id.into(),
            specimen: id.into(),
            aggregate: agg.into(),
            shape: "cube".into(),
            case_key: "k".into(),
            peak_stress_mpa: peak,
            e_mpa: e,
            rel_peak_diff: 0.0,
            rel_e_diff: 0.0,
        };
        let c = compare_results(vec![row("a", "x", 2.0, 100.0), row("b", "x", 2.2, 95.0)]);
        assert!(c.same_aggregate && c.same_case);
        assert!((c.max_rel_peak_diff - 0.1).abs() < 1e-12 && (c.max_rel_e_diff - 0.05).abs() < 1e-12);
        assert!(!compare_results(vec![row("a", "x", 1.0, 1.0), row("b", "y", 1.0, 1.0)]).same_aggregate);
    }

    #[test]
    fn a_line_fits_exactly_and_noise_lowers_r2() {
        let pts: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 3.0 + 2.0 * k as f64)).collect();
        let (b, r2) = fit_line(&pts, 3);
        assert!((b - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        let noisy: Vec<(f64, f64)> =
            pts.iter().enumerate().map(|(k, p)| (p.0, p.1 + if k % 2 == 0 { 3.0 } else { -3.0 })).collect();
        assert!(fit_line(&noisy, 3).1 < 0.95);
        assert!(fit_line(&pts[..2], 3).0.is_nan() && (fit_line(&pts[..2], 2).0 - 2.0).abs() < 1e-12);
    }
}
