//! Contacts in lanes: the numbers of the contact kernel four at a time (AVX's four f64 of one
//! register, where the build targets AVX) or two (SSE2's two, on every x86-64), each lane the
//! same IEEE operations as the scalar kernel.

use std::f64::consts::PI;

use super::contact::{Kept, Modes, RowSorter, Runtime, Slot, SpringOnly};
use super::law::{LaneLaw, NormalLaw, Tangential};
use super::vec3::Vec3;

mod real;
#[cfg(target_arch = "x86_64")]
pub(crate) use real::F2;
#[cfg(target_feature = "avx")]
pub(crate) use real::F4;
pub(crate) use real::Real;

/// A 3-vector of lanes.
pub(crate) type V<R> = [R; 3];

#[inline(always)]
pub(crate) fn add<R: Real>(a: V<R>, b: V<R>) -> V<R> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub(crate) fn sub<R: Real>(a: V<R>, b: V<R>) -> V<R> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub(crate) fn scale<R: Real>(a: V<R>, s: R) -> V<R> {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline(always)]
pub(crate) fn dot<R: Real>(a: V<R>, b: V<R>) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
pub(crate) fn cross<R: Real>(a: V<R>, b: V<R>) -> V<R> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// What a pair kernel reads of one listed pair, in lanes: the row owner's centre and radius,
/// velocity and angular velocity (the same in every lane), the partner's, the centre distance
/// D and 1/D, the pair's κ and its kept terms ([`Kept`]: k_b, 2√(k_b m_eff), m_eff, the radii
/// terms; zero where the kernel reads none).
#[derive(Clone, Copy)]
pub(crate) struct PairIn<R> {
    pub(crate) xi: [R; 4],
    pub(crate) vi: V<R>,
    pub(crate) wi: V<R>,
    pub(crate) xj: [R; 4],
    pub(crate) vj: V<R>,
    pub(crate) wj: V<R>,
    pub(crate) dist: R,
    pub(crate) inv_dist: R,
    pub(crate) kappa: R,
    pub(crate) kept: [R; 6],
}

/// A contact law on lanes: the force on the row owner and n × F of each lane's pair, with the
/// same operations as `contact::pair_kernel` for the laws it stands for; updates the springs.
pub(crate) trait LaneKernel {
    /// Whether it reads κ and the kept terms.
    const BONDED: bool;
    /// Whether the pairs have a tangential spring (else `spring` is not read).
    fn spring(&self) -> bool;
    fn pair<R: Real>(&self, p: &PairIn<R>, spring: &mut V<R>) -> (V<R>, V<R>);
}

/// The geometry every kernel starts from: the normal n, v_i − v_j, the overlap h, v⊥ and the
/// spin term r_i ω_i + r_j ω_j.
#[inline(always)]
fn geometry<R: Real>(p: &PairIn<R>) -> (V<R>, V<R>, R, R, V<R>) {
    let (pi, pj) = (p.xi, p.xj);
    let d = [pi[0] - pj[0], pi[1] - pj[1], pi[2] - pj[2]];
    let cut = pi[3] + pj[3];
    let n = scale(d, p.inv_dist);
    let vrel = sub(p.vi, p.vj);
    let h = cut - p.dist;
    let vn = dot(vrel, n);
    let spin = add(scale(p.wi, pi[3]), scale(p.wj, pj[3]));
    (n, vrel, h, vn, spin)
}

/// The tangential spring with its Coulomb limit μ|f⊥ + c| (`limit`), stiffness `kt` and damping
/// coefficient `damping`: the spring's new extension and the force (see
/// `contact::contact_force`).
#[inline(always)]
fn coulomb_spring<R: Real>(
    n: V<R>,
    vt: V<R>,
    xi: V<R>,
    kt: R,
    damping: R,
    limit: R,
    dt: f64,
) -> (V<R>, V<R>) {
    let mut s = sub(xi, scale(n, dot(xi, n)));
    s = add(s, scale(vt, R::splat(dt)));
    let damp = scale(vt, damping);
    let mut ft = scale(add(scale(s, kt), damp), R::splat(-1.0));
    let ft2 = dot(ft, ft);
    let slip = ft2.gt(limit * limit);
    if R::any(slip) {
        let k = limit / ft2.sqrt();
        let ft_l = scale(ft, k);
        let s_l = scale(add(ft_l, damp), R::splat(-1.0) / kt);
        for c in 0..3 {
            ft[c] = R::select(slip, ft_l[c], ft[c]);
            s[c] = R::select(slip, s_l[c], s[c]);
        }
    }
    (s, ft)
}

