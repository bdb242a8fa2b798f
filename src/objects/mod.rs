//! The stored form of each object kind, in one place each: its layout tag, its tables and its
//! typed catalog metadata, written and read only here. Only the runner and the read-only
//! commands use these (docs/ARCHITECTURE.md); docs/STORE.md lists every table and column.

pub mod aggregate;
pub mod case;
pub mod material;
pub mod result;
pub mod specimen;

use serde::de::DeserializeOwned;

use crate::store::ObjectRecord;
use crate::{Error, Result};

/// The typed catalog metadata of `rec`, which must be of `kind`. A row of another kind is
/// refused naming `field` (the argument that gave its id); metadata that does not read as
/// `T` is a store error that names the object.
pub fn meta_of<T: DeserializeOwned>(rec: &ObjectRecord, kind: &str, field: &str) -> Result<T> {
    if rec.kind != kind {
        return Err(Error::invalid(field, &rec.id, format!("the id of a {kind}, not of a {}", rec.kind)));
    }
    serde_json::from_value(rec.meta.clone())
        .map_err(|e| Error::Store(format!("{}: the catalog metadata of a {kind} does not read: {e}", rec.id)))
}

/// `value` as catalog metadata (JSON; absent values are null).
fn to_meta(value: &impl serde::Serialize) -> serde_json::Value {
    serde_json::to_value(value).unwrap_or(serde_json::Value::Null)
}
