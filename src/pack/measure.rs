//! The measurements of a packing: fill height, surface height, bulk and slab solid fractions.

use serde::{Deserialize, Serialize};

use super::core_margin;
use crate::geometry::formwork::{Formwork, Section};
use crate::geometry::{ball_volume, sphere_slab_volume};
use crate::{Error, Result};

/// Heights and solid fractions of a packing, and the particles outside its formwork.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measures {
    /// Particles outside the formwork at the end (a run with any fails).
    pub lost: usize,
    /// Fill height H, mm (docs/REFERENCE.md §5's H_eq, made robust): H = z_c + V_above/(A·φ_slab)
    /// with z_c = H − m, V_above the solid volume above z_c (exact sphere–slab volumes)
    /// and φ_slab the solid fraction of the whole section between m above the floor and
    /// z_c (iterated with H), m the core margin (2 D_max, or D_max for a fill below 5 D_max,
    /// see [`core_margin`]). The pack below z_c counts as it is; only the rough top m is
    /// converted with the bulk fraction. A uniform pack of fraction φ gives V_s/(A·φ).
    pub fill_height_mm: f64,
    /// The height where the section-averaged solid fraction falls to φ_slab/2, mm.
    pub surface_height_mm: f64,
    /// Solid fraction of the core: at least the core margin from the side walls, floor and surface
    /// (sampled on a lattice of spacing `d_min`/8, coarser for very large specimens).
    pub phi_bulk: f64,
    /// Solid fraction of the bulk slab over the whole section (wall layers included).
    pub phi_slab: f64,
    /// Standard error of φ_slab over φ_slab, from its spread between four sub-slabs.
    pub phi_slab_stat_rel: f64,
    /// The core's margin from walls, floor and surface, mm ([`core_margin`]).
    pub core_margin_mm: f64,
}

/// Solid fraction of the whole section between heights a and b (exact sphere–slab volumes).
fn slab_fraction(x: &[[f64; 3]], d: &[f64], area: f64, a: f64, b: f64) -> f64 {
    let solid: f64 = x.iter().zip(d).map(|(p, &d)| sphere_slab_volume(d / 2.0, p[2], a, b)).sum();
    solid / (area * (b - a))
}

/// Measures a packing of spheres (centres `x`, diameters `d`) in `formwork`.
pub fn measure(x: &[[f64; 3]], d: &[f64], formwork: &Formwork) -> Result<Measures> {
    let section = &formwork.section;
    let area = formwork.area_mm2();
    let d_max = d.iter().copied().fold(0.0, f64::max);
    let d_min = d.iter().copied().fold(f64::INFINITY, f64::min);
    let v_solid: f64 = d.iter().map(|&d| ball_volume(d)).sum();
    let lost = x
        .iter()
        .filter(|p| {
            section.inside_distance(p[0], p[1]) < 0.0
                || p[2] < 0.0
                || formwork.height_mm.is_some_and(|h| p[2] > h)
        })
        .count();
    // H = z_c + V_above(z_c)/(A φ_slab) with z_c = H − 2 D_max and φ_slab over
    // [2 D_max, z_c]: the pack below z_c is measured as it is, only the rough top 2 D_max is
    // converted with the bulk fraction. A fixed point, reached in a few rounds.
    // The margin is chosen from the fill estimated at φ = 0.6; a denser pack that fills less
    // than 5 D_max falls back to the short specimens' margin of D_max.
    let mut margin = core_margin(v_solid, area, d_max);
    let (mut h, mut phi_slab) = (v_solid / (area * 0.6), 0.6);
    let mut round = 0;
    while round < 12 {
        if h - 2.0 * margin < d_max {
            if margin > d_max {
                (margin, h, phi_slab, round) = (d_max, v_solid / (area * 0.6), 0.6, 0);
                continue;
            }
            return Err(Error::invalid(
                "formwork",
                &formwork.spec,
                format!(
                    "a fill height of at least 3 D_max = {:.1} mm for a bulk region (this set fills {h:.1} mm)",
                    3.0 * d_max
                ),
            ));
        }
        let zc = h - margin;
        phi_slab = slab_fraction(x, d, area, margin, zc);
        let above: f64 =
            x.iter().zip(d).map(|(p, &d)| sphere_slab_volume(d / 2.0, p[2], zc, f64::INFINITY)).sum();
        h = zc + above / (area * phi_slab);
        round += 1;
    }
    let (lo, hi) = (margin, h - margin);
    let parts: Vec<f64> = (0..4)
        .map(|k| {
            slab_fraction(x, d, area, lo + (hi - lo) * k as f64 / 4.0, lo + (hi - lo) * (k + 1) as f64 / 4.0)
        })
        .collect();
    let mean = parts.iter().sum::<f64>() / 4.0;
    let var = parts.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 3.0;
    let phi_slab_stat_rel = (var / 4.0).sqrt() / phi_slab;

    // The surface: scanning down from the top, the first bin at φ_slab/2 or more.
    let top = x.iter().zip(d).map(|(p, &d)| p[2] + d / 2.0).fold(0.0, f64::max);
    let dz = d_max / 8.0;
    let mut surface = top;
    let mut z = top;
    let mut above = 0.0;
    while z > 0.0 {
        let phi = slab_fraction(x, d, area, (z - dz).max(0.0), z);
        if phi >= phi_slab / 2.0 {
            // Linear between the bin centres above (φ = above) and here.
            let t = if phi > above { (phi_slab / 2.0 - above) / (phi - above) } else { 0.0 };
            surface = z + 0.5 * dz - t * dz;
            break;
        }
        above = phi;
        z -= dz;
    }

    let phi_bulk = core_fraction(x, d, section, margin, lo, hi, d_min)?;
    Ok(Measures {
        lost,
        fill_height_mm: h,
        surface_height_mm: surface,
        phi_bulk,
        phi_slab,
        phi_slab_stat_rel,
        core_margin_mm: margin,
    })
}

