//! Merging stores: the union of their objects by content id (docs/STORE.md, "Merging stores").
//! A cluster's tasks each write a shard store on local scratch, and the shards are merged into
//! the study's store (docs/cluster.md).
//!
//! Every incoming file is checked twice before its row is added: its bytes against the SHA-256
//! the source's catalog recorded, and the tables it holds against the object's content id. A
//! source's merge is one transaction on the destination, its files written (temporary, fsync,
//! rename) under the catalog's write lock before the rows that name them: a kill at any point
//! leaves the destination as it was, apart from orphan files that `verify` reports as harmless
//! and a rerun overwrites; an error (a full disk) takes the written files back.

use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};

use rusqlite::{OptionalExtension, TransactionBehavior, params};
use serde::Serialize;

use super::housekeeping::recompute_id;
use super::*;
use crate::files::{abort_point, temporary_for};
use crate::{Error, Result};

/// What merging one source store did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MergeReport {
    /// Objects added to the destination.
    pub merged: Vec<String>,
    /// Objects the destination had already (their recipes and lineage rows are added).
    pub already_present: Vec<String>,
    /// Recipe keys that map to one id in the source and another in the destination: not merged.
    pub conflicts: Vec<Conflict>,
    /// Objects not merged, and why (a file that does not verify, a parent not merged).
    pub refused: Vec<Refused>,
    /// Recipe rows added.
    pub recipes: usize,
    /// Bytes of the table files copied.
    pub bytes: u64,
}

/// A recipe key with two different results: by determinism this should never happen.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conflict {
    /// The recipe key.
    pub recipe_key: String,
    /// The object it gives in the source.
    pub src_id: String,
    /// The object it gives in the destination.
    pub dst_id: String,
}

/// An object the merge did not take.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Refused {
    /// The object's id.
    pub id: String,
    /// Why (one line).
    pub reason: String,
}

/// A table's catalog row: (name, file relative to the root, rows, sha256).
type TableRow = (String, String, i64, Option<String>);

/// An object's catalog row: (kind, layout, created_utc, summary, meta_json).
type ObjectRow = (String, String, String, String, String);

/// An object of the source, read from its catalog.
struct Incoming {
    id: String,
    row: ObjectRow,
    /// Its tables, by name.
    tables: Vec<TableRow>,
    /// (parent id, role).
    parents: Vec<(String, String)>,
}

