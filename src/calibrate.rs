//! Calibration to a named concrete (docs/MATERIALS.md, "Calibration"): the search for the
//! contact parameters k and κ that give a virtual specimen the target's modulus E and tensile
//! strength f_ct. This module holds the search, free of the store; `crate::runner::calibration`
//! runs its trials as stored objects.
//!
//! The protocols are free of scale (docs/ENGINE.md), so at a fixed κ every stress is
//! proportional to k and every strain is independent of it: f_ct/E depends on κ alone, and E on
//! k times a function of κ. One specimen's f_ct/E is a rough function of κ, so the search moves
//! κ along a line fitted to all trials until a trial's f_ct/E fits the target's, and then keeps
//! that κ and scales k to the target E ([`next`]). Each trial is measured, and the search stops
//! at the first trial with E within `e_tol` and f_ct within `fct_tol`.

use serde::{Deserialize, Serialize};

use crate::material::Material;
use crate::{Error, Result};

/// What a calibration aims at and how close it must come.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Secant modulus E, MPa (the gauges' secant in direct tension, `e_mpa`).
    pub e_mpa: f64,
    /// Axial tensile strength f_ct, MPa (the direct tension peak).
    pub fct_mpa: f64,
    /// Compressive strength f_c, MPa (reported against, not searched for).
    pub fc_mpa: f64,
    /// Allowed relative error of E. Default 0.03.
    pub e_tol: f64,
    /// Allowed relative error of f_ct. Default 0.05.
    pub fct_tol: f64,
}

impl Target {
    /// The targets of `m`: E_cm, f_ctm, f_cm, with the default tolerances. Refuses a material
    /// with E ≤ 0, f_ct ≤ 0 or f_ct ≥ f_c, naming the field.
    pub fn of(m: &Material) -> Result<Self> {
        let t = Self { e_mpa: m.ecm_mpa, fct_mpa: m.fctm_mpa, fc_mpa: m.fcm_mpa, e_tol: 0.03, fct_tol: 0.05 };
        t.validate(&m.name)?;
        Ok(t)
    }

    /// Checks the targets of the material `name`.
    pub fn validate(&self, name: &str) -> Result<()> {
        let bad = |field: &str, v: f64, want: &str| {
            Err(Error::invalid(field, format!("{v} MPa"), format!("{want} (material {name})")))
        };
        if !(self.e_mpa.is_finite() && self.e_mpa > 0.0) {
            return bad("ecm_mpa", self.e_mpa, "a modulus > 0");
        }
        if !(self.fct_mpa.is_finite() && self.fct_mpa > 0.0) {
            return bad("fctm_mpa", self.fct_mpa, "a tensile strength > 0");
        }
        if !(self.fc_mpa.is_finite() && self.fct_mpa < self.fc_mpa) {
            return bad(
                "fctm_mpa",
                self.fct_mpa,
                &format!("a tensile strength below f_cm = {} MPa", self.fc_mpa),
            );
        }
        for (field, v) in [("e-tol", self.e_tol), ("fct-tol", self.fct_tol)] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(Error::invalid(field, v, "a relative tolerance in (0, 1)"));
            }
        }
        Ok(())
    }

    /// f_ct/E, the ratio κ is searched for.
    pub fn ratio(&self) -> f64 {
        self.fct_mpa / self.e_mpa
    }
}

/// One trial: its parameters and what the specimen gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Material stiffness k, MPa.
    pub k_mpa: f64,
    /// κ of eq 20.
    pub kappa: f64,
    /// Measured E (gauges, direct tension), MPa.
    pub e_mpa: f64,
    /// Measured f_ct (direct tension peak), MPa.
    pub fct_mpa: f64,
}

impl Trial {
    /// Whether it meets `t`.
    pub fn meets(&self, t: &Target) -> bool {
        (self.e_mpa / t.e_mpa - 1.0).abs() <= t.e_tol && (self.fct_mpa / t.fct_mpa - 1.0).abs() <= t.fct_tol
    }
}

/// The first trial, the same for every target so that a second target reuses it: κ 1e-7 at
/// k 1e6 MPa.
pub const FIRST: (f64, f64) = (1e6, 1e-7);

