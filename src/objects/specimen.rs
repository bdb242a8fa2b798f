//! The stored form of a specimen: layout tag, tables and catalog metadata. A `packed`
//! specimen has a `particles` table of positions, diameters and masses; a `cured` one adds the
//! velocities and a `contacts` table (docs/STORE.md).

use crate::dem::ContactState;
use crate::dem::vec3::Vec3;
use crate::specimen::State;
use crate::store::Store;
use crate::store::parquet::{ColumnBuf, TableBuf};
use crate::{Error, Result};

/// The layout tag of a specimen's canonical bytes.
pub const SPECIMEN_LAYOUT: &str = "vspec/specimen/v1";

/// A table as stored: its name and columns in layout order.
pub type Table = (&'static str, Vec<(&'static str, ColumnBuf)>);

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
