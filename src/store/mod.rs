//! The content-addressed store: a SQLite catalog plus one Parquet file per object table.
//!
//! ```text
//! ROOT/catalog.sqlite                   objects, recipes, lineage (migrations/, applied on open)
//! ROOT/objects/ab/<id>.<table>.parquet  an object's tables, named by its content id
//! ```
//!
//! A write is: canonical bytes → id → Parquet to a temporary file beside its destination →
//! fsync → rename → fsync of the directory → one SQLite transaction inserting all rows. A crash
//! at any point leaves either nothing or a whole object; an orphan file without a row is harmless
//! and [`Store::verify`] reports it.

pub mod canonical;
mod housekeeping;
mod merge;
pub mod parquet;

use housekeeping::file_sha256;
pub use housekeeping::{GcReport, Mismatch, Missing, VerifyReport};
pub use merge::{Conflict, MergeReport, Refused};

use std::path::{Path, PathBuf};

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};
use serde::Serialize;
use serde_json::Value;

use self::canonical::{Recipe, content_id};
use self::parquet::{ColumnBuf, ColumnData, TableBuf, read_table, write_table};
use crate::files::abort_point;
use crate::{Error, Result};

/// The catalog's migrations, in order: (name, SQL). Never edit a landed one; add the next.
const MIGRATIONS: [(&str, &str); 3] = [
    ("01-init", include_str!("../../migrations/01-init/up.sql")),
    ("02-file-hash", include_str!("../../migrations/02-file-hash/up.sql")),
    ("03-views", include_str!("../../migrations/03-views/up.sql")),
];

/// The file name of the catalog inside the store root.
pub const CATALOG: &str = "catalog.sqlite";

/// The folder, inside the root, of checkpoints (`<recipe key>.ckpt`) and other scratch files.
pub const TMP: &str = "tmp";

/// How long a writer waits for another one's lock on the catalog before it gives up.
pub const BUSY_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(120);

/// A checkpoint's temporary file younger than this may belong to a running writer, so
/// [`Store::gc`] leaves it.
pub const GC_GRACE: std::time::Duration = std::time::Duration::from_secs(3600);

/// The default store root, relative to the working directory.
pub const DEFAULT_ROOT: &str = "specimens";

/// Environment variable of the crash tests' abort points (see [`crate::files::abort_point`]).
pub use crate::files::TEST_ABORT_ENV;

/// An object a stage produced, ready to be stored.
#[derive(Debug, Clone)]
pub struct NewObject {
    /// `aggregate`, `specimen`, `case` or `result`.
    pub kind: &'static str,
    /// The canonical layout tag, e.g. `vspec/aggregate/v1`.
    pub layout: &'static str,
    /// Its tables: (name, columns in layout order).
    pub tables: Vec<(&'static str, Vec<(&'static str, ColumnBuf)>)>,
    /// One line for listings.
    pub summary: String,
    /// The stage's report (kept in the catalog, not hashed).
    pub meta: Value,
}

impl NewObject {
    /// The content id of the object's tables.
    pub fn id(&self) -> String {
        let cols: Vec<Vec<(&str, ColumnData<'_>)>> =
            self.tables.iter().map(|(_, c)| c.iter().map(|(n, b)| (*n, b.as_data())).collect()).collect();
        let tables: Vec<(&str, &[(&str, ColumnData<'_>)])> =
            self.tables.iter().zip(&cols).map(|((name, _), c)| (*name, c.as_slice())).collect();
        content_id(self.layout, &tables)
    }
}

/// A catalog row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectRecord {
    /// Content id.
    pub id: String,
    /// Kind.
    pub kind: String,
    /// Canonical layout tag.
    pub layout: String,
    /// When it was first stored, UTC.
    pub created_utc: String,
    /// One line.
    pub summary: String,
    /// The stage's report.
    pub meta: Value,
    /// Tables: (name, file relative to the root, rows).
    pub tables: Vec<TableFile>,
    /// Recipes that give this object.
    pub recipes: Vec<RecipeRecord>,
    /// Parents: (role, id).
    pub parents: Vec<Parent>,
}

/// A table file of an object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableFile {
    /// Table name.
    pub name: String,
    /// Path relative to the store root.
    pub file: String,
    /// Number of rows.
    pub rows: u64,
    /// SHA-256 of the file's bytes (absent for files stored before migration 02).
    pub sha256: Option<String>,
}

/// A recipe that maps to an object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecipeRecord {
    /// Recipe key.
    pub key: String,
    /// The recipe's inputs.
    pub recipe: Value,
}

/// A parent of an object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Parent {
    /// What the parent is to the child (e.g. `source`).
    pub role: String,
    /// The parent's id.
    pub id: String,
}

