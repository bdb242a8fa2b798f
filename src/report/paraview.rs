//! ParaView series of a load case (docs/LOAD_CASES.md, "ParaView series"): one binary XML
//! PolyData file (`.vtp`, raw appended data) per snapshot and a `.pvd` index with the times.
//!
//! Each file holds the particles as points with a vertex cell each (so that they show without
//! a filter) and the specimen's bonds as line cells. Point data: `diameter_mm`,
//! `velocity_mm_per_ms`, `displacement_mm` (from the first snapshot), `broken_bonds` (the
//! particle's bonds of the cured specimen that have broken) and `fragment` (the piece the
//! particle belongs to, held together by intact bonds: 0 the heaviest). Cell data: `kappa` (a
//! bond's κ; 0 on the vertex cells) and `bond_state` (1 intact, 0 broken; −1 on the vertex
//! cells: threshold it at ≥ 0 to see the bonds alone).

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::dem::Snapshot;
use crate::files::write_atomically;
use crate::specimen::fragments;
use crate::{Error, Result};

/// A bond of the cured specimen: its particle ids (i < j) and κ.
pub type Bond = (u32, u32, f64);

/// Each particle's piece, held together by `bonds` ([`fragments`]: 0 the heaviest).
fn pieces(m: &[f64], bonds: &[(u32, u32)]) -> Vec<i32> {
    let mut label = vec![0i32; m.len()];
    for (k, f) in fragments(m, bonds).iter().enumerate() {
        f.particles.iter().for_each(|&p| label[p as usize] = k as i32);
    }
    label
}

/// The raw appended data of one file and the XML that points into it.
#[derive(Default)]
struct Appended {
    bytes: Vec<u8>,
}

impl Appended {
    /// Appends one array (a UInt64 byte count, then the values) and returns its XML element.
    fn array(&mut self, vtk_type: &str, name: &str, components: usize, data: &[u8]) -> String {
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(&(data.len() as u64).to_le_bytes());
        self.bytes.extend_from_slice(data);
        let name = if name.is_empty() { String::new() } else { format!(" Name=\"{name}\"") };
        format!(
            "<DataArray type=\"{vtk_type}\"{name} NumberOfComponents=\"{components}\" format=\"appended\" offset=\"{offset}\"/>\n"
        )
    }
}

fn f64s(v: impl Iterator<Item = f64>) -> Vec<u8> {
    v.flat_map(f64::to_le_bytes).collect()
}

fn i64s(v: impl Iterator<Item = i64>) -> Vec<u8> {
    v.flat_map(i64::to_le_bytes).collect()
}

