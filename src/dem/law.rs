//! Contact laws, composed of a normal law (the paper's volume law, or Hooke for comparisons with
//! other DEM codes), a tangential law (viscous damping, eq 21, plus an optional Coulomb spring
//! with history) and the cohesion offset κ of eq 20, stored per contact.

use std::f64::consts::PI;

use crate::geometry::{lens_volume_inv, sphere_volume, wall_cap_volume};

/// The geometry and kinematics of one contact, as a normal law needs them.
#[derive(Debug, Clone, Copy)]
pub struct ContactGeom {
    /// Overlap (penetration depth) h = r_i + r_j − D, mm; for a wall r_i − distance.
    pub h: f64,
    /// Centre distance D, mm (for a wall: r_i − h).
    pub dist: f64,
    /// Its inverse 1/D, 1/mm (the kernel has it for the normal; the volume law's lens reads it);
    /// NaN for a wall, whose cap volume does not need it.
    pub inv_dist: f64,
    /// Radius of particle i, mm.
    pub ri: f64,
    /// Radius of the partner, mm; `f64::INFINITY` for a wall.
    pub rj: f64,
    /// Effective mass 1/m_eff = 1/m_i + 1/m_j (m_i for a wall), g.
    pub m_eff: f64,
    /// Normal relative velocity (v_i − v_j)·n, mm/ms; positive when separating.
    pub vn: f64,
    /// Cohesion offset κ of this contact (eq 20), dimensionless.
    pub kappa: f64,
    /// The pair's bond stiffness k_b (see [`NormalLaw::bond_stiffness`]), N/mm; 0 when the laws
    /// scale nothing with it.
    pub kb: f64,
    /// Its critical damping 2√(k_b m_eff), g/ms (0 with `kb`).
    pub c_crit: f64,
}

impl ContactGeom {
    /// The geometry with the pair's bond stiffness and critical damping filled in from `law`
    /// (when it has a bond scale; else they stay 0).
    #[inline(always)]
    pub fn with_bond<L: NormalLaw>(mut self, law: &L) -> Self {
        [self.kb, self.c_crit] = Self::bond_terms(law, self.ri, self.rj, self.m_eff);
        self
    }

    /// The bond stiffness k_b of radii `ri`, `rj` under `law` and its critical damping
    /// 2√(k_b m_eff); both 0 when the law has no bond scale.
    #[inline(always)]
    pub fn bond_terms<L: NormalLaw>(law: &L, ri: f64, rj: f64, m_eff: f64) -> [f64; 2] {
        let kb = law.bond_stiffness(ri, rj);
        if kb > 0.0 { [kb, 2.0 * (kb * m_eff).sqrt()] } else { [0.0, 0.0] }
    }
}

/// A normal law's terms of one pair's radii ([`NormalLaw::radii_terms`]); for the volume law
/// k/d of the force, (k/d) V_min of the force's offset and of the cohesion.
pub type RadiiTerms = [f64; 3];

/// A normal force law. `force` is the normal force on particle i along n (pointing from the
/// partner to i), N: positive pushes apart.
pub trait NormalLaw: Sync + Send {
    /// The normal force, N.
    fn force(&self, g: &ContactGeom) -> f64;
    /// The normal force and its cohesive part c ≥ 0 (the attraction the law adds, N), so that
    /// friction can be limited by μ|f⊥ + c|: a bond resists shear up to μ times its repulsive
    /// part, which at rest (f⊥ ≈ 0) is its cohesion. Without cohesion c = 0 and the limit is
    /// the usual μ|f⊥|.
    #[inline]
    fn force_and_cohesion(&self, g: &ContactGeom) -> (f64, f64) {
        (self.force(g), 0.0)
    }
    /// Terms of the normal law that depend only on the radii `ri`, `rj` (`f64::INFINITY`: a
    /// wall), which [`NormalLaw::force_and_cohesion_with`] reads instead of computing them
    /// (kept per listed pair by the world where they pay). Default none.
    #[inline(always)]
    fn radii_terms(&self, _ri: f64, _rj: f64) -> RadiiTerms {
        [0.0; 3]
    }
    /// [`NormalLaw::force_and_cohesion`] with the contact's [`NormalLaw::radii_terms`] given,
    /// the same numbers operation for operation. Default: they are not read.
    #[inline(always)]
    fn force_and_cohesion_with(&self, g: &ContactGeom, _radii: &RadiiTerms) -> (f64, f64) {
        self.force_and_cohesion(g)
    }
    /// The largest contact stiffness dF/dh to expect for particles up to radius `r_max`, N/mm
    /// (for the time-step estimate).
    fn max_stiffness(&self, r_max: f64) -> f64;
    /// The stiffness dF/dh of a bond at rest between radii `ri` and `rj` (`f64::INFINITY`: a
    /// wall), N/mm: the scale that the tangential spring and critical damping are fractions of.
    /// Default 0 (the law has none, and nothing scales with it).
    #[inline(always)]
    fn bond_stiffness(&self, _ri: f64, _rj: f64) -> f64 {
        0.0
    }
    /// Whether [`NormalLaw::bond_stiffness`] can be non-zero. Default false.
    fn has_bond_scale(&self) -> bool {
        false
    }
    /// Whether the world keeps each listed pair's terms of its radii and masses between steps
    /// (`src/dem/world/bonds.rs`), where the kernel would take divisions and square roots for
    /// them at every contact. Default: where the law has a bond scale.
    fn keeps_terms(&self) -> bool {
        self.has_bond_scale()
    }
    /// A short name (`volume`, `hooke`).
    fn name(&self) -> &'static str;
    /// Whether `force` reads `ContactGeom::m_eff` (so that it can be skipped when not).
    fn uses_mass(&self) -> bool;
    /// The law's numbers where the one-thread pass computes its pairs in lanes
    /// (`src/dem/lanes.rs`), with the same operations. Default none: one at a time.
    fn lanes(&self) -> Option<LaneLaw> {
        None
    }
}

