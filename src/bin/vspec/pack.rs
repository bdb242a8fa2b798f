//! `vspec pack`, `vspec clones` and `vspec compare`: pour a stored aggregate into formworks and
//! check the clones by Cavalieri's principle.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args;
use serde_json::{Value, json};
use vspec::geometry::formwork::Formwork;
use vspec::objects::meta_of;
use vspec::objects::result::ResultMeta;
use vspec::objects::specimen::SpecimenMeta;
use vspec::pack::{PackParams, Progress};
use vspec::runner::{self, Runner, Stored};
use vspec::store::Store;

/// The packing protocol's flags (defaults: [`PackParams::default`]).
#[derive(Args, Clone)]
pub struct ProtocolArgs {
    /// Seed of the insertion order and placements
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Packing force scale k of the volume law, MPa [default: 50]
    #[arg(long, value_name = "MPA")]
    k_mpa: Option<f64>,
    /// Normal damping γ⊥ per unit mass, 1/ms, added to the scaled damping --zeta-n [default: 0]
    #[arg(long, value_name = "PER_MS")]
    gamma_n: Option<f64>,
    /// Normal damping as a fraction of each contact's critical damping at the relative overlap
    /// s_max, added to γ⊥: grains of every size rebound alike [default: 0.2]
    #[arg(long, value_name = "ZETA")]
    zeta_n: Option<f64>,
    /// Tangential damping γ∥ (eq 21), 1/ms [default: 2]
    #[arg(long, value_name = "PER_MS")]
    gamma_t: Option<f64>,
    /// Coulomb friction μ while packing (0: frictionless, the paper's law) [default: 0.1]
    #[arg(long, value_name = "MU")]
    mu: Option<f64>,
    /// Coulomb friction μ against the formwork [default: 0, an oiled formwork]
    #[arg(long, value_name = "MU")]
    wall_mu: Option<f64>,
    /// Time step, ms [default: the stable step]
    #[arg(long, value_name = "MS")]
    dt_ms: Option<f64>,
    /// Height of an insertion layer, in D_max [default: 2]
    #[arg(long, value_name = "N")]
    layer_height_dmax: Option<f64>,
    /// Downward speed of inserted particles, mm/ms [default: 1]
    #[arg(long, value_name = "MM_PER_MS")]
    insert_speed: Option<f64>,
    /// Settled at this translational kinetic energy per particle, mJ [default: 1e-6]
    #[arg(long, value_name = "MJ")]
    settle_ke: Option<f64>,
    /// … and this largest speed, mm/ms [default: 0.02]
    #[arg(long, value_name = "MM_PER_MS")]
    settle_v_max: Option<f64>,
    /// … but for this fraction of the particles (fines still falling through the voids,
    /// rattlers; 0: every one) [default: 0.01]
    #[arg(long, value_name = "FRACTION")]
    settle_moving_fraction: Option<f64>,
    /// Give up after this much simulated time, ms [default: 5000]
    #[arg(long, value_name = "MS")]
    max_ms: Option<f64>,
    /// Print JSON
    #[arg(long)]
    json: bool,
}

impl ProtocolArgs {
    fn params(&self) -> PackParams {
        let d = PackParams::default();
        PackParams {
            seed: self.seed,
            k_mpa: self.k_mpa.unwrap_or(d.k_mpa),
            gamma_n_per_ms: self.gamma_n.unwrap_or(d.gamma_n_per_ms),
            zeta_n: self.zeta_n.unwrap_or(d.zeta_n),
            gamma_t_per_ms: self.gamma_t.unwrap_or(d.gamma_t_per_ms),
            dt_ms: self.dt_ms.unwrap_or(d.dt_ms),
            mu: self.mu.unwrap_or(d.mu),
            wall_mu: self.wall_mu.unwrap_or(d.wall_mu),
            layer_height_dmax: self.layer_height_dmax.unwrap_or(d.layer_height_dmax),
            insert_speed_mm_per_ms: self.insert_speed.unwrap_or(d.insert_speed_mm_per_ms),
            settle_ke_per_particle_mj: self.settle_ke.unwrap_or(d.settle_ke_per_particle_mj),
            settle_v_max_mm_per_ms: self.settle_v_max.unwrap_or(d.settle_v_max_mm_per_ms),
            settle_moving_fraction: self.settle_moving_fraction.unwrap_or(d.settle_moving_fraction),
            max_ms: self.max_ms.unwrap_or(d.max_ms),
            ..d
        }
    }
}

