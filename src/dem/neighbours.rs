//! Neighbour search: hierarchical linked cells (one grid per size level, each with cells as wide
//! as that level's largest diameter plus the skin; paper §4, Ogarko & Luding 2012) and the
//! half Verlet list they produce.
//!
//! Particles are put into levels by size: level 0 holds diameters in (d_max/2, d_max], level 1 in
//! (d_max/4, d_max/2], and so on. A particle searches its own level (pairs with a larger index,
//! in at most the 3×3×3 block of cells around it) and every finer level (smaller particles,
//! in the block of that level's cells within its reach); so the cross-level search runs from
//! large to small and finds each pair exactly once. Large to small, not small to large: the
//! few large particles each read runs of several small cells, which hold many candidates, where
//! the many small ones would each read a few large cells, short runs that mostly hold nothing
//! (BENCHMARKS.md, "What the engine's choices buy"). The list is the same either way.
//!
//! The list is a CSR half list: row i holds the partners j > i with |x_i − x_j| < r_i + r_j +
//! skin, sorted; `lo` holds, for every particle, the slots of the rows where it is the partner.

use rayon::prelude::*;

use super::slices::refill;
use super::vec3::{Vec3, norm2, sub};

/// At most this many size levels; smaller particles share the last one.
const MAX_LEVELS: usize = 8;

/// Particles per block of the parallel search.
const BLOCK: usize = 2048;

/// A half neighbour list in CSR form plus the transposed index.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NeighbourList {
    /// Row i is `partner[row_start[i]..row_start[i+1]]` (length n + 1).
    pub row_start: Vec<u32>,
    /// Partners j > i, sorted within each row.
    pub partner: Vec<u32>,
    /// The slots where particle j is the partner: `lo_slot[lo_start[j]..lo_start[j+1]]`, ascending
    /// (empty until [`NeighbourList::index_partners`] fills it).
    pub lo_start: Vec<u32>,
    /// Slot indices (into `partner`).
    pub lo_slot: Vec<u32>,
}

impl NeighbourList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.partner.len()
    }
    /// True if there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.partner.is_empty()
    }
    /// The pairs (i, j), i < j, in slot order.
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::with_capacity(self.len());
        for i in 0..self.row_start.len().saturating_sub(1) {
            for s in self.row_start[i]..self.row_start[i + 1] {
                out.push((i as u32, self.partner[s as usize]));
            }
        }
        out
    }
    /// Fills the transposed index (`lo_start`, `lo_slot`) if it is not there yet. Only the
    /// parallel gather reads it, so the serial path never pays its 4 bytes per pair.
    pub fn index_partners(&mut self) {
        let n = self.row_start.len().saturating_sub(1);
        if self.lo_start.len() == n + 1 {
            return;
        }
        // Into the arrays of the last build (see [`build_into`]).
        let (lo_start, lo_slot) = (&mut self.lo_start, &mut self.lo_slot);
        refill(lo_start, n + 1, 0);
        for &j in &self.partner {
            lo_start[j as usize + 1] += 1;
        }
        for i in 0..n {
            lo_start[i + 1] += lo_start[i];
        }
        let mut fill = lo_start.clone();
        refill(lo_slot, self.partner.len(), 0);
        for (s, &j) in self.partner.iter().enumerate() {
            lo_slot[fill[j as usize] as usize] = s as u32;
            fill[j as usize] += 1;
        }
    }

    /// The slot of pair (i, j), i < j, if listed.
    pub fn slot(&self, i: usize, j: u32) -> Option<usize> {
        let (a, b) = (self.row_start[i] as usize, self.row_start[i + 1] as usize);
        self.partner[a..b].binary_search(&j).ok().map(|k| a + k)
    }
}

/// One level's grid: cells of width `cell` from `origin`, particles counting-sorted by cell
/// (`items`, with their centres and radii beside them in `pts`, so that a search reads
/// memory in order).
struct Grid {
    origin: Vec3,
    /// 1/cell width, 1/mm: a cell coordinate is a product, not a quotient (any monotone map of
    /// the coordinates gives the same pairs, as long as the insertion and the queries share it).
    inv_cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    pts: Vec<[f64; 4]>,
    r_max: f64,
}

impl Grid {
    /// The cell coordinate of `x` along `axis`, clamped to the grid. Truncation equals floor
    /// here, since every value below the origin clamps to 0 either way (and `floor` is a
    /// library call on the baseline x86-64 target).
    #[inline(always)]
    fn coord(&self, x: f64, axis: usize) -> usize {
        (((x - self.origin[axis]) * self.inv_cell) as isize).clamp(0, self.dims[axis] as isize - 1) as usize
    }

