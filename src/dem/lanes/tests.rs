//! The lanes against the scalar kernel (`contact::pair_kernel`) and `geometry`, bit for bit.

use super::*;
use crate::dem::contact::{Side, m_eff, pair_kernel};
use crate::dem::law::{ContactGeom, HookeLaw, VolumeLaw};
use crate::dem::vec3::norm2;
use crate::geometry::lens_volume_inv;

/// One pair as both kernels read it: each side's [x, y, z, r], [v, ω] and 1/m, the pair's
/// tangential spring and κ.
#[derive(Debug, Clone, Copy)]
struct Case {
    xi: [f64; 4],
    vwi: [Vec3; 2],
    inv_mi: f64,
    xj: [f64; 4],
    vwj: [Vec3; 2],
    inv_mj: f64,
    spring: Vec3,
    kappa: f64,
}

impl Case {
    /// The centre distance D, as `contact::RowSorter` takes it.
    fn dist(&self) -> f64 {
        norm2([self.xi[0] - self.xj[0], self.xi[1] - self.xj[1], self.xi[2] - self.xj[2]]).sqrt()
    }
}

/// `n` touching pairs of random radii (1–4 mm), directions, velocities and spins; light
/// overlaps, every 50th one so deep that the smaller sphere is engulfed; springs from small to
/// large enough to slip (every 4th); κ = 0 for every 3rd pair.
fn cases(n: usize) -> Vec<Case> {
    let mut rng = crate::rng::Stream::new(11, "lane kernels");
    let v3 = |rng: &mut crate::rng::Stream, s: f64| {
        [s * rng.symmetric(), s * rng.symmetric(), s * rng.symmetric()]
    };
    (0..n)
        .map(|k| {
            let (ri, rj) = (1.0 + 3.0 * rng.uniform_open(), 1.0 + 3.0 * rng.uniform_open());
            let h = if k % 50 == 7 { 2.0 * (ri + rj) } else { 0.1 * ri.min(rj) * rng.uniform_open() };
            let dir = v3(&mut rng, 1.0);
            let d = (ri + rj - h).max(0.01) / norm2(dir).sqrt();
            let xj = [1.0, 2.0, 3.0, rj];
            let xi = [xj[0] + dir[0] * d, xj[1] + dir[1] * d, xj[2] + dir[2] * d, ri];
            let slip = if k % 4 == 0 { 100.0 } else { 1.0 };
            Case {
                xi,
                vwi: [v3(&mut rng, 0.5), v3(&mut rng, 0.5)],
                inv_mi: 0.5 + rng.uniform_open(),
                xj,
                vwj: [v3(&mut rng, 0.3), v3(&mut rng, 0.3)],
                inv_mj: 0.5 + rng.uniform_open(),
                spring: v3(&mut rng, 0.05 * slip),
                kappa: if k % 3 == 0 { 0.0 } else { 1e-3 * rng.uniform_open() },
            }
        })
        .collect()
}

/// A pair's kept terms as the world keeps them (`world::bonds`), with the kernel's m_eff.
fn kept<L: NormalLaw>(law: &L, uses_mass: bool, c: &Case) -> Kept {
    let m = m_eff(uses_mass, c.inv_mi, c.inv_mj);
    let [kb, c_crit] = ContactGeom::bond_terms(law, c.xi[3], c.xj[3], m);
    Kept { kb, c_crit, m_eff: m, radii: law.radii_terms(c.xi[3], c.xj[3]) }
}

/// Force, n × F and spring of a pair.
type Out = (Vec3, Vec3, Vec3);

/// The lane kernel `lane` on the `R::LANES` pairs `c` (kept terms where the law keeps them).
fn on_lanes<R: Real, L: NormalLaw>(kernel: &Lane, law: &L, uses_mass: bool, c: &[Case]) -> Vec<Out> {
    let f = |g: &dyn Fn(&Case) -> f64| R::from_fn(|l| g(&c[l]));
    let v = |g: &dyn Fn(&Case) -> Vec3| [f(&|c| g(c)[0]), f(&|c| g(c)[1]), f(&|c| g(c)[2])];
    let x = |g: &dyn Fn(&Case) -> [f64; 4]| [0, 1, 2, 3].map(|k| f(&|c| g(c)[k]));
    let terms = |c: &Case| {
        let k = kept(law, uses_mass, c);
        [k.kb, k.c_crit, k.m_eff, k.radii[0], k.radii[1], k.radii[2]]
    };
    let p = PairIn {
        xi: x(&|c| c.xi),
        vi: v(&|c| c.vwi[0]),
        wi: v(&|c| c.vwi[1]),
        xj: x(&|c| c.xj),
        vj: v(&|c| c.vwj[0]),
        wj: v(&|c| c.vwj[1]),
        dist: f(&|c| c.dist()),
        inv_dist: f(&|c| 1.0 / c.dist()),
        kappa: f(&|c| c.kappa),
        kept: [0, 1, 2, 3, 4, 5].map(|k| f(&|c| if law.keeps_terms() { terms(c)[k] } else { 0.0 })),
    };
    let mut spring = v(&|c| c.spring);
    let (force, nxf) = match kernel {
        Lane::Hooke(k) => k.pair(&p, &mut spring),
        Lane::Volume(k) => k.pair(&p, &mut spring),
    };
    (0..R::LANES).map(|l| (lane(force, l), lane(nxf, l), lane(spring, l))).collect()
}