/// The Hooke law with a Coulomb-limited tangential spring and no other damping (`SpringOnly`,
/// the law of comparisons with other DEM codes): k_n, c_n, k_t, the tangential damping
/// coefficient (0 here, kept for the same operations), μ and Δt.
pub(crate) struct HookeSpring(pub(crate) [f64; 6]);

impl LaneKernel for HookeSpring {
    const BONDED: bool = false;
    fn spring(&self) -> bool {
        true
    }
    #[inline(always)]
    fn pair<R: Real>(&self, p: &PairIn<R>, xi: &mut V<R>) -> (V<R>, V<R>) {
        let [kn, cn, kt, damping, mu, dt] = self.0;
        let (n, vrel, h, vn, spin) = geometry(p);
        // f⊥ = max(k_n h − c_n v⊥, 0), +0 where it is not positive.
        let f_n = (R::splat(kn) * h - R::splat(cn) * vn).positive();
        let vc = sub(vrel, cross(spin, n));
        let vt = sub(vc, scale(n, dot(vc, n)));
        // μ|f⊥ + 0|, as `contact::contact_force` takes it without cohesion: f⊥ is +0 or
        // positive, so the sum and the absolute value are f⊥ itself.
        let limit = R::splat(mu) * f_n;
        let (s, ft) = coulomb_spring(n, vt, *xi, R::splat(kt), R::splat(damping), limit, dt);
        *xi = s;
        let force = add(scale(n, f_n), ft);
        (force, cross(n, force))
    }
}

/// The paper's volume law with the listed pairs' kept terms and the tangential law's terms as
/// they are set at run time (`contact::Runtime`): γ⊥, ζ⊥, the tangential law, which of its terms
/// act (spring, viscous, relative) and Δt.
pub(crate) struct VolumeKept {
    pub(crate) gamma_n: f64,
    pub(crate) zeta_n: f64,
    pub(crate) tang: Tangential,
    pub(crate) modes: [bool; 3],
    pub(crate) dt: f64,
}

impl LaneKernel for VolumeKept {
    const BONDED: bool = true;
    fn spring(&self) -> bool {
        self.modes[0]
    }
    #[inline(always)]
    fn pair<R: Real>(&self, p: &PairIn<R>, xi: &mut V<R>) -> (V<R>, V<R>) {
        let (t, [spring, viscous, relative]) = (&self.tang, self.modes);
        let (n, vrel, h, vn, spin) = geometry(p);
        let [kb, c_crit, m_eff, k_over_d, kd_v_min, kdc_v_min] = p.kept;
        let v_c = lens_volume(p.xi[3], p.xj[3], h, p.dist, p.inv_dist);
        let c = R::splat(self.gamma_n) * m_eff + R::splat(self.zeta_n) * c_crit;
        let f_n = k_over_d * v_c - p.kappa * kd_v_min - c * vn;
        let zero = R::splat(0.0);
        let cohesion = R::select(p.kappa.eq(zero), zero, p.kappa * kdc_v_min);
        let mut force = scale(n, f_n);
        let vc = sub(vrel, cross(spin, n));
        let vt = sub(vc, scale(n, dot(vc, n)));
        let damping = R::splat(t.gamma_t_per_ms) * m_eff + R::splat(t.zeta_t) * c_crit;
        let limit = R::splat(t.mu) * (f_n + cohesion).abs();
        if spring {
            let kt = R::splat(t.kt_n_per_mm) + R::splat(t.kt_ratio) * kb;
            let (s, ft) = coulomb_spring(n, vt, *xi, kt, damping, limit, self.dt);
            *xi = s;
            force = add(force, ft);
        } else if viscous {
            let mut ft = scale(vt, damping * R::splat(-1.0));
            let ft2 = dot(ft, ft);
            let slip = ft2.gt(limit * limit);
            if t.mu > 0.0 && R::any(slip) {
                let ft_l = scale(ft, limit / ft2.sqrt());
                for c in 0..3 {
                    ft[c] = R::select(slip, ft_l[c], ft[c]);
                }
            }
            force = add(force, ft);
        }
        if relative {
            force = sub(force, scale(vrel, R::splat(t.gamma_rel_per_ms) * m_eff));
        }
        (force, cross(n, force))
    }
}

