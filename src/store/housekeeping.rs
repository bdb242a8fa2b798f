//! The store's housekeeping: `verify` recomputes every id from its files, `gc` removes orphan
//! files and stale checkpoints.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rusqlite::TransactionBehavior;
use serde::Serialize;

use super::*;
use crate::{Error, Result};

/// What [`Store::verify`] found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct VerifyReport {
    /// Objects whose files hash to their ids.
    pub ok: Vec<String>,
    /// Objects whose recomputed id differs: (id, recomputed or the read error).
    pub mismatch: Vec<Mismatch>,
    /// Table files named in the catalog but absent: (id, file).
    pub missing: Vec<Missing>,
    /// Files under objects/ that no catalog row names (harmless leftovers of interrupted writes).
    pub orphan: Vec<String>,
}

/// An object whose content does not give its id.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mismatch {
    /// The catalog's id.
    pub id: String,
    /// What the files give instead (an id, or why they could not be read).
    pub found: String,
}

/// A table file the catalog names but the disk lacks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Missing {
    /// The object.
    pub id: String,
    /// The file, relative to the root.
    pub file: String,
}

impl VerifyReport {
    /// True if nothing is wrong (orphans included).
    pub fn is_clean(&self) -> bool {
        self.mismatch.is_empty() && self.missing.is_empty() && self.orphan.is_empty()
    }
}

impl Store {
    /// Recomputes every object's id from its files and looks for missing and orphan files.
    pub fn verify(&self) -> Result<VerifyReport> {
        let mut report = VerifyReport::default();
        let mut known = BTreeSet::new();
        for rec in self.list(None)? {
            let mut tables = Vec::new();
            let (mut problem, mut changed) = (None, None::<String>);
            for t in &rec.tables {
                known.insert(t.file.clone());
                if t.file != table_file(&rec.id, &t.name) {
                    problem =
                        Some(format!("table {} is in {}, a file named for another object", t.name, t.file));
                    continue;
                }
                let path = self.root.join(&t.file);
                if !path.exists() {
                    report.missing.push(Missing { id: rec.id.clone(), file: t.file.clone() });
                    problem = Some(String::new());
                    continue;
                }
                if let Some(want) = &t.sha256 {
                    match file_sha256(&path) {
                        Ok(have) if &have == want => {}
                        Ok(have) => {
                            changed = Some(format!(
                                "{}: bytes changed (SHA-256 {}…, stored {}…)",
                                t.file,
                                &have[..12],
                                &want[..want.len().min(12)]
                            ));
                        }
                        Err(e) => {
                            problem = Some(e.to_string());
                            continue;
                        }
                    }
                }
                match read_table(&path) {
                    Ok(buf) => tables.push((t.name.clone(), buf)),
                    Err(e) => problem = Some(changed.clone().unwrap_or_else(|| e.to_string())),
                }
            }
            match problem {
                Some(p) if p.is_empty() => {} // reported as missing
                Some(p) => report.mismatch.push(Mismatch { id: rec.id.clone(), found: p }),
                None => {
                    // The content's id, or — when the content still gives the id but the bytes
                    // changed (padding, statistics, metadata) — what changed.
                    let found = recompute_id(&rec.layout, &tables);
                    match (found == rec.id, changed) {
                        (true, None) => report.ok.push(rec.id),
                        (true, Some(c)) => report.mismatch.push(Mismatch { id: rec.id, found: c }),
                        (false, _) => report.mismatch.push(Mismatch { id: rec.id, found }),
                    }
                }
            }
        }
        report.orphan = orphans(&self.root, &known)?.into_iter().map(|(rel, _)| rel).collect();
        report.orphan.sort();
        Ok(report)
    }
}

/// What [`Store::gc`] removed (or, with `dry_run`, would remove).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GcReport {
    /// Orphan files under objects/ (no catalog row names them), relative to the root.
    pub orphans: Vec<String>,
    /// Stale checkpoints under tmp/: of runs whose result is stored, unreadable ones, and
    /// (with `all_checkpoints`) every one. Relative to the root.
    pub checkpoints: Vec<String>,
    /// Bytes freed.
    pub bytes: u64,
}

