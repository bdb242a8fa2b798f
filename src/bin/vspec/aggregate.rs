//! `vspec aggregate`: draw an aggregate set, or perturb a stored one, and store it.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};
use vspec::aggregate::{AggregateParams, Convention, Fill};
use vspec::grading::{GradingCurve, Within};
use vspec::objects::aggregate::AggregateMeta;
use vspec::runner::{self, Stored};

/// Arguments of `vspec aggregate`.
#[derive(Args)]
pub struct AggregateArgs {
    /// Grading curve: DIN 1045-2 name (A8 … C32), fuller:DMAX[:Q], funk-dinger:DMIN:DMAX:Q, or a
    /// .toml/.csv file [default: B16]
    #[arg(long, value_name = "CURVE", conflicts_with = "from")]
    grading: Option<String>,
    /// Cut-off, mm: aggregate below it goes to the mortar [default: 2]
    #[arg(long, value_name = "MM", conflicts_with = "from")]
    cut_mm: Option<f64>,
    /// Volume to fill: cube:A, box:WxDxH or cylinder:DxH, in mm
    #[arg(long, value_name = "SHAPE", required_unless_present_any = ["volume_mm3", "from"], conflicts_with_all = ["volume_mm3", "from"])]
    fill: Option<String>,
    /// Volume to fill, mm³ (instead of --fill)
    #[arg(long, value_name = "MM3", conflicts_with = "from")]
    volume_mm3: Option<f64>,
    /// Aggregate volume fraction φ, counted as --convention says [default: 0.70]
    #[arg(long, value_name = "PHI", conflicts_with = "from")]
    phi: Option<f64>,
    /// What φ counts: all aggregate (the part below the cut goes to mortar) or only the spheres
    #[arg(long, value_enum, default_value_t = ConventionArg::Total, conflicts_with = "from")]
    convention: ConventionArg,
    /// Shape of the size distribution inside a sieve class
    #[arg(long, value_enum, default_value_t = WithinArg::Loguniform, conflicts_with = "from")]
    within: WithinArg,
    /// Exponent q of --within fuller
    #[arg(long, value_name = "Q", default_value_t = 0.5, conflicts_with = "from")]
    within_q: f64,
    /// Particle density, g/mm³ [default: 2.65e-3]
    #[arg(long, value_name = "G_PER_MM3", conflicts_with = "from")]
    density: Option<f64>,
    /// Seed of the random draw (or of the perturbation, with --from)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Perturb the stored aggregate ID instead of drawing: every diameter is scaled by
    /// (1 + PCT/100·u), u uniform in [−1, 1)
    #[arg(long, value_name = "ID", requires = "perturb")]
    from: Option<String>,
    /// Size of the perturbation, % (with --from)
    #[arg(long, value_name = "PCT", requires = "from")]
    perturb: Option<f64>,
    /// Print JSON: {id, already_stored, count, volume_mm3, sieve: [{sieve_mm, target_pct, achieved_pct}], …}
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum ConventionArg {
    /// φ counts all aggregate; the part below the cut goes to the mortar.
    Total,
    /// φ counts only the spheres.
    Spheres,
}

#[derive(Clone, Copy, ValueEnum)]
enum WithinArg {
    /// Passing linear in log d inside a class.
    Loguniform,
    /// Fuller-shaped inside a class, exponent --within-q.
    Fuller,
    /// Passing linear in d inside a class.
    Linear,
}

fn params(args: &AggregateArgs) -> Result<(AggregateParams, String)> {
    let grading = GradingCurve::resolve(args.grading.as_deref().unwrap_or("B16"))?;
    let (volume_mm3, fill) = match (&args.fill, args.volume_mm3) {
        (Some(spec), _) => (Fill::parse(spec)?.volume_mm3(), spec.clone()),
        (None, Some(v)) => (v, format!("{v} mm³")),
        (None, None) => bail!("fill: expected --fill cube:A|box:WxDxH|cylinder:DxH or --volume-mm3 V"),
    };
    let p = AggregateParams {
        grading,
        cut_mm: args.cut_mm.unwrap_or(2.0),
        volume_mm3,
        phi: args.phi.unwrap_or(0.70),
        convention: match args.convention {
            ConventionArg::Total => Convention::Total,
            ConventionArg::Spheres => Convention::Spheres,
        },
        within: match args.within {
            WithinArg::Loguniform => Within::LogUniform,
            WithinArg::Fuller => Within::Fuller { q: args.within_q },
            WithinArg::Linear => Within::Linear,
        },
        density_g_per_mm3: args.density.unwrap_or(2.65e-3),
        seed: args.seed,
    };
    p.validate()?;
    Ok((p, fill))
}

/// The JSON report of a stored aggregate: the sieve analysis at the top level plus id, recipe
/// key, parameters and file.
pub fn aggregate_json(s: &Stored) -> Result<Value> {
    let meta = runner::aggregate_meta(&s.record, "id")?;
    let mut out = json!({
        "id": s.id,
        "already_stored": s.already_stored,
        "recipe_key": s.recipe_key,
        "summary": s.record.summary,
        "grading": meta.params.grading.name,
        "fill": meta.fill,
        "fill_volume_mm3": meta.params.volume_mm3,
        "params": meta.params,
        "perturb": meta.perturb,
        "parents": s.record.parents,
        "file": s.record.tables.first().map(|t| t.file.clone()),
    });
    if let (Some(o), Value::Object(a)) = (out.as_object_mut(), serde_json::to_value(&meta.analysis)?) {
        o.extend(a);
    }
    Ok(out)
}

/// Prints the sieve analysis of an aggregate.
pub fn print_analysis(meta: &AggregateMeta) {
    let a = &meta.analysis;
    println!("{:>10}  {:>9}  {:>10}  {:>7}", "sieve mm", "target %", "achieved %", "diff");
    for r in &a.sieve {
        match r.achieved_pct {
            Some(x) => {
                println!("{:>10}  {:>9.2}  {:>10.2}  {:>+7.2}", r.sieve_mm, r.target_pct, x, x - r.target_pct)
            }
            None => {
                println!("{:>10}  {:>9.2}  {:>10}  (below the cut: mortar)", r.sieve_mm, r.target_pct, "—")
            }
        }
    }
    println!("classes (largest first):");
    for c in &a.classes {
        println!(
            "  {:>16}: {:>8} spheres, {:.6e} mm³ (target {:.6e} mm³)",
            format!("{}–{} mm", c.lo_mm, c.hi_mm),
            c.count,
            c.volume_mm3,
            c.target_volume_mm3
        );
    }
    println!(
        "count {} spheres, d = {:.3}–{:.3} mm, volume {:.6e} mm³, mass {:.1} g",
        a.count, a.d_min_mm, a.d_max_mm, a.volume_mm3, a.mass_g
    );
    println!(
        "spheres fill {:.4} of {:.6e} mm³; fines below the cut (P = {:.2} %) to mortar: {:.4}; mortar in all: {:.4}",
        a.sphere_fraction,
        meta.params.volume_mm3,
        a.passing_at_cut_pct,
        a.fines_to_mortar_fraction,
        a.mortar_fraction
    );
}

/// Runs `vspec aggregate`.
pub fn run(root: &Path, args: AggregateArgs) -> Result<ExitCode> {
    let stored = match (&args.from, args.perturb) {
        (Some(from), Some(pct)) => {
            vspec::aggregate::check_perturb(pct)?;
            let mut store = crate::open_existing_store(root)?;
            let id = store.resolve(from)?;
            runner::store_perturbed(&mut store, &id, pct, args.seed)?
        }
        _ => {
            let (p, fill) = params(&args)?;
            let mut store = crate::open_store(root)?;
            runner::store_aggregate(&mut store, &p, &fill)?
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&aggregate_json(&stored)?)?);
    } else {
        let state = if stored.already_stored { "already stored" } else { "stored" };
        println!("{state}: aggregate {}", stored.id);
        println!("{}", stored.record.summary);
        print_analysis(&runner::aggregate_meta(&stored.record, "id")?);
    }
    Ok(ExitCode::SUCCESS)
}
