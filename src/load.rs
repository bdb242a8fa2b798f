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

use crate::cure::{CureParams, check};
use crate::dem::vec3::Vec3;
use crate::dem::{Tangential, VolumeLaw, Wall, World, WorldParams};
use crate::report::render::Mark;
use crate::specimen::{State, fragments, rigid_fit};
use crate::{Error, Result};

/// Parameters of compression and tension. `None` takes the kind's default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axial {
    /// Nominal strain rate: plate (grip) speed over the initial length, 1/ms. Default: 1e-3
    /// for compression, 7e-5 for tension — quasi-static, see the README (≥ 100 wave transits
    /// to the peak, reported as `transits_to_peak`).
    pub strain_rate_per_ms: Option<f64>,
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

/// A load case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Case {
    /// Rigid plates at top and bottom, the top one displacement-controlled.
    Compression(Axial),
    /// The particles within one D_max of each end glued to grips, the top grip pulled.
    Tension(Axial),
    /// A fall onto a rigid plate.
    Drop(DropCase),
}

impl Case {
    /// Parses a case from TOML text (`source` names it in errors).
    pub fn parse(text: &str, source: &Path) -> Result<Self> {
        let case: Case = toml::from_str(text).map_err(|e| Error::File {
            path: source.to_path_buf(),
            line: 0,
            message: e.message().to_string(),
        })?;
        let case = case.resolved();
        case.validate()?;
        Ok(case)
    }

    /// Reads a case file (at most 1 MiB).
    pub fn read(path: &Path) -> Result<Self> {
        let len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
        if len > 1 << 20 {
            return Err(Error::invalid("case", path.display(), "a TOML file of at most 1 MiB"));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// The kind's name.
    pub fn kind(&self) -> &'static str {
        match self {
            Case::Compression(_) => "compression",
            Case::Tension(_) => "tension",
            Case::Drop(_) => "drop",
        }
    }

    /// The case with every default filled in.
    pub fn resolved(self) -> Self {
        let axial = |a: Axial, rate: f64, max_strain: f64, stop: f64| Axial {
            strain_rate_per_ms: Some(a.strain_rate_per_ms.unwrap_or(rate)),
            loading: Some(a.loading.unwrap_or(Loading::Lubricated)),
            mu_plate: Some(a.mu_plate.unwrap_or(0.0)),
            max_strain: Some(a.max_strain.unwrap_or(max_strain)),
            stop_fraction: Some(a.stop_fraction.unwrap_or(stop)),
        };
        match self {
            Case::Compression(a) => Case::Compression(axial(a, 1e-3, 0.06, 0.7)),
            Case::Tension(a) => Case::Tension(axial(a, 7e-5, 0.01, 0.5)),
            Case::Drop(d) => Case::Drop(DropCase {
                height_mm: Some(d.height_mm.unwrap_or(100.0)),
                after_ms: Some(d.after_ms.unwrap_or(10.0)),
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
                check("strain_rate_per_ms", get(a.strain_rate_per_ms), "1/ms", true)?;
                check("mu_plate", get(a.mu_plate), "", false)?;
                let m = get(a.max_strain);
                if !(m > 0.0 && m <= 0.5) {
                    return Err(Error::invalid("max_strain", m, "a strain in (0, 0.5]"));
                }
                let s = get(a.stop_fraction);
                if !(s > 0.0 && s < 1.0) {
                    return Err(Error::invalid("stop_fraction", s, "a fraction in (0, 1)"));
                }
            }
            Case::Drop(d) => {
                check("height_mm", get(d.height_mm), "mm", true)?;
                check("after_ms", get(d.after_ms), "ms", true)?;
            }
        }
        Ok(())
    }

    /// The resolved parameters as (name, value) pairs in a fixed order, for recipes.
    pub fn fields(&self) -> Vec<(&'static str, f64)> {
        let get = |v: Option<f64>| v.unwrap_or(f64::NAN);
        match self {
            Case::Compression(a) | Case::Tension(a) => vec![
                ("strain_rate_per_ms", get(a.strain_rate_per_ms)),
                (
                    "loading",
                    match a.loading {
                        Some(Loading::Glued) | None => 0.0,
                        Some(Loading::Lubricated) => 1.0,
                        Some(Loading::Plates) => 2.0,
                    },
                ),
                ("mu_plate", get(a.mu_plate)),
                ("max_strain", get(a.max_strain)),
                ("stop_fraction", get(a.stop_fraction)),
            ],
            Case::Drop(d) => vec![("height_mm", get(d.height_mm)), ("after_ms", get(d.after_ms))],
        }
    }
}

/// One sample of a load history.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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

/// Least-squares line y = a + b x: (b, R²).
fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    if points.len() < 3 {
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
    case.validate()?;
    check("area", area_mm2, "mm²", true)?;
    if state.bonds().is_empty() {
        return Err(Error::invalid("specimen", "no bonds", "a cured specimen (one with bonds)"));
    }
    match case {
        Case::Compression(a) => axial(state, cure, area_mm2, a, true, progress),
        Case::Tension(a) => axial(state, cure, area_mm2, a, false, progress),
        Case::Drop(d) => drop(state, cure, area_mm2, d, progress),
    }
}

/// Bonds at the start that are not intact at the end, and the particles they touch.
fn broken_between(before: &[(u32, u32)], world: &World<VolumeLaw>) -> Vec<(u32, u32)> {
    let mut after: Vec<(u32, u32)> =
        world.contact_states().iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j)).collect();
    after.sort_unstable();
    before.iter().copied().filter(|b| after.binary_search(b).is_err()).collect()
}