    /// The cell coordinates of the point `x` + (`shift`, `shift`, `shift`), clamped (written
    /// out: an array `map` here is not inlined).
    #[inline(always)]
    fn cell(&self, x: Vec3, shift: f64) -> [usize; 3] {
        [self.coord(x[0] + shift, 0), self.coord(x[1] + shift, 1), self.coord(x[2] + shift, 2)]
    }

    #[inline(always)]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Pushes onto `out` the pairs of particle `i` (centre `xi`, radius `ri`) with the
    /// particles j of `items[k0..k1]` closer than r_i + r_j + `skin`, as [row, partner]: the
    /// smaller index first.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn close(&self, i: u32, xi: Vec3, ri: f64, skin: f64, k0: usize, k1: usize, out: &mut Vec<[u32; 2]>) {
        for (p, &j) in self.pts[k0..k1].iter().zip(&self.items[k0..k1]) {
            let cut = ri + p[3] + skin;
            if norm2(sub(xi, centre(p))) < cut * cut {
                out.push([i.min(j), i.max(j)]);
            }
        }
    }
}

/// Centre-and-radius records [x, y, z, r] from separate centres and radii.
pub fn spheres(x: &[Vec3], r: &[f64]) -> Vec<[f64; 4]> {
    x.iter().zip(r).map(|(p, &r)| [p[0], p[1], p[2], r]).collect()
}

/// The centre of a centre-and-radius record.
#[inline(always)]
fn centre(s: &[f64; 4]) -> Vec3 {
    [s[0], s[1], s[2]]
}

/// Builds the half list of all pairs of spheres `xr` ([x, y, z, r], mm) closer than
/// r_i + r_j + `skin`.
pub fn build(xr: &[[f64; 4]], skin: f64) -> NeighbourList {
    let mut list = NeighbourList::default();
    build_into(xr, skin, &mut list, |_| ());
    list
}

