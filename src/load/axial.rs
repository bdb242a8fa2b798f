//! Uniaxial compression between platens and uniaxial tension with the end layers glued to
//! grips: displacement-controlled to a strain, or past the peak until the stress has fallen to
//! a fraction of it.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::gauge::moduli;
use super::rig::{Monotonic, Rig};
use super::{
    Common, LoadCase, Loaded, Param, Peak, Progress, Report, Sample, Specimen, broken_between, check_end,
    finite, marks, read_table, scale_free_speed,
};
use crate::checkpoint::Checkpoints;
use crate::cure::check;
use crate::specimen::State;
use crate::{Error, Result};

/// How a compression load is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loading {
    /// The end layers move rigidly with the platens (fully rough platens, which confine the
    /// ends).
    Glued,
    /// The particles within one D_max of each end move axially with the platens (grips) and
    /// freely sideways (bonded, lubricated platens; the white zone of the paper's Fig. 9).
    Lubricated,
    /// Rigid wall plates with Coulomb friction `mu_plate` (compression only); their contacts
    /// with the rough end faces seat gradually (the volume law's wall contact stiffens with the
    /// overlap), which gives a toe at the start of the curve.
    Plates,
}

impl Loading {
    /// Its recipe value: glued 0, lubricated 1, plates 2.
    pub(super) fn param(self) -> Param {
        Param::F64(match self {
            Loading::Glued => 0.0,
            Loading::Lubricated => 1.0,
            Loading::Plates => 2.0,
        })
    }
}

/// The parameters of compression and tension as a case file gives them (`None`: the default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxialSpec {
    transits_per_bond_strain: Option<f64>,
    strain_rate_per_ms: Option<f64>,
    platen_speed_mm_per_ms: Option<f64>,
    start_strain: Option<f64>,
    start_bond_strains: Option<f64>,
    settle_peaks: Option<u32>,
    loading: Option<Loading>,
    mu_plate: Option<f64>,
    max_strain: Option<f64>,
    stop_fraction: Option<f64>,
    stop_bond_strains_past_peak: Option<f64>,
}

/// Compression or tension, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axial {
    /// Compression (true) or tension (false); the kind, not a field.
    #[serde(skip)]
    pub compression: bool,
    /// The loading rate free of scale: the platens move one bond strain (h0 √(2κ/3), see
    /// [`crate::cure::CureParams::bond_strain`]) in this many wave transits h0/c of the chain
    /// wave speed c, so the speed is √(2κ/3) c / n whatever k, κ or the height. The number of
    /// transits to a strain ε is ε c / speed, independent of h0 (the peak's, at the measured
    /// wave speed, is `transits_to_peak`). Default 50 for compression, 300 for tension
    /// (docs/LOAD_CASES.md, "Loading rate").
    pub transits_per_bond_strain: f64,
    /// Nominal strain rate instead: platen (grip) speed over the initial length, 1/ms. Default:
    /// none.
    pub strain_rate_per_ms: Option<f64>,
    /// Platen (grip) speed instead, mm/ms. Default: none.
    pub platen_speed_mm_per_ms: Option<f64>,
    /// Nominal strain over which the platens accelerate linearly from rest to full speed; a
    /// sudden start rings the specimen (its stress oscillates with the period of two axial
    /// transits, which on tall specimens can look like a peak). Default: 2 % of `max_strain`.
    pub start_strain: f64,
    /// The start in bond strains (√(2κ/3), as in `transits_per_bond_strain`), which then takes
    /// the place of `start_strain`: free of scale, as the rate is (docs/LOAD_CASES.md, "Loading
    /// rate"). Default: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_bond_strains: Option<f64>,
    /// Before loading, the specimen is brought to rest with the platens held: kinetic damping
    /// (every free velocity set to zero at each peak of the kinetic energy) for this many peaks.
    /// A cured specimen still rings from its stripping. Default 20; 0 loads it as it is.
    pub settle_peaks: u32,
    /// How the load is applied (see [`Loading`]). Default lubricated.
    pub loading: Loading,
    /// Coulomb friction μ between the specimen and the compression plates (`loading =
    /// "plates"`). Default 0.
    pub mu_plate: f64,
    /// The run ends at this nominal strain. Default 0.06 (compression), 0.01 (tension).
    pub max_strain: f64,
    /// … or once, past the peak and with bonds breaking, the stress has fallen to this fraction
    /// of the peak. Default 0.7 (compression), 0.5 (tension).
    pub stop_fraction: f64,
    /// … or once, with bonds breaking since the peak, the platen strain has gone this many bond
    /// strains (√(2κ/3), as in `transits_per_bond_strain`) past the strain of the peak without
    /// a higher stress: the end of a flat top, where the stress falls too slowly for
    /// `stop_fraction` (docs/LOAD_CASES.md, "Where the compression stops"). Default: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_bond_strains_past_peak: Option<f64>,
}

