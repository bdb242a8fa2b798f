//! The rig of the axial cases (compression, tension, cyclic, triaxial): a specimen between
//! platens or grips, its load zones and measurements, and a monotonic branch loaded at constant
//! speed to a strain or past the peak.

use serde::{Deserialize, Serialize};

use super::gauge::Gauges;
use super::{Common, Loading, Progress, Sample, world_of, z_extent};
use crate::Result;
use crate::checkpoint::Checkpoints;
use crate::cure::CureParams;
use crate::dem::vec3::Vec3;
use crate::dem::{Tangential, VolumeLaw, Wall, World};
use crate::specimen::State;

/// A specimen between platens (or grips): the world, the load zones and the measurements.
#[derive(Serialize, Deserialize)]
pub(super) struct Rig {
    pub(super) world: World<VolumeLaw>,
    pub(super) compression: bool,
    pub(super) plates: bool,
    pub(super) lubricated: bool,
    pub(super) low: Vec<bool>,
    pub(super) high: Vec<bool>,
    pub(super) h0: f64,
    pub(super) area: f64,
    /// Platen displacement in the loading direction, mm, and its speed, mm/ms.
    pub(super) disp: f64,
    pub(super) speed: f64,
    pub(super) t: f64,
    /// The strain gauges on the middle third.
    pub(super) gauges: Gauges,
    pub(super) stage: u32,
}

impl Rig {
    /// The rig of `state` (cured with `cure`, cross-section `area` mm²) loaded by `loading`
    /// in compression or tension; `mu_plate` is the plates' Coulomb friction (`plates` only).
    pub(super) fn new(
        state: &State,
        cure: &CureParams,
        area: f64,
        loading: Loading,
        compression: bool,
        mu_plate: f64,
        record_every_ms: Option<f64>,
    ) -> Result<Self> {
        let d_max = state.d_mm.iter().copied().fold(0.0, f64::max);
        let (bottom, top) = z_extent(state);
        // The load-application zones: one D_max at each end.
        let low: Vec<bool> =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] - d / 2.0 < bottom + d_max).collect();
        let high: Vec<bool> =
            state.x_mm.iter().zip(&state.d_mm).map(|(x, d)| x[2] + d / 2.0 > top - d_max).collect();
        Self::with_zones(state, cure, area, loading, compression, mu_plate, low, high, record_every_ms)
    }

    /// [`Rig::new`] with the load zones given: `low` held, `high` moved along z.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn with_zones(
        state: &State,
        cure: &CureParams,
        area: f64,
        loading: Loading,
        compression: bool,
        mu_plate: f64,
        low: Vec<bool>,
        high: Vec<bool>,
        record_every_ms: Option<f64>,
    ) -> Result<Self> {
        let (bottom, top) = z_extent(state);
        let h0 = top - bottom;
        let mut world = world_of(state, cure, record_every_ms)?;
        let plates = compression && loading == Loading::Plates;
        if plates {
            world.set_walls(&[
                Wall::plane([0.0, 0.0, bottom], [0.0, 0.0, 1.0]),
                Wall::plane([0.0, 0.0, top], [0.0, 0.0, -1.0]),
            ])?;
            let mu = mu_plate;
            world.set_wall_tangential(Tangential {
                mu,
                kt_ratio: if mu > 0.0 { cure.kt_ratio } else { 0.0 },
                zeta_t: cure.damping_ratio_t,
                ..Default::default()
            })?;
        } else {
            world.set_walls(&[])?;
        }
        // The gauges: the bonded particles of the middle third, outside the load zones.
        let mut excluded: Vec<bool> = low.iter().zip(&high).map(|(a, b)| *a || *b).collect();
        let mut bonded = vec![false; state.len()];
        for (i, j) in state.bonds() {
            (bonded[i as usize], bonded[j as usize]) = (true, true);
        }
        excluded.iter_mut().zip(&bonded).for_each(|(e, b)| *e |= !b);
        let gauges = Gauges::middle_third(&state.x_mm, bottom, h0, &excluded);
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
            gauges,
            stage: 0,
        };
        rig.set_speed(0.0)?;
        Ok(rig)
    }

    /// Kinetic damping with the platens held: steps until the kinetic energy has peaked
    /// `peaks` times (at most `max_steps`), stopping every free particle at each peak. A rise
    /// that lasts `rise_steps` counts as a peak too: a vibration's kinetic energy rises for at
    /// most a quarter of its period, a wave transit for the slowest mode between held platens,
    /// while a loose grain falling in its pore gains energy for as long as it falls (on the
    /// 150 mm cube one did for the rest of 200,000 steps once the bonds had come to rest,
    /// docs/LOAD_CASES.md, "Coming to rest"). The load's clock and displacement do not run.
    pub(super) fn settle(&mut self, peaks: u32, max_steps: u64, rise_steps: u64) -> Result<()> {
        let mut peak = Peaks::new(self.world.kinetic_energy(), rise_steps);
        for _ in 0..max_steps {
            if peak.seen >= peaks {
                break;
            }
            self.world.step()?;
            if peak.after(self.world.kinetic_energy()) {
                self.world.stop_free_particles();
            }
        }
        Ok(())
    }

    /// Sets the platen speed in the loading direction (negative: unloading), mm/ms.
    pub(super) fn set_speed(&mut self, speed: f64) -> Result<()> {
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

    pub(super) fn step(&mut self) -> Result<()> {
        self.run(1)
    }

    /// `steps` steps at the present speed, the same bits as as many [`Rig::step`]s (the clock
    /// and the displacement add up step by step).
    pub(super) fn run(&mut self, steps: u64) -> Result<()> {
        self.world.run(steps)?;
        let dt = self.world.params.dt_ms;
        for _ in 0..steps {
            self.t += dt;
            self.disp += self.speed * dt;
        }
        Ok(())
    }

    /// Steps from now, up to `limit`, until the displacement first reaches `max_disp` at the
    /// present speed (as [`Rig::step`] would add it up), or `limit`.
    fn steps_to_disp(&self, max_disp: f64, limit: u64) -> u64 {
        let (dt, mut disp) = (self.world.params.dt_ms, self.disp);
        for k in 1..=limit {
            disp += self.speed * dt;
            if disp >= max_disp {
                return k;
            }
        }
        limit
    }

    pub(super) fn dt(&self) -> f64 {
        self.world.params.dt_ms
    }

    /// The axial stress in the loading direction, MPa.
    pub(super) fn stress(&self) -> f64 {
        match (self.plates, self.compression) {
            (true, _) => self.world.wall_forces()[1][2] / self.area,
            (false, true) => self.world.force_on(&self.high)[2] / self.area,
            (false, false) => -self.world.force_on(&self.high)[2] / self.area,
        }
    }

    /// The sample now: platen strain, gauge strains, stress and broken bonds.
    pub(super) fn sample(&self) -> Sample {
        let x: Vec<Vec3> = self.world.bodies().iter().map(|b| b.x).collect();
        let g = self.gauges.strain(&x);
        Sample {
            t_ms: self.t,
            strain: self.disp / self.h0,
            gauge_strain: if self.compression { -g.axial } else { g.axial },
            stress_mpa: self.stress(),
            lateral_strain: g.lateral,
            broken: self.world.diagnostics().broken,
            stage: self.stage,
        }
    }

    pub(super) fn sample_if(&self, yes: bool) -> Option<Sample> {
        yes.then(|| self.sample())
    }

    /// What every case reports, for a run of kind `kind` on a specimen of `count` particles and
    /// `bonds_before` bonds (cross-section `area_mm2`) that ended for `ended_by` at `t_end_ms`.
    pub(super) fn common(
        &self,
        kind: &str,
        (count, bonds_before): (usize, usize),
        area_mm2: f64,
        (ended_by, t_end_ms): (&str, f64),
        start: std::time::Instant,
    ) -> Common {
        Common {
            kind: kind.to_string(),
            count,
            h0_mm: self.h0,
            area_mm2,
            bonds_before,
            broken: self.world.diagnostics().broken,
            ended_by: ended_by.to_string(),
            t_end_ms,
            dt_ms: self.dt(),
            steps: self.world.diagnostics().steps,
            wall_s: start.elapsed().as_secs_f64(),
        }
    }

    pub(super) fn loaded(&self) -> Vec<bool> {
        self.low.iter().zip(&self.high).map(|(a, b)| *a || *b).collect()
    }
}

