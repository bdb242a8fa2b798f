//! Cyclic loading: strain-controlled loading to each amplitude in turn, then unloading until
//! the stress is gone; each cycle reports its peak, its unloading modulus and the strain left.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::axial::{AxialReport, finish_axial};
use super::rig::Rig;
use super::{
    Common, LoadCase, Loaded, Loading, Param, Peak, Progress, Report, Sample, Specimen, finite, fit_line,
    read_table, scale_free_speed, z_extent,
};
use crate::checkpoint::Checkpoints;
use crate::cure::check;
use crate::{Error, Result};

/// The direction of cyclic loading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Shortening.
    Compression,
    /// Elongation.
    Tension,
}

/// The parameters as a case file gives them (`None`: the default).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CyclicSpec {
    direction: Option<Direction>,
    amplitudes: Option<Vec<f64>>,
    transits_per_bond_strain: Option<f64>,
    strain_rate_per_ms: Option<f64>,
    loading: Option<Loading>,
}

/// Cyclic loading, resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cyclic {
    /// `"compression"` (default) or `"tension"`.
    pub direction: Direction,
    /// The strain amplitudes of the cycles, in order. Default [0.005, 0.01, 0.02, 0.03].
    pub amplitudes: Vec<f64>,
    /// The rate free of scale, as for compression and tension: one bond strain in this many wave
    /// transits. Default 50 in compression, 300 in tension.
    pub transits_per_bond_strain: f64,
    /// Strain rate of loading and unloading instead, 1/ms. Default: none.
    pub strain_rate_per_ms: Option<f64>,
    /// `"lubricated"` (default) or `"glued"` platens (see [`Loading`]).
    pub loading: Loading,
}

pub(super) fn parse(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(
        body,
        source,
        |c: CyclicSpec| {
            let direction = c.direction.unwrap_or(Direction::Compression);
            let transits = if direction == Direction::Compression { 50.0 } else { 300.0 };
            Cyclic {
                direction,
                amplitudes: c.amplitudes.unwrap_or_else(|| vec![0.005, 0.01, 0.02, 0.03]),
                transits_per_bond_strain: c.transits_per_bond_strain.unwrap_or(transits),
                strain_rate_per_ms: c.strain_rate_per_ms,
                loading: c.loading.unwrap_or(Loading::Lubricated),
            }
        },
        Cyclic::validate,
    )
}

impl Cyclic {
    fn validate(&self) -> Result<()> {
        check("transits_per_bond_strain", self.transits_per_bond_strain, "", true)?;
        if let Some(rate) = self.strain_rate_per_ms {
            check("strain_rate_per_ms", rate, "1/ms", true)?;
        }
        if self.loading == Loading::Plates {
            return Err(Error::invalid("loading", "plates", "glued or lubricated platens in cyclic loading"));
        }
        if self.amplitudes.is_empty() {
            return Err(Error::invalid("amplitudes", "[]", "at least one strain amplitude"));
        }
        for (k, &a) in self.amplitudes.iter().enumerate() {
            if !(a > 0.0 && a <= 0.5) {
                return Err(Error::invalid_at("amplitudes", k, a, "a strain in (0, 0.5]"));
            }
        }
        Ok(())
    }
}

/// One cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// Its index.
    pub stage: u32,
    /// The strain amplitude.
    pub amplitude: f64,
    /// The largest axial stress of the cycle's loading branch, MPa.
    pub peak_stress_mpa: f64,
    /// The strain there (the amplitude).
    pub strain_at_peak: f64,
    /// The modulus of the first 30 % of the unloading, MPa.
    pub unloading_modulus_mpa: Option<f64>,
    /// That modulus over the first cycle's (stiffness degradation).
    pub stiffness_ratio: Option<f64>,
    /// The strain left when the stress is gone after unloading.
    pub residual_strain: f64,
    /// Bonds broken since the start, at the end of the cycle.
    pub broken: u64,
}

/// What a cyclic case reports: the whole history's axial figures and each cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CyclicReport {
    /// Peak, modulus and the rest over the whole history.
    #[serde(flatten)]
    pub axial: AxialReport,
    /// The residual strain after the last cycle.
    pub residual_strain: Option<f64>,
    /// One entry per cycle.
    pub stages: Vec<Cycle>,
}

impl Report for CyclicReport {
    fn common(&self) -> &Common {
        &self.axial.common
    }
    fn summary(&self, of: &str) -> String {
        format!("{}, {} cycles", self.axial.summary(of), self.stages.len())
    }
    fn peak(&self) -> Option<Peak> {
        self.axial.peak()
    }
}

/// A cyclic case in progress, as checkpoints keep it.
#[derive(Serialize, Deserialize)]
struct Cycling {
    rig: Rig,
    series: Vec<Sample>,
    stages: Vec<Cycle>,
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

impl LoadCase for Cyclic {
    fn kind(&self) -> &'static str {
        "cyclic"
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        vec![
            ("tension", Param::U64((self.direction == Direction::Tension).into())),
            ("amplitudes", Param::F64s(self.amplitudes.clone())),
            ("transits_per_bond_strain", Param::F64(self.transits_per_bond_strain)),
            ("strain_rate_per_ms", Param::F64(self.strain_rate_per_ms.unwrap_or(f64::NAN))),
            ("loading", self.loading.param()),
        ]
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let state = on.state;
        let compression = self.direction != Direction::Tension;
        let rate = self.strain_rate_per_ms.unwrap_or_else(|| {
            let (bottom, top) = z_extent(state);
            scale_free_speed(on, self.transits_per_bond_strain) / (top - bottom)
        });
        let amps = &self.amplitudes;
        let total: f64 = amps.iter().sum::<f64>() * 2.0;
        let mut cy = match ckpt.resume::<Cycling>() {
            Some(saved) => saved,
            None => {
                let rig = Rig::new(
                    state,
                    on.cure,
                    on.area_mm2,
                    self.loading,
                    compression,
                    0.0,
                    on.record_every_ms,
                )?;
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
                            let f =
                                (cy.series.len() as f64 * every as f64 * rig.dt() * rate / total).min(1.0);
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
            cy.stages.push(Cycle {
                stage: k as u32,
                amplitude: amp,
                // The largest stress of this cycle's loading branch (which ends at `turn`).
                peak_stress_mpa: series[..=turn]
                    .iter()
                    .rev()
                    .take_while(|s| s.stage == k as u32)
                    .map(|s| s.stress_mpa)
                    .fold(f64::NEG_INFINITY, f64::max),
                strain_at_peak: amp,
                unloading_modulus_mpa: finite(modulus),
                stiffness_ratio: finite(modulus / cy.first_modulus),
                residual_strain: residual,
                broken: rig.world.diagnostics().broken,
            });
            (cy.k, cy.started) = (k + 1, false);
        }
        let (axial, out) = finish_axial(state, cy.rig, cy.series, "cyclic", "amplitudes", start);
        let residual_strain = cy.stages.last().map(|s| s.residual_strain);
        Ok(out.with(Box::new(CyclicReport { axial, residual_strain, stages: cy.stages })))
    }
}
