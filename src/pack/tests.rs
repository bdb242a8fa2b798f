//! Packing tests: the measures against a simple cubic lattice (φ = π/6 exactly), the formwork
//! checks, the placement of a layer, and a small real pour.

use std::f64::consts::PI;

use super::*;
use crate::checkpoint::InMemory;
use crate::dem::Internal;
use crate::geometry::formwork::Formwork;

/// A simple cubic lattice of spheres of diameter `a` touching, `nx` × `nx` columns from −nx·a/2,
/// `layers` high from the floor.
fn lattice(a: f64, nx: usize, layers: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut x = Vec::new();
    for k in 0..layers {
        for j in 0..nx {
            for i in 0..nx {
                let h = nx as f64 * a / 2.0;
                x.push([(i as f64 + 0.5) * a - h, (j as f64 + 0.5) * a - h, (k as f64 + 0.5) * a]);
            }
        }
    }
    let d = vec![a; x.len()];
    (x, d)
}

#[test]
fn a_simple_cubic_lattice_measures_pi_over_6_and_its_own_height() {
    let (mut x, d) = lattice(4.0, 25, 30);
    let f = Formwork::parse("cube:100").unwrap();
    let m = measure(&x, &d, &f).unwrap();
    // H = 120 mm makes the slab [8, 112] mm 26 whole lattice periods, whose average is π/6:
    // the fixed point sits there up to where the slab ends within a period.
    assert!((m.phi_slab - PI / 6.0).abs() < 0.005 * PI / 6.0, "φ_slab {}", m.phi_slab);
    assert!((m.fill_height_mm - 120.0).abs() < 0.6, "H {}", m.fill_height_mm);
    assert!((m.surface_height_mm - 118.0).abs() < 2.0, "surface {}", m.surface_height_mm);
    // Quarter slabs of 6.5 lattice periods differ only by their half period.
    assert!(m.phi_slab_stat_rel < 0.01, "spread {}", m.phi_slab_stat_rel);
    assert_eq!(m.lost, 0);
    // One particle through the side wall, one through the floor.
    x[0][0] = -51.0;
    x[1][2] = -0.5;
    assert_eq!(measure(&x, &d, &f).unwrap().lost, 2);
}

#[test]
fn the_core_fraction_of_a_jittered_lattice_is_its_sphere_volume_over_the_cell() {
    // Cells of a = 4.36 mm whose faces fall on the core's faces (margin 6.4 mm in a 100 mm
    // square, heights 10 to 53.6 mm), each holding one 3.2 mm sphere moved at random by up to
    // ±0.35 mm (it stays in its cell): the core fraction is (π/6)·3.2³/a³ whatever the offsets.
    let (a, margin, lo) = (4.36, 6.4, 10.0);
    let mut rng = Stream::new(1, "jitter");
    let mut x = Vec::new();
    for k in -2..14 {
        for j in -2..22 {
            for i in -2..22 {
                let c =
                    [-43.6 + (i as f64 + 0.5) * a, -43.6 + (j as f64 + 0.5) * a, lo + (k as f64 + 0.5) * a];
                if c[0].abs() < 48.0 && c[1].abs() < 48.0 && c[2] > 2.0 {
                    x.push(c.map(|v| v + 0.35 * rng.symmetric()));
                }
            }
        }
    }
    let d = vec![3.2; x.len()];
    let section = Formwork::parse("cube:100").unwrap().section;
    let phi = core_fraction(&x, &d, &section, margin, lo, lo + 10.0 * a, 3.2).unwrap();
    let want = PI / 6.0 * 3.2f64.powi(3) / a.powi(3);
    assert!((phi - want).abs() < 0.005 * want, "φ_core {phi} vs {want}");
}

