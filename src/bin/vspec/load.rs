//! `vspec load` and `vspec results`: run load cases on cured specimens, list the results.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use serde_json::{Value, json};
use vspec::load::{Case, Progress};
use vspec::objects::meta_of;
use vspec::objects::result::ResultMeta;
use vspec::runner::{self, Runner, Stored};
use vspec::store::Store;

/// Arguments of `vspec load`.
#[derive(Args)]
pub struct LoadArgs {
    /// The cured specimen (id or unique prefix)
    specimen: String,
    /// The case: a TOML file with `kind` and its parameters (the kinds are listed below;
    /// docs/LOAD_CASES.md has their parameters)
    #[arg(long, value_name = "FILE.toml")]
    case: PathBuf,
    /// Write a ParaView series (.pvd of binary .vtp files: particles, bonds, velocity,
    /// displacement, broken bonds, fragments) with a snapshot every this many ms of the run; a
    /// stored result's run is repeated to take them
    #[arg(long, value_name = "MS")]
    vtk_every_ms: Option<f64>,
    /// Where the series goes [default: STORE/vtk/RESULT_ID]
    #[arg(long, value_name = "DIR", requires = "vtk_every_ms")]
    vtk_dir: Option<PathBuf>,
    /// Print JSON (with --vtk-every-ms: the key `vtk`, the series' .pvd)
    #[arg(long)]
    json: bool,
}

/// The load kinds, from the registry, for `vspec load --help` and `vspec campaign --help`.
pub fn kinds_help() -> String {
    let kinds: Vec<String> =
        vspec::load::KINDS.iter().map(|k| format!("  {:<12} {}", k.name, k.about)).collect();
    format!("Load kinds (`kind = \"…\"` in a case file):\n{}", kinds.join("\n"))
}

/// Arguments of `vspec results`.
#[derive(Args)]
pub struct ResultsArgs {
    /// Only results of this specimen (id or prefix)
    #[arg(long, value_name = "ID")]
    pub specimen: Option<String>,
    /// Only results of this case: its name (the case file's stem) or its kind
    #[arg(long, value_name = "NAME")]
    pub case: Option<String>,
    /// Print JSON
    #[arg(long)]
    pub json: bool,
}

/// Runs a case, with its progress on stderr ([`crate::progress`]).
pub fn load_one(store: &mut Runner, specimen: &str, case: &Case, name: &str) -> Result<Stored> {
    let id = store.resolve(specimen)?;
    let bar = crate::progress::Progress::fraction(case.kind());
    let mut progress = |p: &Progress| {
        let message = format!(
            "strain {:.3} ‰, stress {:.4} MPa (peak {:.4}), {} bonds broken",
            1000.0 * p.sample.strain,
            p.sample.stress_mpa,
            p.peak_mpa,
            p.sample.broken
        );
        bar.set_fraction(p.fraction, &message);
    };
    Ok(runner::store_loaded(store, &id, case, name, &mut progress)?)
}

/// A result as JSON: id, specimen, case and the report's keys.
pub fn result_json(store: &Store, s: &Stored) -> Result<Value> {
    let m: ResultMeta = meta_of(&s.record, "result", "id")?;
    let mut out = json!({
        "id": s.id,
        "already_stored": s.already_stored,
        "resumed_at_step": s.resumed_at_step,
        "specimen": m.specimen,
        "shape": m.shape,
        "case": m.case,
        "case_name": m.case_name,
        "stress_strain_png": runner::picture_path(store, &s.id, "stress_strain"),
        "cracks_png": runner::picture_path(store, &s.id, "cracks"),
    });
    if let (Some(o), Some(r)) = (out.as_object_mut(), m.report.as_object()) {
        o.extend(r.clone());
    }
    Ok(out)
}