/// Every case through `contact::pair_kernel` with modes `M`, computing every term itself (as the
/// scalar passes take it while no terms are kept), through it with the kept terms where the law
/// keeps them, and through the lane kernel of the same laws (with the kept terms where the law
/// keeps them), on numbers, two and four at a time (where the build has the lanes): the same
/// bits.
fn lanes_match<L: NormalLaw, M: Modes>(law: &L, tang: &Tangential) {
    let dt = 1.5e-3;
    let lane = Lane::choose(law, tang, law.keeps_terms(), dt).expect("a lane kernel for these laws");
    let uses_mass = M::mass(law, tang);
    let bits = |(f, nxf, s): Out| [f, nxf, s].map(|v| v.map(f64::to_bits));
    let cases = cases(2000);
    for pair in cases.chunks_exact(4) {
        let want: Vec<Out> = pair
            .iter()
            .map(|c| {
                let bi = Side { xr: &c.xi, vw: &c.vwi, inv_m: c.inv_mi };
                let bj = Side { xr: &c.xj, vw: &c.vwj, inv_m: c.inv_mj };
                let (dist, mut spring) = (c.dist(), c.spring);
                let d = [dist, 1.0 / dist];
                let mut kept_spring = spring;
                let (f, nxf) = pair_kernel::<L, M>(law, tang, bi, bj, d, &mut spring, c.kappa, None, dt);
                // The scalar kernel with the kept terms, where the law keeps them: the same bits.
                if law.keeps_terms() {
                    let k = kept(law, uses_mass, c);
                    let (kf, knxf) =
                        pair_kernel::<L, M>(law, tang, bi, bj, d, &mut kept_spring, c.kappa, Some(&k), dt);
                    assert_eq!(bits((kf, knxf, kept_spring)), bits((f, nxf, spring)), "kept terms, {c:?}");
                }
                (f, nxf, spring)
            })
            .collect();
        for (c, w) in pair.iter().zip(&want) {
            assert_eq!(bits(on_lanes::<f64, L>(&lane, law, uses_mass, &[*c])[0]), bits(*w), "{c:?}");
        }
        #[cfg(target_arch = "x86_64")]
        for (two, want) in pair.chunks_exact(2).zip(want.chunks_exact(2)) {
            for (l, got) in on_lanes::<F2, L>(&lane, law, uses_mass, two).into_iter().enumerate() {
                assert_eq!(bits(got), bits(want[l]), "lane {l} of two: {two:?}");
            }
        }
        #[cfg(target_feature = "avx")]
        for (l, got) in on_lanes::<F4, L>(&lane, law, uses_mass, pair).into_iter().enumerate() {
            assert_eq!(bits(got), bits(want[l]), "lane {l} of four: {pair:?}");
        }
    }
}

#[test]
fn the_lane_kernels_give_the_scalar_kernels_bits() {
    let hooke = HookeLaw { kn_n_per_mm: 5.0, cn_g_per_ms: 0.3 };
    let spring = Tangential { kt_n_per_mm: 1.4, mu: 0.5, ..Default::default() };
    lanes_match::<_, SpringOnly>(&hooke, &spring);
    let volume = VolumeLaw { k_mpa: 20.0, gamma_n_per_ms: 0.5, s_max: 0.1, zeta_n: 0.05, kappa_bond: 1e-3 };
    let every = Tangential {
        kt_n_per_mm: 1.0,
        mu: 0.4,
        gamma_t_per_ms: 0.1,
        gamma_rel_per_ms: 0.05,
        kt_ratio: 0.1,
        zeta_t: 0.05,
    };
    lanes_match::<_, Runtime>(&volume, &every);
    // Without a spring: viscous damping with its Coulomb limit, lifted by the bonds' cohesion.
    lanes_match::<_, Runtime>(&volume, &Tangential { kt_n_per_mm: 0.0, kt_ratio: 0.0, ..every });
    // Without damping: the volume law with a spring only, which the scalar passes take with the
    // modes fixed at compile time.
    let undamped = VolumeLaw { gamma_n_per_ms: 0.0, zeta_n: 0.0, ..volume };
    assert!(SpringOnly::matches(&undamped, &spring));
    lanes_match::<_, SpringOnly>(&undamped, &spring);
    // A pack's law: no bond scale, friction and viscous damping (docs/PACKING.md), its radii
    // terms and m_eff kept.
    let pack = VolumeLaw { kappa_bond: 0.0, ..volume };
    let friction = Tangential { kt_n_per_mm: 1.0, mu: 0.1, gamma_t_per_ms: 2.0, ..Default::default() };
    assert!(!pack.has_bond_scale() && pack.keeps_terms());
    lanes_match::<_, Runtime>(&pack, &friction);
}

