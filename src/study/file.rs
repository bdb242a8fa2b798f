//! The study file (docs/STUDIES.md): its sections, the grid its list values span, and the
//! cells, checked against the store before anything runs.
//!
//! ```toml
//! name = "kappa-sweep"            # optional; default: the file's stem
//!
//! [aggregate]                     # as `vspec aggregate`; or id = "…" for a stored set
//! grading = "B8"
//! cut_mm = 4
//! fill = "box:30x30x100"          # or leave it out and give [pack] height_mm
//! seed = [1, 2, 3]                # a list is a grid axis
//!
//! [pack]                          # formwork = "…", or clones = [shapes] on section_mm2
//! formwork = "cube:30"
//! mu = 0.1                        # any packing-protocol field
//!
//! [cure]                          # material = NAME|ID, then any curing-protocol field
//! kappa = [1e-5, 1e-4]
//!
//! [[cases]]                       # as a campaign's: inline, or file = "CASE.toml"
//! kind = "compression"
//! ```

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value as Json;
use toml::Value;

use super::{Axis, Cell, Source, Study};
use crate::aggregate::{AggregateParams, Convention, Fill};
use crate::cure::CureParams;
use crate::geometry::formwork::{Formwork, clone_spec};
use crate::grading::{GradingCurve, Within};
use crate::pack::PackParams;
use crate::runner;
use crate::store::Store;
use crate::{Error, Result};

/// The most cells a study may have.
pub const MAX_CELLS: usize = 100_000;

const TOP_KEYS: [&str; 5] = ["name", "aggregate", "pack", "cure", "cases"];
const AGGREGATE_KEYS: [&str; 11] = [
    "grading",
    "cut_mm",
    "fill",
    "volume_mm3",
    "phi",
    "convention",
    "within",
    "within_q",
    "density_g_per_mm3",
    "seed",
    "id",
];
const PACK_OWN: [&str; 5] = ["formwork", "clones", "section_mm2", "prism", "height_mm"];
const CURE_OWN: [&str; 1] = ["material"];

/// One point of a section: its values, and its index on each of the section's axes.
type Point = (toml::Table, Vec<usize>);