/// An open store.
#[derive(Debug)]
pub struct Store {
    root: PathBuf,
    conn: Connection,
}

impl Store {
    /// Opens the store at `root`, creating it if needed, and applies pending migrations.
    pub fn open(root: &Path) -> Result<Self> {
        std::fs::create_dir_all(root.join("objects")).map_err(|e| Error::io(root, e))?;
        Self::connect(root)
    }

    /// Opens an existing store; an error if `root` holds no catalog.
    pub fn open_existing(root: &Path) -> Result<Self> {
        if !root.join(CATALOG).is_file() {
            return Err(Error::Store(format!("{}: no {CATALOG} here (nothing stored yet)", root.display())));
        }
        Self::connect(root)
    }

    fn connect(root: &Path) -> Result<Self> {
        let mut conn = Connection::open(root.join(CATALOG))?;
        // Several processes may write one store: wait for each other's locks (WAL lets readers
        // go on while one writes).
        conn.busy_timeout(BUSY_TIMEOUT)?;
        wal_mode(&conn)?;
        conn.execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")?;
        // Migrations under the write lock, so that two processes opening a new store at once
        // do not both apply them.
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
        let version: i64 = tx.query_row("PRAGMA user_version", [], |r| r.get(0))?;
        if version > MIGRATIONS.len() as i64 {
            return Err(Error::Store(format!(
                "{}: the catalog is at schema version {version}, newer than this vspec knows ({}); use a newer vspec",
                root.display(),
                MIGRATIONS.len()
            )));
        }
        for (i, (_, sql)) in MIGRATIONS.iter().enumerate().skip(version.max(0) as usize) {
            tx.execute_batch(sql)?;
            tx.pragma_update(None, "user_version", (i + 1) as i64)?;
        }
        tx.commit()?;
        Ok(Self { root: root.to_path_buf(), conn })
    }

