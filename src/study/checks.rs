//! The study's Cavalieri check (docs/STUDIES.md, "The Cavalieri check"): where clones of one
//! aggregate were packed (`[pack] clones = [shapes]`), their fill heights are compared as
//! `vspec compare` does, one comparison per aggregate, the first shape the reference.

use std::path::{Path, PathBuf};

use super::run::CellOutcome;
use super::table::{Table, Value};
use crate::Result;
use crate::cavalieri::Comparison;
use crate::runner::{self, Runner};

/// Each aggregate's comparison of its packed clones, in order of first appearance (none for an
/// aggregate packed in one formwork only).
pub fn cavalieri(store: &Runner, cells: &[CellOutcome]) -> Result<Vec<Comparison>> {
    let mut groups: Vec<(String, Vec<String>)> = Vec::new();
    for c in cells {
        let agg = &c.aggregate.id;
        let k = match groups.iter().position(|(a, _)| a == agg) {
            Some(k) => k,
            None => {
                groups.push((agg.clone(), Vec::new()));
                groups.len() - 1
            }
        };
        if !groups[k].1.contains(&c.packed.id) {
            groups[k].1.push(c.packed.id.clone());
        }
    }
    groups.iter().filter(|(_, p)| p.len() > 1).map(|(_, p)| runner::cavalieri_check(store, p)).collect()
}

/// Writes the comparisons as `<base>.parquet` and `.csv`: one row per packed clone, with its
/// aggregate's verdict.
pub fn write(comparisons: &[Comparison], base: &Path) -> Result<Vec<PathBuf>> {
    let mut t = Table::default();
    for c in comparisons {
        for s in &c.specimens {
            t.row();
            t.set("aggregate", Value::Str(s.specimen.aggregate.clone()));
            t.set("packed", Value::Str(s.specimen.id.clone()));
            t.set("shape", Value::Str(s.specimen.shape.clone()));
            t.set("section_mm2", Value::F64(s.specimen.area_mm2));
            t.set("perimeter_mm", Value::F64(s.specimen.perimeter_mm));
            t.set("fill_height_mm", Value::F64(s.specimen.fill_height_mm));
            t.set("rel_height_diff", Value::F64(s.rel_height_diff));
            t.set("wall_effect_rel", Value::F64(s.wall_effect_rel));
            t.set("max_rel_height_diff", Value::F64(c.max_rel_height_diff));
            t.set("tolerance", Value::F64(c.tolerance));
            t.set("pass", Value::Bool(c.pass));
        }
    }
    t.write(base, "vspec/study-cavalieri/v1")
}
