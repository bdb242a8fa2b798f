//! `vspec catalog`, `show`, `verify` and `export`: they only read the store.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde_json::json;
use vspec::store::parquet::ColumnData;

/// Arguments of `vspec catalog`.
#[derive(Args)]
pub struct CatalogArgs {
    /// Only objects of this kind.
    #[arg(long, value_enum)]
    pub kind: Option<Kind>,
    /// Print JSON: [{id, id_prefix, kind, created_utc, summary}].
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Kind {
    Aggregate,
    Specimen,
    Case,
    Result,
    Material,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Self::Aggregate => "aggregate",
            Self::Specimen => "specimen",
            Self::Case => "case",
            Self::Result => "result",
            Self::Material => "material",
        }
    }
}

/// Arguments of `vspec show`.
#[derive(Args)]
pub struct ShowArgs {
    /// The object's id or a unique prefix of it.
    id: String,
    /// Print JSON: the whole catalog row (id, kind, layout, created_utc, summary, meta, tables,
    /// recipes, parents).
    #[arg(long)]
    json: bool,
}

/// Arguments of `vspec verify`.
#[derive(Args)]
pub struct VerifyArgs {
    /// Print JSON: {ok, mismatch, missing, orphan, clean}.
    #[arg(long)]
    json: bool,
}

/// Arguments of `vspec export`.
#[derive(Args)]
pub struct ExportArgs {
    /// The object's id or a unique prefix of it.
    id: String,
    /// Write the object's table as CSV to this file, or to stdout with `-` (a header line, then one row per particle).
    #[arg(long, value_name = "FILE", required_unless_present = "vtk")]
    csv: Option<PathBuf>,
    /// Write a specimen's particles as legacy VTK points with `diameter_mm` and `id`, for
    /// ParaView's glyph filter (sphere glyphs, scale by diameter_mm, factor 1).
    #[arg(long, value_name = "FILE")]
    vtk: Option<PathBuf>,
    /// Which table, for objects with several [default: the first]
    #[arg(long, value_name = "NAME")]
    table: Option<String>,
}

/// The first 12 characters of an id, as listings show it.
fn short(id: &str) -> &str {
    &id[..id.len().min(12)]
}

