//! `vspec material list|show`: the named concretes a specimen can be calibrated to.

use std::process::ExitCode;

use anyhow::Result;
use clap::Subcommand;
use vspec::material::{Material, builtins, find};

/// `vspec material …`
#[derive(Subcommand)]
pub enum MaterialCommand {
    /// List the built-in materials: the classes of EN 1992-1-1 Table 3.1 and the paper's 1D
    /// material.
    List {
        /// Print JSON: [{name, fck_mpa, fcm_mpa, fctm_mpa, ecm_mpa, eps_c1, density_g_per_mm3}].
        #[arg(long)]
        json: bool,
    },
    /// Show one: a class (C30/37, or C30), paper-1d, or a user material's .toml file.
    Show {
        /// The material.
        name: String,
        /// Print JSON: {name, fck_mpa, fcm_mpa, fctm_mpa, ecm_mpa, eps_c1, density_g_per_mm3}.
        #[arg(long)]
        json: bool,
    },
}

fn row(m: &Material) {
    let fck = m.fck_mpa.map_or("—".to_string(), |f| format!("{f:.0}"));
    println!(
        "{:<10} {:>8} {:>8} {:>9.2} {:>10.0} {:>8.2} {:>12.2e}",
        m.name,
        fck,
        m.fcm_mpa,
        m.fctm_mpa,
        m.ecm_mpa,
        1000.0 * m.eps_c1,
        m.density_g_per_mm3
    );
}

fn header() {
    println!(
        "{:<10} {:>8} {:>8} {:>9} {:>10} {:>8} {:>12}",
        "material", "fck MPa", "fcm MPa", "fctm MPa", "Ecm MPa", "εc1 ‰", "ρ g/mm³"
    );
}

/// Runs `vspec material …`.
pub fn run(cmd: MaterialCommand) -> Result<ExitCode> {
    match cmd {
        MaterialCommand::List { json } => {
            let all = builtins();
            if json {
                println!("{}", serde_json::to_string_pretty(&all)?);
            } else {
                header();
                all.iter().for_each(row);
                println!(
                    "EN 1992-1-1 Table 3.1 from its formulas; paper-1d is the paper's Table 1 material."
                );
            }
        }
        MaterialCommand::Show { name, json } => {
            let m = find(&name)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&m)?);
            } else {
                header();
                row(&m);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
