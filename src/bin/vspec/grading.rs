//! `vspec grading list|show`.

use std::process::ExitCode;

use anyhow::Result;
use clap::Subcommand;
use serde_json::json;
use vspec::grading::{BUILTIN_NAMES, GradingCurve, builtin, describe_builtin};

/// `vspec grading …`
#[derive(Subcommand)]
pub enum GradingCommand {
    /// List the built-in curves with their maximum size and fineness modulus.
    List {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Show a curve: a built-in name (B16), fuller:DMAX[:Q], funk-dinger:DMIN:DMAX:Q, or a
    /// .toml/.csv file (sieve opening in mm, cumulative % passing by mass).
    Show {
        /// The curve.
        curve: String,
        /// Print JSON: {name, sieves_mm, passing_pct, k_value, d_sum, d_max_mm}.
        #[arg(long)]
        json: bool,
    },
}

/// The JSON form of a curve.
pub fn curve_json(c: &GradingCurve) -> serde_json::Value {
    json!({
        "name": c.name,
        "sieves_mm": c.sieves_mm,
        "passing_pct": c.passing_pct,
        "k_value": c.k_value(),
        "d_sum": c.d_sum(),
        "d_max_mm": c.d_max_mm(),
    })
}

/// Runs `vspec grading …`.
pub fn run(cmd: GradingCommand) -> Result<ExitCode> {
    match cmd {
        GradingCommand::List { json } => {
            let rows: Vec<serde_json::Value> = BUILTIN_NAMES
                .iter()
                .map(|name| {
                    let example = match *name {
                        n if n.starts_with("fuller") => "fuller:16",
                        n if n.starts_with("funk") => "funk-dinger:0.063:16:0.37",
                        n => n,
                    };
                    let c = builtin(example).expect("built-in curves are valid");
                    json!({
                        "name": name,
                        "example": example,
                        "description": describe_builtin(name),
                        "d_max_mm": c.d_max_mm(),
                        "k_value": c.k_value(),
                    })
                })
                .collect();
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!("{:<26} {:>9} {:>7}  description", "curve", "D_max mm", "k");
                for r in &rows {
                    let label = if r["name"] == r["example"] {
                        r["name"].as_str().unwrap_or("").to_string()
                    } else {
                        format!(
                            "{} (e.g. {})",
                            r["name"].as_str().unwrap_or(""),
                            r["example"].as_str().unwrap_or("")
                        )
                    };
                    println!(
                        "{label:<26} {:>9} {:>7.2}  {}",
                        r["d_max_mm"],
                        r["k_value"].as_f64().unwrap_or(0.0),
                        r["description"].as_str().unwrap_or("")
                    );
                }
            }
        }
        GradingCommand::Show { curve, json } => {
            let c = GradingCurve::resolve(&curve)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&curve_json(&c))?);
            } else {
                println!(
                    "{}: D_max = {} mm, k-value = {:.2}, D-sum = {:.0}",
                    c.name,
                    c.d_max_mm(),
                    c.k_value(),
                    c.d_sum()
                );
                println!("{:>10}  {:>9}", "sieve mm", "passing %");
                for (s, p) in c.sieves_mm.iter().zip(&c.passing_pct) {
                    println!("{s:>10}  {p:>9.2}");
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
