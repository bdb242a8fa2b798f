//! Engine tests against closed-form mechanics: restitution, equilibrium overlap, the 5/7 rolling
//! law, momentum conservation, wall forces, brute-force contact sets and determinism.

use super::vec3::{Vec3, norm2, sub};
use super::world::ContactState;
use super::*;
use crate::geometry::sphere_volume;
use crate::rng::Stream;

const RHO: f64 = 2.65e-3;

fn body(x: [f64; 3], r: f64, v: [f64; 3]) -> Body {
    Body { x, v, r, m: RHO * sphere_volume(r), ..Default::default() }
}

fn params(dt: f64, gravity: [f64; 3]) -> WorldParams {
    WorldParams { dt_ms: dt, gravity, skin_mm: 0.2, kappa_new: 0.0 }
}

/// Restitution of a linear spring–dashpot that lets go when its force reaches zero: the
/// oscillator solution h(t) = v0/ω_d e^(−ζω0 t) sin(ω_d t), ended where k h + c ḣ = 0.
fn hooke_restitution(zeta: f64) -> f64 {
    let wd = (1.0 - zeta * zeta).sqrt();
    // ω0 = 1, v0 = 1: f(θ) ∝ h + 2ζ ḣ.
    let h = |t: f64| (-zeta * t).exp() * (wd * t).sin() / wd;
    let hd = |t: f64| (-zeta * t).exp() * ((wd * t).cos() - zeta / wd * (wd * t).sin());
    let f = |t: f64| h(t) + 2.0 * zeta * hd(t);
    let (mut a, mut b) = (0.5 * std::f64::consts::PI / wd, std::f64::consts::PI / wd);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    -hd(0.5 * (a + b))
}

/// Two equal spheres colliding head-on at relative speed 1 mm/ms: the relative speed after.
fn collide<L: NormalLaw>(law: L, dt: f64) -> f64 {
    let r = 1.0;
    let bodies = vec![body([0.0, 0.0, 0.0], r, [0.5, 0.0, 0.0]), body([2.05, 0.0, 0.0], r, [-0.5, 0.0, 0.0])];
    let mut w = World::new(bodies, &[], law, Tangential::default(), params(dt, [0.0; 3])).unwrap();
    for _ in 0..200_000 {
        w.step().unwrap();
        let b = w.bodies();
        if b[1].x[0] - b[0].x[0] > 2.1 {
            break;
        }
    }
    let b = w.bodies();
    b[1].v[0] - b[0].v[0]
}

#[test]
fn hooke_restitution_matches_the_damped_oscillator() {
    let m = RHO * sphere_volume(1.0);
    let m_eff = m / 2.0;
    let kn = 5.0;
    for zeta in [0.0, 0.05, 0.2] {
        let cn = 2.0 * zeta * (kn * m_eff).sqrt();
        let period = std::f64::consts::PI * (m_eff / kn).sqrt();
        let e = collide(HookeLaw { kn_n_per_mm: kn, cn_g_per_ms: cn }, period / 200.0);
        let want = hooke_restitution(zeta);
        assert!((e - want).abs() < 0.01 * want, "ζ = {zeta}: e = {e}, oscillator {want}");
    }
}

#[test]
fn the_undamped_volume_law_is_elastic() {
    let law = VolumeLaw { k_mpa: 50.0, gamma_n_per_ms: 0.0, s_max: 0.05, ..Default::default() };
    let e = collide(law, 2e-3);
    assert!((e - 1.0).abs() < 0.005, "e = {e}");
}

