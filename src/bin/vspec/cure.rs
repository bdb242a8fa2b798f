//! `vspec cure`: turn a packed specimen into a cured one (paper §5.2).

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vspec::cure::{CureParams, Progress};
use vspec::objects::specimen::{SpecimenMeta, SpecimenState};
use vspec::runner;
use vspec::runner::Runner;

/// Arguments of `vspec cure` (defaults: [`CureParams::default`]).
#[derive(Args)]
pub struct CureArgs {
    /// The packed specimen (id or unique prefix)
    id: String,
    /// Material stiffness k of the volume law, MPa [default: 1000]
    #[arg(long, value_name = "MPA")]
    k_mpa: Option<f64>,
    /// Final κ, subtracted from the relative contact volume (eq 20) [default: 1e-4]
    #[arg(long, value_name = "KAPPA")]
    kappa: Option<f64>,
    /// Duration of the linear κ ramp, ms; 0 switches cohesion on at once (Fig. 7) [default: 10]
    #[arg(long, value_name = "MS")]
    ramp_ms: Option<f64>,
    /// Duration of the stiffness ramp from the packing k to the material k, ms [default: 5]
    #[arg(long, value_name = "MS")]
    stiffen_ms: Option<f64>,
    /// Settling in the formwork after the κ ramp, ms [default: 5]
    #[arg(long, value_name = "MS")]
    hold_ms: Option<f64>,
    /// Free standing on the base plate after stripping, ms (the shape check) [default: 10]
    #[arg(long, value_name = "MS")]
    relax_ms: Option<f64>,
    /// Normal damping γ⊥, 1/ms [default: 5]
    #[arg(long, value_name = "PER_MS")]
    gamma_n: Option<f64>,
    /// Tangential damping γ∥, 1/ms [default: 2]
    #[arg(long, value_name = "PER_MS")]
    gamma_t: Option<f64>,
    /// Interparticle Coulomb friction μ, limited at μ(f⊥ + cohesion) (0: the paper's viscous law) [default: 0.5]
    #[arg(long, value_name = "MU")]
    mu: Option<f64>,
    /// Tangential spring stiffness with μ > 0, N/mm [default: 10]
    #[arg(long, value_name = "N_PER_MM")]
    kt: Option<f64>,
    /// Print JSON
    #[arg(long)]
    json: bool,
}

impl CureArgs {
    /// The protocol these flags give.
    pub fn params(&self) -> CureParams {
        let d = CureParams::default();
        CureParams {
            k_mpa: self.k_mpa.unwrap_or(d.k_mpa),
            kappa: self.kappa.unwrap_or(d.kappa),
            ramp_ms: self.ramp_ms.unwrap_or(d.ramp_ms),
            stiffen_ms: self.stiffen_ms.unwrap_or(d.stiffen_ms),
            hold_ms: self.hold_ms.unwrap_or(d.hold_ms),
            relax_ms: self.relax_ms.unwrap_or(d.relax_ms),
            gamma_n_per_ms: self.gamma_n.unwrap_or(d.gamma_n_per_ms),
            gamma_t_per_ms: self.gamma_t.unwrap_or(d.gamma_t_per_ms),
            mu: self.mu.unwrap_or(d.mu),
            kt_n_per_mm: self.kt.unwrap_or(d.kt_n_per_mm),
            ..d
        }
    }
}

/// Cures with a progress line on stderr when it is a terminal.
pub fn cure_one(store: &mut Runner, id: &str, p: &CureParams) -> Result<runner::Stored> {
    use std::io::IsTerminal;
    let quiet = !std::io::stderr().is_terminal();
    let id = store.resolve(id)?;
    let mut bar = |p: &Progress| {
        let done = (30.0 * p.t_ms / p.total_ms.max(1e-12)).min(30.0) as usize;
        eprint!(
            "\rcure [{}{}] {:<7} t = {:.2}/{:.2} ms, {} bonds   ",
            "#".repeat(done),
            " ".repeat(30 - done),
            p.phase,
            p.t_ms,
            p.total_ms,
            p.bonds
        );
        let _ = std::io::stderr().flush();
    };
    let mut silent = |_: &Progress| {};
    let progress: &mut dyn FnMut(&Progress) = if quiet { &mut silent } else { &mut bar };
    let stored = runner::store_cured(store, &id, p, progress);
    if !quiet {
        eprintln!();
    }
    Ok(stored?)
}

/// The cure report as JSON.
pub fn cure_json(s: &runner::Stored) -> Result<serde_json::Value> {
    let m = SpecimenMeta::of(&s.record, "id", SpecimenState::Cured)?;
    let mut out = json!({"id": s.id, "already_stored": s.already_stored, "resumed_at_step": s.resumed_at_step, "packed": m.packed});
    if let (Some(o), serde_json::Value::Object(r)) =
        (out.as_object_mut(), serde_json::to_value(m.cure_report)?)
    {
        o.extend(r);
        o.insert("params".into(), serde_json::to_value(m.cure_params)?);
    }
    Ok(out)
}

/// Runs `vspec cure`.
pub fn run(root: &Path, args: CureArgs) -> Result<ExitCode> {
    let p = args.params();
    p.validate()?;
    let mut store = crate::open_existing_store(root)?;
    let s = cure_one(&mut store, &args.id, &p)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&cure_json(&s)?)?);
        return Ok(ExitCode::SUCCESS);
    }
    let m = SpecimenMeta::of(&s.record, "id", SpecimenState::Cured)?;
    let r = m.cure_report.context("a cured specimen without its cure report")?;
    println!("{} {}", if s.already_stored { "already stored:" } else { "stored" }, s.id);
    println!("  {}", s.record.summary);
    println!(
        "  contacts: {} before the κ ramp, {} intact bonds after; {} lost during curing ({} after stripping)",
        r.contacts_before, r.contacts_after, r.contacts_lost, r.lost_after_strip
    );
    println!(
        "  shrinkage: axial {:.3} ‰, lateral {:.3} ‰",
        1000.0 * r.shrinkage_axial,
        1000.0 * r.shrinkage_lateral
    );
    println!(
        "  after stripping: largest displacement {:.4} mm, largest deformation {:.5} mm (1 % of d_min = {:.4} mm): keeps shape: {}",
        r.max_displacement_mm,
        r.max_deformation_mm,
        0.01 * r.d_min_mm,
        r.keeps_shape
    );
    println!("  {} steps of {:.3e} ms in {:.1} s wall", r.steps, r.dt_ms, r.wall_s);
    Ok(ExitCode::SUCCESS)
}
