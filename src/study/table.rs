//! The study's tables (docs/STUDIES.md, "The tables"): `results` has one row per cell, a
//! (specimen, case), with every input and output; `groups` has one row per grid cell without
//! its seeds, with the mean and sample standard deviation of every output over the seeds. A
//! value that does not apply is null. Each is written as Parquet and as CSV.

use std::path::{Path, PathBuf};

use serde_json::Value as Json;

use super::Study;
use super::run::CellOutcome;
use crate::objects::meta_of;
use crate::objects::result::ResultMeta;
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::runner;
use crate::store::parquet::{Column, ColumnData, write_table};
use crate::{Error, Result};

/// One value of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Text.
    Str(String),
    /// A real number (a non-finite one is stored as null).
    F64(f64),
    /// A count.
    U64(u64),
    /// A flag.
    Bool(bool),
    /// Does not apply.
    Null,
}

/// An owned, nullable column.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Text.
    Str(Vec<Option<String>>),
    /// Real numbers.
    F64(Vec<Option<f64>>),
    /// Counts.
    U64(Vec<Option<u64>>),
    /// Flags.
    Bool(Vec<Option<bool>>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Self::Str(v) => v.len(),
            Self::F64(v) => v.len(),
            Self::U64(v) => v.len(),
            Self::Bool(v) => v.len(),
        }
    }

    /// The value at `row` as a number, if it is one.
    pub fn number(&self, row: usize) -> Option<f64> {
        match self {
            Self::F64(v) => v[row],
            Self::U64(v) => v[row].map(|x| x as f64),
            _ => None,
        }
    }

    fn data(&self) -> ColumnData<'_> {
        match self {
            Self::Str(v) => ColumnData::OptStr(v),
            Self::F64(v) => ColumnData::OptF64(v),
            Self::U64(v) => ColumnData::OptU64(v),
            Self::Bool(v) => ColumnData::OptBool(v),
        }
    }
}

/// A table built row by row: a column appears where a value is first set, rows that do not set
/// it hold null, and a column of counts that meets a real number becomes real.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// The columns, in the order they first appeared.
    pub columns: Vec<(String, Values)>,
    /// Rows.
    pub rows: usize,
}

impl Table {
    /// Starts a new row.
    pub fn row(&mut self) {
        self.rows += 1;
        for (_, v) in &mut self.columns {
            match v {
                Values::Str(v) => v.push(None),
                Values::F64(v) => v.push(None),
                Values::U64(v) => v.push(None),
                Values::Bool(v) => v.push(None),
            }
        }
    }