/// The slope d ln(f_ct/E)/d ln κ and d ln(E/k)/d ln κ assumed before the trials measure them.
const PRIOR_SLOPE: f64 = 0.5;

/// The weight of the prior slope, as a spread Σ(ln κ − mean)² of trials: the slope's prior
/// standard deviation (about 0.3) against one specimen's scatter in ln(f_ct/E) (about 0.08),
/// squared. Trials closer together than that measure a slope less well than the prior knows it.
const PRIOR_WEIGHT: f64 = 0.07;

/// The least distance in ln κ between two trials' κ, twice over: where the line points within
/// 1.5 % of a κ already tried, the next trial goes to the nearest of κ e^(±0.03 j), j = 1, 2, …,
/// that is not. The same κ gives the same specimen and the same miss, and one a per cent away
/// often nearly so (docs/MATERIALS.md, "The search").
const KAPPA_STEP: f64 = 0.03;

/// The line y = a + s ln κ through all `trials`: the least-squares slope drawn towards the
/// prior ½ with [`PRIOR_WEIGHT`] and kept in [0.25, 1.5], the line through their mean. One
/// specimen's f_ct/E is a rough function of κ, jumping by ±10 % between trials a few per cent
/// apart (which bonds break first changes), so a line through the last few trials chases those
/// jumps; all of them average them out. Returns (a, s).
fn fit(trials: &[Trial], y: fn(&Trial) -> f64) -> (f64, f64) {
    let pts: Vec<(f64, f64)> =
        trials.iter().map(|t| (t.kappa.ln(), y(t).ln())).filter(|p| p.1.is_finite()).collect();
    let n = pts.len().max(1) as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let s = ((sxy + PRIOR_WEIGHT * PRIOR_SLOPE) / (sxx + PRIOR_WEIGHT)).clamp(0.25, 1.5);
    (my - s * mx, s)
}