/// The lens volume of two spheres of radii `r1`, `r2` at distance `dist` (overlap `h` =
/// r1 + r2 − D, 1/D `inv_dist`), the operations of `geometry::lens_volume_inv`: 0 apart, the
/// smaller sphere's volume when engulfed.
#[inline(always)]
fn lens_volume<R: Real>(r1: R, r2: R, h: R, dist: R, inv_dist: R) -> R {
    let first = r1.le(r2);
    let (r, big) = (R::select(first, r1, r2), R::select(first, r2, r1));
    let diff = r1 - r2;
    let sum = dist * dist + R::splat(2.0) * dist * (r1 + r2) - R::splat(3.0) * diff * diff;
    let mut v = R::splat(PI / 12.0) * h * h * sum * inv_dist;
    let engulfed = dist.le(big - r);
    if R::any(engulfed) {
        v = R::select(engulfed, R::splat(4.0 / 3.0 * PI) * r * r * r, v);
    }
    let apart = dist.ge(r1 + r2);
    if R::any(apart) {
        v = R::select(apart, R::splat(0.0), v);
    }
    v
}

/// The lane kernel of the pair passes, where the laws have one (`src/dem/lanes.rs`).
pub(crate) enum Lane {
    Hooke(HookeSpring),
    Volume(VolumeKept),
}

impl Lane {
    /// [`Rows::block`] with this kernel: the outputs of the hits of the block of rows in `sorter`.
    #[inline(always)]
    pub(crate) fn block(&self, rows: &mut Rows<'_>, sorter: &mut RowSorter) {
        match self {
            Lane::Hooke(k) => rows.block(k, sorter),
            Lane::Volume(k) => rows.block(k, sorter),
        }
    }

    /// The kernel for these laws (`kept`: whether the pairs' terms are kept this step), if any:
    /// the Hooke law with a spring and no other tangential damping, or the volume law with its
    /// kept terms.
    pub(crate) fn choose<L: NormalLaw>(law: &L, tang: &Tangential, kept: bool, dt: f64) -> Option<Self> {
        match law.lanes()? {
            LaneLaw::Hooke([kn, cn]) if SpringOnly::matches(law, tang) => {
                // The kernel's tangential terms of a law without a bond scale (k_b = m_eff = 0).
                let damping = tang.gamma_t_per_ms * 0.0 + tang.zeta_t * 0.0;
                Some(Lane::Hooke(HookeSpring([kn, cn, tang.kt(0.0), damping, tang.mu, dt])))
            }
            LaneLaw::Volume([gamma_n, zeta_n]) if kept => Some(Lane::Volume(VolumeKept {
                gamma_n,
                zeta_n,
                tang: *tang,
                modes: [Runtime::spring(tang), Runtime::viscous(tang), Runtime::relative(tang)],
                dt,
            })),
            _ => None,
        }
    }
}

/// Where the pair passes put a block's pairs (`src/dem/world/row_pass.rs`, `RowPass::rows`):
/// each pair's force is subtracted from its partner's sum in `acc` (the particles from `base`)
/// and added to the row owner's `[F, Σ n × F]`, n × F to both torques' sums, pair after pair in
/// row order. With `SPLIT` (a segment of the parallel pass, `src/dem/world/segments.rs`), a pair
/// with a deferred side writes its force to its slot instead, for the gather: a deferred side's
/// sum is not touched.
pub(crate) struct Sums<'a, const SPLIT: bool> {
    pub(crate) acc: &'a mut [[Vec3; 2]],
    pub(crate) base: usize,
    /// Whether each particle is deferred (`SPLIT` only; every particle of the world).
    pub(crate) deferred: &'a [bool],
    /// The pass's slots, numbered as the rows' (`SPLIT` only).
    pub(crate) slots: &'a mut [Slot],
}

impl<const SPLIT: bool> Sums<'_, SPLIT> {
    /// Adds the force `f` on the row owner `i` and n × F `nxf` of the pair in `slot` with
    /// partner `j`.
    #[inline(always)]
    pub(crate) fn pair(&mut self, slot: usize, i: usize, j: usize, f: Vec3, nxf: Vec3) {
        use crate::dem::vec3::{add, sub};
        let (owner_deferred, later) = (SPLIT && self.deferred[i], SPLIT && self.deferred[j]);
        if SPLIT && (later || owner_deferred) {
            self.slots[slot] = Slot { f, nxf };
        }
        if !later {
            let a = &mut self.acc[j - self.base];
            *a = [sub(a[0], f), add(a[1], nxf)];
        }
        if !owner_deferred {
            let a = &mut self.acc[i - self.base];
            *a = [add(a[0], f), add(a[1], nxf)];
        }
    }
}

/// The arrays the rows of a pair pass read and write (see `RowPass::rows`): the positions
/// and velocities, and the springs, κ and kept terms by slot (numbered from the start of the
/// slices).
pub(crate) struct Rows<'a> {
    pub(crate) xr: &'a [[f64; 4]],
    pub(crate) vw: &'a [[Vec3; 2]],
    pub(crate) hist: &'a mut [Vec3],
    pub(crate) kappa: &'a [f64],
    pub(crate) kappa_new: f64,
    pub(crate) terms: Option<&'a [Kept]>,
}

