//! `vspec bench pour`: the standard pour workload, for side-by-side comparison with LIGGGHTS.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use vspec::bench::pour::{self, PourLaw, PourParams};

/// `vspec bench …`
#[derive(Subcommand)]
pub enum BenchCommand {
    /// The pour workload of shared/bench (RESULTS.md there): 2–8 mm spheres fall into a
    /// 100 × 100 mm box.
    Pour(PourArgs),
    /// Neighbour-search scaling: hierarchical linked cells on N spheres of size ratio 8
    /// (2–16 mm), cost per particle at each N.
    Grid(GridArgs),
}

/// Arguments of `vspec bench grid`.
#[derive(Args)]
pub struct GridArgs {
    /// Particle counts, comma-separated
    #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 100_000, 1_000_000])]
    n: Vec<usize>,
    /// Size ratio d_max/d_min (d_min = 2 mm)
    #[arg(long, default_value_t = 8.0)]
    ratio: f64,
    /// Verlet skin, mm
    #[arg(long, default_value_t = 0.5)]
    skin_mm: f64,
    /// Builds per N (the fastest counts)
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Worker threads
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Print JSON: [{n, d_min_mm, d_max_mm, pairs, pairs_per_particle, build_s, ns_per_particle}]
    #[arg(long)]
    json: bool,
}

/// Arguments of `vspec bench pour`; defaults are the workload's values in g–mm–ms.
#[derive(Args)]
pub struct PourArgs {
    /// Initial state from the workload's data/init_N.txt (id d x y z in metres); without it the
    /// same distribution is generated with --n particles
    #[arg(long, value_name = "FILE")]
    init: Option<PathBuf>,
    /// Particles to generate (without --init)
    #[arg(long, default_value_t = 10_000)]
    n: usize,
    /// Steps
    #[arg(long, default_value_t = 20_000)]
    steps: u64,
    /// Normal law
    #[arg(long, value_enum, default_value_t = LawArg::Hooke)]
    law: LawArg,
    /// Worker threads (0: rayon's default, RAYON_NUM_THREADS or the number of CPUs)
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Normal stiffness k_n, N/mm
    #[arg(long, default_value_t = 5.0)]
    kn: f64,
    /// Tangential stiffness k_t, N/mm [default: 2/7 k_n]
    #[arg(long)]
    kt: Option<f64>,
    /// Absolute normal damping c_n, g/ms (= kg/s)
    #[arg(long, default_value_t = 0.3)]
    cn: f64,
    /// Friction coefficient μ
    #[arg(long, default_value_t = 0.5)]
    mu: f64,
    /// Time step, ms
    #[arg(long, default_value_t = 9.424e-3)]
    dt_ms: f64,
    /// Verlet skin, mm
    #[arg(long, default_value_t = 0.5)]
    skin_mm: f64,
    /// Force scale k of --law volume, MPa
    #[arg(long, default_value_t = 5.0)]
    k_mpa: f64,
    /// Normal damping γ⊥ of --law volume, 1/ms
    #[arg(long, default_value_t = 20.0)]
    gamma_n: f64,
    /// Seed of the generated state
    #[arg(long, default_value_t = 20_240_601)]
    seed: u64,
    /// Side of the square box, mm
    #[arg(long, default_value_t = 100.0)]
    box_mm: f64,
    /// Largest diameter of a generated state, mm (the smallest is 2 mm: 16 gives the size
    /// ratio 8 workload)
    #[arg(long, default_value_t = 8.0)]
    d_max_mm: f64,
    /// Write the final state to this file in the workload's text format (id diameter x y z vx
    /// vy vz, SI units, 17 digits), for its postproc.py
    #[arg(long, value_name = "FILE")]
    dump: Option<PathBuf>,
    /// Print JSON: {n, steps, loop_s, particle_steps_per_s, rebuilds, peak_rss_mib,
    /// kib_per_particle, z95_mm, phi_core, contacts_per_particle, ke_per_particle_mj,
    /// max_rel_overlap, p999_rel_overlap, state_sha256}
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum LawArg {
    /// Linear spring–dashpot, as LIGGGHTS hooke/stiffness.
    Hooke,
    /// The paper's volume law.
    Volume,
}

/// Runs `vspec bench …`.
pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Pour(a) => pour_cmd(a),
        BenchCommand::Grid(a) => grid_cmd(a),
    }
}

