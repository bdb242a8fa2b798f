//! Parameters of the 1D spall model (paper §2, Table 1) and the constants derived from them
//! (eqs 2, 4 and 8).

use crate::{Error, Result};

/// What happens to the driven segment once its velocity ramp is over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AfterRamp {
    /// The segment is released and moves freely (the reading used by default; docs/REFERENCE.md
    /// §1.5, reading A).
    #[default]
    Release,
    /// The segment keeps the final velocity for ever, like a piston glued to the bar (reading B).
    Hold,
}

/// How a broken contact behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BondLaw {
    /// An intact bond follows eq 9 in tension and compression and breaks for good when its
    /// overlap reaches zero (tensile force `F_max`). A broken contact only pushes, and only while
    /// the segments overlap again.
    #[default]
    BreakOnce,
    /// The paper's purely geometric reading: a contact is intact whenever its segments overlap,
    /// so a broken contact that overlaps again is intact again.
    Rebond,
    /// Bonds never break (for tests of the integrator: energy, waves).
    Unbreakable,
}

/// All inputs of one 1D spall run. Defaults are the paper's Table 1 plus the loading described
/// in its §2 (a linear velocity ramp of the leftmost segment to 3 mm/ms within 0.355 ms).
#[derive(Debug, Clone, PartialEq)]
pub struct Spall1dParams {
    /// Initial (unloaded) length of the bar L0, mm. Default 200.
    pub length_mm: f64,
    /// Bar diameter d, mm; the cross-section is A = π d²/4. Default 50.
    pub diameter_mm: f64,
    /// Density ρ, g/mm³. Default 0.0024 (2400 kg/m³).
    pub density_g_per_mm3: f64,
    /// Modulus of elasticity E, MPa (N/mm²). Default 37000.
    pub e_mpa: f64,
    /// Tensile strength σ_max, MPa. Default 4.1. Must be below E.
    pub sigma_max_mpa: f64,
    /// Dissipation coefficient δ of the dashpot between neighbouring segments, g/ms (the force is
    /// δ·Δv in N). Default 10. Zero is allowed.
    pub delta_g_per_ms: f64,
    /// Number of segments N, at least 2. Default 200.
    pub n: usize,
    /// Time step Δt, ms. Default 0.00025. Must be below the stability limit 2/ω_max.
    pub dt_ms: f64,
    /// Simulated time, ms. Default 7. Rounded to a whole number of steps.
    pub t_end_ms: f64,
    /// Duration of the linear velocity ramp of the leftmost segment, ms. Default 0.355. Zero gives
    /// a velocity step at t = 0 (a kick, or with [`AfterRamp::Hold`] a piston impact).
    pub ramp_ms: f64,
    /// Velocity the leftmost segment reaches at the end of the ramp, mm/ms (= m/s). Default 3.
    pub v_mm_per_ms: f64,
    /// What the driven segment does after the ramp. Default [`AfterRamp::Release`].
    pub after_ramp: AfterRamp,
    /// How contacts break and re-form. Default [`BondLaw::BreakOnce`].
    pub bond_law: BondLaw,
}

impl Default for Spall1dParams {
    fn default() -> Self {
        Self {
            length_mm: 200.0,
            diameter_mm: 50.0,
            density_g_per_mm3: 0.0024,
            e_mpa: 37000.0,
            sigma_max_mpa: 4.1,
            delta_g_per_ms: 10.0,
            n: 200,
            dt_ms: 0.00025,
            t_end_ms: 7.0,
            ramp_ms: 0.355,
            v_mm_per_ms: 3.0,
            after_ramp: AfterRamp::Release,
            bond_law: BondLaw::BreakOnce,
        }
    }
}

/// Checks that `value` is finite and strictly positive.
fn positive(name: &'static str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, format!("{value} {unit}"), "a finite number > 0"))
    }
}

/// Checks that `value` is finite and not negative.
fn non_negative(name: &'static str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, format!("{value} {unit}"), "a finite number ≥ 0"))
    }
}