    /// Where the checkpoint of the run with recipe key `key` lives: `ROOT/tmp/<key>.ckpt`.
    /// Only a hexadecimal key becomes a path.
    pub fn checkpoint_path(&self, key: &str) -> Result<PathBuf> {
        if key.is_empty() || key.len() > 64 || !key.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(Error::invalid("recipe key", key, "a hexadecimal SHA-256"));
        }
        let dir = self.root.join(TMP);
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(dir.join(format!("{key}.ckpt")))
    }

    /// The store's root directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The object a recipe key maps to, if the work was done already.
    pub fn recipe_object(&self, key: &str) -> Result<Option<String>> {
        Ok(self
            .conn
            .query_row("SELECT object_id FROM recipes WHERE key = ?1", [key], |r| r.get(0))
            .optional()?)
    }

    /// Stores `object` made by `recipe` from `parents` ((role, id)); returns its id. If an
    /// object with the same content exists, only the recipe and lineage rows are added.
    pub fn put(&mut self, object: &NewObject, recipe: &Recipe, parents: &[(&str, &str)]) -> Result<String> {
        let id = object.id();
        // The whole write holds the catalog's write lock: concurrent writers queue here, and
        // `gc` (which takes the same lock) never sees a file that is about to get its row.
        let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
        let exists: bool =
            tx.query_row("SELECT EXISTS (SELECT 1 FROM objects WHERE id = ?1)", [&id], |r| r.get(0))?;
        let mut files = Vec::new();
        let written = (|| -> Result<()> {
            if exists {
                return Ok(());
            }
            abort_point("before-files");
            let dir = self.root.join("objects").join(&id[..2]);
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            for (name, columns) in &object.tables {
                let rel = table_file(&id, name);
                let cols: Vec<parquet::Column<'_>> =
                    columns.iter().map(|(n, b)| parquet::Column { name: n, data: b.as_data() }).collect();
                let rows = cols.first().map_or(0, |c| c.data.len());
                files.push((*name, rel.clone(), rows, String::new()));
                let path = self.root.join(&rel);
                write_table(&path, &cols, &[("vspec.layout", object.layout), ("vspec.id", &id)])?;
                if let Some(f) = files.last_mut() {
                    f.3 = file_sha256(&path)?;
                }
                abort_point("after-first-file");
            }
            // The renames must be durable before the catalog names the files.
            if let Ok(d) = std::fs::File::open(&dir) {
                d.sync_all().map_err(|e| Error::io(&dir, e))?;
            }
            abort_point("after-rename");
            tx.execute(
                "INSERT INTO objects (id, kind, layout, created_utc, summary, meta_json) \
                 VALUES (?1, ?2, ?3, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), ?4, ?5)",
                params![id, object.kind, object.layout, object.summary, object.meta.to_string()],
            )?;
            for (name, file, rows, sha) in &files {
                tx.execute(
                    "INSERT INTO object_tables (object_id, name, file, rows, sha256) VALUES (?1, ?2, ?3, ?4, ?5)",
                    params![id, name, file, *rows as i64, sha],
                )?;
            }
            Ok(())
        })()
        .and_then(|()| {
            tx.execute(
                "INSERT OR IGNORE INTO recipes (key, object_id, stage, recipe_json, created_utc) \
                 VALUES (?1, ?2, ?3, ?4, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))",
                params![recipe.key(), id, recipe.stage, recipe.to_json().to_string()],
            )?;
            for (role, parent) in parents {
                tx.execute(
                    "INSERT OR IGNORE INTO lineage (child_id, parent_id, role) VALUES (?1, ?2, ?3)",
                    params![id, parent, role],
                )?;
            }
            abort_point("before-commit");
            Ok(tx.commit()?)
        });
        if let Err(e) = written {
            // Nothing names the new files: take them back, so the store is as it was.
            for (_, rel, _, _) in &files {
                let path = self.root.join(rel);
                let _ = std::fs::remove_file(crate::files::temporary_for(&path));
                let _ = std::fs::remove_file(path);
            }
            return Err(e.on_write(&id));
        }
        Ok(id)
    }

    /// The full id of the one object whose id starts with `prefix`.
    pub fn resolve(&self, prefix: &str) -> Result<String> {
        let p = prefix.to_ascii_lowercase();
        if p.is_empty() || p.len() > 64 || !p.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(Error::invalid("id", prefix, "a hexadecimal id or unique id prefix"));
        }
        let mut stmt = self.conn.prepare("SELECT id FROM objects WHERE substr(id, 1, ?2) = ?1 LIMIT 2")?;
        let ids: Vec<String> =
            stmt.query_map(params![p, p.len() as i64], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?;
        match ids.len() {
            0 => Err(Error::NotFound(prefix.to_string())),
            1 => Ok(ids.into_iter().next().unwrap_or_default()),
            _ => {
                let count: i64 = self.conn.query_row(
                    "SELECT COUNT(*) FROM objects WHERE substr(id, 1, ?2) = ?1",
                    params![p, p.len() as i64],
                    |r| r.get(0),
                )?;
                Err(Error::Ambiguous { prefix: prefix.to_string(), count: count as usize })
            }
        }
    }

    /// The catalog row of `id` (a full id), with its tables, recipes and parents.
    pub fn object(&self, id: &str) -> Result<ObjectRecord> {
        let (kind, layout, created_utc, summary, meta): (String, String, String, String, String) = self
            .conn
            .query_row(
                "SELECT kind, layout, created_utc, summary, meta_json FROM objects WHERE id = ?1",
                [id],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
            )
            .optional()?
            .ok_or_else(|| Error::NotFound(id.to_string()))?;
        let meta = serde_json::from_str(&meta).map_err(|e| Error::Store(format!("{id}: meta_json: {e}")))?;
        let mut stmt = self.conn.prepare(
            "SELECT name, file, rows, sha256 FROM object_tables WHERE object_id = ?1 ORDER BY name",
        )?;
        let tables = stmt
            .query_map([id], |r| {
                Ok(TableFile {
                    name: r.get(0)?,
                    file: r.get(1)?,
                    rows: r.get::<_, i64>(2)? as u64,
                    sha256: r.get(3)?,
                })
            })?
            .collect::<rusqlite::Result<_>>()?;
        let mut stmt = self
            .conn
            .prepare("SELECT key, recipe_json FROM recipes WHERE object_id = ?1 ORDER BY created_utc, key")?;
        let recipes = stmt
            .query_map([id], |r| Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?)))?
            .collect::<rusqlite::Result<Vec<_>>>()?
            .into_iter()
            .map(|(key, json)| RecipeRecord {
                key,
                recipe: serde_json::from_str(&json).unwrap_or(Value::Null),
            })
            .collect();
        let mut stmt = self
            .conn
            .prepare("SELECT role, parent_id FROM lineage WHERE child_id = ?1 ORDER BY role, parent_id")?;
        let parents = stmt
            .query_map([id], |r| Ok(Parent { role: r.get(0)?, id: r.get(1)? }))?
            .collect::<rusqlite::Result<_>>()?;
        Ok(ObjectRecord {
            id: id.to_string(),
            kind,
            layout,
            created_utc,
            summary,
            meta,
            tables,
            recipes,
            parents,
        })
    }

    /// All objects, optionally of one kind, oldest first.
    pub fn list(&self, kind: Option<&str>) -> Result<Vec<ObjectRecord>> {
        let mut stmt = self
            .conn
            .prepare("SELECT id FROM objects WHERE ?1 IS NULL OR kind = ?1 ORDER BY created_utc, id")?;
        let ids: Vec<String> = stmt.query_map([kind], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?;
        ids.iter().map(|id| self.object(id)).collect()
    }

    /// Reads the table `name` of object `id`.
    pub fn read(&self, id: &str, name: &str) -> Result<TableBuf> {
        let rec = self.object(id)?;
        let t = rec
            .tables
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| Error::Store(format!("{id}: no table {name}")))?;
        read_table(&self.root.join(&t.file))
    }
}