/// A law whose pairs the one-thread pass computes in lanes ([`NormalLaw::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneLaw {
    /// [`HookeLaw`]: k_n (N/mm) and c_n (g/ms).
    Hooke([f64; 2]),
    /// [`VolumeLaw`]: γ⊥ (1/ms) and ζ⊥.
    Volume([f64; 2]),
}

/// The paper's volume law (eq 20): f⊥ = (k/d)(V_rel − κ)V_min − c⊥ v⊥, with V_rel the
/// contact volume (lens or wall cap) over the smaller particle's volume V_min,
/// 1/d = 1/d_i + 1/d_j (d = d_i for a wall) and the damping c⊥ = γ⊥ m_eff + ζ⊥ 2√(k_b m_eff).
///
/// The bond stiffness k_b: at rest a bond sits at V_lens = κ V_min; for small overlaps
/// V_lens ≈ π R* h² (1/R* = 1/r_i + 1/r_j) and dF/dh = k π h, so k_b = k √(π κ_b V_min / R*)
/// with κ_b = `kappa_bond` (docs/REFERENCE.md, "Bond stiffness").
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VolumeLaw {
    /// Force scale k, MPa (N/mm²).
    pub k_mpa: f64,
    /// Normal damping γ⊥ per unit of m_eff, 1/ms. Default 0.
    pub gamma_n_per_ms: f64,
    /// The largest relative depth s = h/(2 r_min) expected, for the stiffness estimate.
    pub s_max: f64,
    /// Normal damping as a fraction ζ⊥ of each contact's critical damping 2√(k_b m_eff).
    /// Default 0.
    pub zeta_n: f64,
    /// The κ that sets the bond stiffness k_b (the material's final κ). Default 0: no bond scale.
    pub kappa_bond: f64,
}

impl VolumeLaw {
    /// The normal force of eq 20 from the contact and its radii terms [k/d, (k/d) V_min, ·],
    /// written (k/d) V_c − κ (k/d) V_min − c⊥ v⊥: the same force without a division.
    #[inline(always)]
    fn force_with(&self, g: &ContactGeom, &[k_over_d, kd_v_min, _]: &RadiiTerms) -> f64 {
        let v_c = if g.rj.is_infinite() {
            wall_cap_volume(g.ri, g.h)
        } else {
            lens_volume_inv(g.ri, g.rj, g.dist, g.inv_dist)
        };
        let c = self.gamma_n_per_ms * g.m_eff + self.zeta_n * g.c_crit;
        k_over_d * v_c - g.kappa * kd_v_min - c * g.vn
    }
}

impl NormalLaw for VolumeLaw {
    #[inline]
    fn force(&self, g: &ContactGeom) -> f64 {
        self.force_with(g, &self.radii_terms(g.ri, g.rj))
    }

    #[inline]
    fn force_and_cohesion(&self, g: &ContactGeom) -> (f64, f64) {
        self.force_and_cohesion_with(g, &self.radii_terms(g.ri, g.rj))
    }

    /// [k/d, (k/d) V_min, (k/d') V_min] with 1/d = 1/d_i + 1/d_j (d = d_i for a wall) written
    /// two ways, as the force (d_i d_j/(d_i + d_j)) and the cohesion (2 r_i r_j/(r_i + r_j))
    /// take it.
    #[inline(always)]
    fn radii_terms(&self, ri: f64, rj: f64) -> RadiiTerms {
        let (k_over_d, k_over_d_coh, v_min) = if rj.is_infinite() {
            let d = 2.0 * ri;
            (self.k_mpa / d, self.k_mpa / d, sphere_volume(ri))
        } else {
            let (di, dj) = (2.0 * ri, 2.0 * rj);
            let d_coh = 2.0 * ri * rj / (ri + rj);
            (self.k_mpa / (di * dj / (di + dj)), self.k_mpa / d_coh, sphere_volume(ri.min(rj)))
        };
        [k_over_d, k_over_d * v_min, k_over_d_coh * v_min]
    }

