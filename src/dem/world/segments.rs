//! The parallel force pass's segments: contiguous runs of rows, one a thread, each summing its
//! pairs straight into its own particles as the one-thread pass does, and the particles whose
//! sums must wait for the gather because a row of an earlier segment lists them.
//!
//! A particle's force is the sum, in a fixed order, of gravity, the pairs where it is the
//! partner (in row order) and its own row (`src/dem/world/step.rs`, `World::step_serial`). A
//! segment that sums its rows into its particles gives each of them that order exactly, unless
//! a row outside the segment, before it, adds to it: the sum would then start from a partial
//! value. Those particles are *deferred*: every pair with a deferred side writes its force to
//! its slot, and a gather after the pass sums their slots in the fixed order. So the bits are
//! those of one thread for any number of segments; the segments only set how much goes through
//! slots (a boundary layer of particles between them, since the rows are in Morton order).

use crate::dem::neighbours::NeighbourList;

/// The segments of the last neighbour list, and its deferred particles.
#[derive(Debug, Default, Clone)]
pub(super) struct Segments {
    /// The first row of each segment and, last, the number of particles; empty: not made for
    /// the current list.
    pub(super) bounds: Vec<usize>,
    /// Whether each particle's sum waits for the gather (a row of an earlier segment lists it).
    pub(super) deferred: Vec<bool>,
}

impl Segments {
    /// Forgets the segments (the list changed).
    pub(super) fn clear(&mut self) {
        self.bounds.clear();
    }

    /// Whether these are the `count` segments of a list of `n` particles.
    pub(super) fn made_for(&self, count: usize, n: usize) -> bool {
        self.bounds.len() == count + 1 && self.bounds.last() == Some(&n)
    }

    /// `count` segments of `list` (over `n` particles) of about the same work, a listed pair
    /// and a particle counting one each, and the particles they defer.
    pub(super) fn make(&mut self, list: &NeighbourList, n: usize, count: usize) {
        let cost = |i: usize| list.row_start[i] as usize + i;
        let total = cost(n);
        self.bounds.clear();
        self.bounds.push(0);
        for s in 1..count {
            let target = total * s / count;
            // The first row whose cost reaches the target, kept ascending.
            let (mut at, mut hi) = (0, n);
            while at < hi {
                let mid = (at + hi) / 2;
                if cost(mid) < target { at = mid + 1 } else { hi = mid }
            }
            let last = *self.bounds.last().unwrap_or(&0);
            self.bounds.push(at.max(last));
        }
        self.bounds.push(n);
        self.deferred.clear();
        self.deferred.resize(n, false);
        for w in self.bounds.windows(2) {
            let (a, b) = (w[0], w[1]);
            for &j in &list.partner[list.row_start[a] as usize..list.row_start[b] as usize] {
                if j as usize >= b {
                    self.deferred[j as usize] = true;
                }
            }
        }
    }

    /// The share of particles deferred (diagnostics and tests).
    #[cfg(test)]
    pub(super) fn deferred_share(&self) -> f64 {
        let d = self.deferred.iter().filter(|&&d| d).count();
        d as f64 / self.deferred.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::neighbours;
    use crate::rng::Stream;

    /// The segments cover the rows in order, and a particle is deferred exactly when a row of
    /// an earlier segment lists it (brute force over every listed pair).
    #[test]
    fn a_particle_waits_for_the_gather_exactly_when_an_earlier_segment_lists_it() {
        let mut rng = Stream::new(7, "segments");
        let mut u = || rng.uniform_open();
        // A loose cloud of 2,000 spheres in a 40 mm cube, in layers (as the world's Morton
        // order keeps neighbours near in the order).
        let mut xr: Vec<[f64; 4]> =
            (0..2000).map(|_| [40.0 * u(), 40.0 * u(), 40.0 * u(), 0.6 + 0.6 * u()]).collect();
        xr.sort_by(|a, b| a[2].total_cmp(&b[2]));
        let list = neighbours::build(&xr, 0.5);
        let n = xr.len();
        for count in [1, 2, 5, 16] {
            let mut s = Segments::default();
            s.make(&list, n, count);
            assert!(s.made_for(count, n));
            assert_eq!(s.bounds[0], 0);
            assert!(s.bounds.windows(2).all(|w| w[0] <= w[1]), "{:?}", s.bounds);
            let segment = |i: usize| s.bounds.partition_point(|&b| b <= i) - 1;
            let mut want = vec![false; n];
            for i in 0..n {
                for &j in &list.partner[list.row_start[i] as usize..list.row_start[i + 1] as usize] {
                    if segment(i) < segment(j as usize) {
                        want[j as usize] = true;
                    }
                }
            }
            assert_eq!(s.deferred, want, "{count} segments");
            let share = s.deferred_share();
            if count == 1 {
                assert_eq!(share, 0.0);
            } else {
                assert!(share > 0.0 && share < 0.5, "{count} segments defer {share}");
            }
        }
    }
}