impl Spall1dParams {
    /// Checks every parameter and returns the derived constants. Errors name the parameter
    /// (as spelled on the command line), its value and what was expected.
    pub fn validate(&self) -> Result<ChainConstants> {
        positive("length-mm", self.length_mm, "mm")?;
        positive("diameter-mm", self.diameter_mm, "mm")?;
        positive("density", self.density_g_per_mm3, "g/mm³")?;
        positive("e-mpa", self.e_mpa, "MPa")?;
        positive("sigma-max-mpa", self.sigma_max_mpa, "MPa")?;
        if self.sigma_max_mpa >= self.e_mpa {
            return Err(Error::invalid(
                "sigma-max-mpa",
                format!("{} MPa", self.sigma_max_mpa),
                format!("a value below e-mpa = {} MPa", self.e_mpa),
            ));
        }
        non_negative("delta", self.delta_g_per_ms, "g/ms")?;
        if self.n < 2 {
            return Err(Error::invalid("n", self.n, "an integer ≥ 2"));
        }
        // The chain's arrays and the implicit solve: 57 B per segment measured (peak resident
        // memory at N = 200,000); budget 256 B.
        crate::resources::check_fits("n", self.n as f64, 256.0)?;
        positive("dt-ms", self.dt_ms, "ms")?;
        positive("t-end-ms", self.t_end_ms, "ms")?;
        non_negative("ramp-ms", self.ramp_ms, "ms")?;
        let steps = self.t_end_ms / self.dt_ms;
        crate::resources::check_duration(
            "t-end-ms",
            &format!("{:?} ms", self.t_end_ms),
            steps,
            self.n as f64,
        )?;
        if !self.v_mm_per_ms.is_finite() {
            return Err(Error::invalid(
                "v-mm-per-ms",
                format!("{} mm/ms", self.v_mm_per_ms),
                "a finite number",
            ));
        }
        let c = ChainConstants::new(self);
        if self.dt_ms >= c.dt_crit_ms {
            return Err(Error::invalid(
                "dt-ms",
                format!("{} ms", self.dt_ms),
                format!("a step below the chain's stability limit 2/ω_max = {:.6e} ms", c.dt_crit_ms),
            ));
        }
        Ok(c)
    }

    /// Number of time steps: `t_end_ms / dt_ms`, rounded to the nearest whole step (at least 1).
    pub fn steps(&self) -> u64 {
        ((self.t_end_ms / self.dt_ms).round() as u64).max(1)
    }
}

/// Constants derived from [`Spall1dParams`] (docs/REFERENCE.md §1.2). Field names carry units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainConstants {
    /// Cross-section A = π d²/4, mm².
    pub area_mm2: f64,
    /// Initial relative overlap λ0 = N/(N−1) · 1/(1 + E/σ_max) (eq 8), dimensionless.
    pub lambda0: f64,
    /// Segment length a = L0/(N − λ0(N−1)) (eq 2), mm.
    pub a_mm: f64,
    /// Centre spacing at rest s0 = a(1 − λ0), mm.
    pub s0_mm: f64,
    /// Segment mass m_S = ρ L0 A / N (eq 4), g.
    pub m_s_g: f64,
    /// Tensile strength force F_max = σ_max A, N.
    pub f_max_n: f64,
    /// Bond stiffness k = F_max/(λ0 a), N/mm (equal to E A (N−1)/L0).
    pub k_n_per_mm: f64,
    /// Axial stiffness E·A of the bar, N; a bond force f corresponds to the strain f/(E A).
    pub ea_n: f64,
    /// Continuum bar wave speed c = √(E/ρ), mm/ms (= m/s).
    pub c_mm_per_ms: f64,
    /// Highest angular eigenfrequency of the free–free chain, ω_max = 2√(k/m_S)·cos(π/2N), 1/ms.
    pub omega_max_per_ms: f64,
    /// Stability limit of undamped Störmer–Verlet, Δt_crit = 2/ω_max, ms.
    pub dt_crit_ms: f64,
}