impl Study {
    /// Reads the study at `path` (at most 1 MiB) and resolves it against `store`: every key,
    /// value, id and material is checked, and the grid expanded, before anything runs.
    pub fn load(path: &Path, store: &Store) -> Result<Self> {
        let text = crate::files::read_text_at_most(path, "study", 1 << 20)?;
        let mut top: toml::Table =
            toml::from_str(&text).map_err(|e| crate::files::toml_error(path, &text, &e))?;
        if let Some(k) = top.keys().find(|k| !TOP_KEYS.contains(&k.as_str())) {
            return Err(unknown("", k, &TOP_KEYS));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let name = match top.remove("name") {
            Some(Value::String(n)) if valid_name(&n) => n,
            Some(v) => return Err(Error::invalid("name", v, "a name of letters, digits, '-', '_' and '.'")),
            None => path.file_stem().map_or_else(|| "study".into(), |s| s.to_string_lossy().to_string()),
        };
        let section = |top: &mut toml::Table, key: &str| match top.remove(key) {
            Some(Value::Table(t)) => Ok(t),
            Some(v) => Err(Error::invalid(key, v, format!("a [{key}] table"))),
            None => Ok(toml::Table::new()),
        };
        let (agg, pack, cure) =
            (section(&mut top, "aggregate")?, section(&mut top, "pack")?, section(&mut top, "cure")?);
        let cases = match top.remove("cases") {
            Some(Value::Array(a)) => a
                .into_iter()
                .enumerate()
                .map(|(k, v)| match v {
                    Value::Table(t) => Ok(t),
                    v => Err(Error::invalid_at("cases", k, v, "a [[cases]] table")),
                })
                .collect::<Result<Vec<_>>>()?,
            Some(v) => return Err(Error::invalid("cases", v, "[[cases]] tables")),
            None => Vec::new(),
        };
        let cases = crate::campaign::parse_cases(cases, path)?;
        if cases.is_empty() {
            return Err(Error::invalid("cases", "none", "at least one [[cases]] table"));
        }
        for (k, (n, _)) in cases.iter().enumerate() {
            if cases[..k].iter().any(|(m, _)| m == n) {
                return Err(Error::invalid_at("cases", k, format!("name {n}"), "a name no other case has"));
            }
        }
        check_keys("aggregate", &agg, &AGGREGATE_KEYS)?;
        let mut axes = Vec::new();
        let agg_points = expand("aggregate", &agg, &mut axes)?;
        let pack_points = expand("pack", &pack, &mut axes)?;
        let cure_points = expand("cure", &cure, &mut axes)?;
        axes.push(Axis { name: "case".into(), labels: cases.iter().map(|c| c.0.clone()).collect() });
        let total = agg_points.len() * pack_points.len() * cure_points.len() * cases.len();
        if total > MAX_CELLS {
            return Err(Error::invalid("the grid", format!("{total} cells"), format!("at most {MAX_CELLS}")));
        }
        let sources = agg_points.iter().map(|(t, _)| source(t, base, store)).collect::<Result<Vec<_>>>()?;
        let packs = pack_points.iter().map(|(t, _)| pack_of(t)).collect::<Result<Vec<_>>>()?;
        let mut materials = HashMap::new();
        let cures =
            cure_points.iter().map(|(t, _)| cure_of(t, store, &mut materials)).collect::<Result<Vec<_>>>()?;
        let mut cells = Vec::with_capacity(total);
        for ((a, a_at), source) in agg_points.iter().zip(&sources) {
            for ((_, p_at), (formwork, shape, pack, height)) in pack_points.iter().zip(&packs) {
                let source = nominal(source, a, *height, formwork)?;
                if let Source::Draw { params, .. } = &source {
                    let d_max = params.grading.d_max_mm();
                    crate::pack::check_formwork_for(formwork, d_max, params.expected_volume_mm3())
                        .map_err(|e| within("pack", e))?;
                }
                for ((_, c_at), (material, cure)) in cure_points.iter().zip(&cures) {
                    for (k, case) in cases.iter().enumerate() {
                        let at = [a_at.as_slice(), p_at, c_at, &[k]].concat();
                        cells.push(Cell {
                            at,
                            source: source.clone(),
                            formwork: formwork.clone(),
                            shape: shape.clone(),
                            pack: *pack,
                            material: material.clone(),
                            cure: *cure,
                            case: case.clone(),
                        });
                    }
                }
            }
        }
        Ok(Self { name, path: path.to_path_buf(), axes, cells })
    }
}

fn valid_name(n: &str) -> bool {
    !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) && !n.starts_with('.')
}

/// `section.key: unknown key, expected one of …`.
fn unknown(section: &str, key: &str, allowed: &[&str]) -> Error {
    let name = if section.is_empty() { key.to_string() } else { format!("{section}.{key}") };
    Error::invalid(name, "an unknown key", format!("one of {}", allowed.join(", ")))
}

fn check_keys(section: &str, table: &toml::Table, allowed: &[&str]) -> Result<()> {
    match table.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(unknown(section, k, allowed)),
        None => Ok(()),
    }
}

/// A value as an axis label: strings as written, numbers in their shortest exact form.
fn label(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(x) => format!("{x:?}"),
        v => v.to_string(),
    }
}

