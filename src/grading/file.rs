//! User curves from files. TOML: `name` (optional), `sieves_mm = [...]`, `passing_pct = [...]`.
//! CSV: two columns, sieve opening in mm and cumulative % passing by mass; an optional header
//! line and `#` comments are skipped. The name defaults to the file's stem.

use std::path::Path;

use serde::Deserialize;

use super::GradingCurve;
use crate::{Error, Result};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CurveFile {
    name: Option<String>,
    sieves_mm: Vec<f64>,
    passing_pct: Vec<f64>,
}

/// Reads a curve from a `.toml` or `.csv` file.
pub fn read(path: &Path) -> Result<GradingCurve> {
    parse(&crate::files::read_text(path, "grading")?, path)
}

/// Parses the text of the curve file `path` (TOML if it ends in `.toml`, else CSV).
pub fn parse(text: &str, path: &Path) -> Result<GradingCurve> {
    let text = text.to_string();
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let bad = |line: usize, message: String| Error::File { path: path.to_path_buf(), line, message };
    if path.extension().is_some_and(|e| e == "toml") {
        let f: CurveFile = toml::from_str(&text).map_err(|e| crate::files::toml_error(path, &text, &e))?;
        return GradingCurve::new(f.name.unwrap_or(stem), f.sieves_mm, f.passing_pct);
    }
    let (mut sieves, mut passing) = (Vec::new(), Vec::new());
    let mut first = true;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let header_allowed = std::mem::replace(&mut first, false);
        let cells: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let parsed: Option<Vec<f64>> = cells.iter().map(|c| c.parse::<f64>().ok()).collect();
        match parsed {
            Some(v) if v.len() == 2 => {
                sieves.push(v[0]);
                passing.push(v[1]);
            }
            None if header_allowed && cells.len() == 2 => {} // a header line
            _ => {
                return Err(bad(i + 1, format!("expected two numbers `sieve_mm,passing_pct`, got `{line}`")));
            }
        }
    }
    GradingCurve::new(stem, sieves, passing)
}