impl Axial {
    fn resolve(a: AxialSpec, compression: bool) -> Self {
        let (transits, max_strain, stop) = if compression { (50.0, 0.06, 0.7) } else { (300.0, 0.01, 0.5) };
        let max_strain = a.max_strain.unwrap_or(max_strain);
        Self {
            compression,
            transits_per_bond_strain: a.transits_per_bond_strain.unwrap_or(transits),
            strain_rate_per_ms: a.strain_rate_per_ms,
            platen_speed_mm_per_ms: a.platen_speed_mm_per_ms,
            start_strain: a.start_strain.unwrap_or(0.02 * max_strain),
            start_bond_strains: a.start_bond_strains,
            settle_peaks: a.settle_peaks.unwrap_or(20),
            loading: a.loading.unwrap_or(Loading::Lubricated),
            mu_plate: a.mu_plate.unwrap_or(0.0),
            max_strain,
            stop_fraction: a.stop_fraction.unwrap_or(stop),
            stop_bond_strains_past_peak: a.stop_bond_strains_past_peak,
        }
    }

    fn validate(&self) -> Result<()> {
        if !self.compression && self.loading == Loading::Plates {
            return Err(Error::invalid("loading", "plates", "glued or lubricated grips in tension"));
        }
        check("transits_per_bond_strain", self.transits_per_bond_strain, "", true)?;
        if let Some(rate) = self.strain_rate_per_ms {
            check("strain_rate_per_ms", rate, "1/ms", true)?;
        }
        if let Some(speed) = self.platen_speed_mm_per_ms {
            check("platen_speed_mm_per_ms", speed, "mm/ms", true)?;
        }
        check("mu_plate", self.mu_plate, "", false)?;
        check_end(self.max_strain, self.stop_fraction)?;
        if let Some(n) = self.stop_bond_strains_past_peak {
            check("stop_bond_strains_past_peak", n, "bond strains", true)?;
        }
        let start = self.start_strain;
        if !(start >= 0.0 && start < self.max_strain) {
            return Err(Error::invalid("start_strain", start, "a strain ≥ 0 below max_strain"));
        }
        if let Some(n) = self.start_bond_strains {
            check("start_bond_strains", n, "bond strains", false)?;
        }
        Ok(())
    }
}

pub(super) fn parse_compression(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(body, source, |a| Axial::resolve(a, true), Axial::validate)
}

pub(super) fn parse_tension(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(body, source, |a| Axial::resolve(a, false), Axial::validate)
}

