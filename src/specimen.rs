//! A specimen's state as it is stored — particles with their velocities, and the touching
//! contacts with κ and tangential spring — and the measurements made on states: the deviation
//! from a rigid-body motion, and fragments (connected components of intact bonds).

use crate::dem::vec3::{Vec3, add, cross, dot, norm2, scale, sub};
use crate::dem::{Body, ContactState, NormalLaw, World};

/// The full mechanical state of a specimen, particles in id order.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Centres, mm.
    pub x_mm: Vec<Vec3>,
    /// Diameters, mm.
    pub d_mm: Vec<f64>,
    /// Masses, g.
    pub m_g: Vec<f64>,
    /// Velocities, mm/ms.
    pub v: Vec<Vec3>,
    /// Angular velocities, rad/ms.
    pub w: Vec<Vec3>,
    /// The contacts that touch, sorted by ids.
    pub contacts: Vec<ContactState>,
}

impl State {
    /// The state of a world whose ids are the specimen's particle ids.
    pub fn of_world<L: NormalLaw>(world: &World<L>) -> Self {
        let b = world.bodies();
        Self {
            x_mm: b.iter().map(|b| b.x).collect(),
            d_mm: b.iter().map(|b| 2.0 * b.r).collect(),
            m_g: b.iter().map(|b| b.m).collect(),
            v: b.iter().map(|b| b.v).collect(),
            w: b.iter().map(|b| b.w).collect(),
            contacts: world.contact_states(),
        }
    }

    /// The particles as engine bodies.
    pub fn bodies(&self) -> Vec<Body> {
        (0..self.len())
            .map(|k| Body {
                x: self.x_mm[k],
                r: self.d_mm[k] / 2.0,
                m: self.m_g[k],
                v: self.v[k],
                w: self.w[k],
                ..Default::default()
            })
            .collect()
    }

    /// The number of particles.
    pub fn len(&self) -> usize {
        self.x_mm.len()
    }

    /// True without particles.
    pub fn is_empty(&self) -> bool {
        self.x_mm.is_empty()
    }

    /// The same specimen turned so that its x axis becomes z (the axes permuted cyclically,
    /// (x, y, z) → (y, z, x), a proper rotation): a cylinder then lies on its side, its axis
    /// along y. Positions, velocities, spins and tangential springs turn alike.
    pub fn turned_x_up(&self) -> Self {
        let t = |v: &Vec3| [v[1], v[2], v[0]];
        Self {
            x_mm: self.x_mm.iter().map(t).collect(),
            d_mm: self.d_mm.clone(),
            m_g: self.m_g.clone(),
            v: self.v.iter().map(t).collect(),
            w: self.w.iter().map(t).collect(),
            contacts: self.contacts.iter().map(|c| ContactState { spring: t(&c.spring), ..*c }).collect(),
        }
    }

    /// The lowest and highest sphere surfaces along axis `a` (0 x, 1 y, 2 z), mm.
    pub fn extent(&self, a: usize) -> (f64, f64) {
        self.x_mm.iter().zip(&self.d_mm).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, d)| {
            (lo.min(x[a] - d / 2.0), hi.max(x[a] + d / 2.0))
        })
    }

    /// The bonds (contacts with κ > 0) as id pairs.
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        self.contacts.iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j)).collect()
    }
}

/// How far a set of particles moved between two states, and how far from a rigid-body motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    /// The largest displacement of a particle, mm.
    pub max_displacement_mm: f64,
    /// The largest displacement left after the best-fitting (mass-weighted, least-squares)
    /// small rigid-body motion — translation and rotation — is taken off, mm.
    pub max_deformation_mm: f64,
}

/// The displacement from `x0` to `x1` (masses `m`) and its deviation from the best small
/// rigid-body motion u ≈ t + ω × (x − c): t is the mass-weighted mean displacement, ω solves
/// I ω = Σ m r × u with the inertia tensor I of the particles about their centre of mass c.
pub fn rigid_fit(x0: &[Vec3], x1: &[Vec3], m: &[f64]) -> RigidFit {
    let mass: f64 = m.iter().sum();
    let mut c = [0.0; 3];
    let mut t = [0.0; 3];
    for ((a, b), &mi) in x0.iter().zip(x1).zip(m) {
        c = add(c, scale(*a, mi / mass));
        t = add(t, scale(sub(*b, *a), mi / mass));
    }
    let mut inertia = [[0.0; 3]; 3];
    let mut l = [0.0; 3];
    for ((a, b), &mi) in x0.iter().zip(x1).zip(m) {
        let r = sub(*a, c);
        let u = sub(sub(*b, *a), t);
        l = add(l, scale(cross(r, u), mi));
        let r2 = norm2(r);
        for p in 0..3 {
            for q in 0..3 {
                inertia[p][q] += mi * (if p == q { r2 } else { 0.0 } - r[p] * r[q]);
            }
        }
    }
    let omega = solve3(inertia, l);
    let (mut max_u, mut max_dev) = (0.0f64, 0.0f64);
    for (a, b) in x0.iter().zip(x1) {
        let u = sub(*b, *a);
        let rigid = add(t, cross(omega, sub(*a, c)));
        max_u = max_u.max(norm2(u).sqrt());
        max_dev = max_dev.max(norm2(sub(u, rigid)).sqrt());
    }
    RigidFit { max_displacement_mm: max_u, max_deformation_mm: max_dev }
}

