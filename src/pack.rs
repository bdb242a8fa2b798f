//! Packing (paper §5.1): an aggregate set is poured into a formwork in successive layers and
//! settles under gravity with repulsive and dissipative contacts, giving a `packed` specimen.
//!
//! The protocol:
//! 1. The particles enter in a seeded random order (stream `insertion`), so sizes do not
//!    segregate by insertion.
//! 2. A layer is a horizontal slab of height `layer_height_dmax`·D_max just above the
//!    formwork (above its fixed height, or above an estimate of the fill height
//!    V_s/(A·`phi_estimate`)). It takes the next particles of the insertion order until their
//!    volume is `layer_phi` of the slab, and places them largest first at random
//!    non-overlapping positions inside the section (stream `placement`); one that finds no
//!    place in `placement_tries` tries waits for the next layer. A new layer starts with the
//!    downward speed `insert_speed_mm_per_ms`.
//! 3. The next layer is inserted once the previous one has fallen clear of the slab (or has
//!    come to rest on the pack, which then raises the slab).
//! 4. When every particle is in, the pour runs until it has settled: kinetic energy per
//!    particle ≤ `settle_ke_per_particle_mj` (translation: the spin of frictionless spheres
//!    does not move them) and every speed ≤ `settle_v_max_mm_per_ms` but for at most
//!    `settle_moving_fraction` of the particles, all inside the bed (below the top of the
//!    particles at rest): the last to move are fines falling through the coarse skeleton's voids
//!    and rattlers, which keep a bed that has come to rest waiting, while a grain thrown up above
//!    the bed must come down first (docs/PACKING.md, "When the pour has settled").
//!
//! Contacts follow the paper's volume law with κ = 0 (repulsive only), normal damping and the
//! viscous tangential damping of eq 21, plus (by default) a Coulomb friction spring: without
//! it the pack keeps creeping and compacting for as long as one waits, so that φ would depend
//! on when settling is declared (`mu = 0` gives the paper's frictionless law). The packing
//! stiffness is chosen for speed: overlaps under self-weight scale as h/d ≈ √(2F/(π k))/d with
//! F the contact force, and the largest ones sit where a small particle carries a large one
//! deep in the pack (F ≈ p·D_max², p = ρ φ g depth). The default k = 50 MPa keeps them near
//! 1–2 % of d for specimens about 100 mm tall; the achieved largest overlap is reported.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoints, Never};
use crate::dem::{Body, Tangential, VolumeLaw, World, WorldParams, stable_dt};
use crate::dem::{Cylinder, Wall};
use crate::geometry::ball_volume;
use crate::geometry::formwork::{Formwork, Section};
use crate::rng::Stream;
use crate::{Error, Result};

mod feeder;
mod measure;
mod motion;

use feeder::Feeder;
#[cfg(test)]
use measure::core_fraction;
pub use measure::{Measures, measure};
use motion::{Moving, layer_state, translational_ke};