impl LoadCase for Axial {
    fn kind(&self) -> &'static str {
        if self.compression { "compression" } else { "tension" }
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        let mut fields = vec![
            ("transits_per_bond_strain", Param::F64(self.transits_per_bond_strain)),
            ("strain_rate_per_ms", Param::F64(self.strain_rate_per_ms.unwrap_or(f64::NAN))),
            ("platen_speed_mm_per_ms", Param::F64(self.platen_speed_mm_per_ms.unwrap_or(f64::NAN))),
            ("start_strain", Param::F64(self.start_strain)),
            ("settle_peaks", Param::U64(self.settle_peaks.into())),
            ("loading", self.loading.param()),
            ("mu_plate", Param::F64(self.mu_plate)),
            ("max_strain", Param::F64(self.max_strain)),
            ("stop_fraction", Param::F64(self.stop_fraction)),
        ];
        // Only where given, so that the cases without them keep their ids.
        if let Some(n) = self.stop_bond_strains_past_peak {
            fields.push(("stop_bond_strains_past_peak", Param::F64(n)));
        }
        if let Some(n) = self.start_bond_strains {
            fields.push(("start_bond_strains", Param::F64(n)));
        }
        fields
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let (state, a) = (on.state, self);
        /// The whole state at the top of a step, as checkpoints keep it.
        type Axing = (Rig, Vec<Sample>, Monotonic);
        let (mut rig, mut series, mut branch) = match ckpt.resume::<Axing>() {
            Some(saved) => saved,
            None => {
                let mut rig = Rig::new(
                    state,
                    on.cure,
                    on.area_mm2,
                    a.loading,
                    a.compression,
                    a.mu_plate,
                    on.record_every_ms,
                )?;
                let speed = match (a.strain_rate_per_ms, a.platen_speed_mm_per_ms) {
                    (Some(rate), _) => rate * rig.h0,
                    (None, Some(speed)) => speed,
                    (None, None) => scale_free_speed(on, a.transits_per_bond_strain),
                };
                let end = (a.max_strain, a.stop_fraction);
                let start_strain = match a.start_bond_strains {
                    Some(n) => {
                        let strain = n * on.cure.bond_strain();
                        if strain >= a.max_strain {
                            return Err(Error::invalid(
                                "start_bond_strains",
                                n,
                                format!(
                                    "a start below max_strain = {} (one bond strain is {:e})",
                                    a.max_strain,
                                    on.cure.bond_strain()
                                ),
                            ));
                        }
                        strain
                    }
                    None => a.start_strain,
                };
                let transit = on.cure.transit_ms(rig.h0, &on.state.d_mm, &on.state.m_g);
                let (series, mut branch) =
                    Monotonic::begin(&mut rig, (a.settle_peaks, transit), speed, start_strain, end)?;
                branch.past_peak = a.stop_bond_strains_past_peak.map(|n| n * on.cure.bond_strain());
                (rig, series, branch)
            }
        };
        let ended_by = branch.run(&mut rig, &mut series, progress, ckpt)?;
        let (report, out) = finish_axial(state, rig, series, self.kind(), ended_by, start);
        Ok(out.with(Box::new(report)))
    }
}

/// What compression and tension report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxialReport {
    /// What every case reports.
    #[serde(flatten)]
    pub common: Common,
    /// Peak stress, MPa.
    pub peak_stress_mpa: f64,
    /// Gauge strain at the peak (the middle third's; docs/LOAD_CASES.md, "Measurement").
    pub strain_at_peak: Option<f64>,
    /// Platen (grip) strain Δh/h0 at the peak.
    pub strain_at_peak_platen: f64,
    /// Secant modulus from the gauges between 10 % and a third of the peak stress, MPa.
    pub e_mpa: Option<f64>,
    /// R² of the gauges' stress–strain line over that band.
    pub r2_linear: Option<f64>,
    /// Initial tangent modulus from the gauges, below 10 % of the peak, MPa.
    pub e_initial_mpa: Option<f64>,
    /// The secant modulus over the same band from the platen strain, MPa.
    pub e_platen_mpa: Option<f64>,
    /// Poisson ratio: lateral over axial gauge strain over the band (positive when the section
    /// widens in compression or narrows in tension).
    pub poisson_ratio: Option<f64>,
    /// Particles the gauges follow.
    pub gauge_particles: usize,
    /// Bonds broken up to the peak.
    pub broken_at_peak: u64,
    /// Effective density mass/(A h0), g/mm³.
    pub rho_eff_g_per_mm3: f64,
    /// Wave speed √(E/ρ_eff) with the gauges' E, mm/ms (= m/s).
    pub wave_speed_mm_per_ms: Option<f64>,
    /// Time to the peak over the wave transit time h0/c (quasi-static if ≥ 100).
    pub transits_to_peak: Option<f64>,
}

