//! Physics tests of the 1D chain: conservation laws, wave speed, the stability limit and the
//! quasi-static strength, each against a closed-form expectation.

use super::*;

/// Table 1 constants for `n` segments.
fn constants(n: usize) -> ChainConstants {
    let p = Spall1dParams { n, ..Default::default() };
    ChainConstants::new(&p)
}

/// A free chain (no driven ends) of `n` segments.
fn free_chain(n: usize, delta: f64, dt_over_crit: f64, law: BondLaw) -> Chain {
    let c = constants(n);
    Chain::new(c, n, delta, dt_over_crit * c.dt_crit_ms, law, None, None)
}

/// A chain at rest whose first segment is kicked to `v0` mm/ms.
fn kicked(n: usize, dt_over_crit: f64, v0: f64) -> Chain {
    let mut chain = free_chain(n, 0.0, dt_over_crit, BondLaw::Unbreakable);
    let mut v = vec![0.0; n];
    v[0] = v0;
    chain.set_velocities(&v);
    chain
}

#[test]
fn momentum_is_conserved_to_round_off_with_free_ends_while_bonds_break() {
    let n = 200;
    let mut chain = free_chain(n, 10.0, 0.9, BondLaw::BreakOnce);
    // A rough, deterministic velocity field with a net drift: strong enough to break bonds.
    let v0: Vec<f64> = (0..n).map(|i| 1.0 + 2.0 * ((i * 7919) % 13) as f64 / 13.0).collect();
    chain.set_velocities(&v0);
    let p0 = chain.momentum();
    let scale: f64 = chain.constants().m_s_g * v0.iter().map(|v| v.abs()).sum::<f64>();
    for _ in 0..20_000 {
        chain.step();
    }
    assert!(!chain.cracks().is_empty(), "the test must exercise breaking");
    let dp = (chain.momentum() - p0).abs();
    assert!(dp <= 1e-12 * scale, "momentum changed by {dp:e} of {p0}");
}