fn grid_cmd(a: GridArgs) -> Result<ExitCode> {
    if !(a.ratio.is_finite() && a.ratio >= 1.0) {
        anyhow::bail!("ratio = {}: expected a size ratio ≥ 1", a.ratio);
    }
    if let Some(&bad) = a.n.iter().find(|&&n| n == 0) {
        anyhow::bail!("n = {bad}: expected at least one particle");
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build().context("thread pool")?;
    let rows: Vec<_> =
        a.n.iter()
            .map(|&n| pool.install(|| vspec::bench::grid::run(n, a.ratio, a.skin_mm, a.repeats, 1)))
            .collect();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!("{:>10}  {:>8}  {:>10}  {:>10}  {:>12}", "N", "d mm", "pairs/N", "build s", "ns/particle");
        for r in &rows {
            println!(
                "{:>10}  {:>3.0}–{:<4.0}  {:>10.2}  {:>10.4}  {:>12.0}",
                r.n, r.d_min_mm, r.d_max_mm, r.pairs_per_particle, r.build_s, r.ns_per_particle
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn pour_cmd(a: PourArgs) -> Result<ExitCode> {
    let baseline = pour::memory_kib("VmRSS:").unwrap_or(0);
    let p = PourParams {
        n: a.n,
        steps: a.steps,
        kn_n_per_mm: a.kn,
        kt_n_per_mm: a.kt.unwrap_or(a.kn * 2.0 / 7.0),
        cn_g_per_ms: a.cn,
        mu: a.mu,
        dt_ms: a.dt_ms,
        skin_mm: a.skin_mm,
        seed: a.seed,
        box_mm: a.box_mm,
        keep_state: a.dump.is_some(),
        law: match a.law {
            LawArg::Hooke => PourLaw::Hooke,
            LawArg::Volume => PourLaw::Volume { k_mpa: a.k_mpa, gamma_n_per_ms: a.gamma_n },
        },
        ..PourParams::default()
    };
    if p.n == 0 && a.init.is_none() {
        anyhow::bail!("n = 0: expected at least one particle");
    }
    if !(a.d_max_mm.is_finite() && a.d_max_mm >= 2.0) {
        anyhow::bail!("d-max-mm = {}: expected a largest diameter ≥ 2 mm", a.d_max_mm);
    }
    if !(p.box_mm.is_finite() && p.box_mm > 0.0) {
        anyhow::bail!("box-mm = {}: expected a box side > 0 mm", p.box_mm);
    }
    let initial = match &a.init {
        Some(path) => pour::read_init(path)?,
        None => pour::generate(p.n, p.box_mm, a.d_max_mm, p.seed),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build().context("thread pool")?;
    let steps = p.steps;
    let bar = crate::progress::Progress::new("bench pour", steps, a.json);
    let mut progress = |k: u64| bar.set(k, "steps");
    let run = pool.install(|| pour::run(initial, &p, &mut progress))?;
    drop(bar);
    if let Some(path) = &a.dump {
        pour::write_state(path, &run.state)?;
    }
    let report = run.report;
    // The peak of the stepping loop: the dump and the measures afterwards are not the engine's.
    let peak = report.peak_rss_kib;
    let peak_rss_mib = peak as f64 / 1024.0;
    let kib_per_particle = peak.saturating_sub(baseline) as f64 / report.n as f64;
    if a.json {
        let mut v = serde_json::to_value(&report)?;
        v["peak_rss_mib"] = serde_json::json!(peak_rss_mib);
        v["kib_per_particle"] = serde_json::json!(kib_per_particle);
        v["threads"] = serde_json::json!(pool.current_num_threads());
        v["law"] = serde_json::json!(match a.law {
            LawArg::Hooke => "hooke",
            LawArg::Volume => "volume",
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let r = &report;
        println!(
            "pour: {} particles, {} steps ({:.4} ms simulated) on {} thread(s)",
            r.n,
            r.steps,
            r.steps as f64 * p.dt_ms,
            pool.current_num_threads()
        );
        println!(
            "loop {:.2} s: {:.3e} particle-steps/s; {} neighbour-list builds",
            r.loop_s, r.particle_steps_per_s, r.rebuilds
        );
        println!(
            "memory: peak RSS {peak_rss_mib:.1} MiB, {kib_per_particle:.3} KiB per particle above the baseline"
        );
        println!(
            "bed: z95 = {:.2} mm, φ_core = {:.4}, {:.2} contacts per particle, KE {:.3e} mJ per particle, max overlap {:.3} r",
            r.z95_mm, r.phi_core, r.contacts_per_particle, r.ke_per_particle_mj, r.max_rel_overlap
        );
        println!("state sha256 {}", r.state_sha256);
    }
    Ok(ExitCode::SUCCESS)
}
