//! The packing protocol's parameters ([`PackParams`]): what `src/pack.rs` runs, each with its
//! meaning, unit and default; every field enters the recipe (`runner::stages::pack_recipe`).

use serde::{Deserialize, Serialize};

use crate::dem::{Tangential, VolumeLaw};
use crate::{Error, Result};

/// The packing protocol. Every field enters the recipe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PackParams {
    /// Force scale k of the volume law while packing, MPa. Default 50.
    pub k_mpa: f64,
    /// Normal damping γ⊥ (force γ⊥ m_eff v⊥), 1/ms, on top of `zeta_n`. Default 0. A rate per
    /// unit mass damps a pair less the smaller it is (5 /ms, the default before `zeta_n`, leaves
    /// equal 2 mm spheres a restitution of 0.65 and 16 mm ones none).
    pub gamma_n_per_ms: f64,
    /// Normal damping as a fraction ζ⊥ of each contact's critical damping 2√(k_s m_eff), with
    /// k_s the contact's stiffness dF/dh at the relative overlap `s_max` (k_s = 2π k s_max r for
    /// equal spheres of radius r): a damping that scales with the pair, so that grains of every
    /// size rebound alike, where γ⊥ leaves the fines bouncing (docs/PACKING.md, "Damping that
    /// scales with the grain"). Adds to γ⊥. Default 0.2 (restitution 0.23 at every size); 0
    /// leaves it out of the recipe, and with γ⊥ 5 gives the packs made before it.
    #[serde(default)]
    pub zeta_n: f64,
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
    /// Time step, ms; 0 means the stable step, [`crate::dem::material_dt`] of the set: the
    /// stable step capped at 0.25 over the largest damping rate of a contact between equal
    /// spheres (γ⊥ + γ∥ + 2ζ⊥ω; 0.25/(γ⊥ + γ∥) without ζ⊥), which keeps the explicit damping
    /// stable for a particle with a floor and six neighbours (summed damping rate ≈ 4 times a
    /// contact's, Verlet needs rate·Δt < 2). Default 0.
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
            gamma_n_per_ms: 0.0,
            zeta_n: 0.2,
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
    /// The contact laws of the pour: the volume law with κ = 0, its damping γ⊥ plus ζ⊥ of the
    /// stiffness at `s_max` (a bond scale κ_b = 1.5 s_max², the lens of two equal spheres at that
    /// relative overlap over a sphere's volume; none without ζ⊥), and the tangential damping
    /// and friction spring.
    pub fn laws(&self) -> (VolumeLaw, Tangential) {
        let law = VolumeLaw {
            k_mpa: self.k_mpa,
            gamma_n_per_ms: self.gamma_n_per_ms,
            s_max: self.s_max,
            zeta_n: self.zeta_n,
            kappa_bond: if self.zeta_n > 0.0 { 1.5 * self.s_max * self.s_max } else { 0.0 },
        };
        let tang = Tangential {
            gamma_t_per_ms: self.gamma_t_per_ms,
            mu: self.mu,
            kt_n_per_mm: if self.mu > 0.0 { self.kt_n_per_mm } else { 0.0 },
            ..Default::default()
        };
        (law, tang)
    }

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
        check_each(&positive, |v| v > 0.0, "a finite number > 0")?;
        let non_negative = [
            ("gamma-n-per-ms", self.gamma_n_per_ms),
            ("zeta-n", self.zeta_n),
            ("gamma-t-per-ms", self.gamma_t_per_ms),
            ("dt-ms", self.dt_ms),
            ("mu", self.mu),
            ("kt-n-per-mm", self.kt_n_per_mm),
            ("wall-mu", self.wall_mu),
            ("gravity-mm-per-ms2", self.gravity_mm_per_ms2),
            ("insert-speed-mm-per-ms", self.insert_speed_mm_per_ms),
        ];
        check_each(&non_negative, |v| v >= 0.0, "a finite number ≥ 0")?;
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

/// The first of `fields` (name, value) that is not finite or fails `ok`, as an error naming it.
fn check_each(fields: &[(&str, f64)], ok: impl Fn(f64) -> bool, expected: &str) -> Result<()> {
    match fields.iter().find(|&&(_, v)| !(v.is_finite() && ok(v))) {
        Some(&(name, v)) => Err(Error::invalid(name, v, expected)),
        None => Ok(()),
    }
}