impl Report for AxialReport {
    fn common(&self) -> &Common {
        &self.common
    }
    fn summary(&self, of: &str) -> String {
        let or_nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
        format!(
            "{} of {of}: peak {:.4} MPa at strain {:.3} ‰ (gauges), E {:.1} MPa (gauges), ν {:.3}, {} bonds broken",
            self.common.kind,
            self.peak_stress_mpa,
            1000.0 * or_nan(self.strain_at_peak),
            or_nan(self.e_mpa),
            or_nan(self.poisson_ratio),
            self.common.broken
        )
    }
    fn peak(&self) -> Option<Peak> {
        let strain = self.strain_at_peak.unwrap_or(self.strain_at_peak_platen);
        Some(Peak { stress_mpa: self.peak_stress_mpa, strain, e_mpa: self.e_mpa })
    }
}

/// The outputs of an axial run but its report: the rig's end state, marks and broken bonds.
pub(super) struct Ended {
    series: Vec<Sample>,
    broken_pairs: Vec<(u32, u32)>,
    x_mm: Vec<crate::dem::vec3::Vec3>,
    marks: Vec<crate::specimen::Mark>,
    snapshots: Vec<crate::dem::Snapshot>,
}

impl Ended {
    /// The outputs with `report`.
    pub(super) fn with(self, report: Box<dyn Report>) -> Loaded {
        Loaded {
            report,
            series: self.series,
            broken_pairs: self.broken_pairs,
            x_mm: self.x_mm,
            marks: self.marks,
            spall: None,
            resumed_at_step: None,
            snapshots: self.snapshots,
        }
    }

    /// The history, for a case that reports on a part of it.
    pub(super) fn set_series(&mut self, series: Vec<Sample>) {
        self.series = series;
    }
}

/// The report and outputs of an axial run on `state` that ended in `rig` with `series`.
pub(super) fn finish_axial(
    state: &State,
    mut rig: Rig,
    series: Vec<Sample>,
    kind: &str,
    ended_by: &str,
    start: Instant,
) -> (AxialReport, Ended) {
    let b = moduli(&series, rig.compression);
    let at_peak = series[b.peak_k];
    let mass: f64 = state.m_g.iter().sum();
    let rho = mass / (rig.area * rig.h0);
    let c = (b.e_gauge / rho).sqrt();
    let broken_pairs = broken_between(&state.bonds(), &rig.world);
    let last = *series.last().unwrap_or(&at_peak);
    let n = state.len();
    let report = AxialReport {
        common: rig.common(kind, (n, state.bonds().len()), rig.area, (ended_by, last.t_ms), start),
        peak_stress_mpa: at_peak.stress_mpa,
        strain_at_peak: finite(at_peak.gauge_strain - series[0].gauge_strain),
        strain_at_peak_platen: at_peak.strain,
        e_mpa: finite(b.e_gauge),
        r2_linear: finite(b.r2),
        e_initial_mpa: finite(b.e_initial),
        e_platen_mpa: finite(b.e_platen),
        poisson_ratio: finite(b.poisson),
        gauge_particles: rig.gauges.len(),
        broken_at_peak: at_peak.broken,
        rho_eff_g_per_mm3: rho,
        wave_speed_mm_per_ms: finite(c),
        transits_to_peak: finite(at_peak.t_ms * c / rig.h0),
    };
    let x_mm = rig.world.bodies().iter().map(|b| b.x).collect();
    let snapshots = rig.world.take_snapshots();
    let ended =
        Ended { series, marks: marks(n, &broken_pairs, &rig.loaded()), broken_pairs, x_mm, snapshots };
    (report, ended)
}
