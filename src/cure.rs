//! Curing (paper §5.2): a packed specimen becomes material. In its formwork, κ of eq 20 is raised
//! from 0 to its final value at the packing stiffness ("a certain, small value is subtracted
//! from the relative contact volume"), which makes every contact cohesive: it pulls while
//! V_rel < κ and breaks for good when the particles come apart (V_rel = 0). Then the stiffness
//! is brought from the packing value to the material value, and the formwork is stripped and
//! the specimen stands on its base plate under gravity.
//!
//! Stiffening is geometric: ln k rises linearly over the steps, and each step's Δt is the
//! stable step of the k it is at (Δt ∝ k^(−1/2)), so every step advances the same fraction of
//! the current wave transit and `stiffen_transits` counts transits at the current stiffness.
//! The self-weight overlaps shrink as k^(−1/2), so most of the specimen's expansion happens in
//! the first decades of k; a linear ramp in time passes them in a small fraction of one transit
//! at that k, and the rebound breaks bonds whose strain range √(2κ/3) is smaller than the
//! overlap (docs/LOAD_CASES.md, "A small κ"). The κ ramp is linear over `ramp_transits`;
//! `ramp_ms = 0` switches cohesion on in one step, the paper's Fig. 7 case.

mod stiffening;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoints, Never};
use crate::dem::vec3::Vec3;
use crate::dem::{NormalLaw, Tangential, VolumeLaw, Wall, World, WorldParams, material_dt};
use crate::geometry::formwork::Formwork;
use crate::specimen::{RigidFit, State, rigid_fit};
use crate::{Error, Result};
use stiffening::fluid;
pub use stiffening::{Stiffening, bonding_k_mpa, overlap_95};