#[test]
fn formworks_narrower_or_lower_than_3_dmax_are_refused_by_name() {
    // 2,000 spheres of 16 mm: 4.29e6 mm³, which fills at least 4.29e6/(A·0.8).
    let d = vec![16.0; 2000];
    let err = check_formwork(&Formwork::parse("cylinder:40").unwrap(), &d).unwrap_err().to_string();
    assert!(err.contains("formwork") && err.contains("cylinder:40") && err.contains("48.00"), "{err}");
    assert!(check_formwork(&Formwork::parse("cube:100:40").unwrap(), &d).is_err());
    assert!(check_formwork(&Formwork::parse("cube:48").unwrap(), &d).is_ok());
    // cube:100 fills at least 536 mm: a 500 mm formwork cannot hold it, 600 mm can.
    let err = check_formwork(&Formwork::parse("cube:100:500").unwrap(), &d).unwrap_err().to_string();
    assert!(err.contains("holds the set") && err.contains("536.2"), "{err}");
    assert!(check_formwork(&Formwork::parse("cube:100:600").unwrap(), &d).is_ok());
    // Too few for a bulk region: 100 spheres in cube:100 fill at most 42.9 mm (φ = 0.5) < 48 mm.
    let err = check_formwork(&Formwork::parse("cube:100").unwrap(), &d[..100]).unwrap_err().to_string();
    assert!(err.contains("3 D_max = 48.0") && err.contains("42.9"), "{err}");
    assert!(check_formwork(&Formwork::parse("cube:100").unwrap(), &d[..120]).is_ok());
    // Too short for a bulk region: a fill of 2 D_max has no core at a margin of D_max.
    let (x, d) = lattice(4.0, 25, 2);
    assert!(
        measure(&x, &d, &Formwork::parse("cube:100").unwrap()).unwrap_err().to_string().contains("3 D_max")
    );
}

#[test]
fn layers_take_the_insertion_order_place_largest_first_without_overlaps_and_lose_nobody() {
    let f = Formwork::parse("prism:regular:3:120").unwrap();
    let d: Vec<f64> = (0..3000).map(|k| 4.0 + (k % 5) as f64).collect();
    let order: Vec<u32> = (0..3000).rev().collect();
    let slab = 16.0;
    let mut feeder = Feeder {
        section: &f.section,
        d: &d,
        order: order.clone(),
        next: 0,
        deferred: Vec::new(),
        height: slab,
        tries: 50,
        layer_volume: 0.2 * f.area_mm2() * slab,
        rng: Stream::new(3, "placement"),
    };
    let mut seen = Vec::new();
    let mut layers = 0;
    while !feeder.done() {
        let placed = feeder.layer(50.0);
        assert!(!placed.is_empty());
        layers += 1;
        let solid: f64 = placed.iter().map(|&(k, _)| ball_volume(d[k as usize])).sum();
        assert!(feeder.done() || solid > 0.1 * f.area_mm2() * slab, "layer {layers} holds {solid} mm³");
        for (k, &(i, p)) in placed.iter().enumerate() {
            let r = d[i as usize] / 2.0;
            assert!(
                f.section.inside_distance(p[0], p[1]) >= r
                    && p[2] >= 50.0 + r - 1e-12
                    && p[2] <= 66.0 - r + 1e-12
            );
            if k > 0 {
                assert!(d[placed[k - 1].0 as usize] >= d[i as usize], "largest first");
            }
            for &(j, q) in &placed[..k] {
                let dist = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(dist >= r + d[j as usize] / 2.0);
            }
        }
        seen.extend(placed.iter().map(|e| e.0));
        // Membership follows the insertion order: everything placed so far came from its head.
        let head: std::collections::BTreeSet<u32> = order[..feeder.next].iter().copied().collect();
        assert!(seen.iter().all(|k| head.contains(k)));
        assert_eq!(feeder.inserted(), seen.len());
    }
    seen.sort_unstable();
    assert_eq!(seen, (0..3000).collect::<Vec<u32>>(), "every particle placed exactly once");
}