/// The solid fraction of the core (at least `margin` inside the section, between heights `lo`
/// and `hi`), sampled on a cubic lattice of spacing d_min/8 (coarser if that exceeds 2·10⁷
/// points): each sphere marks the lattice points inside it.
pub(super) fn core_fraction(
    x: &[[f64; 3]],
    d: &[f64],
    section: &Section,
    margin: f64,
    lo: f64,
    hi: f64,
    d_min: f64,
) -> Result<f64> {
    let [x0, y0, x1, y1] = section.bounds();
    let (bx0, by0, bx1, by1) = (x0 + margin, y0 + margin, x1 - margin, y1 - margin);
    if bx1 <= bx0 || by1 <= by0 || section.inset_area_mm2(margin) <= 0.0 {
        return Err(Error::invalid(
            "formwork",
            "core",
            format!("a section wider than 4 D_max (core margin {margin:.1} mm)"),
        ));
    }
    let volume = (bx1 - bx0) * (by1 - by0) * (hi - lo);
    let mut h = d_min / 8.0;
    if volume / (h * h * h) > 2e7 {
        h = libm::cbrt(volume / 2e7);
    }
    let dims = [((bx1 - bx0) / h) as usize + 1, ((by1 - by0) / h) as usize + 1, ((hi - lo) / h) as usize + 1];
    let at = |i: usize, a: usize| [bx0, by0, lo][a] + (i as f64 + 0.5) * h;
    // Which lattice points are in the core (inside the inset section and below hi).
    let mut inside = vec![false; dims[0] * dims[1] * dims[2]];
    let mut count = 0usize;
    for k in 0..dims[2] {
        if at(k, 2) > hi {
            continue;
        }
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                if at(i, 0) <= bx1 && at(j, 1) <= by1 && section.inside_distance(at(i, 0), at(j, 1)) >= margin
                {
                    inside[(k * dims[1] + j) * dims[0] + i] = true;
                    count += 1;
                }
            }
        }
    }
    let mut covered = vec![false; inside.len()];
    for (p, &di) in x.iter().zip(d) {
        let r = di / 2.0;
        let range = |a: usize| {
            let o = [bx0, by0, lo][a];
            let c0 = ((p[a] - r - o) / h - 0.5).ceil().max(0.0) as usize;
            let c1 = (((p[a] + r - o) / h - 0.5).floor()).min(dims[a] as f64 - 1.0);
            (c0, c1)
        };
        let ([i0, j0, k0], [i1, j1, k1]) = {
            let (a, b, c) = (range(0), range(1), range(2));
            ([a.0, b.0, c.0], [a.1, b.1, c.1])
        };
        if i1 < 0.0 || j1 < 0.0 || k1 < 0.0 {
            continue;
        }
        for k in k0..=k1 as usize {
            for j in j0..=j1 as usize {
                for i in i0..=i1 as usize {
                    let q = [at(i, 0) - p[0], at(j, 1) - p[1], at(k, 2) - p[2]];
                    if q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= r * r {
                        covered[(k * dims[1] + j) * dims[0] + i] = true;
                    }
                }
            }
        }
    }
    let hits = covered.iter().zip(&inside).filter(|(c, i)| **c && **i).count();
    Ok(hits as f64 / count.max(1) as f64)
}
