//! The neighbour-search scaling benchmark: hierarchical linked cells on N spheres with size
//! ratio 8 (2–16 mm, number density ∝ d^−3.5 as a Fuller grading by mass), scattered uniformly
//! in a cube at a solid fraction of 0.3 and sorted along a Morton curve (as the world keeps
//! them). The cost per particle of a build should not grow with N.

use std::time::Instant;

use crate::dem::neighbours;
use crate::rng::Stream;

/// One measurement.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GridReport {
    /// Particles.
    pub n: usize,
    /// Smallest and largest diameter, mm.
    pub d_min_mm: f64,
    /// Largest diameter, mm.
    pub d_max_mm: f64,
    /// Pairs in the half list.
    pub pairs: usize,
    /// Pairs per particle.
    pub pairs_per_particle: f64,
    /// Wall time of the fastest of `repeats` builds, s.
    pub build_s: f64,
    /// build_s / n, ns.
    pub ns_per_particle: f64,
}

/// Builds the list `repeats` times on a fresh random set of `n` particles (seed `seed`) with
/// diameters in [2, 2·ratio] mm and skin `skin_mm`; reports the fastest build.
pub fn run(n: usize, ratio: f64, skin_mm: f64, repeats: usize, seed: u64) -> GridReport {
    let (d_min, d_max, q) = (2.0f64, 2.0 * ratio, 0.5f64);
    let mut rng = Stream::new(seed, "grid-bench");
    let (a, b) = (libm::pow(d_min, q - 3.0), libm::pow(d_max, q - 3.0));
    let r: Vec<f64> =
        (0..n).map(|_| 0.5 * libm::pow(a - rng.uniform_open() * (a - b), 1.0 / (q - 3.0))).collect();
    let volume: f64 = r.iter().map(|&ri| crate::geometry::sphere_volume(ri)).sum();
    let side = libm::cbrt(volume / 0.3);
    let x: Vec<[f64; 3]> = (0..n).map(|_| [0, 1, 2].map(|_| side * rng.uniform_open())).collect();
    // Sorted along a space-filling curve, as the world keeps its particles.
    let ids: Vec<u32> = (0..n as u32).collect();
    let xr = neighbours::spheres(&x, &r);
    let order = neighbours::morton_order(&xr, d_max + skin_mm, &ids);
    let xr: Vec<[f64; 4]> = order.iter().map(|&k| xr[k as usize]).collect();
    let r: Vec<f64> = xr.iter().map(|s| s[3]).collect();
    let mut best = f64::INFINITY;
    let mut pairs = 0;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let list = neighbours::build(&xr, skin_mm);
        best = best.min(t.elapsed().as_secs_f64());
        pairs = list.len();
    }
    GridReport {
        n,
        d_min_mm: 2.0 * r.iter().copied().fold(f64::INFINITY, f64::min),
        d_max_mm: 2.0 * r.iter().copied().fold(0.0, f64::max),
        pairs,
        pairs_per_particle: pairs as f64 / n as f64,
        build_s: best,
        ns_per_particle: best / n as f64 * 1e9,
    }
}