impl Store {
    /// Removes orphan files and stale checkpoints. Holds the catalog's write lock meanwhile, so
    /// no object is half-written under it. A checkpoint is stale when its run's object is
    /// stored, or when it is not a readable checkpoint and older than [`GC_GRACE`];
    /// `all_checkpoints` removes the resumable ones too.
    pub fn gc(
        &mut self,
        dry_run: bool,
        all_checkpoints: bool,
        readable: &dyn Fn(&Path) -> bool,
    ) -> Result<GcReport> {
        let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
        let known: BTreeSet<String> = {
            let mut stmt = tx.prepare("SELECT file FROM object_tables")?;
            stmt.query_map([], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?
        };
        let mut report = GcReport::default();
        let mut doomed = Vec::new();
        for (rel, f) in orphans(&self.root, &known)? {
            report.orphans.push(rel);
            doomed.push(f);
        }
        for f in files_under(&self.root, TMP)? {
            let name = f.file_name().unwrap_or_default().to_string_lossy().to_string();
            let key = name.strip_suffix(".ckpt").filter(|k| k.len() == 64);
            let old = std::fs::metadata(&f)
                .and_then(|m| m.modified())
                .map(|t| t.elapsed().unwrap_or_default() > GC_GRACE)
                .unwrap_or(true);
            let done = match key {
                Some(k) => {
                    tx.query_row("SELECT EXISTS (SELECT 1 FROM recipes WHERE key = ?1)", [k], |r| {
                        r.get::<_, bool>(0)
                    })?
                }
                None => false,
            };
            let readable = key.is_some() && readable(&f);
            if all_checkpoints || done || (!readable && old) {
                report.checkpoints.push(relative(&self.root, &f));
                doomed.push(f);
            }
        }
        for f in &doomed {
            report.bytes += std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
            if !dry_run {
                std::fs::remove_file(f).map_err(|e| Error::io(f, e))?;
            }
        }
        tx.commit()?;
        Ok(report)
    }
}

/// Every file below the folder `dir` of `root`, in walking order (entries sorted per folder).
pub(super) fn files_under(root: &Path, dir: &str) -> Result<Vec<PathBuf>> {
    let dir = root.join(dir);
    let mut files = Vec::new();
    walk(&dir, &mut files).map_err(|e| Error::io(&dir, e))?;
    Ok(files)
}

/// Files under `root`/objects that no catalog row (`known`, relative paths) names: (relative,
/// path), in walking order.
pub(super) fn orphans(root: &Path, known: &BTreeSet<String>) -> Result<Vec<(String, PathBuf)>> {
    Ok(files_under(root, "objects")?
        .into_iter()
        .map(|f| (relative(root, &f), f))
        .filter(|(rel, _)| !known.contains(rel))
        .collect())
}

/// SHA-256 of a file's bytes, hex.
pub(super) fn file_sha256(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(crate::digest::sha256_hex(&bytes))
}

/// The id the tables give, in the catalog's table order (by name).
pub(super) fn recompute_id(layout: &str, tables: &[(String, TableBuf)]) -> String {
    let cols: Vec<Vec<(&str, ColumnData<'_>)>> = tables
        .iter()
        .map(|(_, t)| t.columns.iter().map(|(n, c)| (n.as_str(), c.as_data())).collect())
        .collect();
    let refs: Vec<(&str, &[(&str, ColumnData<'_>)])> =
        tables.iter().zip(&cols).map(|((name, _), c)| (name.as_str(), c.as_slice())).collect();
    content_id(layout, &refs)
}

/// Every file below `dir`.
pub(super) fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<std::io::Result<_>>()?;
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out)?;
        } else {
            out.push(p);
        }
    }
    Ok(())
}