/// The packing protocol. Every field enters the recipe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PackParams {
    /// Force scale k of the volume law while packing, MPa. Default 50.
    pub k_mpa: f64,
    /// Normal damping γ⊥ (force γ⊥ m_eff v⊥), 1/ms. Default 5 (damping ratio about 0.25 for the
    /// smallest particles of a 2 mm cut at 1 % overlap, more for larger ones).
    pub gamma_n_per_ms: f64,
    /// Tangential damping γ∥ of eq 21, 1/ms. Default 2.
    pub gamma_t_per_ms: f64,
    /// Static friction while packing: Coulomb coefficient μ of the tangential spring (0: the
    /// paper's frictionless law). Default 0.1: friction arrests the pack once it has landed, so
    /// that its structure does not keep creeping and the settling time does not change φ, and
    /// is low enough that the deposition history hardly matters (at μ = 0.3 clones of different
    /// shapes differ by 1–1.5 % in height, at 0.1 by 0.6 %).
    pub mu: f64,
    /// Tangential spring k_t, N/mm (with μ > 0). Default 1.
    pub kt_n_per_mm: f64,
    /// Coulomb friction μ against the formwork (spring k_t). Default 0: an oiled formwork, so
    /// that the wall layer does not arch.
    pub wall_mu: f64,
    /// Relative overlap h/d assumed for the stiffness in the time-step bound. Default 0.02.
    pub s_max: f64,
    /// Time step, ms; 0 means the stable step: the smaller of [`stable_dt`] for the set and
    /// 0.25/(γ⊥ + γ∥), which keeps the explicit damping stable for a particle with a floor and
    /// six neighbours (summed damping rate ≈ 4 γ, Verlet needs rate·Δt < 2). Default 0.
    pub dt_ms: f64,
    /// Verlet skin over the smallest diameter. Default 0.25.
    pub skin_dmin: f64,
    /// Gravity, mm/ms². Default 9.81e-3.
    pub gravity_mm_per_ms2: f64,
    /// Height of an insertion layer over D_max. Default 2.
    pub layer_height_dmax: f64,
    /// Downward speed of newly inserted particles, mm/ms. Default 1.
    pub insert_speed_mm_per_ms: f64,
    /// Solid volume of a layer over the slab volume (the layer takes particles in insertion
    /// order until it holds this much). Default 0.2.
    pub layer_phi: f64,
    /// Random tries to place one particle in a layer before it waits for the next. Default 50.
    pub placement_tries: u32,
    /// Solid fraction assumed for the insertion height when the formwork height is free (low,
    /// so that the slab starts above the final surface). Default 0.5.
    pub phi_estimate: f64,
    /// Settled when the translational kinetic energy per particle is at most this, mJ.
    /// Default 1e-6.
    pub settle_ke_per_particle_mj: f64,
    /// … and every speed at most this, mm/ms, but for `settle_moving_fraction` of the
    /// particles. Default 0.02.
    pub settle_v_max_mm_per_ms: f64,
    /// The fraction of the particles that may still be faster than `settle_v_max_mm_per_ms` when
    /// the pour is settled, if all of them are inside the bed, below the top of the particles at
    /// rest (0: every one at rest). Default 0.01. Absent from stored packs made
    /// before it existed, which waited for every particle: 0.
    #[serde(default)]
    pub settle_moving_fraction: f64,
    /// Give up (an error) after this much simulated time, ms. Default 5000.
    pub max_ms: f64,
    /// Seed of the insertion order and the placements.
    pub seed: u64,
}

impl Default for PackParams {
    fn default() -> Self {
        Self {
            k_mpa: 50.0,
            gamma_n_per_ms: 5.0,
            gamma_t_per_ms: 2.0,
            mu: 0.1,
            kt_n_per_mm: 1.0,
            wall_mu: 0.0,
            s_max: 0.02,
            dt_ms: 0.0,
            skin_dmin: 0.25,
            gravity_mm_per_ms2: 9.81e-3,
            layer_height_dmax: 2.0,
            insert_speed_mm_per_ms: 1.0,
            layer_phi: 0.2,
            placement_tries: 50,
            phi_estimate: 0.5,
            settle_ke_per_particle_mj: 1e-6,
            settle_v_max_mm_per_ms: 0.02,
            settle_moving_fraction: 0.01,
            max_ms: 5000.0,
            seed: 1,
        }
    }
}

