use super::*;

#[test]
fn the_chain_wave_speed_and_the_bond_strain_have_their_closed_forms() {
    // Equal spheres: c₀ = d √(k_b/m) = √(3 k √(8κ/3) / ρ) whatever d (docs/REFERENCE.md §6).
    let p = CureParams::default();
    let rho = 2.65e-3;
    let want = (3.0 * p.k_mpa * (8.0 * p.kappa / 3.0).sqrt() / rho).sqrt();
    for d in [2.0, 8.0] {
        let m = rho * std::f64::consts::PI * d * d * d / 6.0;
        let c = p.wave_speed_mm_per_ms(&[d], &[m]);
        assert!((c / want - 1.0).abs() < 1e-12, "d {d}: {c} vs {want} mm/ms");
    }
    assert!((want - 136.0).abs() < 1.0, "{want}");
    assert!((p.bond_strain() - (2e-4f64 / 3.0).sqrt()).abs() < 1e-15);
    // Raising k by 10⁴ shortens the step and the transit alike, by 100.
    let stiff = CureParams { k_mpa: 1e7, ..p };
    let (d, m) = ([4.0, 6.0], [0.0888, 0.2997]);
    let dt_ratio = p.dt_ms(&d, &m) / stiff.dt_ms(&d, &m);
    let transit_ratio = p.transit_ms(30.0, &d, &m) / stiff.transit_ms(30.0, &d, &m);
    assert!((dt_ratio / 100.0 - 1.0).abs() < 1e-12 && (transit_ratio / 100.0 - 1.0).abs() < 1e-12);
    // The overlap bound follows √κ.
    assert!((CureParams { kappa: 1e-6, ..p }.law().s_max - 0.005).abs() < 1e-15);
}
