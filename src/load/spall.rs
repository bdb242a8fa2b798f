//! The spall load case on cured cylinders (paper Fig. 4): one end is driven axially by a plate —
//! the particles within one D_max of the bottom end, free sideways — whose velocity ramps
//! linearly to `v_mm_per_ms` over `ramp_ms`; then the plate is released (those particles fly on freely) or
//! holds its speed. The specimen is free otherwise (no walls, no gravity: a bar in flight, as
//! in the 1D model). Virtual strain gauges record the mean axial stress over cross-sections;
//! the run ends at `t_end_ms` with the fragments (connected components of intact bonds) and
//! the crack positions.
//!
//! Cross-section stress: σ(z) = −(1/A) Σ F_z over the touching pairs that straddle the plane z,
//! F the law's normal force on the upper particle (tangential forces are left out); tension
//! positive.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{
    Common, HistoryAxes, LoadCase, Loaded, Param, Progress, Report, Sample, Specimen, broken_between, finite,
    fit_line, marks, read_table, world_of,
};
use crate::checkpoint::Checkpoints;
use crate::cure::{CureParams, check};
use crate::dem::vec3::Vec3;
use crate::dem::{VolumeLaw, World};
use crate::spall1d::{AfterRamp, VelocityProgram};
use crate::specimen::{Mark, State, fragments};
use crate::{Error, Result};

/// A frame of a ParaView time series: time (ms), centres (mm), and a flag per particle that
/// has lost a bond.
pub type Frame = (f64, Vec<Vec3>, Vec<u8>);

/// The parameters as a case file gives them (`None`: the default).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpallSpec {
    ramp_ms: Option<f64>,
    v_mm_per_ms: Option<f64>,
    release: Option<bool>,
    t_end_ms: Option<f64>,
    gauges_mm: Option<Vec<f64>>,
    min_fragment_particles: Option<u32>,
    striker_mass_g: Option<f64>,
}

/// The spall case, resolved (its JSON reads back as this record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spall {
    /// Duration of the plate's velocity ramp, ms. Default 0.355 (the paper's §2 ramp).
    pub ramp_ms: f64,
    /// The plate's speed at the end of the ramp, mm/ms (= m/s). Default 3 (the paper's §2).
    pub v_mm_per_ms: f64,
    /// Release the plate after the ramp (true, default) or keep it at speed.
    pub release: bool,
    /// End time, ms. Default 7.
    pub t_end_ms: f64,
    /// Gauge positions from the loaded end, mm. Default (absent): 20, 40, 60 and 80 % of the
    /// way from the plate zone (one D_max) to the far end.
    pub gauges_mm: Option<Vec<f64>>,
    /// Fragments with fewer particles are debris. Default 10.
    pub min_fragment_particles: u32,
    /// Striker mode: a rigid plate of this mass (g) hits the bottom end at `v_mm_per_ms`,
    /// starting 1 % of d_min below it, and is slowed by the specimen's reaction (no ramp, no
    /// driven layer). Default (absent): the ramped plate.
    pub striker_mass_g: Option<f64>,
}

pub(super) fn parse(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(
        body,
        source,
        |c: SpallSpec| Spall {
            ramp_ms: c.ramp_ms.unwrap_or(0.355),
            v_mm_per_ms: c.v_mm_per_ms.unwrap_or(3.0),
            release: c.release.unwrap_or(true),
            t_end_ms: c.t_end_ms.unwrap_or(7.0),
            gauges_mm: c.gauges_mm,
            min_fragment_particles: c.min_fragment_particles.unwrap_or(10),
            striker_mass_g: c.striker_mass_g,
        },
        Spall::validate,
    )
}

impl Spall {
    fn validate(&self) -> Result<()> {
        check("ramp_ms", self.ramp_ms, "ms", false)?;
        check("v_mm_per_ms", self.v_mm_per_ms, "mm/ms", true)?;
        check("t_end_ms", self.t_end_ms, "ms", true)?;
        if let Some(m) = self.striker_mass_g {
            check("striker_mass_g", m, "g", true)?;
        }
        let g = self.gauges_mm.as_deref().unwrap_or(&[1.0, 2.0]);
        if g.len() < 2 {
            return Err(Error::invalid("gauges_mm", format!("{g:?}"), "at least two gauge positions (mm)"));
        }
        for (k, &z) in g.iter().enumerate() {
            check(&format!("gauges_mm[{k}]"), z, "mm", true)?;
        }
        Ok(())
    }
}

