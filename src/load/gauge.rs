//! Strain gauges on the middle part of a specimen, as a laboratory measures (in the spirit of
//! EN 12390-13): the axial and lateral strain of the particles whose centres start in the middle
//! third of the height, away from the platens' or grips' load zones, and the moduli read from a
//! loading branch (docs/LOAD_CASES.md, "Measurement").
//!
//! The strain is the best-fit affine deformation of the gauge particles: the displacement
//! gradient A that minimises Σ |u_k − (A x0_k + b)|² over them (the least-squares strain of a
//! particle assembly, as digital image correlation reads a surface). Rigid translation goes into
//! b; ε_axial = A_zz and ε_lateral = (A_xx + A_yy)/2.

use serde::{Deserialize, Serialize};

use super::{Sample, fit_line};
use crate::dem::vec3::Vec3;

/// The gauge particles and their initial centres.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Gauges {
    ids: Vec<usize>,
    x0: Vec<Vec3>,
}

/// A strain read off the gauges: axial A_zz and lateral (A_xx + A_yy)/2 (NaN with fewer than
/// four gauge particles or a degenerate set).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Strain {
    pub(super) axial: f64,
    pub(super) lateral: f64,
}

impl Gauges {
    /// The particles of `x` whose centres lie strictly within the middle third of
    /// [`bottom`, `bottom + h0`] and that are not `excluded` (load zones, unbonded grains).
    pub(super) fn middle_third(x: &[Vec3], bottom: f64, h0: f64, excluded: &[bool]) -> Self {
        let ids: Vec<usize> = (0..x.len())
            .filter(|&k| !excluded[k])
            .filter(|&k| (x[k][2] - bottom - h0 / 3.0) * (x[k][2] - bottom - 2.0 * h0 / 3.0) < 0.0)
            .collect();
        let x0 = ids.iter().map(|&k| x[k]).collect();
        Self { ids, x0 }
    }

    /// How many particles the gauges follow.
    pub(super) fn len(&self) -> usize {
        self.ids.len()
    }

    /// The strain of the gauge particles now at `x` (all particles' centres).
    pub(super) fn strain(&self, x: &[Vec3]) -> Strain {
        let nan = Strain { axial: f64::NAN, lateral: f64::NAN };
        let n = self.ids.len();
        if n < 4 {
            return nan;
        }
        let inv = n as f64;
        let mut c0 = [0.0; 3];
        let mut cu = [0.0; 3];
        for (&k, p0) in self.ids.iter().zip(&self.x0) {
            for a in 0..3 {
                c0[a] += p0[a] / inv;
                cu[a] += (x[k][a] - p0[a]) / inv;
            }
        }
        // C = Σ x̃0 x̃0ᵀ and B = Σ ũ x̃0ᵀ; A = B C⁻¹.
        let (mut c, mut b) = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
        for (&k, p0) in self.ids.iter().zip(&self.x0) {
            let d0 = [p0[0] - c0[0], p0[1] - c0[1], p0[2] - c0[2]];
            let du = [x[k][0] - p0[0] - cu[0], x[k][1] - p0[1] - cu[1], x[k][2] - p0[2] - cu[2]];
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] += d0[i] * d0[j];
                    b[i][j] += du[i] * d0[j];
                }
            }
        }
        let Some(ci) = inverse(&c) else { return nan };
        let a = |i: usize| (0..3).map(|j| b[i][j] * ci[j][i]).sum::<f64>();
        Strain { axial: a(2), lateral: 0.5 * (a(0) + a(1)) }
    }
}

/// The inverse of a symmetric 3×3 matrix, if it is well conditioned.
fn inverse(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    let scale = m[0][0] * m[1][1] * m[2][2];
    if !(det.is_finite() && scale > 0.0 && det > 1e-12 * scale) {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            // The adjugate is the cofactor matrix transposed.
            *v = cof(j, i) / det;
        }
    }
    Some(inv)
}

/// The lower and upper stress of the secant modulus, as fractions of the peak: EN 12390-13's
/// σ_b ≈ 0.1 f_c and σ_a = f_c/3 (the same fractions of f_t in tension).
pub(super) const SECANT_BAND: (f64, f64) = (0.1, 1.0 / 3.0);

/// What a monotonic branch (samples up to and past its peak) gives: moduli from the gauges and
/// the platens, the Poisson ratio and the peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Moduli {
    /// The index of the peak sample.
    pub(super) peak_k: usize,
    /// Secant modulus over [`SECANT_BAND`] of the peak from the gauges, MPa: the least-squares
    /// chord through the ascending branch's samples in the band.
    pub(super) e_gauge: f64,
    /// R² of that chord.
    pub(super) r2: f64,
    /// Initial tangent modulus from the gauges: the line through the samples below the band, MPa.
    pub(super) e_initial: f64,
    /// The secant modulus from the platen strain, MPa.
    pub(super) e_platen: f64,
    /// Lateral over axial gauge strain over the band (positive when the section widens in
    /// compression or narrows in tension).
    pub(super) poisson: f64,
}

