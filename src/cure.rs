//! Curing (paper §5.2): a packed specimen becomes material. In its formwork, the packing
//! stiffness is brought to the material stiffness, then κ of eq 20 is raised from 0 to its final
//! value ("a certain, small value is subtracted from the relative contact volume"), which makes
//! every contact cohesive: it pulls while V_rel < κ and breaks for good when the particles come
//! apart (V_rel = 0). Then the formwork is stripped and the specimen stands on its base plate
//! under gravity.
//!
//! Stiffening: k rises linearly in time from the packing value to the material value over
//! `stiffen_ms`. The equilibrium overlap under a given load scales as h ∝ k^(−1/2), so the
//! contacts open smoothly as k grows; over many oscillation periods (the default is ~100 periods
//! of the stiffest contact) nothing jumps. The κ ramp is linear over `ramp_ms`; `ramp_ms = 0`
//! switches cohesion on in one step, the paper's Fig. 7 case.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoints, Never};
use crate::dem::vec3::Vec3;
use crate::dem::{Tangential, VolumeLaw, Wall, World, WorldParams, stable_dt};
use crate::geometry::formwork::Formwork;
use crate::specimen::{RigidFit, State, rigid_fit};
use crate::{Error, Result};

/// The curing protocol. Every field goes into the recipe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CureParams {
    /// Material stiffness k of the volume law (eq 20), MPa. Default 1000.
    pub k_mpa: f64,
    /// The final κ of eq 20 (dimensionless, a relative contact volume). Default 1e-4.
    pub kappa: f64,
    /// Duration of the linear κ ramp, ms (0: abrupt activation). Default 10.
    pub ramp_ms: f64,
    /// Duration of the linear stiffness ramp from the packing k, ms. Default 5.
    pub stiffen_ms: f64,
    /// Settling time in the formwork after the κ ramp, ms. Default 5.
    pub hold_ms: f64,
    /// Free-standing time on the base plate after stripping, over which the shape is checked,
    /// ms. Default 10.
    pub relax_ms: f64,
    /// Normal damping γ⊥ (eq 20), 1/ms. Default 5.
    pub gamma_n_per_ms: f64,
    /// Tangential damping γ∥ (eq 21), 1/ms. Default 2.
    pub gamma_t_per_ms: f64,
    /// Interparticle Coulomb friction μ with a tangential spring, limited at μ|f⊥ + c| (c the
    /// bond's cohesion, see [`crate::dem::NormalLaw::force_and_cohesion`]); 0 gives the paper's
    /// purely viscous tangential law. Default 0.5.
    pub mu: f64,
    /// Tangential spring stiffness with μ > 0, N/mm. Default 10 (about a third of the normal
    /// stiffness of a 2.5 mm bond at κ = 1e-4 and k = 1000 MPa, which gives a Poisson ratio
    /// near 0.2; scale it with k).
    pub kt_n_per_mm: f64,
    /// Largest relative overlap s = h/d_min expected, for the time-step estimate. Default 0.05.
    pub s_max: f64,
    /// Whether particles rotate. Default false: the paper's model has no rotations, and with
    /// them a particle held by one or two bonds rolls around its partners (a mechanism) since
    /// contacts carry no moment; without them the tangential springs hold it.
    pub rotations: bool,
    /// Gravity, mm/ms². Default 9.81e-3.
    pub gravity_mm_per_ms2: f64,
    /// Verlet skin over the smallest diameter. Default 0.1.
    pub skin_dmin: f64,
}

impl Default for CureParams {
    fn default() -> Self {
        Self {
            k_mpa: 1000.0,
            kappa: 1e-4,
            ramp_ms: 10.0,
            stiffen_ms: 5.0,
            hold_ms: 5.0,
            relax_ms: 10.0,
            gamma_n_per_ms: 5.0,
            gamma_t_per_ms: 2.0,
            mu: 0.5,
            kt_n_per_mm: 10.0,
            s_max: 0.05,
            rotations: false,
            gravity_mm_per_ms2: 9.81e-3,
            skin_dmin: 0.1,
        }
    }
}