impl Store {
    /// The objects `ids` and every object they were made from (their lineage's closure).
    pub fn with_ancestors(&self, ids: &[String]) -> Result<BTreeSet<String>> {
        let mut all = BTreeSet::new();
        let mut todo: Vec<String> = ids.to_vec();
        let mut stmt = self.conn.prepare("SELECT parent_id FROM lineage WHERE child_id = ?1")?;
        while let Some(id) = todo.pop() {
            if all.insert(id.clone()) {
                let parents: Vec<String> =
                    stmt.query_map([&id], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?;
                todo.extend(parents);
            }
        }
        Ok(all)
    }

    /// Adds the objects of `src` that this store lacks (of `only`, if given), with their
    /// recipes and lineage, verifying each file first. Returns what was merged, present,
    /// refused and in conflict; an error (a full disk, a broken catalog) leaves this store as
    /// it was.
    pub fn merge_from(&mut self, src: &Store, only: Option<&BTreeSet<String>>) -> Result<MergeReport> {
        let incoming = ordered(read_objects(src, only)?);
        let mut written: Vec<PathBuf> = Vec::new();
        let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
        let result = (|| -> Result<MergeReport> {
            let mut report = MergeReport::default();
            let mut refused: HashSet<String> = HashSet::new();
            let mut dirs: BTreeSet<PathBuf> = BTreeSet::new();
            let has = |id: &str| -> Result<bool> {
                Ok(tx.query_row("SELECT EXISTS (SELECT 1 FROM objects WHERE id = ?1)", [id], |r| r.get(0))?)
            };
            for obj in &incoming {
                if !has(&obj.id)? {
                    let mut missing_parent = None;
                    for (p, role) in &obj.parents {
                        if refused.contains(p) || !has(p)? {
                            missing_parent = Some((p, role));
                            break;
                        }
                    }
                    if let Some((p, role)) = missing_parent {
                        refused.insert(obj.id.clone());
                        let reason = format!("its parent ({role}) {} was not merged", short(p));
                        report.refused.push(Refused { id: obj.id.clone(), reason });
                        continue;
                    }
                    let copied = copy_object(src.root(), &self.root, obj, &mut written)?;
                    let shas = match copied {
                        Ok(c) => c,
                        Err(reason) => {
                            refused.insert(obj.id.clone());
                            report.refused.push(Refused { id: obj.id.clone(), reason });
                            continue;
                        }
                    };
                    dirs.insert(self.root.join("objects").join(&obj.id[..2]));
                    let (kind, layout, created, summary, meta) = &obj.row;
                    tx.execute(
                        "INSERT INTO objects (id, kind, layout, created_utc, summary, meta_json) \
                         VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                        params![obj.id, kind, layout, created, summary, meta],
                    )?;
                    for ((name, file, rows, _), (sha, bytes)) in obj.tables.iter().zip(shas) {
                        tx.execute(
                            "INSERT INTO object_tables (object_id, name, file, rows, sha256) \
                             VALUES (?1, ?2, ?3, ?4, ?5)",
                            params![obj.id, name, file, rows, sha],
                        )?;
                        report.bytes += bytes;
                    }
                    report.merged.push(obj.id.clone());
                    abort_point("merge-after-object");
                } else {
                    report.already_present.push(obj.id.clone());
                }
                // (A present object keeps the lineage rows whose parent this store has.)
                for (parent, role) in &obj.parents {
                    if !has(parent)? {
                        continue;
                    }
                    tx.execute(
                        "INSERT OR IGNORE INTO lineage (child_id, parent_id, role) VALUES (?1, ?2, ?3)",
                        params![obj.id, parent, role],
                    )?;
                }
            }
            // The renames are durable before the catalog names the files.
            for d in &dirs {
                if let Ok(f) = std::fs::File::open(d) {
                    f.sync_all().map_err(|e| Error::io(d, e))?;
                }
            }
            let taken: HashSet<&str> =
                report.merged.iter().chain(&report.already_present).map(String::as_str).collect();
            let mut stmt = src.conn.prepare(
                "SELECT key, object_id, stage, recipe_json, created_utc FROM recipes ORDER BY created_utc, key",
            )?;
            let recipes = stmt
                .query_map([], |r| {
                    Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?, r.get(2)?, r.get(3)?, r.get(4)?))
                })?
                .collect::<rusqlite::Result<Vec<ObjectRow>>>()?;
            for (key, object, stage, json, created) in recipes {
                if !taken.contains(object.as_str()) {
                    continue;
                }
                let dst: Option<String> = tx
                    .query_row("SELECT object_id FROM recipes WHERE key = ?1", [&key], |r| r.get(0))
                    .optional()?;
                match dst {
                    Some(d) if d == object => {}
                    Some(d) => report.conflicts.push(Conflict { recipe_key: key, src_id: object, dst_id: d }),
                    None => {
                        tx.execute(
                            "INSERT INTO recipes (key, object_id, stage, recipe_json, created_utc) \
                             VALUES (?1, ?2, ?3, ?4, ?5)",
                            params![key, object, stage, json, created],
                        )?;
                        report.recipes += 1;
                    }
                }
            }
            abort_point("merge-before-commit");
            Ok(report)
        })();
        result.and_then(|r| tx.commit().map(|()| r).map_err(Error::from)).map_err(|e| {
            // No row names the new files: take them back.
            for f in &written {
                let _ = std::fs::remove_file(temporary_for(f));
                let _ = std::fs::remove_file(f);
            }
            e.on_merge(src.root())
        })
    }
}

fn short(id: &str) -> &str {
    &id[..id.len().min(12)]
}