fn marks(n: usize, broken: &[(u32, u32)], loaded: &[bool]) -> Vec<Mark> {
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

#[allow(clippy::too_many_arguments)]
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
        ended_by: String::new(),
        t_end_ms: 0.0,
        dt_ms: dt,
        steps: 0,
        wall_s: 0.0,
    }
}

fn axial(
    state: &State,
    cure: &CureParams,
    area: f64,
    a: &Axial,
    compression: bool,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Loaded> {
    let start = Instant::now();
    let n = state.len();
    let rate = a.strain_rate_per_ms.unwrap_or(f64::NAN);
    let max_strain = a.max_strain.unwrap_or(f64::NAN);
    let stop = a.stop_fraction.unwrap_or(f64::NAN);
    let d_max = state.d_mm.iter().copied().fold(0.0, f64::max);
    let top =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0).fold(f64::NEG_INFINITY, f64::max);
    let bottom =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0).fold(f64::INFINITY, f64::min);
    let h0 = top - bottom;
    let speed = rate * h0;
    let mut world = world_of(state, cure)?;
    let dt = world.params.dt_ms;
    let bonds_before = state.bonds().len();
    // The load-application zones: one D_max at each end.
    let low: Vec<bool> =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0 < bottom + d_max).collect();
    let high: Vec<bool> =
        state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0 > top - d_max).collect();
    let plates = compression && a.loading == Some(Loading::Plates);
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
        world.set_wall_velocity(1, [0.0, 0.0, -speed])?;
    } else {
        world.set_walls(&[])?;
        let v = if compression { -speed } else { speed };
        if a.loading == Some(Loading::Lubricated) {
            world.drive_axial(&low, 0.0);
            world.drive_axial(&high, v);
        } else {
            world.drive(&low, [0.0; 3]);
            world.drive(&high, [0.0, 0.0, v]);
        }
    }
    // Lateral strain: the middle third's mean distance from the initial axis.
    let mass: f64 = state.m_g.iter().sum();
    let (cx, cy) = state
        .x_mm
        .iter()
        .zip(&state.m_g)
        .fold((0.0, 0.0), |(a, b), (x, m)| (a + x[0] * m / mass, b + x[1] * m / mass));
    let mid: Vec<usize> = (0..n)
        .filter(|&k| {
            (state.x_mm[k][2] - bottom - h0 / 3.0) * (state.x_mm[k][2] - bottom - 2.0 * h0 / 3.0) < 0.0
        })
        .collect();
    let radius = |x: &[Vec3]| {
        mid.iter().map(|&k| (x[k][0] - cx).hypot(x[k][1] - cy)).sum::<f64>() / mid.len().max(1) as f64
    };
    let r0 = radius(&state.x_mm);

    let steps_max = (max_strain / rate / dt).ceil() as u64;
    let every = (steps_max / 2000).max(1);
    let mut series = vec![Sample::default()];
    let (mut peak, mut peak_k) = (0.0f64, 0usize);
    let mut ended_by = "max_strain";
    let mut step = 0u64;
    while step < steps_max {
        world.step()?;
        step += 1;
        if !step.is_multiple_of(every) && step != steps_max {
            continue;
        }
        let t = step as f64 * dt;
        let stress = match (plates, compression) {
            (true, _) => world.wall_forces()[1][2] / area,
            (false, true) => world.force_on(&high)[2] / area,
            (false, false) => -world.force_on(&high)[2] / area,
        };
        let x: Vec<Vec3> =
            if mid.is_empty() { Vec::new() } else { world.bodies().iter().map(|b| b.x).collect() };
        let s = Sample {
            t_ms: t,
            strain: speed * t / h0,
            stress_mpa: stress,
            lateral_strain: if mid.is_empty() { 0.0 } else { radius(&x) / r0 - 1.0 },
            broken: world.diagnostics().broken,
        };
        series.push(s);
        if stress > peak {
            peak = stress;
            peak_k = series.len() - 1;
        }
        if step.is_multiple_of(every * 20) {
            progress(&Progress { fraction: step as f64 / steps_max as f64, sample: s, peak_mpa: peak });
        }
        // Softening: past the peak, bonds breaking, and the stress down to the stop fraction.
        if peak > 0.0
            && series.len() - 1 > peak_k
            && s.broken > series[peak_k].broken
            && stress <= stop * peak
        {
            ended_by = "stop_fraction";
            break;
        }
    }
    let at_peak = series[peak_k];
    let elastic: Vec<(f64, f64)> = series[..=peak_k]
        .iter()
        .filter(|s| s.stress_mpa <= 0.3 * peak)
        .map(|s| (s.strain, s.stress_mpa))
        .collect();
    let (e, r2) = fit_line(&elastic);
    let ratio_at =
        series[..=peak_k].iter().rev().find(|s| s.stress_mpa <= 0.3 * peak).copied().unwrap_or(at_peak);
    let rho = mass / (area * h0);
    let c = (e / rho).sqrt();
    let broken_pairs = broken_between(&state.bonds(), &world);
    let loaded: Vec<bool> = low.iter().zip(&high).map(|(a, b)| *a || *b).collect();
    let last = *series.last().unwrap_or(&at_peak);
    let report = LoadReport {
        peak_stress_mpa: peak,
        strain_at_peak: at_peak.strain,
        e_mpa: e,
        r2_linear: r2,
        strain_ratio: if ratio_at.strain > 0.0 {
            // Positive when the section widens in compression or narrows in tension.
            let sign = if compression { 1.0 } else { -1.0 };
            sign * ratio_at.lateral_strain / ratio_at.strain
        } else {
            f64::NAN
        },
        broken: world.diagnostics().broken,
        broken_at_peak: at_peak.broken,
        rho_eff_g_per_mm3: rho,
        wave_speed_mm_per_ms: c,
        transits_to_peak: at_peak.t_ms * c / h0,
        ended_by: ended_by.to_string(),
        t_end_ms: last.t_ms,
        steps: step,
        wall_s: start.elapsed().as_secs_f64(),
        ..empty_report(if compression { "compression" } else { "tension" }, n, h0, area, bonds_before, dt)
    };
    let x_mm = world.bodies().iter().map(|b| b.x).collect();
    Ok(Loaded { report, series, marks: marks(n, &broken_pairs, &loaded), broken_pairs, x_mm })
}

