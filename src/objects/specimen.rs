//! The stored form of a specimen: layout tag, tables and catalog metadata. A `packed`
//! specimen has a `particles` table of positions, diameters and masses; a `cured` one adds the
//! velocities and a `contacts` table (docs/STORE.md).

use serde::{Deserialize, Serialize};

use super::to_meta;
use crate::cure::{CureParams, CureReport};
use crate::dem::ContactState;
use crate::dem::vec3::Vec3;
use crate::geometry::formwork::Formwork;
use crate::pack::{PackParams, PackReport, Packed};
use crate::specimen::State;
use crate::store::parquet::{ColumnBuf, TableBuf};
use crate::store::{NewObject, ObjectRecord, Store};
use crate::{Error, Result};

/// The layout tag of a specimen's canonical bytes.
pub const SPECIMEN_LAYOUT: &str = "vspec/specimen/v1";

/// A table as stored: its name and columns in layout order.
pub type Table = (&'static str, Vec<(&'static str, ColumnBuf)>);

/// Where a specimen is in the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpecimenState {
    /// Poured and settled in its formwork.
    Packed,
    /// Cured and stripped: it has bonds.
    Cured,
}

impl SpecimenState {
    /// Its name in the catalog.
    pub fn name(self) -> &'static str {
        match self {
            SpecimenState::Packed => "packed",
            SpecimenState::Cured => "cured",
        }
    }
}

/// The formwork a specimen was packed in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormworkMeta {
    /// The spec it was parsed from, e.g. `cylinder:50`.
    pub spec: String,
    /// `cube`, `box`, `cylinder` or `prism`.
    pub shape: String,
    /// Cross-section area, mm².
    pub area_mm2: f64,
    /// Cross-section perimeter, mm.
    pub perimeter_mm: f64,
    /// Fixed height, mm, if the spec gave one.
    pub height_mm: Option<f64>,
}

impl FormworkMeta {
    /// The record of `formwork`.
    pub fn of(formwork: &Formwork) -> Self {
        Self {
            spec: formwork.spec.clone(),
            shape: shape_name(formwork).to_string(),
            area_mm2: formwork.area_mm2(),
            perimeter_mm: formwork.perimeter_mm(),
            height_mm: formwork.height_mm,
        }
    }
}

/// The shape name of a formwork (`cube`, `box`, `cylinder`, `prism`).
pub fn shape_name(formwork: &Formwork) -> &'static str {
    match formwork.spec.split(':').next().unwrap_or("") {
        "cube" => "cube",
        "box" => "box",
        "cylinder" => "cylinder",
        _ => "prism",
    }
}

/// A specimen's catalog metadata. A packed specimen has no cure fields; a cured one keeps its
/// packed specimen's and adds them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecimenMeta {
    /// Packed or cured.
    pub state: SpecimenState,
    /// The aggregate set's id.
    pub aggregate: String,
    /// The formwork.
    pub formwork: FormworkMeta,
    /// The packing protocol.
    pub params: PackParams,
    /// What the pour measured.
    pub report: PackReport,
    /// Cured: the packed specimen's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packed: Option<String>,
    /// Cured: the cure protocol.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cure_params: Option<CureParams>,
    /// Cured: what the cure measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cure_report: Option<CureReport>,
}

impl SpecimenMeta {
    /// The metadata of the stored specimen `rec`, refused (naming `field`) unless it is a
    /// specimen in `state`.
    pub fn of(rec: &ObjectRecord, field: &str, state: SpecimenState) -> Result<Self> {
        let want = state.name();
        if rec.kind != "specimen" {
            return Err(Error::invalid(
                field,
                &rec.id,
                format!("the id of a {want} specimen, not of a {}", rec.kind),
            ));
        }
        let meta: Self = super::meta_of(rec, "specimen", field)?;
        if meta.state != state {
            let have = meta.state.name();
            return Err(Error::invalid(
                field,
                &rec.id,
                format!("the id of a {want} specimen, not a {have} one"),
            ));
        }
        Ok(meta)
    }

    /// The cure protocol of a cured specimen.
    pub fn cure(&self, id: &str) -> Result<&CureParams> {
        self.cure_params
            .as_ref()
            .ok_or_else(|| Error::Store(format!("{id}: a cured specimen without cure_params")))
    }
}

/// The stored form of a packed specimen: table `particles` (`id` u32 = the aggregate's particle
/// id, `x_mm`, `y_mm`, `z_mm`, `d_mm`, `m_g`).
pub fn packed_object(packed: &Packed, meta: &SpecimenMeta, summary: String) -> NewObject {
    let n = packed.x_mm.len();
    let col = |a: usize| ColumnBuf::F64(packed.x_mm.iter().map(|x| x[a]).collect());
    NewObject {
        kind: "specimen",
        layout: SPECIMEN_LAYOUT,
        tables: vec![(
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..n as u32).collect())),
                ("x_mm", col(0)),
                ("y_mm", col(1)),
                ("z_mm", col(2)),
                ("d_mm", ColumnBuf::F64(packed.d_mm.clone())),
                ("m_g", ColumnBuf::F64(packed.m_g.clone())),
            ],
        )],
        summary,
        meta: to_meta(meta),
    }
}

/// The stored form of a cured specimen: the tables of [`state_tables`].
pub fn cured_object(state: &State, meta: &SpecimenMeta, summary: String) -> NewObject {
    NewObject {
        kind: "specimen",
        layout: SPECIMEN_LAYOUT,
        tables: state_tables(state),
        summary,
        meta: to_meta(meta),
    }
}

/// Centres (mm) and diameters (mm) of a stored specimen, in particle id order.
pub fn specimen_spheres(store: &Store, id: &str) -> Result<(Vec<[f64; 3]>, Vec<f64>)> {
    sphere_columns(&store.read(id, "particles")?, id)
}

