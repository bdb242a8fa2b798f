//! The spall load case on cured cylinders (paper Fig. 4): one end is driven by a rigid plate —
//! the particles within one D_max of the bottom end — whose velocity ramps linearly to
//! `v_mm_per_ms` over `ramp_ms`; then the plate is released (those particles fly on freely) or
//! holds its speed. The specimen is free otherwise (no walls, no gravity: a bar in flight, as
//! in the 1D model). Virtual strain gauges record the mean axial stress over cross-sections;
//! the run ends at `t_end_ms` with the fragments (connected components of intact bonds) and
//! the crack positions.
//!
//! Cross-section stress: σ(z) = −(1/A) Σ F_z over the touching pairs that straddle the plane z,
//! F the law's normal force on the upper particle (tangential forces are left out); tension
//! positive.

use serde::{Deserialize, Serialize};

use crate::cure::CureParams;
use crate::dem::vec3::Vec3;
use crate::dem::{VolumeLaw, World};
use crate::report::render::Mark;
use crate::specimen::{State, fragments};
use crate::{Error, Result};

/// Parameters of the spall case. `None` takes the default.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spall {
    /// Duration of the plate's velocity ramp, ms. Default 0.35 (Table 1's ramp).
    pub ramp_ms: Option<f64>,
    /// The plate's speed at the end of the ramp, mm/ms (= m/s). Default 1.
    pub v_mm_per_ms: Option<f64>,
    /// Release the plate after the ramp (true, default) or keep it at speed.
    pub release: Option<bool>,
    /// End time, ms. Default 7.
    pub t_end_ms: Option<f64>,
    /// Gauge positions from the loaded end, mm. Default: 20, 40, 60 and 80 % of the way from
    /// the plate zone (one D_max) to the far end.
    pub gauges_mm: Option<Vec<f64>>,
    /// Fragments with fewer particles are debris. Default 10.
    pub min_fragment_particles: Option<u32>,
    /// Striker mode: a rigid plate of this mass (g) hits the bottom end at `v_mm_per_ms`,
    /// starting 1 % of d_min below it, and is slowed by the specimen's reaction (no ramp, no
    /// driven layer). Default: none (the ramped plate).
    pub striker_mass_g: Option<f64>,
}

impl Spall {
    /// With every default filled in.
    pub fn resolved(&self) -> Self {
        Self {
            ramp_ms: Some(self.ramp_ms.unwrap_or(0.35)),
            v_mm_per_ms: Some(self.v_mm_per_ms.unwrap_or(1.0)),
            release: Some(self.release.unwrap_or(true)),
            t_end_ms: Some(self.t_end_ms.unwrap_or(7.0)),
            gauges_mm: self.gauges_mm.clone(),
            min_fragment_particles: Some(self.min_fragment_particles.unwrap_or(10)),
            striker_mass_g: self.striker_mass_g,
        }
    }

    /// Checks a resolved case.
    pub fn validate(&self) -> Result<()> {
        let get = |v: Option<f64>| v.unwrap_or(f64::NAN);
        crate::cure::check("ramp_ms", get(self.ramp_ms), "ms", false)?;
        crate::cure::check("v_mm_per_ms", get(self.v_mm_per_ms), "mm/ms", true)?;
        crate::cure::check("t_end_ms", get(self.t_end_ms), "ms", true)?;
        if let Some(m) = self.striker_mass_g {
            crate::cure::check("striker_mass_g", m, "g", true)?;
        }
        let g = self.gauges_mm.as_deref().unwrap_or(&[1.0, 2.0]);
        if g.len() < 2 {
            return Err(Error::invalid("gauges_mm", format!("{g:?}"), "at least two gauge positions (mm)"));
        }
        for (k, &z) in g.iter().enumerate() {
            crate::cure::check(&format!("gauges_mm[{k}]"), z, "mm", true)?;
        }
        Ok(())
    }
}

/// One fragment at the end time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FragmentReport {
    /// Particles.
    pub particles: usize,
    /// Mass, g.
    pub mass_g: f64,
    /// Axial extent from the loaded end's initial position, mm.
    pub z_min_mm: f64,
    /// … to, mm.
    pub z_max_mm: f64,
    /// Axial velocity of its centre of mass, mm/ms.
    pub v_axial_mm_per_ms: f64,
}

