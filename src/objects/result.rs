//! The stored form of a load result: tables `series` (`t_ms`, `strain`, `gauge_strain`, `stress_mpa`,
//! `lateral_strain`, `broken` u32, `stage` u32) and `broken` (`i`, `j` u32), for spall also
//! `gauges`, `profile` and `fragments`; and its metadata (the specimen, the case and the kind's
//! report).

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::to_meta;
use crate::load::{Case, Loaded, Sample};
use crate::store::NewObject;
use crate::store::parquet::ColumnBuf;

/// The layout tag of a load result.
pub const RESULT_LAYOUT: &str = "vspec/result/v1";

/// A result's catalog metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultMeta {
    /// The cured specimen's id.
    pub specimen: String,
    /// Its formwork's shape.
    pub shape: String,
    /// Its aggregate set's id.
    pub aggregate: String,
    /// The resolved case.
    pub case: Case,
    /// The case's name: a case file's stem, a campaign's `name`, else the kind. Not hashed.
    pub case_name: String,
    /// The case's recipe key.
    pub case_key: String,
    /// The kind's report (docs/LOAD_CASES.md lists each kind's keys; null where a value could
    /// not be measured).
    pub report: Value,
    /// The stored case's id.
    pub case_id: String,
}

impl ResultMeta {
    /// The report's number `key`, if the kind reports it and it was measured.
    pub fn number(&self, key: &str) -> Option<f64> {
        self.report.get(key).and_then(Value::as_f64)
    }
}

/// The stored form of the outcome `out` of a load case.
pub fn result_object(out: &Loaded, meta: &ResultMeta, summary: String) -> NewObject {
    let s = &out.series;
    let col = |f: fn(&Sample) -> f64| ColumnBuf::F64(s.iter().map(f).collect());
    let mut tables = vec![
        (
            "series",
            vec![
                ("t_ms", col(|s| s.t_ms)),
                ("strain", col(|s| s.strain)),
                ("gauge_strain", col(|s| s.gauge_strain)),
                ("stress_mpa", col(|s| s.stress_mpa)),
                ("lateral_strain", col(|s| s.lateral_strain)),
                ("broken", ColumnBuf::U32(s.iter().map(|s| s.broken as u32).collect())),
                ("stage", ColumnBuf::U32(s.iter().map(|s| s.stage).collect())),
            ],
        ),
        (
            "broken",
            vec![
                ("i", ColumnBuf::U32(out.broken_pairs.iter().map(|p| p.0).collect())),
                ("j", ColumnBuf::U32(out.broken_pairs.iter().map(|p| p.1).collect())),
            ],
        ),
    ];
    if let Some(sp) = &out.spall {
        let (mut t, mut g, mut z, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (ti, row) in sp.t_ms.iter().zip(&sp.gauge_mpa) {
            for (k, sg) in row.iter().enumerate() {
                t.push(*ti);
                g.push(k as u32);
                z.push(sp.gauges_mm[k]);
                v.push(*sg);
            }
        }
        tables.push((
            "gauges",
            vec![
                ("t_ms", ColumnBuf::F64(t)),
                ("gauge", ColumnBuf::U32(g)),
                ("z_mm", ColumnBuf::F64(z)),
                ("stress_mpa", ColumnBuf::F64(v)),
            ],
        ));
        let (mut t, mut z, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for (ti, row) in sp.t_ms.iter().zip(&sp.profile_mpa) {
            for (zk, sk) in sp.profile_z_mm.iter().zip(row) {
                t.push(*ti);
                z.push(*zk);
                v.push(*sk);
            }
        }
        tables.push((
            "profile",
            vec![("t_ms", ColumnBuf::F64(t)), ("z_mm", ColumnBuf::F64(z)), ("stress_mpa", ColumnBuf::F64(v))],
        ));
        tables.push(("fragments", vec![("fragment", ColumnBuf::U32(sp.fragment_of.clone()))]));
    }
    NewObject { kind: "result", layout: RESULT_LAYOUT, tables, summary, meta: to_meta(meta) }
}
