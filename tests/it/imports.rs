//! The module map: imports run downward only (docs/ARCHITECTURE.md, "Module map"). This test
//! reads every `crate::` path in `src/` (outside `src/bin`), fails on an import that the map
//! below does not allow, and fails on any cycle between top-level modules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What each top-level module may import. Anything not listed is forbidden; a module missing
/// from the map fails the test, so a new module must take its place here.
const ALLOWED: [(&str, &[&str]); 25] = [
    ("error", &[]),
    ("digest", &["error"]),
    ("rng", &["error"]),
    ("files", &["error"]),
    ("resources", &["error"]),
    ("geometry", &["error", "rng"]),
    ("grading", &["error", "files", "rng"]),
    ("material", &["error", "files"]),
    ("dem", &["error", "geometry", "rng"]),
    ("checkpoint", &["error", "files", "digest"]),
    ("specimen", &["error", "dem", "geometry"]),
    ("spall1d", &["error", "resources"]),
    ("aggregate", &["error", "rng", "grading", "geometry", "resources"]),
    ("pack", &["error", "rng", "dem", "geometry", "checkpoint", "resources", "specimen"]),
    ("cure", &["error", "dem", "geometry", "checkpoint", "specimen", "pack", "resources"]),
    ("load", &["error", "files", "dem", "geometry", "checkpoint", "specimen", "cure", "spall1d"]),
    ("calibrate", &["error", "material"]),
    ("cavalieri", &["error", "geometry"]),
    ("bench", &["error", "files", "rng", "dem", "geometry", "digest"]),
    ("store", &["error", "files", "digest"]),
    (
        "objects",
        &[
            "error",
            "store",
            "dem",
            "specimen",
            "aggregate",
            "pack",
            "cure",
            "load",
            "geometry",
            "grading",
            "material",
            "calibrate",
        ],
    ),
    ("report", &["error", "files", "dem", "specimen", "spall1d"]),
    (
        "runner",
        &[
            "error",
            "files",
            "digest",
            "rng",
            "geometry",
            "grading",
            "dem",
            "checkpoint",
            "specimen",
            "spall1d",
            "aggregate",
            "pack",
            "cure",
            "load",
            "cavalieri",
            "store",
            "objects",
            "report",
            "material",
            "calibrate",
        ],
    ),
    ("campaign", &["error", "files", "load", "runner", "store", "objects"]),
    (
        "study",
        &[
            "error",
            "files",
            "aggregate",
            "pack",
            "cure",
            "load",
            "geometry",
            "grading",
            "cavalieri",
            "runner",
            "store",
            "objects",
            "report",
            "campaign",
        ],
    ),
];

/// Modules compiled for tests only, which may reach anything.
const TEST_ONLY: [&str; 1] = ["fuzz"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules named by the `crate::` paths of `code` (comments removed). `crate::X`
/// with a capital X (the re-exported `Error` and `Result`) is the `error` module.
fn imports(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(at) = rest.find("crate::") {
            rest = &rest[at + "crate::".len()..];
            let names: Vec<String> = if let Some(body) = rest.strip_prefix('{') {
                let end = body.find('}').unwrap_or(body.len());
                body[..end].split(',').map(|s| s.trim().to_string()).collect()
            } else {
                vec![rest.to_string()]
            };
            for name in names {
                let head: String = name.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if head.is_empty() || head == "self" {
                    continue;
                }
                out.insert(if head.starts_with(char::is_uppercase) { "error".into() } else { head });
            }
        }
    }
    out
}

/// A cycle in `graph`, if there is one, as the path that closes it.
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        match state.get(n) {
            Some(1) => {
                let from = path.iter().position(|p| p == n).unwrap();
                let mut c = path[from..].to_vec();
                c.push(n.to_string());
                return Some(c);
            }
            Some(2) => return None,
            _ => {}
        }
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, state, path) {
                return Some(c);
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    graph.keys().find_map(|n| visit(n, graph, &mut state, &mut Vec::new()))
}

#[test]
fn imports_run_downward_only_and_no_module_imports_in_a_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let allowed: BTreeMap<&str, &[&str]> = ALLOWED.into_iter().collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut wrong = Vec::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let first = rel.iter().next().unwrap().to_str().unwrap();
        if first == "bin" || first == "lib.rs" {
            continue;
        }
        let module = first.trim_end_matches(".rs").to_string();
        if TEST_ONLY.contains(&module.as_str()) {
            continue;
        }
        let code = std::fs::read_to_string(file).unwrap();
        let Some(may) = allowed.get(module.as_str()) else {
            wrong.push(format!("{}: module {module} is not in the map", rel.display()));
            continue;
        };
        for dep in imports(&code) {
            if dep == module {
                continue;
            }
            if !may.contains(&dep.as_str()) {
                wrong.push(format!("{}: {module} imports {dep}", rel.display()));
            }
            graph.entry(module.clone()).or_default().insert(dep);
        }
    }
    assert!(wrong.is_empty(), "imports the module map forbids:\n{}", wrong.join("\n"));
    assert_eq!(cycle(&graph), None, "an import cycle");
}

#[test]
fn the_map_itself_is_acyclic_and_the_reader_finds_grouped_and_inline_paths() {
    let graph: BTreeMap<String, BTreeSet<String>> =
        ALLOWED.iter().map(|(m, d)| (m.to_string(), d.iter().map(|s| s.to_string()).collect())).collect();
    assert_eq!(cycle(&graph), None);
    let mut looped = graph.clone();
    looped.get_mut("error").unwrap().insert("store".into());
    assert!(cycle(&looped).is_some(), "the cycle finder misses error -> store -> error");
    let found = imports("use crate::{dem::Wall, Error};\nlet x = crate::store::hex(b); // crate::runner\n");
    assert_eq!(found, ["dem", "error", "store"].into_iter().map(String::from).collect());
}
