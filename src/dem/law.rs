//! Contact laws, composed of a normal law (the paper's volume law, or Hooke for comparisons with
//! other DEM codes), a tangential law (viscous damping, eq 21, plus an optional Coulomb spring
//! with history) and the cohesion offset κ of eq 20, stored per contact.

use std::f64::consts::PI;

use crate::geometry::{lens_volume, sphere_volume, wall_cap_volume};

/// The geometry and kinematics of one contact, as a normal law needs them.
#[derive(Debug, Clone, Copy)]
pub struct ContactGeom {
    /// Overlap (penetration depth) h = r_i + r_j − D, mm; for a wall r_i − distance.
    pub h: f64,
    /// Centre distance D, mm (for a wall: r_i − h).
    pub dist: f64,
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
}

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
    /// The largest contact stiffness dF/dh to expect for particles up to radius `r_max`, N/mm
    /// (for the time-step estimate).
    fn max_stiffness(&self, r_max: f64) -> f64;
    /// A short name (`volume`, `hooke`).
    fn name(&self) -> &'static str;
    /// Whether `force` reads `ContactGeom::m_eff` (so that it can be skipped when not).
    fn uses_mass(&self) -> bool;
}

/// The paper's volume law (eq 20): f⊥ = (k/d)(V_rel − κ)V_min − γ⊥ m_eff v⊥, with V_rel the
/// contact volume (lens or wall cap) over the smaller particle's volume V_min and
/// 1/d = 1/d_i + 1/d_j (d = d_i for a wall).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VolumeLaw {
    /// Force scale k, MPa (N/mm²).
    pub k_mpa: f64,
    /// Normal damping γ⊥, 1/ms.
    pub gamma_n_per_ms: f64,
    /// The largest relative depth s = h/(2 r_min) expected, for the stiffness estimate. Default 0.05.
    pub s_max: f64,
}

impl NormalLaw for VolumeLaw {
    #[inline]
    fn force(&self, g: &ContactGeom) -> f64 {
        let (v_min, v_c, d) = if g.rj.is_infinite() {
            (sphere_volume(g.ri), wall_cap_volume(g.ri, g.h), 2.0 * g.ri)
        } else {
            let (di, dj) = (2.0 * g.ri, 2.0 * g.rj);
            (sphere_volume(g.ri.min(g.rj)), lens_volume(g.ri, g.rj, g.dist), di * dj / (di + dj))
        };
        self.k_mpa / d * (v_c / v_min - g.kappa) * v_min - self.gamma_n_per_ms * g.m_eff * g.vn
    }

    #[inline]
    fn force_and_cohesion(&self, g: &ContactGeom) -> (f64, f64) {
        let f = self.force(g);
        if g.kappa == 0.0 {
            return (f, 0.0);
        }
        let v_min = sphere_volume(if g.rj.is_infinite() { g.ri } else { g.ri.min(g.rj) });
        let d = if g.rj.is_infinite() { 2.0 * g.ri } else { 2.0 * g.ri * g.rj / (g.ri + g.rj) };
        (f, self.k_mpa / d * g.kappa * v_min)
    }

    fn max_stiffness(&self, r_max: f64) -> f64 {
        // dF/dh = (k/d) π a_c² ≈ (k/d) π 2 r_eff h with d = 2 r_eff: k π h, at h = 2 s_max r_max.
        self.k_mpa * PI * 2.0 * self.s_max * r_max
    }

    fn name(&self) -> &'static str {
        "volume"
    }

    fn uses_mass(&self) -> bool {
        self.gamma_n_per_ms != 0.0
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

    fn uses_mass(&self) -> bool {
        false
    }
}

/// The tangential part: a spring k_t with history and a Coulomb limit μ|f⊥| (static friction),
/// viscous damping γ∥ m_eff v∥ (eq 21) and the relative damping γ m_eff (v_i − v_j) of eq 22.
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
}
