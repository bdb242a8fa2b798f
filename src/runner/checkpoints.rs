//! The runner's checkpoints: files under the store's `tmp/`, so that a killed run continues
//! where it stopped and gives the same bytes as an uninterrupted one. Stages see them only
//! through [`crate::checkpoint::Checkpoints`].
//!
//! Every [`Policy::every_steps`] steps, and at least every [`Policy::every_wall`] of wall
//! time, a stage hands its whole state to the checkpointer, which writes it crash-safely to
//! `ROOT/tmp/<recipe key>.ckpt`. Rerunning the same command finds the file through the same
//! recipe key and the stage gets the value back; once the object is stored the runner removes
//! the file. Because the value is the whole state, when a checkpoint is taken never changes
//! the result.
//!
//! File: the line `vspec/checkpoint/v1`, one JSON header line ([`Header`]: recipe key, stage,
//! vspec version, step, payload length and SHA-256), then the payload (bincode). Checkpoints are
//! internal blobs: never hashed into an id, and only read back by the same vspec version.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::checkpoint::Checkpoints;
use crate::digest::sha256_hex;
use crate::files::write_atomically;
use crate::{Error, Result};

/// The first line of a checkpoint file.
pub const MAGIC: &str = "vspec/checkpoint/v1";

/// Environment variable: set to `after-checkpoint:K`, the process aborts right after its K-th
/// checkpoint is written. For tests of resumption only.
pub const TEST_ABORT_ENV: &str = crate::store::TEST_ABORT_ENV;

/// Someone told about a resumption or a checkpoint that could not be used.
pub type Notice = Arc<dyn Fn(&str) + Send + Sync>;

/// When checkpoints are written, and whether an existing one is used.
#[derive(Clone)]
pub struct Policy {
    /// A checkpoint every this many simulated steps (0: only by wall time). Default 20,000.
    pub every_steps: u64,
    /// … and at least this often in wall time. Default 60 s.
    pub every_wall: Duration,
    /// Ignore (and replace) an existing checkpoint. Default false.
    pub fresh: bool,
    /// Told when a run resumes, or why a checkpoint was not used. Default: nobody.
    pub notice: Option<Notice>,
}

impl Default for Policy {
    fn default() -> Self {
        Self { every_steps: 20_000, every_wall: Duration::from_secs(60), fresh: false, notice: None }
    }
}

impl std::fmt::Debug for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Policy")
            .field("every_steps", &self.every_steps)
            .field("every_wall", &self.every_wall)
            .field("fresh", &self.fresh)
            .finish_non_exhaustive()
    }
}

/// The header line of a checkpoint file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// The recipe key of the run.
    pub key: String,
    /// The stage (`pack`, `cure`, `load`).
    pub stage: String,
    /// The vspec version that wrote it (only the same one reads it back).
    pub version: String,
    /// The stage's step count when it was written.
    pub step: u64,
    /// Payload bytes.
    pub len: u64,
    /// SHA-256 of the payload, hex.
    pub sha256: String,
}

/// Reads the header of the checkpoint at `path` (a bounded read: the header is one short line).
pub fn header(path: &Path) -> Result<Header> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::new(file.take(4096));
    read_header(&mut r, path)
}

fn read_header(r: &mut impl BufRead, path: &Path) -> Result<Header> {
    let bad = |m: String| Error::File { path: path.to_path_buf(), line: 0, message: m };
    let mut line = String::new();
    r.read_line(&mut line).map_err(|e| Error::io(path, e))?;
    if line.trim_end() != MAGIC {
        return Err(bad(format!("not a checkpoint (expected the line {MAGIC})")));
    }
    line.clear();
    r.read_line(&mut line).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(line.trim_end()).map_err(|e| bad(format!("checkpoint header: {e}")))
}

/// Writes and reads one run's checkpoint.
pub struct Checkpointer {
    path: PathBuf,
    key: String,
    stage: &'static str,
    policy: Policy,
    last_step: u64,
    last_wall: Instant,
    saves: u64,
    resumed_at: Option<u64>,
}

impl std::fmt::Debug for Checkpointer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checkpointer").field("path", &self.path).field("stage", &self.stage).finish()
    }
}

impl Checkpointer {
    /// The checkpointer of the run `key` of `stage`, writing to `path`.
    pub fn new(path: PathBuf, key: &str, stage: &'static str, policy: Policy) -> Self {
        Self {
            path,
            key: key.to_string(),
            stage,
            policy,
            last_step: 0,
            last_wall: Instant::now(),
            saves: 0,
            resumed_at: None,
        }
    }

    /// The step the run resumed at, if it did.
    pub fn resumed_at(&self) -> Option<u64> {
        self.resumed_at
    }

    fn tell(&self, what: &str) {
        if let Some(n) = &self.policy.notice {
            n(what);
        }
    }

