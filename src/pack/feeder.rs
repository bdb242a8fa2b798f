//! The feeder of the pour: the layers, and where each particle enters.

use crate::geometry::ball_volume;
use crate::geometry::formwork::Section;
use crate::rng::Stream;

/// Feeds the particles layer by layer: each layer takes the next particles of the insertion
/// order (after any the previous layer could not place) until their volume reaches
/// `layer_phi` of the slab, and places them largest first (random sequential addition packs
/// denser that way) at random non-overlapping positions inside the section; a particle that
/// finds no place in `tries` tries waits for the next layer.
pub(super) struct Feeder<'a> {
    pub(super) section: &'a Section,
    pub(super) d: &'a [f64],
    pub(super) order: Vec<u32>,
    pub(super) next: usize,
    pub(super) deferred: Vec<u32>,
    pub(super) height: f64,
    pub(super) tries: u32,
    pub(super) layer_volume: f64,
    pub(super) rng: Stream,
}

impl Feeder<'_> {
    /// Particles inserted so far.
    pub(super) fn inserted(&self) -> usize {
        self.next - self.deferred.len()
    }

    /// True once every particle is in.
    pub(super) fn done(&self) -> bool {
        self.next == self.order.len() && self.deferred.is_empty()
    }

    /// The next layer in the slab [z0, z0 + height]: aggregate indices and centres.
    pub(super) fn layer(&mut self, z0: f64) -> Vec<(u32, [f64; 3])> {
        let (section, d, height) = (self.section, self.d, self.height);
        let mut members = std::mem::take(&mut self.deferred);
        let mut volume: f64 = members.iter().map(|&k| ball_volume(d[k as usize])).sum();
        while self.next < self.order.len() && volume < self.layer_volume {
            let k = self.order[self.next];
            members.push(k);
            volume += ball_volume(d[k as usize]);
            self.next += 1;
        }
        // Largest first; ties in insertion order (the sort is stable).
        members.sort_by(|a, b| d[*b as usize].total_cmp(&d[*a as usize]));
        let [x0, y0, x1, y1] = section.bounds();
        let cell = d.iter().copied().fold(0.0, f64::max);
        let dims =
            [((x1 - x0) / cell) as usize + 1, ((y1 - y0) / cell) as usize + 1, (height / cell) as usize + 1];
        let mut grid: Vec<Vec<usize>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        let cell_of = |p: [f64; 3]| {
            let c = [(p[0] - x0) / cell, (p[1] - y0) / cell, (p[2] - z0) / cell];
            [0, 1, 2].map(|a| (c[a].max(0.0) as usize).min(dims[a] - 1))
        };
        let mut placed: Vec<(u32, [f64; 3])> = Vec::new();
        'particles: for k in members {
            let r = d[k as usize] / 2.0;
            for _ in 0..self.tries {
                // A lateral position inside the section (rejection from the bounding box: the
                // section fills at least half of it for any formwork that passed the width check).
                let (mut x, mut y) = (0.0, 0.0);
                let mut inside = false;
                for _ in 0..64 {
                    x = x0 + (x1 - x0) * self.rng.uniform_open();
                    y = y0 + (y1 - y0) * self.rng.uniform_open();
                    if section.inside_distance(x, y) >= r {
                        inside = true;
                        break;
                    }
                }
                if !inside {
                    continue;
                }
                let z = z0 + r + (height - 2.0 * r).max(0.0) * self.rng.uniform_open();
                let p = [x, y, z];
                let c = cell_of(p);
                let free = (c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1)).all(|cz| {
                    (c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1)).all(|cy| {
                        (c[0].saturating_sub(1)..=(c[0] + 1).min(dims[0] - 1)).all(|cx| {
                            grid[(cz * dims[1] + cy) * dims[0] + cx].iter().all(|&e| {
                                let (j, q) = placed[e];
                                let cut = r + d[j as usize] / 2.0;
                                (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
                                    >= cut * cut
                            })
                        })
                    })
                });
                if free {
                    grid[(c[2] * dims[1] + c[1]) * dims[0] + c[0]].push(placed.len());
                    placed.push((k, p));
                    continue 'particles;
                }
            }
            self.deferred.push(k); // no room left in this layer: it waits for the next
        }
        placed
    }
}
