//! `vspec spall1d`: the paper's 1D spall model.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde::Deserialize;
use serde_json::json;
use vspec::report::spacetime::{self, SpacetimeStyle};
use vspec::spall1d::{self, AfterRamp, BondLaw, Spall1dParams, Spall1dResult};
use vspec::store::parquet::{Column, ColumnData, write_table};

/// Arguments of `vspec spall1d`.
#[derive(Args)]
pub struct Spall1dArgs {
    #[command(flatten)]
    model: Spall1dModel,
    /// Read parameters from a TOML file with the same names as the flags (`length-mm = 200`);
    /// flags given on the command line win.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Write series.parquet and spacetime.png into this directory (created if needed).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON object instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Match the model to a stored 3D spall result (E from --e-mpa, else from its wave speed;
    /// σ_max from --sigma-max-mpa, else the specimen's tension result; the same length, density,
    /// loading and end time) and print both side by side
    #[arg(long = "match", value_name = "RESULT_ID")]
    match_id: Option<String>,
}

/// The model's parameters as flags and as config-file keys. Unset means Table 1's default.
#[derive(Args, Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
struct Spall1dModel {
    /// Initial length of the bar L0, mm [default: 200]
    #[arg(long, value_name = "MM")]
    length_mm: Option<f64>,
    /// Bar diameter d, mm [default: 50]
    #[arg(long, value_name = "MM")]
    diameter_mm: Option<f64>,
    /// Density ρ, g/mm³ [default: 0.0024]
    #[arg(long, value_name = "G_PER_MM3")]
    density: Option<f64>,
    /// Modulus of elasticity E, MPa [default: 37000]
    #[arg(long, value_name = "MPA")]
    e_mpa: Option<f64>,
    /// Tensile strength σ_max, MPa; must be below E [default: 4.1]
    #[arg(long, value_name = "MPA")]
    sigma_max_mpa: Option<f64>,
    /// Dissipation coefficient δ between neighbouring segments, g/ms [default: 10]
    #[arg(long, value_name = "G_PER_MS")]
    delta: Option<f64>,
    /// Number of segments N, at least 2 [default: 200]
    #[arg(long, value_name = "N")]
    n: Option<i64>,
    /// Time step Δt, ms; must be below the stability limit 2/ω_max [default: 0.00025]
    #[arg(long, value_name = "MS")]
    dt_ms: Option<f64>,
    /// Simulated time, ms [default: 7]
    #[arg(long, value_name = "MS")]
    t_end_ms: Option<f64>,
    /// Duration of the velocity ramp of the leftmost segment, ms; 0 is a step [default: 0.355]
    #[arg(long, value_name = "MS")]
    ramp_ms: Option<f64>,
    /// Velocity reached at the end of the ramp, mm/ms (= m/s) [default: 3]
    #[arg(long, value_name = "MM_PER_MS")]
    v_mm_per_ms: Option<f64>,
    /// What the driven segment does after the ramp [default: release]
    #[arg(long, value_name = "WHAT")]
    after_ramp: Option<AfterRampArg>,
    /// Let a broken contact that overlaps again be intact again (the paper's purely geometric
    /// reading) [default: false]
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    rebond: Option<bool>,
    /// Sampling interval of series.parquet and spacetime.png, ms [default: 0.01]
    #[arg(long, value_name = "MS")]
    every_ms: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum AfterRampArg {
    /// Released: segment 1 moves freely after the ramp.
    Release,
    /// Held: segment 1 keeps the final velocity, like a glued piston.
    Hold,
}

/// `first.field.or(second.field)` for every field.
macro_rules! merge {
    ($first:expr, $second:expr; $($f:ident),*) => {
        Spall1dModel { $($f: $first.$f.or($second.$f)),* }
    };
}

impl Spall1dModel {
    /// These values where set, else those of `other`.
    fn or(self, other: Self) -> Self {
        merge!(self, other; length_mm, diameter_mm, density, e_mpa, sigma_max_mpa, delta, n,
            dt_ms, t_end_ms, ramp_ms, v_mm_per_ms, after_ramp, rebond, every_ms)
    }

