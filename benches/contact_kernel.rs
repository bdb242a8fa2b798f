//! Micro-benchmarks of the contact kernel: the normal laws alone, and whole engine steps on a
//! settled-density pour. Run with `cargo bench --bench contact_kernel`.

use std::hint::black_box;
use std::time::Instant;

use vspec::bench::pour::{self, PourParams};
use vspec::dem::{ContactGeom, HookeLaw, NormalLaw, VolumeLaw};

/// Nanoseconds per call of `law.force` over a sweep of overlaps.
fn per_force<L: NormalLaw>(law: &L, calls: usize) -> f64 {
    let start = Instant::now();
    let mut sum = 0.0;
    for k in 0..calls {
        let h = 1e-3 * (k % 1000) as f64 / 1000.0 + 1e-6;
        let g = ContactGeom {
            h,
            dist: 3.0 - h,
            inv_dist: 1.0 / (3.0 - h),
            ri: 1.0,
            rj: 2.0,
            m_eff: 0.01,
            vn: -0.1,
            kappa: 0.0,
            kb: 0.0,
            c_crit: 0.0,
        };
        sum += law.force(black_box(&g));
    }
    black_box(sum);
    start.elapsed().as_secs_f64() * 1e9 / calls as f64
}

fn main() {
    let calls = 20_000_000;
    let volume = VolumeLaw { k_mpa: 5.0, gamma_n_per_ms: 20.0, s_max: 0.05, ..Default::default() };
    let hooke = HookeLaw { kn_n_per_mm: 5.0, cn_g_per_ms: 0.3 };
    println!("volume law force: {:.2} ns/call", per_force(&volume, calls));
    println!("hooke law force:  {:.2} ns/call", per_force(&hooke, calls));
    // Whole steps: 5,000 generated pour particles, 3,000 steps (free fall into first contacts).
    let p = PourParams { n: 5_000, steps: 3_000, ..PourParams::default() };
    let init = pour::generate(p.n, p.box_mm, 8.0, p.seed);
    let r = pour::run(init, &p, &mut |_| {}).expect("pour runs").report;
    println!(
        "pour {} particles x {} steps: {:.1} ns per particle-step ({:.3e} particle-steps/s)",
        r.n,
        r.steps,
        1e9 / r.particle_steps_per_s,
        r.particle_steps_per_s
    );
}