impl Rows<'_> {
    /// The outputs of the hits of the block of rows in `sorter` (its [`RowSorter::sort`]), four
    /// or two at a time across rows where the target has lanes, into `sorter.out`; updates their
    /// springs. Out of line, as `RowSorter::sort`, for its loop's registers.
    #[inline(never)]
    pub(crate) fn block<K: LaneKernel>(&mut self, k: &K, sorter: &mut RowSorter) {
        let n = sorter.len();
        #[cfg(target_feature = "avx")]
        let from = self.pairs::<F4, K>(k, sorter, 0, n);
        #[cfg(not(target_feature = "avx"))]
        let from = 0;
        #[cfg(target_arch = "x86_64")]
        let from = self.pairs::<F2, K>(k, sorter, from, n);
        self.pairs::<f64, K>(k, sorter, from, n);
    }

    /// The hits `from..to` of `sorter` in chunks of `R::LANES`; returns where the chunks end.
    #[inline(always)]
    fn pairs<R: Real, K: LaneKernel>(
        &mut self,
        k: &K,
        sorter: &mut RowSorter,
        from: usize,
        to: usize,
    ) -> usize {
        // Both of one length, so that one bounds check of a particle covers both arrays.
        let (xr, vw) = (self.xr, &self.vw[..self.xr.len()]);
        let spring = k.spring();
        let end = from + (to - from) / R::LANES * R::LANES;
        // Slices held in locals (see `RowSorter::sort`).
        let RowSorter { hits, out, .. } = sorter;
        let (hits, out) = (&hits[from..end], &mut out[from..end]);
        let (hist, kappas, terms, kappa_new) = (&mut *self.hist, self.kappa, self.terms, self.kappa_new);
        // Chunks of a length known at compile time: no bounds check on a lane's hit or output.
        for (h, o) in hits.chunks_exact(R::LANES).zip(out.chunks_exact_mut(R::LANES)) {
            let slot = |l: usize| h[l].slot as usize;
            let i = |l: usize| h[l].owner as usize;
            let j = |l: usize| h[l].partner as usize;
            let (mut kappa, mut kept) = (R::splat(0.0), [R::splat(0.0); 6]);
            if K::BONDED {
                kappa = R::from_fn(|l| if kappas.is_empty() { kappa_new } else { kappas[slot(l)] });
                if let Some(t) = terms {
                    let e = |l: usize| &t[slot(l)];
                    kept = [
                        R::from_fn(|l| e(l).kb),
                        R::from_fn(|l| e(l).c_crit),
                        R::from_fn(|l| e(l).m_eff),
                        R::from_fn(|l| e(l).radii[0]),
                        R::from_fn(|l| e(l).radii[1]),
                        R::from_fn(|l| e(l).radii[2]),
                    ];
                }
            }
            let p = PairIn {
                xi: x4(|l| xr[i(l)]),
                vi: v3(|l| vw[i(l)][0]),
                wi: v3(|l| vw[i(l)][1]),
                xj: x4(|l| xr[j(l)]),
                vj: v3(|l| vw[j(l)][0]),
                wj: v3(|l| vw[j(l)][1]),
                dist: R::from_fn(|l| h[l].dist[0]),
                inv_dist: R::from_fn(|l| h[l].dist[1]),
                kappa,
                kept,
            };
            let mut s = if spring { v3(|l| hist[slot(l)]) } else { [R::splat(0.0); 3] };
            let (f, nxf) = k.pair(&p, &mut s);
            for l in 0..R::LANES {
                if spring {
                    hist[slot(l)] = lane(s, l);
                }
                o[l] = [lane(f, l), lane(nxf, l)];
            }
        }
        end
    }
}

/// The lanes of 3-vectors `f(l)`.
#[inline(always)]
fn v3<R: Real>(f: impl Fn(usize) -> Vec3) -> V<R> {
    [R::from_fn(|l| f(l)[0]), R::from_fn(|l| f(l)[1]), R::from_fn(|l| f(l)[2])]
}

/// The lanes of centre-and-radius records `f(l)`.
#[inline(always)]
fn x4<R: Real>(f: impl Fn(usize) -> [f64; 4]) -> [R; 4] {
    [R::from_fn(|l| f(l)[0]), R::from_fn(|l| f(l)[1]), R::from_fn(|l| f(l)[2]), R::from_fn(|l| f(l)[3])]
}

/// Lane `l` of `v`.
#[inline(always)]
fn lane<R: Real>(v: V<R>, l: usize) -> Vec3 {
    [v[0].get(l), v[1].get(l), v[2].get(l)]
}

#[cfg(test)]
mod tests;