/// The file of table `name` of object `id`, relative to the root.
/// Puts the catalog in WAL mode, waiting up to [`BUSY_TIMEOUT`] for other openers. Switching
/// the journal mode needs the database to itself, and SQLite answers `SQLITE_BUSY` at once
/// instead of calling the busy handler, so several processes opening a new store together
/// would fail ("database is locked"); they retry here until one has switched it.
fn wal_mode(conn: &Connection) -> Result<()> {
    let start = std::time::Instant::now();
    let mut pause = std::time::Duration::from_millis(1);
    loop {
        let tried =
            conn.query_row("PRAGMA journal_mode", [], |r| r.get::<_, String>(0)).and_then(|mode| match mode
                .eq_ignore_ascii_case("wal")
            {
                true => Ok(mode),
                false => conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0)),
            });
        match tried {
            Ok(mode) if mode.eq_ignore_ascii_case("wal") => return Ok(()),
            Ok(mode) => {
                return Err(Error::Store(format!("the catalog refused WAL mode (it is in {mode} mode)")));
            }
            Err(e) if is_busy(&e) && start.elapsed() < BUSY_TIMEOUT => {
                std::thread::sleep(pause);
                pause = (pause * 2).min(std::time::Duration::from_millis(50));
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Whether `e` is SQLite's "busy" or "locked".
fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked)
    )
}

fn table_file(id: &str, name: &str) -> String {
    format!("objects/{}/{id}.{name}.parquet", &id[..2.min(id.len())])
}

/// A path below `root` as the catalog writes it: relative, with `/`.
fn relative(root: &Path, path: &Path) -> String {
    path.strip_prefix(root).unwrap_or(path).to_string_lossy().replace('\\', "/")
}

#[cfg(test)]
mod tests;