/// The lens volume on lanes and on numbers gives the bits of `geometry::lens_volume_inv`,
/// also where the spheres are apart, just touching or one engulfs the other.
#[test]
fn the_lens_volume_in_lanes_is_the_scalar_one_bit_for_bit() {
    let mut rng = crate::rng::Stream::new(7, "lanes");
    let mut cases: Vec<[f64; 3]> =
        vec![[1.0, 2.0, 3.0], [1.0, 2.0, 0.5], [2.0, 1.0, 1.0], [1.0, 1.0, 0.0001]];
    for _ in 0..2000 {
        let (r1, r2) = (0.5 + 4.0 * rng.uniform_open(), 0.5 + 4.0 * rng.uniform_open());
        cases.push([r1, r2, (r1 + r2) * (0.05 + 1.0 * rng.uniform_open())]);
    }
    let mut kinds = [0; 3];
    let scalar = |[r1, r2, d]: [f64; 3]| lens_volume(r1, r2, r1 + r2 - d, d, 1.0 / d);
    for c in &cases {
        let want = lens_volume_inv(c[0], c[1], c[2], 1.0 / c[2]);
        kinds[usize::from(c[2] >= c[0] + c[1]) + 2 * usize::from(c[2] <= (c[0] - c[1]).abs())] += 1;
        assert_eq!(scalar(*c).to_bits(), want.to_bits(), "{c:?}");
    }
    assert!(kinds.iter().all(|&k| k > 0), "apart, overlapping and engulfed cases: {kinds:?}");
    #[cfg(target_arch = "x86_64")]
    lens_in_lanes::<F2>(&cases, scalar);
    #[cfg(target_feature = "avx")]
    lens_in_lanes::<F4>(&cases, scalar);
}

/// The lens volume of `cases` ([r1, r2, D]) `R::LANES` at a time against `scalar`'s.
fn lens_in_lanes<R: Real>(cases: &[[f64; 3]], scalar: impl Fn([f64; 3]) -> f64) {
    for p in cases.chunks_exact(R::LANES) {
        let [r1, r2, d] = [0, 1, 2].map(|k| R::from_fn(|l| p[l][k]));
        let v = lens_volume(r1, r2, r1 + r2 - d, d, R::splat(1.0) / d);
        for (l, c) in p.iter().enumerate() {
            assert_eq!(v.get(l).to_bits(), scalar(*c).to_bits(), "lane {l} of {}: {c:?}", R::LANES);
        }
    }
}

#[test]
fn positive_gives_positive_values_and_plus_zero_for_every_other_value() {
    // (x, the stated result: x where x > 0, else +0), on the values where a max and a
    // select could differ: zeros of both signs, NaNs of both signs, infinities, subnormals.
    let cases = [
        (-0.0, 0.0),
        (0.0, 0.0),
        (f64::NAN, 0.0),
        (-f64::NAN, 0.0),
        (-1.5, 0.0),
        (2.5, 2.5),
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, 0.0),
        (1e-310, 1e-310),
        (-1e-310, 0.0),
    ];
    for (x, want) in cases {
        assert_eq!(x.positive().to_bits(), want.to_bits(), "{x:?}");
    }
    #[cfg(target_arch = "x86_64")]
    positive_in_lanes::<F2>(&cases);
    // Ten cases: the last two again in the first lanes of a third set of four.
    #[cfg(target_feature = "avx")]
    positive_in_lanes::<F4>(&[&cases[..], &cases[..2]].concat());
}

/// `positive` on `cases` (x, the stated result) `R::LANES` at a time, and the masked select
/// the Hooke lanes took before MAXPD: the same bits.
fn positive_in_lanes<R: Real>(cases: &[(f64, f64)]) {
    for p in cases.chunks_exact(R::LANES) {
        let x = R::from_fn(|l| p[l].0);
        let by_mask = R::select(x.gt(R::splat(0.0)), x, R::splat(0.0));
        for (l, &(x_l, want)) in p.iter().enumerate() {
            assert_eq!(x.positive().get(l).to_bits(), want.to_bits(), "lane {l} of {}: {x_l:?}", R::LANES);
            assert_eq!(by_mask.get(l).to_bits(), want.to_bits(), "lane {l} of {}: {x_l:?}", R::LANES);
        }
    }
}