#[test]
fn a_sphere_resting_on_the_floor_sinks_to_the_volume_laws_equilibrium_and_loads_the_wall() {
    // (k/d) V_rel V_min = m g with d = 2r, V_min = V: V_rel = 2 ρ g r / k, and V_rel = s²(3 − 2s).
    let (r, k) = (2.0, 1.0);
    let g = 9.81e-3;
    let law = VolumeLaw { k_mpa: k, gamma_n_per_ms: 2.0, s_max: 0.2, ..Default::default() };
    let floor = Wall::plane([0.0; 3], [0.0, 0.0, 1.0]);
    let b = body([0.0, 0.0, r], r, [0.0; 3]);
    let m = b.m;
    let mut w =
        World::new(vec![b], &[floor], law, Tangential::default(), params(2e-2, [0.0, 0.0, -g])).unwrap();
    for _ in 0..100_000 {
        w.step().unwrap();
    }
    let target = 2.0 * RHO * g * r / k;
    let mut s = 0.0;
    for _ in 0..100 {
        s = (target / (3.0 - 2.0 * s)).sqrt(); // fixed point of s²(3 − 2s) = V_rel
    }
    let h = r - w.bodies()[0].x[2];
    assert!((h / (2.0 * r) - s).abs() < 0.01 * s, "depth {} vs {s}", h / (2.0 * r));
    let fz = w.wall_forces()[0][2];
    assert!((fz + m * g).abs() < 1e-6 * m * g, "wall force {fz} vs −m g = {}", -m * g);
}

#[test]
fn a_sliding_sphere_rolls_at_five_sevenths_of_its_speed() {
    // Kinetic friction brings a sliding solid sphere to rolling at v = 5/7 v0, whatever μ.
    let r = 2.0;
    let g = 9.81e-3;
    let law = HookeLaw { kn_n_per_mm: 50.0, cn_g_per_ms: 0.5 };
    let tang = Tangential { kt_n_per_mm: 50.0 * 2.0 / 7.0, mu: 0.5, ..Default::default() };
    let floor = Wall::plane([0.0; 3], [0.0, 0.0, 1.0]);
    let m = RHO * sphere_volume(r);
    let sink = m * g / 50.0;
    let b = body([0.0, 0.0, r - sink], r, [1.0, 0.0, 0.0]);
    let mut w = World::new(vec![b], &[floor], law, tang, params(5e-3, [0.0, 0.0, -g])).unwrap();
    for _ in 0..200_000 {
        w.step().unwrap();
    }
    let b = w.bodies()[0];
    let b = &b;
    assert!((b.v[0] - 5.0 / 7.0).abs() < 0.01, "v = {}", b.v[0]);
    // Rolling without slip: v = −ω_y r.
    assert!((b.v[0] - b.w[1] * b.r).abs() < 0.01, "v {} vs ω r {}", b.v[0], b.w[1] * b.r);
}

/// A dense polydisperse set in a box: `n` particles, radii 0.5–2.5 mm (ratio 5), on a jittered
/// cubic lattice of spacing 4.9 mm, so neighbours touch or overlap slightly.
fn dense(n: usize, seed: u64) -> (Vec<Body>, Vec<Wall>) {
    let mut rng = Stream::new(seed, "test");
    let per_side = (n as f64).cbrt().ceil() as usize;
    let a = 4.9;
    let side = per_side as f64 * a;
    let bodies = (0..n)
        .map(|k| {
            let r = 0.5 * libm::pow(5.0, rng.uniform_open());
            let cell = [k % per_side, (k / per_side) % per_side, k / (per_side * per_side)];
            let x = cell.map(|c| (c as f64 + 0.5) * a + 0.1 * rng.symmetric());
            body(x, r, [0, 1, 2].map(|_| 0.1 * rng.symmetric()))
        })
        .collect();
    let walls = vec![
        Wall::plane([0.0; 3], [0.0, 0.0, 1.0]),
        Wall::Prism { vertices: vec![[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]] },
        Wall::plane([0.0, 0.0, side], [0.0, 0.0, -1.0]),
    ];
    (bodies, walls)
}

fn hooke_world(bodies: Vec<Body>, walls: &[Wall]) -> World<HookeLaw> {
    let law = HookeLaw { kn_n_per_mm: 5.0, cn_g_per_ms: 0.05 };
    let tang = Tangential { kt_n_per_mm: 5.0 * 2.0 / 7.0, mu: 0.5, ..Default::default() };
    World::new(bodies, walls, law, tang, params(4e-3, [0.0, 0.0, -9.81e-3])).unwrap()
}