/// Whether `v` is finite and ≥ 0 (or > 0 with `strict`), else an error naming `name`.
pub(crate) fn check(name: &str, v: f64, unit: &str, strict: bool) -> Result<()> {
    let ok = v.is_finite() && if strict { v > 0.0 } else { v >= 0.0 };
    if ok {
        Ok(())
    } else {
        let bound = if strict { "> 0" } else { "≥ 0" };
        Err(Error::invalid(name, format!("{v} {unit}").trim(), format!("a finite number {bound}")))
    }
}

impl CureParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        check("k-mpa", self.k_mpa, "MPa", true)?;
        check("kappa", self.kappa, "", false)?;
        if self.kappa >= 0.5 {
            return Err(Error::invalid("kappa", self.kappa, "a small relative contact volume, 0 ≤ κ < 0.5"));
        }
        check("ramp-ms", self.ramp_ms, "ms", false)?;
        check("stiffen-ms", self.stiffen_ms, "ms", false)?;
        check("hold-ms", self.hold_ms, "ms", false)?;
        check("relax-ms", self.relax_ms, "ms", false)?;
        check("gamma-n", self.gamma_n_per_ms, "1/ms", false)?;
        check("gamma-t", self.gamma_t_per_ms, "1/ms", false)?;
        check("mu", self.mu, "", false)?;
        check("kt", self.kt_n_per_mm, "N/mm", true)?;
        check("s-max", self.s_max, "", true)?;
        check("gravity", self.gravity_mm_per_ms2, "mm/ms²", false)?;
        check("skin-dmin", self.skin_dmin, "", true)?;
        Ok(())
    }

    /// The tangential law.
    pub fn tangential(&self) -> Tangential {
        Tangential {
            gamma_t_per_ms: self.gamma_t_per_ms,
            mu: self.mu,
            kt_n_per_mm: if self.mu > 0.0 { self.kt_n_per_mm } else { 0.0 },
            ..Default::default()
        }
    }

    /// The material's volume law.
    pub fn law(&self) -> VolumeLaw {
        VolumeLaw { k_mpa: self.k_mpa, gamma_n_per_ms: self.gamma_n_per_ms, s_max: self.s_max }
    }

    /// The time step for particles of diameters `d` and masses `m`: the stable step of the
    /// material law, capped at 0.25/(γ⊥ + γ∥) so that damping stays well resolved.
    pub fn dt_ms(&self, d: &[f64], m: &[f64]) -> f64 {
        material_dt(&self.law(), &self.tangential(), d, m)
    }
}

/// The time step of `law` and `tang` for diameters `d` and masses `m` (see [`CureParams::dt_ms`]).
pub fn material_dt(law: &VolumeLaw, tang: &Tangential, d: &[f64], m: &[f64]) -> f64 {
    let stable = stable_dt(law, tang, d.iter().zip(m).map(|(&d, &m)| (d / 2.0, m)));
    stable.min(0.25 / (law.gamma_n_per_ms + tang.gamma_t_per_ms).max(1e-300))
}

/// What curing did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CureReport {
    /// Particles.
    pub count: usize,
    /// Touching contacts when the κ ramp starts.
    pub contacts_before: usize,
    /// Intact bonds (touching, κ > 0) at the end, after stripping and standing.
    pub contacts_after: usize,
    /// Bonds that broke during curing (premature cracks): during the ramp, the hold and after
    /// stripping.
    pub contacts_lost: u64,
    /// Of those, the ones lost after stripping.
    pub lost_after_strip: u64,
    /// Axial shrinkage over the ramp and hold: 1 − z̄_after/z̄_before with z̄ the mass-weighted
    /// mean height above the base plate (positive: contraction).
    pub shrinkage_axial: f64,
    /// Lateral shrinkage: 1 − R_after/R_before with R the mass-weighted RMS distance from the
    /// vertical axis through the centre of mass.
    pub shrinkage_lateral: f64,
    /// The largest particle displacement over the free-standing time after stripping, mm.
    pub max_displacement_mm: f64,
    /// The largest displacement of a particle of the held body (at least 3 intact bonds) left
    /// after taking off the body's best rigid-body motion, mm.
    pub max_deformation_mm: f64,
    /// Particles with fewer than 3 intact bonds at the end: loose grains on the surface and
    /// rattlers in pores (a point held by fewer than three central bonds is not held in 3D).
    /// They move as they please and are left out of `max_deformation_mm`.
    pub loose_particles: usize,
    /// Smallest diameter, mm (the yardstick of `keeps_shape`).
    pub d_min_mm: f64,
    /// True when `max_deformation_mm` < 1 % of `d_min_mm`: the held body stands as it was cast.
    pub keeps_shape: bool,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// Progress of a cure, for a progress bar.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The phase: `stiffen`, `ramp`, `hold`, `stand`.
    pub phase: &'static str,
    /// Simulated time, ms.
    pub t_ms: f64,
    /// Total simulated time of the protocol, ms.
    pub total_ms: f64,
    /// Intact bonds now.
    pub bonds: usize,
}