/// The objects of `src` (those in `only`, if given) with their tables and parents, oldest
/// first. A selection reads its own rows only (a task copying its inputs out of a big store).
fn read_objects(src: &Store, only: Option<&BTreeSet<String>>) -> Result<Vec<Incoming>> {
    let ids: Vec<String> = match only {
        Some(o) => o.iter().cloned().collect(),
        None => {
            let mut stmt = src.conn.prepare("SELECT id FROM objects")?;
            stmt.query_map([], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?
        }
    };
    let mut row = src
        .conn
        .prepare("SELECT kind, layout, created_utc, summary, meta_json FROM objects WHERE id = ?1")?;
    let mut tables = src
        .conn
        .prepare("SELECT name, file, rows, sha256 FROM object_tables WHERE object_id = ?1 ORDER BY name")?;
    let mut parents = src
        .conn
        .prepare("SELECT parent_id, role FROM lineage WHERE child_id = ?1 ORDER BY role, parent_id")?;
    let mut out = Vec::with_capacity(ids.len());
    for id in ids {
        let Some(r) = row
            .query_row([&id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)))
            .optional()?
        else {
            continue;
        };
        out.push(Incoming {
            tables: tables
                .query_map([&id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                .collect::<rusqlite::Result<_>>()?,
            parents: parents
                .query_map([&id], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<rusqlite::Result<_>>()?,
            id,
            row: r,
        });
    }
    out.sort_by(|a, b| (&a.row.2, &a.id).cmp(&(&b.row.2, &b.id)));
    Ok(out)
}

/// `objects` with every parent before its children (else in their order).
fn ordered(objects: Vec<Incoming>) -> Vec<Incoming> {
    let ids: HashSet<String> = objects.iter().map(|o| o.id.clone()).collect();
    let mut placed: HashSet<String> = HashSet::new();
    let mut rest = objects;
    let mut out = Vec::with_capacity(rest.len());
    while !rest.is_empty() {
        let before = out.len();
        let (ready, wait): (Vec<Incoming>, Vec<Incoming>) = rest.into_iter().partition(|o| {
            o.parents.iter().all(|(p, _)| placed.contains(p) || !ids.contains(p) || *p == o.id)
        });
        for o in ready {
            placed.insert(o.id.clone());
            out.push(o);
        }
        rest = wait;
        if out.len() == before {
            // A cycle (a broken catalog): keep the rest in order; their rows check themselves.
            out.append(&mut rest);
        }
    }
    out
}

/// Copies `obj`'s table files from `src` to `dst`, checking each file's bytes against its
/// recorded SHA-256 and the tables against the object's id. `Ok(Err(reason))`: the object does
/// not verify (nothing of it is left in `dst`); `Err`: writing failed. Every file written is
/// pushed to `written`. Returns each table's (sha256, bytes).
fn copy_object(
    src: &Path,
    dst: &Path,
    obj: &Incoming,
    written: &mut Vec<PathBuf>,
) -> Result<std::result::Result<Vec<(String, u64)>, String>> {
    if obj.tables.is_empty() {
        return Ok(Err("the source's catalog lists no table files for it".into()));
    }
    let dir = dst.join("objects").join(&obj.id[..2.min(obj.id.len())]);
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut temps = Vec::new();
    let mut tables = Vec::new();
    let mut shas = Vec::new();
    let outcome = (|| -> Result<std::result::Result<(), String>> {
        for (name, file, _, want) in &obj.tables {
            if *file != table_file(&obj.id, name) {
                return Ok(Err(format!("table {name} is in {file}, a file named for another object")));
            }
            let from = src.join(file);
            let bytes = match std::fs::read(&from) {
                Ok(b) => b,
                Err(e) => return Ok(Err(format!("{}: {e}", from.display()))),
            };
            let have = crate::digest::sha256_hex(&bytes);
            if let Some(want) = want.as_ref().filter(|w| **w != have) {
                return Ok(Err(format!(
                    "{file}: bytes changed (SHA-256 {}…, recorded {}…)",
                    &have[..12],
                    short(want)
                )));
            }
            let to = dst.join(file);
            let tmp = temporary_for(&to);
            written.push(to.clone());
            temps.push((tmp.clone(), to));
            write_synced(&tmp, &bytes)?;
            match read_table(&tmp) {
                Ok(t) => tables.push((name.clone(), t)),
                Err(e) => return Ok(Err(format!("{file}: {e}"))),
            }
            shas.push((have, bytes.len() as u64));
        }
        let found = recompute_id(&obj.row.1, &tables);
        if found != obj.id {
            return Ok(Err(format!("its tables give the id {}…, not its own", short(&found))));
        }
        Ok(Ok(()))
    })()?;
    if let Err(reason) = outcome {
        for (tmp, _) in &temps {
            let _ = std::fs::remove_file(tmp);
        }
        return Ok(Err(reason));
    }
    for (tmp, to) in &temps {
        std::fs::rename(tmp, to).map_err(|e| Error::io(to, e))?;
    }
    Ok(Ok(shas))
}

/// Writes `bytes` to `path` and syncs it.
fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(bytes).map_err(|e| Error::io(path, e))?;
    f.sync_all().map_err(|e| Error::io(path, e))
}