impl LoadCase for Spall {
    fn kind(&self) -> &'static str {
        "spall"
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        vec![
            ("ramp_ms", Param::F64(self.ramp_ms)),
            ("v_mm_per_ms", Param::F64(self.v_mm_per_ms)),
            ("release", Param::U64(self.release.into())),
            ("t_end_ms", Param::F64(self.t_end_ms)),
            ("gauges_mm", Param::F64s(self.gauges_mm.clone().unwrap_or_default())),
            ("min_fragment_particles", Param::U64(self.min_fragment_particles.into())),
            ("striker_mass_g", Param::F64(self.striker_mass_g.unwrap_or(f64::NAN))),
        ]
    }

    fn history_axes(&self) -> HistoryAxes {
        HistoryAxes {
            x_label: "time, ms",
            y_label: "stress at the first gauge, MPa (tension +)",
            x_is_time: true,
        }
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let (state, area) = (on.state, on.area_mm2);
        let mut run = spall_run(
            state,
            on.cure,
            area,
            self,
            on.record_every_ms,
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
        let report = SpallCaseReport {
            common: Common {
                kind: "spall".into(),
                count: state.len(),
                h0_mm: h0,
                area_mm2: area,
                bonds_before: state.bonds().len(),
                broken: run.broken.last().copied().unwrap_or(0),
                ended_by: "t_end_ms".into(),
                t_end_ms: run.t_ms.last().copied().unwrap_or(0.0),
                dt_ms: run.dt_ms,
                steps: run.steps,
                wall_s: start.elapsed().as_secs_f64(),
            },
            rho_eff_g_per_mm3: mass / (area * h0),
            wave_speed_mm_per_ms: r.wave_speed_mm_per_ms,
            fragments: r.fragments.len(),
            largest_fragment_mass_share: r.fragments.first().map_or(0.0, |f| f.mass_g / mass),
            spall: r.clone(),
        };
        Ok(Loaded {
            report: Box::new(report),
            series,
            broken_pairs: run.broken_pairs.clone(),
            x_mm: run.x_mm.clone(),
            marks: run.marks.clone(),
            snapshots: std::mem::take(&mut run.snapshots),
            spall: Some(run),
            resumed_at_step: None,
        })
    }
}

/// What the spall case reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpallCaseReport {
    /// What every case reports.
    #[serde(flatten)]
    pub common: Common,
    /// Effective density mass/(A h0), g/mm³.
    pub rho_eff_g_per_mm3: f64,
    /// The measured wave speed, mm/ms (see [`SpallReport::wave_speed_mm_per_ms`]).
    pub wave_speed_mm_per_ms: Option<f64>,
    /// Fragments with at least `min_fragment_particles`.
    pub fragments: usize,
    /// The largest fragment's share of the mass.
    pub largest_fragment_mass_share: f64,
    /// Gauges, wave speed, fragments and cracks.
    pub spall: SpallReport,
}