/// The points of a section: the product of its list values (keys in order, the first
/// outermost), each list becoming an axis. An empty list is refused.
fn expand(section: &str, table: &toml::Table, axes: &mut Vec<Axis>) -> Result<Vec<Point>> {
    let mut points: Vec<Point> = vec![(toml::Table::new(), Vec::new())];
    for (key, value) in table {
        let values = match value {
            Value::Array(a) if a.is_empty() => {
                return Err(Error::invalid(
                    format!("{section}.{key}"),
                    "[]",
                    "at least one value (a list is a grid axis)",
                ));
            }
            Value::Array(a) => {
                axes.push(Axis { name: format!("{section}.{key}"), labels: a.iter().map(label).collect() });
                a.clone()
            }
            v => vec![v.clone()],
        };
        let listed = matches!(value, Value::Array(_));
        points = points
            .into_iter()
            .flat_map(|(t, at)| {
                values.iter().enumerate().map(move |(k, v)| {
                    let (mut t, mut at) = (t.clone(), at.clone());
                    t.insert(key.clone(), v.clone());
                    if listed {
                        at.push(k);
                    }
                    (t, at)
                })
            })
            .collect();
    }
    Ok(points)
}

/// Names an error's parameter within its section (`fill` → `aggregate.fill`).
fn within(section: &str, e: Error) -> Error {
    match e {
        Error::InvalidParameter { name, value, expected } if !name.starts_with(&format!("{section}.")) => {
            Error::InvalidParameter { name: format!("{section}.{name}"), value, expected }
        }
        e => e,
    }
}

fn number(section: &str, t: &toml::Table, key: &str) -> Result<Option<f64>> {
    match t.get(key) {
        None => Ok(None),
        Some(Value::Float(x)) => Ok(Some(*x)),
        Some(Value::Integer(i)) => Ok(Some(*i as f64)),
        Some(v) => Err(Error::invalid(format!("{section}.{key}"), v, "a number")),
    }
}

fn text<'a>(section: &str, t: &'a toml::Table, key: &str) -> Result<Option<&'a str>> {
    match t.get(key) {
        None => Ok(None),
        Some(Value::String(s)) => Ok(Some(s)),
        Some(v) => Err(Error::invalid(format!("{section}.{key}"), v, "a string in quotes")),
    }
}

/// The aggregate of one point of `[aggregate]`.
fn source(t: &toml::Table, base: &Path, store: &Store) -> Result<Source> {
    let s = "aggregate";
    if let Some(id) = text(s, t, "id")? {
        if let Some(k) = t.keys().find(|k| *k != "id") {
            return Err(Error::invalid(
                format!("{s}.{k}"),
                "given with id",
                "id alone (a stored set is drawn already)",
            ));
        }
        let rec = store
            .object(id)
            .map_err(|_| Error::invalid("aggregate.id", id, "the id of a stored aggregate"))?;
        runner::aggregate_meta(&rec, "aggregate.id")?;
        return Ok(Source::Stored(rec.id));
    }
    let grading = text(s, t, "grading")?.unwrap_or("B16");
    let curve = if grading.ends_with(".toml") || grading.ends_with(".csv") {
        let p: PathBuf = base.join(grading);
        GradingCurve::resolve(&p.to_string_lossy())
    } else {
        GradingCurve::resolve(grading)
    }
    .map_err(|e| within(s, e))?;
    let within_law = match text(s, t, "within")?.unwrap_or("loguniform") {
        "loguniform" | "log-uniform" => Within::LogUniform,
        "linear" => Within::Linear,
        "fuller" => Within::Fuller { q: number(s, t, "within_q")?.unwrap_or(0.5) },
        w => return Err(Error::invalid("aggregate.within", w, "loguniform, linear or fuller")),
    };
    let convention = match text(s, t, "convention")?.unwrap_or("total") {
        "total" => Convention::Total,
        "spheres" => Convention::Spheres,
        c => return Err(Error::invalid("aggregate.convention", c, "total or spheres")),
    };
    let seed = match t.get("seed") {
        None => 0,
        Some(Value::Integer(i)) if *i >= 0 => *i as u64,
        Some(v) => return Err(Error::invalid("aggregate.seed", v, "a whole number ≥ 0")),
    };
    let (fill, volume) = (text(s, t, "fill")?, number(s, t, "volume_mm3")?);
    let params = AggregateParams {
        grading: curve,
        cut_mm: number(s, t, "cut_mm")?.unwrap_or(2.0),
        volume_mm3: 0.0,
        phi: number(s, t, "phi")?.unwrap_or(0.70),
        convention,
        within: within_law,
        density_g_per_mm3: number(s, t, "density_g_per_mm3")?.unwrap_or(2.65e-3),
        seed,
    };
    let (volume_mm3, fill) = match (fill, volume) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                "aggregate.volume_mm3",
                "given with fill",
                "fill or volume_mm3, not both",
            ));
        }
        (Some(f), None) => (Fill::parse(f).map_err(|e| within(s, e))?.volume_mm3(), f.to_string()),
        (None, Some(v)) => (v, format!("{v} mm³")),
        // Poured to a height: the volume comes from [pack] (checked there).
        (None, None) => {
            for k in ["phi", "convention"] {
                if t.contains_key(k) {
                    return Err(Error::invalid(
                        format!("{s}.{k}"),
                        "given without fill",
                        "fill = \"…\" (a pour to [pack] height_mm sets φ itself)",
                    ));
                }
            }
            let draw = AggregateParams { volume_mm3: 1.0, ..params };
            draw.validate().map_err(|e| within(s, e))?;
            return Ok(Source::Nominal { draw, height_mm: f64::NAN });
        }
    };
    let params = AggregateParams { volume_mm3, ..params };
    params.validate().map_err(|e| within(s, e))?;
    Ok(Source::Draw { params, fill })
}