/// Energy over `steps` steps of a single-segment kick without damping or breaking.
fn kick_energy(dt_over_crit: f64, steps: usize) -> Vec<f64> {
    let mut chain = kicked(200, dt_over_crit, 1.0);
    let mut e = vec![chain.energy()];
    for _ in 0..steps {
        chain.step();
        e.push(chain.energy());
    }
    e
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Largest relative deviation of the energy from its initial value, and the drift: the mean of
/// the second half of the run minus the mean of the first half, relative to the initial value.
fn deviation_and_drift(e: &[f64]) -> (f64, f64) {
    let e0 = e[0];
    let max_dev = e.iter().map(|x| (x - e0).abs() / e0).fold(0.0, f64::max);
    let (first, second) = e[1..].split_at(e.len() / 2);
    (max_dev, (mean(second) - mean(first)).abs() / e0)
}

#[test]
fn energy_stays_bounded_without_drift_when_undamped_and_unbreakable() {
    // Störmer–Verlet is symplectic: the measured energy oscillates about the true one by O(Δt²)
    // and does not drift. Halving Δt must cut the oscillation about fourfold.
    let (dev_half, drift_half) = deviation_and_drift(&kick_energy(0.5, 10_000));
    let (dev_quarter, drift_quarter) = deviation_and_drift(&kick_energy(0.25, 20_000));
    let (dev_09, drift_09) = deviation_and_drift(&kick_energy(0.9, 10_000));
    assert!(dev_half < 0.1 && dev_09 < 0.5, "deviations {dev_half}, {dev_09}");
    let order = dev_half / dev_quarter;
    assert!((3.0..5.0).contains(&order), "deviation ratio for Δt/2: {order}");
    for drift in [drift_half, drift_quarter, drift_09] {
        assert!(drift < 2e-3, "energy drifts by {drift}");
    }
}

#[test]
fn the_stability_limit_is_sharp() {
    // Just below 2/ω_max the undamped chain stays bounded; just above, the top mode explodes.
    let e = kick_energy(0.98, 20_000);
    let worst = e.iter().fold(0.0, |m: f64, x| m.max(*x));
    assert!(worst < 10.0 * e[0], "0.98 Δt_crit: energy grew to {worst} from {}", e[0]);
    let e = kick_energy(1.02, 2_000);
    let last = *e.last().unwrap();
    // A NaN (overflow) counts as exploded too.
    assert!(last.is_nan() || last > 1e6 * e[0], "1.02 Δt_crit: energy only reached {last}");
}

#[test]
fn a_kicks_front_reaches_the_far_end_after_l0_over_c() {
    let n = 200;
    let mut chain = kicked(n, 0.25, 1.0);
    let c = *chain.constants();
    let transit = 200.0 / c.c_mm_per_ms;
    let mut far = Vec::new();
    while chain.t_ms() < 1.5 * transit {
        chain.step();
        far.push((chain.t_ms(), chain.v()[n - 1]));
    }
    // The front's time: when the far end first reaches half its first (largest) peak.
    let peak = far.iter().map(|(_, v)| *v).fold(0.0, f64::max);
    let arrival = far.iter().find(|(_, v)| *v >= 0.5 * peak).unwrap().0;
    let err = (arrival - transit).abs() / transit;
    assert!(err < 0.02, "arrival {arrival} ms vs L0/c = {transit} ms");
}

#[test]
fn a_slow_pull_breaks_the_chain_at_f_max_with_hookes_law_up_to_it() {
    let n = 20;
    let c = constants(n);
    let p = Spall1dParams::default();
    let fixed = VelocityProgram { v_mm_per_ms: 0.0, ramp_ms: 0.0, after: AfterRamp::Hold };
    let pull = VelocityProgram { v_mm_per_ms: 0.002, ramp_ms: 1.0, after: AfterRamp::Hold };
    let dt = 0.5 * c.dt_crit_ms;
    let mut chain = Chain::new(c, n, 200.0, dt, BondLaw::BreakOnce, Some(fixed), Some(pull));
    let length0 = chain.x()[n - 1] - chain.x()[0];
    let (mut peak, mut stretch_at_peak) = (0.0_f64, 0.0);
    while chain.cracks().is_empty() {
        let reaction = chain.bond_tension_n(0);
        if reaction > peak {
            peak = reaction;
            stretch_at_peak = chain.x()[n - 1] - chain.x()[0] - length0;
        }
        chain.step();
        assert!(chain.t_ms() < 30.0, "no break by 30 ms");
    }
    assert!((peak - c.f_max_n).abs() / c.f_max_n < 0.01, "peak {peak} N vs F_max {} N", c.f_max_n);
    // Elongation at break: ε_max·L0 = λ0 (N−1) a (eqs 6–7).
    let eps_max_l0 = p.sigma_max_mpa / p.e_mpa * p.length_mm;
    assert!((stretch_at_peak - eps_max_l0).abs() / eps_max_l0 < 0.01, "stretch {stretch_at_peak} mm");
    // Hooke's law over the whole bar: σ = E ε, with σ = reaction/A and ε = elongation/L0.
    let stress = peak / c.area_mm2;
    let strain = stretch_at_peak / p.length_mm;
    assert!((stress / (p.e_mpa * strain) - 1.0).abs() < 0.01);
}

#[test]
fn a_broken_contact_only_pushes_unless_rebonding_is_asked_for() {
    let c = constants(2);
    // Break a two-segment chain, then push the halves gently back together.
    let touch_again = |law| {
        let mut chain = Chain::new(c, 2, 10.0, 0.5 * c.dt_crit_ms, law, None, None);
        chain.set_velocities(&[-1.0, 1.0]); // 4.7 mJ of kinetic energy against 0.45 mJ to break
        while chain.cracks().is_empty() {
            chain.step();
        }
        chain.set_velocities(&[0.01, -0.01]);
        let (mut rebonded, mut max_pull_while_broken, mut touched) = (false, 0.0_f64, false);
        for _ in 0..20_000 {
            chain.step();
            let o = chain.x()[0] + c.a_mm - chain.x()[1];
            touched |= o > 0.0;
            rebonded |= chain.intact()[0];
            if !chain.intact()[0] {
                max_pull_while_broken = max_pull_while_broken.max(chain.bond_strain(0).unwrap_or(0.0));
            }
        }
        assert!(touched, "the halves never met again");
        assert!(max_pull_while_broken <= 0.0, "a broken contact pulled");
        rebonded
    };
    assert!(!touch_again(BondLaw::BreakOnce), "a broken bond came back");
    assert!(touch_again(BondLaw::Rebond), "--rebond: an overlapping contact is intact again");
}

#[test]
fn the_ramp_drags_the_whole_bar_to_the_reference_momentum() {
    // docs/REFERENCE.md §1.7: reading A gives a total chain momentum of 3029.6 g·mm/ms at the end of
    // the ramp (mean velocity 3.21 mm/ms; the rigid-bar value would be m V = 2827).
    let p = Spall1dParams::default();
    let c = p.validate().unwrap();
    let mut chain = Chain::from_params(&p, c);
    let ramp_steps = (p.ramp_ms / p.dt_ms).round() as u64;
    for _ in 0..ramp_steps {
        chain.step();
    }
    let momentum = chain.momentum();
    assert!((momentum - 3029.6).abs() / 3029.6 < 2e-4, "momentum {momentum}");
}

#[test]
fn series_holds_every_segment_at_every_sample() {
    let p = Spall1dParams { t_end_ms: 0.1, ..Default::default() };
    let r = simulate(&p, Some(0.01)).unwrap();
    let s = r.series.unwrap();
    assert_eq!(s.samples(p.n), 11);
    assert_eq!(s.t_ms.len(), 11 * p.n);
    assert!((s.t_ms[10 * p.n] - 0.1).abs() < 1e-12);
    assert_eq!(s.segment[p.n - 1], (p.n - 1) as u32);
}

#[test]
fn the_driven_segment_is_released_on_the_first_step_that_starts_after_the_ramp() {
    // Table 1's ramp: 1420 steps of 2.5e-4 ms. docs/SPALL1D.md, "The release step".
    let p = VelocityProgram { v_mm_per_ms: 3.0, ramp_ms: 0.355, after: AfterRamp::Release };
    let dt = 0.00025;
    let step = |n: u64| p.during(n as f64 * dt, (n + 1) as f64 * dt);
    assert_eq!(step(0), Some(3.0 * dt / 0.355));
    assert!((step(1419).unwrap() - 3.0).abs() < 1e-12, "the step to T ends at V");
    assert_eq!(step(1420), Some(3.0), "the step that starts at T is driven and ends at V");
    assert_eq!(step(1421), None, "the step from T + Δt is free");
    // A rounding of n·Δt just above T does not move the release: 3550 × 1e-4 > 0.355 in binary.
    let (n, fine) = (3550_u32, 0.0001);
    assert!(f64::from(n) * fine > 0.355);
    assert_eq!(p.during(f64::from(n) * fine, f64::from(n + 1) * fine), Some(3.0));
    // Held, it stays at V; a ramp of 0 released is a kick: V at t = 0, free from the first step.
    let held = VelocityProgram { after: AfterRamp::Hold, ..p };
    assert_eq!(held.during(1.0, 1.0 + dt), Some(3.0));
    let kick = VelocityProgram { ramp_ms: 0.0, ..p };
    assert_eq!(kick.at(0.0), Some(3.0));
    assert_eq!(kick.during(0.0, dt), None);
}
