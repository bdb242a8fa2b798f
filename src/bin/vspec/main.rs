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
mod progress;
mod quickstart;
mod spall1d;
mod store;
mod study;
mod study_cluster;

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
    /// Worker threads [default: one per core]; the results are the same for any number.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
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
    /// Studies: one TOML file from grading to results; every list value is a grid axis, and
    /// what is stored is not run again (docs/STUDIES.md).
    #[command(subcommand)]
    Study(study::StudyCommand),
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
    /// Whole stores: merge shards into one.
    #[command(subcommand)]
    Store(store::StoreCommand),
    /// Benchmarks of whole workloads.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Print a shell completion script: `vspec completions bash > /etc/bash_completion.d/vspec`.
    Completions {
        /// The shell
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

/// Exit codes (docs/STORE.md, "Exit codes"): a check that found a failure (compare FAIL,
/// verify MISMATCH) exits 1; bad input, usage and any other error exit 2.
const FAILED: u8 = 2;

/// Prints a failed command's error: one line on stderr, or under `--json` one JSON object on
/// stdout, `{"error": {"field", "value", "expected"}}` (or `{"error": {"message"}}` for an error
/// that names no field).
fn report(message: &str, json: bool) {
    if !json {
        eprintln!("error: {message}");
        return;
    }
    // Every field error reads "FIELD = VALUE: expected EXPECTED" (vspec::Error::InvalidParameter).
    let parts = message.split_once(" = ").and_then(|(f, rest)| {
        rest.split_once(": expected ").map(|(v, e)| (f.to_string(), v.to_string(), e.to_string()))
    });
    let error = match parts {
        Some((field, value, expected)) if !field.contains(' ') => {
            serde_json::json!({"field": field, "value": value, "expected": expected})
        }
        _ => serde_json::json!({"message": message}),
    };
    println!("{}", serde_json::json!({ "error": error }));
}

/// A write to a closed pipe (`vspec … | head`) ends the command quietly instead of panicking.
fn quiet_on_closed_pipes() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info.payload_as_str().unwrap_or_default();
        if text.contains("Broken pipe") || text.contains("failed printing to stdout") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// The allocator's settings vspec runs with (glibc's tunables): blocks of 64 KiB and more are
/// mapped on their own and the heap is trimmed above 64 KiB, so that large freed blocks go
/// back to the system at once. glibc's default raises its mapping threshold after the first
/// large free (up to 32 MiB) and keeps such blocks in the heap from then on, whose holes the
/// resident set keeps: every neighbour-list rebuild frees and allocates arrays of that size.
/// A settled 50,000-sphere pour peaked at 0.519 KiB a particle with the default, 0.468 with
/// these (docs/ENGINE.md, "Memory layout").
const TUNABLES: &str = "glibc.malloc.mmap_threshold=65536:glibc.malloc.trim_threshold=65536";

/// Runs this same command again, in this process, with [`TUNABLES`] set, unless they are set
/// already (or the environment has its own `GLIBC_TUNABLES`, or `exec` fails: then it goes on
/// as it is). glibc reads its tunables only at the start of a process, and setting them from
/// inside (`mallopt`) would take `unsafe`, which this crate forbids.
fn with_allocator_tunables() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("GLIBC_TUNABLES").is_none()
        && let Ok(exe) = std::env::current_exe()
    {
        use std::os::unix::process::CommandExt;
        let mut args = std::env::args_os();
        let _ = std::process::Command::new(exe)
            .arg0(args.next().unwrap_or_else(|| "vspec".into()))
            .args(args)
            .env("GLIBC_TUNABLES", TUNABLES)
            .exec();
    }
}

fn main() -> ExitCode {
    // First, before anything this build compiled with AVX runs in earnest.
    if let Some(why) = vspec::resources::unsupported_processor() {
        report(why, std::env::args().any(|a| a == "--json"));
        return ExitCode::from(FAILED);
    }
    with_allocator_tunables();
    quiet_on_closed_pipes();
    let json = std::env::args().any(|a| a == "--json");
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            // One line: clap's first paragraph names the flag, the value and what was expected.
            let text = e.to_string();
            let first: Vec<&str> = text.lines().map(str::trim).take_while(|l| !l.is_empty()).collect();
            let line = first.join(" ");
            report(line.strip_prefix("error: ").unwrap_or(&line), json);
            return ExitCode::from(FAILED);
        }
        Err(e) => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
    };
    if let Some(n) = cli.threads {
        if n == 0 {
            report("threads = 0: expected at least 1 worker thread", json);
            return ExitCode::from(FAILED);
        }
        // The pool is built once, before any work; a second build cannot happen here.
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    }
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
        Command::Study(cmd) => study::run(&root, cmd),
        Command::Plot(args) => plot::run(&root, args),
        Command::Render(args) => pack::render(&root, args),
        Command::Catalog(args) => store::catalog(&root, args),
        Command::Show(args) => store::show(&root, args),
        Command::Verify(args) => store::verify(&root, args),
        Command::Gc(args) => store::gc(&root, args),
        Command::Export(args) => store::export(&root, args),
        Command::Store(cmd) => store::store_command(&root, cmd),
        Command::Bench(cmd) => bench::run(&root, cmd),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(shell, &mut Cli::command(), "vspec", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            report(&format!("{e:#}"), json);
            ExitCode::from(FAILED)
        }
    }
}