impl PackParams {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("k-mpa", self.k_mpa),
            ("s-max", self.s_max),
            ("skin-dmin", self.skin_dmin),
            ("layer-height-dmax", self.layer_height_dmax),
            ("phi-estimate", self.phi_estimate),
            ("layer-phi", self.layer_phi),
            ("settle-ke-per-particle-mj", self.settle_ke_per_particle_mj),
            ("settle-v-max-mm-per-ms", self.settle_v_max_mm_per_ms),
            ("max-ms", self.max_ms),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, v, "a finite number > 0"));
            }
        }
        let non_negative = [
            ("gamma-n-per-ms", self.gamma_n_per_ms),
            ("gamma-t-per-ms", self.gamma_t_per_ms),
            ("dt-ms", self.dt_ms),
            ("mu", self.mu),
            ("kt-n-per-mm", self.kt_n_per_mm),
            ("wall-mu", self.wall_mu),
            ("gravity-mm-per-ms2", self.gravity_mm_per_ms2),
            ("insert-speed-mm-per-ms", self.insert_speed_mm_per_ms),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(name, v, "a finite number ≥ 0"));
            }
        }
        if self.layer_height_dmax < 1.0 {
            return Err(Error::invalid(
                "layer-height-dmax",
                self.layer_height_dmax,
                "at least 1 (a layer holds D_max)",
            ));
        }
        if self.layer_phi >= 0.5 {
            return Err(Error::invalid(
                "layer-phi",
                self.layer_phi,
                "a fraction < 0.5 (random placement reaches about 0.3)",
            ));
        }
        let f = self.settle_moving_fraction;
        if !(f.is_finite() && (0.0..0.5).contains(&f)) {
            return Err(Error::invalid(
                "settle-moving-fraction",
                f,
                "a fraction ≥ 0 and < 0.5 (most particles at rest)",
            ));
        }
        if self.phi_estimate >= 1.0 {
            return Err(Error::invalid("phi-estimate", self.phi_estimate, "a solid fraction < 1"));
        }
        if self.placement_tries == 0 {
            return Err(Error::invalid("placement-tries", 0, "at least 1"));
        }
        Ok(())
    }
}

/// What a pour measured. Heights in mm, fractions of volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    /// Particles packed.
    pub count: usize,
    /// Heights, solid fractions and lost particles (flattened into the report's keys).
    #[serde(flatten)]
    pub measures: Measures,
    /// Solid volume over A × `surface_height_mm`.
    pub phi_global: f64,
    /// Particle–particle contacts per particle (2 × contacts / count).
    pub coordination: f64,
    /// Largest overlap over the smaller diameter (pairs) or the diameter (walls).
    pub max_overlap_rel: f64,
    /// Simulated time, ms.
    pub settle_ms: f64,
    /// Particles still faster than `settle_v_max_mm_per_ms` when the pour was declared settled
    /// (at most `settle_moving_fraction` of them).
    #[serde(default)]
    pub moving_at_end: usize,
    /// Steps taken.
    pub steps: u64,
    /// Layers inserted.
    pub layers: usize,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Wall-clock time of the simulation, s (not part of the specimen).
    pub wall_s: f64,
    /// Particle-steps per second of wall time.
    pub particle_steps_per_s: f64,
}

/// A packed specimen: positions in the aggregate's particle order.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    /// Centres, mm, in aggregate id order.
    pub x_mm: Vec<[f64; 3]>,
    /// Diameters, mm.
    pub d_mm: Vec<f64>,
    /// Masses, g.
    pub m_g: Vec<f64>,
    /// The measurements.
    pub report: PackReport,
}

/// Progress of a pour, for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Particles inserted so far, and in all.
    pub inserted: usize,
    /// All particles.
    pub total: usize,
    /// Layers inserted.
    pub layers: usize,
    /// Simulated time, ms.
    pub t_ms: f64,
    /// Kinetic energy per particle, mJ.
    pub ke_per_particle_mj: f64,
    /// Largest speed, mm/ms.
    pub v_max_mm_per_ms: f64,
}

/// Steps between checks of the layer and the settling criteria.
const CHECK_EVERY: u64 = 25;

/// The densest and loosest solid fractions assumed when judging up front whether a set fits a
/// formwork and fills enough of it: only what is impossible at either bound is refused.
const PHI_CEILING: f64 = 0.8;
const PHI_FLOOR: f64 = 0.5;

/// The margin of the core region (φ_bulk, and the slab of φ_slab) from the walls, the floor and
/// the surface, mm: 2 D_max when the set fills at least 5 D_max (estimated at φ = 0.6),
/// D_max for shorter specimens (down to 3 D_max).
pub fn core_margin(v_solid: f64, area: f64, d_max: f64) -> f64 {
    if v_solid / (area * 0.6) >= 5.0 * d_max { 2.0 * d_max } else { d_max }
}

