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

#[cfg(test)]
mod tests {
    use super::*;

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
