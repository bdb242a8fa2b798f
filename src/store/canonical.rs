//! Canonical bytes and the two hashes (docs/ARCHITECTURE.md, "Objects and ids").
//!
//! **Content id** = lowercase hex SHA-256 of an object's canonical bytes, layout v1:
//!
//! ```text
//! "vspec/canonical/v1" 0x00
//! layout tag (e.g. "vspec/aggregate/v1") 0x00
//! u32 LE  number of tables
//! per table, in order of table name:
//!     table name 0x00, u64 LE rows, u32 LE columns
//!     per column, in the layout's order:
//!         column name 0x00, u8 type (1 = f64, 2 = u32, 3 = u16, 7 = UTF-8 strings, each
//!         prefixed by its u64 LE byte length)
//!         all values, little-endian (f64 as its IEEE-754 bit pattern)
//! ```
//!
//! The bytes depend on nothing but the values: not on a serde format, not on the Parquet writer.
//! `vspec verify` recomputes them from the Parquet files.
//!
//! **Recipe key** = lowercase hex SHA-256 of a stage's canonical inputs, layout v1:
//! `"vspec/recipe/v1" 0x00`, stage name 0x00, u32 LE stage version, then per field in the
//! stage's fixed order: name 0x00, u8 type (1 = f64, 4 = u64, 5 = string, 6 = f64 list) and the
//! value (strings and lists prefixed by their u64 LE length).

use serde_json::{Map, Value, json};
use sha2::{Digest, Sha256};

use super::parquet::ColumnData;

pub use crate::digest::hex;

/// A table of an object, as its name and columns in layout order.
pub type TableRef<'a> = (&'a str, &'a [(&'a str, ColumnData<'a>)]);

