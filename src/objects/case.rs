//! The stored form of a load case: table `fields` (`kind`, `field` with list entries as
//! `name[k]`, `value` in the field's own unit) and its metadata (the resolved case).

use serde::{Deserialize, Serialize};

use super::to_meta;
use crate::load::{Case, Param};
use crate::store::NewObject;
use crate::store::parquet::ColumnBuf;

/// The layout tag of a stored load case.
pub const CASE_LAYOUT: &str = "vspec/case/v1";

/// A case's catalog metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseMeta {
    /// The resolved case.
    pub case: Case,
}

/// The stored form of the resolved `case`.
pub fn case_object(case: &Case) -> NewObject {
    let (mut field, mut value) = (Vec::new(), Vec::new());
    for (name, v) in case.fields() {
        match v {
            Param::F64(x) => {
                field.push(name.to_string());
                value.push(x);
            }
            Param::U64(x) => {
                field.push(name.to_string());
                value.push(x as f64);
            }
            Param::F64s(xs) => {
                for (k, x) in xs.iter().enumerate() {
                    field.push(format!("{name}[{k}]"));
                    value.push(*x);
                }
            }
        }
    }
    let summary = format!(
        "case {}: {}",
        case.kind(),
        field.iter().zip(&value).map(|(f, v)| format!("{f} {v}")).collect::<Vec<_>>().join(", ")
    );
    NewObject {
        kind: "case",
        layout: CASE_LAYOUT,
        tables: vec![(
            "fields",
            vec![
                ("kind", ColumnBuf::Str(vec![case.kind().to_string(); field.len()])),
                ("field", ColumnBuf::Str(field)),
                ("value", ColumnBuf::F64(value)),
            ],
        )],
        summary,
        meta: to_meta(&CaseMeta { case: case.clone() }),
    }
}
