//! Protocols free of scale (docs/ENGINE.md, "Scale-free protocols"): raising the material
//! stiffness k by 10⁴ leaves the default protocol's step counts and its dimensionless results
//! where they were, because every duration is in wave transits, the tangential spring and the
//! damping are fractions of each contact's bond stiffness and critical damping, and the loading
//! rate is a number of transits per bond strain.

use std::path::Path;

use serde_json::Value;

use crate::{TINY_AGGREGATE, tempdir, vspec_json};

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"))
}

/// The 203-sphere B8 cube (cut 4 mm, `cube:30`, seed 3), packed: its id.
fn tiny_packed(d: &Path) -> String {
    let agg = vspec_json(d, &TINY_AGGREGATE);
    let packed = vspec_json(
        d,
        &["pack", "--aggregate", agg["id"].as_str().unwrap(), "--formwork", "cube:30", "--seed", "3"],
    );
    packed["id"].as_str().unwrap().to_string()
}

/// Cures `packed` with `k_mpa`, then runs compression and tension with their defaults.
fn cure_and_load(d: &Path, packed: &str, k_mpa: &str) -> (Value, Value, Value) {
    let cured = vspec_json(d, &["cure", packed, "--k-mpa", k_mpa]);
    let id = cured["id"].as_str().unwrap().to_string();
    let run = |kind: &str| {
        let file = d.join(format!("{kind}.toml"));
        std::fs::write(&file, format!("kind = \"{kind}\"\n")).unwrap();
        vspec_json(d, &["load", &id, "--case", file.to_str().unwrap()])
    };
    (cured, run("compression"), run("tension"))
}

#[test]
fn raising_k_by_ten_thousand_keeps_the_steps_and_the_dimensionless_results() {
    let dir = tempdir();
    let d = dir.path();
    let packed = tiny_packed(d);
    let packed = packed.as_str();
    let (c1, p1, t1) = cure_and_load(d, packed, "1000");
    let (c2, p2, t2) = cure_and_load(d, packed, "1e7");
    // The time step shrinks as k^(−1/2), and so does every duration.
    let dt_ratio = num(&c1, "dt_ms") / num(&c2, "dt_ms");
    assert!((dt_ratio / 100.0 - 1.0).abs() < 1e-9, "dt ratio {dt_ratio}");
    for (a, b, what) in [(&c1, &c2, "cure"), (&p1, &p2, "compression"), (&t1, &t2, "tension")] {
        let ratio = num(b, "steps") / num(a, "steps");
        assert!((0.75..=1.25).contains(&ratio), "{what}: {} vs {} steps", a["steps"], b["steps"]);
    }
    // Stresses and moduli scale with k; strains, ν and strength ratios do not.
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    // Tension peaks sharply. Compression on 203 spheres has a plateau of ±5 % stress jumps, on
    // which the highest sample lies anywhere (3.7 % or 4.9 % gauge strain), so its strain at
    // the peak is no measure of scale.
    let (e1, e2) = (num(&t1, "strain_at_peak"), num(&t2, "strain_at_peak"));
    assert!(rel(e1, e2) < 0.1, "tension: ε at peak {e1} vs {e2}");
    for (a, b, what) in [(&p1, &p2, "compression"), (&t1, &t2, "tension")] {
        let (n1, n2) = (num(a, "poisson_ratio"), num(b, "poisson_ratio"));
        assert!((n1 - n2).abs() < 0.03, "{what}: ν {n1} vs {n2}");
        let (s1, s2) =
            (num(a, "peak_stress_mpa") / num(a, "e_mpa"), num(b, "peak_stress_mpa") / num(b, "e_mpa"));
        assert!(rel(s1, s2) < 0.05, "{what}: f/E {s1} vs {s2}");
    }
    let ratio = |p: &Value, t: &Value| num(p, "peak_stress_mpa") / num(t, "peak_stress_mpa");
    assert!(
        rel(ratio(&p1, &t1), ratio(&p2, &t2)) < 0.05,
        "f_c/f_t {} vs {}",
        ratio(&p1, &t1),
        ratio(&p2, &t2)
    );
}