/// What the spall run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpallReport {
    /// Arrival time of the compressive front at each gauge (its stress first reaches a quarter
    /// of its own largest compression), ms.
    pub arrival_ms: Vec<f64>,
    /// The wave speed: the slope of gauge position against arrival time (least squares), mm/ms.
    pub wave_speed_mm_per_ms: f64,
    /// Fragments with at least `min_fragment_particles`, largest first.
    pub fragments: Vec<FragmentReport>,
    /// Particles in debris (smaller pieces).
    pub debris_particles: usize,
    /// Crack planes: clusters of broken bonds along the axis (a gap of more than D_max starts a
    /// new one), their mean position from the loaded end, mm.
    pub crack_positions_mm: Vec<f64>,
    /// Bonds broken in each of those clusters.
    pub crack_bonds: Vec<usize>,
    /// Striker mode: the plate's velocity at the end, mm/ms (NaN otherwise).
    pub striker_v_end_mm_per_ms: f64,
    /// When the first bond broke, ms (NaN: none).
    pub first_crack_ms: f64,
    /// Where, from the loaded end, mm.
    pub first_crack_mm: f64,
}

/// The histories and results of a spall run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpallRun {
    /// Sample times, ms.
    pub t_ms: Vec<f64>,
    /// Gauge stresses, MPa, one row of `gauges` per sample.
    pub gauge_mpa: Vec<Vec<f64>>,
    /// Profile planes, mm from the loaded end.
    pub profile_z_mm: Vec<f64>,
    /// Cross-section stress at the profile planes, MPa, one row per sample.
    pub profile_mpa: Vec<Vec<f64>>,
    /// Bonds broken by each sample.
    pub broken: Vec<u64>,
    /// The specimen's length, mm.
    pub length_mm: f64,
    /// The gauge positions from the loaded end, mm.
    pub gauges_mm: Vec<f64>,
    /// The report.
    pub report: SpallReport,
    /// Bonds broken during the run (ids).
    pub broken_pairs: Vec<(u32, u32)>,
    /// Final positions, mm.
    pub x_mm: Vec<Vec3>,
    /// Fragment index of each particle (0 = the largest), `u32::MAX` for debris.
    pub fragment_of: Vec<u32>,
    /// Marks for a crack picture.
    pub marks: Vec<Mark>,
    /// Frames for a ParaView time series (every `t_end/20`): time, centres, lost-a-bond flags.
    pub frames: Vec<crate::report::vtk::Frame>,
    /// Steps, time step.
    pub steps: u64,
    /// Time step, ms.
    pub dt_ms: f64,
}

/// Cross-section stresses at `planes` (absolute z, mm) over area `area`, MPa, tension positive.
fn sections(world: &World<VolumeLaw>, planes: &[f64], area: f64) -> Vec<f64> {
    let mut s = vec![0.0; planes.len()];
    world.for_each_normal_force(|a, b, f| {
        // The force on the upper particle.
        let (lo, hi, fz) = if a[2] > b[2] { (b[2], a[2], f[2]) } else { (a[2], b[2], -f[2]) };
        for (k, &z) in planes.iter().enumerate() {
            if lo < z && z <= hi {
                s[k] -= fz / area;
            }
        }
    });
    s
}