/// Checks, before any packing, that `formwork` suits the set of diameters `d`: a section at
/// least 3 D_max wide, a fixed height (if any) of at least 3 D_max that can hold the set, and
/// enough particles for a bulk region (a fill of at least 3 D_max at least at φ = 0.5).
pub fn check_formwork(formwork: &Formwork, d: &[f64]) -> Result<()> {
    let d_max = d.iter().copied().fold(0.0, f64::max);
    check_formwork_for(formwork, d_max, d.iter().map(|&d| ball_volume(d)).sum::<f64>())
}

/// [`check_formwork`] for a set of largest diameter `d_max` (mm) and sphere volume `volume`
/// (mm³), before it is drawn.
pub fn check_formwork_for(formwork: &Formwork, d_max: f64, volume: f64) -> Result<()> {
    let w = formwork.min_width_mm();
    if w < 3.0 * d_max {
        return Err(Error::invalid(
            "formwork",
            &formwork.spec,
            format!("a section at least 3 D_max = {:.2} mm wide (it is {w:.2} mm)", 3.0 * d_max),
        ));
    }
    let lowest = volume / (formwork.area_mm2() * PHI_CEILING);
    let highest = volume / (formwork.area_mm2() * PHI_FLOOR);
    if let Some(h) = formwork.height_mm {
        if h < 3.0 * d_max {
            return Err(Error::invalid(
                "formwork",
                &formwork.spec,
                format!("a height of at least 3 D_max = {:.2} mm", 3.0 * d_max),
            ));
        }
        if lowest > h {
            return Err(Error::invalid(
                "formwork",
                &formwork.spec,
                format!(
                    "a height that holds the set (it fills at least {lowest:.1} mm even at φ = {PHI_CEILING})"
                ),
            ));
        }
    }
    if highest < 3.0 * d_max {
        return Err(Error::invalid(
            "formwork",
            &formwork.spec,
            format!(
                "a set that fills at least 3 D_max = {:.1} mm for a bulk region (this one fills at most {highest:.1} mm \
                 at φ = {PHI_FLOOR}: use a larger aggregate or a smaller section)",
                3.0 * d_max
            ),
        ));
    }
    Ok(())
}

/// The walls of a formwork: a floor at z = 0 and the sides (a prism, or a cylinder for a
/// circular section). The formwork knows its shape; the engine knows walls; this is where one
/// becomes the other (for the pour and for the cure, which strips them).
pub fn walls_of(formwork: &Formwork) -> Vec<Wall> {
    let floor = Wall::plane([0.0; 3], [0.0, 0.0, 1.0]);
    let sides = match &formwork.section {
        Section::Rect { w, d } => {
            let (x, y) = (w / 2.0, d / 2.0);
            Wall::Prism { vertices: vec![[-x, -y], [x, -y], [x, y], [-x, y]] }
        }
        Section::Circle { d } => Wall::Cylinder(Cylinder { cx: 0.0, cy: 0.0, radius: d / 2.0 }),
        Section::Polygon(v) => Wall::Prism { vertices: v.clone() },
    };
    vec![floor, sides]
}