#[test]
fn contacts_equal_brute_force_with_and_without_walls() {
    let (bodies, walls) = dense(2000, 3);
    for with_walls in [false, true] {
        let w = hooke_world(bodies.clone(), if with_walls { &walls } else { &[] });
        let mut brute = Vec::new();
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                let cut = bodies[i].r + bodies[j].r;
                if norm2(sub(bodies[i].x, bodies[j].x)) < cut * cut {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(w.contacts(), brute);
        if with_walls {
            let side = (2000.0f64).cbrt().ceil() * 4.9;
            let mut by_hand = Vec::new();
            for (i, b) in bodies.iter().enumerate() {
                // Faces: floor, four sides (x = 0, y = 0… counter-clockwise from y = 0), lid.
                let d = [b.x[2], b.x[1], side - b.x[0], side - b.x[1], b.x[0], side - b.x[2]];
                for (k, dist) in d.iter().enumerate() {
                    if *dist < b.r {
                        by_hand.push((i as u32, k as u32));
                    }
                }
            }
            assert_eq!(w.wall_contacts(), by_hand);
        }
    }
}

#[test]
fn momentum_is_conserved_in_a_free_colliding_cloud() {
    let (mut bodies, _) = dense(1500, 4);
    bodies.iter_mut().for_each(|b| b.v = [0, 1, 2].map(|a| b.v[a] * 5.0));
    let law = VolumeLaw { k_mpa: 20.0, gamma_n_per_ms: 0.5, s_max: 0.1, ..Default::default() };
    let tang = Tangential {
        kt_n_per_mm: 1.0,
        mu: 0.4,
        gamma_t_per_ms: 0.1,
        gamma_rel_per_ms: 0.05,
        ..Default::default()
    };
    let mut w = World::new(bodies, &[], law, tang, params(1.5e-3, [0.0; 3])).unwrap();
    let p = |w: &World<VolumeLaw>| {
        w.bodies().iter().fold([0.0; 3], |s, b| super::vec3::add(s, super::vec3::scale(b.v, b.m)))
    };
    let p0 = p(&w);
    let scale: f64 = w.bodies().iter().map(|b| b.m * norm2(b.v).sqrt()).sum();
    for _ in 0..500 {
        w.step().unwrap();
    }
    assert!(!w.contacts().is_empty());
    let p1 = p(&w);
    for a in 0..3 {
        assert!((p1[a] - p0[a]).abs() < 1e-12 * scale, "axis {a}: {} vs {}", p1[a], p0[a]);
    }
}

/// The state after 1000 steps of a dense set (3000 particles: three chunks), taken in runs of
/// `batch` steps, the k-th run on `threads[k % threads.len()]` threads: every bit of positions,
/// velocities, forces and torques, the rebuild count and the wall forces. `volume`: the volume
/// law with a bond scale, every damping term (absolute and bond-scaled) and the lowest layer
/// driven axially (the kernel's and the kick's choices read at run time), its bond terms kept
/// between steps unless `fresh_bonds` (the law set again before every run, so that they are
/// always recomputed); otherwise the spring-only Hooke law (fixed at compile time).
fn dense_state(threads: &[usize], batch: u64, volume: bool) -> (Vec<u64>, u64, Vec<Vec3>) {
    dense_state_with(threads, batch, Dense { volume, ..Dense::default() })
}

/// The variants of [`dense_state_with`].
#[derive(Clone, Copy, Default)]
struct Dense {
    /// The volume law (else the spring-only Hooke law).
    volume: bool,
    /// The volume law set again before every run, so that its kept terms are always recomputed.
    fresh_bonds: bool,
    /// With the partners' positions prefetched (as in large worlds).
    prefetch: bool,
    /// With `volume`: a tangential law without a spring (viscous damping with its Coulomb
    /// limit) and bonds (κ > 0) on every contact that forms.
    viscous: bool,
    /// With `volume`: no bond scale (a pack's repulsive law), whose radii terms and m_eff are
    /// kept all the same.
    unbonded: bool,
}

/// [`dense_state`] with the variants `v`.
fn dense_state_with(threads: &[usize], batch: u64, v: Dense) -> (Vec<u64>, u64, Vec<Vec3>) {
    let Dense { volume, fresh_bonds, prefetch, viscous, unbonded } = v;
    let pools: Vec<_> =
        threads.iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
    let run = |w: &mut (dyn FnMut() -> crate::Result<()> + Send), k: usize| {
        pools[k % pools.len()].install(|| w().unwrap())
    };
    pools[0].install(|| {
        let (bodies, walls) = dense(3000, 5);
        let bits = |bodies: Vec<Body>| -> Vec<u64> {
            bodies
                .iter()
                .flat_map(|b| b.x.into_iter().chain(b.v).chain(b.w).chain(b.f).chain(b.t))
                .map(f64::to_bits)
                .collect()
        };
        if volume {
            let low: Vec<bool> = bodies.iter().map(|b| b.x[2] < 4.9).collect();
            let kappa_bond = if unbonded { 0.0 } else { 1e-3 };
            let law = VolumeLaw { k_mpa: 20.0, gamma_n_per_ms: 0.5, s_max: 0.1, zeta_n: 0.05, kappa_bond };
            let spring = if viscous { 0.0 } else { 1.0 };
            let tang = Tangential {
                kt_n_per_mm: spring,
                mu: 0.4,
                gamma_t_per_ms: 0.1,
                gamma_rel_per_ms: 0.05,
                kt_ratio: 0.1 * spring,
                zeta_t: 0.05,
            };
            let p = WorldParams {
                kappa_new: if viscous { 1e-4 } else { 0.0 },
                ..params(1.5e-3, [0.0, 0.0, -9.81e-3])
            };
            let mut w = World::new(bodies, &walls, law, tang, p).unwrap();
            if prefetch {
                w.set_prefetch_from(0);
            }
            w.drive_axial(&low, 0.01);
            for k in 0..(1000 / batch) as usize {
                if fresh_bonds {
                    w.set_law(law).unwrap();
                }
                run(&mut || w.run(batch), k);
            }
            (bits(w.bodies()), w.diagnostics().rebuilds, w.wall_forces().to_vec())
        } else {
            let mut w = hooke_world(bodies, &walls);
            if prefetch {
                w.set_prefetch_from(0);
            }
            for k in 0..(1000 / batch) as usize {
                run(&mut || w.run(batch), k);
            }
            (bits(w.bodies()), w.diagnostics().rebuilds, w.wall_forces().to_vec())
        }
    })
}

#[test]
fn a_thousand_dense_steps_are_bit_identical_on_1_2_and_5_threads_and_in_runs() {
    // `batch` steps per call: 1 is `step()`; longer runs fuse one step's kick with the next
    // one's drift, which must not change a bit.
    for volume in [false, true] {
        let one = dense_state(&[1], 1, volume);
        assert!(one.1 > 1, "the run must rebuild its list (volume law: {volume})");
        assert_eq!(one, dense_state(&[2], 1, volume), "2 threads (volume law: {volume})");
        assert_eq!(one, dense_state(&[1], 1, volume), "rerun (volume law: {volume})");
        assert_eq!(one, dense_state(&[1], 250, volume), "runs of 250 (volume law: {volume})");
        assert_eq!(one, dense_state(&[2], 1000, volume), "one run on 2 threads (volume law: {volume})");
        // The two force passes handing over between rebuilds (contacts that end on one
        // thread must not leave forces in the slots of the parallel pass).
        assert_eq!(one, dense_state(&[2, 1], 5, volume), "1 and 2 threads by turns (volume law: {volume})");
        // Five segments (src/dem/world/segments.rs), and their number changing between
        // rebuilds, which remakes the segments and their deferred particles on the same list.
        assert_eq!(one, dense_state(&[5], 1, volume), "5 threads (volume law: {volume})");
        assert_eq!(
            one,
            dense_state(&[2, 5, 1], 5, volume),
            "1, 2 and 5 threads by turns (volume law: {volume})"
        );
    }
    // The bond terms kept between steps are the numbers the kernel computes.
    let fresh = Dense { volume: true, fresh_bonds: true, ..Dense::default() };
    let kept = dense_state(&[1], 1, true);
    assert_eq!(kept, dense_state_with(&[1], 1, fresh), "bond terms recomputed every step");
    assert_eq!(kept, dense_state_with(&[2], 1, fresh), "recomputed every step on 2 threads");
    // Prefetching the partners (large worlds) changes no bit, on either force pass.
    for volume in [false, true] {
        let one = dense_state(&[1], 1, volume);
        assert_eq!(
            one,
            dense_state_with(&[1], 1000, Dense { volume, prefetch: true, ..Dense::default() }),
            "prefetched, 1 thread"
        );
        assert_eq!(
            one,
            dense_state_with(&[2], 1000, Dense { volume, prefetch: true, ..Dense::default() }),
            "prefetched, 2 threads"
        );
    }
    // Both passes take these laws' pairs in lanes (src/dem/lanes.rs; its tests hold the
    // lanes to the scalar kernel) and sum them at once, the parallel pass those of its deferred
    // particles through their slots and gather: also without a spring, and with bonds whose
    // cohesion lifts the Coulomb limit.
    let viscous_law = Dense { volume: true, viscous: true, ..Dense::default() };
    let viscous = dense_state_with(&[1], 1, viscous_law);
    assert_ne!(viscous, dense_state(&[1], 1, true), "the viscous law must differ from the spring's");
    assert_eq!(viscous, dense_state_with(&[2], 1, viscous_law), "viscous and bonded, 2 threads");
    // A volume law without a bond scale (a pack's) keeps its radii terms and m_eff as well, and
    // the lanes take its pairs: the bits of the kernel computing them at every contact.
    let unbonded = Dense { volume: true, unbonded: true, ..Dense::default() };
    let kept = dense_state_with(&[1], 1, unbonded);
    assert_ne!(kept, dense_state(&[1], 1, true), "the law without a bond scale must differ");
    let fresh = Dense { fresh_bonds: true, ..unbonded };
    assert_eq!(kept, dense_state_with(&[1], 1, fresh), "no bond scale, terms recomputed every step");
    assert_eq!(kept, dense_state_with(&[2], 1, fresh), "no bond scale, recomputed, 2 threads");
    assert_eq!(kept, dense_state_with(&[2], 1, unbonded), "no bond scale, 2 threads");
}

/// Each listed pair's radii terms and m_eff are kept between steps under the volume law, with
/// or without a bond scale (a pack's law), and not under the Hooke law, which reads none.
#[test]
fn the_volume_law_keeps_its_pairs_terms_with_or_without_bonds() {
    let pair = || vec![body([0.0; 3], 1.0, [0.0; 3]), body([1.95, 0.0, 0.0], 1.0, [0.0; 3])];
    let tang = Tangential { kt_n_per_mm: 1.0, mu: 0.1, gamma_t_per_ms: 2.0, ..Default::default() };
    for kappa_bond in [0.0, 1e-3] {
        let law = VolumeLaw { k_mpa: 50.0, gamma_n_per_ms: 5.0, s_max: 0.05, zeta_n: 0.0, kappa_bond };
        let mut w = World::new(pair(), &[], law, tang, params(1e-3, [0.0; 3])).unwrap();
        w.run(20).unwrap();
        assert!(w.terms_kept(), "volume law, κ_bond = {kappa_bond}");
    }
    let hooke = HookeLaw { kn_n_per_mm: 5.0, cn_g_per_ms: 0.3 };
    let mut w = World::new(pair(), &[], hooke, tang, params(1e-3, [0.0; 3])).unwrap();
    w.run(20).unwrap();
    assert!(!w.terms_kept(), "Hooke law");
}

#[test]
fn a_too_large_step_is_refused_and_a_blow_up_is_caught() {
    let law = HookeLaw { kn_n_per_mm: 5.0, cn_g_per_ms: 0.0 };
    let bodies = vec![body([0.0; 3], 1.0, [0.0; 3])];
    let m = bodies[0].m;
    let limit = DT_SAFETY * (m / 5.0).sqrt();
    let err = World::new(bodies.clone(), &[], law, Tangential::default(), params(1.01 * limit, [0.0; 3]));
    assert!(matches!(err, Err(crate::Error::InvalidParameter { ref name, .. }) if name == "dt-ms"));
    let mut w =
        World::new(bodies, &[], law, Tangential::default(), params(limit, [0.0, 0.0, f64::NAN])).unwrap();
    assert!(matches!(w.step(), Err(crate::Error::Unstable(_))));
}

#[test]
fn an_added_sphere_lands_on_the_resting_one_and_the_pair_carries_both_weights() {
    // Hooke: at rest the lower sphere's floor contact carries both weights, k h = (m1 + m2) g,
    // and the pair's overlap is m2 g / k.
    let (r, k, g) = (1.0, 5.0, 9.81e-3);
    // Damping ratio about 0.4: the bounces die out within a few flights.
    let law = HookeLaw { kn_n_per_mm: k, cn_g_per_ms: 0.2 };
    let floor = [Wall::plane([0.0; 3], [0.0, 0.0, 1.0])];
    let mut w = World::new(
        vec![body([0.0, 0.0, r], r, [0.0; 3])],
        &floor,
        law,
        Tangential::default(),
        params(2e-3, [0.0, 0.0, -g]),
    )
    .unwrap();
    for _ in 0..2000 {
        w.step().unwrap();
    }
    w.add_bodies(&[body([0.0, 0.0, 4.0 * r], r, [0.0; 3])]).unwrap();
    assert_eq!(w.len(), 2);
    for _ in 0..60_000 {
        w.step().unwrap();
    }
    let b = w.bodies();
    let m = b[0].m;
    assert_eq!(w.contacts(), vec![(0, 1)], "the new sphere (id 1) rests on the first");
    let floor_h = r - b[0].x[2];
    assert!((floor_h - 2.0 * m * g / k).abs() < 1e-3 * 2.0 * m * g / k, "floor overlap {floor_h}");
    let pair_h = 2.0 * r - (b[1].x[2] - b[0].x[2]);
    assert!((pair_h - m * g / k).abs() < 1e-3 * m * g / k, "pair overlap {pair_h}");
    assert!((w.wall_forces()[0][2] + 2.0 * m * g).abs() < 1e-6 * m * g, "the floor carries both");
    // Refused: a body without mass, and one so light that the step becomes unstable.
    assert!(w.add_bodies(&[Body { r: 1.0, ..Default::default() }]).is_err());
    assert!(w.add_bodies(&[Body { x: [5.0, 0.0, 5.0], r: 0.01, m: 1e-9, ..Default::default() }]).is_err());
    assert_eq!(w.len(), 2, "nothing half-added");
}

#[test]
fn a_bond_pulled_apart_breaks_at_its_cohesion_and_never_heals() {
    // Two equal spheres, the volume law without damping and κ = 1e-3; sphere 0 held, sphere 1
    // pulled away slowly. Just before the overlap vanishes the pull is the bond's cohesion
    // (k/d) κ V_min (V_rel → 0); then it breaks, and pushed back it only repels.
    let (r, kappa) = (1.0, 1e-3);
    let law = VolumeLaw { k_mpa: 1000.0, gamma_n_per_ms: 0.0, s_max: 0.05, ..Default::default() };
    let bodies = vec![body([0.0; 3], r, [0.0; 3]), body([2.0 * r - 0.02, 0.0, 0.0], r, [0.0; 3])];
    let dt = 0.5 * stable_dt(&law, &Tangential::default(), bodies.iter().map(|b| (b.r, b.m)));
    let mut w = World::new(bodies, &[], law, Tangential::default(), params(dt, [0.0; 3])).unwrap();
    w.set_kappa_all(kappa);
    w.params.kappa_new = 0.0;
    assert_eq!(w.bonds(), 1);
    let (held, pulled) = (vec![true, false], vec![false, true]);
    w.drive(&held, [0.0; 3]);
    let v = 1e-3;
    w.drive(&pulled, [v, 0.0, 0.0]);
    let cohesion = 1000.0 / r * kappa * sphere_volume(r); // d = r for equal spheres
    let mut strongest: f64 = 0.0;
    while w.bonds() == 1 {
        w.step().unwrap();
        strongest = strongest.max(-w.force_on(&pulled)[0]);
        assert!(w.diagnostics().steps < 10_000_000);
    }
    assert!((strongest - cohesion).abs() < 2e-3 * cohesion, "{strongest} vs {cohesion}");
    assert_eq!(w.diagnostics().broken, 1);
    // Back together: a plain repulsive contact, no bond.
    w.drive(&pulled, [-v, 0.0, 0.0]);
    let mut pushed: f64 = 0.0;
    for _ in 0..((0.03 / v) / dt) as usize {
        w.step().unwrap();
        let f = w.force_on(&pulled)[0];
        assert!(f >= 0.0, "an attraction {f} N after the bond broke");
        pushed = pushed.max(f);
    }
    assert!(pushed > 0.0 && w.bonds() == 0 && w.contacts().len() == 1);
}

#[test]
fn restored_contact_states_give_the_same_bonds_and_springs() {
    // A 4 × 4 × 4 cubic stack of touching spheres (r = 1, spacing 1.98 mm) that shears a little.
    let mut rng = Stream::new(3, "test");
    let bodies: Vec<Body> = (0..64)
        .map(|k| {
            let x = [k % 4, (k / 4) % 4, k / 16].map(|c| 1.0 + 1.98 * c as f64);
            body(x, 1.0, [0.02 * rng.symmetric(), 0.02 * rng.symmetric(), 0.0])
        })
        .collect();
    let walls = vec![Wall::plane([0.0; 3], [0.0, 0.0, 1.0])];
    let law = VolumeLaw { k_mpa: 50.0, gamma_n_per_ms: 1.0, s_max: 0.05, ..Default::default() };
    let tang = Tangential { kt_n_per_mm: 1.0, mu: 0.5, gamma_t_per_ms: 1.0, ..Default::default() };
    let dt = 0.5 * stable_dt(&law, &tang, bodies.iter().map(|b| (b.r, b.m)));
    let mut a = World::new(bodies, &walls, law, tang, params(dt, [0.0, 0.0, -9.81e-3])).unwrap();
    a.set_kappa_all(1e-3);
    for _ in 0..250 {
        a.step().unwrap();
    }
    let states = a.contact_states();
    let bonded = states.iter().filter(|c| c.kappa > 0.0).count();
    let sprung = states.iter().filter(|c| c.spring != [0.0; 3]).count();
    assert!(bonded > 0 && sprung > 0, "{} contacts, {bonded} bonded, {sprung} with a spring", states.len());
    let mut b = World::new(a.bodies(), &walls, law, tang, params(dt, [0.0, 0.0, -9.81e-3])).unwrap();
    b.restore_contacts(&states).unwrap();
    let back = b.contact_states();
    let v_max = a.diagnostics().v_max;
    assert_eq!(back.len(), states.len());
    for (x, y) in states.iter().zip(&back) {
        assert_eq!((x.i, x.j, x.kappa), (y.i, y.j, y.kappa));
        // The restore recomputes forces once, which advances each spring by v∥ Δt.
        assert!(norm2(sub(x.spring, y.spring)).sqrt() <= 2.0 * v_max * dt, "{x:?} vs {y:?}");
    }
    assert_eq!(a.bonds(), b.bonds());
    let bad = [ContactState { i: 5, j: 5, kappa: 0.0, spring: [0.0; 3] }];
    assert!(b.restore_contacts(&bad).unwrap_err().to_string().contains("contacts[0]"));
}

#[test]
fn the_bond_stiffness_is_the_slope_of_the_law_at_a_bond_at_rest() {
    // Brute force: find the rest overlap h_eq where V_lens = κ V_min by bisection, then
    // dF/dh there by a central difference, for unequal spheres and for a wall.
    let kappa = 1e-4;
    let law = VolumeLaw { k_mpa: 1000.0, s_max: 0.05, kappa_bond: kappa, ..Default::default() };
    for (ri, rj) in [(1.5, 1.5), (1.0, 3.0), (2.0, f64::INFINITY)] {
        let geom = |h: f64| ContactGeom {
            h,
            dist: if rj.is_infinite() { ri - h } else { ri + rj - h },
            inv_dist: 1.0 / if rj.is_infinite() { ri - h } else { ri + rj - h },
            ri,
            rj,
            m_eff: 1.0,
            vn: 0.0,
            kappa,
            kb: 0.0,
            c_crit: 0.0,
        };
        let (mut lo, mut hi) = (0.0, 0.2 * ri);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if law.force(&geom(mid)) < 0.0 { lo = mid } else { hi = mid }
        }
        let (h, dh) = (0.5 * (lo + hi), 1e-7);
        let slope = (law.force(&geom(h + dh)) - law.force(&geom(h - dh))) / (2.0 * dh);
        let kb = law.bond_stiffness(ri, rj);
        // The closed form takes the small-overlap lens π R* h²; at κ = 1e-4 it is within 1 %.
        assert!((kb / slope - 1.0).abs() < 0.01, "r {ri}, {rj}: k_b {kb} vs dF/dh {slope}");
    }
    // Equal spheres: k_b = k π r √(8κ/3).
    let want = 1000.0 * std::f64::consts::PI * 1.5 * (8.0 * kappa / 3.0_f64).sqrt();
    assert!((law.bond_stiffness(1.5, 1.5) / want - 1.0).abs() < 1e-12);
    // Without a bond scale nothing scales.
    assert_eq!(VolumeLaw { kappa_bond: 0.0, ..law }.bond_stiffness(1.0, 1.0), 0.0);
}

