//! Geometry: contact volumes of overlapping spheres and of a sphere cut by a plane (paper
//! Fig. 5; docs/REFERENCE.md §2), and formwork shapes.

pub mod formwork;

use std::f64::consts::PI;

/// Volume of a sphere of radius `r`, mm³.
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * PI * r * r * r
}

/// Volume of a sphere of diameter `d`, π d³/6, mm³.
pub fn ball_volume(d: f64) -> f64 {
    PI / 6.0 * d * d * d
}

/// Volume of the cap of height `t` of a sphere of radius `r` (0 ≤ t ≤ 2r): π t² (3r − t)/3.
pub fn cap_volume(r: f64, t: f64) -> f64 {
    let t = t.clamp(0.0, 2.0 * r);
    PI * t * t * (3.0 * r - t) / 3.0
}

/// Volume of the lens where spheres of radii `r1`, `r2` at centre distance `dist` overlap, mm³.
/// Zero when apart; the smaller sphere's whole volume when it is engulfed (dist ≤ R − r).
pub fn lens_volume(r1: f64, r2: f64, dist: f64) -> f64 {
    lens_volume_inv(r1, r2, dist, 1.0 / dist)
}

/// [`lens_volume`] with the inverse distance `inv_dist` = 1/`dist` given (the contact kernel
/// has it), so that the lens takes no division: π h² (D² + 2D(r₁ + r₂) − 3(r₁ − r₂)²)/(12 D).
#[inline(always)]
pub fn lens_volume_inv(r1: f64, r2: f64, dist: f64, inv_dist: f64) -> f64 {
    let (r, big) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    if dist >= r1 + r2 {
        return 0.0;
    }
    if dist <= big - r {
        return sphere_volume(r);
    }
    let h = r1 + r2 - dist;
    let diff = r1 - r2;
    PI / 12.0 * h * h * (dist * dist + 2.0 * dist * (r1 + r2) - 3.0 * diff * diff) * inv_dist
}

/// Contact volume of a sphere of radius `r` with a plane it penetrates by `h`: the cap of
/// height `h`, mm³.
pub fn wall_cap_volume(r: f64, h: f64) -> f64 {
    cap_volume(r, h)
}

/// Volume of the part of a sphere (radius `r`, centre height `zc`) between the planes z = `a`
/// and z = `b`, mm³.
pub fn sphere_slab_volume(r: f64, zc: f64, a: f64, b: f64) -> f64 {
    let f = |t: f64| PI * (r * r * t - t * t * t / 3.0);
    let (t1, t2) = ((a - zc).clamp(-r, r), (b - zc).clamp(-r, r));
    (f(t2) - f(t1)).max(0.0)
}