    fn params(&self) -> Result<Spall1dParams> {
        let d = Spall1dParams::default();
        let n = match self.n {
            None => d.n,
            Some(n) if n >= 2 => n as usize,
            Some(n) => bail!("n = {n}: expected an integer ≥ 2"),
        };
        Ok(Spall1dParams {
            length_mm: self.length_mm.unwrap_or(d.length_mm),
            diameter_mm: self.diameter_mm.unwrap_or(d.diameter_mm),
            density_g_per_mm3: self.density.unwrap_or(d.density_g_per_mm3),
            e_mpa: self.e_mpa.unwrap_or(d.e_mpa),
            sigma_max_mpa: self.sigma_max_mpa.unwrap_or(d.sigma_max_mpa),
            delta_g_per_ms: self.delta.unwrap_or(d.delta_g_per_ms),
            n,
            dt_ms: self.dt_ms.unwrap_or(d.dt_ms),
            t_end_ms: self.t_end_ms.unwrap_or(d.t_end_ms),
            ramp_ms: self.ramp_ms.unwrap_or(d.ramp_ms),
            v_mm_per_ms: self.v_mm_per_ms.unwrap_or(d.v_mm_per_ms),
            after_ramp: match self.after_ramp {
                None => d.after_ramp,
                Some(AfterRampArg::Release) => AfterRamp::Release,
                Some(AfterRampArg::Hold) => AfterRamp::Hold,
            },
            bond_law: if self.rebond.unwrap_or(false) { BondLaw::Rebond } else { d.bond_law },
        })
    }
}

/// Reads a TOML config; errors are one line with the file, the line and the key's text.
fn read_config(path: &Path) -> Result<Spall1dModel> {
    let text = vspec::files::read_text(path, "config")?;
    toml::from_str(&text).map_err(|e| {
        let (line, source) = match e.span() {
            Some(span) => {
                let line = text[..span.start].matches('\n').count() + 1;
                (line, text.lines().nth(line - 1).unwrap_or("").trim().to_string())
            }
            None => (0, String::new()),
        };
        anyhow::anyhow!("config {}:{line}: {} (`{source}`)", path.display(), e.message().trim())
    })
}

/// Runs `vspec spall1d`.
pub fn run(root: &Path, args: Spall1dArgs) -> Result<std::process::ExitCode> {
    if let Some(id) = &args.match_id {
        return run_matched(root, id, &args);
    }
    let model = match &args.config {
        Some(path) => args.model.or(read_config(path)?),
        None => args.model,
    };
    let params = model.params()?;
    let every_ms = model.every_ms.unwrap_or(0.01);
    let result = spall1d::simulate(&params, args.out.as_ref().map(|_| every_ms))?;
    let written = match &args.out {
        Some(dir) => Some(write_outputs(dir, &params, &result)?),
        None => None,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&spall1d_json(&params, &result, written.as_ref()))?);
    } else {
        print_summary(&params, &result, written.as_ref());
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `vspec spall1d --match RESULT_ID`: the 1D model beside a 3D spall result.
fn run_matched(root: &Path, given: &str, args: &Spall1dArgs) -> Result<std::process::ExitCode> {
    let store = crate::open_existing_store(root)?;
    let id = store.resolve(given)?;
    let m = vspec::runner::match_1d(&store, &id, args.model.sigma_max_mpa, args.model.e_mpa)?;
    let r = spall1d::simulate(&m.params, None)?;
    let (s3, p) = (&m.spall, &m.params);
    let first1 = r.cracks.first();
    let side = json!({
        "result": id,
        "sigma_max_source": m.sigma_source,
        "e_source": m.e_source,
        "params_1d": {
            "length_mm": p.length_mm, "diameter_mm": p.diameter_mm, "density_g_per_mm3": p.density_g_per_mm3,
            "e_mpa": p.e_mpa, "sigma_max_mpa": p.sigma_max_mpa, "delta_g_per_ms": p.delta_g_per_ms,
            "n": p.n, "dt_ms": p.dt_ms, "t_end_ms": p.t_end_ms, "ramp_ms": p.ramp_ms, "v_mm_per_ms": p.v_mm_per_ms,
        },
        "wave_speed_mm_per_ms": {"3d": s3.wave_speed_mm_per_ms, "1d": r.constants.c_mm_per_ms},
        "first_crack_mm": {"3d": s3.first_crack_mm, "1d": first1.map(|c| c.x_mm)},
        "first_crack_ms": {"3d": s3.first_crack_ms, "1d": first1.map(|c| c.t_ms)},
        "fragments": {"3d": s3.fragments.len(), "1d": r.large_fragments()},
        "cracks_mm": {"3d": s3.crack_positions_mm, "1d": r.cracks.iter().map(|c| c.x_mm).collect::<Vec<_>>()},
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&side)?);
        return Ok(std::process::ExitCode::SUCCESS);
    }
    println!("3D spall result {} beside the 1D model (paper §2) matched to it", &id[..12]);
    println!(
        "  1D: L0 {:.1} mm, d {:.1} mm, ρ {:.4e} g/mm³, E {:.2} MPa (from the {}), σ_max {:.4} MPa (from {}), δ {:.3} g/ms, N {}, Δt {:.3e} ms",
        p.length_mm,
        p.diameter_mm,
        p.density_g_per_mm3,
        p.e_mpa,
        m.e_source,
        p.sigma_max_mpa,
        m.sigma_source,
        p.delta_g_per_ms,
        p.n,
        p.dt_ms
    );
    let opt = |v: Option<f64>, digits: usize| v.map_or("none".to_string(), |x| format!("{x:.digits$}"));
    println!("  {:<28} {:>12} {:>12}", "", "3D", "1D");
    println!(
        "  {:<28} {:>12.1} {:>12.1}",
        "wave speed, m/s",
        s3.wave_speed_mm_per_ms.unwrap_or(f64::NAN),
        r.constants.c_mm_per_ms
    );
    println!(
        "  {:<28} {:>12} {:>12}",
        "first crack, mm from the end",
        opt(s3.first_crack_mm, 1),
        opt(first1.map(|c| c.x_mm), 1)
    );
    println!(
        "  {:<28} {:>12} {:>12}",
        "first crack, ms",
        opt(s3.first_crack_ms, 4),
        opt(first1.map(|c| c.t_ms), 4)
    );
    println!("  {:<28} {:>12} {:>12}", "fragments", s3.fragments.len(), r.large_fragments());
    Ok(std::process::ExitCode::SUCCESS)
}