impl ChainConstants {
    /// Derives the constants from (unvalidated) parameters; call [`Spall1dParams::validate`]
    /// to get them checked.
    pub fn new(p: &Spall1dParams) -> Self {
        let n = p.n as f64;
        let area_mm2 = std::f64::consts::PI * p.diameter_mm * p.diameter_mm / 4.0;
        let lambda0 = n / (n - 1.0) / (1.0 + p.e_mpa / p.sigma_max_mpa);
        let a_mm = p.length_mm / (n - lambda0 * (n - 1.0));
        let m_s_g = p.density_g_per_mm3 * p.length_mm * area_mm2 / n;
        let f_max_n = p.sigma_max_mpa * area_mm2;
        let k_n_per_mm = f_max_n / (lambda0 * a_mm);
        let c_mm_per_ms = (p.e_mpa / p.density_g_per_mm3).sqrt();
        // libm: a pinned pure-Rust cos, so the limit is the same on every platform (docs/ARCHITECTURE.md, "Determinism").
        let half_pi_over_n = std::f64::consts::FRAC_PI_2 / n;
        let omega_max_per_ms = 2.0 * (k_n_per_mm / m_s_g).sqrt() * libm::cos(half_pi_over_n);
        Self {
            area_mm2,
            lambda0,
            a_mm,
            s0_mm: a_mm * (1.0 - lambda0),
            m_s_g,
            f_max_n,
            k_n_per_mm,
            ea_n: p.e_mpa * area_mm2,
            c_mm_per_ms,
            omega_max_per_ms,
            dt_crit_ms: 2.0 / omega_max_per_ms,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative difference of `a` from `b`.
    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn table1_constants_match_reference_to_six_digits() {
        let c = Spall1dParams::default().validate().unwrap();
        // docs/REFERENCE.md §1.2; each printed value has 7 significant digits or so.
        assert!(rel(c.lambda0, 1.113553e-4) < 5e-7, "{}", c.lambda0);
        assert!(rel(c.a_mm, 1.000111) < 5e-7, "{}", c.a_mm);
        assert!(rel(c.m_s_g, 4.712389) < 5e-7, "{}", c.m_s_g);
        assert!(rel(c.f_max_n, 8050.33) < 5e-7, "{}", c.f_max_n);
        assert!(rel(c.k_n_per_mm, 7.22861e7) < 5e-6, "{}", c.k_n_per_mm);
        assert!(rel(c.c_mm_per_ms, 3926.41) < 5e-6, "{}", c.c_mm_per_ms);
        assert!(rel(c.dt_crit_ms, 2.5533e-4) < 5e-5, "{}", c.dt_crit_ms);
        assert!(rel(c.area_mm2, 1963.495) < 5e-7, "{}", c.area_mm2);
    }

    #[test]
    fn stiffness_identity_k_equals_ea_n_minus_1_over_l0() {
        // k = F_max/(λ0 a) = E A (N−1)/L0 holds exactly (docs/REFERENCE.md §1.2).
        for n in [2, 3, 10, 200, 1000] {
            let p = Spall1dParams { n, ..Default::default() };
            let c = ChainConstants::new(&p);
            let k2 = p.e_mpa * c.area_mm2 * (n as f64 - 1.0) / p.length_mm;
            assert!(rel(c.k_n_per_mm, k2) < 1e-12, "n = {n}");
            // eq 1: L0 = [N − λ0(N−1)] a, and eq 6–7: the strain at L_max = N a is σ/E.
            let l_max = n as f64 * c.a_mm;
            let eps = (l_max - p.length_mm) / p.length_mm;
            assert!(rel(eps, p.sigma_max_mpa / p.e_mpa) < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn every_bad_parameter_is_named() {
        let d = Spall1dParams::default();
        let cases: Vec<(&str, Spall1dParams)> = vec![
            ("length-mm", Spall1dParams { length_mm: 0.0, ..d.clone() }),
            ("diameter-mm", Spall1dParams { diameter_mm: -1.0, ..d.clone() }),
            ("density", Spall1dParams { density_g_per_mm3: 0.0, ..d.clone() }),
            ("e-mpa", Spall1dParams { e_mpa: f64::NAN, ..d.clone() }),
            ("sigma-max-mpa", Spall1dParams { sigma_max_mpa: 37000.0, ..d.clone() }),
            ("delta", Spall1dParams { delta_g_per_ms: -1.0, ..d.clone() }),
            ("n", Spall1dParams { n: 1, ..d.clone() }),
            ("dt-ms", Spall1dParams { dt_ms: 0.0, ..d.clone() }),
            ("t-end-ms", Spall1dParams { t_end_ms: -7.0, ..d.clone() }),
            ("ramp-ms", Spall1dParams { ramp_ms: -0.1, ..d.clone() }),
            ("v-mm-per-ms", Spall1dParams { v_mm_per_ms: f64::INFINITY, ..d.clone() }),
        ];
        for (name, p) in cases {
            match p.validate() {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
    }

    #[test]
    fn a_step_two_percent_above_the_limit_is_refused_and_names_both_values() {
        let c = ChainConstants::new(&Spall1dParams::default());
        let p = Spall1dParams { dt_ms: 1.02 * c.dt_crit_ms, ..Default::default() };
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.starts_with("dt-ms = "), "{msg}");
        assert!(msg.contains("2.553"), "{msg}");
        let below = Spall1dParams { dt_ms: 0.98 * c.dt_crit_ms, ..Default::default() };
        assert!(below.validate().is_ok());
    }
}