/// [`build`] into `list`, reusing its arrays: an engine that rebuilds its list hundreds of
/// times keeps the same allocations, so that the heap fragments less (freed and reallocated
/// arrays leave holes that the process's resident memory keeps). `last` sees the old list
/// once the search is done and its grids are freed, just before the arrays are refilled (what
/// it returns is returned): the moment where taking what the old list holds costs the least
/// memory. The transposed index is cleared.
pub fn build_into<T>(
    xr: &[[f64; 4]],
    skin: f64,
    list: &mut NeighbourList,
    last: impl FnOnce(&NeighbourList) -> T,
) -> T {
    let n = xr.len();
    if n == 0 {
        let out = last(list);
        *list = NeighbourList { row_start: vec![0], ..Default::default() };
        return out;
    }
    let d_max = 2.0 * xr.iter().map(|s| s[3]).fold(0.0, f64::max);
    let level_of = |ri: f64| {
        let mut l = 0;
        let mut bound = d_max / 2.0;
        while l + 1 < MAX_LEVELS && 2.0 * ri <= bound {
            l += 1;
            bound /= 2.0;
        }
        l
    };
    let level: Vec<u8> = xr.par_iter().map(|s| level_of(s[3]) as u8).collect();
    let levels = level.iter().copied().max().unwrap_or(0) as usize + 1;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut r_max = [0.0f64; MAX_LEVELS];
    for (p, &l) in xr.iter().zip(&level) {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
        r_max[l as usize] = r_max[l as usize].max(p[3]);
    }
    let mut grids: Vec<Grid> = r_max[..levels]
        .iter()
        .map(|&r_max| {
            let mut cell = (2.0 * r_max + skin).max(1e-9);
            // Keep the number of cells near the number of particles in sparse domains.
            let cells =
                |c: f64| (0..3).map(|a| ((hi[a] - lo[a]) / c).floor() as usize + 1).product::<usize>();
            while cells(cell) > 4 * n + 64 {
                cell *= 1.5;
            }
            let dims = [0, 1, 2].map(|a| ((hi[a] - lo[a]) / cell).floor() as usize + 1);
            let ncell = dims[0] * dims[1] * dims[2];
            let inv_cell = 1.0 / cell;
            Grid {
                origin: lo,
                inv_cell,
                dims,
                start: vec![0; ncell + 1],
                items: Vec::new(),
                pts: Vec::new(),
                r_max,
            }
        })
        .collect();
    // Each particle counted in its cell of its level's grid, then counting-sorted in the order
    // of the particles, so that a cell's items ascend; `at[i]`: i's place in its level's items.
    let mut at = vec![0u32; n];
    for ((p, &l), a) in xr.iter().zip(&level).zip(&mut at) {
        let g = &mut grids[l as usize];
        let c = g.index(g.cell(centre(p), 0.0));
        g.start[c + 1] += 1;
        // The cell for now, its place below.
        *a = c as u32;
    }
    for g in &mut grids {
        for c in 1..g.start.len() {
            g.start[c] += g.start[c - 1];
        }
        let members = g.start[g.start.len() - 1] as usize;
        g.items = vec![0; members];
        g.pts = vec![[0.0; 4]; members];
    }
    {
        let mut fill: Vec<Vec<u32>> = grids.iter().map(|g| g.start.clone()).collect();
        for (i, ((p, &l), a)) in xr.iter().zip(&level).zip(&mut at).enumerate() {
            let (g, f) = (&mut grids[l as usize], &mut fill[l as usize][*a as usize]);
            g.items[*f as usize] = i as u32;
            g.pts[*f as usize] = *p;
            *a = *f;
            *f += 1;
        }
    }

    // Each particle's partners: same level, and all finer levels. On its own level a particle
    // looks only forward (cells after its own in storage order, and in its own cell the
    // particles after it, which have the larger indices), so each pair is met once; both
    // ranges hold both cells, because the reach covers the pair's cut-off. Found in parallel
    // over fixed blocks of particles into one flat buffer of pairs per block.
    let search = |i: usize, out: &mut Vec<[u32; 2]>| {
        let a = level[i] as usize;
        let (xi, ri) = (centre(&xr[i]), xr[i][3]);
        for (b, g) in grids.iter().enumerate().skip(a) {
            let reach = ri + g.r_max + skin;
            let (lo, hi) = (g.cell(xi, -reach), g.cell(xi, reach));
            // Half-open ranges, not `lo..=hi`: an inclusive range's loop keeps a flag of its own
            // and branches on it (BENCHMARKS.md, "What the engine's choices buy").
            let (mut z0, mut y0) = (lo[2], lo[1]);
            if b == a {
                // The rest of i's own run of cells, from just after i, then the runs after it.
                let [_, oy, oz] = g.cell(xi, 0.0);
                let last = g.index([hi[0], oy, oz]);
                g.close(i as u32, xi, ri, skin, at[i] as usize + 1, g.start[last + 1] as usize, out);
                (z0, y0) = (oz, oy + 1);
            }
            for cz in z0..hi[2] + 1 {
                for cy in y0..hi[1] + 1 {
                    let (first, last) = (g.index([lo[0], cy, cz]), g.index([hi[0], cy, cz]));
                    g.close(i as u32, xi, ri, skin, g.start[first] as usize, g.start[last + 1] as usize, out);
                }
                y0 = lo[1];
            }
        }
    };
    let found: Vec<Vec<[u32; 2]>> = (0..n)
        .step_by(BLOCK)
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|a| {
            let mut out = Vec::new();
            for i in a..(a + BLOCK).min(n) {
                search(i, &mut out);
            }
            out
        })
        .collect();
    // The grids are not needed beyond the search (nor their copy of the centres).
    drop(grids);
    drop(level);
    drop(at);
    // Every found pair [row, partner], in the order found.
    let pairs = || found.iter().flatten();

    let out = last(list);
    list.lo_start.clear();
    list.lo_slot.clear();

    // Half list by the smaller index, rows sorted: counted, then filled with `row_start[row]`
    // as the cursor, which ends at the next row's start and is shifted back.
    let row_start = &mut list.row_start;
    refill(row_start, n + 1, 0);
    for &[row, _] in pairs() {
        row_start[row as usize + 1] += 1;
    }
    for i in 0..n {
        row_start[i + 1] += row_start[i];
    }
    let partner = &mut list.partner;
    refill(partner, row_start[n] as usize, 0);
    for &[row, other] in pairs() {
        partner[row_start[row as usize] as usize] = other;
        row_start[row as usize] += 1;
    }
    drop(found);
    row_start.copy_within(0..n, 1);
    row_start[0] = 0;
    for i in 0..n {
        partner[row_start[i] as usize..row_start[i + 1] as usize].sort_unstable();
    }
    out
}

/// The number of overlapping neighbours of each sphere of `xr` ([x, y, z, r], mm).
pub fn contact_counts(xr: &[[f64; 4]]) -> Vec<u32> {
    let mut count = vec![0u32; xr.len()];
    for (i, j) in build(xr, 0.0).pairs() {
        count[i as usize] += 1;
        count[j as usize] += 1;
    }
    count
}