#[test]
fn a_small_pour_stays_inside_settles_with_small_overlaps_and_repeats_exactly() {
    // 700 spheres of 4–8 mm in a Ø50 mm cylinder.
    let d: Vec<f64> = (0..700).map(|k| 4.0 + 4.0 * ((k * 37) % 100) as f64 / 100.0).collect();
    let m: Vec<f64> = d.iter().map(|&d| 2.65e-3 * ball_volume(d)).collect();
    let f = Formwork::parse("cylinder:50").unwrap();
    let p = PackParams { seed: 5, ..Default::default() };
    let a = pack(&d, &m, &f, &p, &mut |_| {}).unwrap();
    let r = &a.report;
    assert_eq!((r.count, r.measures.lost), (700, 0));
    for (x, &di) in a.x_mm.iter().zip(&d) {
        assert!(f.section.inside_distance(x[0], x[1]) > 0.0 && x[2] > 0.0);
        assert!(
            f.section.inside_distance(x[0], x[1]) >= di / 2.0 * 0.97,
            "inside the wall up to the overlap"
        );
    }
    assert!(r.max_overlap_rel < 0.02, "overlap {}", r.max_overlap_rel);
    assert!((0.5..0.7).contains(&r.measures.phi_slab), "φ_slab {}", r.measures.phi_slab);
    assert!(r.coordination > 3.0, "a settled pack is connected: {}", r.coordination);
    assert!(r.layers >= 2);
    // Again, with checkpoints at 1/3 and 2/3 of the steps: they change nothing, and a run that
    // resumes from the last one ends in the same bits. (Past a third, so that the last one is
    // at 2/3 whatever the step count, not at the end; a multiple of the checks' interval, where
    // the pour looks at its checkpoints.)
    let every = (r.steps / 3 / CHECK_EVERY + 1) * CHECK_EVERY;
    let mut kept = InMemory { every, ..Default::default() };
    let b = pack_with(&d, &m, &f, &p, &mut |_| {}, &mut kept).unwrap();
    assert_eq!(a.x_mm, b.x_mm);
    assert_eq!(kept.last.as_ref().map(|l| l.0), Some(2 * every));
    let b = pack_with(&d, &m, &f, &p, &mut |_| {}, &mut kept).unwrap();
    assert_eq!(kept.resumed_at, Some(2 * every));
    assert_eq!((a.x_mm.clone(), a.report.steps, a.report.layers), (b.x_mm, b.report.steps, b.report.layers));
    let c = pack(&d, &m, &f, &PackParams { seed: 6, ..p }, &mut |_| {}).unwrap();
    assert_ne!(a.x_mm, c.x_mm);
}

#[test]
fn a_formworks_walls_hold_a_centred_particle_off_the_sides() {
    // The walls are valid and a particle at the centre touches none of the sides.
    for spec in ["cube:100", "cylinder:100", "prism:regular:6:40", "prism:poly:0,0;30,0;15,40"] {
        let walls = walls_of(&Formwork::parse(spec).unwrap());
        let faces: Vec<_> = walls.iter().flat_map(|w| w.faces().unwrap()).collect();
        assert!(faces.iter().skip(1).all(|f| f.contact([0.0, 0.0, 50.0], 1.0).is_none()), "{spec}");
        assert!(faces[0].contact([0.0, 0.0, 0.5], 1.0).is_some(), "{spec}: the floor");
    }
}

