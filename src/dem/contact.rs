//! The per-contact force kernel shared by particle pairs and walls: the normal law, the
//! tangential spring with its Coulomb limit and the damping terms, and the pair's outputs.

use super::law::{ContactGeom, NormalLaw, RadiiTerms, Tangential};
use super::vec3::{Vec3, add, cross, dot, norm2, scale, sub};

/// Per-slot pair outputs: the force on the row owner and n × F.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Slot {
    pub(crate) f: Vec3,
    pub(crate) nxf: Vec3,
}

/// The uniform choices of the contact kernel: which tangential terms act and whether m_eff is
/// needed. [`Runtime`] reads them from the laws; a pass over many contacts may instead run with
/// a set fixed at compile time ([`SpringOnly`]) when the laws match it, so that its loop has
/// no branch on them. Either way the arithmetic is the same, operation for operation.
pub(crate) trait Modes {
    /// A tangential spring with history (k_t > 0).
    fn spring(t: &Tangential) -> bool;
    /// Viscous tangential damping (γ∥ > 0).
    fn viscous(t: &Tangential) -> bool;
    /// The relative damping of eq 22 (γ > 0).
    fn relative(t: &Tangential) -> bool;
    /// Whether anything reads m_eff.
    fn mass<L: NormalLaw>(law: &L, t: &Tangential) -> bool;
}

/// The choices read at run time.
pub(crate) struct Runtime;

impl Modes for Runtime {
    #[inline(always)]
    fn spring(t: &Tangential) -> bool {
        t.kt_n_per_mm > 0.0 || t.kt_ratio > 0.0
    }
    #[inline(always)]
    fn viscous(t: &Tangential) -> bool {
        t.gamma_t_per_ms > 0.0 || t.zeta_t > 0.0
    }
    #[inline(always)]
    fn relative(t: &Tangential) -> bool {
        t.gamma_rel_per_ms > 0.0
    }
    #[inline(always)]
    fn mass<L: NormalLaw>(law: &L, t: &Tangential) -> bool {
        law.uses_mass() || t.gamma_t_per_ms != 0.0 || t.gamma_rel_per_ms != 0.0 || t.zeta_t != 0.0
    }
}

/// A tangential spring with a Coulomb limit and no damping beside the normal law's, which
/// does not read m_eff: the Hooke law of comparisons with other DEM codes.
pub(crate) struct SpringOnly;

impl SpringOnly {
    /// Whether these laws are exactly this case.
    pub(crate) fn matches<L: NormalLaw>(law: &L, t: &Tangential) -> bool {
        Runtime::spring(t) && !Runtime::relative(t) && !Runtime::mass(law, t)
    }
}

impl Modes for SpringOnly {
    #[inline(always)]
    fn spring(_: &Tangential) -> bool {
        true
    }
    #[inline(always)]
    fn viscous(_: &Tangential) -> bool {
        false
    }
    #[inline(always)]
    fn relative(_: &Tangential) -> bool {
        false
    }
    #[inline(always)]
    fn mass<L: NormalLaw>(_: &L, _: &Tangential) -> bool {
        false
    }
}

/// A listed pair's terms that depend only on its radii and masses and on the laws, kept by the
/// world between steps (`world::bonds`): the numbers the kernel would compute.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Kept {
    /// Bond stiffness k_b, N/mm, and critical damping 2√(k_b m_eff), g/ms.
    pub(crate) kb: f64,
    pub(crate) c_crit: f64,
    /// The kernel's m_eff ([`m_eff`]), g.
    pub(crate) m_eff: f64,
    /// The normal law's [`NormalLaw::radii_terms`].
    pub(crate) radii: RadiiTerms,
}