/// Packs the aggregate (diameters `d_mm`, masses `m_g`) into `formwork`, calling `progress`
/// every few hundred steps.
pub fn pack(
    d_mm: &[f64],
    m_g: &[f64],
    formwork: &Formwork,
    p: &PackParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Packed> {
    pack_with(d_mm, m_g, formwork, p, progress, &mut Never)
}

/// The pour's whole state at the top of its loop, as checkpoints keep it: the world, the
/// feeder's next index, deferred particles and random stream, the world-to-aggregate order,
/// layers, the first id of the last layer, particle-steps, the insertion height and the wall
/// time spent so far (s).
type Pour = (World<VolumeLaw>, usize, Vec<u32>, Stream, Vec<u32>, usize, u32, u64, f64, f64);

/// [`pack`], writing checkpoints through `ckpt` and resuming from its last one.
pub fn pack_with(
    d_mm: &[f64],
    m_g: &[f64],
    formwork: &Formwork,
    p: &PackParams,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut dyn Checkpoints,
) -> Result<Packed> {
    p.validate()?;
    let n = d_mm.len();
    if n == 0 {
        return Err(Error::invalid("aggregate", 0, "at least one particle"));
    }
    crate::resources::check_fits("aggregate", n as f64, crate::resources::ENGINE_BYTES_PER_PARTICLE)?;
    let d_max = d_mm.iter().copied().fold(0.0, f64::max);
    let d_min = d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    check_formwork(formwork, d_mm)?;
    let section = &formwork.section;
    let area = formwork.area_mm2();
    let v_solid: f64 = d_mm.iter().map(|&d| ball_volume(d)).sum();

    // Seeded insertion order (Fisher–Yates).
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = Stream::new(p.seed, "insertion");
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }

    let law =
        VolumeLaw { k_mpa: p.k_mpa, gamma_n_per_ms: p.gamma_n_per_ms, s_max: p.s_max, ..Default::default() };
    let tang = Tangential {
        gamma_t_per_ms: p.gamma_t_per_ms,
        mu: p.mu,
        kt_n_per_mm: if p.mu > 0.0 { p.kt_n_per_mm } else { 0.0 },
        ..Default::default()
    };
    let dt_stable = stable_dt(&law, &tang, d_mm.iter().zip(m_g).map(|(&d, &m)| (d / 2.0, m)));
    let dt_damping = 0.25 / (p.gamma_n_per_ms + p.gamma_t_per_ms).max(1e-300);
    let dt = if p.dt_ms > 0.0 { p.dt_ms } else { dt_stable.min(dt_damping) };
    let params = WorldParams {
        dt_ms: dt,
        gravity: [0.0, 0.0, -p.gravity_mm_per_ms2],
        skin_mm: p.skin_dmin * d_min,
        kappa_new: 0.0,
    };
    let layer_h = p.layer_height_dmax * d_max;
    let mut z_ins = formwork.height_mm.unwrap_or(v_solid / (area * p.phi_estimate));
    let free_height = formwork.height_mm.is_none();
    let bodies_of = |placed: &[(u32, [f64; 3])]| -> Vec<Body> {
        placed
            .iter()
            .map(|&(k, x)| Body {
                x,
                r: d_mm[k as usize] / 2.0,
                m: m_g[k as usize],
                v: [0.0, 0.0, -p.insert_speed_mm_per_ms],
                ..Default::default()
            })
            .collect()
    };

    let start = Instant::now();
    let mut feeder = Feeder {
        section,
        d: d_mm,
        order,
        next: 0,
        deferred: Vec::new(),
        height: layer_h,
        tries: p.placement_tries,
        layer_volume: p.layer_phi * area * layer_h,
        rng: Stream::new(p.seed, "placement"),
    };
    let (mut world, mut world_order, mut layers, mut layer_first, mut particle_steps, spent) =
        if let Some(pour) = ckpt.resume::<Pour>() {
            let (world, next, deferred, rng, order, layers, layer_first, particle_steps, z, spent) = pour;
            (feeder.next, feeder.deferred, feeder.rng, z_ins) = (next, deferred, rng, z);
            (world, order, layers, layer_first, particle_steps, spent)
        } else {
            let first = feeder.layer(z_ins);
            if first.is_empty() {
                return Err(Error::invalid(
                    "formwork",
                    &formwork.spec,
                    "room for at least one particle in a layer",
                ));
            }
            let world_order: Vec<u32> = first.iter().map(|e| e.0).collect(); // world id → aggregate index
            let mut world = World::new(bodies_of(&first), &walls_of(formwork), law, tang, params)?;
            world.set_wall_tangential(Tangential {
                mu: p.wall_mu,
                kt_n_per_mm: if p.wall_mu > 0.0 { p.kt_n_per_mm } else { 0.0 },
                ..tang
            })?;
            (world, world_order, 1usize, 0u32, 0u64, 0.0)
        };
    let max_steps = (p.max_ms / dt).ceil() as u64;
    let report_every = (500 / CHECK_EVERY).max(1) * CHECK_EVERY;
    loop {
        let step = world.diagnostics().steps;
        if ckpt.due(step) {
            let elapsed = spent + start.elapsed().as_secs_f64();
            let pour = (
                &world,
                feeder.next,
                &feeder.deferred,
                &feeder.rng,
                &world_order,
                layers,
                layer_first,
                particle_steps,
                z_ins,
                elapsed,
            );
            ckpt.save(step, &pour)?;
        }
        // Nothing is read or changed between the checks: the steps up to the next one in one
        // run (the same bits as step by step; `World::run` saves a pass a step).
        let run = CHECK_EVERY - step % CHECK_EVERY;
        world.run(run)?;
        particle_steps += world.len() as u64 * run;
        let steps = world.diagnostics().steps;
        let t_ms = steps as f64 * dt;
        let ke = translational_ke(&world.internal()) / world.len() as f64;
        let v_max = world.diagnostics().v_max;
        if steps % report_every == 0 {
            progress(&Progress {
                inserted: feeder.inserted(),
                total: n,
                layers,
                t_ms,
                ke_per_particle_mj: ke,
                v_max_mm_per_ms: v_max,
            });
        }
        if !feeder.done() {
            let (top, v_layer) = layer_state(&world.internal(), layer_first);
            let resting = v_layer <= p.settle_v_max_mm_per_ms * 10.0;
            if top < z_ins || resting {
                if resting && top >= z_ins {
                    if !free_height {
                        return Err(Error::invalid(
                            "formwork",
                            &formwork.spec,
                            format!(
                                "a height that holds the pour (it reached {top:.1} mm with particles left)"
                            ),
                        ));
                    }
                    z_ins = top + 0.5 * d_max;
                }
                let placed = feeder.layer(z_ins);
                if placed.is_empty() {
                    return Err(Error::invalid(
                        "formwork",
                        &formwork.spec,
                        "room for at least one particle in a layer",
                    ));
                }
                layer_first = world.len() as u32;
                world_order.extend(placed.iter().map(|e| e.0));
                world.add_bodies(&bodies_of(&placed))?;
                layers += 1;
            }
        } else if ke <= p.settle_ke_per_particle_mj
            && (v_max <= p.settle_v_max_mm_per_ms || {
                let m = Moving::of(&world.internal(), p.settle_v_max_mm_per_ms);
                m.count as f64 <= p.settle_moving_fraction * world.len() as f64 && m.inside_bed()
            })
        {
            break;
        }
        if steps >= max_steps {
            return Err(Error::Unstable(format!(
                "the pour did not settle within max-ms = {} ms ({} of {n} particles in, kinetic energy {ke:.3e} mJ per \
                 particle, largest speed {v_max:.3e} mm/ms); raise max-ms or the damping",
                p.max_ms,
                feeder.inserted()
            )));
        }
    }
    let wall_s = spent + start.elapsed().as_secs_f64();
    let steps = world.diagnostics().steps;
    let moving_at_end = Moving::of(&world.internal(), p.settle_v_max_mm_per_ms).count;

    // Back to aggregate order.
    let bodies = world.bodies();
    let mut x_mm = vec![[0.0; 3]; n];
    for (b, &k) in bodies.iter().zip(&world_order) {
        x_mm[k as usize] = b.x;
    }
    let (mut contacts, mut max_pair) = (0usize, 0.0f64);
    world.for_each_contact(|a, b| {
        contacts += 1;
        let dist = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        max_pair = max_pair.max((a[3] + b[3] - dist) / (2.0 * a[3].min(b[3])));
    });
    let max_overlap_rel = max_pair.max(world.max_wall_overlap_rel());
    drop(world);
    let m = measure(&x_mm, d_mm, formwork)?;
    let lost = m.lost;
    if lost > 0 {
        return Err(Error::Unstable(format!(
            "{lost} particle(s) ended outside the formwork {}: the walls leaked (reduce dt-ms or raise k-mpa)",
            formwork.spec
        )));
    }
    let report = PackReport {
        count: n,
        measures: m,
        phi_global: v_solid / (area * m.surface_height_mm),
        coordination: 2.0 * contacts as f64 / n as f64,
        max_overlap_rel,
        settle_ms: steps as f64 * dt,
        moving_at_end,
        steps,
        layers,
        dt_ms: dt,
        wall_s,
        particle_steps_per_s: particle_steps as f64 / wall_s.max(1e-9),
    };
    Ok(Packed { x_mm, d_mm: d_mm.to_vec(), m_g: m_g.to_vec(), report })
}

#[cfg(test)]
mod tests;
