//! Neighbour-list rebuilds: the space-filling-curve reorder, the wall list, and the contacts
//! carried over (springs and κ) from the old list to the new one.

use super::*;
use crate::dem::law::NormalLaw;
use crate::dem::neighbours::{self};
use crate::dem::slices::{permute_in_place, refill};
use crate::dem::vec3::scale;
use crate::dem::walls::Face;

impl<L: NormalLaw> World<L> {
    /// Puts the particles in the order of the Morton (Z-order) code of their cell, ties by id,
    /// so that neighbours sit close in memory. The cells are as wide as the smallest sphere:
    /// cells of the largest one hold dozens of small spheres of a wide grading (some 70 in a B16
    /// specimen cut at 2 mm), in the order of their ids, and a particle's partners scatter
    /// over them. Returns, for each new index, the old one.
    pub(super) fn reorder(&mut self) -> Vec<u32> {
        let cell = 2.0 * self.xr.iter().map(|p| p[3]).fold(f64::INFINITY, f64::min);
        let old = neighbours::morton_order(&self.xr, cell, &self.id);
        permute_in_place(&mut self.xr, &old, 1);
        permute_in_place(&mut self.vw, &old, 1);
        permute_in_place(&mut self.mass, &old, 1);
        permute_in_place(&mut self.id, &old, 1);
        if !self.axial.is_empty() {
            permute_in_place(&mut self.axial, &old, 1);
        }
        // Forces are recomputed after every rebuild: ft needs no permutation.
        old
    }

    /// Rebuilds the wall list in the new order: per particle, the faces within r + skin now (a
    /// particle moves less than skin/2 between rebuilds) and every moving face, carrying the
    /// springs of faces that stay listed.
    pub(super) fn rebuild_wall_list(&mut self, came_from: &[u32]) {
        let (faces, skin) = (&self.faces, self.params.skin_mm);
        let moving = |f: &Face| matches!(f, Face::Plane(p) if p.velocity != [0.0; 3]);
        let n = self.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut face_of = Vec::new();
        let mut hist = Vec::new();
        let mut owner = Vec::new();
        start.push(0u32);
        for (i, p) in self.xr.iter().enumerate() {
            let (x, r) = ([p[0], p[1], p[2]], p[3]);
            let old = came_from[i] as usize;
            let old_faces = match self.wall_start.get(old + 1) {
                Some(&end) => self.wall_start[old] as usize..end as usize,
                None => 0..0,
            };
            for (k, f) in faces.iter().enumerate() {
                if !(moving(f) || f.contact(x, r + skin).is_some()) {
                    continue;
                }
                face_of.push(k as u32);
                if self.track_history {
                    let was = old_faces.clone().find(|&e| self.wall_face[e] == k as u32);
                    hist.push(was.map_or([0.0; 3], |e| self.wall_hist[e]));
                }
            }
            if face_of.len() as u32 > *start.last().unwrap_or(&0) {
                owner.push(i as u32);
            }
            start.push(face_of.len() as u32);
        }
        self.wall_owner = owner;
        self.wall_start = start;
        self.wall_face = face_of;
        self.wall_hist = hist;
    }

    /// Rebuilds the lists, carrying over the contacts that touch.
    pub(super) fn rebuild(&mut self) {
        self.rebuild_from(None);
    }

    /// Rebuilds the lists. The pairs in `given` (contacts by ids in any order, a repeated
    /// pair's later entry winning, and their κ when κ is tracked) get their state; without it,
    /// the contacts that touch in the old list keep theirs.
    pub(super) fn rebuild_from(&mut self, given: Option<(Vec<Carried>, Vec<f64>)>) {
        let came_from = self.reorder();
        self.ft_is_gravity = false;
        self.rebuild_wall_list(&came_from);
        // The ids in the old order, for reading the old list after the reorder.
        let mut old_id = Vec::new();
        if given.is_none() {
            old_id = vec![0u32; came_from.len()];
            for (&o, &id) in came_from.iter().zip(&self.id) {
                old_id[o as usize] = id;
            }
        }
        drop(came_from);
        for (x, p) in self.x_ref.iter_mut().zip(&self.xr) {
            *x = [p[0] as f32, p[1] as f32, p[2] as f32];
        }
        // The per-slot arrays are refilled in place: the same allocations serve every rebuild
        // (see `neighbours::build_into`). The old list's touching contacts are taken after the
        // search, when its grids are gone (a rebuild's peak of memory).
        let (old_touch, old_hist, old_kappa, carry) = (&self.touch, &self.hist, &self.kappa, &mut self.carry);
        neighbours::build_into(&self.xr, self.params.skin_mm, &mut self.list, |old| {
            if given.is_none() {
                touching_contacts(old, old_touch, old_hist, old_kappa, &old_id, carry);
            }
        });
        drop(old_id);
        let (carried, carried_kappa) = match &given {
            Some((c, k)) => (c, k),
            None => (&self.carry.0, &self.carry.1),
        };
        let (new, m, n) = (&self.list, self.list.len(), self.xr.len());
        let (hist, kappa, touch) = (&mut self.hist, &mut self.kappa, &mut self.touch);
        refill(hist, if self.track_history { m } else { 0 }, [0.0; 3]);
        refill(kappa, if self.track_kappa { m } else { 0 }, self.params.kappa_new);
        refill(touch, m, 0);
        self.slots.clear();
        self.segments.clear();
        if !carried.is_empty() {
            // Each carried pair finds its slot in the short row of its lower internal index.
            let mut at = vec![0u32; n];
            for (k, &id) in self.id.iter().enumerate() {
                at[id as usize] = k as u32;
            }
            for (k, c) in carried.iter().enumerate() {
                let (a, b) = (at[c.ids.0 as usize], at[c.ids.1 as usize]);
                // The spring is kept from the lower id's side: it flips when that is the partner.
                let (row, other, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                let Some(s) = new.slot(row as usize, other) else { continue };
                touch[s] = 1;
                if self.track_history {
                    hist[s] = scale(c.hist, sign);
                }
                if self.track_kappa {
                    kappa[s] = carried_kappa[k];
                }
            }
        }
        self.bonds.invalidate();
        self.diag.rebuilds += 1;
    }
}