#[test]
fn a_small_kappa_keeps_its_bonds_when_the_packing_first_stiffens_without_friction() {
    // A bond at rest overlaps √(2κ/3) d (2.6e-4 d at κ = 1e-7); the 50 MPa packing's
    // self-weight overlaps are about ten times that. Bonded there, most of the weakly loaded
    // bonds open as the material stiffens and the bed springs back; stiffened first (without
    // friction) to the k at which its overlaps are a bond's, the packing keeps its contacts.
    let dir = tempdir();
    let d = dir.path();
    let packed = tiny_packed(d);
    let packed = packed.as_str();
    let usual = vspec_json(d, &["cure", packed]);
    let small = ["cure", packed, "--k-mpa", "1e6", "--kappa", "1e-7"];
    let cured = vspec_json(d, &small);
    // The bonding k follows the rule k_pack (s95 / √(2κ/3))².
    let rest = (2.0f64 * 1e-7 / 3.0).sqrt();
    let want = 50.0 * (num(&cured, "overlap_95") / rest).powi(2);
    assert!((num(&cured, "bond_k_mpa") / want - 1.0).abs() < 1e-9, "{cured}");
    assert!(num(&cured, "bond_k_mpa") > 1000.0, "{cured}");
    let lost = num(&cured, "contacts_lost") / (num(&cured, "contacts_after") + num(&cured, "contacts_lost"));
    assert!(lost < 0.1, "lost share {lost}: {cured}");
    assert_eq!(cured["keeps_shape"], true, "{cured}");
    assert!(num(&cured, "contacts_after") > 0.85 * num(&usual, "contacts_after"), "{cured} vs {usual}");
    // Bonded at the packing's k instead, a third or more of the bonds break.
    let soft = vspec_json(d, &[&small[..], &["--bond-k-mpa", "50"]].concat());
    let lost_soft =
        num(&soft, "contacts_lost") / (num(&soft, "contacts_after") + num(&soft, "contacts_lost"));
    assert!(lost_soft > 0.3, "lost share {lost_soft}: {soft}");
}

#[test]
fn the_front_in_a_stiff_bar_runs_at_its_bar_speed() {
    // A B8 cylinder (cut 4 mm) 36 mm across filled to 100 mm, cured stiff (k 1e8 MPa, κ 1e-7:
    // E of the order of 10⁴ MPa, fronts of a few km/s), driven by the paper's ramp. The front
    // must pass the gauges at about the bar speed √(E/ρ_eff), E from the gauges in tension.
    let dir = tempdir();
    let d = dir.path();
    let pack =
        ["pack", "--grading", "B8", "--cut-mm", "4", "--formwork", "cylinder:36", "--height-mm", "100"];
    let packed = vspec_json(d, &pack);
    let cured = vspec_json(d, &["cure", packed["id"].as_str().unwrap(), "--k-mpa", "1e8", "--kappa", "1e-7"]);
    let id = cured["id"].as_str().unwrap();
    let run = |name: &str, body: &str| {
        let file = d.join(format!("{name}.toml"));
        std::fs::write(&file, body).unwrap();
        vspec_json(d, &["load", id, "--case", file.to_str().unwrap()])
    };
    let tension = run("tension", "kind = \"tension\"\n");
    let spall = run("spall", "kind = \"spall\"\nt_end_ms = 0.1\n");
    let bar = (num(&tension, "e_mpa") / num(&spall, "rho_eff_g_per_mm3")).sqrt();
    let front = num(&spall["spall"], "wave_speed_mm_per_ms");
    assert!(bar > 1000.0, "a stiff bar: {bar} mm/ms");
    // Measured 0.79 here (0.96 on the 200 × 50 mm cylinder of docs/VALIDATION.md, "Fig. 4 in
    // its regime"); the detector this replaced read 1.6.
    assert!((front / bar - 1.0).abs() < 0.25, "front {front} mm/ms against √(E/ρ) = {bar} mm/ms");
}