/// Writes series.parquet and spacetime.png; returns their paths.
fn write_outputs(dir: &Path, params: &Spall1dParams, r: &Spall1dResult) -> Result<[PathBuf; 2]> {
    std::fs::create_dir_all(dir).with_context(|| format!("--out {}", dir.display()))?;
    let series = r.series.as_ref().context("no series was sampled")?;
    let parquet = dir.join("series.parquet");
    write_table(
        &parquet,
        &[
            Column { name: "t_ms", data: ColumnData::F64(&series.t_ms) },
            Column { name: "segment", data: ColumnData::U32(&series.segment) },
            Column { name: "x_mm", data: ColumnData::F64(&series.x_mm) },
            Column { name: "v_mm_per_ms", data: ColumnData::F64(&series.v_mm_per_ms) },
            Column { name: "strain", data: ColumnData::F64(&series.strain) },
        ],
        &[("vspec.table", "spall1d/series")],
    )?;
    let png = dir.join("spacetime.png");
    let eps_max = params.sigma_max_mpa / params.e_mpa;
    let style = SpacetimeStyle {
        title: "spall1d: strain over position and time",
        quantity: "strain",
        width: 1000,
        height: 800,
        tension_full: eps_max,
        compression_full: 2.0 * eps_max,
    };
    spacetime::draw(&png, series, params.n, r.constants.a_mm, &r.cracks, &style)?;
    Ok([parquet, png])
}