/// Prints a result in a few lines.
pub fn print_result(store: &Store, s: &Stored) -> Result<()> {
    let m: ResultMeta = meta_of(&s.record, "result", "id")?;
    let r = &m.report;
    let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    println!("{} {}", if s.already_stored { "already stored:" } else { "stored" }, s.id);
    println!("  {}", s.record.summary);
    if r["kind"] == "drop" {
        println!(
            "  {} of {} bonds broken; {} fragments, the largest {:.2} % of the mass; deformation {:.4} mm: keeps shape: {}",
            r["broken"],
            r["bonds_before"],
            r["fragments"],
            100.0 * f("largest_fragment_mass_share"),
            f("max_deformation_mm"),
            r["keeps_shape"]
        );
    } else {
        println!(
            "  peak {:.4} MPa at strain {:.3} ‰ (gauges; platens {:.3} ‰); E = {:.2} MPa (gauges, secant 10–33 % of peak, R² {:.5}; platens {:.2} MPa; initial {:.2} MPa); ν {:.3}",
            f("peak_stress_mpa"),
            1000.0 * f("strain_at_peak"),
            1000.0 * f("strain_at_peak_platen"),
            f("e_mpa"),
            f("r2_linear"),
            f("e_platen_mpa"),
            f("e_initial_mpa"),
            f("poisson_ratio")
        );
        println!(
            "  bonds broken: {} at the peak, {} in all (of {}); wave speed {:.1} m/s, {:.0} transits to the peak; ended by {}",
            r["broken_at_peak"],
            r["broken"],
            r["bonds_before"],
            f("wave_speed_mm_per_ms"),
            f("transits_to_peak"),
            r["ended_by"].as_str().unwrap_or("")
        );
    }
    if let Some(stages) = r["stages"].as_array().filter(|s| !s.is_empty()) {
        for st in stages {
            let g = |k: &str| st[k].as_f64().unwrap_or(f64::NAN);
            if r["kind"] == "cyclic" {
                println!(
                    "  cycle {} to {:.2} ‰: stress {:.4} MPa, unloading modulus {:.2} MPa ({:.3} of the first), residual strain {:.3} ‰, {} bonds broken",
                    st["stage"],
                    1000.0 * g("amplitude"),
                    g("peak_stress_mpa"),
                    g("unloading_modulus_mpa"),
                    g("stiffness_ratio"),
                    1000.0 * g("residual_strain"),
                    st["broken"]
                );
            } else {
                println!(
                    "  confinement {:.4} MPa: peak {:.4} MPa at strain {:.3} ‰, modulus {:.2} MPa, {} bonds broken",
                    g("confining_mpa"),
                    g("peak_stress_mpa"),
                    1000.0 * g("strain_at_peak"),
                    g("loading_modulus_mpa"),
                    st["broken"]
                );
            }
        }
    }
    println!("  {} steps of {:.3e} ms in {:.1} s wall", r["steps"], f("dt_ms"), f("wall_s"));
    println!("  pictures: {}", runner::picture_path(store, &s.id, "stress_strain").display());
    println!("            {}", runner::picture_path(store, &s.id, "cracks").display());
    Ok(())
}

