//! The splitting (Brazilian) test of EN 12390-6: the specimen lies on its side between two
//! bearing strips along opposite generatrices and is loaded across its diameter d until it
//! splits along the loaded plane; the splitting tensile strength is f_ct,sp = 2F/(π L d) with
//! F the peak force and L the length (docs/LOAD_CASES.md, "Splitting").
//!
//! The specimen is turned so that its x axis becomes the load axis z ([`crate::specimen::State::turned_x_up`]);
//! a cast cylinder (axis z) then lies along y. The strips are the particles whose centres lie
//! within half the strip width of the loaded plane and whose surfaces come within D_max/2 of the
//! top or bottom: the lower strip is held, the upper one moves down at the platen speed, both
//! rigidly (glued to their strips, as the machine's platens hold them by friction).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::rig::{Monotonic, Rig};
use super::{
    Common, HistoryAxes, LoadCase, Loaded, Loading, Param, Peak, Progress, Report, Sample, Specimen,
    broken_between, check_end, finite, marks, read_table, scale_free_speed, z_extent,
};
use crate::checkpoint::Checkpoints;
use crate::cure::check;
use crate::dem::vec3::Vec3;
use crate::{Error, Result};

/// The parameters as a case file gives them (`None`: the default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SplittingSpec {
    transits_per_bond_strain: Option<f64>,
    platen_speed_mm_per_ms: Option<f64>,
    strip_width_mm: Option<f64>,
    settle_peaks: Option<u32>,
    max_strain: Option<f64>,
    stop_fraction: Option<f64>,
}

/// A splitting test, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Splitting {
    /// The rate free of scale, as for compression and tension: the upper strip moves one bond
    /// strain of d in this many wave transits across d. Default 200.
    pub transits_per_bond_strain: f64,
    /// Speed of the upper strip instead, mm/ms. Default: none.
    pub platen_speed_mm_per_ms: Option<f64>,
    /// Width of the bearing strips, mm. Default: none — the larger of d/15 (EN 12390-6's 10 mm
    /// on a 150 mm cylinder) and D_max, so that a strip holds whole particles.
    pub strip_width_mm: Option<f64>,
    /// Kinetic-damping peaks with the strips held before loading (as in compression). Default 20.
    pub settle_peaks: u32,
    /// The run ends at this strip displacement over d. Default 0.05.
    pub max_strain: f64,
    /// … or once, past the peak and with bonds breaking, the force has fallen to this fraction
    /// of the peak. Default 0.5.
    pub stop_fraction: f64,
}

pub(super) fn parse(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(
        body,
        source,
        |s: SplittingSpec| Splitting {
            transits_per_bond_strain: s.transits_per_bond_strain.unwrap_or(200.0),
            platen_speed_mm_per_ms: s.platen_speed_mm_per_ms,
            strip_width_mm: s.strip_width_mm,
            settle_peaks: s.settle_peaks.unwrap_or(20),
            max_strain: s.max_strain.unwrap_or(0.05),
            stop_fraction: s.stop_fraction.unwrap_or(0.5),
        },
        |s: &Splitting| {
            check("transits_per_bond_strain", s.transits_per_bond_strain, "", true)?;
            if let Some(v) = s.platen_speed_mm_per_ms {
                check("platen_speed_mm_per_ms", v, "mm/ms", true)?;
            }
            if let Some(w) = s.strip_width_mm {
                check("strip_width_mm", w, "mm", true)?;
            }
            check_end(s.max_strain, s.stop_fraction)
        },
    )
}

/// What a splitting test reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplittingReport {
    /// What every case reports (`h0_mm` is the diameter across the strips).
    #[serde(flatten)]
    pub common: Common,
    /// The splitting tensile strength f_ct,sp = 2F/(π L d), MPa.
    pub splitting_strength_mpa: f64,
    /// The peak force F, N.
    pub peak_force_n: f64,
    /// The diameter d across the strips (the particles' extent), mm.
    pub diameter_mm: f64,
    /// The length L along the strips, mm.
    pub length_mm: f64,
    /// The strips' width, mm.
    pub strip_width_mm: f64,
    /// Particles in the two strips.
    pub strip_particles: usize,
    /// Strip displacement at the peak over d.
    pub strain_at_peak: f64,
    /// Bonds broken up to the peak.
    pub broken_at_peak: u64,
    /// Of the bonds broken in all, the share whose midpoints lie within d/6 of the loaded plane
    /// and at least D_max from the strips: the split, not the crushing under the strips.
    pub broken_in_split_share: Option<f64>,
}

impl Report for SplittingReport {
    fn common(&self) -> &Common {
        &self.common
    }
    fn summary(&self, of: &str) -> String {
        format!(
            "splitting of {of}: f_ct,sp {:.4} MPa (peak {:.2} N on d {:.1} mm × L {:.1} mm), {} bonds broken",
            self.splitting_strength_mpa,
            self.peak_force_n,
            self.diameter_mm,
            self.length_mm,
            self.common.broken
        )
    }
    fn peak(&self) -> Option<Peak> {
        Some(Peak { stress_mpa: self.splitting_strength_mpa, strain: self.strain_at_peak, e_mpa: None })
    }
}