/// The next (k MPa, κ) after `trials` (at least one), aiming at `t`.
///
/// Where the last trial's f_ct/E is within `fct_tol` of the target's and no earlier trial had
/// its κ, the same κ with k scaled by the target's E over the measured one: at a fixed κ every
/// stress is proportional to k, so that specimen gives the target E and keeps its f_ct/E.
/// Otherwise κ where the fitted f_ct/E line meets the target ratio (at most a factor of 100
/// from the last trial, below 0.1, and away from the κ tried: `KAPPA_STEP`), and k that gives
/// E there by the fitted E/k line.
pub fn next(trials: &[Trial], t: &Target) -> (f64, f64) {
    let (last, earlier) = trials.split_last().expect("at least one trial");
    let ratio_off = (last.fct_mpa / last.e_mpa / t.ratio() - 1.0).abs();
    if ratio_off <= t.fct_tol && earlier.iter().all(|p| p.kappa != last.kappa) {
        return (last.k_mpa * t.e_mpa / last.e_mpa, last.kappa);
    }
    let (a, s) = fit(trials, |r| r.fct_mpa / r.e_mpa);
    let want = ((t.ratio().ln() - a) / s).clamp(last.kappa.ln() - 100f64.ln(), last.kappa.ln() + 100f64.ln());
    let fresh = |x: f64| trials.iter().all(|p| (p.kappa.ln() - x).abs() >= KAPPA_STEP / 2.0);
    let offsets = (0..20).flat_map(|j| [j as f64, -(j as f64) - 1.0]);
    let x = offsets.map(|j| want + j * KAPPA_STEP).find(|&x| fresh(x)).unwrap_or(want);
    let kappa = x.exp().min(0.1);
    let (b, q) = fit(trials, |r| r.e_mpa / r.k_mpa);
    (t.e_mpa / (b + q * kappa.ln()).exp(), kappa)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model material: f_ct/E = a κ^p and E = k b κ^q, exactly the structure the search assumes.
    fn model(k: f64, kappa: f64) -> Trial {
        let e = k * 3.0 * kappa.powf(0.55);
        Trial { k_mpa: k, kappa, e_mpa: e, fct_mpa: e * 0.9 * kappa.powf(0.42) }
    }

    #[test]
    fn the_search_converges_on_a_power_law_material_in_a_few_trials() {
        let t = Target::of(&crate::material::find("C30/37").unwrap()).unwrap();
        let mut trials = vec![model(FIRST.0, FIRST.1)];
        while !trials.last().unwrap().meets(&t) {
            assert!(trials.len() < 6, "{trials:?}");
            let (k, kappa) = next(&trials, &t);
            trials.push(model(k, kappa));
        }
        // The exact κ of the model: 0.9 κ^0.42 = f_ctm/E_cm.
        let want = (t.ratio() / 0.9).powf(1.0 / 0.42);
        let got = trials.last().unwrap().kappa;
        assert!((got / want - 1.0).abs() < 0.15, "{got} vs {want}");
    }

    #[test]
    fn scatter_of_a_few_per_cent_does_not_throw_the_search() {
        // The model with a ±4 % alternating error on f_ct: the search still meets 5 %.
        let t = Target::of(&crate::material::find("C30/37").unwrap()).unwrap();
        let noisy = |k: f64, kappa: f64, i: usize| {
            let m = model(k, kappa);
            Trial { fct_mpa: m.fct_mpa * if i.is_multiple_of(2) { 1.04 } else { 0.96 }, ..m }
        };
        let mut trials = vec![noisy(FIRST.0, FIRST.1, 0)];
        while !trials.last().unwrap().meets(&t) {
            assert!(trials.len() < 8, "{trials:?}");
            let (k, kappa) = next(&trials, &t);
            trials.push(noisy(k, kappa, trials.len()));
        }
    }

    /// A number in [−1, 1) fixed by `salt` and the 2 % cell of κ that holds `kappa`.
    fn rough(salt: u64, kappa: f64) -> f64 {
        let mut z = ((kappa.ln() / 0.02).floor() as i64 as u64) ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn a_rough_specimen_is_met_by_scaling_k_at_a_kappa_whose_ratio_fits() {
        // One specimen's f_ct/E jumps by up to ±10 % from one 2 % step of κ to the next, and E/k
        // by ±3 % (the 2,192-sphere calibration cylinder showed up to ±9 %, docs/MATERIALS.md); stresses
        // stay proportional to k. A search that chases the jumps misses E or f_ct trial after
        // trial; one that averages them and then scales k meets every class within eight
        // trials (the default allows 12), on each of 50 such specimens.
        // Near the first trial as measured there: E/k 3.2e-4 and f_ct/E 9e-5 at κ 1e-7, the
        // slopes of f_ct/E 0.5, 0.75 or 1 (the cylinder's pours gave 0.5 … 0.95).
        let rough_model = |salt: u64, k: f64, kappa: f64| {
            let x = kappa / 1e-7;
            let p = 0.5 + 0.25 * (salt % 3) as f64;
            let e = k * 3.2e-4 * x.powf(0.6) * (1.0 + 0.03 * rough(salt ^ 1, kappa));
            Trial {
                k_mpa: k,
                kappa,
                e_mpa: e,
                fct_mpa: e * 9e-5 * x.powf(p) * (1.0 + 0.1 * rough(salt, kappa)),
            }
        };
        let mut most = 0;
        for name in ["C20/25", "C30/37", "C40/50", "C50/60"] {
            let t = Target::of(&crate::material::find(name).unwrap()).unwrap();
            for salt in 0..50 {
                let mut trials = vec![rough_model(salt, FIRST.0, FIRST.1)];
                while !trials.last().unwrap().meets(&t) {
                    assert!(trials.len() < 8, "{name}, specimen {salt}: {trials:?}");
                    let (k, kappa) = next(&trials, &t);
                    trials.push(rough_model(salt, k, kappa));
                }
                most = most.max(trials.len());
            }
        }
        assert!(most >= 3, "the roughness never mattered: at most {most} trials");
    }

    #[test]
    fn bad_targets_are_refused_naming_the_field() {
        let mut m = crate::material::find("C30/37").unwrap();
        m.ecm_mpa = 0.0;
        assert!(Target::of(&m).unwrap_err().to_string().contains("ecm_mpa"));
        let mut m = crate::material::find("C30/37").unwrap();
        m.fctm_mpa = m.fcm_mpa;
        assert!(Target::of(&m).unwrap_err().to_string().contains("fctm_mpa"));
    }
}