/// A monotonic branch in progress: `rig` loaded at constant speed until the strain reaches
/// `max_strain` or, past the peak and with bonds breaking, the stress falls to `stop` × peak.
#[derive(Serialize, Deserialize)]
pub(super) struct Monotonic {
    pub(super) peak: f64,
    pub(super) peak_k: usize,
    pub(super) step: u64,
    /// Full speed, mm/ms, reached after `ramp_steps` of linear acceleration.
    pub(super) speed: f64,
    pub(super) ramp_steps: u64,
    /// The platen displacement (from the rig's start) that ends the branch, mm.
    pub(super) max_disp: f64,
    pub(super) stop: f64,
    /// Or past the peak by this platen strain with no higher stress (and bonds breaking):
    /// `stop_bond_strains_past_peak` of compression and tension. None: no such end.
    #[serde(default)]
    pub(super) past_peak: Option<f64>,
    pub(super) every: u64,
}

/// What a branch runs after each step (the triaxial test's lateral servo).
pub(super) type Servo<'a> = &'a mut dyn FnMut(&mut Rig) -> Result<()>;

/// The peaks of a kinetic energy that is zeroed at each one ([`Rig::settle`]).
#[derive(Debug)]
pub(super) struct Peaks {
    prev: f64,
    rising: bool,
    /// Steps the energy has risen for in a row.
    risen: u64,
    /// A rise this long is a peak.
    rise_steps: u64,
    /// Peaks so far.
    pub seen: u32,
}

