//! Legacy VTK output for ParaView: particles as points with their diameter and id, for the
//! glyph filter (sphere glyphs scaled by `diameter_mm`, scale factor 1).

use std::io::Write;
use std::path::Path;

use crate::files::write_atomically;
use crate::{Error, Result};

/// Writes spheres (centres `x` in mm, diameters `d` in mm, ids in order) as a legacy ASCII VTK
/// polydata file, via a temporary file renamed into place.
pub fn write_spheres(path: &Path, title: &str, x: &[[f64; 3]], d: &[f64]) -> Result<()> {
    let mut text = String::with_capacity(64 * x.len() + 256);
    let title: String = title.chars().filter(|c| !c.is_control()).take(200).collect();
    text.push_str(&format!(
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA\nPOINTS {} double\n",
        x.len()
    ));
    for p in x {
        text.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
    }
    text.push_str(&format!("VERTICES {} {}\n", x.len(), 2 * x.len()));
    for k in 0..x.len() {
        text.push_str(&format!("1 {k}\n"));
    }
    text.push_str(&format!("POINT_DATA {}\nSCALARS diameter_mm double 1\nLOOKUP_TABLE default\n", x.len()));
    for v in d {
        text.push_str(&format!("{v:?}\n"));
    }
    text.push_str("SCALARS id int 1\nLOOKUP_TABLE default\n");
    for k in 0..x.len() {
        text.push_str(&format!("{k}\n"));
    }
    write_atomically(path, |f| f.write_all(text.as_bytes()).map_err(|e| Error::io(path, e)))
}

/// One frame of a time series: its time (ms), the centres (mm) and a per-particle flag (1: the
/// particle has lost a bond).
pub type Frame = (f64, Vec<[f64; 3]>, Vec<u8>);

/// Writes a ParaView time series: one XML PolyData file per frame, `<stem>_NNNN.vtp` in `dir`,
/// with point data `diameter_mm` and `broken`, and the index `<stem>.pvd` (open it in ParaView,
/// then Glyph: sphere, scale by `diameter_mm`, factor 1; colour by `broken`). Returns the index.
pub fn write_series(dir: &Path, stem: &str, frames: &[Frame], d: &[f64]) -> Result<std::path::PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut files = Vec::with_capacity(frames.len());
    for (k, (t, x, broken)) in frames.iter().enumerate() {
        let name = format!("{stem}_{k:04}.vtp");
        let mut text = String::with_capacity(80 * x.len() + 512);
        text.push_str(&format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n <PolyData>\n  <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n   <Points>\n    <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
            x.len()
        ));
        for p in x {
            text.push_str(&format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]));
        }
        text.push_str("    </DataArray>\n   </Points>\n   <PointData Scalars=\"diameter_mm\">\n    <DataArray type=\"Float64\" Name=\"diameter_mm\" format=\"ascii\">\n");
        for v in d {
            text.push_str(&format!("{v:?}\n"));
        }
        text.push_str("    </DataArray>\n    <DataArray type=\"UInt8\" Name=\"broken\" format=\"ascii\">\n");
        for b in broken {
            text.push_str(&format!("{b}\n"));
        }
        text.push_str("    </DataArray>\n   </PointData>\n  </Piece>\n </PolyData>\n</VTKFile>\n");
        let path = dir.join(&name);
        write_atomically(&path, |f| f.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))?;
        files.push((*t, name));
    }
    super::paraview::write_index(dir, stem, &files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_series_has_one_file_per_frame_and_an_index_with_the_times() {
        let dir = tempfile::tempdir().unwrap();
        let x = vec![[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]];
        let frames = vec![(0.5, x.clone(), vec![0, 0]), (1.25, x, vec![0, 1])];
        let index = write_series(dir.path(), "run", &frames, &[2.0, 2.0]).unwrap();
        let pvd = std::fs::read_to_string(&index).unwrap();
        assert!(
            pvd.contains("timestep=\"0.5\"")
                && pvd.contains("timestep=\"1.25\"")
                && pvd.contains("run_0001.vtp")
        );
        let f1 = std::fs::read_to_string(dir.path().join("run_0001.vtp")).unwrap();
        assert!(f1.contains("NumberOfPoints=\"2\"") && f1.contains("Name=\"broken\""));
        let broken = f1.split("Name=\"broken\" format=\"ascii\">\n").nth(1).unwrap();
        assert!(broken.starts_with("0\n1\n"));
    }

    #[test]
    fn the_file_lists_every_point_with_its_diameter_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.vtk");
        let x = [[0.0, 1.5, 2.0], [1e-3, -4.0, 7.25]];
        write_spheres(&path, "two", &x, &[2.0, 3.5]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[4], "POINTS 2 double");
        let back: Vec<f64> = lines[6].split(' ').map(|v| v.parse().unwrap()).collect();
        assert_eq!(back, vec![0.001, -4.0, 7.25]);
        let at = lines.iter().position(|l| l.starts_with("SCALARS diameter_mm")).unwrap();
        assert_eq!((lines[at + 2], lines[at + 3]), ("2.0", "3.5"));
        assert!(!crate::files::temporary_for(&path).exists());
    }
}