/// The packed state of the stored specimen `id`: at rest, without contacts.
pub fn read_packed(store: &Store, id: &str) -> Result<State> {
    let table = store.read(id, "particles")?;
    let (x, d) = sphere_columns(&table, id)?;
    let m = match table.column("m_g") {
        Some(ColumnBuf::F64(m)) => m.clone(),
        _ => return Err(Error::Store(format!("{id}: particles table lacks m_g"))),
    };
    let n = x.len();
    Ok(State { x_mm: x, d_mm: d, m_g: m, v: vec![[0.0; 3]; n], w: vec![[0.0; 3]; n], contacts: Vec::new() })
}

/// Centres and diameters from a specimen's `particles` table (`id` names it in errors).
fn sphere_columns(t: &TableBuf, id: &str) -> Result<(Vec<[f64; 3]>, Vec<f64>)> {
    match (t.column("x_mm"), t.column("y_mm"), t.column("z_mm"), t.column("d_mm")) {
        (
            Some(ColumnBuf::F64(x)),
            Some(ColumnBuf::F64(y)),
            Some(ColumnBuf::F64(z)),
            Some(ColumnBuf::F64(d)),
        ) => Ok((x.iter().zip(y).zip(z).map(|((a, b), c)| [*a, *b, *c]).collect(), d.clone())),
        _ => Err(Error::Store(format!("{id}: particles table lacks x_mm, y_mm, z_mm or d_mm"))),
    }
}

/// The stored tables: `particles` (`id` u32, `x_mm`, `y_mm`, `z_mm`, `d_mm`, `m_g`,
/// `vx_mm_per_ms` … `wz_rad_per_ms`) and `contacts` (`i`, `j` u32, `kappa`, `spring_x_mm`,
/// `spring_y_mm`, `spring_z_mm`).
pub fn state_tables(state: &State) -> Vec<Table> {
    let n = state.len();
    let of = |v: &[Vec3], a: usize| ColumnBuf::F64(v.iter().map(|x| x[a]).collect());
    let c = &state.contacts;
    vec![
        (
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..n as u32).collect())),
                ("x_mm", of(&state.x_mm, 0)),
                ("y_mm", of(&state.x_mm, 1)),
                ("z_mm", of(&state.x_mm, 2)),
                ("d_mm", ColumnBuf::F64(state.d_mm.clone())),
                ("m_g", ColumnBuf::F64(state.m_g.clone())),
                ("vx_mm_per_ms", of(&state.v, 0)),
                ("vy_mm_per_ms", of(&state.v, 1)),
                ("vz_mm_per_ms", of(&state.v, 2)),
                ("wx_rad_per_ms", of(&state.w, 0)),
                ("wy_rad_per_ms", of(&state.w, 1)),
                ("wz_rad_per_ms", of(&state.w, 2)),
            ],
        ),
        (
            "contacts",
            vec![
                ("i", ColumnBuf::U32(c.iter().map(|c| c.i).collect())),
                ("j", ColumnBuf::U32(c.iter().map(|c| c.j).collect())),
                ("kappa", ColumnBuf::F64(c.iter().map(|c| c.kappa).collect())),
                ("spring_x_mm", ColumnBuf::F64(c.iter().map(|c| c.spring[0]).collect())),
                ("spring_y_mm", ColumnBuf::F64(c.iter().map(|c| c.spring[1]).collect())),
                ("spring_z_mm", ColumnBuf::F64(c.iter().map(|c| c.spring[2]).collect())),
            ],
        ),
    ]
}

/// Reads the state of the stored specimen `id` (one that has a `contacts` table).
pub fn read_state(store: &Store, id: &str) -> Result<State> {
    let p = store.read(id, "particles")?;
    let c = store.read(id, "contacts")?;
    let f = |t: &TableBuf, name: &str| -> Result<Vec<f64>> {
        match t.column(name) {
            Some(ColumnBuf::F64(v)) => Ok(v.clone()),
            _ => Err(Error::Store(format!("{id}: a table lacks the f64 column {name}"))),
        }
    };
    let u = |t: &TableBuf, name: &str| -> Result<Vec<u32>> {
        match t.column(name) {
            Some(ColumnBuf::U32(v)) => Ok(v.clone()),
            _ => Err(Error::Store(format!("{id}: a table lacks the u32 column {name}"))),
        }
    };
    let vec3 = |a: &str, b: &str, c: &str| -> Result<Vec<Vec3>> {
        let (x, y, z) = (f(&p, a)?, f(&p, b)?, f(&p, c)?);
        Ok(x.iter().zip(&y).zip(&z).map(|((a, b), c)| [*a, *b, *c]).collect())
    };
    let (ci, cj, kappa) = (u(&c, "i")?, u(&c, "j")?, f(&c, "kappa")?);
    let (sx, sy, sz) = (f(&c, "spring_x_mm")?, f(&c, "spring_y_mm")?, f(&c, "spring_z_mm")?);
    let contacts = (0..ci.len())
        .map(|k| ContactState { i: ci[k], j: cj[k], kappa: kappa[k], spring: [sx[k], sy[k], sz[k]] })
        .collect();
    Ok(State {
        x_mm: vec3("x_mm", "y_mm", "z_mm")?,
        d_mm: f(&p, "d_mm")?,
        m_g: f(&p, "m_g")?,
        v: vec3("vx_mm_per_ms", "vy_mm_per_ms", "vz_mm_per_ms")?,
        w: vec3("wx_rad_per_ms", "wy_rad_per_ms", "wz_rad_per_ms")?,
        contacts,
    })
}