    fn read(&self, path: &Path) -> Result<(Header, Vec<u8>)> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut r = BufReader::new(file);
        let h = read_header(&mut r, path)?;
        let bad = |m: String| Error::File { path: path.to_path_buf(), line: 0, message: m };
        if h.key != self.key || h.stage != self.stage {
            return Err(bad(format!("checkpoint of {} {}, not of this run", h.stage, h.key)));
        }
        if h.version != env!("CARGO_PKG_VERSION") {
            return Err(bad(format!(
                "written by vspec {}, this is {}",
                h.version,
                env!("CARGO_PKG_VERSION")
            )));
        }
        let mut payload = Vec::new();
        r.take(h.len + 1).read_to_end(&mut payload).map_err(|e| Error::io(path, e))?;
        if payload.len() as u64 != h.len || sha256_hex(&payload) != h.sha256 {
            return Err(bad("checkpoint payload is torn or corrupt (length or SHA-256 differ)".into()));
        }
        Ok((h, payload))
    }

    /// The run's object is stored: its checkpoint is no longer needed.
    pub fn finish(&self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Checkpoints for Checkpointer {
    /// True when a checkpoint is due at `step`: `every_steps` since the last one, or
    /// `every_wall` of wall time.
    fn due(&self, step: u64) -> bool {
        (self.policy.every_steps > 0 && step >= self.last_step + self.policy.every_steps)
            || self.last_wall.elapsed() >= self.policy.every_wall
    }

    /// Writes `payload` (the stage's whole state at `step`) crash-safely.
    fn save_payload(&mut self, step: u64, payload: Vec<u8>) -> Result<()> {
        let path = self.path.clone();
        let h = Header {
            key: self.key.clone(),
            stage: self.stage.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            step,
            len: payload.len() as u64,
            sha256: sha256_hex(&payload),
        };
        let head = serde_json::to_string(&h).map_err(|e| Error::Store(e.to_string()))?;
        write_atomically(&path, |f| {
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{MAGIC}\n{head}")
                .and_then(|()| w.write_all(&payload))
                .and_then(|()| w.flush())
                .map_err(|e| Error::io(&path, e))
        })?;
        self.last_step = step;
        self.last_wall = Instant::now();
        self.saves += 1;
        if let Ok(v) = std::env::var(TEST_ABORT_ENV)
            && v.strip_prefix("after-checkpoint:").and_then(|k| k.parse::<u64>().ok()) == Some(self.saves)
        {
            std::process::abort();
        }
        Ok(())
    }

    /// The saved payload, if a usable checkpoint of this run exists (and `fresh` is off). A
    /// file that cannot be used (another version, torn, corrupt) is reported and ignored.
    fn resume_payload(&mut self) -> Option<Vec<u8>> {
        let path = self.path.clone();
        if self.policy.fresh || !path.exists() {
            return None;
        }
        match self.read(&path) {
            Ok((h, value)) => {
                self.tell(&format!(
                    "resuming {} from its checkpoint at step {} ({})",
                    self.stage,
                    h.step,
                    path.display()
                ));
                self.resumed_at = Some(h.step);
                self.last_step = h.step;
                Some(value)
            }
            Err(e) => {
                self.tell(&format!("not resuming: {e}; starting afresh"));
                None
            }
        }
    }

    fn refuse(&mut self, why: &str) {
        (self.resumed_at, self.last_step) = (None, 0);
        self.tell(&format!("not resuming: {why}; starting afresh"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resumes through the trait, as a stage does.
    fn resume(c: &mut Checkpointer) -> Option<Vec<f64>> {
        (c as &mut dyn Checkpoints).resume()
    }

    #[test]
    fn a_checkpoint_round_trips_and_a_corrupt_or_foreign_one_is_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("k.ckpt");
        let told = Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
        let t = told.clone();
        let policy = Policy {
            every_steps: 10,
            notice: Some(Arc::new(move |s| t.lock().unwrap().push(s.into()))),
            ..Default::default()
        };
        let mut c = Checkpointer::new(path.clone(), "ab", "cure", policy.clone());
        assert!(resume(&mut c).is_none());
        assert!(!c.due(9) && c.due(10));
        let state = vec![1.0, f64::NAN, -0.0, 1e-300];
        (&mut c as &mut dyn Checkpoints).save(10, &state).unwrap();
        assert_eq!(header(&path).unwrap().step, 10);
        let mut again = Checkpointer::new(path.clone(), "ab", "cure", policy.clone());
        let back: Vec<f64> = resume(&mut again).unwrap();
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            state.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(again.resumed_at(), Some(10));
        assert!(!again.due(19) && again.due(20));
        // Another run's key, a flipped payload byte, or --fresh: not used.
        assert!(resume(&mut Checkpointer::new(path.clone(), "cd", "cure", policy.clone())).is_none());
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(resume(&mut Checkpointer::new(path.clone(), "ab", "cure", policy.clone())).is_none());
        let fresh = Policy { fresh: true, ..policy };
        (&mut c as &mut dyn Checkpoints).save(20, &state).unwrap();
        assert!(resume(&mut Checkpointer::new(path.clone(), "ab", "cure", fresh)).is_none());
        let told = told.lock().unwrap();
        assert!(told[0].contains("resuming cure from its checkpoint at step 10"), "{told:?}");
        assert!(told.iter().any(|s| s.contains("torn or corrupt")), "{told:?}");
        c.finish();
        assert!(!path.exists());
        // By wall time alone (every_steps 0): due once the interval has passed, whatever the step.
        let by_time = Policy { every_steps: 0, every_wall: Duration::ZERO, ..Default::default() };
        assert!(Checkpointer::new(path.clone(), "ab", "cure", by_time).due(1));
        let by_steps_only =
            Policy { every_steps: 0, every_wall: Duration::from_secs(3600), ..Default::default() };
        assert!(!Checkpointer::new(path.clone(), "ab", "cure", by_steps_only).due(1_000_000));
    }
}
