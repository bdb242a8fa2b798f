//! Every field of every parameter record counts in its recipe key: changing any single field
//! changes the key. The fields are found by serialising the record, so a field added to a
//! record and left out of its recipe fails here without anyone listing it.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use vspec::aggregate::{AggregateParams, Convention};
use vspec::cure::CureParams;
use vspec::geometry::formwork::Formwork;
use vspec::grading::{Within, builtin};
use vspec::load::Case;
use vspec::pack::PackParams;
use vspec::runner;

/// Values a string field may take instead of its own (the names of the records' enums).
const NAMES: [&str; 10] = [
    "glued",
    "lubricated",
    "plates",
    "compression",
    "tension",
    "total",
    "spheres",
    "log-uniform",
    "linear",
    "fuller",
];

/// Labels that name an input without changing what it makes: (record, JSON path). The grading's
/// name is a label: the same sieves and passings under another name draw the same particles.
const LABELS: [(&str, &str); 1] = [("aggregate", "/grading/name")];

/// Every leaf of `v` as a JSON pointer (arrays: every element, and the array itself).
fn leaves(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| leaves(x, format!("{at}/{k}"), out)),
        Value::Array(a) => {
            out.push(at.clone());
            a.iter().enumerate().for_each(|(k, x)| leaves(x, format!("{at}/{k}"), out));
        }
        _ => out.push(at),
    }
}

/// Other values for the leaf `v` (the first that parses and passes the record's checks is
/// taken): a number changed up or down, a flag flipped, another enum name, a
/// value for an absent option, an array one longer.
fn others(v: &Value) -> Vec<Value> {
    match v {
        Value::Number(n) => {
            let x = n.as_f64().unwrap();
            let (up, half, nudge) = (x * 1.5 + 1.0, x * 0.5, x + 1e-3);
            vec![
                serde_json::json!(up),
                serde_json::json!((x as u64) + 1),
                serde_json::json!(half),
                serde_json::json!(nudge),
            ]
        }
        Value::Bool(b) => vec![Value::Bool(!b)],
        Value::String(s) => NAMES.iter().filter(|n| *n != s).map(|n| Value::from(*n)).collect(),
        Value::Null => vec![serde_json::json!(0.5), serde_json::json!([1.0, 2.0]), serde_json::json!(3)],
        Value::Array(a) => {
            let mut longer = a.clone();
            longer.push(a.last().cloned().unwrap_or(serde_json::json!(0.25)));
            vec![Value::Array(longer)]
        }
        Value::Object(_) => vec![],
    }
}

/// Checks that each single-field change of `record` that still parses changes `key(record)`.
fn every_field_counts<T: Serialize + DeserializeOwned>(name: &str, record: &T, key: impl Fn(&T) -> String) {
    let base = serde_json::to_value(record).unwrap();
    let k0 = key(record);
    let mut paths = Vec::new();
    leaves(&base, String::new(), &mut paths);
    assert!(!paths.is_empty(), "{name}: no fields");
    for path in paths {
        // A case's `kind` is its type, not a field: the kinds are told apart below.
        if LABELS.contains(&(name, path.as_str())) || path == "/kind" {
            continue;
        }
        let changed = others(base.pointer(&path).unwrap()).into_iter().find_map(|v| {
            let mut doc = base.clone();
            *doc.pointer_mut(&path).unwrap() = v;
            serde_json::from_value::<T>(doc.clone()).ok().filter(|_| doc != base)
        });
        let changed = changed.unwrap_or_else(|| panic!("{name}{path}: no other value parses"));
        assert_ne!(key(&changed), k0, "{name}{path}: changing it leaves the recipe key as it was");
    }
}

/// A small B8 draw's parameters.
fn draw() -> AggregateParams {
    AggregateParams {
        grading: builtin("B8").unwrap(),
        cut_mm: 2.0,
        volume_mm3: 1e4,
        phi: 0.6,
        convention: Convention::Total,
        within: Within::Fuller { q: 0.5 },
        density_g_per_mm3: 2.65e-3,
        seed: 1,
    }
}

#[test]
fn every_field_of_every_parameter_record_changes_its_recipe_key() {
    let agg = draw();
    every_field_counts("aggregate", &agg, |p| runner::aggregate_recipe(p).key());
    let formwork = Formwork::parse("cube:30").unwrap();
    let pack = PackParams::default();
    every_field_counts("pack", &pack, |p| runner::pack_recipe("ab", &formwork, p).key());
    // The parents and the formwork count too.
    assert_ne!(
        runner::pack_recipe("ab", &formwork, &pack).key(),
        runner::pack_recipe("cd", &formwork, &pack).key()
    );
    let other = Formwork::parse("cylinder:30").unwrap();
    assert_ne!(
        runner::pack_recipe("ab", &formwork, &pack).key(),
        runner::pack_recipe("ab", &other, &pack).key()
    );
    let cure = CureParams::default();
    every_field_counts("cure", &cure, |p| runner::cure_recipe("ab", p).key());
    assert_ne!(runner::cure_recipe("ab", &cure).key(), runner::cure_recipe("cd", &cure).key());
    let mut keys = std::collections::BTreeSet::new();
    for kind in vspec::load::KINDS.iter().map(|k| k.name) {
        let case = Case::parse(&format!("kind = \"{kind}\"\n"), std::path::Path::new("case.toml")).unwrap();
        every_field_counts(kind, &case, |c| runner::case_recipe(c).key());
        keys.insert(runner::case_recipe(&case).key());
    }
    assert_eq!(keys.len(), vspec::load::KINDS.len(), "two kinds share a recipe key");
}

#[test]
fn the_engine_stages_recipes_carry_the_engines_version() {
    let engine = |r: vspec::store::canonical::Recipe| r.to_json()["inputs"]["engine"].as_u64();
    let formwork = Formwork::parse("cube:30").unwrap();
    let v = Some(vspec::dem::ENGINE_VERSION);
    assert_eq!(engine(runner::pack_recipe("ab", &formwork, &PackParams::default())), v, "pack");
    assert_eq!(engine(runner::cure_recipe("ab", &CureParams::default())), v, "cure");
    let case = Case::parse("kind = \"tension\"\n", std::path::Path::new("case.toml")).unwrap();
    assert_eq!(engine(runner::load_recipe("ab", &case)), v, "load");
    // The draw runs no engine: its objects stay valid across engines.
    assert_eq!(engine(runner::aggregate_recipe(&draw())), None, "aggregate");
}