/// Runs `vspec load`.
pub fn load(root: &Path, args: LoadArgs) -> Result<ExitCode> {
    let case = Case::read(&args.case)?;
    let mut store = crate::open_existing_store(root)?;
    let name =
        args.case.file_stem().map_or_else(|| case.kind().to_string(), |s| s.to_string_lossy().to_string());
    let Some(every) = args.vtk_every_ms else {
        let s = load_one(&mut store, &args.specimen, &case, &name)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&result_json(&store, &s)?)?);
        } else {
            print_result(&store, &s)?;
        }
        return Ok(ExitCode::SUCCESS);
    };
    let id = store.resolve(&args.specimen)?;
    let bar = crate::progress::Progress::fraction(case.kind());
    let mut progress = |p: &Progress| bar.set_fraction(p.fraction, "with snapshots");
    let r = runner::load_with_series(
        &mut store,
        &id,
        &case,
        &name,
        every,
        args.vtk_dir.as_deref(),
        &mut progress,
    )?;
    drop(bar);
    if args.json {
        let mut v = result_json(&store, &r.result)?;
        v["vtk"] = json!(r.pvd);
        v["vtk_frames"] = json!(r.frames);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_result(&store, &r.result)?;
        println!("ParaView series: {} ({} snapshots)", r.pvd.display(), r.frames);
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec results`.
pub fn results(root: &Path, args: ResultsArgs) -> Result<ExitCode> {
    let store = crate::open_existing_store(root)?;
    let specimen = args.specimen.as_deref().map(|s| store.resolve(s)).transpose()?;
    let mut rows = Vec::new();
    for rec in store.list(Some("result"))? {
        let m: ResultMeta = meta_of(&rec, "result", "id")?;
        if specimen.as_deref().is_some_and(|s| m.specimen != s)
            || args.case.as_deref().is_some_and(|c| m.case_name != c && m.case.kind() != c)
        {
            continue;
        }
        let r = &m.report;
        rows.push(json!({
            "id": rec.id,
            "specimen": m.specimen,
            "shape": m.shape,
            "case": m.case_name,
            "peak_stress_mpa": r["peak_stress_mpa"],
            "strain_at_peak": r["strain_at_peak"],
            "e_mpa": r["e_mpa"],
            "r2_linear": r["r2_linear"],
            "e_platen_mpa": r["e_platen_mpa"],
            "poisson_ratio": r["poisson_ratio"],
            "broken": r["broken"],
            "largest_fragment_mass_share": r["largest_fragment_mass_share"],
        }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<12} {:<12} {:<9} {:<12} {:>11} {:>10} {:>10} {:>8} {:>8}",
        "id", "specimen", "shape", "case", "peak MPa", "ε_peak ‰", "E MPa", "R²", "broken"
    );
    for r in &rows {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        let short = |k: &str| r[k].as_str().unwrap_or("").chars().take(12).collect::<String>();
        println!(
            "{:<12} {:<12} {:<9} {:<12} {:>11.4} {:>10.3} {:>10.2} {:>8.4} {:>8}",
            short("id"),
            short("specimen"),
            short("shape"),
            short("case"),
            f("peak_stress_mpa"),
            1000.0 * f("strain_at_peak"),
            f("e_mpa"),
            f("r2_linear"),
            r["broken"]
        );
    }
    println!("{} results", rows.len());
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `vspec campaign`.
#[derive(Args)]
pub struct CampaignArgs {
    /// The campaign: `specimens = [IDS]` and/or `clones_of = [AGGREGATE IDS]`, and `[[cases]]`
    /// tables, inline or `file = "CASE.toml"`
    file: PathBuf,
    /// Where the results table goes, without extension [default: the campaign file's name with
    /// `.results`]; `.parquet` and `.csv` are written
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Print JSON: {results: [{id, specimen, shape, case, …report}], computed, stored, tables}
    #[arg(long)]
    json: bool,
}

/// Runs `vspec campaign`.
pub fn campaign(root: &Path, args: CampaignArgs) -> Result<ExitCode> {
    let c = vspec::campaign::Campaign::read(&args.file)?;
    let mut store = crate::open_existing_store(root)?;
    let out = args.out.clone().unwrap_or_else(|| args.file.with_extension("results"));
    let bar = std::sync::Mutex::new(None::<crate::progress::Progress>);
    let progress = |done: usize, total: usize| {
        if let Ok(mut b) = bar.lock() {
            b.get_or_insert_with(|| crate::progress::Progress::new("campaign", total as u64, false))
                .set(done as u64, "pairs");
        }
    };
    let o = vspec::campaign::run(&mut store, &c, &out, &progress)?;
    drop(bar);
    if args.json {
        let rows: Vec<Value> = o.results.iter().map(|s| result_json(&store, s)).collect::<Result<_>>()?;
        let v = json!({
            "results": rows,
            "computed": o.computed,
            "stored": o.results.len() - o.computed,
            "tables": o.tables,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} pairs: {} simulated now, {} from the store",
        o.results.len(),
        o.computed,
        o.results.len() - o.computed
    );
    for s in &o.results {
        println!("  {} {}", &s.id[..12], s.record.summary);
    }
    for t in &o.tables {
        println!("wrote {}", t.display());
    }
    Ok(ExitCode::SUCCESS)
}
