//! The geometric stiffness ramp of curing (see `crate::cure`): step s of n is at
//! k_s = k₀ (k₁/k₀)^(s/n) with the time step Δt_s = Δt₀ √(k₀/k_s), the stable step at k_s, so
//! that every step advances the same fraction of the current wave transit. Also how far a
//! packing is stiffened before its bonds form ([`bonding_k_mpa`]).

use super::CureParams;
use crate::dem::Tangential;
use crate::dem::vec3::{norm2, sub};
use crate::specimen::State;

/// The stiffening from `k0_mpa` to `k1_mpa` in `steps` steps, starting at the step `dt0_ms`
/// (the stable step at k₀).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stiffening {
    /// The packing stiffness, MPa.
    pub k0_mpa: f64,
    /// The material stiffness, MPa.
    pub k1_mpa: f64,
    /// Its steps.
    pub steps: u64,
    /// The stable step at k₀, ms.
    pub dt0_ms: f64,
}

impl Stiffening {
    /// The ramp over `transits` wave transits counted at the current k, whose steps take
    /// `steps_per_transit` each (the same at every k: Δt and the transit both scale as k^(−1/2)).
    pub fn over_transits(
        k0_mpa: f64,
        k1_mpa: f64,
        dt0_ms: f64,
        transits: f64,
        steps_per_transit: f64,
    ) -> Self {
        Self { k0_mpa, k1_mpa, steps: (transits * steps_per_transit).round() as u64, dt0_ms }
    }

    /// The ramp that lasts `ms` of simulated time (as near as whole steps allow).
    pub fn over_ms(k0_mpa: f64, k1_mpa: f64, dt0_ms: f64, ms: f64) -> Self {
        let l = (k1_mpa / k0_mpa).ln();
        // With r = e^(−l/(2n)): Σ_{s<n} Δt₀ r^(s+1) = Δt₀ (1 − e^(−l/2)) r/(1 − r) = ms, solved for n.
        let steps = if l.abs() < 1e-12 {
            (ms / dt0_ms).round()
        } else {
            let a = ms / (dt0_ms * (1.0 - (-l / 2.0).exp()));
            let r = a / (1.0 + a);
            (-l / (2.0 * r.ln())).round().max(1.0)
        };
        Self { k0_mpa, k1_mpa, steps: if ms > 0.0 { steps as u64 } else { 0 }, dt0_ms }
    }

    /// The fraction s/n of the ramp done after step `s` (1 for an empty ramp).
    fn fraction(&self, s: u64) -> f64 {
        if self.steps == 0 { 1.0 } else { s as f64 / self.steps as f64 }
    }

    /// The stiffness after step `s` of the ramp, MPa (k₁ exactly at the end).
    pub fn k_at(&self, s: u64) -> f64 {
        if s >= self.steps {
            return self.k1_mpa;
        }
        self.k0_mpa * (self.k1_mpa / self.k0_mpa).powf(self.fraction(s))
    }

    /// The time step of step `s` (0-based), which runs at `k_at(s + 1)`, ms: the stable step of
    /// that stiffness, less a relative 1e-9 so that rounding never puts it past that step.
    pub fn dt_at(&self, s: u64) -> f64 {
        self.dt0_ms * (self.k0_mpa / self.k_at(s + 1)).sqrt() * (1.0 - 1e-9)
    }

    /// Simulated time of the first `s` steps, ms.
    pub fn ms_until(&self, s: u64) -> f64 {
        let s = s.min(self.steps);
        let l = (self.k1_mpa / self.k0_mpa).ln();
        if self.steps == 0 || l.abs() < 1e-12 {
            return s as f64 * self.dt0_ms * (1.0 - 1e-9);
        }
        let r = (-l / (2.0 * self.steps as f64)).exp();
        self.dt0_ms * (1.0 - 1e-9) * r * (1.0 - r.powf(s as f64)) / (1.0 - r)
    }

    /// Its whole duration, ms.
    pub fn ms(&self) -> f64 {
        self.ms_until(self.steps)
    }
}

/// The tangential law of the packing before its bonds form: viscous only, no friction.
pub(super) fn fluid(p: &CureParams) -> Tangential {
    Tangential { mu: 0.0, kt_ratio: 0.0, zeta_t: p.damping_ratio_t, ..Default::default() }
}

/// The stiffness at which bonds of `kappa` can form in a packing of stiffness `pack_k_mpa`
/// whose contacts overlap up to `s95` (h/d_min, 95th percentile): the packing's own, unless its
/// overlaps exceed a bond's rest overlap √(2κ/3). Then it is the k at which they come down to it
/// (overlaps under a fixed load scale as k^(−1/2), so k_pack (s95/√(2κ/3))²): where the
/// self-weight overlaps are larger than a bond's range, the bed's expansion as the material
/// stiffens opens the weakly loaded bonds (docs/LOAD_CASES.md, "A small κ").
pub fn bonding_k_mpa(pack_k_mpa: f64, s95: f64, kappa: f64) -> f64 {
    let rest = (2.0 * kappa / 3.0).sqrt();
    if s95 > rest { pack_k_mpa * (s95 / rest).powi(2) } else { pack_k_mpa }
}

/// The 95th percentile of the relative overlaps h/d_min of the contacts of `state`.
pub fn overlap_95(state: &State) -> f64 {
    let mut s: Vec<f64> = state
        .contacts
        .iter()
        .map(|c| {
            let (i, j) = (c.i as usize, c.j as usize);
            let r = 0.5 * (state.d_mm[i] + state.d_mm[j]);
            let gap = norm2(sub(state.x_mm[i], state.x_mm[j])).sqrt();
            (r - gap).max(0.0) / state.d_mm[i].min(state.d_mm[j])
        })
        .collect();
    if s.is_empty() {
        return 0.0;
    }
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * 0.95).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_is_geometric_and_its_time_is_the_sum_of_its_steps() {
        let r = Stiffening::over_transits(50.0, 5e6, 1e-3, 10.0, 40.0);
        assert_eq!(r.steps, 400);
        assert_eq!(r.k_at(0), 50.0);
        assert_eq!(r.k_at(400), 5e6);
        // Five decades in 400 steps: one decade every 80.
        assert!((r.k_at(80) / 500.0 - 1.0).abs() < 1e-12 && (r.k_at(240) / 5e4 - 1.0).abs() < 1e-12);
        // Δt follows the stable step k^(−1/2): a decade of k is √10 in Δt.
        assert!((r.dt_at(79) / (1e-3 / 10f64.sqrt()) - 1.0).abs() < 2e-9);
        let brute: f64 = (0..400).map(|s| r.dt_at(s)).sum();
        assert!((r.ms() / brute - 1.0).abs() < 1e-12, "{} vs {brute}", r.ms());
        let part: f64 = (0..123).map(|s| r.dt_at(s)).sum();
        assert!((r.ms_until(123) / part - 1.0).abs() < 1e-12);
        // A ramp given in ms lasts that long to within a step.
        let t = Stiffening::over_ms(50.0, 5e6, 1e-3, r.ms());
        assert_eq!(t.steps, 400);
        let flat = Stiffening::over_ms(50.0, 50.0, 1e-3, 0.1);
        assert_eq!((flat.steps, flat.k_at(3)), (100, 50.0));
        assert!((flat.ms() / 0.1 - 1.0).abs() < 1e-8);
        assert_eq!(Stiffening::over_ms(50.0, 5e6, 1e-3, 0.0).steps, 0);
    }
}