/// A cell's source, given its pack's nominal height: a pour to a height needs the height and
/// no fill, and a fill no height.
fn nominal(source: &Source, agg: &toml::Table, height: Option<f64>, formwork: &Formwork) -> Result<Source> {
    match (source, height) {
        (Source::Nominal { draw, .. }, Some(h)) => Ok(Source::Nominal { draw: draw.clone(), height_mm: h }),
        (Source::Nominal { draw, .. }, None) => match runner::nominal::default_height_mm(formwork) {
            Some(h) => Ok(Source::Nominal { draw: draw.clone(), height_mm: h }),
            None => Err(Error::invalid(
                "aggregate.fill",
                "none",
                format!(
                    "fill = \"…\", or [pack] height_mm for {} (only a cube's height defaults, to its edge)",
                    formwork.spec
                ),
            )),
        },
        (_, Some(_)) => {
            let key = if agg.contains_key("id") { "id" } else { "fill" };
            Err(Error::invalid(
                "pack.height_mm",
                format!("given with aggregate.{key}"),
                "height_mm without a fill (the set is drawn to fill the formwork to it)",
            ))
        }
        (s, None) => Ok(s.clone()),
    }
}

/// The formwork, shape, protocol and nominal height of one point of `[pack]`.
fn pack_of(t: &toml::Table) -> Result<(Formwork, String, PackParams, Option<f64>)> {
    let s = "pack";
    let p: PackParams = overlay(s, &PackParams::default(), t, &PACK_OWN)?;
    let spec = match (text(s, t, "formwork")?, text(s, t, "clones")?) {
        (Some(f), None) => {
            for k in ["section_mm2", "prism"] {
                if t.contains_key(k) {
                    return Err(Error::invalid(
                        format!("pack.{k}"),
                        "given with formwork",
                        "clones = [shapes] with it",
                    ));
                }
            }
            f.to_string()
        }
        (None, Some(shape)) => {
            let area = number(s, t, "section_mm2")?.ok_or_else(|| {
                Error::invalid("pack.section_mm2", "none", "the clones' cross-section area, mm²")
            })?;
            if !(area.is_finite() && area > 0.0) {
                return Err(Error::invalid("pack.section_mm2", format!("{area} mm²"), "an area > 0 mm²"));
            }
            clone_spec(shape, text(s, t, "prism")?.unwrap_or("regular:3"), area).map_err(|e| match e {
                Error::InvalidParameter { name, value, expected } if name == "shapes" => {
                    Error::invalid("pack.clones", value, expected)
                }
                e => within(s, e),
            })?
        }
        (Some(_), Some(_)) => {
            return Err(Error::invalid("pack.clones", "given with formwork", "formwork or clones, not both"));
        }
        (None, None) => {
            return Err(Error::invalid(
                "pack.formwork",
                "none",
                "formwork = \"cube:40\" (or clones = [shapes])",
            ));
        }
    };
    let formwork = Formwork::parse(&spec).map_err(|e| within(s, e))?;
    let height = number(s, t, "height_mm")?;
    if let Some(h) = height {
        runner::nominal::check_height(h)
            .map_err(|_| Error::invalid("pack.height_mm", format!("{h} mm"), "a height > 0 mm"))?;
    }
    p.validate().map_err(|e| within(s, e))?;
    let shape = runner::shape_name(&formwork).to_string();
    Ok((formwork, shape, p, height))
}