/// Runs the spall case (resolved) on the cured `state` of cross-section `area` (mm²).
pub fn run(
    state: &State,
    cure: &CureParams,
    area: f64,
    c: &Spall,
    world_of: impl Fn(&State, &CureParams) -> Result<World<VolumeLaw>>,
    progress: &mut dyn FnMut(f64, u64),
    ckpt: &mut crate::checkpoint::Checkpointer,
) -> Result<SpallRun> {
    c.validate()?;
    let n = state.len();
    let ramp = c.ramp_ms.unwrap_or(0.35);
    let v = c.v_mm_per_ms.unwrap_or(1.0);
    let release = c.release.unwrap_or(true);
    let t_end = c.t_end_ms.unwrap_or(7.0);
    let min_frag = c.min_fragment_particles.unwrap_or(10) as usize;
    let d_max = state.d_mm.iter().copied().fold(0.0, f64::max);
    let bottom = (0..n).map(|k| state.x_mm[k][2] - state.d_mm[k] / 2.0).fold(f64::INFINITY, f64::min);
    let top = (0..n).map(|k| state.x_mm[k][2] + state.d_mm[k] / 2.0).fold(f64::NEG_INFINITY, f64::max);
    let length = top - bottom;
    // Default gauges: 20–80 % of the way from the plate zone (one D_max) to the far end.
    let gauges = c
        .gauges_mm
        .clone()
        .unwrap_or_else(|| [0.2, 0.4, 0.6, 0.8].iter().map(|f| d_max + f * (length - d_max)).collect());
    if let Some(&g) = gauges.iter().find(|&&g| g >= length) {
        return Err(Error::invalid(
            "gauges_mm",
            g,
            format!("positions inside the specimen, below {length:.1} mm"),
        ));
    }
    let mut world = world_of(state, cure)?;
    world.set_walls(&[])?;
    world.params.gravity = [0.0; 3];
    let plate: Vec<bool> = (0..n).map(|k| state.x_mm[k][2] - state.d_mm[k] / 2.0 < bottom + d_max).collect();
    let dt = world.params.dt_ms;
    let steps = (t_end / dt).ceil() as u64;
    let every = ((0.005 / dt).round() as u64).max(1);
    let planes_rel: Vec<f64> = (1..40).map(|k| length * k as f64 / 40.0).collect();
    let planes: Vec<f64> = planes_rel.iter().map(|z| bottom + z).collect();
    let gauge_abs: Vec<f64> = gauges.iter().map(|z| bottom + z).collect();
    let bonds0 = state.bonds();
    let mut out = SpallRun {
        t_ms: Vec::new(),
        gauge_mpa: Vec::new(),
        profile_z_mm: planes_rel.clone(),
        profile_mpa: Vec::new(),
        broken: Vec::new(),
        length_mm: length,
        gauges_mm: gauges.clone(),
        report: SpallReport {
            arrival_ms: Vec::new(),
            wave_speed_mm_per_ms: f64::NAN,
            fragments: Vec::new(),
            debris_particles: 0,
            crack_positions_mm: Vec::new(),
            crack_bonds: Vec::new(),
            striker_v_end_mm_per_ms: f64::NAN,
            first_crack_ms: f64::NAN,
            first_crack_mm: f64::NAN,
        },
        broken_pairs: Vec::new(),
        x_mm: Vec::new(),
        fragment_of: Vec::new(),
        marks: Vec::new(),
        frames: Vec::new(),
        steps,
        dt_ms: dt,
    };
    let frame_every = (steps / 20).max(1);
    let mut released = false;
    let d_min = state.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let mut striker = c.striker_mass_g.map(|m| (m, v));
    if striker.is_some() {
        world.set_walls(&[crate::dem::Wall::plane([0.0, 0.0, bottom - 0.01 * d_min], [0.0, 0.0, 1.0])])?;
        world.set_wall_velocity(0, [0.0, 0.0, v])?;
    }
    // The run's whole state at the top of a step, as checkpoints keep it.
    type Spalling = (World<VolumeLaw>, SpallRun, bool, Option<(f64, f64)>, u64);
    let mut first = 1;
    if let Some(saved) = ckpt.resume::<Spalling>() {
        (world, out, released, striker, first) = saved;
    }
    for step in first..=steps {
        if ckpt.due(step) {
            ckpt.save(step, &(&world, &out, released, striker, step))?;
        }
        let t = step as f64 * dt;
        if striker.is_none() {
            if t <= ramp || !release {
                let vp = if ramp > 0.0 { v * (t / ramp).min(1.0) } else { v };
                world.drive(&plate, [0.0, 0.0, vp]);
            } else if !released {
                world.release(&plate, cure.rotations);
                released = true;
            }
        }
        world.step()?;
        if let Some((mass, vs)) = striker.as_mut() {
            // The plate is pushed back by the particles (the wall force is their reaction).
            *vs += world.wall_forces()[0][2] / *mass * dt;
            world.set_wall_velocity(0, [0.0, 0.0, *vs])?;
        }
        if step % every == 0 || step == steps {
            let broken = world.diagnostics().broken;
            if broken > 0 && out.report.first_crack_ms.is_nan() {
                let first = crate::load::broken_between(&bonds0, &world);
                let x = world.bodies();
                let z: f64 =
                    first.iter().map(|&(i, j)| 0.5 * (x[i as usize].x[2] + x[j as usize].x[2])).sum::<f64>()
                        / first.len().max(1) as f64;
                out.report.first_crack_ms = t;
                out.report.first_crack_mm = z - bottom;
            }
            out.t_ms.push(t);
            out.gauge_mpa.push(sections(&world, &gauge_abs, area));
            out.profile_mpa.push(sections(&world, &planes, area));
            out.broken.push(broken);
            if (step / every).is_multiple_of(20) {
                progress(t / t_end, broken);
            }
        }
        if step % frame_every == 0 || step == steps {
            let mut flag = vec![0u8; n];
            for (i, j) in crate::load::broken_between(&bonds0, &world) {
                flag[i as usize] = 1;
                flag[j as usize] = 1;
            }
            out.frames.push((t, world.bodies().iter().map(|b| b.x).collect(), flag));
        }
    }
    if let Some((_, vs)) = striker {
        out.report.striker_v_end_mm_per_ms = vs;
    }
    // Wave speed from the compressive front's arrival at the gauges.
    // The first time each gauge's stress reaches a quarter of its own largest compression.
    out.report.arrival_ms = (0..gauges.len())
        .map(|g| {
            let worst = out.gauge_mpa.iter().map(|s| s[g]).fold(0.0f64, f64::min);
            if worst >= 0.0 {
                return f64::NAN;
            }
            out.t_ms
                .iter()
                .zip(&out.gauge_mpa)
                .find(|(_, s)| s[g] <= 0.25 * worst)
                .map_or(f64::NAN, |(t, _)| *t)
        })
        .collect();
    let pts: Vec<(f64, f64)> = out
        .report
        .arrival_ms
        .iter()
        .zip(&gauges)
        .filter(|(t, _)| t.is_finite())
        .map(|(t, z)| (*t, *z))
        .collect();
    out.report.wave_speed_mm_per_ms = crate::load::fit_line(&pts, 2).0;

    // Fragments and cracks at the end.
    let end = State::of_world(&world);
    let pieces = fragments(&end.m_g, &end.bonds());
    let mut fragment_of = vec![u32::MAX; n];
    for (k, f) in pieces.iter().enumerate() {
        if f.particles.len() < min_frag {
            out.report.debris_particles += f.particles.len();
            continue;
        }
        let (mut zlo, mut zhi, mut mv) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for &p in &f.particles {
            let p = p as usize;
            fragment_of[p] = k as u32;
            zlo = zlo.min(end.x_mm[p][2] - end.d_mm[p] / 2.0);
            zhi = zhi.max(end.x_mm[p][2] + end.d_mm[p] / 2.0);
            mv += end.m_g[p] * end.v[p][2];
        }
        out.report.fragments.push(FragmentReport {
            particles: f.particles.len(),
            mass_g: f.mass_g,
            z_min_mm: zlo - bottom,
            z_max_mm: zhi - bottom,
            v_axial_mm_per_ms: mv / f.mass_g,
        });
    }
    let broken_pairs = crate::load::broken_between(&bonds0, &world);
    // Crack planes: broken bonds by their initial axial position, clustered.
    let mut zs: Vec<f64> = broken_pairs
        .iter()
        .map(|&(i, j)| 0.5 * (state.x_mm[i as usize][2] + state.x_mm[j as usize][2]) - bottom)
        .collect();
    zs.sort_by(f64::total_cmp);
    let mut clusters: Vec<Vec<f64>> = Vec::new();
    for z in zs {
        match clusters.last_mut() {
            Some(c) if z - c[c.len() - 1] <= d_max => c.push(z),
            _ => clusters.push(vec![z]),
        }
    }
    // A crack plane is a cluster of at least 5 bonds (single broken bonds are not a crack).
    for c in clusters.iter().filter(|c| c.len() >= 5) {
        out.report.crack_positions_mm.push(c.iter().sum::<f64>() / c.len() as f64);
        out.report.crack_bonds.push(c.len());
    }
    let marks = crate::load::marks(n, &broken_pairs, &plate);
    out.broken_pairs = broken_pairs;
    out.x_mm = end.x_mm;
    out.fragment_of = fragment_of;
    out.marks = marks;
    Ok(out)
}

