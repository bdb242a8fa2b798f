//! `vspec quickstart`: the whole pipeline on the default store, on a calibrated C30/37, in
//! under three minutes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vspec::aggregate::{AggregateParams, Convention};
use vspec::geometry::formwork::Formwork;
use vspec::grading::{GradingCurve, Within};
use vspec::objects::meta_of;
use vspec::objects::result::ResultMeta;
use vspec::objects::specimen::{SpecimenMeta, SpecimenState};
use vspec::pack::PackParams;
use vspec::runner;

use crate::{cure, load, pack, store};

/// Arguments of `vspec quickstart`.
#[derive(Args)]
pub struct QuickstartArgs {
    /// Where the specimen pictures go
    #[arg(long, value_name = "DIR", default_value = "quickstart")]
    out: PathBuf,
    /// Print JSON: {aggregate, material: {name, k_mpa, kappa, mu}, clones: {shape: {packed, cured, compression, tension}}, pictures, wall_s}
    #[arg(long)]
    json: bool,
}

/// The concrete the quickstart makes.
const CLASS: &str = "C30/37";

/// The cube's edge, mm: the clones' section is its square.
const EDGE_MM: f64 = 40.0;

/// Runs `vspec quickstart`: a B8 aggregate (cut 2 mm, about 1,900 spheres) drawn for a 40 mm
/// cube filled to its edge, the cube and its two clones on a 40 × 40 mm² section, cured as C30/37 (vspec's shipped calibration), compression and tension on
/// each (the calibration's cases); prints the properties beside the class's, the catalog, the
/// Cavalieri comparison and the strength table, and writes the pictures.
pub fn run(root: &Path, args: QuickstartArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let say = |text: &str| {
        if !args.json {
            println!("{text}");
        }
    };
    let mut store = crate::open_store(root)?;
    // The cube is drawn for: its set fills it to its edge (docs/PACKING.md, "Nominal height"),
    // and the cylinder and prism are its clones.
    let cube = Formwork::parse(&format!("cube:{EDGE_MM}"))?;
    let draw = AggregateParams {
        grading: GradingCurve::resolve("B8")?,
        cut_mm: 2.0,
        volume_mm3: cube.area_mm2() * EDGE_MM,
        phi: runner::nominal::PHI_FIRST,
        convention: Convention::Spheres,
        within: Within::LogUniform,
        density_g_per_mm3: 2.65e-3,
        seed: 1,
    };
    let pack_p = PackParams::default();
    let nominal = pack::with_progress(&cube.spec, |progress| {
        runner::pour_to_height(&mut store, &draw, &cube, EDGE_MM, &pack_p, progress)
    })?;
    let agg = nominal.aggregate.clone();
    say(&format!("1. aggregate {}: {}", &agg.id[..12], agg.record.summary));
    std::fs::create_dir_all(&args.out)?;
    let target = vspec::material::find(CLASS)?;
    let shipped = vspec::material::shipped(CLASS).context("the shipped calibration of C30/37")?;
    say(&format!(
        "the material: {CLASS}, vspec's shipped calibration (k {:.4e} MPa, κ {:.4e}, μ {}; vspec calibrate --target {CLASS} finds it)",
        shipped.k_mpa, shipped.kappa, shipped.mu
    ));
    let cure_p = runner::shipped_params(&shipped);
    let (tension, compression) = runner::calibration::cases()?;
    let mut properties = Vec::new();
    let mut clones = serde_json::Map::new();
    let (mut packed_ids, mut result_ids, mut pictures) = (Vec::new(), Vec::new(), Vec::new());
    for shape in ["cube", "cylinder", "prism"] {
        let area = EDGE_MM * EDGE_MM;
        let formwork = Formwork::parse(&vspec::geometry::formwork::clone_spec(shape, "regular:3", area)?)?;
        let p = if shape == "cube" {
            nominal.packed.clone()
        } else {
            pack::pack_one(&mut store, &agg.id, &formwork, &pack_p)?
        };
        let c = cure::cure_one(&mut store, &p.id, &cure_p)?;
        let pm = SpecimenMeta::of(&p.record, "packed", SpecimenState::Packed)?;
        let cr = SpecimenMeta::of(&c.record, "cured", SpecimenState::Cured)?
            .cure_report
            .context("a cure report")?;
        say(&format!(
            "2. {shape}: packed {} ({} spheres, fill {:.2} mm); 3. cured {} ({} bonds, {} lost, keeps shape: {})",
            &p.id[..12],
            pm.report.count,
            pm.report.measures.fill_height_mm,
            &c.id[..12],
            cr.contacts_after,
            cr.contacts_lost,
            cr.keeps_shape
        ));
        let png = args.out.join(format!("{shape}.png"));
        crate::pack::render_specimen(&store, &c.id, &png)?;
        pictures.push(png);
        let lc = load::load_one(&mut store, &c.id, &compression, "compression")?;
        let lt = load::load_one(&mut store, &c.id, &tension, "tension")?;
        for r in [&lc, &lt] {
            pictures.push(runner::picture_path(&store, &r.id, "stress_strain"));
            pictures.push(runner::picture_path(&store, &r.id, "cracks"));
        }
        let number = |s: &runner::Stored, key: &str| {
            meta_of::<ResultMeta>(&s.record, "result", "id")
                .ok()
                .and_then(|m| m.number(key))
                .unwrap_or(f64::NAN)
        };
        let (fc, ft) = (number(&lc, "peak_stress_mpa"), number(&lt, "peak_stress_mpa"));
        say(&format!(
            "4. {shape}: compression peak {fc:.2} MPa, tension peak {ft:.3} MPa (ratio {:.1})",
            fc / ft
        ));
        properties.push((shape, number(&lt, "e_mpa"), ft, fc, number(&lc, "poisson_ratio")));
        packed_ids.push(p.id.clone());
        result_ids.push((lc.id.clone(), lt.id.clone()));
        clones.insert(
            shape.into(),
            json!({"packed": p.id, "cured": c.id, "compression": lc.id, "tension": lt.id}),
        );
    }
    drop(store);
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "aggregate": agg.id,
                "material": {"name": CLASS, "k_mpa": shipped.k_mpa, "kappa": shipped.kappa, "mu": shipped.mu},
                "clones": clones,
                "pictures": pictures,
                "wall_s": wall_s,
            }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!("\nthe clones beside {CLASS} (EN 1992-1-1, Table 3.1)");
    println!("{:<10} {:>10} {:>9} {:>9} {:>6}", "", "E MPa", "f_ct MPa", "f_c MPa", "ν");
    for (shape, e, ft, fc, nu) in &properties {
        println!("{shape:<10} {e:>10.0} {ft:>9.2} {fc:>9.1} {nu:>6.2}");
    }
    println!(
        "{:<10} {:>10.0} {:>9.2} {:>9.1} {:>6}",
        CLASS, target.ecm_mpa, target.fctm_mpa, target.fcm_mpa, "0.2"
    );
    println!("(E from the gauges in tension; f_c and ν in compression, lubricated platens)");
    println!("\n5. the catalog");
    store::catalog(root, store::CatalogArgs { kind: None, json: false })?;
    println!("\nthe Cavalieri comparison of the packed clones");
    pack::compare(root, pack::CompareArgs { ids: packed_ids, json: false })?;
    println!("\nthe strength table");
    load::results(root, load::ResultsArgs { specimen: None, case: None, json: false })?;
    for (label, pick) in [("compression", 0usize), ("tension", 1)] {
        println!("\nclones in {label}");
        let ids: Vec<String> =
            result_ids.iter().map(|r| if pick == 0 { r.0.clone() } else { r.1.clone() }).collect();
        pack::compare(root, pack::CompareArgs { ids, json: false })?;
    }
    println!("\npictures:");
    for p in &pictures {
        println!("  {}", p.display());
    }
    println!("\nquickstart done in {wall_s:.1} s");
    Ok(ExitCode::SUCCESS)
}
