//! Snapshots of a run for ParaView: the particles' centres and velocities and the bonds that
//! hold, every so much simulated time, kept in the world until taken.

use super::World;
use crate::dem::law::NormalLaw;
use crate::dem::vec3::Vec3;

/// The state of a world at one time, by particle id.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time since recording began, ms.
    pub t_ms: f64,
    /// Centres, mm.
    pub x: Vec<Vec3>,
    /// Velocities, mm/ms.
    pub v: Vec<Vec3>,
    /// The bonds that hold (touching contacts with κ > 0): ids i < j, sorted.
    pub bonds: Vec<(u32, u32)>,
}

/// When to take snapshots, and those taken.
#[derive(Debug, Clone, Default)]
pub(super) struct Recorder {
    every_ms: f64,
    t_ms: f64,
    next_ms: f64,
    taken: Vec<Snapshot>,
}

impl<L: NormalLaw> World<L> {
    /// Takes a snapshot now and then every `every_ms` of simulated time (at the end of the
    /// first step that reaches it); `None` stops recording. Snapshots are not part of a
    /// checkpoint: a resumed run records from where it resumed.
    pub fn record_every(&mut self, every_ms: Option<f64>) {
        self.recorder =
            every_ms.filter(|e| *e > 0.0).map(|every_ms| Recorder { every_ms, ..Default::default() });
        self.snapshot_if_due(0);
    }

    /// The snapshots taken so far, handed over (recording goes on).
    pub fn take_snapshots(&mut self) -> Vec<Snapshot> {
        self.recorder.as_mut().map(|r| std::mem::take(&mut r.taken)).unwrap_or_default()
    }

    /// After `steps` steps: a snapshot if one is due.
    pub(super) fn snapshot_if_due(&mut self, steps: u64) {
        let Some(mut r) = self.recorder.take() else { return };
        r.t_ms += steps as f64 * self.params.dt_ms;
        // A tolerance of a thousandth of a step, so that a time on the grid is not missed by
        // rounding.
        if r.t_ms >= r.next_ms - 1e-3 * self.params.dt_ms {
            let bodies = self.bodies();
            let bonds = self.contact_states().iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j)).collect();
            r.taken.push(Snapshot {
                t_ms: r.t_ms,
                x: bodies.iter().map(|b| b.x).collect(),
                v: bodies.iter().map(|b| b.v).collect(),
                bonds,
            });
            while r.next_ms <= r.t_ms + 1e-3 * self.params.dt_ms {
                r.next_ms += r.every_ms;
            }
        }
        self.recorder = Some(r);
    }
}
