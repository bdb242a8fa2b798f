//! `vspec bench pour` (the standard pour workload, for side-by-side comparison with LIGGGHTS),
//! `grid` and `cured` (the cured material, against Yade's CPM).

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use vspec::bench::pour::{self, PourLaw, PourParams};
use vspec::load::Case;
use vspec::runner::{self, bench as cured, bench::CuredBench};

/// `vspec bench …`
#[derive(Subcommand)]
pub enum BenchCommand {
    /// The pour workload of shared/bench (RESULTS.md there): 2–8 mm spheres fall into a
    /// 100 × 100 mm box.
    Pour(PourArgs),
    /// Neighbour-search scaling: hierarchical linked cells on N spheres of size ratio 8
    /// (2–16 mm), cost per particle at each N.
    Grid(GridArgs),
    /// The cured material: a specimen drawn, poured and cured as a named concrete (stored, so a
    /// second run reuses it), then a load case, each stage timed; the load case always runs and
    /// is not stored. Default: the 150 mm B16 cube (cut 2 mm, 40,119 spheres) as C30/37 in
    /// compression.
    Cured(CuredArgs),
}

/// Arguments of `vspec bench cured`.
#[derive(Args)]
pub struct CuredArgs {
    /// Grading curve (a DIN 1045-2 name such as B16, or any `vspec aggregate --grading` form)
    #[arg(long, default_value = "B16")]
    grading: String,
    /// Cut-off, mm: aggregate below it goes to the mortar
    #[arg(long, default_value_t = 2.0)]
    cut_mm: f64,
    /// Formwork poured into (any `vspec pack --formwork` form)
    #[arg(long, default_value = "cube:150")]
    formwork: String,
    /// Volume the aggregate is drawn for at φ 0.70 of all aggregate: cube:A, box:WxDxH or
    /// cylinder:DxH, mm [default: the formwork's]
    #[arg(long, value_name = "SHAPE")]
    fill: Option<String>,
    /// Seed of the draw
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Seed of the pour
    #[arg(long, default_value_t = 1)]
    pack_seed: u64,
    /// Material: a stored material's id, or a name calibrated in the store or shipped
    #[arg(long, default_value = "C30/37")]
    material: String,
    /// Load case: compression or tension (the calibration's: lubricated platens at 5 transits
    /// per bond strain to 90 % of the peak or 5 bond strains past it; lubricated grips at 150 to
    /// 50 %), or a case file
    #[arg(long, default_value = "compression")]
    case: String,
    /// Worker threads of the whole run (the results are the same for any number)
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Make (or find) the specimen and stop: no load case
    #[arg(long)]
    specimen_only: bool,
    /// Print JSON: {spheres, bonds, formwork, aggregate, material, pack: {id, stored, steps, wall_s}, cure:
    /// {…}, case, load_steps, load_s, particle_steps_per_s, bond_steps_per_s, dt_ms,
    /// peak_stress_mpa, strain_at_peak, e_mpa, broken, ended_by, total_s, threads} (without the
    /// load's keys with --specimen-only)
    #[arg(long)]
    json: bool,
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
    /// Print JSON: {n, steps, loop_s, split_s, particle_steps_per_s, rebuilds, peak_rss_mib,
    /// kib_per_particle, z95_mm, phi_core, contacts_per_particle, ke_per_particle_mj,
    /// max_rel_overlap, p999_rel_overlap, state_sha256, threads, glibc_tunables, law}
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

/// Runs `vspec bench …` (`root`: the store of `bench cured`).
pub fn run(root: &Path, cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Pour(a) => pour_cmd(a),
        BenchCommand::Grid(a) => grid_cmd(a),
        BenchCommand::Cured(a) => cured_cmd(root, a),
    }
}

/// One progress bar at a time: a stage's first report replaces the last stage's bar, and a stage
/// the store had shows none.
struct StageBar(RefCell<Option<(&'static str, crate::progress::Progress)>>);

impl StageBar {
    fn set(&self, stage: &'static str, done: f64, message: &str) {
        let mut current = self.0.borrow_mut();
        if current.as_ref().map(|c| c.0) != Some(stage) {
            *current = None;
            *current = Some((stage, crate::progress::Progress::fraction(&format!("bench cured: {stage}"))));
        }
        if let Some((_, bar)) = current.as_ref() {
            bar.set_fraction(done, message);
        }
    }
}

fn cured_cmd(root: &Path, a: CuredArgs) -> Result<ExitCode> {
    let case = match a.case.as_str() {
        "compression" | "tension" => {
            let (tension, compression) = runner::calibration::cases()?;
            if a.case == "tension" { tension } else { compression }
        }
        file => Case::read(Path::new(file))?,
    };
    let b = CuredBench {
        grading: a.grading,
        cut_mm: a.cut_mm,
        formwork: a.formwork,
        fill: a.fill,
        seed: a.seed,
        pack_seed: a.pack_seed,
        material: a.material,
        case,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build().context("thread pool")?;
    let mut store = crate::open_store(root)?;
    let r = pool.install(|| {
        let bar = StageBar(RefCell::new(None));
        let mut pack = |p: &vspec::pack::Progress| {
            bar.set("pack", p.inserted as f64 / p.total.max(1) as f64, &crate::pack::pour_message(p))
        };
        let mut cure = |p: &vspec::cure::Progress| {
            let message = format!("{} t = {:.2}/{:.2} ms, {} bonds", p.phase, p.t_ms, p.total_ms, p.bonds);
            bar.set("cure", p.t_ms / p.total_ms.max(1e-12), &message)
        };
        let mut load = |p: &vspec::load::Progress| {
            let message =
                format!("strain {:.3} ‰, stress {:.4} MPa", 1000.0 * p.sample.strain, p.sample.stress_mpa);
            bar.set("load", p.fraction, &message)
        };
        cured::run(
            &mut store,
            &b,
            !a.specimen_only,
            cured::Progress { pack: &mut pack, cure: &mut cure, load: &mut load },
        )
    })?;
    if a.json {
        let mut v = serde_json::to_value(&r)?;
        v["threads"] = serde_json::json!(pool.current_num_threads());
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    let made = |s: &cured::StageTime| if s.stored { " (stored: the time it took when made)" } else { "" };
    let sp = &r.specimen;
    println!("bench cured: {} of {} spheres, {} bonds, {}", sp.formwork, sp.spheres, sp.bonds, sp.material);
    println!("pack {:>9.1} s, {:>8} steps{}", sp.pack.wall_s, sp.pack.steps, made(&sp.pack));
    println!("cure {:>9.1} s, {:>8} steps{}", sp.cure.wall_s, sp.cure.steps, made(&sp.cure));
    if let Some(l) = &r.load {
        println!(
            "{} {:.1} s, {} steps of {:.3e} ms on {} thread(s): {:.3e} particle-steps/s, {:.3e} bond-steps/s",
            l.case,
            l.load_s,
            l.load_steps,
            l.dt_ms,
            pool.current_num_threads(),
            l.particle_steps_per_s,
            l.bond_steps_per_s
        );
        let or_nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        println!(
            "peak {:.3} MPa at strain {:.3} ‰, E {:.0} MPa; {} bonds broken; ended by {}",
            or_nan(l.peak_stress_mpa),
            1000.0 * or_nan(l.strain_at_peak),
            or_nan(l.e_mpa),
            l.broken,
            l.ended_by
        );
    }
    println!("total {:.1} s", r.total_s);
    Ok(ExitCode::SUCCESS)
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
        v["glibc_tunables"] = serde_json::json!(std::env::var("GLIBC_TUNABLES").ok());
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