#[test]
fn the_volume_laws_force_and_cohesion_are_eq_20() {
    // Eq 20 written out, f⊥ = (k/d)(V_c/V_min − κ)V_min − c⊥ v⊥ with 1/d = 1/d_i + 1/d_j, the
    // lens as the two caps cut by the plane of intersection and the wall's as its cap; the
    // cohesion (k/d)κ V_min. The law takes no division on its way, so it agrees to rounding.
    use crate::geometry::cap_volume;
    let law = VolumeLaw { k_mpa: 700.0, gamma_n_per_ms: 0.3, s_max: 0.05, zeta_n: 0.1, kappa_bond: 2e-4 };
    for (ri, rj, h, kappa) in [
        (1.5, 1.5, 0.01, 2e-4),
        (1.0, 3.0, 0.004, 1e-4),
        (2.0, 8.0, 0.05, 0.0),
        (2.0, f64::INFINITY, 0.02, 3e-4),
    ] {
        let wall = rj.is_infinite();
        let dist = if wall { ri - h } else { ri + rj - h };
        let (v_c, v_min, d) = if wall {
            (cap_volume(ri, h), sphere_volume(ri), 2.0 * ri)
        } else {
            // The plane of intersection lies x from the centre of i, D − x from that of j.
            let x = (dist * dist + ri * ri - rj * rj) / (2.0 * dist);
            let lens = cap_volume(ri, ri - x) + cap_volume(rj, rj - (dist - x));
            (lens, sphere_volume(ri.min(rj)), 1.0 / (1.0 / (2.0 * ri) + 1.0 / (2.0 * rj)))
        };
        let g = ContactGeom {
            h,
            dist,
            inv_dist: 1.0 / dist,
            ri,
            rj,
            m_eff: 0.02,
            vn: -0.3,
            kappa,
            kb: 0.0,
            c_crit: 0.0,
        }
        .with_bond(&law);
        let c = law.gamma_n_per_ms * g.m_eff + law.zeta_n * g.c_crit;
        let want = law.k_mpa / d * (v_c / v_min - kappa) * v_min - c * g.vn;
        let (f, cohesion) = law.force_and_cohesion(&g);
        assert!((f / want - 1.0).abs() < 1e-12, "r {ri}, {rj}: f {f} vs eq 20's {want}");
        let want_c = law.k_mpa / d * kappa * v_min;
        assert!((cohesion - want_c).abs() <= 1e-12 * want_c, "r {ri}, {rj}: cohesion {cohesion} vs {want_c}");
        // The kept radii terms give the same bits as the computed ones.
        assert_eq!(law.force_and_cohesion_with(&g, &law.radii_terms(ri, rj)), (f, cohesion));
    }
}