/// The moduli of a monotonic branch (`compression` sets the lateral sign).
pub(super) fn moduli(series: &[Sample], compression: bool) -> Moduli {
    let peak_k = series
        .iter()
        .enumerate()
        .fold(0, |best, (k, s)| if s.stress_mpa > series[best].stress_mpa { k } else { best });
    let peak = series[peak_k].stress_mpa;
    let s0 = series[0];
    let (lo, hi) = (SECANT_BAND.0 * peak, SECANT_BAND.1 * peak);
    // The ascending branch up to where it first reaches the band's top.
    let top = series[..=peak_k].iter().position(|s| s.stress_mpa >= hi).unwrap_or(peak_k);
    let rising = &series[..=top];
    let band = || rising.iter().filter(|s| s.stress_mpa >= lo && s.stress_mpa <= hi);
    let line = |x: fn(&Sample) -> f64, pts: &mut dyn Iterator<Item = &Sample>| {
        fit_line(&pts.map(|s| (x(s) - x(&s0), s.stress_mpa)).collect::<Vec<_>>(), 3)
    };
    let (e_gauge, r2) = line(|s| s.gauge_strain, &mut band());
    let (e_platen, _) = line(|s| s.strain, &mut band());
    let (e_initial, _) = line(|s| s.gauge_strain, &mut rising.iter().filter(|s| s.stress_mpa < lo));
    let sign = if compression { 1.0 } else { -1.0 };
    let pts: Vec<(f64, f64)> = band().map(|s| (s.gauge_strain, s.lateral_strain)).collect();
    let (slope, _) = fit_line(&pts, 3);
    Moduli { peak_k, e_gauge, r2, e_initial, e_platen, poisson: sign * slope }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_affine_field_is_read_exactly_and_rigid_motion_is_not_strain() {
        // A lattice of particles, stretched axially by 1e-3 and contracted laterally by 2e-4,
        // then moved rigidly by (1, -2, 3) mm.
        let mut x0 = Vec::new();
        for i in 0..4 {
            for j in 0..3 {
                for k in 0..5 {
                    x0.push([i as f64 * 3.1, j as f64 * 2.7 + 0.3 * i as f64, k as f64 * 2.2 + 10.0]);
                }
            }
        }
        let g = Gauges { ids: (0..x0.len()).collect(), x0: x0.clone() };
        let x: Vec<Vec3> = x0
            .iter()
            .map(|p| [p[0] * (1.0 - 2e-4) + 1.0, p[1] * (1.0 - 2e-4) - 2.0, p[2] * 1.001 + 3.0])
            .collect();
        let s = g.strain(&x);
        assert!((s.axial - 1e-3).abs() < 1e-12, "{s:?}");
        assert!((s.lateral + 2e-4).abs() < 1e-12, "{s:?}");
        // A small rigid rotation about z gives no normal strain to first order.
        let th: f64 = 1e-4;
        let r: Vec<Vec3> = x0
            .iter()
            .map(|p| [p[0] * th.cos() - p[1] * th.sin(), p[0] * th.sin() + p[1] * th.cos(), p[2]])
            .collect();
        let s = g.strain(&r);
        assert!(s.axial.abs() < 1e-12 && s.lateral.abs() < 1e-8, "{s:?}");
        // Too few or coplanar particles: no reading.
        assert!(Gauges { ids: vec![0, 1, 2], x0: x0[..3].to_vec() }.strain(&x).axial.is_nan());
        let flat: Vec<Vec3> = (0..6).map(|k| [k as f64, (k * k) as f64, 0.0]).collect();
        assert!(Gauges { ids: (0..6).collect(), x0: flat.clone() }.strain(&flat).axial.is_nan());
    }

    #[test]
    fn the_middle_third_leaves_out_the_ends_and_the_excluded() {
        let x: Vec<Vec3> = (0..30).map(|k| [0.0, 0.0, k as f64 + 0.5]).collect();
        let mut excluded = vec![false; 30];
        excluded[15] = true;
        let g = Gauges::middle_third(&x, 0.0, 30.0, &excluded);
        assert_eq!(g.ids, (10..20).filter(|&k| k != 15).collect::<Vec<_>>());
    }

    #[test]
    fn the_secant_of_a_bilinear_branch_is_its_first_slope() {
        // Gauges see E = 30,000 MPa up to the peak of 3 MPa; the platens see half of it; ν 0.2.
        let series: Vec<Sample> = (0..=200)
            .map(|k| {
                let stress = if k <= 150 { 3.0 * k as f64 / 150.0 } else { 3.0 - 0.02 * (k - 150) as f64 };
                let eps = stress / 30_000.0 + if k > 150 { 1e-6 * (k - 150) as f64 } else { 0.0 };
                Sample {
                    strain: 2.0 * eps,
                    gauge_strain: eps,
                    lateral_strain: 0.2 * eps,
                    stress_mpa: stress,
                    ..Default::default()
                }
            })
            .collect();
        let m = moduli(&series, true);
        assert_eq!(m.peak_k, 150);
        assert!((m.e_gauge / 30_000.0 - 1.0).abs() < 1e-9, "{m:?}");
        assert!((m.e_initial / 30_000.0 - 1.0).abs() < 1e-9, "{m:?}");
        assert!((m.e_platen / 15_000.0 - 1.0).abs() < 1e-9, "{m:?}");
        assert!((m.poisson - 0.2).abs() < 1e-9, "{m:?}");
        // In tension the same lateral strain (outwards) is a negative ratio.
        assert!((moduli(&series, false).poisson + 0.2).abs() < 1e-9);
    }
}
