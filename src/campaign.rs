//! Campaigns: specimens × load cases. A campaign file names cured specimens (by id, or as the
//! cured clones of an aggregate) and cases (inline tables or case files); every pair that is
//! already in the store comes back without a simulation, the others run in parallel, and the
//! results go into one table (Parquet and CSV).
//!
//! ```toml
//! specimens = ["7b68bc12197c"]          # cured specimens (ids or unique prefixes)
//! clones_of = ["c81964383f7c"]          # … and every cured specimen of these aggregates
//!
//! [[cases]]
//! kind = "compression"                  # inline, as in a case file
//! name = "lubricated"                   # optional; default: the kind
//!
//! [[cases]]
//! file = "tension.toml"                 # a case file, relative to the campaign file (its
//!                                       # name: the file's stem)
//! ```

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Deserialize;

use crate::load::Case;
use crate::objects::meta_of;
use crate::objects::result::ResultMeta;
use crate::objects::specimen::{SpecimenMeta, SpecimenState};
use crate::runner::{self, LoadPair, Runner, Stored};
use crate::store::Store;
use crate::store::parquet::{Column, ColumnData, write_table};
use crate::{Error, Result};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    #[serde(default)]
    specimens: Vec<String>,
    #[serde(default)]
    clones_of: Vec<String>,
    #[serde(default)]
    cases: Vec<toml::Table>,
}

/// A parsed campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// Specimen ids or prefixes, as given.
    pub specimens: Vec<String>,
    /// Aggregate ids or prefixes whose cured specimens join the campaign.
    pub clones_of: Vec<String>,
    /// The cases, resolved, in order, with their names (a file's stem, an inline `name`, or
    /// the kind).
    pub cases: Vec<(String, Case)>,
}

impl Campaign {
    /// Reads a campaign file (at most 1 MiB); case files are read relative to it.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::files::read_text_at_most(path, "campaign", 1 << 20)?;
        let file_err = |message: String| Error::File { path: path.to_path_buf(), line: 0, message };
        let raw: CampaignFile =
            toml::from_str(&text).map_err(|e| crate::files::toml_error(path, &text, &e))?;
        let cases = parse_cases(raw.cases, path)?;
        if cases.is_empty() {
            return Err(file_err("cases: expected at least one [[cases]] table".into()));
        }
        if raw.specimens.is_empty() && raw.clones_of.is_empty() {
            return Err(file_err("expected specimens = [IDS] or clones_of = [AGGREGATE IDS]".into()));
        }
        Ok(Self { specimens: raw.specimens, clones_of: raw.clones_of, cases })
    }

    /// The full ids of the campaign's cured specimens, in order (listed ones first, then each
    /// aggregate's cured specimens by shape and id), without repeats. Refuses a listed id
    /// that is not a cured specimen and an aggregate without cured specimens.
    pub fn specimen_ids(&self, store: &Store) -> Result<Vec<String>> {
        let mut out: Vec<String> = Vec::new();
        for given in &self.specimens {
            let id = store.resolve(given)?;
            runner::specimen_meta(store, &id, "specimens", SpecimenState::Cured)?;
            if !out.contains(&id) {
                out.push(id);
            }
        }
        let mut all = Vec::new();
        for rec in store.list(Some("specimen"))? {
            let meta: SpecimenMeta = meta_of(&rec, "specimen", "specimens")?;
            all.push((rec.id, meta));
        }
        for given in &self.clones_of {
            let agg = store.resolve(given)?;
            let mut found: Vec<(String, String)> = all
                .iter()
                .filter(|(_, m)| m.state == SpecimenState::Cured && m.aggregate == agg)
                .map(|(id, m)| (m.formwork.shape.clone(), id.clone()))
                .collect();
            if found.is_empty() {
                return Err(Error::invalid("clones_of", &agg, "an aggregate with cured specimens"));
            }
            found.sort();
            for (_, id) in found {
                if !out.contains(&id) {
                    out.push(id);
                }
            }
        }
        Ok(out)
    }
}