impl Peaks {
    pub(super) fn new(ke: f64, rise_steps: u64) -> Self {
        Self { prev: ke, rising: false, risen: 0, rise_steps, seen: 0 }
    }

    /// Takes the energy after a step; whether that step ended a peak, the energy to be zeroed.
    pub(super) fn after(&mut self, ke: f64) -> bool {
        self.risen = if self.rising { self.risen + 1 } else { 0 };
        if self.rising && (ke < self.prev || self.risen >= self.rise_steps) {
            self.seen += 1;
            (self.prev, self.rising) = (0.0, false);
            true
        } else {
            (self.prev, self.rising) = (ke, ke > self.prev);
            false
        }
    }
}

/// A monotonic branch reports its progress at least every this many steps.
const PROGRESS_STEPS: u64 = 2000;

impl Monotonic {
    /// Brings `rig` to rest (`settle_peaks` of kinetic damping, see [`Rig::settle`], a rise of
    /// two wave transits `transit_ms` counted as a peak) and starts the branch at `speed` as
    /// [`Monotonic::start`] does, sampling about 2,000 times up to `max_strain`: the history and
    /// the branch.
    pub(super) fn begin(
        rig: &mut Rig,
        (settle_peaks, transit_ms): (u32, f64),
        speed: f64,
        start_strain: f64,
        (max_strain, stop): (f64, f64),
    ) -> Result<(Vec<Sample>, Self)> {
        rig.settle(settle_peaks, 200_000, (2.0 * transit_ms / rig.dt()).ceil() as u64)?;
        let every = ((max_strain * rig.h0 / speed / rig.dt()) as u64 / 2000).max(1);
        let mut series = Vec::new();
        let branch = Self::start(rig, speed, start_strain, max_strain, stop, &mut series, every)?;
        Ok((series, branch))
    }

    /// Runs the branch to its end, keeping its place (`(rig, series, branch)`) in `ckpt`; why it
    /// ended.
    pub(super) fn run(
        &mut self,
        rig: &mut Rig,
        series: &mut Vec<Sample>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<&'static str> {
        loop {
            if ckpt.due(self.step) {
                ckpt.save(self.step, &(&*rig, &*series, &*self))?;
            }
            if let Some(why) = self.advance(rig, series, progress, None)? {
                return Ok(why);
            }
        }
    }

    /// Starts the branch: the platens accelerate from rest to `speed` (mm/ms) over the nominal
    /// strain `start_strain`, then load until `max_strain`; the first sample goes into
    /// `series`.
    pub(super) fn start(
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
        Ok(Self { peak: 0.0, peak_k, step: 0, speed, ramp_steps, max_disp, stop, past_peak: None, every })
    }

    /// One step (then `servo`), or without a servo (`None`) and past the ramp the steps up to
    /// the next sample, progress report or the end of the strain, where nothing is read in
    /// between (the same bits as step by step; `World::run` saves a pass a step); `Some(why)`
    /// once the branch has ended.
    pub(super) fn advance(
        &mut self,
        rig: &mut Rig,
        series: &mut Vec<Sample>,
        progress: &mut dyn FnMut(&Progress),
        servo: Option<Servo<'_>>,
    ) -> Result<Option<&'static str>> {
        if rig.disp >= self.max_disp {
            return Ok(Some("max_strain"));
        }
        let mut steps = 1;
        if self.step < self.ramp_steps {
            rig.set_speed(self.speed * (self.step + 1) as f64 / self.ramp_steps as f64)?;
        } else if servo.is_none() {
            let next = (self.every - self.step % self.every).min(PROGRESS_STEPS - self.step % PROGRESS_STEPS);
            steps = rig.steps_to_disp(self.max_disp, next);
        }
        rig.run(steps)?;
        if let Some(servo) = servo {
            servo(rig)?;
        }
        self.step += steps;
        let (step, every) = (self.step, self.every);
        let last = rig.disp >= self.max_disp;
        if !step.is_multiple_of(every) && !last {
            // Between samples too, so that a slow start (the platens accelerate, and a tensile
            // peak comes at a few per cent of `max_strain`) shows its progress.
            if step.is_multiple_of(PROGRESS_STEPS) {
                let sample = rig.sample();
                progress(&Progress { fraction: rig.disp / self.max_disp, sample, peak_mpa: self.peak });
            }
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
        // Softening: past the peak, bonds breaking, and the stress down to the stop fraction, or
        // the strain gone far enough past the peak's.
        if self.peak > 0.0 && series.len() - 1 > self.peak_k && s.broken > series[self.peak_k].broken {
            if s.stress_mpa <= self.stop * self.peak {
                return Ok(Some("stop_fraction"));
            }
            if self.past_peak.is_some_and(|d| s.strain >= series[self.peak_k].strain + d) {
                return Ok(Some("past_peak"));
            }
        }
        Ok(if last { Some("max_strain") } else { None })
    }
}
