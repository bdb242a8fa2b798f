//! The `vspec` command line: parses arguments, calls the library, prints. No physics here.

mod aggregate;
mod bench;
mod calibrate;
mod cure;
mod grading;
mod load;
mod material;
mod pack;
mod plot;
mod quickstart;
mod spall1d;
mod store;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use vspec::runner::{Policy, Runner};

/// vspec: virtual concrete specimens in a reproducible database (units: g, mm, ms, N, MPa).
#[derive(Parser)]
#[command(name = "vspec", version, about)]
struct Cli {
    /// The store's root directory.
    #[arg(long, global = true, env = "VSPEC_STORE", default_value = vspec::store::DEFAULT_ROOT, value_name = "DIR")]
    store: PathBuf,
    /// Long runs (pack, cure, load, campaign) write a checkpoint every this many simulated
    /// steps, and at least once a minute; rerunning the same command resumes from it.
    #[arg(long, global = true, default_value_t = 20_000, value_name = "STEPS")]
    checkpoint_every: u64,
    /// Ignore any checkpoint and start the run afresh.
    #[arg(long, global = true)]
    fresh: bool,
    #[command(subcommand)]
    command: Command,
}

/// The checkpoint policy from the command line, for every store the command opens.
static CHECKPOINTS: std::sync::OnceLock<Policy> = std::sync::OnceLock::new();

/// Opens (creating) the store at `root`, to run stages with the command line's checkpoint policy.
pub fn open_store(root: &std::path::Path) -> vspec::Result<Runner> {
    let s = vspec::store::Store::open(root)?;
    Ok(Runner::new(s, CHECKPOINTS.get().cloned().unwrap_or_default()))
}

/// Opens the existing store at `root`, to run stages with the command line's checkpoint policy.
pub fn open_existing_store(root: &std::path::Path) -> vspec::Result<Runner> {
    let s = vspec::store::Store::open_existing(root)?;
    Ok(Runner::new(s, CHECKPOINTS.get().cloned().unwrap_or_default()))
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline on the default store: a B8 cube filled to its 40 mm edge and two clones,
    /// cured as C30/37, compression and tension; prints E, f_ct, f_c and ν beside the class's,
    /// the catalog, the Cavalieri comparison and the strength table, and writes the pictures.
    Quickstart(quickstart::QuickstartArgs),
    /// The paper's 1D spall model (§2, eqs 1–13): a chain of overlapping segments, its left end
    /// driven by a velocity ramp and then released, integrated with Störmer–Verlet.
    #[command(allow_negative_numbers = true)]
    Spall1d(spall1d::Spall1dArgs),
    /// Grading (sieve) curves: list the built-in ones, show one.
    #[command(subcommand)]
    Grading(grading::GradingCommand),
    /// Named concretes: the classes of EN 1992-1-1 and the paper's 1D material.
    #[command(subcommand)]
    Material(material::MaterialCommand),
    /// Find the contact parameters (k, κ) that give a virtual specimen a named concrete's E
    /// and f_ct, and store them as a material that `cure --material` uses.
    Calibrate(calibrate::CalibrateArgs),
    /// Draw an aggregate set from a grading curve (or perturb a stored one) and store it.
    #[command(allow_negative_numbers = true)]
    Aggregate(aggregate::AggregateArgs),
    /// Pour a stored aggregate into a formwork in layers under gravity and store the packed
    /// specimen (paper §5.1).
    #[command(allow_negative_numbers = true)]
    Pack(pack::PackArgs),
    /// Pack one aggregate into a cube, a cylinder and a prism of equal cross-section (clones).
    #[command(allow_negative_numbers = true)]
    Clones(pack::ClonesArgs),
    /// The Cavalieri check: do clones of one aggregate reach the same fill height? Given load
    /// results, compares the clones' peak stress and modulus instead.
    Compare(pack::CompareArgs),
    /// Cure a packed specimen: ramp κ (cohesion), stiffen, strip the formwork, stand (§5.2).
    #[command(allow_negative_numbers = true)]
    Cure(cure::CureArgs),
    /// Run a load case on a cured specimen and store the result (`--help` lists the kinds).
    #[command(after_help = load::kinds_help())]
    Load(load::LoadArgs),
    /// Run specimens × load cases; pairs already in the store are not rerun.
    #[command(after_help = load::kinds_help())]
    Campaign(load::CampaignArgs),
    /// List stored load results.
    Results(load::ResultsArgs),
    /// Plot columns of a CSV table (a campaign's results, a parameter study) to a PNG.
    Plot(plot::PlotArgs),
    /// Draw a specimen's spheres, shaded, to a PNG (like the paper's Fig. 6).
    Render(pack::RenderArgs),
    /// List the stored objects: id prefix, kind, when it was stored, and its summary.
    Catalog(store::CatalogArgs),
    /// Show one stored object: recipe, parents, summary, files and report.
    Show(store::ShowArgs),
    /// Recompute every object's id from its files; report mismatches, missing and orphan files.
    Verify(store::VerifyArgs),
    /// Remove orphan files (left by interrupted writes) and stale checkpoints.
    Gc(store::GcArgs),
    /// Export an object's table as CSV, or a specimen as VTK points for ParaView.
    Export(store::ExportArgs),
    /// Benchmarks of whole workloads.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            // One line: clap's first paragraph names the flag, the value and what was expected.
            let text = e.to_string();
            let first: Vec<&str> = text.lines().map(str::trim).take_while(|l| !l.is_empty()).collect();
            eprintln!("{}", first.join(" "));
            return ExitCode::from(2);
        }
        Err(e) => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
    };
    let root = cli.store;
    let _ = CHECKPOINTS.set(Policy {
        every_steps: cli.checkpoint_every,
        fresh: cli.fresh,
        notice: Some(std::sync::Arc::new(|s: &str| eprintln!("{s}"))),
        ..Default::default()
    });
    let result = match cli.command {
        Command::Quickstart(args) => quickstart::run(&root, args),
        Command::Spall1d(args) => spall1d::run(&root, args),
        Command::Grading(cmd) => grading::run(cmd),
        Command::Material(cmd) => material::run(cmd),
        Command::Calibrate(args) => calibrate::run(&root, args),
        Command::Aggregate(args) => aggregate::run(&root, args),
        Command::Pack(args) => pack::pack(&root, args),
        Command::Clones(args) => pack::clones(&root, args),
        Command::Compare(args) => pack::compare(&root, args),
        Command::Cure(args) => cure::run(&root, args),
        Command::Load(args) => load::load(&root, args),
        Command::Results(args) => load::results(&root, args),
        Command::Campaign(args) => load::campaign(&root, args),
        Command::Plot(args) => plot::run(&root, args),
        Command::Render(args) => pack::render(&root, args),
        Command::Catalog(args) => store::catalog(&root, args),
        Command::Show(args) => store::show(&root, args),
        Command::Verify(args) => store::verify(&root, args),
        Command::Gc(args) => store::gc(&root, args),
        Command::Export(args) => store::export(&root, args),
        Command::Bench(cmd) => bench::run(cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