/// Solves the 3 × 3 system a x = b by Cramer's rule (zero if singular).
fn solve3(a: [[f64; 3]; 3], b: Vec3) -> Vec3 {
    let det = dot(a[0], cross(a[1], a[2]));
    if det == 0.0 || !det.is_finite() {
        return [0.0; 3];
    }
    // Columns of a are the rows of its transpose; the system is symmetric here, but stay general.
    let col = |k: usize| [a[0][k], a[1][k], a[2][k]];
    let (c0, c1, c2) = (col(0), col(1), col(2));
    [dot(b, cross(c1, c2)) / det, dot(c0, cross(b, c2)) / det, dot(c0, cross(c1, b)) / det]
}

/// One fragment: a connected component of intact bonds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fragment {
    /// Its particle ids, ascending.
    pub particles: Vec<u32>,
    /// Its mass, g.
    pub mass_g: f64,
}

/// The fragments of `n` particles (masses `m`) joined by `bonds`, largest mass first (ties by
/// the lowest id).
pub fn fragments(m: &[f64], bonds: &[(u32, u32)]) -> Vec<Fragment> {
    let n = m.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }
    for &(i, j) in bonds {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); n];
    for k in 0..n as u32 {
        let r = root(&mut parent, k);
        members[r as usize].push(k);
    }
    let mut out: Vec<Fragment> = members
        .into_iter()
        .filter(|p| !p.is_empty())
        .map(|particles| {
            let mass_g = particles.iter().map(|&k| m[k as usize]).sum();
            Fragment { particles, mass_g }
        })
        .collect();
    out.sort_by(|a, b| b.mass_g.total_cmp(&a.mass_g).then(a.particles[0].cmp(&b.particles[0])));
    out
}

/// What a particle of a crack picture is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Mark {
    /// Intact material.
    Intact,
    /// A particle that lost a bond during loading.
    Cracked,
    /// A particle in the load-application zone (drawn white, as in the paper's Fig. 9).
    Loaded,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigid_rotation_and_translation_leave_no_deformation() {
        let x0: Vec<Vec3> = (0..20).map(|k| [(k % 3) as f64 * 7.0, (k % 5) as f64 * 3.0, k as f64]).collect();
        let m: Vec<f64> = (0..20).map(|k| 1.0 + k as f64 * 0.1).collect();
        // A small rotation about z by θ plus a translation: exact rotation, so the fit (linear
        // in θ) leaves O(θ²) residuals.
        let theta: f64 = 1e-4;
        let (s, c) = theta.sin_cos();
        let x1: Vec<Vec3> =
            x0.iter().map(|p| [c * p[0] - s * p[1] + 0.3, s * p[0] + c * p[1] - 0.2, p[2] + 0.1]).collect();
        let fit = rigid_fit(&x0, &x1, &m);
        assert!(fit.max_displacement_mm > 0.3);
        assert!(fit.max_deformation_mm < 1e-6, "{fit:?}");
        // Stretching one particle by 0.05 mm is seen as deformation of about that size.
        let mut x2 = x1.clone();
        x2[7][2] += 0.05;
        let fit = rigid_fit(&x0, &x2, &m);
        assert!(fit.max_deformation_mm > 0.04 && fit.max_deformation_mm < 0.05, "{fit:?}");
    }

    #[test]
    fn fragments_are_the_pieces_left_by_deleted_bonds() {
        // A chain of 10 particles, bonds (k, k+1); deleting bonds 2–3 and 6–7 leaves three pieces.
        let m = vec![1.0; 10];
        let bonds: Vec<(u32, u32)> = (0..9).filter(|&k| k != 2 && k != 6).map(|k| (k, k + 1)).collect();
        let f = fragments(&m, &bonds);
        let pieces: Vec<Vec<u32>> = f.iter().map(|f| f.particles.clone()).collect();
        assert_eq!(pieces, vec![vec![3, 4, 5, 6], vec![0, 1, 2], vec![7, 8, 9]]);
        assert_eq!(f[0].mass_g, 4.0);
        assert_eq!(fragments(&m, &[]).len(), 10);
    }
}