fn drop(
    state: &State,
    cure: &CureParams,
    area: f64,
    d: &DropCase,
    progress: &mut dyn FnMut(&Progress),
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
    let mut world = world_of(&dropped, cure)?;
    let dt = world.params.dt_ms;
    world.set_walls(&[Wall::plane([0.0; 3], [0.0, 0.0, 1.0])])?;
    let steps = (after / dt).ceil() as u64;
    let every = (steps / 2000).max(1);
    let mut series = vec![Sample::default()];
    for step in 1..=steps {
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
    Ok(Loaded { report, series, marks: marks(n, &broken_pairs, &touched), broken_pairs, x_mm: end.x_mm })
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

    #[test]
    fn cases_parse_with_defaults_and_refuse_unknown_kinds_keys_and_bad_rates() {
        let p = Path::new("case.toml");
        let c = Case::parse("kind = \"compression\"\n", p).unwrap();
        assert_eq!(c.fields()[0], ("strain_rate_per_ms", 2e-4));
        assert_eq!(Case::parse("kind = \"compression\"\nstrain_rate_per_ms = 2e-4\n", p).unwrap(), c);
        let t = Case::parse("kind = \"tension\"\nmax_strain = 0.02\n", p).unwrap();
        assert_eq!(t.kind(), "tension");
        assert_eq!(t.fields()[3], ("max_strain", 0.02));
        let err = |text: &str| Case::parse(text, p).unwrap_err().to_string();
        assert!(err("kind = \"shear\"\n").contains("shear"));
        assert!(err("kind = \"compression\"\nrate = 1\n").contains("rate"));
        assert!(err("kind = \"compression\"\nstrain_rate_per_ms = -1e-4\n").contains("strain_rate_per_ms"));
        assert!(err("kind = \"compression\"\nstrain_rate_per_ms = 0\n").contains("> 0"));
        assert!(err("kind = \"drop\"\nheight_mm = nan\n").contains("height_mm"));
        assert!(err("strain_rate_per_ms = 1e-4\n").contains("kind"));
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
        let (b, r2) = fit_line(&pts);
        assert!((b - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        let noisy: Vec<(f64, f64)> =
            pts.iter().enumerate().map(|(k, p)| (p.0, p.1 + if k % 2 == 0 { 3.0 } else { -3.0 })).collect();
        assert!(fit_line(&noisy).1 < 0.95);
    }
}
