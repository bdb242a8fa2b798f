//! The kept terms of every listed pair between steps: its bond stiffness k_b and critical
//! damping 2√(k_b m_eff) (`ContactGeom::with_bond`), its m_eff and the normal law's terms of its
//! radii (`NormalLaw::radii_terms`: for the volume law k/d and (k/d)V_min). They depend only on
//! the pair's radii and masses and on the laws, but cost square roots and divisions that the
//! kernel would otherwise wait for at every contact of every step: in a cured specimen's load
//! case the square roots alone were about a sixth of the step. The kernel reads exactly the
//! numbers it would compute, so the bits are the same with or without them.

use super::*;
use crate::dem::contact::{Kept, Modes, Runtime};

/// Steps without a change of law, masses or list before the terms are computed again: a cure
/// that changes the law every step (the stiffenings) never pays for a refill it cannot use.
const QUIET_STEPS: u32 = 8;

/// The kept terms, or none while they are out of date.
#[derive(Debug, Default, Clone)]
pub(super) struct BondTerms {
    /// The terms of every slot of the neighbour list; valid when `valid`.
    terms: Vec<Kept>,
    valid: bool,
    /// Steps since they went out of date.
    quiet: u32,
}

impl BondTerms {
    /// Marks the terms out of date: the list, the law, the tangential law (whether m_eff is
    /// read) or a particle's mass changed.
    pub(super) fn invalidate(&mut self) {
        self.valid = false;
        self.quiet = 0;
    }

    /// Whether the terms are up to date (tests).
    #[cfg(test)]
    pub(super) fn kept(&self) -> bool {
        self.valid
    }

    /// The terms for this step's pair pass (`None`: the kernel computes them), refilled once
    /// the world has been quiet for [`QUIET_STEPS`] steps. Laws that keep none
    /// ([`NormalLaw::keeps_terms`]) get none.
    pub(super) fn for_step<L: NormalLaw>(
        &mut self,
        law: &L,
        tang: &Tangential,
        list: &NeighbourList,
        xr: &[[f64; 4]],
        mass: &[[f64; 3]],
    ) -> Option<&[Kept]> {
        if !law.keeps_terms() {
            return None;
        }
        if !self.valid {
            self.quiet += 1;
            if self.quiet < QUIET_STEPS {
                return None;
            }
            // Every slot's terms as the kernel computes them, with the kernel's m_eff.
            let uses_mass = Runtime::mass(law, tang);
            crate::dem::slices::refill(&mut self.terms, list.len(), Kept::default());
            for i in 0..xr.len() {
                for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
                    let j = list.partner[s] as usize;
                    let (ri, rj) = (xr[i][3], xr[j][3]);
                    let m_eff = crate::dem::contact::m_eff(uses_mass, mass[i][1], mass[j][1]);
                    let [kb, c_crit] = ContactGeom::bond_terms(law, ri, rj, m_eff);
                    self.terms[s] = Kept { kb, c_crit, m_eff, radii: law.radii_terms(ri, rj) };
                }
            }
            self.valid = true;
        }
        Some(&self.terms)
    }
}