/// The cases of a campaign or study, in order, with their names (an inline `name`, a case
/// file's stem, or the kind): each table is an inline case or `file = "CASE.toml"`, read
/// relative to `path`.
pub fn parse_cases(raw: Vec<toml::Table>, path: &Path) -> Result<Vec<(String, Case)>> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut cases = Vec::with_capacity(raw.len());
    for (k, mut table) in raw.into_iter().enumerate() {
        let name = match table.remove("name") {
            Some(toml::Value::String(n)) => Some(n),
            Some(other) => {
                return Err(Error::invalid_at("cases", k, format!("name = {other}"), "a name in quotes"));
            }
            None => None,
        };
        let case = match table.get("file") {
            Some(toml::Value::String(f)) if table.len() == 1 => {
                let path = base.join(f);
                let case = Case::read(&path)?;
                let stem = path.file_stem().map(|s| s.to_string_lossy().to_string());
                cases.push((name.or(stem).unwrap_or_else(|| case.kind().into()), case));
                continue;
            }
            Some(_) => {
                return Err(Error::invalid_at(
                    "cases",
                    k,
                    "file with other keys",
                    "either file = \"CASE.toml\" alone or an inline case",
                ));
            }
            None => Case::parse(&toml::to_string(&table).unwrap_or_default(), path).map_err(|e| match e {
                Error::InvalidParameter { name, value, expected } => {
                    Error::InvalidParameter { name: format!("cases[{k}].{name}"), value, expected }
                }
                e => e,
            })?,
        };
        cases.push((name.unwrap_or_else(|| case.kind().into()), case));
    }
    Ok(cases)
}

/// What a campaign did.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Every pair's result, specimens outer, cases inner.
    pub results: Vec<Stored>,
    /// How many pairs were simulated now (the others were in the store).
    pub computed: usize,
    /// The results table files written.
    pub tables: Vec<PathBuf>,
}