/// The order of the points `x` along the Morton (Z-order) curve of cells of width `cell`, ties
/// broken by `tie` (e.g. particle ids): `order[k]` is the index of the k-th point.
pub fn morton_order(x: &[[f64; 4]], cell: f64, tie: &[u32]) -> Vec<u32> {
    let lo = x.iter().fold([f64::INFINITY; 3], |lo, p| [0, 1, 2].map(|a| lo[a].min(p[a])));
    // 21 bits per axis, spread two zeros apart.
    let spread = |v: u64| {
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        (x | x << 2) & 0x1249_2492_4924_9249
    };
    let mut keys: Vec<(u64, u32, u32)> = x
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let c = |a: usize| (((p[a] - lo[a]) / cell).max(0.0) as u64).min(0x1f_ffff);
            let c = [c(0), c(1), c(2)];
            (spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2, tie[k], k as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|k| k.2).collect()
}

/// All pairs (i < j) closer than r_i + r_j + `skin`, by checking every pair: the reference for
/// tests.
pub fn brute_force(xr: &[[f64; 4]], skin: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..xr.len() {
        for j in i + 1..xr.len() {
            let cut = xr[i][3] + xr[j][3] + skin;
            if norm2(sub(centre(&xr[i]), centre(&xr[j]))) < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    /// `n` random particles in a `side`³ box, diameters log-uniform in [d_min, d_min·ratio].
    fn cloud(n: usize, side: f64, d_min: f64, ratio: f64, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
        let mut rng = Stream::new(seed, "test");
        let x = (0..n).map(|_| [0, 1, 2].map(|_| side * rng.uniform_open())).collect();
        let r = (0..n).map(|_| 0.5 * d_min * libm::pow(ratio, rng.uniform_open())).collect();
        (x, r)
    }

    #[test]
    fn the_hierarchical_list_equals_brute_force_for_size_ratios_1_to_16() {
        // One list rebuilt in place over every case, as the engine does.
        let mut reused = NeighbourList::default();
        for (k, ratio) in [1.0, 2.0, 4.0, 8.0, 16.0].into_iter().enumerate() {
            for skin in [0.0, 0.3] {
                let (x, r) = cloud(1500 - 100 * k, 40.0, 1.0, ratio, k as u64);
                let xr = spheres(&x, &r);
                let mut list = build(&xr, skin);
                list.index_partners();
                assert_eq!(list.pairs(), brute_force(&xr, skin), "ratio {ratio}, skin {skin}");
                let before = reused.clone();
                let seen = build_into(&xr, skin, &mut reused, |old| old.clone());
                assert_eq!(seen, before, "the old list is intact when handed over");
                assert!(reused.lo_start.is_empty(), "the transposed index is cleared");
                reused.index_partners();
                assert_eq!(reused, list, "rebuilt in place, ratio {ratio}, skin {skin}");
                if skin == 0.0 {
                    // Contact counts are the brute-force pairs counted at both ends.
                    let mut want = vec![0u32; xr.len()];
                    for (i, j) in brute_force(&xr, 0.0) {
                        want[i as usize] += 1;
                        want[j as usize] += 1;
                    }
                    assert!(want.iter().any(|&c| c > 0));
                    assert_eq!(contact_counts(&xr), want);
                }
                // The transposed index lists every slot once, under its partner.
                let mut seen = vec![false; list.len()];
                for j in 0..x.len() {
                    for &s in &list.lo_slot[list.lo_start[j] as usize..list.lo_start[j + 1] as usize] {
                        assert_eq!(list.partner[s as usize] as usize, j);
                        assert!(!seen[s as usize]);
                        seen[s as usize] = true;
                    }
                }
                assert!(seen.iter().all(|&s| s));
            }
        }
    }

    #[test]
    fn morton_order_is_a_permutation_that_keeps_neighbours_close() {
        let (x, r) = cloud(4000, 50.0, 1.0, 1.0, 11);
        let ids: Vec<u32> = (0..x.len() as u32).collect();
        let order = morton_order(&spheres(&x, &r), 2.0, &ids);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, ids);
        // Consecutive points along the curve are much closer than random pairs (mean ≈ 26 mm here).
        let step: f64 =
            order.windows(2).map(|w| norm2(sub(x[w[0] as usize], x[w[1] as usize])).sqrt()).sum::<f64>()
                / (order.len() - 1) as f64;
        assert!(step < 8.0, "mean step along the curve {step} mm");
    }

    #[test]
    fn a_sparse_tall_domain_and_a_single_particle_work() {
        let (mut x, r) = cloud(300, 10.0, 0.5, 8.0, 9);
        for (k, p) in x.iter_mut().enumerate() {
            p[2] *= 50.0 + k as f64; // very tall and sparse
        }
        let xr = spheres(&x, &r);
        assert_eq!(build(&xr, 0.2).pairs(), brute_force(&xr, 0.2));
        assert!(build(&xr[..1], 0.2).is_empty());
    }
}
