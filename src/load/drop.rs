//! A drop onto a rigid plate: the specimen starts just above the plate at the impact speed
//! √(2 g h) and is followed for a while after the impact; the report says how it broke and
//! whether the largest piece kept its shape.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{
    Common, HistoryAxes, LoadCase, Loaded, Param, Progress, Report, Sample, Specimen, broken_between, marks,
    read_table, world_of, z_extent,
};
use crate::Result;
use crate::checkpoint::Checkpoints;
use crate::cure::check;
use crate::dem::vec3::Vec3;
use crate::dem::{VolumeLaw, Wall, World};
use crate::specimen::{State, fragments, rigid_fit};

/// The parameters as a case file gives them (`None`: the default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DropSpec {
    height_mm: Option<f64>,
    after_ms: Option<f64>,
}

/// A drop, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Drop {
    /// Drop height of the specimen's base above the plate, mm. Default 100. The free fall is
    /// not simulated: the specimen starts just above the plate at the impact speed √(2 g h).
    pub height_mm: f64,
    /// Simulated time after the impact, ms. Default 10.
    pub after_ms: f64,
}

pub(super) fn parse(body: &str, source: &Path) -> Result<Arc<dyn LoadCase>> {
    read_table(
        body,
        source,
        |d: DropSpec| Drop { height_mm: d.height_mm.unwrap_or(100.0), after_ms: d.after_ms.unwrap_or(10.0) },
        |d: &Drop| {
            check("height_mm", d.height_mm, "mm", true)?;
            check("after_ms", d.after_ms, "ms", true)
        },
    )
}

/// What a drop reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DropReport {
    /// What every case reports.
    #[serde(flatten)]
    pub common: Common,
    /// The largest fragment's share of the mass.
    pub largest_fragment_mass_share: f64,
    /// The number of fragments (connected components of intact bonds) with ≥ 2 particles.
    pub fragments: usize,
    /// The largest displacement in the largest fragment left after its best rigid-body motion,
    /// mm.
    pub max_deformation_mm: f64,
    /// Whether that is below 1 % of d_min.
    pub keeps_shape: bool,
}

impl Report for DropReport {
    fn common(&self) -> &Common {
        &self.common
    }
    fn summary(&self, of: &str) -> String {
        format!(
            "drop of {of}: {} bonds broken, largest fragment {:.1} % of the mass",
            self.common.broken,
            100.0 * self.largest_fragment_mass_share
        )
    }
}

impl LoadCase for Drop {
    fn kind(&self) -> &'static str {
        "drop"
    }

    fn fields(&self) -> Vec<(&'static str, Param)> {
        vec![("height_mm", Param::F64(self.height_mm)), ("after_ms", Param::F64(self.after_ms))]
    }

    fn history_axes(&self) -> HistoryAxes {
        HistoryAxes { x_label: "time after impact, ms", y_label: "plate force / area, MPa", x_is_time: true }
    }

    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        let start = Instant::now();
        let (state, cure, area) = (on.state, on.cure, on.area_mm2);
        let n = state.len();
        let d_min = state.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
        let (bottom, top) = z_extent(state);
        let v_impact = (2.0 * cure.gravity_mm_per_ms2 * self.height_mm).sqrt();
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
                let mut world = world_of(&dropped, cure, on.record_every_ms)?;
                world.set_walls(&[Wall::plane([0.0; 3], [0.0, 0.0, 1.0])])?;
                (world, vec![Sample::default()], 1)
            }
        };
        let dt = world.params.dt_ms;
        let steps = (self.after_ms / dt).ceil() as u64;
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
        let report = DropReport {
            common: Common {
                kind: "drop".into(),
                count: n,
                h0_mm: top - bottom,
                area_mm2: area,
                bonds_before: state.bonds().len(),
                broken: world.diagnostics().broken,
                ended_by: "after_ms".into(),
                t_end_ms: steps as f64 * dt,
                dt_ms: dt,
                steps,
                wall_s: start.elapsed().as_secs_f64(),
            },
            largest_fragment_mass_share: pieces.first().map_or(0.0, |f| f.mass_g / mass),
            fragments: pieces.iter().filter(|f| f.particles.len() >= 2).count(),
            max_deformation_mm: fit.max_deformation_mm,
            keeps_shape: fit.max_deformation_mm < 0.01 * d_min,
        };
        Ok(Loaded {
            report: Box::new(report),
            series,
            marks: marks(n, &broken_pairs, &touched),
            broken_pairs,
            x_mm: end.x_mm,
            spall: None,
            resumed_at_step: None,
            snapshots: world.take_snapshots(),
        })
    }
}