/// Runs `campaign` on `store`: looks every (specimen, case) pair up, simulates the missing ones
/// in parallel, stores them in order, and writes the results table to `out` + `.parquet` and
/// `.csv`. `progress(done, total)` is called as pairs finish.
pub fn run(
    store: &mut Runner,
    campaign: &Campaign,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Outcome> {
    let ids = campaign.specimen_ids(store)?;
    let mut pairs = Vec::new();
    for id in &ids {
        for (name, case) in &campaign.cases {
            pairs.push(runner::prepare_load(store, id, case, name)?);
        }
    }
    let results = run_pairs(store, pairs, progress)?;
    let fresh = results.iter().filter(|s| !s.already_stored).count();
    let tables = write_results(&results, out)?;
    Ok(Outcome { results, computed: fresh, tables })
}

/// Runs the pairs that are not stored in parallel (each is deterministic whatever the thread
/// count) and stores each as soon as it is done, so that an interrupted run keeps its finished
/// pairs; returns every pair's result in order. `progress(done, total)` is called as pairs
/// finish.
pub fn run_pairs(
    store: &mut Runner,
    pairs: Vec<LoadPair>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Stored>> {
    let total = pairs.len();
    let done = std::sync::atomic::AtomicUsize::new(
        pairs.iter().filter(|p| matches!(p, LoadPair::Stored(_))).count(),
    );
    progress(done.load(std::sync::atomic::Ordering::Relaxed), total);
    let shared = std::sync::Mutex::new(&mut *store);
    let stored: Vec<Result<Stored>> = pairs
        .into_par_iter()
        .map(|p| match p {
            LoadPair::Stored(s) => Ok(*s),
            LoadPair::Todo(job) => {
                let out = job.run(&mut |_| {})?;
                let mut store = shared.lock().map_err(|_| Error::Store("a campaign worker failed".into()))?;
                let s = job.finish(&mut store, &out)?;
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(n, total);
                Ok(s)
            }
        })
        .collect();
    stored.into_iter().collect()
}

/// The numbers of a result that its tables carry (null where one does not apply).
pub const RESULT_NUMBERS: [&str; 9] = [
    "peak_stress_mpa",
    "strain_at_peak",
    "strain_at_peak_platen",
    "e_mpa",
    "e_platen_mpa",
    "r2_linear",
    "poisson_ratio",
    "transits_to_peak",
    "largest_fragment_mass_share",
];

/// Writes the results table (one row per result) as `<out>.parquet` and `<out>.csv`. A value
/// that does not apply to a result (no peak in a drop, no E in a spall) is null in Parquet and
/// empty in the CSV, whose text fields are quoted where they need it.
pub fn write_results(results: &[Stored], out: &Path) -> Result<Vec<PathBuf>> {
    let metas: Vec<ResultMeta> =
        results.iter().map(|s| meta_of(&s.record, "result", "results")).collect::<Result<_>>()?;
    let text = |f: &dyn Fn(&ResultMeta) -> String| metas.iter().map(f).collect::<Vec<String>>();
    let num = |k: &str| metas.iter().map(|m| m.number(k).filter(|x| x.is_finite())).collect::<Vec<_>>();
    let strs = [
        ("result", results.iter().map(|s| s.id.clone()).collect::<Vec<String>>()),
        ("specimen", text(&|m| m.specimen.clone())),
        ("shape", text(&|m| m.shape.clone())),
        ("case", text(&|m| m.case_name.clone())),
        ("case_key", text(&|m| m.case_key.clone())),
    ];
    let nums: Vec<(&str, Vec<Option<f64>>)> = RESULT_NUMBERS.iter().map(|k| (*k, num(k))).collect();
    // Bonds broken is a count.
    let broken: Vec<Option<u64>> = num("broken").iter().map(|b| b.map(|b| b as u64)).collect();
    let mut columns: Vec<Column<'_>> =
        strs.iter().map(|(n, v)| Column { name: n, data: ColumnData::Str(v) }).collect();
    columns.extend(nums.iter().map(|(n, v)| Column { name: n, data: ColumnData::OptF64(v) }));
    columns.push(Column { name: "broken", data: ColumnData::OptU64(&broken) });
    let with = |ext: &str| {
        let mut p = out.as_os_str().to_owned();
        p.push(ext);
        PathBuf::from(p)
    };
    let (parquet, csv) = (with(".parquet"), with(".csv"));
    if let Some(dir) = parquet.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    write_table(&parquet, &columns, &[("vspec_table", "vspec/campaign-results/v2")])?;
    write_csv(&csv, &columns, results.len())?;
    Ok(vec![parquet, csv])
}

/// Writes `columns` (`rows` long) as CSV at `path`: a header, then one record per row, quoted
/// where a field needs it; a null is an empty field.
pub fn write_csv(path: &Path, columns: &[Column<'_>], rows: usize) -> Result<()> {
    let csv_err = |e: csv::Error| Error::io(path, std::io::Error::other(e));
    crate::files::write_atomically(path, |f| {
        let mut w = csv::Writer::from_writer(f);
        w.write_record(columns.iter().map(|c| c.name)).map_err(csv_err)?;
        for row in 0..rows {
            w.write_record(columns.iter().map(|c| c.data.display(row))).map_err(csv_err)?;
        }
        w.flush().map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_where_they_need_it_and_nulls_are_empty() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let names: Vec<String> =
            ["plain", "with, comma", "say \"hi\""].iter().map(|s| s.to_string()).collect();
        let x = [Some(0.25), None, Some(1e-300)];
        let cols = [
            Column { name: "case", data: ColumnData::Str(&names) },
            Column { name: "e_mpa", data: ColumnData::OptF64(&x) },
        ];
        write_csv(&path, &cols, 3).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "case,e_mpa\nplain,0.25\n\"with, comma\",\n\"say \"\"hi\"\"\",1e-300\n");
    }
}