    /// Sets `name` in the current row.
    pub fn set(&mut self, name: &str, value: Value) {
        let row = self.rows - 1;
        let k = match self.columns.iter().position(|(n, _)| n == name) {
            Some(k) => k,
            None => {
                let empty = match &value {
                    Value::Str(_) | Value::Null => Values::Str(vec![None; self.rows]),
                    Value::F64(_) => Values::F64(vec![None; self.rows]),
                    Value::U64(_) => Values::U64(vec![None; self.rows]),
                    Value::Bool(_) => Values::Bool(vec![None; self.rows]),
                };
                self.columns.push((name.to_string(), empty));
                self.columns.len() - 1
            }
        };
        let col = &mut self.columns[k].1;
        if let (Values::U64(v), Value::F64(_)) = (&*col, &value) {
            *col = Values::F64(v.iter().map(|x| x.map(|x| x as f64)).collect());
        }
        match (col, value) {
            (_, Value::Null) => {}
            (Values::Str(v), Value::Str(s)) => v[row] = Some(s),
            (Values::F64(v), Value::F64(x)) => v[row] = Some(x).filter(|x| x.is_finite()),
            (Values::F64(v), Value::U64(x)) => v[row] = Some(x as f64),
            (Values::U64(v), Value::U64(x)) => v[row] = Some(x),
            (Values::Bool(v), Value::Bool(b)) => v[row] = Some(b),
            (Values::Str(v), other) => v[row] = Some(format!("{other:?}")),
            (_, _) => {}
        }
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<&Values> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// Writes `<base>.parquet` (tagged `layout`) and `<base>.csv`.
    pub fn write(&self, base: &Path, layout: &str) -> Result<Vec<PathBuf>> {
        debug_assert!(self.columns.iter().all(|(_, v)| v.len() == self.rows));
        let columns: Vec<Column<'_>> =
            self.columns.iter().map(|(n, v)| Column { name: n, data: v.data() }).collect();
        let with = |ext: &str| base.with_extension(ext);
        let (parquet, csv) = (with("parquet"), with("csv"));
        write_table(&parquet, &columns, &[("vspec_table", layout)])?;
        crate::campaign::write_csv(&csv, &columns, self.rows)?;
        Ok(vec![parquet, csv])
    }
}

/// A JSON leaf as a table value (a list as its JSON text).
fn of_json(v: &Json) -> Value {
    match v {
        Json::Null => Value::Null,
        Json::Bool(b) => Value::Bool(*b),
        Json::Number(n) => n.as_u64().map_or_else(|| Value::F64(n.as_f64().unwrap_or(f64::NAN)), Value::U64),
        Json::String(s) => Value::Str(s.clone()),
        other => Value::Str(other.to_string()),
    }
}

/// Sets every field of the record `v` as `prefix` + its name.
fn set_record(t: &mut Table, prefix: &str, v: &Json) {
    if let Json::Object(m) = v {
        for (k, x) in m {
            t.set(&format!("{prefix}{k}"), of_json(x));
        }
    }
}

/// The outputs the group table averages, in its order.
pub fn outputs(results: &Table) -> Vec<String> {
    const SPECIMEN: [&str; 6] =
        ["spheres", "fill_height_mm", "phi_bulk", "bonds", "bonds_lost", "max_deformation_mm"];
    let mut out: Vec<String> = SPECIMEN.iter().map(|s| s.to_string()).collect();
    out.extend(crate::campaign::RESULT_NUMBERS.iter().map(|s| s.to_string()));
    out.push("broken".into());
    out.retain(|n| results.column(n).is_some_and(|c| (0..results.rows).any(|r| c.number(r).is_some())));
    out
}

/// The results table of a study's cells.
pub fn results(study: &Study, cells: &[CellOutcome]) -> Result<Table> {
    let mut t = Table::default();
    for (cell, out) in study.cells.iter().zip(cells) {
        t.row();
        let agg = runner::aggregate_meta(&out.aggregate.record, "aggregate")?;
        let packed = SpecimenMeta::of(&out.packed.record, "packed", SpecimenState::Packed)?;
        let cured = SpecimenMeta::of(&out.cured.record, "cured", SpecimenState::Cured)?;
        let result: ResultMeta = meta_of(&out.result.record, "result", "result")?;
        let report = cured
            .cure_report
            .ok_or_else(|| Error::Store(format!("cured {}: no cure report", out.cured.id)))?;
        let p = &agg.params;
        t.set("aggregate", Value::Str(out.aggregate.id.clone()));
        t.set("grading", Value::Str(p.grading.name.clone()));
        t.set("cut_mm", Value::F64(p.cut_mm));
        t.set("fill", Value::Str(agg.fill.clone()));
        t.set("volume_mm3", Value::F64(p.volume_mm3));
        t.set("phi", Value::F64(p.phi));
        t.set("convention", Value::Str(p.convention.name().into()));
        t.set("within", Value::Str(p.within.name().into()));
        t.set("density_g_per_mm3", Value::F64(p.density_g_per_mm3));
        t.set("aggregate_seed", Value::U64(p.seed));
        t.set("shape", Value::Str(cell.shape.clone()));
        t.set("formwork", Value::Str(cell.formwork.spec.clone()));
        t.set("section_mm2", Value::F64(cell.formwork.area_mm2()));
        let height = match &cell.source {
            super::Source::Nominal { height_mm, .. } => Value::F64(*height_mm),
            _ => Value::Null,
        };
        t.set("height_mm", height);
        set_record(&mut t, "pack_", &serde_json::to_value(cell.pack).unwrap_or_default());
        t.set("material", cell.material.clone().map_or(Value::Null, Value::Str));
        set_record(&mut t, "cure_", &serde_json::to_value(cell.cure).unwrap_or_default());
        t.set("case", Value::Str(cell.case.0.clone()));
        t.set("case_kind", Value::Str(cell.case.1.kind().into()));
        t.set("case_key", Value::Str(result.case_key.clone()));
        if let Json::Object(m) = cell.case.1.to_json() {
            for (k, x) in m.iter().filter(|(k, _)| *k != "kind") {
                t.set(&format!("case_{k}"), of_json(x));
            }
        }
        t.set("packed", Value::Str(out.packed.id.clone()));
        t.set("spheres", Value::U64(packed.report.count as u64));
        t.set("fill_height_mm", Value::F64(packed.report.measures.fill_height_mm));
        t.set("phi_bulk", Value::F64(packed.report.measures.phi_bulk));
        t.set("cured", Value::Str(out.cured.id.clone()));
        t.set("bonds", Value::U64(report.contacts_after as u64));
        t.set("bonds_lost", Value::U64(report.contacts_lost));
        t.set("keeps_shape", Value::Bool(report.keeps_shape));
        t.set("max_deformation_mm", Value::F64(report.max_deformation_mm));
        t.set("result", Value::Str(out.result.id.clone()));
        for k in crate::campaign::RESULT_NUMBERS {
            t.set(k, result.number(k).map_or(Value::Null, Value::F64));
        }
        t.set("broken", result.number("broken").map_or(Value::Null, |b| Value::U64(b as u64)));
    }
    Ok(t)
}

/// The column name of an axis in the group table (`cure.kappa` → `cure_kappa`).
pub fn axis_column(axis: &str) -> String {
    axis.replace('.', "_")
}

/// The grid cells without their seeds: the axes kept (indices into the study's), each
/// group's position on them, and its rows, in order of first appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct Grouping {
    /// The study's axes that are not seeds.
    pub axes: Vec<usize>,
    /// Each group's index on each of them.
    pub keys: Vec<Vec<usize>>,
    /// Each group's rows (cells).
    pub members: Vec<Vec<usize>>,
}

