//! The rows of a pair pass: each listed pair's contact test, the force of each touching pair
//! (four or two at a time in lanes where the laws have a lane kernel, `src/dem/lanes.rs`) and where it
//! goes — the one-thread pass's sums, or a parallel segment's (`src/dem/world/segments.rs`).

use std::ops::Range;

use crate::dem::contact::{Kept, Modes, RowSorter, Side, Slot, end_contacts, pair_kernel};
use crate::dem::lanes::{Lane, Rows, Sums};
use crate::dem::law::{NormalLaw, Tangential};
use crate::dem::neighbours::NeighbourList;
use crate::dem::vec3::{Vec3, scale};

/// Particles from which the pair passes ask for their partners' positions ahead
/// ([`prefetch_ahead`]): 1 MiB of positions (32 bytes a particle), a core's L2 cache on many
/// x86-64 hosts (512 KiB on the AMD EPYC of BENCHMARKS.md). Chosen by measurement: below it the
/// prefetches only cost time (5 % on a cured 3,497-sphere tension; none on a 20,537-sphere one;
/// a quarter less time a step on a 1,000,000-sphere pour in free fall).
pub(super) fn prefetch_from() -> usize {
    1 << 15
}

/// Rows per block of [`prefetch_ahead`].
const PREFETCH_ROWS: usize = 64;

/// Before row `i` of a pass that began at row `first`: asks the cache for the positions of the
/// partners of the next block of [`PREFETCH_ROWS`] rows (and, at `first`, of its own block), so
/// that many of a large world's misses are under way at once while the rows before them are
/// computed. A prefetch changes no number, only what is in cache when.
#[inline(always)]
pub(super) fn prefetch_ahead(list: &NeighbourList, xr: &[[f64; 4]], first: usize, i: usize) {
    let n = xr.len();
    let rows = if i == first {
        i..(i + 2 * PREFETCH_ROWS).min(n)
    } else if i.is_multiple_of(PREFETCH_ROWS) {
        (i + PREFETCH_ROWS).min(n)..(i + 2 * PREFETCH_ROWS).min(n)
    } else {
        return;
    };
    let slots = list.row_start[rows.start] as usize..list.row_start[rows.end] as usize;
    for &j in &list.partner[slots] {
        prefetch(&xr[j as usize]);
    }
}

/// A hint to bring `x`'s cache line in (none on targets without one).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    safe_arch::prefetch_t0(x);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// What every row of a pair pass reads: the laws, the list, the particles' positions,
/// velocities and masses, the kept bond terms of every slot (if any) and the lane kernel (if
/// any).
pub(super) struct RowPass<'a, L> {
    pub(super) law: &'a L,
    pub(super) tang: &'a Tangential,
    pub(super) list: &'a NeighbourList,
    pub(super) xr: &'a [[f64; 4]],
    pub(super) vw: &'a [[Vec3; 2]],
    pub(super) mass: &'a [[f64; 3]],
    pub(super) terms: Option<&'a [Kept]>,
    pub(super) lanes: &'a Option<Lane>,
    /// κ of a contact that forms anew; Δt, ms.
    pub(super) kappa_new: f64,
    pub(super) dt: f64,
    /// Whether to prefetch the partners' positions ([`prefetch_ahead`]) and the next block's
    /// own sums.
    pub(super) ahead: bool,
}

/// The [`RowPass`] of a world with the kept `terms` and lane kernel `lanes`, borrowing its
/// fields one by one (so that its other arrays stay free to borrow mutably).
macro_rules! row_pass {
    ($w:expr, $terms:expr, $lanes:expr) => {
        $crate::dem::world::row_pass::RowPass {
            law: &$w.law,
            tang: &$w.tang,
            list: &$w.list,
            xr: &$w.xr,
            vw: &$w.vw,
            mass: &$w.mass,
            terms: $terms,
            lanes: $lanes,
            kappa_new: $w.params.kappa_new,
            dt: $w.params.dt_ms,
            ahead: $w.xr.len() >= $w.prefetch_from,
        }
    };
}
pub(super) use row_pass;

/// The per-slot arrays of a run of rows, numbered from slot `first`: contact flags, springs
/// (empty without), κ (empty without) and the parallel pass's slots (empty on one thread).
pub(super) struct RowState<'a> {
    pub(super) first: usize,
    pub(super) touch: &'a mut [u8],
    pub(super) hist: &'a mut [Vec3],
    pub(super) kappa: &'a mut [f64],
    pub(super) slots: &'a mut [Slot],
}

/// Rows per block of a pair pass: the listed pairs of a block are tested, their contacts'
/// forces computed and then summed in row order, each as one loop over the block
/// ([`RowPass::rows`]).
const BLOCK_ROWS: usize = 64;