/// Arguments of `vspec pack`.
#[derive(Args)]
pub struct PackArgs {
    /// The stored aggregate (id or unique prefix)
    #[arg(long, value_name = "ID", required_unless_present = "grading")]
    aggregate: Option<String>,
    /// cube:A, box:WxD, cylinder:D, prism:regular:N:SIDE or prism:poly:x1,y1;x2,y2;… (mm),
    /// optionally :H for a fixed height
    #[arg(long, value_name = "SPEC")]
    formwork: String,
    /// Instead of --aggregate: draw the set from this grading curve (as `vspec aggregate
    /// --grading`) so that its pour fills the formwork to --height-mm
    #[arg(long, value_name = "CURVE", conflicts_with = "aggregate")]
    grading: Option<String>,
    /// With --grading: the cut-off, mm
    #[arg(long, value_name = "MM", default_value_t = 2.0)]
    cut_mm: f64,
    /// With --grading: the height to fill to, mm [default: a cube's edge; other shapes need it]
    #[arg(long, value_name = "MM", requires = "grading")]
    height_mm: Option<f64>,
    /// With --grading: the seed of the aggregate draw
    #[arg(long, value_name = "SEED", default_value_t = 1)]
    aggregate_seed: u64,
    /// With --grading: the particle density, g/mm³ (the spheres carry all of a specimen's mass,
    /// so the concrete's density over the packing fraction gives a specimen the concrete's
    /// density)
    #[arg(long, value_name = "G_PER_MM3", default_value_t = 2.65e-3)]
    density: f64,
    #[command(flatten)]
    protocol: ProtocolArgs,
}

/// Arguments of `vspec clones`.
#[derive(Args)]
pub struct ClonesArgs {
    /// The stored aggregate (id or unique prefix)
    #[arg(long, value_name = "ID")]
    aggregate: String,
    /// Cross-section area of every clone, mm²
    #[arg(long, value_name = "MM2")]
    area_mm2: f64,
    /// Shapes, comma-separated: cube, cylinder, prism
    #[arg(long, value_delimiter = ',', default_value = "cube,cylinder,prism")]
    shapes: Vec<String>,
    /// The prism's section: regular:N
    #[arg(long, value_name = "SECTION", default_value = "regular:3")]
    prism: String,
    /// Clone sets to pack, with seeds SEED, SEED+1, …: their spread separates the statistics
    /// from the shapes' systematic difference in `vspec compare` (1–1000)
    #[arg(long, value_name = "N", default_value_t = 1)]
    replicates: u64,
    #[command(flatten)]
    protocol: ProtocolArgs,
}