/// Runs `vspec catalog`.
pub fn catalog(root: &Path, args: CatalogArgs) -> Result<ExitCode> {
    // A store that does not exist is an error (a typo in --store), not an empty listing.
    let rows = crate::open_existing_store(root)?.list(args.kind.map(Kind::name))?;
    if args.json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| {
                json!({"id": r.id, "id_prefix": short(&r.id), "kind": r.kind, "created_utc": r.created_utc, "summary": r.summary})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if rows.is_empty() {
        println!("{}: no objects", root.display());
    } else {
        println!("{:<12}  {:<9}  {:<24}  summary", "id", "kind", "created (UTC)");
        for r in &rows {
            println!("{:<12}  {:<9}  {:<24}  {}", short(&r.id), r.kind, r.created_utc, r.summary);
        }
        println!("{} objects in {}", rows.len(), root.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec show`.
pub fn show(root: &Path, args: ShowArgs) -> Result<ExitCode> {
    let store = crate::open_existing_store(root)?;
    let rec = store.object(&store.resolve(&args.id)?)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rec)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{} {}", rec.kind, rec.id);
    println!("summary: {}", rec.summary);
    println!("layout:  {}; created {}", rec.layout, rec.created_utc);
    for t in &rec.tables {
        println!("table {}: {} rows in {}", t.name, t.rows, root.join(&t.file).display());
    }
    for p in &rec.parents {
        println!("parent ({}): {}", p.role, p.id);
    }
    for r in &rec.recipes {
        println!("recipe {}: {}", short(&r.key), r.recipe);
    }
    if rec.kind == "aggregate" {
        crate::aggregate::print_analysis(&vspec::runner::aggregate_meta(&rec, "id")?);
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec verify`; exits with 1 if an object's files are wrong or missing (orphans alone
/// are harmless leftovers of interrupted writes: reported, exit 0).
pub fn verify(root: &Path, args: VerifyArgs) -> Result<ExitCode> {
    let r = crate::open_existing_store(root)?.verify()?;
    let consistent = r.mismatch.is_empty() && r.missing.is_empty();
    if args.json {
        let mut v = serde_json::to_value(&r)?;
        v["clean"] = json!(r.is_clean());
        v["consistent"] = json!(consistent);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("ok: {} objects", r.ok.len());
        for m in &r.mismatch {
            println!("MISMATCH {}: files give {}", m.id, m.found);
        }
        for m in &r.missing {
            println!("MISSING {}: {}", m.id, m.file);
        }
        for o in &r.orphan {
            println!("ORPHAN {o} (no catalog row; left by an interrupted write; `vspec gc` removes it)");
        }
        if consistent {
            println!("store {} is consistent", root.display());
        }
    }
    Ok(if consistent { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// Arguments of `vspec gc`.
#[derive(Args)]
pub struct GcArgs {
    /// Only say what would be removed.
    #[arg(long)]
    dry_run: bool,
    /// Remove every checkpoint, the resumable ones of interrupted runs too.
    #[arg(long)]
    all_checkpoints: bool,
    /// Print JSON: {orphans, checkpoints, bytes, dry_run}.
    #[arg(long)]
    json: bool,
}

/// Runs `vspec gc`.
pub fn gc(root: &Path, args: GcArgs) -> Result<ExitCode> {
    let r = crate::open_existing_store(root)?.gc(args.dry_run, args.all_checkpoints)?;
    if args.json {
        let mut v = serde_json::to_value(&r)?;
        v["dry_run"] = json!(args.dry_run);
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    let verb = if args.dry_run { "would remove" } else { "removed" };
    for o in &r.orphans {
        println!("{verb} orphan {o}");
    }
    for c in &r.checkpoints {
        println!("{verb} stale checkpoint {c}");
    }
    println!(
        "{verb} {} orphan file(s) and {} checkpoint(s), {:.1} kB",
        r.orphans.len(),
        r.checkpoints.len(),
        r.bytes as f64 / 1e3
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `vspec export`.
pub fn export(root: &Path, args: ExportArgs) -> Result<ExitCode> {
    let store = crate::open_existing_store(root)?;
    let id = store.resolve(&args.id)?;
    let rec = store.object(&id)?;
    let name = match &args.table {
        Some(t) => t.clone(),
        None => rec.tables.first().map(|t| t.name.clone()).context("the object has no tables")?,
    };
    if !rec.tables.iter().any(|t| t.name == name) {
        bail!("table = {name}: expected one of {:?}", rec.tables.iter().map(|t| &t.name).collect::<Vec<_>>());
    }
    if let Some(vtk) = &args.vtk {
        if rec.kind != "specimen" {
            bail!("id = {}: expected a specimen for --vtk, not a {}", args.id, rec.kind);
        }
        let (x, d) = vspec::runner::specimen_spheres(&store, &id)?;
        vspec::report::vtk::write_spheres(vtk, &format!("vspec specimen {id}: {}", rec.summary), &x, &d)?;
        println!("wrote {} particles of specimen {} to {}", x.len(), short(&id), vtk.display());
    }
    let Some(csv) = &args.csv else {
        return Ok(ExitCode::SUCCESS);
    };
    let t = store.read(&id, &name)?;
    let cols: Vec<(&str, ColumnData<'_>)> =
        t.columns.iter().map(|(n, c)| (n.as_str(), c.as_data())).collect();
    let rows = cols.first().map_or(0, |(_, c)| c.len());
    let write = |out: &mut dyn Write| -> std::io::Result<()> {
        writeln!(out, "{}", cols.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(","))?;
        for row in 0..rows {
            let line: Vec<String> = cols.iter().map(|(_, c)| c.display(row)).collect();
            writeln!(out, "{}", line.join(","))?;
        }
        out.flush()
    };
    if csv.as_os_str() == "-" {
        // `--csv -`: the table on stdout, nothing else.
        return match write(&mut std::io::BufWriter::new(std::io::stdout().lock())) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
            _ => Ok(ExitCode::SUCCESS),
        };
    }
    vspec::files::write_atomically(csv, |file| {
        write(&mut std::io::BufWriter::new(file)).map_err(|e| vspec::Error::io(csv, e))
    })?;
    println!("wrote {rows} rows of {} {} ({name}) to {}", rec.kind, short(&id), csv.display());
    Ok(ExitCode::SUCCESS)
}

/// `vspec store …`
#[derive(clap::Subcommand)]
pub enum StoreCommand {
    /// Merge stores into one: the union of their objects by content id, every file verified
    /// against its hash first (docs/STORE.md, "Merging stores"). Exits 1 if an object was
    /// refused or a recipe key gives different ids in two stores.
    Merge(MergeArgs),
}

/// Arguments of `vspec store merge`.
#[derive(Args)]
pub struct MergeArgs {
    /// The stores to merge from (shards)
    #[arg(required = true, value_name = "SRC")]
    sources: Vec<PathBuf>,
    /// The store to merge into [default: --store]
    #[arg(long, value_name = "DST")]
    into: Option<PathBuf>,
    /// Print JSON: {merged, already_present, conflicts: [{recipe_key, src_id, dst_id}], bytes,
    /// recipes, refused: [{source, id, reason}], into}
    #[arg(long)]
    json: bool,
}

/// Runs `vspec store …`.
pub fn store_command(root: &Path, cmd: StoreCommand) -> Result<ExitCode> {
    match cmd {
        StoreCommand::Merge(a) => merge(a.into.as_deref().unwrap_or(root), &a.sources, a.json),
    }
}

fn merge(into: &Path, sources: &[PathBuf], as_json: bool) -> Result<ExitCode> {
    let mut dst = vspec::store::Store::open(into)?;
    let (mut merged, mut present, mut recipes, mut bytes) = (0, 0, 0, 0u64);
    let (mut conflicts, mut refused) = (Vec::new(), Vec::new());
    for src in sources {
        let opened = if src.canonicalize().ok() == into.canonicalize().ok() {
            Err(vspec::Error::invalid("SRC", src.display(), "a store other than the one merged into"))
        } else {
            vspec::store::Store::open_existing(src)
        };
        let r = match opened {
            Ok(s) => dst.merge_from(&s, None)?,
            Err(e) => {
                let reason = format!("{e}");
                if !as_json {
                    eprintln!("REFUSED {}: {reason}", src.display());
                }
                refused.push(json!({"source": src, "id": null, "reason": reason}));
                continue;
            }
        };
        merged += r.merged.len();
        present += r.already_present.len();
        recipes += r.recipes;
        bytes += r.bytes;
        for c in &r.refused {
            if !as_json {
                eprintln!("REFUSED {} from {}: {}", c.id, src.display(), c.reason);
            }
            refused.push(json!({"source": src, "id": c.id, "reason": c.reason}));
        }
        for c in &r.conflicts {
            if !as_json {
                eprintln!(
                    "CONFLICT recipe {} gives {} in {} but {} in {}: the same inputs gave different \
                     objects, so a run was not deterministic (different vspec versions?); not merged",
                    c.recipe_key,
                    c.src_id,
                    src.display(),
                    c.dst_id,
                    into.display()
                );
            }
            conflicts.push(
                json!({"source": src, "recipe_key": c.recipe_key, "src_id": c.src_id, "dst_id": c.dst_id}),
            );
        }
        if !as_json {
            println!(
                "{}: {} objects merged ({:.1} kB), {} already present, {} recipes added",
                src.display(),
                r.merged.len(),
                r.bytes as f64 / 1e3,
                r.already_present.len(),
                r.recipes
            );
        }
    }
    let failed = !conflicts.is_empty() || !refused.is_empty();
    if as_json {
        let v = json!({
            "merged": merged, "already_present": present, "conflicts": conflicts, "bytes": bytes,
            "recipes": recipes, "refused": refused, "into": into,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "into {}: {merged} objects merged ({:.1} kB), {present} already present, {} refused, {} conflicts",
            into.display(),
            bytes as f64 / 1e3,
            refused.len(),
            conflicts.len()
        );
    }
    Ok(if failed { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}