/// The 1D model of paper §2 matched to a stored 3D spall result: the same length, diameter,
/// effective density, loading and end time; E = ρ_eff c² from the measured 3D wave speed; σ_max
/// from a tension result of the same specimen (the lowest result id if several), else
/// `sigma_max_mpa`; the dashpot δ scaled from Table 1's 10 g/ms by √(Eρ/(E₁ρ₁)) so that its
/// ratio to the bonds' critical damping stays Table 1's; Δt a quarter of the segment transit
/// time a/c.
#[derive(Debug, Clone)]
pub struct Matched {
    /// The 1D parameters.
    pub params: crate::spall1d::Spall1dParams,
    /// Where σ_max came from: a tension result's id, or `flag`.
    pub sigma_source: String,
    /// The 3D report's `spall` block.
    pub spall: SpallReport,
}

/// Matches the 1D model to the stored spall result `result_id` (see [`Matched`]).
pub fn match_1d(store: &crate::store::Store, result_id: &str, sigma_max_mpa: Option<f64>) -> Result<Matched> {
    use crate::spall1d::{AfterRamp, Spall1dParams};
    let rec = store.object(result_id)?;
    let m = &rec.meta;
    if rec.kind != "result" || m["case"]["kind"] != "spall" {
        return Err(Error::invalid(
            "match",
            &rec.id,
            format!("the id of a spall result, not a {}", rec.kind),
        ));
    }
    let r = &m["report"];
    // Read field by field: NaN (no crack, no striker) is stored as JSON null.
    let sp = &r["spall"];
    let f = |k: &str| sp[k].as_f64().unwrap_or(f64::NAN);
    let floats = |k: &str| -> Vec<f64> {
        sp[k]
            .as_array()
            .map(|a| a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect())
            .unwrap_or_default()
    };
    let spall = SpallReport {
        arrival_ms: floats("arrival_ms"),
        wave_speed_mm_per_ms: f("wave_speed_mm_per_ms"),
        fragments: serde_json::from_value(sp["fragments"].clone())
            .map_err(|e| Error::Store(format!("{}: meta report.spall.fragments: {e}", rec.id)))?,
        debris_particles: sp["debris_particles"].as_u64().unwrap_or(0) as usize,
        crack_positions_mm: floats("crack_positions_mm"),
        crack_bonds: floats("crack_bonds").iter().map(|&b| b as usize).collect(),
        striker_v_end_mm_per_ms: f("striker_v_end_mm_per_ms"),
        first_crack_ms: f("first_crack_ms"),
        first_crack_mm: f("first_crack_mm"),
    };
    let case = match serde_json::from_value::<crate::load::Case>(m["case"].clone()) {
        Ok(crate::load::Case::Spall(c)) => c.resolved(),
        Ok(_) => return Err(Error::invalid("match", &rec.id, "the id of a spall result")),
        Err(e) => return Err(Error::Store(format!("{}: meta case: {e}", rec.id))),
    };
    let num =
        |k: &str| r[k].as_f64().ok_or_else(|| Error::Store(format!("{}: meta report lacks {k}", rec.id)));
    let (length, area, rho, c) =
        (num("h0_mm")?, num("area_mm2")?, num("rho_eff_g_per_mm3")?, spall.wave_speed_mm_per_ms);
    if !(c.is_finite() && c > 0.0) {
        return Err(Error::invalid("match", &rec.id, "a spall result with a measured wave speed"));
    }
    let specimen = m["specimen"].as_str().unwrap_or("");
    let mut tension: Vec<(String, f64)> = store
        .list(Some("result"))?
        .into_iter()
        .filter(|t| t.meta["specimen"] == specimen && t.meta["case"]["kind"] == "tension")
        .filter_map(|t| t.meta["report"]["peak_stress_mpa"].as_f64().map(|p| (t.id.clone(), p)))
        .collect();
    tension.sort_by(|a, b| a.0.cmp(&b.0));
    let (sigma, sigma_source) = match (tension.first(), sigma_max_mpa) {
        (Some((id, p)), _) => (*p, id.clone()),
        (None, Some(s)) => (s, "flag".to_string()),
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
    let e = rho * c * c;
    let n = d.n;
    let params = Spall1dParams {
        length_mm: length,
        diameter_mm: (4.0 * area / std::f64::consts::PI).sqrt(),
        density_g_per_mm3: rho,
        e_mpa: e,
        sigma_max_mpa: sigma,
        delta_g_per_ms: d.delta_g_per_ms * ((e * rho) / (d.e_mpa * d.density_g_per_mm3)).sqrt(),
        dt_ms: 0.25 * (length / n as f64) / c,
        t_end_ms: case.t_end_ms.unwrap_or(7.0),
        ramp_ms: case.ramp_ms.unwrap_or(0.35),
        v_mm_per_ms: case.v_mm_per_ms.unwrap_or(1.0),
        after_ramp: if case.release.unwrap_or(true) { AfterRamp::Release } else { AfterRamp::Hold },
        ..d
    };
    Ok(Matched { params, sigma_source, spall })
}