/// The content id of an object with layout tag `layout` and `tables`.
pub fn content_id(layout: &str, tables: &[TableRef<'_>]) -> String {
    let mut h = Sha256::new();
    h.update(b"vspec/canonical/v1\0");
    h.update(layout.as_bytes());
    h.update([0]);
    h.update((tables.len() as u32).to_le_bytes());
    let mut tables: Vec<&TableRef<'_>> = tables.iter().collect();
    tables.sort_by_key(|t| t.0);
    for (name, columns) in tables {
        let rows = columns.first().map_or(0, |(_, c)| c.len());
        h.update(name.as_bytes());
        h.update([0]);
        h.update((rows as u64).to_le_bytes());
        h.update((columns.len() as u32).to_le_bytes());
        for (cname, data) in columns.iter() {
            h.update(cname.as_bytes());
            h.update([0]);
            let mut buf = Vec::with_capacity(8 * data.len());
            match data {
                ColumnData::F64(v) => {
                    h.update([1]);
                    v.iter().for_each(|x| buf.extend_from_slice(&x.to_bits().to_le_bytes()));
                }
                ColumnData::U32(v) => {
                    h.update([2]);
                    v.iter().for_each(|x| buf.extend_from_slice(&x.to_le_bytes()));
                }
                ColumnData::U16(v) => {
                    h.update([3]);
                    v.iter().for_each(|x| buf.extend_from_slice(&x.to_le_bytes()));
                }
                ColumnData::Str(v) => {
                    h.update([7]);
                    for x in v.iter() {
                        buf.extend_from_slice(&(x.len() as u64).to_le_bytes());
                        buf.extend_from_slice(x.as_bytes());
                    }
                }
                // Nullable columns: a presence byte (0 null, 1 a value) before each value.
                ColumnData::OptF64(v) => {
                    h.update([8]);
                    for x in v.iter() {
                        buf.push(u8::from(x.is_some()));
                        buf.extend_from_slice(&x.unwrap_or(0.0).to_bits().to_le_bytes());
                    }
                }
                ColumnData::OptU64(v) => {
                    h.update([9]);
                    for x in v.iter() {
                        buf.push(u8::from(x.is_some()));
                        buf.extend_from_slice(&x.unwrap_or(0).to_le_bytes());
                    }
                }
                ColumnData::OptStr(v) => {
                    h.update([10]);
                    for x in v.iter() {
                        buf.push(u8::from(x.is_some()));
                        let x = x.as_deref().unwrap_or("");
                        buf.extend_from_slice(&(x.len() as u64).to_le_bytes());
                        buf.extend_from_slice(x.as_bytes());
                    }
                }
                ColumnData::OptBool(v) => {
                    h.update([11]);
                    v.iter().for_each(|x| buf.push(x.map_or(0, |b| 1 + u8::from(b))));
                }
            }
            h.update(&buf);
        }
    }
    hex(&h.finalize())
}

/// One input of a recipe.
#[derive(Debug, Clone, PartialEq)]
pub enum RecipeValue {
    /// A real number.
    F64(f64),
    /// An unsigned integer (seeds, counts).
    U64(u64),
    /// Text (names, parent ids).
    Str(String),
    /// A list of real numbers (a curve's table).
    F64s(Vec<f64>),
}

/// A stage's canonical inputs: parent ids, the parameter record and the stage's version.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// The stage (`aggregate`, `perturb`, …).
    pub stage: &'static str,
    /// The stage's model version; bump it when the stage's output for the same inputs changes.
    pub version: u32,
    fields: Vec<(&'static str, RecipeValue)>,
}

impl Recipe {
    /// An empty recipe of `stage` at `version`.
    pub fn new(stage: &'static str, version: u32) -> Self {
        Self { stage, version, fields: Vec::new() }
    }

    /// Adds the input `name` (order matters and is part of the stage's definition).
    pub fn with(mut self, name: &'static str, value: RecipeValue) -> Self {
        self.fields.push((name, value));
        self
    }

    /// The recipe key.
    pub fn key(&self) -> String {
        let mut h = Sha256::new();
        h.update(b"vspec/recipe/v1\0");
        h.update(self.stage.as_bytes());
        h.update([0]);
        h.update(self.version.to_le_bytes());
        for (name, value) in &self.fields {
            h.update(name.as_bytes());
            h.update([0]);
            match value {
                RecipeValue::F64(x) => {
                    h.update([1]);
                    h.update(x.to_bits().to_le_bytes());
                }
                RecipeValue::U64(x) => {
                    h.update([4]);
                    h.update(x.to_le_bytes());
                }
                RecipeValue::Str(s) => {
                    h.update([5]);
                    h.update((s.len() as u64).to_le_bytes());
                    h.update(s.as_bytes());
                }
                RecipeValue::F64s(v) => {
                    h.update([6]);
                    h.update((v.len() as u64).to_le_bytes());
                    v.iter().for_each(|x| h.update(x.to_bits().to_le_bytes()));
                }
            }
        }
        hex(&h.finalize())
    }

    /// The recipe as readable JSON (for the catalog; not hashed).
    pub fn to_json(&self) -> Value {
        let mut inputs = Map::new();
        for (name, value) in &self.fields {
            let v = match value {
                RecipeValue::F64(x) => json!(x),
                RecipeValue::U64(x) => json!(x),
                RecipeValue::Str(s) => json!(s),
                RecipeValue::F64s(v) => json!(v),
            };
            inputs.insert((*name).to_string(), v);
        }
        json!({"stage": self.stage, "version": self.version, "inputs": inputs})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_the_empty_string_is_the_standard_one() {
        // FIPS 180-4 test vector, to pin the hash itself.
        assert_eq!(
            hex(&Sha256::digest(b"")),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            hex(&Sha256::digest(b"abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn content_ids_follow_the_documented_layout_byte_for_byte() {
        let d = [1.5f64, -0.0];
        let c = [7u16, 9];
        let cols = [("d_mm", ColumnData::F64(&d)), ("class", ColumnData::U16(&c))];
        let id = content_id("vspec/test/v1", &[("particles", &cols)]);
        // The same bytes assembled by hand from the documented layout.
        let mut b = Vec::new();
        b.extend_from_slice(b"vspec/canonical/v1\0vspec/test/v1\0");
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(b"particles\0");
        b.extend_from_slice(&2u64.to_le_bytes());
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(b"d_mm\0\x01");
        b.extend_from_slice(&1.5f64.to_bits().to_le_bytes());
        b.extend_from_slice(&(-0.0f64).to_bits().to_le_bytes());
        b.extend_from_slice(b"class\0\x03");
        b.extend_from_slice(&[7, 0, 9, 0]);
        assert_eq!(id, hex(&Sha256::digest(&b)));
        // −0.0 and 0.0 are different bit patterns, hence different objects.
        let z = [1.5f64, 0.0];
        let cols2 = [("d_mm", ColumnData::F64(&z)), ("class", ColumnData::U16(&c))];
        assert_ne!(id, content_id("vspec/test/v1", &[("particles", &cols2)]));
    }

    #[test]
    fn recipe_keys_change_with_every_input_and_its_order() {
        let r =
            Recipe::new("aggregate", 1).with("seed", RecipeValue::U64(42)).with("phi", RecipeValue::F64(0.7));
        let same =
            Recipe::new("aggregate", 1).with("seed", RecipeValue::U64(42)).with("phi", RecipeValue::F64(0.7));
        assert_eq!(r.key(), same.key());
        let others = [
            Recipe::new("aggregate", 1).with("seed", RecipeValue::U64(43)).with("phi", RecipeValue::F64(0.7)),
            Recipe::new("aggregate", 2).with("seed", RecipeValue::U64(42)).with("phi", RecipeValue::F64(0.7)),
            Recipe::new("aggregate", 1).with("phi", RecipeValue::F64(0.7)).with("seed", RecipeValue::U64(42)),
            Recipe::new("perturb", 1).with("seed", RecipeValue::U64(42)).with("phi", RecipeValue::F64(0.7)),
        ];
        for o in others {
            assert_ne!(r.key(), o.key());
        }
        assert_eq!(r.to_json()["inputs"]["seed"], 42);
    }
}
