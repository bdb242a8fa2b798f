//! `vspec calibrate`: find k and κ that give a virtual specimen a named concrete's E and f_ct.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use serde_json::json;
use vspec::aggregate::AggregateParams;
use vspec::calibrate::Target;
use vspec::cure::CureParams;
use vspec::geometry::formwork::Formwork;
use vspec::grading::GradingCurve;
use vspec::material;
use vspec::pack::PackParams;
use vspec::runner::{self, Calibration};

/// Arguments of `vspec calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// The target: a class (C30/37, or C30), paper-1d, or a user material's .toml file
    #[arg(long, value_name = "NAME")]
    target: String,
    /// Grading curve of the specimen's aggregate
    #[arg(long, value_name = "CURVE", default_value = "B8")]
    grading: String,
    /// Cut-off, mm: aggregate below it goes to the mortar
    #[arg(long, value_name = "MM", default_value_t = 2.0)]
    cut_mm: f64,
    /// The specimen's formwork (cube:A, box:WxD, cylinder:D, prism:…)
    #[arg(long, value_name = "SPEC", default_value = "cylinder:36")]
    shape: String,
    /// Height of the aggregate's fill volume over the formwork's cross-section, mm [default: 4.2 × its smallest width, which packs B8 cut 2 mm to h/d ≈ 2]
    #[arg(long, value_name = "MM")]
    fill_height_mm: Option<f64>,
    /// Interparticle friction μ of the material (it sets f_c/f_ct: docs/MATERIALS.md, "Calibration")
    #[arg(long, value_name = "MU", default_value_t = 0.4)]
    mu: f64,
    /// Seed of the aggregate draw and the pour
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Allowed relative error of E
    #[arg(long, value_name = "REL", default_value_t = 0.03)]
    e_tol: f64,
    /// Allowed relative error of f_ct
    #[arg(long, value_name = "REL", default_value_t = 0.05)]
    fct_tol: f64,
    /// The most trials before giving up
    #[arg(long, value_name = "N", default_value_t = 12)]
    max_trials: usize,
    /// Print JSON: {material_id, target: {name, e_mpa, fct_mpa, fc_mpa}, params, achieved, iterations, trials}
    #[arg(long)]
    json: bool,
}

/// Runs `vspec calibrate`.
pub fn run(root: &Path, args: CalibrateArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let m = material::find(&args.target)?;
    let target = Target { e_tol: args.e_tol, fct_tol: args.fct_tol, ..Target::of(&m)? };
    target.validate(&m.name)?;
    let formwork = Formwork::parse(&args.shape)?;
    let height = args.fill_height_mm.unwrap_or(4.2 * formwork.min_width_mm());
    if !(height.is_finite() && height > 0.0) {
        return Err(vspec::Error::invalid("fill-height-mm", format!("{height} mm"), "a height > 0 mm").into());
    }
    let volume = formwork.area_mm2() * height;
    let aggregate =
        AggregateParams::with_defaults(GradingCurve::resolve(&args.grading)?, args.cut_mm, volume, args.seed);
    aggregate.validate()?;
    let c = Calibration {
        material: m,
        target,
        aggregate,
        fill: format!("{} × {height} mm", args.shape),
        formwork,
        pack: PackParams { seed: args.seed, ..PackParams::default() },
        cure: CureParams { mu: args.mu, ..CureParams::default() },
        max_trials: args.max_trials,
    };
    let mut store = crate::open_store(root)?;
    let json = args.json;
    let mut say = |line: &str| {
        if !json {
            println!("{line}");
        }
    };
    let out = runner::calibrate(&mut store, &c, &mut say)?;
    let (meta, id) = (&out.meta, &out.stored.id);
    let (t, a, p) = (&meta.target, &meta.achieved, &meta.params);
    if json {
        let trials: Vec<_> = meta
            .trials
            .iter()
            .map(|r| {
                json!({
                    "params": {"k_mpa": r.trial.k_mpa, "kappa": r.trial.kappa},
                    "achieved": {"e_mpa": r.trial.e_mpa, "fct_mpa": r.trial.fct_mpa},
                    "specimen": r.specimen, "tension": r.tension,
                })
            })
            .collect();
        let v = json!({
            "material_id": id,
            "already_stored": out.stored.already_stored,
            "target": {"name": meta.material.name, "e_mpa": t.e_mpa, "fct_mpa": t.fct_mpa, "fc_mpa": t.fc_mpa,
                       "eps_c1": meta.material.eps_c1, "e_tol": t.e_tol, "fct_tol": t.fct_tol},
            "params": {"k_mpa": p.k_mpa, "kappa": p.kappa, "kt_ratio": p.kt_ratio, "mu": p.mu,
                       "pack_k_mpa": meta.pack_k_mpa, "bond_k_mpa": meta.bond_k_mpa},
            "achieved": a,
            "fc_over_fct": a.fc_mpa / a.fct_mpa,
            "fc_ratio": a.fc_mpa / t.fc_mpa,
            "target_fc_over_fct": t.fc_mpa / t.fct_mpa,
            "iterations": meta.trials.len(),
            "trials": trials,
            "specimen": meta.specimen, "tension": meta.tension, "compression": meta.compression,
            "specimen_summary": meta.specimen_summary,
            "wall_s": start.elapsed().as_secs_f64(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} material {id}\n  {}",
        if out.stored.already_stored { "already stored:" } else { "stored" },
        out.stored.record.summary
    );
    println!(
        "  k {:.4e} MPa, κ {:.4e}, kt/k_b {}, μ {} after {} trials",
        p.k_mpa,
        p.kappa,
        p.kt_ratio,
        p.mu,
        meta.trials.len()
    );
    println!("  {:<22} {:>12} {:>12} {:>9}", "", "specimen", meta.material.name, "ratio");
    let row = |name: &str, got: f64, want: f64| {
        println!("  {name:<22} {got:>12.4} {want:>12.4} {:>9.3}", got / want)
    };
    row("E (tension) MPa", a.e_mpa, t.e_mpa);
    row("f_ct MPa", a.fct_mpa, t.fct_mpa);
    row("f_c MPa", a.fc_mpa, t.fc_mpa);
    row("f_c/f_ct", a.fc_mpa / a.fct_mpa, t.fc_mpa / t.fct_mpa);
    row("E (compression) MPa", a.e_compression_mpa, t.e_mpa);
    row("ε at f_c ‰", 1000.0 * a.strain_at_peak, 1000.0 * meta.material.eps_c1);
    println!("  ν (compression) {:.3} (concrete: about 0.2)", a.poisson_ratio);
    if a.fc_mpa < (1.0 - t.fct_tol) * t.fc_mpa {
        println!(
            "  f_c reaches {:.2} of the class's {:.1} MPa, and k and κ cannot raise it: they set E and f_ct, and f_c follows\n  \
             as f_c/f_ct = {:.1}. Friction raises f_c/f_ct (measured 4.8 at μ 0.3 to 8.5 at μ 0.5 on the 2,192-sphere\n  \
             calibration cylinder, docs/MATERIALS.md, \"Calibration\"; try --mu), rotations are already frozen in the cured\n  \
             material (rolling resistance at its limit), and the rest needs interlocking grain shapes, which spheres lack.",
            a.fc_mpa / t.fc_mpa,
            t.fc_mpa,
            a.fc_mpa / a.fct_mpa
        );
    }
    println!("  cure a specimen with it: vspec cure PACKED_ID --material {}", &id[..12]);
    println!("done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}