/// Contact geometry and tangential update shared by pairs and walls: returns the force on
/// particle i and updates the spring `xi`; `radii`: the contact's kept radii terms, if any.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn contact_force<L: NormalLaw, M: Modes>(
    law: &L,
    tang: &Tangential,
    g: &ContactGeom,
    n: Vec3,
    vrel: Vec3,
    spin: Vec3,
    xi: &mut Vec3,
    dt: f64,
    radii: Option<&RadiiTerms>,
) -> Vec3 {
    let (f_n, cohesion) = match radii {
        Some(r) => law.force_and_cohesion_with(g, r),
        None => law.force_and_cohesion(g),
    };
    let mut force = scale(n, f_n);
    // Velocity of the contact point of i relative to the partner's: v_rel − (r_i ω_i + r_j ω_j) × n.
    let vc = sub(vrel, cross(spin, n));
    let vt = sub(vc, scale(n, dot(vc, n)));
    if M::spring(tang) {
        let mut s = sub(*xi, scale(n, dot(*xi, n)));
        s = add(s, scale(vt, dt));
        let kt = tang.kt(g.kb);
        let damp = scale(vt, tang.damping(g));
        let mut ft = scale(add(scale(s, kt), damp), -1.0);
        let limit = tang.mu * (f_n + cohesion).abs();
        let ft2 = norm2(ft);
        if ft2 > limit * limit {
            let k = limit / ft2.sqrt();
            ft = scale(ft, k);
            // The spring is reset to what the limited force needs.
            s = scale(add(ft, damp), -1.0 / kt);
        }
        *xi = s;
        force = add(force, ft);
    } else if M::viscous(tang) {
        let mut ft = scale(vt, -tang.damping(g));
        let limit = tang.mu * (f_n + cohesion).abs();
        if tang.mu > 0.0 && norm2(ft) > limit * limit {
            ft = scale(ft, limit / norm2(ft).sqrt());
        }
        force = add(force, ft);
    }
    force
}

/// One particle of a pair as the kernel reads it: centre and radius, velocity and angular
/// velocity, 1/m. The velocities are only read for pairs that touch.
#[derive(Clone, Copy)]
pub(crate) struct Side<'a> {
    pub(crate) xr: &'a [f64; 4],
    pub(crate) vw: &'a [Vec3; 2],
    pub(crate) inv_m: f64,
}

/// The effective mass 1/(1/m_i + 1/m_j) of a pair from the inverse masses, where anything reads
/// it (`uses_mass`), else 0. Two driven particles (1/m = 0, moving together in one grip) get
/// no damping between them.
#[inline(always)]
pub(crate) fn m_eff(uses_mass: bool, inv_mi: f64, inv_mj: f64) -> f64 {
    if uses_mass {
        let s = inv_mi + inv_mj;
        if s > 0.0 { 1.0 / s } else { 0.0 }
    } else {
        0.0
    }
}

/// The force on `bi` from `bj` and n × F, for a pair that touches, with its centre distance D
/// and 1/D from [`RowSorter::sort`]; updates the pair's tangential spring `xi`. `kept`: the
/// pair's [`Kept`] terms where the world keeps them, else they are computed.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn pair_kernel<L: NormalLaw, M: Modes>(
    law: &L,
    tang: &Tangential,
    bi: Side<'_>,
    bj: Side<'_>,
    [dist, inv_dist]: [f64; 2],
    xi: &mut Vec3,
    kappa: f64,
    kept: Option<&Kept>,
    dt: f64,
) -> (Vec3, Vec3) {
    let (pi, pj) = (bi.xr, bj.xr);
    let d = [pi[0] - pj[0], pi[1] - pj[1], pi[2] - pj[2]];
    let cut = pi[3] + pj[3];
    let n = scale(d, inv_dist);
    let ([vi, wi], [vj, wj]) = (*bi.vw, *bj.vw);
    let vrel = sub(vi, vj);
    let g = ContactGeom {
        h: cut - dist,
        dist,
        inv_dist,
        ri: pi[3],
        rj: pj[3],
        // Its division is skipped when nothing reads it.
        m_eff: match kept {
            Some(k) => k.m_eff,
            None => m_eff(M::mass(law, tang), bi.inv_m, bj.inv_m),
        },
        vn: dot(vrel, n),
        kappa,
        kb: 0.0,
        c_crit: 0.0,
    };
    let g = match kept {
        Some(k) => ContactGeom { kb: k.kb, c_crit: k.c_crit, ..g },
        None => g.with_bond(law),
    };
    let spin = add(scale(wi, pi[3]), scale(wj, pj[3]));
    let mut f = contact_force::<L, M>(law, tang, &g, n, vrel, spin, xi, dt, kept.map(|k| &k.radii));
    if M::relative(tang) {
        f = sub(f, scale(vrel, tang.gamma_rel_per_ms * g.m_eff));
    }
    (f, cross(n, f))
}

