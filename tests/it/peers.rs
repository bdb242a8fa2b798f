//! The same physics as the peers (BENCHMARKS.md, "The same physics"): a small pour of the shared
//! workload settles like LIGGGHTS's, and the peers' lower contact counts of earlier comparisons
//! came from their six-digit dumps. The peer figures are stored in tests/data/peers/ (five
//! LIGGGHTS 3.8.0 realizations, the deck and analysis they came from described there).

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use crate::tempdir;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// 2 × overlapping pairs / n of a state (centres, radii), by brute force.
fn contacts(x: &[[f64; 3]], r: &[f64]) -> f64 {
    let mut c = 0usize;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let d2: f64 = (0..3).map(|k| (x[i][k] - x[j][k]).powi(2)).sum();
            c += usize::from(d2 < (r[i] + r[j]).powi(2));
        }
    }
    2.0 * c as f64 / x.len() as f64
}

/// A dump of `vspec bench pour --dump` (id d x y z vx vy vz, SI) as centres and radii, each
/// number passed through `round`.
fn read_dump(path: &Path, round: &dyn Fn(f64) -> f64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let text = std::fs::read_to_string(path).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|w| round(w.parse().unwrap())).collect())
        .collect();
    (rows.iter().map(|r| [r[2], r[3], r[4]]).collect(), rows.iter().map(|r| 0.5 * r[1]).collect())
}

#[test]
fn a_small_pour_settles_like_liggghts_and_six_digit_dumps_lose_its_light_contacts() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/peers");
    let peers: Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("pour-n2000-box40.liggghts.json")).unwrap())
            .unwrap();
    let init = data.join("pour-n2000-box40.init.txt");
    let dir = tempdir();
    let runs = peers["runs"].as_array().unwrap();
    // The same five realizations (time steps 1e-6 apart) as the peer's: a bed's figures vary
    // from one to the next, so medians are compared.
    let children: Vec<_> = runs
        .iter()
        .enumerate()
        .map(|(k, run)| {
            let dump = dir.path().join(format!("final-{k}.txt"));
            Command::new(env!("CARGO_BIN_EXE_vspec"))
                .args([
                    "bench",
                    "pour",
                    "--init",
                    init.to_str().unwrap(),
                    "--box-mm",
                    "40",
                    "--steps",
                    "30000",
                ])
                .args(["--threads", "1", "--dt-ms", run["dt_ms"].as_str().unwrap(), "--json", "--dump"])
                .arg(&dump)
                .output()
                .unwrap()
        })
        .collect();
    let ours: Vec<Value> = children
        .iter()
        .map(|o| {
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            serde_json::from_slice(&o.stdout).unwrap()
        })
        .collect();
    let med = |rows: &[Value], key: &str| median(rows.iter().map(|r| r[key].as_f64().unwrap()).collect());
    let (z, z_peer) = (med(&ours, "contacts_per_particle"), med(runs, "contacts_per_particle"));
    assert!((z / z_peer - 1.0).abs() < 0.02, "contacts per particle {z} vs LIGGGHTS {z_peer}");
    let (p, p_peer) = (med(&ours, "p999_rel_overlap"), med(runs, "p999_rel_overlap"));
    assert!((p / p_peer - 1.0).abs() < 0.10, "99.9th-percentile overlap {p} vs {p_peer}");
    // The largest overlap is one extreme: LIGGGHTS's own five span 0.0091–0.0170.
    let (m, m_peer) = (med(&ours, "max_rel_overlap"), med(runs, "max_rel_overlap"));
    assert!((m / m_peer - 1.0).abs() < 0.25, "largest overlap {m} vs {m_peer}");
    // z95 of a 45 mm bed of up to 8 mm spheres: LIGGGHTS's five span 0.7 %.
    let (h, h_peer) = (med(&ours, "z95_mm"), med(runs, "z95_mm"));
    assert!((h / h_peer - 1.0).abs() < 0.01, "z95 {h} vs {h_peer} mm");
    let (phi, phi_peer) = (med(&ours, "phi_core"), med(runs, "phi_core"));
    assert!((phi - phi_peer).abs() < 0.005, "phi_core {phi} vs {phi_peer}");
    for o in &ours {
        assert!(o["ke_per_particle_mj"].as_f64().unwrap() < 1e-6, "settled: {o}");
    }

    // The dump holds the state the figures came from; rounded to six significant digits, as a
    // LAMMPS/LIGGGHTS `dump custom` writes by default (%g), its light contacts (overlaps of
    // tens of nanometres) are lost: the bed seems to have 5 % fewer.
    let full = read_dump(&dir.path().join("final-0.txt"), &|v| v);
    let z_full = contacts(&full.0, &full.1);
    assert!((z_full - ours[0]["contacts_per_particle"].as_f64().unwrap()).abs() < 1e-9);
    let six = read_dump(&dir.path().join("final-0.txt"), &|v| format!("{v:.5e}").parse().unwrap());
    let z_six = contacts(&six.0, &six.1);
    assert!(z_six < 0.96 * z_full, "six digits keep {z_six} of {z_full} contacts per particle");
}
