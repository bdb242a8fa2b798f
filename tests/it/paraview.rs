//! ParaView series of load cases (docs/LOAD_CASES.md, "ParaView series"), read back with VTK's
//! own reader (the `vtk` wheel, which `.ci/run` installs): every particle a point with a vertex
//! cell, every bond of the cured specimen a line, and the bonds the series shows broken at its
//! end exactly the result's stored broken bonds.

use std::process::Command;

use serde_json::Value;

use crate::{TINY_AGGREGATE, tempdir, vspec, vspec_json};

const READ: &str = r#"
import sys, json, glob
import vtk
from vtk.util.numpy_support import vtk_to_numpy as arr
d = sys.argv[1]
r = vtk.vtkXMLPolyDataReader()
out = []
for f in sorted(glob.glob(d + "/*.vtp")):
    r.SetFileName(f); r.Update(); o = r.GetOutput()
    p, c = o.GetPointData(), o.GetCellData()
    lines = arr(o.GetLines().GetConnectivityArray()).reshape(-1, 2)
    state = arr(c.GetArray("bond_state"))
    n = o.GetNumberOfPoints()
    out.append({
        "points": n, "verts": o.GetNumberOfVerts(), "lines": o.GetNumberOfLines(),
        "binary": open(f, "rb").read().find(b'format="appended"') > 0,
        "arrays": sorted(p.GetArrayName(k) for k in range(p.GetNumberOfArrays())),
        "broken_sum": int(arr(p.GetArray("broken_bonds")).sum()),
        "broken_lines": sorted([int(a), int(b)] for (a, b), s in zip(lines, state[n:]) if s == 0),
        "vertex_state": sorted(set(int(s) for s in state[:n])),
        "kappa_max": float(arr(c.GetArray("kappa")).max()),
        "disp_max": float(abs(arr(p.GetArray("displacement_mm"))).max()),
        "fragments": sorted(set(int(x) for x in arr(p.GetArray("fragment")))),
    })
pvd = open(glob.glob(d + "/*.pvd")[0]).read()
print(json.dumps({"frames": out, "datasets": pvd.count("<DataSet")}))
"#;

#[test]
fn a_load_case_writes_a_paraview_series_that_vtk_reads_back() {
    let required = std::env::var("VSPEC_REQUIRE_VTK").is_ok_and(|v| v == "1");
    let has = Command::new("python3").args(["-c", "import vtk"]).status().is_ok_and(|s| s.success());
    if !has {
        assert!(!required, "VSPEC_REQUIRE_VTK=1 but python3 cannot import vtk (pip install vtk)");
        eprintln!("skipped: python3 has no vtk (.ci/run installs it)");
        return;
    }
    let dir = tempdir();
    let d = dir.path();
    let agg = vspec_json(d, &TINY_AGGREGATE);
    let packed =
        vspec_json(d, &["pack", "--aggregate", agg["id"].as_str().unwrap(), "--formwork", "cube:30"]);
    let cured = vspec_json(d, &["cure", packed["id"].as_str().unwrap(), "--material", "C30/37"]);
    let (n, bonds) = (cured["count"].as_u64().unwrap(), cured["contacts_after"].as_u64().unwrap());
    std::fs::write(d.join("tension.toml"), "kind = \"tension\"\n").unwrap();
    let r = vspec_json(
        d,
        &[
            "load",
            cured["id"].as_str().unwrap(),
            "--case",
            "tension.toml",
            "--vtk-every-ms",
            "0.01",
            "--vtk-dir",
            "series",
        ],
    );
    assert_eq!(r["vtk"], "series/tension.pvd");
    let out =
        Command::new("python3").args(["-c", READ, d.join("series").to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len() as u64, r["vtk_frames"].as_u64().unwrap());
    assert_eq!(v["datasets"].as_u64(), Some(frames.len() as u64));
    assert!(frames.len() >= 3);
    for f in frames {
        assert_eq!(
            (f["points"].as_u64(), f["verts"].as_u64(), f["lines"].as_u64()),
            (Some(n), Some(n), Some(bonds))
        );
        assert_eq!(f["binary"], true);
        assert_eq!(f["vertex_state"], serde_json::json!([-1]));
        assert_eq!(
            f["arrays"],
            serde_json::json!([
                "broken_bonds",
                "diameter_mm",
                "displacement_mm",
                "fragment",
                "velocity_mm_per_ms"
            ])
        );
        // Each broken bond counts at both its particles.
        let broken = f["broken_lines"].as_array().unwrap().len() as u64;
        assert_eq!(f["broken_sum"].as_u64(), Some(2 * broken));
        assert!(f["kappa_max"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(frames[0]["disp_max"], 0.0);
    assert_eq!(frames[0]["broken_lines"], serde_json::json!([]));
    // At the start the pieces are those the cured specimen's bonds hold together, counted here
    // from its stored contacts.
    let out = vspec(d, &["export", cured["id"].as_str().unwrap(), "--table", "contacts", "--csv", "-"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let mut parent: Vec<usize> = (0..n as usize).collect();
    fn root(p: &mut Vec<usize>, i: usize) -> usize {
        if p[i] == i {
            i
        } else {
            let r = root(p, p[i]);
            p[i] = r;
            r
        }
    }
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[2].parse::<f64>().unwrap() > 0.0 {
            let (a, b) = (root(&mut parent, f[0].parse().unwrap()), root(&mut parent, f[1].parse().unwrap()));
            parent[a] = b;
        }
    }
    let pieces = (0..n as usize).filter(|&i| root(&mut parent, i) == i).count();
    assert_eq!(frames[0]["fragments"].as_array().unwrap().len(), pieces);
    // The bonds broken at the end are the result's, as stored.
    let out = vspec(d, &["export", r["id"].as_str().unwrap(), "--table", "broken", "--csv", "-"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let stored: Vec<Vec<u64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    let last = frames.last().unwrap();
    let mut shown: Vec<Vec<u64>> = serde_json::from_value(last["broken_lines"].clone()).unwrap();
    shown.sort();
    let mut stored = stored;
    stored.sort();
    assert_eq!(shown, stored);
    assert_eq!(stored.len() as u64, r["broken"].as_u64().unwrap());
}
