//! Driven particles: grips and platens of the load cases move at prescribed velocities
//! (fully, or only axially), kinetic damping stops the free ones, and rotations can be frozen.

use super::*;

impl<L: NormalLaw> World<L> {
    /// Drives the particles with ids in `group` (`group[id]` true) at the velocity `v` (mm/ms),
    /// without rotation, whatever the forces on them: they become the grips of a load case.
    /// Calling it again changes the velocity.
    pub fn drive(&mut self, group: &[bool], v: Vec3) {
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                // A new grip particle changes its pairs' m_eff (a new velocity does not).
                if self.mass[k][1] != 0.0 {
                    self.bonds.invalidate();
                }
                self.mass[k][1] = 0.0;
                self.mass[k][2] = 0.0;
                self.vw[k] = [v, [0.0; 3]];
            }
        }
    }

    /// Stops every free particle: velocity and angular velocity zero, except what is prescribed
    /// (driven particles keep their velocity, axially driven ones their z velocity). Kinetic
    /// damping calls it at each peak of the kinetic energy to bring a specimen to rest.
    pub fn stop_free_particles(&mut self) {
        for k in 0..self.len() {
            if self.mass[k][1] == 0.0 {
                continue;
            }
            let vz = self.axial.get(k).copied().filter(|v| !v.is_nan()).unwrap_or(0.0);
            self.vw[k] = [[0.0, 0.0, vz], [0.0; 3]];
        }
    }

    /// Stops all rotation: ω = 0 and 1/I = 0 from now on (the paper's model has no rotations).
    /// Tangential springs then act between the particle centres, so a particle held by one or
    /// two bonds cannot roll around its partners.
    pub fn freeze_rotations(&mut self) {
        for (m, vw) in self.mass.iter_mut().zip(&mut self.vw) {
            m[2] = 0.0;
            vw[1] = [0.0; 3];
        }
    }

    /// Prescribes the z velocity `vz` (mm/ms) of the particles with `group[id]` true, leaving
    /// x and y free: lubricated, bonded platens. Calling it again changes the velocity.
    pub fn drive_axial(&mut self, group: &[bool], vz: f64) {
        if self.axial.is_empty() {
            self.axial = vec![f64::NAN; self.len()];
        }
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                self.axial[k] = vz;
                self.vw[k][0][2] = vz;
            }
        }
    }

    /// Frees driven particles with `group[id]` true again: they keep their velocity and move
    /// under their forces from now on (rotating only with `rotations`).
    pub fn release(&mut self, group: &[bool], rotations: bool) {
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                let (m, r) = (self.mass[k][0], self.xr[k][3]);
                self.mass[k][1] = 1.0 / m;
                self.mass[k][2] = if rotations { 1.0 / (0.4 * m * r * r) } else { 0.0 };
                if !self.axial.is_empty() {
                    self.axial[k] = f64::NAN;
                }
            }
        }
        self.bonds.invalidate();
    }
}