/// The material and protocol of one point of `[cure]`: the defaults, then the material's
/// contact law (k, κ, μ, the tangential ratio), then the section's own keys.
fn cure_of(
    t: &toml::Table,
    store: &Store,
    materials: &mut HashMap<String, CureParams>,
) -> Result<(Option<String>, CureParams)> {
    let s = "cure";
    let material = text(s, t, "material")?.map(str::to_string);
    let mut base = CureParams::default();
    if let Some(m) = &material {
        let law = match materials.get(m) {
            Some(p) => *p,
            None => {
                let p = runner::material_params(store, m).map_err(|e| within(s, e))?.1;
                materials.insert(m.clone(), p);
                p
            }
        };
        base = CureParams { k_mpa: law.k_mpa, kappa: law.kappa, mu: law.mu, kt_ratio: law.kt_ratio, ..base };
    }
    let p: CureParams = overlay(s, &base, t, &CURE_OWN)?;
    p.validate().map_err(|e| within(s, e))?;
    Ok((material, p))
}

/// `base` with the section's keys (other than its `own`) put in: each must be a field of the
/// record, with a value of the field's type (an optional number takes a number).
fn overlay<T: Serialize + DeserializeOwned>(
    section: &str,
    base: &T,
    t: &toml::Table,
    own: &[&str],
) -> Result<T> {
    let mut record = serde_json::to_value(base).map_err(|e| Error::Store(format!("{section}: {e}")))?;
    let Json::Object(fields) = &mut record else {
        return Err(Error::Store(format!("{section}: not a record")));
    };
    let allowed: Vec<String> = own.iter().map(|s| s.to_string()).chain(fields.keys().cloned()).collect();
    for (key, v) in t.iter().filter(|(k, _)| !own.contains(&k.as_str())) {
        let Some(old) = fields.get(key) else {
            return Err(unknown(section, key, &allowed.iter().map(String::as_str).collect::<Vec<_>>()));
        };
        let new = match (old, v) {
            (Json::Bool(_), Value::Boolean(b)) => Json::from(*b),
            (Json::Number(_) | Json::Null, Value::Float(x)) => Json::from(*x),
            (Json::Number(n), Value::Integer(i)) if n.is_u64() && *i >= 0 => Json::from(*i as u64),
            (Json::Number(_) | Json::Null, Value::Integer(i)) => Json::from(*i as f64),
            (Json::Bool(_), v) => return Err(Error::invalid(format!("{section}.{key}"), v, "true or false")),
            (_, v) => return Err(Error::invalid(format!("{section}.{key}"), v, "a number")),
        };
        fields.insert(key.clone(), new);
    }
    serde_json::from_value(record).map_err(|e| Error::invalid(section, "its keys", e.to_string()))
}