    #[inline]
    fn force_and_cohesion_with(&self, g: &ContactGeom, radii: &RadiiTerms) -> (f64, f64) {
        let f = self.force_with(g, radii);
        if g.kappa == 0.0 {
            return (f, 0.0);
        }
        (f, g.kappa * radii[2])
    }

    fn max_stiffness(&self, r_max: f64) -> f64 {
        // dF/dh = (k/d) π a_c² ≈ (k/d) π 2 r_eff h with d = 2 r_eff: k π h, at h = 2 s_max r_max.
        self.k_mpa * PI * 2.0 * self.s_max * r_max
    }

    #[inline(always)]
    fn bond_stiffness(&self, ri: f64, rj: f64) -> f64 {
        if self.kappa_bond <= 0.0 {
            return 0.0;
        }
        let (r_min, inv_rstar) =
            if rj.is_infinite() { (ri, 1.0 / ri) } else { (ri.min(rj), 1.0 / ri + 1.0 / rj) };
        self.k_mpa * (PI * self.kappa_bond * sphere_volume(r_min) * inv_rstar).sqrt()
    }

    fn has_bond_scale(&self) -> bool {
        self.kappa_bond > 0.0
    }

    /// Always: its radii terms take divisions, and its damping m_eff, with or without bonds
    /// (a pack's repulsive law too).
    fn keeps_terms(&self) -> bool {
        true
    }

    fn name(&self) -> &'static str {
        "volume"
    }

    fn lanes(&self) -> Option<LaneLaw> {
        Some(LaneLaw::Volume([self.gamma_n_per_ms, self.zeta_n]))
    }

    fn uses_mass(&self) -> bool {
        self.gamma_n_per_ms != 0.0 || self.zeta_n != 0.0
    }
}

/// A linear spring–dashpot: f = k_n h − c_n v_n with absolute damping c_n, never attractive
/// (as LIGGGHTS `hooke/stiffness absolute_damping on limitForce on`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HookeLaw {
    /// Normal stiffness k_n, N/mm.
    pub kn_n_per_mm: f64,
    /// Absolute normal damping c_n, g/ms (= kg/s).
    pub cn_g_per_ms: f64,
}

impl NormalLaw for HookeLaw {
    #[inline]
    fn force(&self, g: &ContactGeom) -> f64 {
        (self.kn_n_per_mm * g.h - self.cn_g_per_ms * g.vn).max(0.0)
    }

    fn max_stiffness(&self, _r_max: f64) -> f64 {
        self.kn_n_per_mm
    }

    fn name(&self) -> &'static str {
        "hooke"
    }

    fn lanes(&self) -> Option<LaneLaw> {
        Some(LaneLaw::Hooke([self.kn_n_per_mm, self.cn_g_per_ms]))
    }

    fn uses_mass(&self) -> bool {
        false
    }
}

/// The tangential part: a spring k_t with history and a Coulomb limit μ|f⊥| (static friction),
/// viscous damping c∥ v∥ (eq 21) and the relative damping γ m_eff (v_i − v_j) of eq 22.
/// The spring is k_t = `kt_n_per_mm` + `kt_ratio` k_b and the damping c∥ = γ∥ m_eff +
/// ζ∥ 2√(k_b m_eff), k_b the contact's bond stiffness ([`NormalLaw::bond_stiffness`]).
/// With k_t = 0 and μ = 0 it is the paper's purely viscous law.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Tangential {
    /// Tangential spring k_t, N/mm (0: none). Default 0.
    pub kt_n_per_mm: f64,
    /// Coulomb friction coefficient μ (0: no limit needed without a spring). Default 0.
    pub mu: f64,
    /// Tangential damping γ∥ of eq 21, 1/ms. Default 0.
    pub gamma_t_per_ms: f64,
    /// Relative damping γ of eq 22 over contact partners, 1/ms. Default 0.
    pub gamma_rel_per_ms: f64,
    /// Tangential spring as a fraction of each contact's bond stiffness k_b. Default 0.
    pub kt_ratio: f64,
    /// Tangential damping as a fraction ζ∥ of each contact's critical damping. Default 0.
    pub zeta_t: f64,
}

impl Tangential {
    /// The spring of a contact with bond stiffness `kb`, N/mm.
    #[inline(always)]
    pub fn kt(&self, kb: f64) -> f64 {
        self.kt_n_per_mm + self.kt_ratio * kb
    }

    /// The viscous damping coefficient of a contact, g/ms.
    #[inline(always)]
    pub fn damping(&self, g: &ContactGeom) -> f64 {
        self.gamma_t_per_ms * g.m_eff + self.zeta_t * g.c_crit
    }
}
