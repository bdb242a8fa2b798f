//! The pour's motion, which decides when a layer has fallen clear and when the pour has settled
//! (the protocol's steps 3 and 4 in `src/pack.rs`): kinetic energy, the particles still moving,
//! a layer's top and speed.

use crate::dem::Internal;

/// Translational kinetic energy, mJ (the spin of frictionless spheres does not move them).
pub(super) fn translational_ke(view: &Internal<'_>) -> f64 {
    view.vw
        .iter()
        .zip(view.mass)
        .map(|([v, _], m)| 0.5 * m[0] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
        .sum()
}

/// The particles still moving at the end of a pour: those faster than a speed.
pub(super) struct Moving {
    /// How many.
    pub(super) count: usize,
    /// The highest centre among them, mm.
    pub(super) z_max: f64,
    /// The highest top (z + r) of the particles at rest, mm.
    pub(super) top_at_rest: f64,
}

impl Moving {
    /// The particles faster than `v_max`, mm/ms.
    pub(super) fn of(view: &Internal<'_>, v_max: f64) -> Self {
        let mut m = Moving { count: 0, z_max: f64::NEG_INFINITY, top_at_rest: f64::NEG_INFINITY };
        for (p, [v, _]) in view.xr.iter().zip(view.vw) {
            if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > v_max * v_max {
                m.count += 1;
                m.z_max = m.z_max.max(p[2]);
            } else {
                m.top_at_rest = m.top_at_rest.max(p[2] + p[3]);
            }
        }
        m
    }

    /// Whether all of them are inside the bed, below the top of the particles at rest: fines on
    /// their way down through the voids, not a grain thrown up into the air above it.
    pub(super) fn inside_bed(&self) -> bool {
        self.z_max <= self.top_at_rest
    }
}

/// The largest top (z + r) and speed of the particles with world ids ≥ `first`.
pub(super) fn layer_state(view: &Internal<'_>, first: u32) -> (f64, f64) {
    let (mut top, mut v2): (f64, f64) = (f64::NEG_INFINITY, 0.0);
    for ((p, [v, _]), &id) in view.xr.iter().zip(view.vw).zip(view.id) {
        if id >= first {
            top = top.max(p[2] + p[3]);
            v2 = v2.max(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        }
    }
    (top, v2.sqrt())
}
