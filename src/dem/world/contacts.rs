//! What the world's contacts are, read out and put back: contact states (springs and κ) by
//! particle ids, normal forces, bonds, kinetic energy, and the touching pairs.

use super::*;
use crate::Result;
use crate::dem::neighbours::NeighbourList;
use crate::dem::slices::make_room;
use crate::dem::vec3::{Vec3, add, scale};

impl<L: NormalLaw> World<L> {
    /// Calls `f` with the centre and radius of both particles of every pair that touches now
    /// and the normal force of the law on the first (N, along the line of centres; tangential
    /// forces left out), in internal order.
    pub fn for_each_normal_force(&self, mut f: impl FnMut(&[f64; 4], &[f64; 4], Vec3)) {
        let list = &self.list;
        for (i, a) in self.xr.iter().enumerate() {
            for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
                let j = list.partner[s] as usize;
                let b = &self.xr[j];
                if !touches(a, b) {
                    continue;
                }
                let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                let dist = norm2(d).sqrt();
                let inv_dist = 1.0 / dist;
                let n = scale(d, inv_dist);
                let vrel = sub(self.vw[i][0], self.vw[j][0]);
                let inv = self.mass[i][1] + self.mass[j][1];
                let g = ContactGeom {
                    h: a[3] + b[3] - dist,
                    dist,
                    inv_dist,
                    ri: a[3],
                    rj: b[3],
                    m_eff: if inv > 0.0 { 1.0 / inv } else { 0.0 },
                    vn: dot(vrel, n),
                    kappa: if self.kappa.is_empty() { self.params.kappa_new } else { self.kappa[s] },
                    kb: 0.0,
                    c_crit: 0.0,
                }
                .with_bond(&self.law);
                f(a, b, scale(n, self.law.force(&g)));
            }
        }
    }

    /// The force the other particles and the walls exert on the particles with `group[id]`
    /// true at the last step (gravity excluded), N; summed in internal order.
    pub fn force_on(&self, group: &[bool]) -> Vec3 {
        let g = self.params.gravity;
        let mut f = [0.0; 3];
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                f = add(f, sub(self.ft[k][0], scale(g, self.mass[k][0])));
            }
        }
        f
    }

    /// The contacts that touch now, with κ and spring, sorted by ids.
    pub fn contact_states(&self) -> Vec<ContactState> {
        let mut touching = Default::default();
        touching_contacts(&self.list, &self.touch, &self.hist, &self.kappa, &self.id, &mut touching);
        let (carried, kappa) = touching;
        let mut states: Vec<ContactState> = carried
            .iter()
            .enumerate()
            .map(|(k, c)| ContactState {
                i: c.ids.0,
                j: c.ids.1,
                kappa: kappa.get(k).copied().unwrap_or(0.0),
                spring: c.hist,
            })
            .collect();
        // Each pair is listed once, so the order is total.
        states.sort_unstable_by_key(|c| (c.i, c.j));
        states
    }

    /// Bonds (touching contacts with κ > 0) now.
    pub fn bonds(&self) -> usize {
        if !self.track_kappa {
            return 0;
        }
        self.touch.iter().zip(&self.kappa).filter(|(t, k)| **t != 0 && **k > 0.0).count()
    }

    /// Restores stored contact states (see [`World::contact_states`]): the listed pairs that
    /// touch get their κ and spring (a pair given twice: the later one); the forces are
    /// recomputed. Refuses ids out of range.
    pub fn restore_contacts(&mut self, states: &[ContactState]) -> Result<()> {
        let n = self.len() as u32;
        let mut carried = Vec::with_capacity(states.len());
        let mut kappa = Vec::with_capacity(states.len());
        for (k, c) in states.iter().enumerate() {
            if !(c.i < c.j && c.j < n) {
                return Err(Error::invalid_at(
                    "contacts",
                    k,
                    format!("({}, {})", c.i, c.j),
                    format!("ids i < j < {n}"),
                ));
            }
            carried.push(Carried { ids: (c.i, c.j), hist: c.spring });
            kappa.push(c.kappa);
        }
        self.rebuild_from(Some((carried, kappa)));
        self.forces_and_kick(0.0, false);
        Ok(())
    }

    /// Kinetic energy (translation + rotation), mJ, summed in a fixed order.
    pub fn kinetic_energy(&self) -> f64 {
        let parts: Vec<f64> =
            (self.xr.par_chunks(CHUNK), self.vw.par_chunks(CHUNK), self.mass.par_chunks(CHUNK))
                .into_par_iter()
                .map(|(xr, vw, mass)| {
                    let mut e = 0.0;
                    for ((p, [v, w]), m) in xr.iter().zip(vw).zip(mass) {
                        e += 0.5 * m[0] * norm2(*v) + 0.5 * (0.4 * m[0] * p[3] * p[3]) * norm2(*w);
                    }
                    e
                })
                .collect();
        parts.iter().sum()
    }

    /// Pairs of particles that overlap now, as ids (i, j) with i < j, sorted.
    pub fn contacts(&self) -> Vec<(u32, u32)> {
        let mut out: Vec<(u32, u32)> = self
            .list
            .pairs()
            .into_iter()
            .filter(|&(i, j)| touches(&self.xr[i as usize], &self.xr[j as usize]))
            .map(|(i, j)| {
                let (a, b) = (self.id[i as usize], self.id[j as usize]);
                (a.min(b), a.max(b))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Particle–face contacts now, (particle id, face), sorted.
    pub fn wall_contacts(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for (i, b) in self.bodies().iter().enumerate() {
            for (k, f) in self.faces.iter().enumerate() {
                if f.contact(b.x, b.r).is_some() {
                    out.push((i as u32, k as u32));
                }
            }
        }
        out
    }

    /// The largest particle–wall overlap now over the particle's diameter (0 without wall
    /// contacts).
    pub fn max_wall_overlap_rel(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for p in &self.xr {
            for f in &self.faces {
                if let Some((h, _, _)) = f.contact([p[0], p[1], p[2]], p[3]) {
                    worst = worst.max(h / (2.0 * p[3]));
                }
            }
        }
        worst
    }
}

/// Fills `out` with the contacts of `list` that touched at the last force pass (`touch`), by
/// particle ids (`ids[i]`: the id of internal i when the list was built), in slot order, with
/// their springs seen from the lower id (none where `hist` is empty) and their κ (in the second
/// vector; empty where `kappa` is): what a rebuild carries over (a listed pair that does not
/// touch has no history to keep).
pub(super) fn touching_contacts(
    list: &NeighbourList,
    touch: &[u8],
    hist: &[Vec3],
    kappa: &[f64],
    ids: &[u32],
    (out, out_kappa): &mut (Vec<Carried>, Vec<f64>),
) {
    // Counted first: this is made while the old list is still there (the peak of a rebuild).
    let touching = touch.iter().filter(|&&t| t != 0).count();
    make_room(out, touching);
    make_room(out_kappa, if kappa.is_empty() { 0 } else { touching });
    // Rows of the particles the list was built for (particles added since have none).
    for i in 0..list.row_start.len().saturating_sub(1) {
        for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
            if touch[s] == 0 {
                continue;
            }
            let (a, b) = (ids[i], ids[list.partner[s] as usize]);
            let h = hist.get(s).copied().unwrap_or([0.0; 3]);
            // The history is kept from the lower id's side: it flips with the order.
            let (ids, h) = if a < b { ((a, b), h) } else { ((b, a), scale(h, -1.0)) };
            out.push(Carried { ids, hist: h });
            if let Some(&k) = kappa.get(s) {
                out_kappa.push(k);
            }
        }
    }
}