/// Radius² of the contact circle of two spheres at distance `dist` (0 when apart or engulfed).
pub fn contact_circle_radius2(r1: f64, r2: f64, dist: f64) -> f64 {
    if dist >= r1 + r2 || dist <= (r1 - r2).abs() {
        return 0.0;
    }
    let x1 = (dist * dist + r1 * r1 - r2 * r2) / (2.0 * dist);
    (r1 * r1 - x1 * x1).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slab_volume_of_a_sphere_is_exact() {
        let r = 2.0;
        let whole = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!((sphere_slab_volume(r, 0.0, -5.0, 5.0) - whole).abs() < 1e-12);
        assert!((sphere_slab_volume(r, 0.0, 0.0, 5.0) - whole / 2.0).abs() < 1e-12);
        assert_eq!(sphere_slab_volume(r, 10.0, 0.0, 5.0), 0.0);
    }

    #[test]
    fn slabs_of_a_sphere_add_up_to_cap_volumes() {
        // The slab [zc + r − t, ∞) is the cap of height t.
        for t in [0.1, 0.7, 1.5] {
            assert!((sphere_slab_volume(1.0, 0.0, 1.0 - t, 9.0) - cap_volume(1.0, t)).abs() < 1e-12);
        }
    }

    /// V_rel at relative depth s = h/(2r) for a small sphere of radius 1 against radius `big`
    /// (infinite: a plane).
    fn v_rel(big: f64, s: f64) -> f64 {
        let h = 2.0 * s;
        let v =
            if big.is_infinite() { wall_cap_volume(1.0, h) } else { lens_volume(1.0, big, 1.0 + big - h) };
        v / sphere_volume(1.0)
    }

    #[test]
    fn relative_volumes_match_the_reference_table_to_1e6() {
        // docs/REFERENCE.md §2: s, V_rel 1:1, 1:2, 1:∞.
        let table = [
            (0.05, 0.003688, 0.004922, 0.007250),
            (0.10, 0.014500, 0.019317, 0.028000),
            (0.20, 0.056000, 0.074462, 0.104000),
            (0.30, 0.121500, 0.160875, 0.216000),
            (0.50, 0.312500, 0.406250, 0.500000),
            (0.75, 0.632813, 0.773438, 0.843750),
            (1.00, 1.0, 1.0, 1.0),
        ];
        for (s, one, two, plane) in table {
            assert!((v_rel(1.0, s) - one).abs() < 1e-6, "1:1 at {s}: {}", v_rel(1.0, s));
            // The table's 1:2 entries at s = 0.05 and 0.10 (0.004922, 0.019317) are 6e-6 and 5e-6
            // off the lens formula (0.0049159, 0.0193221), which the cap decomposition below
            // confirms; they are held to 1e-5, the rest to 1e-6.
            let tol = if s <= 0.1 { 1e-5 } else { 1e-6 };
            assert!((v_rel(2.0, s) - two).abs() < tol, "1:2 at {s}: {}", v_rel(2.0, s));
            assert!((v_rel(f64::INFINITY, s) - plane).abs() < 1e-6, "plane at {s}");
        }
        // Closed forms and exact rationals.
        for s in [0.1, 0.37, 0.8] {
            assert!((v_rel(1.0, s) - s * s * (3.0 - s) / 2.0).abs() < 1e-14);
            assert!((v_rel(f64::INFINITY, s) - s * s * (3.0 - 2.0 * s)).abs() < 1e-14);
        }
        assert!((v_rel(2.0, 0.5) - 13.0 / 32.0).abs() < 1e-14);
        assert!((v_rel(2.0, 0.75) - 99.0 / 128.0).abs() < 1e-14);
        // The lens is the sum of two caps: h1 = (r2 − r1 + D)(r1 + r2 − D)/2D, h2 = h − h1.
        for (r1, r2, dist) in [(1.0, 2.0, 2.9), (1.0, 2.0, 2.8), (0.7, 1.9, 2.0), (1.0, 1.0, 1.5)] {
            let h: f64 = r1 + r2 - dist;
            let h1 = (r2 - r1 + dist) * h / (2.0 * dist);
            let caps = cap_volume(r1, h1) + cap_volume(r2, h - h1);
            assert!((lens_volume(r1, r2, dist) - caps).abs() < 1e-14, "{r1} {r2} {dist}");
        }
        // Extra columns 1:4 and 1:10 at s = 0.5: .4531, .4813.
        assert!((v_rel(4.0, 0.5) - 0.4531).abs() < 1e-4);
        assert!((v_rel(10.0, 0.5) - 0.4813).abs() < 1e-4);
    }

    #[test]
    fn the_lens_is_symmetric_and_continuous_at_touch_and_engulfment() {
        for (r1, r2) in [(1.0, 1.0), (1.0, 2.0), (0.3, 5.0), (2.5, 0.7)] {
            for k in 0..50 {
                let d = (r1 + r2) * k as f64 / 49.0;
                assert_eq!(lens_volume(r1, r2, d), lens_volume(r2, r1, d));
            }
            let touch = r1 + r2;
            assert!(lens_volume(r1, r2, touch * (1.0 - 1e-9)) < 1e-12);
            let (r, big) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
            if big > r {
                let edge = big - r;
                let inside = lens_volume(r1, r2, edge);
                let just_out = lens_volume(r1, r2, edge * (1.0 + 1e-9));
                assert!((inside - just_out).abs() < 1e-6 * inside, "engulfment: {inside} vs {just_out}");
            }
        }
    }

    #[test]
    fn the_gradient_is_the_contact_circle_area() {
        // dV/dh = π a_c², checked by central differences.
        for (r1, r2) in [(1.0f64, 1.0f64), (1.0, 2.0), (0.5, 3.0)] {
            for k in 1..10 {
                let h = 2.0 * r1.min(r2) * k as f64 / 10.0;
                let d = r1 + r2 - h;
                let e = 1e-6;
                let dv = (lens_volume(r1, r2, d - e) - lens_volume(r1, r2, d + e)) / (2.0 * e);
                let want = PI * contact_circle_radius2(r1, r2, d);
                assert!((dv - want).abs() < 1e-6 * want.max(1.0), "r {r1},{r2} h {h}: {dv} vs {want}");
            }
        }
        // Plane: dV/dh = π (2 r h − h²).
        let (r, h) = (1.5, 0.4);
        let dv = (wall_cap_volume(r, h + 1e-6) - wall_cap_volume(r, h - 1e-6)) / 2e-6;
        assert!((dv - PI * (2.0 * r * h - h * h)).abs() < 1e-6);
    }
}