impl LoadCase for Splitting {
    fn kind(&self) -> &'static str {
        "splitting"
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        vec![
            ("transits_per_bond_strain", Param::F64(self.transits_per_bond_strain)),
            ("platen_speed_mm_per_ms", Param::F64(self.platen_speed_mm_per_ms.unwrap_or(f64::NAN))),
            ("strip_width_mm", Param::F64(self.strip_width_mm.unwrap_or(f64::NAN))),
            ("settle_peaks", Param::U64(self.settle_peaks.into())),
            ("max_strain", Param::F64(self.max_strain)),
            ("stop_fraction", Param::F64(self.stop_fraction)),
        ]
    }

    fn history_axes(&self) -> HistoryAxes {
        HistoryAxes {
            x_label: "strip displacement over d, per mille",
            y_label: "2F/(π L d), MPa",
            x_is_time: false,
        }
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let state = on.state.turned_x_up();
        let n = state.len();
        let d_max = state.d_mm.iter().copied().fold(0.0, f64::max);
        let (bottom, top) = z_extent(&state);
        let d = top - bottom;
        let (y0, y1) = state.extent(1);
        let length = y1 - y0;
        let (x0, x1) = state.extent(0);
        let xc = 0.5 * (x0 + x1);
        let width = self.strip_width_mm.unwrap_or((d / 15.0).max(d_max));
        let in_strip = |k: usize, low: bool| {
            let (x, r) = (state.x_mm[k], state.d_mm[k] / 2.0);
            let near = if low { x[2] - r < bottom + d_max / 2.0 } else { x[2] + r > top - d_max / 2.0 };
            near && (x[0] - xc).abs() <= width / 2.0
        };
        let low: Vec<bool> = (0..n).map(|k| in_strip(k, true)).collect();
        let high: Vec<bool> = (0..n).map(|k| in_strip(k, false)).collect();
        let strip_particles = low.iter().chain(&high).filter(|s| **s).count();
        if !low.contains(&true) || !high.contains(&true) {
            return Err(Error::invalid("strip_width_mm", width, "a width whose strips hold particles"));
        }
        // The rig's stress is its force over this area: the splitting stress 2F/(π L d).
        let area = std::f64::consts::PI * length * d / 2.0;
        /// The whole state at the top of a step, as checkpoints keep it.
        type Running = (Rig, Vec<Sample>, Monotonic);
        let (mut rig, mut series, mut branch) = match ckpt.resume::<Running>() {
            Some(saved) => saved,
            None => {
                let mut rig = Rig::with_zones(
                    &state,
                    on.cure,
                    area,
                    Loading::Glued,
                    true,
                    0.0,
                    low,
                    high,
                    on.record_every_ms,
                )?;
                let speed = self
                    .platen_speed_mm_per_ms
                    .unwrap_or_else(|| scale_free_speed(on, self.transits_per_bond_strain));
                let (start_strain, end) = (0.02 * self.max_strain, (self.max_strain, self.stop_fraction));
                let transit = on.cure.transit_ms(rig.h0, &on.state.d_mm, &on.state.m_g);
                let (series, branch) =
                    Monotonic::begin(&mut rig, (self.settle_peaks, transit), speed, start_strain, end)?;
                (rig, series, branch)
            }
        };
        let ended_by = branch.run(&mut rig, &mut series, progress, ckpt)?;
        let at_peak = series[branch.peak_k];
        let broken_pairs = broken_between(&state.bonds(), &rig.world);
        let x: Vec<Vec3> = rig.world.bodies().iter().map(|b| b.x).collect();
        // The split: the middle third across the loaded plane, at least D_max from the strips.
        let in_split = broken_pairs
            .iter()
            .filter(|(i, j)| {
                let (a, b) = (x[*i as usize], x[*j as usize]);
                let (mx, mz) = (0.5 * (a[0] + b[0]), 0.5 * (a[2] + b[2]));
                (mx - xc).abs() <= d / 6.0 && mz > bottom + d_max && mz < top - d_max
            })
            .count();
        let last = *series.last().unwrap_or(&at_peak);
        let report = SplittingReport {
            common: rig.common(
                "splitting",
                (n, state.bonds().len()),
                on.area_mm2,
                (ended_by, last.t_ms),
                start,
            ),
            splitting_strength_mpa: at_peak.stress_mpa,
            peak_force_n: at_peak.stress_mpa * area,
            diameter_mm: d,
            length_mm: length,
            strip_width_mm: width,
            strip_particles,
            strain_at_peak: at_peak.strain,
            broken_at_peak: at_peak.broken,
            broken_in_split_share: finite(in_split as f64 / broken_pairs.len() as f64),
        };
        // Back to the specimen's own axes: (y, z, x) → (x, y, z).
        let x_mm = x.iter().map(|p| [p[2], p[0], p[1]]).collect();
        Ok(Loaded {
            report: Box::new(report),
            series,
            marks: marks(n, &broken_pairs, &rig.loaded()),
            broken_pairs,
            x_mm,
            spall: None,
            resumed_at_step: None,
            snapshots: rig
                .world
                .take_snapshots()
                .into_iter()
                .map(|mut s| {
                    let back = |p: &mut crate::dem::vec3::Vec3| *p = [p[2], p[0], p[1]];
                    s.x.iter_mut().chain(s.v.iter_mut()).for_each(back);
                    s
                })
                .collect(),
        })
    }
}