/// The curing protocol. Every field goes into the recipe. Its scales follow from the law, so
/// that the protocol does the same at any k (docs/ENGINE.md, "Scale-free protocols"): durations
/// are in wave transits of the specimen's height (see [`CureParams::transit_ms`]), the
/// tangential spring is a fraction of each contact's bond stiffness k_b, damping a fraction of
/// each contact's critical damping, and the overlap bound of the time step scales with √κ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CureParams {
    /// Material stiffness k of the volume law (eq 20), MPa. Default 1000.
    pub k_mpa: f64,
    /// The final κ of eq 20 (dimensionless, a relative contact volume, > 0). Default 1e-4.
    pub kappa: f64,
    /// Duration of the geometric stiffness ramp from the bonding k to the material k, wave
    /// transits counted at the current k (ln k rises linearly over the steps). Default 12.5.
    pub stiffen_transits: f64,
    /// The stiffness at which the bonds form, MPa: the packing is stiffened to it, unbonded, in
    /// its formwork before the κ ramp (over `prestiffen_transits`). Default: none, which is the
    /// packing's k or, for a small κ, the k at which the packing's overlaps come down to a bond's
    /// rest overlap (see [`bonding_k_mpa`]).
    pub bond_k_mpa: Option<f64>,
    /// Duration of the geometric stiffening from the packing k to the bonding k, wave transits
    /// counted at the current k (none when the two are equal). Default 25.
    pub prestiffen_transits: f64,
    /// Duration of the linear κ ramp, wave transits (0: abrupt activation). Default 50.
    pub ramp_transits: f64,
    /// Settling time in the formwork after the κ ramp, wave transits. Default 12.5.
    pub hold_transits: f64,
    /// Free-standing time on the base plate after stripping, over which the shape is checked,
    /// wave transits. Default 25.
    pub relax_transits: f64,
    /// The stiffening time in ms instead of transits (the same geometric ramp). Default: none.
    pub stiffen_ms: Option<f64>,
    /// The κ ramp in ms instead of transits (0: abrupt activation, Fig. 7). Default: none.
    pub ramp_ms: Option<f64>,
    /// The hold in ms instead of transits. Default: none.
    pub hold_ms: Option<f64>,
    /// The free standing in ms instead of transits. Default: none.
    pub relax_ms: Option<f64>,
    /// Normal damping ζ⊥ as a fraction of each contact's critical damping 2√(k_b m_eff).
    /// Default 0.1.
    pub damping_ratio: f64,
    /// Tangential damping ζ∥ (eq 21), the same kind of fraction. Default 0.05.
    pub damping_ratio_t: f64,
    /// Interparticle Coulomb friction μ with a tangential spring, limited at μ|f⊥ + c| (c the
    /// bond's cohesion, see [`crate::dem::NormalLaw::force_and_cohesion`]); 0 gives the paper's
    /// purely viscous tangential law. Default 0.5.
    pub mu: f64,
    /// Tangential spring with μ > 0 as a fraction of each contact's bond stiffness k_b. Default
    /// 0.2.
    pub kt_ratio: f64,
    /// The largest relative overlap s = h/d_min expected, for the time-step estimate, over √κ
    /// (a bond at rest sits at h/d ≈ 0.82 √κ between equal spheres). Default 5 (s 0.05 at κ 1e-4).
    pub s_max_per_sqrt_kappa: f64,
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
            stiffen_transits: 12.5,
            bond_k_mpa: None,
            prestiffen_transits: 25.0,
            ramp_transits: 50.0,
            hold_transits: 12.5,
            relax_transits: 25.0,
            stiffen_ms: None,
            ramp_ms: None,
            hold_ms: None,
            relax_ms: None,
            damping_ratio: 0.1,
            damping_ratio_t: 0.05,
            mu: 0.5,
            kt_ratio: 0.2,
            s_max_per_sqrt_kappa: 5.0,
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
        check("kappa", self.kappa, "", true)?;
        if self.kappa >= 0.5 {
            return Err(Error::invalid("kappa", self.kappa, "a small relative contact volume, 0 < κ < 0.5"));
        }
        for (name, v) in [
            ("stiffen-transits", self.stiffen_transits),
            ("prestiffen-transits", self.prestiffen_transits),
            ("ramp-transits", self.ramp_transits),
            ("hold-transits", self.hold_transits),
            ("relax-transits", self.relax_transits),
        ] {
            check(name, v, "", false)?;
        }
        for (name, v) in [
            ("stiffen-ms", self.stiffen_ms),
            ("ramp-ms", self.ramp_ms),
            ("hold-ms", self.hold_ms),
            ("relax-ms", self.relax_ms),
        ] {
            if let Some(v) = v {
                check(name, v, "ms", false)?;
            }
        }
        if let Some(k) = self.bond_k_mpa {
            check("bond-k-mpa", k, "MPa", true)?;
        }
        check("damping-ratio", self.damping_ratio, "", false)?;
        check("damping-ratio-t", self.damping_ratio_t, "", false)?;
        check("mu", self.mu, "", false)?;
        check("kt-ratio", self.kt_ratio, "", true)?;
        check("s-max-per-sqrt-kappa", self.s_max_per_sqrt_kappa, "", true)?;
        check("gravity", self.gravity_mm_per_ms2, "mm/ms²", false)?;
        check("skin-dmin", self.skin_dmin, "", true)?;
        Ok(())
    }

    /// The tangential law.
    pub fn tangential(&self) -> Tangential {
        Tangential {
            mu: self.mu,
            kt_ratio: if self.mu > 0.0 { self.kt_ratio } else { 0.0 },
            zeta_t: self.damping_ratio_t,
            ..Default::default()
        }
    }

    /// The material's volume law.
    pub fn law(&self) -> VolumeLaw {
        VolumeLaw {
            k_mpa: self.k_mpa,
            gamma_n_per_ms: 0.0,
            s_max: self.s_max_per_sqrt_kappa * self.kappa.sqrt(),
            zeta_n: self.damping_ratio,
            kappa_bond: self.kappa,
        }
    }

    /// The time step for particles of diameters `d` and masses `m`: the stable step of the
    /// material law, capped so that damping stays well resolved.
    pub fn dt_ms(&self, d: &[f64], m: &[f64]) -> f64 {
        material_dt(&self.law(), &self.tangential(), d, m)
    }

    /// The strain of a bond at rest, h/d between equal spheres: √(2κ/3) (docs/REFERENCE.md,
    /// "Bond stiffness").
    pub fn bond_strain(&self) -> f64 {
        (2.0 * self.kappa / 3.0).sqrt()
    }

    /// The wave speed of a chain of bonded spheres, d √(k_b/m), averaged over the particles
    /// (diameters `d`, masses `m`), mm/ms: the a-priori speed that transits count in. A packed
    /// 3D specimen carries waves at about half of it (docs/ENGINE.md).
    pub fn wave_speed_mm_per_ms(&self, d: &[f64], m: &[f64]) -> f64 {
        let law = self.law();
        let sum: f64 =
            d.iter().zip(m).map(|(&d, &m)| d * (law.bond_stiffness(d / 2.0, d / 2.0) / m).sqrt()).sum();
        sum / d.len().max(1) as f64
    }

    /// One wave transit of a specimen `h_mm` long made of particles `d`, `m`, ms.
    pub fn transit_ms(&self, h_mm: f64, d: &[f64], m: &[f64]) -> f64 {
        h_mm / self.wave_speed_mm_per_ms(d, m)
    }

    /// The duration of the κ ramp, ms, on a specimen whose transit is `transit_ms` at this
    /// material's k, the ramp running at `bond_k_mpa`, whose transit is √(k/k_bond) times longer.
    pub fn ramp_ms_at(&self, bond_k_mpa: f64, transit_ms: f64) -> f64 {
        self.ramp_ms.unwrap_or(self.ramp_transits * transit_ms * (self.k_mpa / bond_k_mpa).sqrt())
    }

    /// The stiffness at which the bonds form on a packing of stiffness `pack_k_mpa` whose
    /// contacts overlap `s95` (the 95th percentile of h/d_min over its contacts): `bond_k_mpa`
    /// if given, else [`bonding_k_mpa`].
    pub fn bond_k_at(&self, pack_k_mpa: f64, s95: f64) -> f64 {
        self.bond_k_mpa.unwrap_or_else(|| bonding_k_mpa(pack_k_mpa, s95, self.kappa))
    }

    /// The durations of the hold and the free standing, ms, for one transit of `transit_ms` (the
    /// ramp's is [`CureParams::ramp_ms_at`], the stiffening's [`Stiffening::ms`]).
    pub fn hold_and_relax_ms(&self, transit_ms: f64) -> [f64; 2] {
        let of = |ms: Option<f64>, n: f64| ms.unwrap_or(n * transit_ms);
        [of(self.hold_ms, self.hold_transits), of(self.relax_ms, self.relax_transits)]
    }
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
    /// One wave transit of the packed height at the chain wave speed, ms (the unit of the phases).
    #[serde(default)]
    pub transit_ms: f64,
    /// The stiffness at which the bonds formed, MPa (see [`bonding_k_mpa`]).
    #[serde(default)]
    pub bond_k_mpa: f64,
    /// The packing's relative overlap h/d_min, 95th percentile over its contacts.
    #[serde(default)]
    pub overlap_95: f64,
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// Progress of a cure, for a progress bar.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The phase: `prestiffen`, `ramp`, `stiffen`, `hold`, `stand`.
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
    /// The stiffness at which the bonds form, MPa.
    bond_k_mpa: f64,
    /// The packing's relative overlap, 95th percentile.
    overlap_95: f64,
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
    // The bonds form in the packing's soft state (stiffened first only as far as a small κ
    // needs) and the material then stiffens, so that the bond network is the packing's whatever
    // k (docs/ENGINE.md, "Scale-free protocols"): the ramp runs at the bonding k with its own
    // step and transit, the stiffenings step at the k they are at, the rest at the material's.
    let dt_at_k = |k_mpa: f64| CureParams { k_mpa, ..*p }.dt_ms(&packed.d_mm, &packed.m_g);
    let (dt_soft, dt) = (dt_at_k(pack_k_mpa), dt_at_k(p.k_mpa));
    let material = p.law();
    let law_at = |k_mpa: f64| VolumeLaw { k_mpa, ..material };
    let mut run = match ckpt.resume::<Curing>() {
        Some(run) => run,
        None => {
            let params = WorldParams {
                dt_ms: dt_soft,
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
            world.set_wall_tangential(Tangential { zeta_t: p.damping_ratio_t, ..Default::default() })?;
            if !p.rotations {
                world.freeze_rotations();
            }
            // Before the bonds form the packing rearranges as a fluid would: without friction
            // (with it, sticking contacts hold the grains while the overlaps relax, and a third
            // of the contacts open; docs/LOAD_CASES.md, "A small κ").
            world.set_tangential(fluid(p))?;
            let s95 = overlap_95(&State::of_world(&world));
            Curing {
                world,
                t: 0,
                bond_k_mpa: p.bond_k_at(pack_k_mpa, s95),
                overlap_95: s95,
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
    let bond_k = run.bond_k_mpa;
    let dt_bond = dt_at_k(bond_k);
    // One transit of the packed height at the material's k, and the steps one takes at any k.
    let (bottom, top) = packed.extent(2);
    let transit_ms = p.transit_ms(top - bottom, &packed.d_mm, &packed.m_g);
    let steps_per_transit = transit_ms / dt;
    let [hold_ms, relax_ms] = p.hold_and_relax_ms(transit_ms);
    let ramp_ms = p.ramp_ms_at(bond_k, transit_ms);
    let steps_of = |ms: f64, dt: f64| (ms / dt).round() as u64;
    let prestiffening = if bond_k == pack_k_mpa {
        Stiffening { k0_mpa: pack_k_mpa, k1_mpa: bond_k, steps: 0, dt0_ms: dt_soft }
    } else {
        Stiffening::over_transits(pack_k_mpa, bond_k, dt_soft, p.prestiffen_transits, steps_per_transit)
    };
    let stiffening = match p.stiffen_ms {
        Some(ms) => Stiffening::over_ms(bond_k, p.k_mpa, dt_bond, ms),
        None => Stiffening::over_transits(bond_k, p.k_mpa, dt_bond, p.stiffen_transits, steps_per_transit),
    };
    let (n_pre, n_ramp, n_stiffen) = (prestiffening.steps, steps_of(ramp_ms, dt_bond), stiffening.steps);
    let (n_hold, n_relax) = (steps_of(hold_ms, dt), steps_of(relax_ms, dt));
    let all_steps = [n_pre, n_ramp, n_stiffen, n_hold, n_relax].iter().map(|&n| n as f64).sum::<f64>();
    crate::resources::check_duration(
        "cure",
        &format!("{all_steps:.3e} steps"),
        all_steps,
        packed.len() as f64,
    )?;
    // Phase ends, in steps: prestiffen | ramp | stiffen | hold | strip and stand.
    let ramp_at = n_pre;
    let (stiffen_at, hold_at) = (ramp_at + n_ramp, ramp_at + n_ramp + n_stiffen);
    let strip_at = hold_at + n_hold;
    let end = strip_at + n_relax;
    let total_ms = prestiffening.ms() + ramp_ms + stiffening.ms() + hold_ms + relax_ms;
    let t_ms = |t: u64| {
        prestiffening.ms_until(t)
            + t.saturating_sub(ramp_at).min(n_ramp) as f64 * dt_bond
            + stiffening.ms_until(t.saturating_sub(stiffen_at))
            + t.saturating_sub(hold_at) as f64 * dt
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
            world.params.dt_ms = dt_bond;
            world.set_law(law_at(bond_k))?;
            world.set_tangential(p.tangential())?;
            let before = State::of_world(world);
            run.contacts_before = before.contacts.len();
            (run.z_before, run.r_before) = moments(&before.x_mm, &before.m_g);
            if n_ramp == 0 {
                world.set_kappa_all(p.kappa);
            }
        }
        if t == stiffen_at {
            // From here on a contact that forms is not bonded.
            world.params.kappa_new = 0.0;
        }
        if t == hold_at {
            world.set_law(material)?;
            world.params.dt_ms = dt;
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
        // The phase and how many of its steps to take in one run: the hold and the stand change
        // nothing from step to step, so they run to the next phase end or progress report at
        // once (the same bits as step by step; `World::run` saves a pass a step).
        let (phase, steps) = if t < ramp_at {
            world.params.dt_ms = prestiffening.dt_at(t);
            world.set_law(law_at(prestiffening.k_at(t + 1)))?;
            ("prestiffen", 1)
        } else if t < stiffen_at {
            world.set_kappa_all(p.kappa * (t + 1 - ramp_at) as f64 / n_ramp as f64);
            ("ramp", 1)
        } else if t < hold_at {
            let s = t - stiffen_at;
            world.params.dt_ms = stiffening.dt_at(s);
            world.set_law(law_at(stiffening.k_at(s + 1)))?;
            ("stiffen", 1)
        } else {
            let (phase, next) = if t < strip_at { ("hold", strip_at) } else { ("stand", end) };
            (phase, (next - t).min(every - t % every))
        };
        world.run(steps)?;
        run.t += steps;
        if run.t.is_multiple_of(every) {
            progress(&Progress { phase, t_ms: t_ms(run.t), total_ms, bonds: world.bonds() });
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
        transit_ms,
        bond_k_mpa: bond_k,
        overlap_95: run.overlap_95,
        steps: world.diagnostics().steps,
        wall_s: run.spent_s + start.elapsed().as_secs_f64(),
    };
    Ok((cured, report))
}

#[cfg(test)]
mod tests;
