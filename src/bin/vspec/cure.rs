//! `vspec cure`: turn a packed specimen into a cured one (paper §5.2).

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
    /// Duration of the linear κ ramp, wave transits of the packed height [default: 50]
    #[arg(long, value_name = "N")]
    ramp_transits: Option<f64>,
    /// Duration of the geometric stiffness ramp from the bonding k to the material k, transits at the current k [default: 12.5]
    #[arg(long, value_name = "N")]
    stiffen_transits: Option<f64>,
    /// Stiffness at which the bonds form, MPa [default: the packing's, or for a small κ the k at which its overlaps come down to √(2κ/3)]
    #[arg(long, value_name = "MPA")]
    bond_k_mpa: Option<f64>,
    /// Duration of the stiffening from the packing k to the bonding k, transits at the current k [default: 25]
    #[arg(long, value_name = "N")]
    prestiffen_transits: Option<f64>,
    /// Settling in the formwork after the κ ramp, transits [default: 12.5]
    #[arg(long, value_name = "N")]
    hold_transits: Option<f64>,
    /// Free standing on the base plate after stripping (the shape check), transits [default: 25]
    #[arg(long, value_name = "N")]
    relax_transits: Option<f64>,
    /// The κ ramp in ms instead; 0 switches cohesion on at once (Fig. 7)
    #[arg(long, value_name = "MS")]
    ramp_ms: Option<f64>,
    /// The stiffness ramp in ms instead
    #[arg(long, value_name = "MS")]
    stiffen_ms: Option<f64>,
    /// The hold in ms instead
    #[arg(long, value_name = "MS")]
    hold_ms: Option<f64>,
    /// The free standing in ms instead
    #[arg(long, value_name = "MS")]
    relax_ms: Option<f64>,
    /// Normal damping, a fraction of each contact's critical damping [default: 0.1]
    #[arg(long, value_name = "ZETA")]
    damping_ratio: Option<f64>,
    /// Tangential damping, a fraction of each contact's critical damping [default: 0.05]
    #[arg(long, value_name = "ZETA")]
    damping_ratio_t: Option<f64>,
    /// Interparticle Coulomb friction μ, limited at μ(f⊥ + cohesion) (0: the paper's viscous law) [default: 0.5]
    #[arg(long, value_name = "MU")]
    mu: Option<f64>,
    /// Tangential spring with μ > 0, a fraction of each contact's normal bond stiffness [default: 0.2]
    #[arg(long, value_name = "RATIO")]
    kt_ratio: Option<f64>,
    /// Cure with a calibrated material's contact law (k, κ, μ, the tangential ratio): a stored
    /// material's id, or a name (C30/37) calibrated in this store or shipped with vspec (see
    /// `vspec calibrate`); the protocol's flags (durations, damping) apply as given
    #[arg(long, value_name = "ID|NAME", conflicts_with_all = ["k_mpa", "kappa", "mu", "kt_ratio"])]
    material: Option<String>,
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
            stiffen_transits: self.stiffen_transits.unwrap_or(d.stiffen_transits),
            bond_k_mpa: self.bond_k_mpa,
            prestiffen_transits: self.prestiffen_transits.unwrap_or(d.prestiffen_transits),
            ramp_transits: self.ramp_transits.unwrap_or(d.ramp_transits),
            hold_transits: self.hold_transits.unwrap_or(d.hold_transits),
            relax_transits: self.relax_transits.unwrap_or(d.relax_transits),
            stiffen_ms: self.stiffen_ms,
            ramp_ms: self.ramp_ms,
            hold_ms: self.hold_ms,
            relax_ms: self.relax_ms,
            damping_ratio: self.damping_ratio.unwrap_or(d.damping_ratio),
            damping_ratio_t: self.damping_ratio_t.unwrap_or(d.damping_ratio_t),
            mu: self.mu.unwrap_or(d.mu),
            kt_ratio: self.kt_ratio.unwrap_or(d.kt_ratio),
            ..d
        }
    }
}

/// Cures, with its progress on stderr ([`crate::progress`]).
pub fn cure_one(store: &mut Runner, id: &str, p: &CureParams) -> Result<runner::Stored> {
    let id = store.resolve(id)?;
    let bar = crate::progress::Progress::fraction("cure");
    let mut progress = |p: &Progress| {
        let message = format!("{} t = {:.2}/{:.2} ms, {} bonds", p.phase, p.t_ms, p.total_ms, p.bonds);
        bar.set_fraction(p.t_ms / p.total_ms.max(1e-12), &message);
    };
    Ok(runner::store_cured(store, &id, p, &mut progress)?)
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
    let mut store = crate::open_existing_store(root)?;
    let p = match &args.material {
        Some(m) => {
            // The material is its contact law; the protocol's flags apply as given.
            let m = runner::material_params(&store, m)?.1;
            CureParams { k_mpa: m.k_mpa, kappa: m.kappa, mu: m.mu, kt_ratio: m.kt_ratio, ..args.params() }
        }
        None => args.params(),
    };
    p.validate()?;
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