/// One snapshot as a `.vtp` file's bytes.
fn frame(s: &Snapshot, first: &Snapshot, (d, m): (&[f64], &[f64]), bonds: &[Bond]) -> Vec<u8> {
    let (n, nb) = (s.x.len(), bonds.len());
    let intact: std::collections::HashSet<(u32, u32)> = s.bonds.iter().copied().collect();
    let mut broken = vec![0i32; n];
    let state: Vec<i8> = bonds
        .iter()
        .map(|&(i, j, _)| {
            let holds = intact.contains(&(i, j));
            if !holds {
                broken[i as usize] += 1;
                broken[j as usize] += 1;
            }
            i8::from(holds)
        })
        .collect();
    let fragment = pieces(m, &s.bonds);
    let mut a = Appended::default();
    let mut xml = String::new();
    xml.push_str("<PointData Scalars=\"diameter_mm\" Vectors=\"velocity_mm_per_ms\">\n");
    xml += &a.array("Float64", "diameter_mm", 1, &f64s(d.iter().copied()));
    xml += &a.array("Float64", "velocity_mm_per_ms", 3, &f64s(s.v.iter().flatten().copied()));
    let disp = s.x.iter().zip(&first.x).flat_map(|(x, x0)| [x[0] - x0[0], x[1] - x0[1], x[2] - x0[2]]);
    xml += &a.array("Float64", "displacement_mm", 3, &f64s(disp));
    xml += &a.array(
        "Int32",
        "broken_bonds",
        1,
        &broken.iter().flat_map(|b| b.to_le_bytes()).collect::<Vec<u8>>(),
    );
    xml +=
        &a.array("Int32", "fragment", 1, &fragment.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>());
    xml.push_str("</PointData>\n<CellData Scalars=\"bond_state\">\n");
    let kappa = std::iter::repeat_n(0.0, n).chain(bonds.iter().map(|b| b.2));
    xml += &a.array("Float64", "kappa", 1, &f64s(kappa));
    let cell_state: Vec<u8> = std::iter::repeat_n(-1i8, n).chain(state).map(|v| v as u8).collect();
    xml += &a.array("Int8", "bond_state", 1, &cell_state);
    xml.push_str("</CellData>\n<Points>\n");
    xml += &a.array("Float64", "", 3, &f64s(s.x.iter().flatten().copied()));
    xml.push_str("</Points>\n<Verts>\n");
    xml += &a.array("Int64", "connectivity", 1, &i64s(0..n as i64));
    xml += &a.array("Int64", "offsets", 1, &i64s(1..=n as i64));
    xml.push_str("</Verts>\n<Lines>\n");
    xml += &a.array("Int64", "connectivity", 1, &i64s(bonds.iter().flat_map(|b| [b.0 as i64, b.1 as i64])));
    xml += &a.array("Int64", "offsets", 1, &i64s((1..=nb as i64).map(|k| 2 * k)));
    xml.push_str("</Lines>\n");
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"{nb}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
    )
    .into_bytes();
    out.extend_from_slice(xml.as_bytes());
    out.extend_from_slice(b"</Piece>\n</PolyData>\n<AppendedData encoding=\"raw\">\n_");
    out.extend_from_slice(&a.bytes);
    out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    out
}

/// Writes `snapshots` of a specimen of diameters `d` (mm) and masses `m` (g) whose cured bonds are `bonds` as
/// `<dir>/<stem>_NNNN.vtp` and the index `<dir>/<stem>.pvd`; returns the index.
pub fn write_series(
    dir: &Path,
    stem: &str,
    snapshots: &[Snapshot],
    (d, m): (&[f64], &[f64]),
    bonds: &[Bond],
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let Some(first) = snapshots.first() else {
        return Err(Error::invalid("vtk-every-ms", "no snapshots", "a run that took at least one"));
    };
    let mut files = Vec::with_capacity(snapshots.len());
    for (k, s) in snapshots.iter().enumerate() {
        let name = format!("{stem}_{k:04}.vtp");
        let path = dir.join(&name);
        let bytes = frame(s, first, (d, m), bonds);
        write_atomically(&path, |f| f.write_all(&bytes).map_err(|e| Error::io(&path, e)))?;
        files.push((s.t_ms, name));
    }
    write_index(dir, stem, &files)
}

/// Writes the index `<dir>/<stem>.pvd` of the series' files (time in ms, file name in `dir`);
/// returns its path.
pub fn write_index(dir: &Path, stem: &str, files: &[(f64, String)]) -> Result<PathBuf> {
    let mut index = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, name) in files {
        index.push_str(&format!("<DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{name}\"/>\n"));
    }
    index.push_str("</Collection>\n</VTKFile>\n");
    let path = dir.join(format!("{stem}.pvd"));
    write_atomically(&path, |f| f.write_all(index.as_bytes()).map_err(|e| Error::io(&path, e)))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn appended_arrays_carry_their_byte_count_and_offsets_point_at_it() {
        let mut a = Appended::default();
        let x = a.array("Float64", "x", 1, &f64s([1.5, -2.0].into_iter()));
        let y = a.array("Int64", "y", 1, &i64s([7].into_iter()));
        assert!(x.contains("offset=\"0\"") && y.contains("offset=\"24\""));
        assert_eq!(&a.bytes[..8], &16u64.to_le_bytes());
        assert_eq!(&a.bytes[8..16], &1.5f64.to_le_bytes());
        assert_eq!(&a.bytes[24..32], &8u64.to_le_bytes());
    }
}