impl Report for SpallCaseReport {
    fn common(&self) -> &Common {
        &self.common
    }
    fn summary(&self, of: &str) -> String {
        format!(
            "spall of {of}: {} fragments, {} crack planes, {} bonds broken",
            self.fragments,
            self.spall.crack_positions_mm.len(),
            self.common.broken
        )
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
    /// Arrival time of the compressive front at each gauge (its stress change from rest first
    /// reaches half of the smallest of the gauges' largest compressions, one threshold for
    /// all), ms.
    pub arrival_ms: Vec<Option<f64>>,
    /// The wave speed: the slope of gauge position against arrival time (least squares), mm/ms
    /// (absent with fewer than two arrivals).
    pub wave_speed_mm_per_ms: Option<f64>,
    /// Fragments with at least `min_fragment_particles`, largest first.
    pub fragments: Vec<FragmentReport>,
    /// Particles in debris (smaller pieces).
    pub debris_particles: usize,
    /// Crack planes: clusters of broken bonds along the axis (a gap of more than D_max starts a
    /// new one), their mean position from the loaded end, mm.
    pub crack_positions_mm: Vec<f64>,
    /// Bonds broken in each of those clusters.
    pub crack_bonds: Vec<usize>,
    /// Striker mode: the plate's velocity at the end, mm/ms (absent otherwise).
    pub striker_v_end_mm_per_ms: Option<f64>,
    /// When the first bond broke, ms (absent: none broke).
    pub first_crack_ms: Option<f64>,
    /// Where, from the loaded end, mm.
    pub first_crack_mm: Option<f64>,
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
    pub frames: Vec<Frame>,
    /// The run's snapshots, if it recorded.
    #[serde(skip)]
    pub snapshots: Vec<crate::dem::Snapshot>,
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

/// Runs the spall case on the cured `state` (cured with `cure`) of cross-section `area` (mm²).
fn spall_run(
    state: &State,
    cure: &CureParams,
    area: f64,
    c: &Spall,
    record_every_ms: Option<f64>,
    progress: &mut dyn FnMut(f64, u64),
    ckpt: &mut dyn Checkpoints,
) -> Result<SpallRun> {
    let n = state.len();
    let (ramp, v, release, t_end) = (c.ramp_ms, c.v_mm_per_ms, c.release, c.t_end_ms);
    let min_frag = c.min_fragment_particles as usize;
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
    let mut world = world_of(state, cure, record_every_ms)?;
    world.set_walls(&[])?;
    world.params.gravity = [0.0; 3];
    let plate: Vec<bool> = (0..n).map(|k| state.x_mm[k][2] - state.d_mm[k] / 2.0 < bottom + d_max).collect();
    let dt = world.params.dt_ms;
    let steps = (t_end / dt).ceil() as u64;
    // Samples every 0.005 ms, or every 1/40 of the a-priori transit where that is shorter (a
    // stiff material's front crosses the gauges in a few µs).
    let sample_ms = (cure.transit_ms(length, &state.d_mm, &state.m_g) / 40.0).min(0.005);
    let every = ((sample_ms / dt).round() as u64).max(1);
    let planes_rel: Vec<f64> = (1..40).map(|k| length * k as f64 / 40.0).collect();
    let planes: Vec<f64> = planes_rel.iter().map(|z| bottom + z).collect();
    let gauge_abs: Vec<f64> = gauges.iter().map(|z| bottom + z).collect();
    let bonds0 = state.bonds();
    // The gauges at rest: the cured state's own stresses (tangential forces are left out of the
    // sections, so a free specimen's normal forces need not sum to zero).
    let at_rest = sections(&world, &gauge_abs, area);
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
            wave_speed_mm_per_ms: None,
            fragments: Vec::new(),
            debris_particles: 0,
            crack_positions_mm: Vec::new(),
            crack_bonds: Vec::new(),
            striker_v_end_mm_per_ms: None,
            first_crack_ms: None,
            first_crack_mm: None,
        },
        broken_pairs: Vec::new(),
        x_mm: Vec::new(),
        fragment_of: Vec::new(),
        marks: Vec::new(),
        frames: Vec::new(),
        snapshots: Vec::new(),
        steps,
        dt_ms: dt,
    };
    let frame_every = (steps / 20).max(1);
    let mut released = false;
    let after = if release { AfterRamp::Release } else { AfterRamp::Hold };
    let program = VelocityProgram { v_mm_per_ms: v, ramp_ms: ramp, after };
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
    if let (None, 1, Some(v0)) = (striker, first, program.at(0.0)) {
        // The state at t = 0: a kick (a ramp of 0, released) moves off at V.
        world.drive_axial(&plate, v0);
    }
    for step in first..=steps {
        if ckpt.due(step) {
            ckpt.save(step, &(&world, &out, released, striker, step))?;
        }
        let t = step as f64 * dt;
        if striker.is_none() {
            match program.during(t - dt, t) {
                // The plate drives the end axially only: sideways its particles move freely, as
                // the bar's own material does (paper Fig. 4, and the 1D model it is set beside).
                // It is released when the 1D chain's driven segment is (docs/SPALL1D.md).
                Some(vp) => world.drive_axial(&plate, vp),
                None if !released => {
                    world.release(&plate, cure.rotations);
                    released = true;
                }
                None => {}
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
            if broken > 0 && out.report.first_crack_ms.is_none() {
                let first = broken_between(&bonds0, &world);
                let x = world.bodies();
                let z: f64 =
                    first.iter().map(|&(i, j)| 0.5 * (x[i as usize].x[2] + x[j as usize].x[2])).sum::<f64>()
                        / first.len().max(1) as f64;
                out.report.first_crack_ms = Some(t);
                out.report.first_crack_mm = Some(z - bottom);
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
            for (i, j) in broken_between(&bonds0, &world) {
                flag[i as usize] = 1;
                flag[j as usize] = 1;
            }
            out.frames.push((t, world.bodies().iter().map(|b| b.x).collect(), flag));
        }
    }
    if let Some((_, vs)) = striker {
        out.report.striker_v_end_mm_per_ms = Some(vs);
    }
    // Wave speed from the compressive front's arrival at the gauges: the first time each
    // gauge's stress change from rest reaches one threshold, half of the smallest of the gauges'
    // largest compressions. Behind the front of a ramp the stress grows alike at every gauge, so
    // one threshold is reached the same time after the front everywhere, however the
    // quasi-static compression falls off along the bar.
    let worst: Vec<f64> = (0..gauges.len())
        .map(|g| out.gauge_mpa.iter().map(|s| s[g] - at_rest[g]).fold(0.0f64, f64::min))
        .collect();
    let threshold = 0.5 * worst.iter().copied().filter(|&w| w < 0.0).fold(f64::NEG_INFINITY, f64::max);
    out.report.arrival_ms = (0..gauges.len())
        .map(|g| {
            if worst[g] >= 0.0 {
                return None;
            }
            let mut rows = out.t_ms.iter().zip(&out.gauge_mpa);
            rows.find(|(_, s)| s[g] - at_rest[g] <= threshold).map(|(t, _)| *t)
        })
        .collect();
    let pts: Vec<(f64, f64)> =
        out.report.arrival_ms.iter().zip(&gauges).filter_map(|(t, z)| t.map(|t| (t, *z))).collect();
    out.report.wave_speed_mm_per_ms = finite(fit_line(&pts, 2).0);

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
    let broken_pairs = broken_between(&bonds0, &world);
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
    let marks = marks(n, &broken_pairs, &plate);
    out.broken_pairs = broken_pairs;
    out.x_mm = end.x_mm;
    out.fragment_of = fragment_of;
    out.marks = marks;
    out.snapshots = world.take_snapshots();
    Ok(out)
}
