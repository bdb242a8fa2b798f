//! The stored form of an aggregate set: table `particles` (`id` u32, `d_mm`, `m_g` f64, `class`
//! u16) and its metadata (the parameters it was drawn with, the fill, the sieve analysis, and
//! for a perturbed copy the perturbation).

use serde::{Deserialize, Serialize};

use super::to_meta;
use crate::aggregate::{Aggregate, AggregateParams, Particles, SieveAnalysis};
use crate::store::parquet::ColumnBuf;
use crate::store::{NewObject, Store};
use crate::{Error, Result};

/// The layout tag of an aggregate's canonical bytes and Parquet metadata.
pub const AGGREGATE_LAYOUT: &str = "vspec/aggregate/v1";

/// How a perturbed copy was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Perturb {
    /// Each diameter times (1 + pct/100 · u), u uniform in [−1, 1), %.
    pub pct: f64,
    /// The seed of u.
    pub seed: u64,
    /// The id of the set it was made from.
    pub source: String,
}

/// An aggregate's catalog metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AggregateMeta {
    /// The parameters of the draw.
    pub params: AggregateParams,
    /// How the volume was given (e.g. `cube:150`, or a volume in mm³).
    pub fill: String,
    /// The virtual sieve analysis.
    pub analysis: SieveAnalysis,
    /// For a perturbed copy: how it was made.
    pub perturb: Option<Perturb>,
}

/// The stored form of the set `a` drawn with `meta`'s parameters.
pub fn aggregate_object(a: &Aggregate, meta: &AggregateMeta) -> NewObject {
    let (p, params, an) = (&a.particles, &meta.params, &a.analysis);
    let n = p.len();
    let mut summary = format!(
        "{} cut {} mm, {}, φ {} {}, {}, seed {}: {n} spheres, {:.2}–{:.2} mm",
        params.grading.name,
        params.cut_mm,
        meta.fill,
        params.phi,
        params.convention.name(),
        params.within.name(),
        params.seed,
        an.d_min_mm,
        an.d_max_mm
    );
    if let Some(pt) = &meta.perturb {
        summary.push_str(&format!(", perturbed ±{}% (seed {})", pt.pct, pt.seed));
    }
    NewObject {
        kind: "aggregate",
        layout: AGGREGATE_LAYOUT,
        tables: vec![(
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..n as u32).collect())),
                ("d_mm", ColumnBuf::F64(p.d_mm.clone())),
                ("m_g", ColumnBuf::F64(p.m_g.clone())),
                ("class", ColumnBuf::U16(p.class.clone())),
            ],
        )],
        summary,
        meta: to_meta(meta),
    }
}

/// The particles of the stored aggregate `id`.
pub fn read_particles(store: &Store, id: &str) -> Result<Particles> {
    let t = store.read(id, "particles")?;
    match (t.column("d_mm"), t.column("m_g"), t.column("class")) {
        (Some(ColumnBuf::F64(d)), Some(ColumnBuf::F64(m)), Some(ColumnBuf::U16(c))) => {
            Ok(Particles { d_mm: d.clone(), m_g: m.clone(), class: c.clone() })
        }
        _ => Err(Error::Store(format!("{id}: particles table lacks d_mm, m_g or class"))),
    }
}