/// A listed pair that overlaps now: its centre distance D and 1/D, slot, row owner and partner.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Hit {
    pub(crate) dist: [f64; 2],
    pub(crate) slot: u32,
    pub(crate) owner: u32,
    pub(crate) partner: u32,
}

/// The listed pairs of a block of rows, sorted into those that overlap now (the *hits*) and
/// those that touched before but no longer do, and the hits' outputs once the kernel has
/// computed them. Its buffers only grow, so that short blocks cost no clearing.
#[derive(Default)]
pub(crate) struct RowSorter {
    pub(crate) hits: Vec<Hit>,
    /// Each hit's force on the row owner and n × F, as the kernel leaves them.
    pub(crate) out: Vec<[Vec3; 2]>,
    /// The number of hits of the last sort.
    n: usize,
    ended: Vec<u32>,
    /// 1 where the slot's pair touches now (the block's slots), 0 where not.
    now: Vec<u8>,
    /// How many of the block's rows start at each of its slots (and one past the last).
    starts: Vec<u8>,
}

impl RowSorter {
    /// For the rows `rows` (at most 255; their slots from `row_start`, numbered from `first` in
    /// `partner` and `touch`, whose flags are those of the last force pass): the slots that
    /// overlap now with their centre distances D and 1/D, in slot order, and the slots that
    /// ended; updates `touch`. The test is one branch-free loop over the block's slots (a row's
    /// slots are few and vary in number, and the end of each row's loop would be a
    /// mispredicted branch), whose row owner follows from the count of rows that start at or
    /// before each slot. The square roots and divisions are then taken of the touching pairs
    /// only, two at a time where the target has lanes (`src/dem/lanes.rs`), where they overlap
    /// each other (in the kernel they would wait on each other, pair after pair). Each lane's
    /// root and quotient are the correctly rounded ones, so the numbers do not depend on how
    /// they are grouped. Returns the ended slots. Out of line: inlined into the pass, its loop
    /// kept its pointers and bounds on the stack (BENCHMARKS.md, "What the engine's choices buy").
    #[inline(never)]
    pub(crate) fn sort(
        &mut self,
        rows: std::ops::Range<usize>,
        row_start: &[u32],
        xr: &[[f64; 4]],
        first: usize,
        partner: &[u32],
        touch: &mut [u8],
    ) -> &[u32] {
        // The counts of `starts` are bytes.
        assert!(rows.len() <= usize::from(u8::MAX), "a block of {} rows, at most 255", rows.len());
        let (s0, s1) = (row_start[rows.start] as usize, row_start[rows.end] as usize);
        let listed = s1 - s0;
        if self.hits.len() < listed {
            self.hits.resize(listed, Hit::default());
            self.out.resize(listed, [[0.0; 3]; 2]);
            self.ended.resize(listed, 0);
        }
        if self.starts.len() < listed + 1 {
            self.starts.resize(listed + 1, 0);
        }
        if self.now.len() < listed {
            self.now.resize(listed, 0);
        }
        let starts = &mut self.starts[..=listed];
        starts.fill(0);
        for i in rows.clone() {
            starts[row_start[i] as usize - s0] += 1;
        }
        // Slices held in locals: stores through the vectors' buffers could otherwise alias the
        // vectors themselves, and their pointers and lengths would be loaded at every pair.
        let hits = &mut self.hits[..listed];
        let slots = s0 - first..s1 - first;
        let (partner, touch) = (&partner[slots.clone()], &mut touch[slots.clone()]);
        // Whether each slot's pair touches now, by slot: a store at the loop's own index; the
        // ended contacts are found from these and `touch` after the loop, eight slots at a time
        // (a list of them in the loop would need a bounds check and a count of its own).
        let now_flags = &mut self.now[..listed];
        let mut n = 0;
        // The first slot is the first row's: the count there is at least 1.
        let mut owner = rows.start.wrapping_sub(1);
        for (((&j, &c), f), s) in
            partner.iter().zip(&starts[..listed]).zip(now_flags.iter_mut()).zip(slots.start as u32..)
        {
            owner = owner.wrapping_add(usize::from(c));
            let x = &xr[owner];
            let p = &xr[j as usize];
            let d = [x[0] - p[0], x[1] - p[1], x[2] - p[2]];
            let cut = x[3] + p[3];
            let d2 = norm2(d);
            let now = u8::from(d2 < cut * cut);
            // D² for now; `distances` makes it [D, 1/D] (so 1/D is not written here).
            let h = &mut hits[n];
            (h.dist[0], h.slot, h.owner, h.partner) = (d2, s, owner as u32, j);
            n += usize::from(now);
            *f = now;
        }
        self.n = n;
        distances(&mut hits[..n]);
        // The ended slots in order: touching at the last pass and not now (the flags are 0 or
        // 1), eight slots at a time, since few contacts end in a step; `touch` then takes the
        // new flags.
        let mut m = 0;
        let (touch_words, touch_rest) = touch.as_chunks_mut::<8>();
        let (now_words, now_rest) = now_flags.as_chunks::<8>();
        for (w, (t, f)) in touch_words.iter_mut().zip(now_words).enumerate() {
            let gone = u64::from_le_bytes(*t) & !u64::from_le_bytes(*f);
            if gone != 0 {
                for b in 0..8 {
                    if (gone >> (8 * b)) & 0xff != 0 {
                        self.ended[m] = (slots.start + 8 * w + b) as u32;
                        m += 1;
                    }
                }
            }
            *t = *f;
        }
        let rest = slots.start + 8 * touch_words.len();
        for (k, (t, &f)) in touch_rest.iter_mut().zip(now_rest).enumerate() {
            if *t & !f != 0 {
                self.ended[m] = (rest + k) as u32;
                m += 1;
            }
            *t = f;
        }
        &self.ended[..m]
    }

