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
//! Contacts follow the paper's volume law with κ = 0 (repulsive only), normal damping (per unit
//! mass, γ⊥, and scaled with the pair, ζ⊥: docs/PACKING.md, "Damping that scales with the
//! grain") and the viscous tangential damping of eq 21, plus (by default) a Coulomb friction
//! spring: without it the pack keeps creeping and compacting for as long as one waits, so that φ would depend
//! on when settling is declared (`mu = 0` gives the paper's frictionless law). The packing
//! stiffness is chosen for speed: overlaps under self-weight scale as h/d ≈ √(2F/(π k))/d with
//! F the contact force, and the largest ones sit where a small particle carries a large one
//! deep in the pack (F ≈ p·D_max², p = ρ φ g depth). The default k = 50 MPa keeps them near
//! 1–2 % of d for specimens about 100 mm tall; the achieved largest overlap is reported.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoints, Never};
use crate::dem::{Body, Tangential, VolumeLaw, World, WorldParams, material_dt};
use crate::dem::{Cylinder, Wall};
use crate::geometry::ball_volume;
use crate::geometry::formwork::{Formwork, Section};
use crate::rng::Stream;
use crate::{Error, Result};

mod feeder;
mod measure;
mod motion;
mod params;

use feeder::Feeder;
#[cfg(test)]
use measure::core_fraction;
pub use measure::{Measures, measure};
use motion::{Moving, layer_state, translational_ke};
pub use params::PackParams;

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

    let (law, tang) = p.laws();
    let dt = if p.dt_ms > 0.0 { p.dt_ms } else { material_dt(&law, &tang, d_mm, m_g) };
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
