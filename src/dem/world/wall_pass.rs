//! The wall contacts of a chunk of particles, for both force passes (`step.rs`): each
//! particle's listed faces, their springs, and the chunk's force on each wall.

use crate::dem::contact::{Runtime, contact_force};
use crate::dem::law::{ContactGeom, NormalLaw, Tangential};
use crate::dem::vec3::{Vec3, add, cross, dot, scale, sub};
use crate::dem::walls::Face;

/// What the wall contacts read besides the particles: the wall law, the faces and the wall list.
pub(super) struct WallPass<'a, L> {
    pub(super) law: &'a L,
    pub(super) tang: &'a Tangential,
    pub(super) faces: &'a [Face],
    pub(super) face_wall: &'a [usize],
    pub(super) walls: usize,
    pub(super) start: &'a [u32],
    pub(super) face: &'a [u32],
    pub(super) owners: &'a [u32],
    pub(super) dt: f64,
}

impl<L: NormalLaw> WallPass<'_, L> {
    /// Adds the wall contacts of the particles `a..a + ft.len()` to their forces and torques
    /// `ft` (`wh`: the springs of their wall-list entries, empty without a spring; `xr`, `mass`
    /// and `vw`: the same particles' records); returns the chunk's force on each wall.
    pub(super) fn chunk(
        &self,
        a: usize,
        ft: &mut [[Vec3; 2]],
        wh: &mut [Vec3],
        xr: &[[f64; 4]],
        mass: &[[f64; 3]],
        vw: &[[Vec3; 2]],
    ) -> Vec<Vec3> {
        let (law, tang, faces, start, dt) = (self.law, self.tang, self.faces, self.start, self.dt);
        let mut wall_sum = vec![[0.0; 3]; self.walls];
        let wall_base = start[a] as usize;
        let first = self.owners.partition_point(|&o| (o as usize) < a);
        let last = self.owners.partition_point(|&o| (o as usize) < a + ft.len());
        let mut dummy = [0.0; 3];
        for &o in &self.owners[first..last] {
            let i = o as usize;
            let (p, m, [v, w]) = (xr[i - a], mass[i - a][0], vw[i - a]);
            let (x, r) = ([p[0], p[1], p[2]], p[3]);
            let [mut f, mut tq] = ft[i - a];
            for e in start[i] as usize..start[i + 1] as usize {
                let fi = self.face[e] as usize;
                let xi = if wh.is_empty() { &mut dummy } else { &mut wh[e - wall_base] };
                let Some((h, nrm, u)) = faces[fi].contact(x, r) else {
                    // The contact ended (or never began): no history.
                    *xi = [0.0; 3];
                    continue;
                };
                let vrel = sub(v, u);
                let geom = ContactGeom {
                    h,
                    dist: r - h,
                    // Not read: a wall's cap volume takes no 1/D.
                    inv_dist: f64::NAN,
                    ri: r,
                    rj: f64::INFINITY,
                    m_eff: m,
                    vn: dot(vrel, nrm),
                    kappa: 0.0,
                    kb: 0.0,
                    c_crit: 0.0,
                }
                .with_bond(law);
                let fw = contact_force::<L, Runtime>(law, tang, &geom, nrm, vrel, scale(w, r), xi, dt, None);
                f = add(f, fw);
                tq = add(tq, scale(cross(nrm, fw), -r));
                let wi = self.face_wall[fi];
                wall_sum[wi] = sub(wall_sum[wi], fw);
            }
            ft[i - a] = [f, tq];
        }
        wall_sum
    }
}