impl<L: NormalLaw> RowPass<'_, L> {
    /// The rows `rows_of`, their forces summed into `acc` (the particles from `base`) by
    /// [`Sums`]: on one thread (`SPLIT` false) every pair; in a segment of the parallel pass
    /// the pairs without a `deferred` side, the others into their slots. Returns how many bonds
    /// broke.
    ///
    /// Block by block of [`BLOCK_ROWS`] rows: the test of every listed pair
    /// ([`RowSorter::sort`]), the ended contacts, the forces of the touching pairs (four or two at a time
    /// across rows where the laws have a lane kernel), then the sums, pair after pair in row
    /// order. Each pair's force depends only on the state before the pass, and each sum takes
    /// its terms in the order of the rows, so the bits are those of a pass that finishes each
    /// row before the next; the loops are longer than a row (about one touching pair each in a
    /// pour), and the lanes are filled across rows.
    pub(super) fn rows<M: Modes, const SPLIT: bool>(
        &self,
        rows_of: Range<usize>,
        sorter: &mut RowSorter,
        at: &mut RowState<'_>,
        acc: &mut [[Vec3; 2]],
        base: usize,
        deferred: &[bool],
    ) -> u64 {
        let (law, tang, list, xr, vw, mass) = (self.law, self.tang, self.list, self.xr, self.vw, self.mass);
        let RowState { first, touch, hist, kappa, slots } = at;
        let first = *first;
        let (partner, terms) = (&list.partner[first..], self.terms.map(|t| &t[first..]));
        let mut dummy = [0.0; 3];
        let mut broken = 0;
        for b in rows_of.clone().step_by(BLOCK_ROWS) {
            let block = b..(b + BLOCK_ROWS).min(rows_of.end);
            if self.ahead {
                for i in block.clone() {
                    prefetch_ahead(list, xr, rows_of.start, i);
                }
                // The next block's own sums: the last step's kick wrote them, and this pass's
                // torque loop is the first to touch them again (in a large world, from memory).
                let next = (block.end.saturating_sub(base)).min(acc.len())
                    ..((block.end + BLOCK_ROWS).saturating_sub(base)).min(acc.len());
                for f in &acc[next] {
                    prefetch(f);
                }
            }
            let ended = sorter.sort(block.clone(), &list.row_start, xr, first, partner, touch);
            let ended_slots = if SPLIT { Some(&mut slots[..]) } else { None };
            broken += end_contacts(ended, ended_slots, hist, kappa, self.kappa_new);
            if let Some(kernel) = self.lanes {
                // With a lane kernel, every pair goes through it; else one at a time below.
                let mut rows = Rows { xr, vw, hist, kappa, kappa_new: self.kappa_new, terms };
                kernel.block(&mut rows, sorter);
            } else {
                let n = sorter.len();
                for (h, out) in sorter.hits[..n].iter().zip(&mut sorter.out[..n]) {
                    let (s, i, j) = (h.slot as usize, h.owner as usize, h.partner as usize);
                    let bi = Side { xr: &xr[i], vw: &vw[i], inv_m: mass[i][1] };
                    let xi = if M::spring(tang) { &mut hist[s] } else { &mut dummy };
                    let kap = if kappa.is_empty() { self.kappa_new } else { kappa[s] };
                    let bj = Side { xr: &xr[j], vw: &vw[j], inv_m: mass[j][1] };
                    let kept = terms.map(|t| &t[s]);
                    let (f, nxf) = pair_kernel::<L, M>(law, tang, bi, bj, h.dist, xi, kap, kept, self.dt);
                    *out = [f, nxf];
                }
            }
            // Slices held in locals (see `RowSorter::sort`).
            let (n, hits, outs) = (sorter.len(), &sorter.hits[..], &sorter.out[..]);
            let mut out = Sums::<SPLIT> { acc: &mut *acc, base, deferred, slots: &mut slots[..] };
            // One loop over the block's hits, not one a row: a row's hits are few and vary in
            // number, and the end of each row's loop would be a mispredicted branch.
            for (h, &[f, nxf]) in hits[..n].iter().zip(&outs[..n]) {
                out.pair(h.slot as usize, h.owner as usize, h.partner as usize, f, nxf);
            }
            for i in block.clone() {
                if !(SPLIT && deferred[i]) {
                    // Torque −r (n × F) for both partners of a pair, once the sum is whole: a
                    // partner's index is larger than its row owner's (the list is a half list
                    // by the smaller index, `neighbours::build_into`), so no later pair adds to
                    // this row's owner.
                    let t = &mut acc[i - base][1];
                    *t = scale(*t, -xr[i][3]);
                }
            }
        }
        broken
    }
}
