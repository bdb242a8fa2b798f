//! How a long stage (pack, cure, load) keeps its place: through the small [`Checkpoints`]
//! trait, which the runner implements with files (`runner::checkpoints`). A stage keeps
//! everything its loop needs (the engine's whole state, bit for bit, and its own counters) in
//! one serialisable value; when [`Checkpoints::due`] says so it hands that value to
//! [`save`](trait.Checkpoints.html#method.save), and at its start it asks for one to
//! [`resume`](trait.Checkpoints.html#method.resume) from. Because the value is the whole state,
//! when a checkpoint is taken never changes the result. [`Never`] keeps nothing.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// Where a stage's checkpoints go. The payload is the stage's state in bincode: an internal
/// blob, never hashed into an id.
pub trait Checkpoints {
    /// Whether a checkpoint is due at `step`.
    fn due(&self, step: u64) -> bool;
    /// Keeps `payload`, the stage's whole state at `step`.
    fn save_payload(&mut self, step: u64, payload: Vec<u8>) -> Result<()>;
    /// The last payload kept for this run, if there is a usable one.
    fn resume_payload(&mut self) -> Option<Vec<u8>>;
    /// Told that the payload [`Checkpoints::resume_payload`] gave could not be read back.
    fn refuse(&mut self, why: &str);
}

impl dyn Checkpoints + '_ {
    /// The saved state, if there is a usable one; one that does not decode is refused.
    pub fn resume<T: DeserializeOwned>(&mut self) -> Option<T> {
        let payload = self.resume_payload()?;
        match bincode::deserialize(&payload) {
            Ok(value) => Some(value),
            Err(e) => {
                self.refuse(&format!("checkpoint payload: {e}"));
                None
            }
        }
    }

    /// Keeps `state`, the stage's whole state at `step`.
    pub fn save<T: Serialize>(&mut self, step: u64, state: &T) -> Result<()> {
        let payload = bincode::serialize(state).map_err(|e| Error::Store(format!("checkpoint: {e}")))?;
        self.save_payload(step, payload)
    }
}

/// Checkpoints that are never due and never kept (runs without a store, tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct Never;

impl Checkpoints for Never {
    fn due(&self, _: u64) -> bool {
        false
    }
    fn save_payload(&mut self, _: u64, _: Vec<u8>) -> Result<()> {
        Ok(())
    }
    fn resume_payload(&mut self) -> Option<Vec<u8>> {
        None
    }
    fn refuse(&mut self, _: &str) {}
}

/// Checkpoints kept in memory, due every `every` steps: for tests of resumption.
#[derive(Debug, Clone, Default)]
pub struct InMemory {
    /// A checkpoint every this many steps.
    pub every: u64,
    /// The last one kept: (step, payload).
    pub last: Option<(u64, Vec<u8>)>,
    /// The step of the checkpoint that was resumed from, if one was.
    pub resumed_at: Option<u64>,
}

impl Checkpoints for InMemory {
    fn due(&self, step: u64) -> bool {
        self.every > 0 && step >= self.last.as_ref().map_or(0, |l| l.0) + self.every
    }
    fn save_payload(&mut self, step: u64, payload: Vec<u8>) -> Result<()> {
        self.last = Some((step, payload));
        Ok(())
    }
    fn resume_payload(&mut self) -> Option<Vec<u8>> {
        let (step, payload) = self.last.clone()?;
        self.resumed_at = Some(step);
        Some(payload)
    }
    fn refuse(&mut self, _: &str) {
        self.resumed_at = None;
    }
}