impl Grouping {
    /// The grouping of `study`'s cells.
    pub fn of(study: &Study) -> Self {
        let axes: Vec<usize> = (0..study.axes.len()).filter(|&k| !study.axes[k].is_seed()).collect();
        let (mut keys, mut members): (Vec<Vec<usize>>, Vec<Vec<usize>>) = (Vec::new(), Vec::new());
        for (row, cell) in study.cells.iter().enumerate() {
            let key: Vec<usize> = axes.iter().map(|&k| cell.at[k]).collect();
            match keys.iter().position(|k| *k == key) {
                Some(g) => members[g].push(row),
                None => {
                    keys.push(key);
                    members.push(vec![row]);
                }
            }
        }
        Self { axes, keys, members }
    }
}

/// The group table: one row per grid cell without its seed axes (in order of first
/// appearance), its axes' values, the number of rows `n`, and for every output its mean
/// (`_mean`) and sample standard deviation (`_sd`, null for fewer than two values).
pub fn groups(study: &Study, results: &Table) -> Table {
    let g = Grouping::of(study);
    let (keep, keys, members) = (&g.axes, &g.keys, &g.members);
    let outs = outputs(results);
    let mut t = Table::default();
    for (key, rows) in keys.iter().zip(members) {
        t.row();
        for (&k, &at) in keep.iter().zip(key) {
            let axis = &study.axes[k];
            let numeric = axis.labels.iter().all(|l| l.parse::<f64>().is_ok());
            let label = &axis.labels[at];
            let v = if numeric {
                Value::F64(label.parse().unwrap_or(f64::NAN))
            } else {
                Value::Str(label.clone())
            };
            t.set(&axis_column(&axis.name), v);
        }
        t.set("n", Value::U64(rows.len() as u64));
        for o in &outs {
            let col = results.column(o).expect("an output column");
            let x: Vec<f64> = rows.iter().filter_map(|&r| col.number(r)).collect();
            let (mean, sd) = mean_sd(&x);
            t.set(&format!("{o}_mean"), mean.map_or(Value::Null, Value::F64));
            t.set(&format!("{o}_sd"), sd.map_or(Value::Null, Value::F64));
        }
    }
    t
}

/// The mean (none of no values) and sample standard deviation (none of fewer than two).
pub fn mean_sd(x: &[f64]) -> (Option<f64>, Option<f64>) {
    if x.is_empty() {
        return (None, None);
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let sd = (x.len() > 1).then(|| (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    (Some(mean), sd)
}

/// Writes the study's tables and plots into `out`: `results`, `groups` (Parquet and CSV) and
/// the plots of [`super::plots`].
pub fn write(study: &Study, cells: &[CellOutcome], out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let r = results(study, cells)?;
    let g = groups(study, &r);
    let mut files = r.write(&out.join("results"), "vspec/study-results/v1")?;
    files.extend(g.write(&out.join("groups"), "vspec/study-groups/v1")?);
    files.extend(super::plots::write(study, &g, out)?);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_deviation_of_a_known_set_and_nulls_where_it_does_not_apply() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, Σ(x − 5)² = 32, sample variance 32/7.
        let (m, s) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, Some(5.0));
        assert!((s.unwrap() - (32.0f64 / 7.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_sd(&[3.5]), (Some(3.5), None));
        assert_eq!(mean_sd(&[]), (None, None));
    }

    #[test]
    fn columns_appear_where_first_set_and_counts_become_reals_when_they_meet_one() {
        let mut t = Table::default();
        t.row();
        t.set("a", Value::U64(3));
        t.row();
        t.set("b", Value::Str("x".into()));
        t.set("a", Value::F64(0.5));
        t.row();
        t.set("a", Value::F64(f64::NAN));
        assert_eq!(t.column("a"), Some(&Values::F64(vec![Some(3.0), Some(0.5), None])));
        assert_eq!(t.column("b"), Some(&Values::Str(vec![None, Some("x".into()), None])));
    }
}
