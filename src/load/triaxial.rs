//! The triaxial test: lateral walls servo-controlled to a confining stress, then axial
//! compression with the servo running; one run per confining stress, each from the cured state.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::axial::{AxialReport, finish_axial};
use super::gauge::moduli;
use super::rig::{Monotonic, Rig};
use super::{
    Common, LoadCase, Loaded, Loading, Param, Peak, Progress, Report, Sample, Specimen, check_end, finite,
    read_table, scale_free_speed, z_extent,
};
use crate::checkpoint::Checkpoints;
use crate::cure::check;
use crate::dem::{Tangential, Wall};
use crate::{Error, Result};

/// The parameters as a case file gives them (`None`: the default).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct TriaxialSpec {
    confining_mpa: Option<Vec<f64>>,
    transits_per_bond_strain: Option<f64>,
    strain_rate_per_ms: Option<f64>,
    confine_transits: Option<f64>,
    confine_ms: Option<f64>,
    max_strain: Option<f64>,
    stop_fraction: Option<f64>,
}

/// A triaxial test, resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Triaxial {
    /// Confining stresses, one run each, MPa. Default [0.0, 0.05, 0.1].
    pub confining_mpa: Vec<f64>,
    /// The axial rate free of scale, as for compression: one bond strain in this many wave
    /// transits. Default 50.
    pub transits_per_bond_strain: f64,
    /// Axial strain rate instead, 1/ms. Default: none.
    pub strain_rate_per_ms: Option<f64>,
    /// Time to bring the confinement up before the axial loading, wave transits of the height.
    /// Default 25.
    pub confine_transits: f64,
    /// … or in ms instead. Default: none.
    pub confine_ms: Option<f64>,
    /// Each run ends at this axial strain … Default 0.06.
    pub max_strain: f64,
    /// … or when, past the peak, the stress has fallen to this fraction of it. Default 0.8.
    pub stop_fraction: f64,
}

pub(super) fn parse(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(
        body,
        source,
        |t: TriaxialSpec| Triaxial {
            confining_mpa: t.confining_mpa.unwrap_or_else(|| vec![0.0, 0.05, 0.1]),
            transits_per_bond_strain: t.transits_per_bond_strain.unwrap_or(50.0),
            strain_rate_per_ms: t.strain_rate_per_ms,
            confine_transits: t.confine_transits.unwrap_or(25.0),
            confine_ms: t.confine_ms,
            max_strain: t.max_strain.unwrap_or(0.06),
            stop_fraction: t.stop_fraction.unwrap_or(0.8),
        },
        Triaxial::validate,
    )
}

impl Triaxial {
    fn validate(&self) -> Result<()> {
        check("transits_per_bond_strain", self.transits_per_bond_strain, "", true)?;
        if let Some(rate) = self.strain_rate_per_ms {
            check("strain_rate_per_ms", rate, "1/ms", true)?;
        }
        check("confine_transits", self.confine_transits, "", true)?;
        if let Some(ms) = self.confine_ms {
            check("confine_ms", ms, "ms", true)?;
        }
        check_end(self.max_strain, self.stop_fraction)?;
        if self.confining_mpa.is_empty() {
            return Err(Error::invalid("confining_mpa", "[]", "at least one confining stress"));
        }
        for (k, &c) in self.confining_mpa.iter().enumerate() {
            check(&format!("confining_mpa[{k}]"), c, "MPa", false)?;
        }
        Ok(())
    }
}

/// One run of a triaxial test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriaxialRun {
    /// Its index.
    pub stage: u32,
    /// The confining stress, MPa.
    pub confining_mpa: f64,
    /// The largest axial stress, MPa.
    pub peak_stress_mpa: f64,
    /// The gauges' axial strain there, from the start of the run.
    pub strain_at_peak: Option<f64>,
    /// The platen strain there.
    pub strain_at_peak_platen: f64,
    /// The gauges' secant modulus between 10 % and a third of the peak, MPa.
    pub loading_modulus_mpa: Option<f64>,
    /// Bonds broken since the start, at the end of the run.
    pub broken: u64,
}

/// What a triaxial test reports: the last run's axial figures and each run's peak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TriaxialReport {
    /// The last run's peak, modulus and the rest.
    #[serde(flatten)]
    pub axial: AxialReport,
    /// One entry per confining stress (peak stress against confinement).
    pub stages: Vec<TriaxialRun>,
}