/// Mass-weighted mean height and RMS distance from the vertical axis through the centre of mass.
fn moments(x: &[Vec3], m: &[f64]) -> (f64, f64) {
    let mass: f64 = m.iter().sum();
    let (mut cx, mut cy, mut z) = (0.0, 0.0, 0.0);
    for (p, &mi) in x.iter().zip(m) {
        cx += mi * p[0] / mass;
        cy += mi * p[1] / mass;
        z += mi * p[2] / mass;
    }
    let r2: f64 =
        x.iter().zip(m).map(|(p, &mi)| mi * ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)) / mass).sum();
    (z, r2.sqrt())
}

/// The cure's whole state at the top of its loop, as checkpoints keep it.
#[derive(Serialize, Deserialize)]
struct Curing {
    world: World<VolumeLaw>,
    /// Steps taken.
    t: u64,
    contacts_before: usize,
    z_before: f64,
    r_before: f64,
    /// Centres at the end of the hold (empty before).
    held_x: Vec<Vec3>,
    z_after: f64,
    r_after: f64,
    lost_before_strip: u64,
    /// Wall time spent before this process, s.
    spent_s: f64,
}

/// Cures the packed specimen `packed` (positions at rest, `pack_k_mpa` its packing stiffness)
/// in its `formwork`, strips it and lets it stand. Returns the cured state (the world's last
/// state, particles in the packed specimen's id order) and the report.
pub fn cure(
    packed: &State,
    pack_k_mpa: f64,
    formwork: &Formwork,
    p: &CureParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(State, CureReport)> {
    cure_with(packed, pack_k_mpa, formwork, p, progress, &mut Never)
}

/// [`cure`], writing checkpoints through `ckpt` and resuming from its last one.
pub fn cure_with(
    packed: &State,
    pack_k_mpa: f64,
    formwork: &Formwork,
    p: &CureParams,
    progress: &mut dyn FnMut(&Progress),
    ckpt: &mut dyn Checkpoints,
) -> Result<(State, CureReport)> {
    p.validate()?;
    check("pack k", pack_k_mpa, "MPa", true)?;
    let start = Instant::now();
    let n = packed.len();
    let d_min = packed.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let dt = p.dt_ms(&packed.d_mm, &packed.m_g);
    let material = p.law();
    let law_at = |k_mpa: f64| VolumeLaw { k_mpa, ..material };
    let steps_of = |ms: f64| (ms / dt).round() as u64;
    let (n_stiffen, n_ramp, n_hold, n_relax) =
        (steps_of(p.stiffen_ms), steps_of(p.ramp_ms), steps_of(p.hold_ms), steps_of(p.relax_ms));
    // Phase ends, in steps: stiffen | ramp | hold | strip and stand.
    let (ramp_at, hold_at, strip_at) = (n_stiffen, n_stiffen + n_ramp, n_stiffen + n_ramp + n_hold);
    let end = strip_at + n_relax;
    let total_ms = p.stiffen_ms + p.ramp_ms + p.hold_ms + p.relax_ms;
    let mut run = match ckpt.resume::<Curing>() {
        Some(run) => run,
        None => {
            let params = WorldParams {
                dt_ms: dt,
                gravity: [0.0, 0.0, -p.gravity_mm_per_ms2],
                skin_mm: p.skin_dmin * d_min,
                kappa_new: 0.0,
            };
            let mut world = World::new(
                packed.bodies(),
                &crate::pack::walls_of(formwork),
                law_at(pack_k_mpa),
                p.tangential(),
                params,
            )?;
            // The formwork is oiled (frictionless), as in packing.
            world
                .set_wall_tangential(Tangential { gamma_t_per_ms: p.gamma_t_per_ms, ..Default::default() })?;
            if !p.rotations {
                world.freeze_rotations();
            }
            Curing {
                world,
                t: 0,
                contacts_before: 0,
                z_before: 0.0,
                r_before: 0.0,
                held_x: Vec::new(),
                z_after: 0.0,
                r_after: 0.0,
                lost_before_strip: 0,
                spent_s: 0.0,
            }
        }
    };
    let every = 200;
    loop {
        let t = run.t;
        if ckpt.due(t) {
            // The saved wall time includes this process's share.
            let now = start.elapsed().as_secs_f64();
            run.spent_s += now;
            ckpt.save(t, &run)?;
            run.spent_s -= now;
        }
        // What happens at the phase ends (they may coincide), then one step of the phase.
        let world = &mut run.world;
        if t == ramp_at {
            world.set_law(material)?;
            let before = State::of_world(world);
            run.contacts_before = before.contacts.len();
            (run.z_before, run.r_before) = moments(&before.x_mm, &before.m_g);
            if n_ramp == 0 {
                world.set_kappa_all(p.kappa);
            }
        }
        if t == hold_at {
            // From here on a contact that forms is not bonded.
            world.params.kappa_new = 0.0;
        }
        if t == strip_at {
            let held = State::of_world(world);
            (run.z_after, run.r_after) = moments(&held.x_mm, &held.m_g);
            run.held_x = held.x_mm;
            run.lost_before_strip = world.diagnostics().broken;
            // Strip: only the base plate stays.
            world.set_walls(&[Wall::plane([0.0; 3], [0.0, 0.0, 1.0])])?;
        }
        if t == end {
            break;
        }
        let phase = if t < ramp_at {
            let s = t + 1;
            world.set_law(law_at(pack_k_mpa + (p.k_mpa - pack_k_mpa) * s as f64 / n_stiffen as f64))?;
            "stiffen"
        } else if t < hold_at {
            world.set_kappa_all(p.kappa * (t + 1 - ramp_at) as f64 / n_ramp as f64);
            "ramp"
        } else if t < strip_at {
            "hold"
        } else {
            "stand"
        };
        world.step()?;
        run.t += 1;
        if run.t.is_multiple_of(every) {
            progress(&Progress { phase, t_ms: run.t as f64 * dt, total_ms, bonds: world.bonds() });
        }
    }
    let world = &run.world;
    let cured = State::of_world(world);
    let max_displacement_mm = rigid_fit(&run.held_x, &cured.x_mm, &cured.m_g).max_displacement_mm;
    let mut bonds = vec![0u32; n];
    for (i, j) in cured.bonds() {
        bonds[i as usize] += 1;
        bonds[j as usize] += 1;
    }
    let held: Vec<usize> = (0..n).filter(|&k| bonds[k] >= 3).collect();
    let pick = |x: &[Vec3]| held.iter().map(|&k| x[k]).collect::<Vec<_>>();
    let masses: Vec<f64> = held.iter().map(|&k| cured.m_g[k]).collect();
    let RigidFit { max_deformation_mm, .. } = rigid_fit(&pick(&run.held_x), &pick(&cured.x_mm), &masses);
    let broken = world.diagnostics().broken;
    let report = CureReport {
        count: n,
        contacts_before: run.contacts_before,
        contacts_after: world.bonds(),
        contacts_lost: broken,
        lost_after_strip: broken - run.lost_before_strip,
        shrinkage_axial: 1.0 - run.z_after / run.z_before,
        shrinkage_lateral: 1.0 - run.r_after / run.r_before,
        max_displacement_mm,
        max_deformation_mm,
        loose_particles: n - held.len(),
        d_min_mm: d_min,
        keeps_shape: max_deformation_mm < 0.01 * d_min,
        dt_ms: dt,
        steps: world.diagnostics().steps,
        wall_s: run.spent_s + start.elapsed().as_secs_f64(),
    };
    Ok((cured, report))
}