fn spall1d_json(p: &Spall1dParams, r: &Spall1dResult, written: Option<&[PathBuf; 2]>) -> serde_json::Value {
    let c = &r.constants;
    json!({
        "constants": {
            "lambda0": c.lambda0,
            "a_mm": c.a_mm,
            "m_s_g": c.m_s_g,
            "f_max_n": c.f_max_n,
            "k_n_per_mm": c.k_n_per_mm,
            "c_mm_per_ms": c.c_mm_per_ms,
            "dt_crit_ms": c.dt_crit_ms,
            "area_mm2": c.area_mm2,
            "s0_mm": c.s0_mm,
            "omega_max_per_ms": c.omega_max_per_ms,
        },
        "params": {
            "length_mm": p.length_mm,
            "diameter_mm": p.diameter_mm,
            "density_g_per_mm3": p.density_g_per_mm3,
            "e_mpa": p.e_mpa,
            "sigma_max_mpa": p.sigma_max_mpa,
            "delta_g_per_ms": p.delta_g_per_ms,
            "n": p.n,
            "dt_ms": p.dt_ms,
            "t_end_ms": p.t_end_ms,
            "ramp_ms": p.ramp_ms,
            "v_mm_per_ms": p.v_mm_per_ms,
            "after_ramp": match p.after_ramp { AfterRamp::Release => "release", AfterRamp::Hold => "hold" },
            "rebond": p.bond_law == BondLaw::Rebond,
        },
        "steps": r.steps,
        "t_end_ms": r.t_end_ms,
        "fragments": r.fragments.len(),
        "large_fragments": r.large_fragments(),
        "fragment_sizes": r.fragments.iter().map(|f| f.segments).collect::<Vec<_>>(),
        "fragment_velocities_mm_per_ms": r.fragments.iter().map(|f| f.velocity_mm_per_ms).collect::<Vec<_>>(),
        "cracks": r.cracks.iter().map(|k| json!({"bond": k.bond, "x_mm": k.x_mm, "t_ms": k.t_ms})).collect::<Vec<_>>(),
        "momentum_end_g_mm_per_ms": r.momentum_end,
        "energy_end_mj": r.energy_end_mj,
        "files": written.map(|w| json!({"series": w[0], "spacetime": w[1]})),
    })
}

fn print_summary(p: &Spall1dParams, r: &Spall1dResult, written: Option<&[PathBuf; 2]>) {
    let c = &r.constants;
    println!(
        "spall1d: N = {} segments, L0 = {} mm, d = {} mm, ρ = {} g/mm³, E = {} MPa, σ_max = {} MPa, δ = {} g/ms",
        p.n, p.length_mm, p.diameter_mm, p.density_g_per_mm3, p.e_mpa, p.sigma_max_mpa, p.delta_g_per_ms
    );
    println!(
        "constants: λ0 = {:.6e}, a = {:.6} mm, m_S = {:.6} g, F_max = {:.2} N, k = {:.5e} N/mm, c = {:.2} mm/ms",
        c.lambda0, c.a_mm, c.m_s_g, c.f_max_n, c.k_n_per_mm, c.c_mm_per_ms
    );
    println!(
        "time step: Δt = {} ms = {:.3} Δt_crit (Δt_crit = 2/ω_max = {:.5e} ms); {} steps to t = {} ms",
        p.dt_ms,
        p.dt_ms / c.dt_crit_ms,
        c.dt_crit_ms,
        r.steps,
        r.t_end_ms
    );
    let after = match p.after_ramp {
        AfterRamp::Release => "then released",
        AfterRamp::Hold => "then held",
    };
    println!(
        "loading: segment 0 ramped linearly to {} mm/ms within {} ms, {after}",
        p.v_mm_per_ms, p.ramp_ms
    );
    println!("cracks: {}", r.cracks.len());
    for k in &r.cracks {
        println!("  bond {:>4} at x = {:7.2} mm from the loaded end, t = {:.5} ms", k.bond, k.x_mm, k.t_ms);
    }
    let sizes: Vec<String> = r.fragments.iter().map(|f| f.segments.to_string()).collect();
    let speeds: Vec<String> = r.fragments.iter().map(|f| format!("{:.3}", f.velocity_mm_per_ms)).collect();
    println!(
        "fragments at t = {} ms: {} ({} large, i.e. with at least 5 % of the segments)",
        r.t_end_ms,
        r.fragments.len(),
        r.large_fragments()
    );
    println!("  sizes (segments, from the loaded end): {}", sizes.join(" / "));
    println!("  velocities (mm/ms): {}", speeds.join(" / "));
    if let Some([series, png]) = written {
        println!("wrote {} and {}", series.display(), png.display());
    }
}