impl Report for TriaxialReport {
    fn common(&self) -> &Common {
        &self.axial.common
    }
    fn summary(&self, of: &str) -> String {
        format!("{}, {} confinements", self.axial.summary(of), self.stages.len())
    }
    fn peak(&self) -> Option<Peak> {
        self.axial.peak()
    }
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
    stages: Vec<TriaxialRun>,
    ended: String,
    /// Steps over all runs.
    steps: u64,
}

/// The lateral servo of a triaxial run: each of the four walls moves along its normal at up to
/// `v_max`, in proportion to the error of its pressure against `sigma3`.
fn servo(rig: &mut Rig, sigma3: f64, v_max: f64, (x0, x1, y0, y1): (f64, f64, f64, f64)) -> Result<()> {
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

impl LoadCase for Triaxial {
    fn kind(&self) -> &'static str {
        "triaxial"
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        vec![
            ("confining_mpa", Param::F64s(self.confining_mpa.clone())),
            ("transits_per_bond_strain", Param::F64(self.transits_per_bond_strain)),
            ("strain_rate_per_ms", Param::F64(self.strain_rate_per_ms.unwrap_or(f64::NAN))),
            ("confine_transits", Param::F64(self.confine_transits)),
            ("confine_ms", Param::F64(self.confine_ms.unwrap_or(f64::NAN))),
            ("max_strain", Param::F64(self.max_strain)),
            ("stop_fraction", Param::F64(self.stop_fraction)),
        ]
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let (state, cure) = (on.state, on.cure);
        let (bottom, top) = z_extent(state);
        let rate = self
            .strain_rate_per_ms
            .unwrap_or_else(|| scale_free_speed(on, self.transits_per_bond_strain) / (top - bottom));
        let confine_ms = self.confine_ms.unwrap_or_else(|| {
            self.confine_transits * cure.transit_ms(top - bottom, &state.d_mm, &state.m_g)
        });
        let (max_strain, stop) = (self.max_strain, self.stop_fraction);
        let confining = &self.confining_mpa;
        // The lateral walls: the four faces of the specimen's bounding box.
        let ((x_lo, x_hi), (y_lo, y_hi)) = (state.extent(0), state.extent(1));
        let bounds = (x_lo, x_hi, y_lo, y_hi);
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
            // Snapshots of the last confining stage only.
            let record = if tx.k + 1 == confining.len() { on.record_every_ms } else { None };
            if ckpt.due(tx.steps) {
                ckpt.save(tx.steps, &tx)?;
            }
            let (k, sigma3) = (tx.k, confining[tx.k]);
            let Some(rig) = tx.rig.as_mut() else {
                let mut rig = Rig::new(state, cure, on.area_mm2, Loading::Lubricated, true, 0.0, record)?;
                rig.stage = k as u32;
                if sigma3 > 0.0 {
                    rig.world.set_walls(&[
                        Wall::plane([x0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                        Wall::plane([x1, 0.0, 0.0], [-1.0, 0.0, 0.0]),
                        Wall::plane([0.0, y0, 0.0], [0.0, 1.0, 0.0]),
                        Wall::plane([0.0, y1, 0.0], [0.0, -1.0, 0.0]),
                    ])?;
                    rig.world.set_wall_tangential(Tangential {
                        zeta_t: cure.damping_ratio_t,
                        ..Default::default()
                    })?;
                }
                tx.confine_left = (confine_ms / rig.dt()).ceil() as u64;
                tx.rig = Some(rig);
                continue;
            };
            // The servo's top speed is twice the axial platen speed.
            let speed = rate * rig.h0;
            let mut servo = |rig: &mut Rig| servo(rig, sigma3, 2.0 * speed, bounds);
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
            let Some(ended) = branch.advance(rig, &mut tx.series, progress, Some(&mut servo))? else {
                continue;
            };
            let b = moduli(&tx.series[tx.first..], true);
            let at = tx.series[tx.first + b.peak_k];
            tx.stages.push(TriaxialRun {
                stage: k as u32,
                confining_mpa: sigma3,
                peak_stress_mpa: at.stress_mpa,
                strain_at_peak: finite(at.gauge_strain - tx.series[tx.first].gauge_strain),
                strain_at_peak_platen: at.strain,
                loading_modulus_mpa: finite(b.e_gauge),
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
        let (axial, mut out) = finish_axial(state, rig, tail, "triaxial", &tx.ended, start);
        out.set_series(tx.series);
        Ok(out.with(Box::new(TriaxialReport { axial, stages: tx.stages })))
    }
}