    /// The number of hits of the last [`RowSorter::sort`].
    pub(crate) fn len(&self) -> usize {
        self.n
    }
}

/// Turns each hit's `[D², _]` into `[D, 1/D]`, two at a time where the target has lanes.
#[inline(always)]
fn distances(hits: &mut [Hit]) {
    #[cfg(target_arch = "x86_64")]
    let hits = {
        use safe_arch::{div_m128d, m128d, set_splat_m128d, sqrt_m128d};
        let mut pairs = hits.chunks_exact_mut(2);
        for p in &mut pairs {
            let root = sqrt_m128d(m128d::from_array([p[0].dist[0], p[1].dist[0]]));
            let inv = div_m128d(set_splat_m128d(1.0), root).to_array();
            let root = root.to_array();
            p[0].dist = [root[0], inv[0]];
            p[1].dist = [root[1], inv[1]];
        }
        pairs.into_remainder()
    };
    for p in hits {
        let root = p.dist[0].sqrt();
        p.dist = [root, 1.0 / root];
    }
}

/// Clears the outputs of contacts that ended: a zero slot (the gather adds every slot, without
/// branches), no history, and the κ of a contact that forms anew (`kappa_new`). Returns how many
/// of them were bonds (κ > 0), which have now broken for good.
#[inline(always)]
pub(crate) fn end_contacts(
    ended: &[u32],
    slots: Option<&mut [Slot]>,
    hist: &mut [Vec3],
    kappa: &mut [f64],
    kappa_new: f64,
) -> u64 {
    if let Some(slots) = slots {
        for &s in ended {
            slots[s as usize] = Slot::default();
        }
    }
    if !hist.is_empty() {
        for &s in ended {
            hist[s as usize] = [0.0; 3];
        }
    }
    let mut broken = 0;
    if !kappa.is_empty() {
        for &s in ended {
            broken += u64::from(kappa[s as usize] > 0.0);
            kappa[s as usize] = kappa_new;
        }
    }
    broken
}