#[test]
fn a_dense_fill_just_below_5_dmax_is_measured_with_the_short_margin() {
    // Five layers of 4 mm spheres on a 3.7 mm lattice in a 37 mm square: solid fraction
    // (π/6)(4/3.7)³ = 0.661 (overlaps counted twice), fill 18.5 mm. Estimated at φ = 0.6 the set
    // fills 20.4 mm ≥ 5 D_max, which asks for the 2 D_max margin; the true fill leaves no bulk
    // region with it, so the measure falls back to the margin of D_max.
    let a = 3.7;
    let mut x = Vec::new();
    for k in 0..5 {
        for j in 0..10 {
            for i in 0..10 {
                x.push([-18.5 + (i as f64 + 0.5) * a, -18.5 + (j as f64 + 0.5) * a, (k as f64 + 0.5) * a]);
            }
        }
    }
    let d = vec![4.0; x.len()];
    let v: f64 = d.iter().map(|&d| crate::geometry::ball_volume(d)).sum();
    assert!(v / (37.0 * 37.0 * 0.6) >= 20.0, "the estimate must ask for the long margin");
    let m = measure(&x, &d, &Formwork::parse("box:37x37").unwrap()).unwrap();
    assert_eq!(m.core_margin_mm, 4.0);
    assert!((m.fill_height_mm - 18.5).abs() < 0.05 * 18.5, "H {}", m.fill_height_mm);
}

#[test]
fn a_pour_settled_with_its_last_movers_has_the_bed_of_one_that_waits_for_them() {
    // 1,500 spheres of 2–8 mm (fines fall through the voids of the coarse ones) in a 40 mm
    // square. The default stops once the kinetic energy is down and at most 1 % still move; the
    // protocol that waits for every particle (fraction 0) must find the same bed later.
    let d: Vec<f64> = (0..1500).map(|k| 2.0 + 6.0 * (((k * 37) % 100) as f64 / 100.0).powi(3)).collect();
    let m: Vec<f64> = d.iter().map(|&d| 2.65e-3 * ball_volume(d)).collect();
    let f = Formwork::parse("box:40x40").unwrap();
    let p = PackParams { seed: 2, ..Default::default() };
    let soon = pack(&d, &m, &f, &p, &mut |_| {}).unwrap().report;
    let all = pack(&d, &m, &f, &PackParams { settle_moving_fraction: 0.0, ..p }, &mut |_| {}).unwrap().report;
    assert_eq!(all.moving_at_end, 0);
    assert!(soon.moving_at_end as f64 <= 0.01 * 1500.0, "{} still moving", soon.moving_at_end);
    assert!(soon.steps < all.steps, "it stops sooner: {} against {} steps", soon.steps, all.steps);
    let (a, b) = (&soon.measures, &all.measures);
    let rel = |x: f64, y: f64| (x / y - 1.0).abs();
    assert!(rel(a.fill_height_mm, b.fill_height_mm) < 1e-3, "H {} vs {}", a.fill_height_mm, b.fill_height_mm);
    assert!((a.phi_slab - b.phi_slab).abs() < 0.002, "φ_slab {} vs {}", a.phi_slab, b.phi_slab);
    assert!(rel(soon.coordination, all.coordination) < 0.02, "{} vs {}", soon.coordination, all.coordination);
}

#[test]
fn a_moving_fraction_outside_0_to_one_half_is_refused_by_name() {
    for bad in [-0.01, 0.5, f64::NAN] {
        let e = PackParams { settle_moving_fraction: bad, ..Default::default() }
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.contains("settle-moving-fraction") && !e.contains('\n'), "{e}");
    }
    assert!(PackParams { settle_moving_fraction: 0.0, ..Default::default() }.validate().is_ok());
}

#[test]
fn a_mover_counts_as_inside_the_bed_only_below_the_top_of_the_grains_at_rest() {
    // Two grains at rest, tops at 10 and 12 mm, and one moving at 0.5 mm/ms.
    let at = |z: f64| {
        let xr = [[0.0, 0.0, 8.0, 2.0], [5.0, 0.0, 9.0, 3.0], [2.0, 2.0, z, 1.0]];
        let vw = [[[0.0; 3]; 2], [[0.01, 0.0, 0.0], [0.0; 3]], [[0.0, 0.0, -0.5], [0.0; 3]]];
        let m = Moving::of(&Internal { xr: &xr, vw: &vw, mass: &[[1.0; 3]; 3], id: &[0, 1, 2] }, 0.02);
        assert_eq!((m.count, m.top_at_rest), (1, 12.0));
        m.inside_bed()
    };
    assert!(at(11.0), "falling through the bed");
    assert!(!at(40.0), "thrown up above it");
}