/// Arguments of `vspec render`.
#[derive(Args)]
pub struct RenderArgs {
    /// The specimen (id or unique prefix)
    id: String,
    /// The PNG to write
    #[arg(long, value_name = "FILE")]
    png: std::path::PathBuf,
    /// Where it is seen from
    #[arg(long, value_enum, default_value_t = ViewArg::Iso)]
    view: ViewArg,
    /// What the colour shows
    #[arg(long, value_enum, default_value_t = ColorArg::Size)]
    color: ColorArg,
    /// Picture width, pixels
    #[arg(long, default_value_t = 900)]
    width: usize,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ViewArg {
    Side,
    Top,
    Iso,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ColorArg {
    Size,
    Height,
    Contacts,
}

/// Draws the stored specimen `id` to `png`, with its legend.
fn draw_specimen(
    store: &Store,
    id: &str,
    png: &Path,
    view: vspec::report::render::View,
    coloring: vspec::report::render::Coloring,
    width: usize,
) -> Result<()> {
    let rec = store.object(id)?;
    let meta: SpecimenMeta = meta_of(&rec, "specimen", "id")?;
    let (x, d) = runner::specimen_spheres(store, id)?;
    let r: Vec<f64> = d.iter().map(|d| d / 2.0).collect();
    let contacts = vspec::dem::neighbours::contact_counts(&vspec::dem::neighbours::spheres(&x, &r));
    let legend = format!(
        "{} {} {} ({}), {} particles",
        &id[..12],
        meta.state.name(),
        meta.formwork.spec,
        meta.formwork.shape,
        x.len()
    );
    vspec::report::render::render(png, &x, &d, &contacts, view, coloring, &legend, width)?;
    Ok(())
}

/// Draws a specimen seen obliquely, coloured by size, 900 pixels wide.
pub fn render_specimen(store: &Store, id: &str, png: &Path) -> Result<()> {
    use vspec::report::render::{Coloring, View};
    draw_specimen(store, id, png, View::Iso, Coloring::Size, 900)
}

/// Runs `vspec render`.
pub fn render(root: &Path, args: RenderArgs) -> Result<ExitCode> {
    use vspec::report::render::{Coloring, View};
    if !(200..=8000).contains(&args.width) {
        bail!("width = {}: expected 200 to 8000 pixels", args.width);
    }
    let store = crate::open_existing_store(root)?;
    let id = store.resolve(&args.id)?;
    let view = match args.view {
        ViewArg::Side => View::Side,
        ViewArg::Top => View::Top,
        ViewArg::Iso => View::Iso,
    };
    let coloring = match args.color {
        ColorArg::Size => Coloring::Size,
        ColorArg::Height => Coloring::Height,
        ColorArg::Contacts => Coloring::Contacts,
    };
    draw_specimen(&store, &id, &args.png, view, coloring, args.width)?;
    println!("wrote {}", args.png.display());
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `vspec compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// Packed specimens (ids or unique prefixes), or load results of clones; the first is the
    /// reference
    #[arg(required = true, num_args = 2..)]
    pub ids: Vec<String>,
    /// Print JSON: {same_aggregate, specimens: [{id, shape, area_mm2, fill_height_mm, phi_bulk, …}], max_rel_height_diff, pass, …}
    #[arg(long)]
    pub json: bool,
}

/// The progress of a pour: particles in, layers, simulated time and the settling measure.
pub fn pour_message(p: &Progress) -> String {
    format!(
        "{}/{} in, {} layers, t = {:.0} ms, KE {:.2e} mJ/particle, v_max {:.3} mm/ms",
        p.inserted, p.total, p.layers, p.t_ms, p.ke_per_particle_mj, p.v_max_mm_per_ms
    )
}

/// The report of a stored pack as JSON: the contract keys first.
fn pack_json(s: &Stored) -> Result<Value> {
    let m: SpecimenMeta = meta_of(&s.record, "specimen", "id")?;
    let mut out =
        json!({"id": s.id, "already_stored": s.already_stored, "resumed_at_step": s.resumed_at_step});
    if let (Value::Object(o), Value::Object(rep)) = (&mut out, serde_json::to_value(&m.report)?) {
        o.extend(rep);
        // The fill height over the section's narrowest width (a cylinder's diameter, a cube's side).
        let width = Formwork::parse(&m.formwork.spec)?.min_width_mm();
        o.insert("h_over_d".into(), (m.report.measures.fill_height_mm / width).into());
        o.insert("formwork".into(), serde_json::to_value(&m.formwork)?);
        o.insert("aggregate".into(), m.aggregate.clone().into());
    }
    Ok(out)
}

fn print_pack(s: &Stored) -> Result<()> {
    let m: SpecimenMeta = meta_of(&s.record, "specimen", "id")?;
    let (r, ms) = (&m.report, &m.report.measures);
    println!("{} {}", if s.already_stored { "already stored:" } else { "stored" }, s.id);
    println!("  {}", s.record.summary);
    println!(
        "  {} particles, {} lost, {} layers; fill height {:.2} mm (surface {:.2} mm)",
        r.count, ms.lost, r.layers, ms.fill_height_mm, ms.surface_height_mm
    );
    println!(
        "  φ_bulk {:.4}, φ_slab {:.4} (±{:.2} %), φ_global {:.4}; {:.2} contacts/particle; max overlap {:.2} % of d",
        ms.phi_bulk,
        ms.phi_slab,
        100.0 * ms.phi_slab_stat_rel,
        r.phi_global,
        r.coordination,
        100.0 * r.max_overlap_rel
    );
    println!(
        "  settled after {:.1} ms simulated ({} steps of {:.4} ms; {} particles still moving) in {:.1} s wall, \
         {:.3e} particle-steps/s",
        r.settle_ms, r.steps, r.dt_ms, r.moving_at_end, r.wall_s, r.particle_steps_per_s
    );
    Ok(())
}

/// Runs `work` with the progress of its pours on stderr ([`crate::progress`]).
pub fn with_progress<T>(
    label: &str,
    work: impl FnOnce(&mut dyn FnMut(&Progress)) -> vspec::Result<T>,
) -> vspec::Result<T> {
    let bar = crate::progress::Progress::fraction(&format!("pack {label}"));
    work(&mut |p: &Progress| bar.set_fraction(p.inserted as f64 / p.total.max(1) as f64, &pour_message(p)))
}

/// Packs, with its progress on stderr.
pub fn pack_one(store: &mut Runner, aggregate: &str, formwork: &Formwork, p: &PackParams) -> Result<Stored> {
    let agg = store.resolve(aggregate)?;
    Ok(with_progress(&formwork.spec, |progress| runner::store_packed(store, &agg, formwork, p, progress))?)
}

/// Runs `vspec pack`.
pub fn pack(root: &Path, args: PackArgs) -> Result<ExitCode> {
    let formwork = Formwork::parse(&args.formwork)?;
    let p = args.protocol.params();
    p.validate()?;
    let Some(curve) = &args.grading else {
        let mut store = crate::open_existing_store(root)?;
        let aggregate = args.aggregate.as_deref().unwrap_or_default();
        let s = pack_one(&mut store, aggregate, &formwork, &p)?;
        if args.protocol.json {
            println!("{}", serde_json::to_string_pretty(&pack_json(&s)?)?);
        } else {
            print_pack(&s)?;
        }
        return Ok(ExitCode::SUCCESS);
    };
    let height = match (args.height_mm, runner::nominal::default_height_mm(&formwork)) {
        (Some(h), _) | (None, Some(h)) => h,
        (None, None) => bail!(
            "height-mm = missing: expected the height to fill the {} formwork to, mm (only a cube has a default, its edge)",
            formwork.spec
        ),
    };
    runner::nominal::check_height(height)?;
    let draw = vspec::aggregate::AggregateParams {
        grading: vspec::grading::GradingCurve::resolve(curve)?,
        cut_mm: args.cut_mm,
        volume_mm3: formwork.area_mm2() * height,
        phi: runner::nominal::PHI_FIRST,
        convention: vspec::aggregate::Convention::Spheres,
        within: vspec::grading::Within::LogUniform,
        density_g_per_mm3: args.density,
        seed: args.aggregate_seed,
    };
    draw.validate()?;
    let mut store = crate::open_store(root)?;
    let n = with_progress(&formwork.spec, |progress| {
        runner::pour_to_height(&mut store, &draw, &formwork, height, &p, progress)
    })?;
    if args.protocol.json {
        let mut out = pack_json(&n.packed)?;
        out["nominal"] = json!({"height_mm": n.height_mm, "d_max_mm": n.d_max_mm, "passes": n.passes});
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for (k, pass) in n.passes.iter().enumerate() {
            println!(
                "pass {}: φ {:.4} of A·H in spheres → fill height {:.2} mm (aggregate {}, packed {})",
                k + 1,
                pass.phi,
                pass.fill_height_mm,
                &pass.aggregate[..12],
                &pass.packed[..12]
            );
        }
        println!(
            "filled to {:.2} mm of a nominal {} mm (within D_max/2 = {:.1} mm)",
            n.fill_height_mm(),
            n.height_mm,
            0.5 * n.d_max_mm
        );
        print_pack(&n.packed)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec clones`.
pub fn clones(root: &Path, args: ClonesArgs) -> Result<ExitCode> {
    if !(args.area_mm2.is_finite() && args.area_mm2 > 0.0) {
        bail!("area-mm2 = {}: expected an area > 0 mm²", args.area_mm2);
    }
    let p = args.protocol.params();
    p.validate()?;
    if !(1..=1000).contains(&args.replicates) {
        bail!("replicates = {}: expected 1 to 1000 clone sets", args.replicates);
    }
    let Some(last_seed) = p.seed.checked_add(args.replicates - 1) else {
        bail!("replicates = {}: seed {} + replicates − 1 overflows a 64-bit seed", args.replicates, p.seed);
    };
    let mut specs = Vec::new();
    for shape in &args.shapes {
        let spec = vspec::geometry::formwork::clone_spec(shape.trim(), &args.prism, args.area_mm2)?;
        specs.push((shape.trim().to_string(), Formwork::parse(&spec)?));
    }
    let mut store = crate::open_existing_store(root)?;
    let agg = store.resolve(&args.aggregate)?;
    // Check every formwork before packing any, so that a bad one stores nothing.
    let d = runner::aggregate_particles(&store, &agg)?.d_mm;
    for (_, f) in &specs {
        vspec::pack::check_formwork(f, &d)?;
    }
    let mut replicates = Vec::new();
    let mut reports = Vec::new();
    let mut all = Vec::new();
    for seed in p.seed..=last_seed {
        let mut ids = serde_json::Map::new();
        for (shape, f) in &specs {
            let s = pack_one(&mut store, &agg, f, &PackParams { seed, ..p })?;
            ids.insert(shape.clone(), Value::String(s.id.clone()));
            all.push(s.id[..12].to_string());
            reports.push(pack_json(&s)?);
            if !args.protocol.json {
                print_pack(&s)?;
            }
        }
        replicates.push(json!({"seed": seed, "ids": ids}));
    }
    if args.protocol.json {
        let mut out = json!({"ids": replicates[0]["ids"], "specimens": reports});
        if args.replicates > 1 {
            out["replicates"] = Value::Array(replicates);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else if args.replicates > 1 {
        println!("compare them: vspec compare {}", all.join(" "));
    }
    Ok(ExitCode::SUCCESS)
}

/// Compares load results of clones on peak stress and modulus.
fn compare_results(store: &Store, args: &CompareArgs) -> Result<ExitCode> {
    use vspec::load::{ResultRow, compare_results};
    let mut rows = Vec::new();
    for given in &args.ids {
        let id = store.resolve(given)?;
        let m: ResultMeta = meta_of(&store.object(&id)?, "result", "id")?;
        rows.push(ResultRow {
            id: id.clone(),
            specimen: m.specimen.clone(),
            aggregate: m.aggregate.clone(),
            shape: m.shape.clone(),
            case_key: m.case_key.clone(),
            peak_stress_mpa: m.number("peak_stress_mpa").unwrap_or(f64::NAN),
            e_mpa: m.number("e_mpa").unwrap_or(f64::NAN),
            rel_peak_diff: 0.0,
            rel_e_diff: 0.0,
        });
    }
    let c = compare_results(rows);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "same aggregate: {}; same case: {}",
        if c.same_aggregate { "yes" } else { "NO" },
        if c.same_case { "yes" } else { "NO" }
    );
    println!(
        "{:<12} {:<12} {:<9} {:>11} {:>9} {:>10} {:>9}",
        "result", "specimen", "shape", "peak MPa", "Δ %", "E MPa", "Δ %"
    );
    for r in &c.results {
        println!(
            "{:<12} {:<12} {:<9} {:>11.4} {:>9.2} {:>10.2} {:>9.2}",
            &r.id[..12],
            r.specimen.chars().take(12).collect::<String>(),
            r.shape,
            r.peak_stress_mpa,
            100.0 * r.rel_peak_diff,
            r.e_mpa,
            100.0 * r.rel_e_diff
        );
    }
    println!(
        "largest differences: peak {:.2} %, E {:.2} %",
        100.0 * c.max_rel_peak_diff,
        100.0 * c.max_rel_e_diff
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec compare`.
pub fn compare(root: &Path, args: CompareArgs) -> Result<ExitCode> {
    let store = crate::open_existing_store(root)?;
    let first = store.resolve(&args.ids[0])?;
    if store.object(&first)?.kind == "result" {
        return compare_results(&store, &args);
    }
    let c = runner::cavalieri_check(&store, &args.ids)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        println!("same aggregate: {}", if c.same_aggregate { "yes" } else { "NO" });
        println!(
            "{:<12} {:<9} {:>10} {:>9} {:>10} {:>8} {:>9} {:>9}",
            "id", "shape", "area mm²", "ΔA %", "H mm", "ΔH %", "φ_bulk", "wall %"
        );
        for cmp in &c.specimens {
            let s = &cmp.specimen;
            println!(
                "{:<12} {:<9} {:>10.1} {:>9.4} {:>10.2} {:>8.3} {:>9.4} {:>9.3}",
                &s.id[..12],
                s.shape,
                s.area_mm2,
                100.0 * cmp.rel_area_diff,
                s.fill_height_mm,
                100.0 * cmp.rel_height_diff,
                s.phi_bulk,
                100.0 * cmp.wall_effect_rel
            );
        }
        if c.shapes.iter().any(|g| g.count > 1) {
            println!(
                "{:<9} {:>9} {:>3} {:>10} {:>8} {:>8} {:>13} {:>9}",
                "section", "P mm", "n", "mean H mm", "sd %", "se %", "ΔH %", "wall %"
            );
            for g in &c.shapes {
                println!(
                    "{:<9} {:>9.2} {:>3} {:>10.3} {:>8.3} {:>8.3} {:>7.3} ±{:>5.3} {:>9.3}",
                    g.shape,
                    g.perimeter_mm,
                    g.count,
                    g.fill_height_mm,
                    100.0 * g.sd_rel,
                    100.0 * g.se_rel,
                    100.0 * g.rel_height_diff,
                    100.0 * g.rel_height_diff_se,
                    100.0 * g.wall_effect_rel
                );
            }
            println!(
                "systematic difference of the sections' means from the first's {:.3} %",
                100.0 * c.systematic_rel
            );
        }
        if let Some(w) = c.wall_coefficient_mm {
            println!(
                "wall layer measured: ΔH/H = c·ΔP/A with c = {w:.3} mm (the model's (1 − k_w)·d_w/2 = {:.3} mm)",
                c.wall_coefficient_model_mm
            );
        }
        println!(
            "largest height difference from {} {:.3} % (tolerance {:.1} %; between any two {:.3} %): wall effect predicts {:.3} % (d_w = {:.2} mm), statistics ±{:.3} % (from {})",
            &c.reference[..c.reference.len().min(12)],
            100.0 * c.max_rel_height_diff,
            100.0 * c.tolerance,
            100.0 * c.rel_height_range,
            100.0 * c.wall_effect_rel,
            c.d_wall_mm,
            100.0 * c.statistical_rel,
            c.statistical_basis
        );
        println!("{}", if c.pass { "PASS" } else { "FAIL" });
    }
    Ok(if c.pass { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