/// Two equal spheres of diameter `d` meeting head-on at 1 mm/ms under the pour's laws of `p`, at
/// the pour's time step: their relative speed after, over before.
fn restitution(p: &PackParams, d: f64) -> f64 {
    let (law, tang) = p.laws();
    let r = d / 2.0;
    let m = 2.65e-3 * ball_volume(d);
    let dt = material_dt(&law, &tang, &[d, d], &[m, m]);
    let body = |x: f64, v: f64| Body { x: [x, 0.0, 0.0], r, m, v: [v, 0.0, 0.0], ..Default::default() };
    let bodies = vec![body(0.0, 0.5), body(d * 1.001, -0.5)];
    let params = WorldParams { dt_ms: dt, gravity: [0.0; 3], skin_mm: 0.25 * d, kappa_new: 0.0 };
    let mut w = World::new(bodies, &[], law, tang, params).unwrap();
    // Until the contact lets go (an overdamped one creeps apart: at most 20,000 steps, some 100
    // contact times).
    for _ in 0..20_000 {
        w.step().unwrap();
        if w.bodies()[1].x[0] - w.bodies()[0].x[0] >= d {
            break;
        }
    }
    let b = w.bodies();
    b[1].v[0] - b[0].v[0]
}

#[test]
fn a_damping_that_scales_with_the_contact_makes_grains_of_every_size_rebound_alike() {
    // For equal spheres the law's force (k/d)(V_lens/V_min)V_min depends on h/r alone times
    // r² (V_lens = π h²(6r − h)/12, the law's d = d_i d_j/(d_i + d_j) = r), the mass grows as
    // r³, and so a head-on impact at a given speed is one problem in the units r, r/v: the same rebound for every size if the
    // damping c grows as r² as well, which ζ⊥ of a stiffness ∝ r does (c ∝ √(k_s m)), and the
    // pour's time step as r, which its stable step and damping cap do. A damping per unit mass
    // (γ⊥: c ∝ r³) is 8 times as strong on a 16 mm grain as on a 2 mm one.
    let sizes = [2.0, 4.0, 8.0, 16.0];
    let by_rate = PackParams { gamma_n_per_ms: 5.0, zeta_n: 0.0, ..Default::default() };
    let by_rate: Vec<f64> = sizes.iter().map(|&d| restitution(&by_rate, d)).collect();
    assert!(by_rate[0] - by_rate[3] > 0.4, "γ⊥ alone: e {by_rate:?}");
    // Without γ∥, whose rate enters the step's damping cap (a head-on impact has no tangential
    // motion): at ζ⊥ 0.05, 0.1, 0.2, 0.3 the rebound is 0.749, 0.563, 0.228, 0.004.
    let scaled = PackParams { gamma_n_per_ms: 0.0, gamma_t_per_ms: 0.0, zeta_n: 0.1, ..Default::default() };
    let e: Vec<f64> = sizes.iter().map(|&d| restitution(&scaled, d)).collect();
    let (lo, hi) = e.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo > 0.5 && hi < 0.6 && hi - lo < 1e-12, "ζ⊥: e {e:?}");
}

#[test]
fn the_scaled_damping_is_checked_and_without_it_the_law_has_no_bond_scale() {
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = PackParams { zeta_n: bad, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("zeta-n") && !e.contains('\n'), "{e}");
    }
    // Without ζ⊥ the law has no bond scale, as before ζ⊥ existed; with it the bond scale is
    // the lens of two equal spheres at s_max over a sphere's volume, 1.5 s_max².
    let (law, _) = PackParams { zeta_n: 0.0, ..Default::default() }.laws();
    assert_eq!(law.kappa_bond, 0.0);
    let p = PackParams::default();
    assert_eq!(p.laws().0.kappa_bond, 1.5 * p.s_max * p.s_max);
}
