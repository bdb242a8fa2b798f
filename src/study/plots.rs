//! The study's plots (docs/STUDIES.md, "The plots"): for the peak stress and the modulus of
//! each case, the mean over the seeds against the grid's first axis with more than one value,
//! with ± one sample standard deviation as error bars, one series per value of the other axes;
//! PNG and SVG.

use std::path::{Path, PathBuf};

use super::Study;
use super::table::{Grouping, Table, axis_column};
use crate::Result;
use crate::report::chart::{Chart, Series, XAxis, color, write as draw};

/// The outputs plotted, with their axis labels.
const METRICS: [(&str, &str); 2] = [("peak_stress_mpa", "peak stress, MPa"), ("e_mpa", "E (gauges), MPa")];

/// An axis's label with its unit (`cure.kappa` → `κ (cure)`, `aggregate.cut_mm` → `cut, mm`).
pub fn axis_label(axis: &str) -> String {
    let key = axis.rsplit('.').next().unwrap_or(axis);
    match key {
        "kappa" => "κ, relative contact volume".into(),
        "clones" => "shape".into(),
        k => match k.rsplit_once('_') {
            Some((name, unit @ ("mm" | "mm2" | "mm3" | "mpa" | "ms"))) => {
                let unit = match unit {
                    "mm2" => "mm²",
                    "mm3" => "mm³",
                    "mpa" => "MPa",
                    u => u,
                };
                format!("{}, {unit}", name.replace('_', " "))
            }
            _ => k.replace('_', " "),
        },
    }
}

/// Whether values are spaced geometrically over at least a factor 4 (a κ sweep): they are then
/// plotted on a logarithmic axis.
fn geometric(v: &[f64]) -> bool {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.dedup();
    if s.len() < 3 || s[0] <= 0.0 || s[s.len() - 1] / s[0] < 4.0 {
        return s.len() == 2 && s[0] > 0.0 && s[1] / s[0] >= 100.0;
    }
    let r: Vec<f64> = s.windows(2).map(|w| (w[1] / w[0]).ln()).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    r.iter().all(|x| (x / mean - 1.0).abs() < 0.25)
}

/// Writes the plots of `groups` (the group table of `study`) into `out`.
pub fn write(study: &Study, groups: &Table, out: &Path) -> Result<Vec<PathBuf>> {
    let g = Grouping::of(study);
    let case_axis = study.axes.len() - 1;
    // The x axis: the first kept axis other than the case with more than one value; else the cases.
    let x_pos = g.axes.iter().position(|&k| k != case_axis && study.axes[k].labels.len() > 1);
    let x_axis = x_pos.map_or(case_axis, |p| g.axes[p]);
    let x_labels = &study.axes[x_axis].labels;
    let numbers: Option<Vec<f64>> = x_labels.iter().map(|l| l.parse::<f64>().ok()).collect();
    let x = match &numbers {
        Some(v) if x_axis != case_axis => XAxis::Numeric { log: geometric(v) },
        _ => XAxis::Categories(x_labels.clone()),
    };
    let x_of = |at: usize| match (&x, &numbers) {
        (XAxis::Numeric { .. }, Some(v)) => v[at],
        _ => at as f64,
    };
    // One chart per metric and case (per metric only, when the cases are the x axis).
    let per_case: Vec<Option<usize>> = if x_axis == case_axis {
        vec![None]
    } else {
        (0..study.axes[case_axis].labels.len()).map(Some).collect()
    };
    let case_at = g.axes.iter().position(|&k| k == case_axis).expect("the case axis is kept");
    let x_at = g.axes.iter().position(|&k| k == x_axis).expect("the x axis is kept");
    let mut files = Vec::new();
    for (metric, y_label) in METRICS {
        let (Some(mean), Some(sd)) =
            (groups.column(&format!("{metric}_mean")), groups.column(&format!("{metric}_sd")))
        else {
            continue;
        };
        for case in &per_case {
            // Series: the groups of this case, by their values on the axes other than x and the case.
            let mut series: Vec<(Vec<usize>, Series)> = Vec::new();
            for (row, key) in g.keys.iter().enumerate() {
                if case.is_some_and(|c| key[case_at] != c) {
                    continue;
                }
                let Some(y) = mean.number(row) else { continue };
                let rest: Vec<usize> =
                    (0..key.len()).filter(|&p| p != x_at && p != case_at).map(|p| key[p]).collect();
                let k = match series.iter().position(|(r, _)| *r == rest) {
                    Some(k) => k,
                    None => {
                        let parts: Vec<String> = (0..key.len())
                            .filter(|&p| p != x_at && p != case_at)
                            .map(|p| {
                                let a = &study.axes[g.axes[p]];
                                format!("{} {}", axis_label(&a.name), a.labels[key[p]])
                            })
                            .collect();
                        let name = if parts.is_empty() {
                            case.map_or_else(
                                || "mean ± sd".to_string(),
                                |c| study.axes[case_axis].labels[c].clone(),
                            )
                        } else {
                            parts.join(", ")
                        };
                        let n = series.len();
                        let line = matches!(x, XAxis::Numeric { .. });
                        series.push((
                            rest,
                            Series { name, color: color(n), points: Vec::new(), line, markers: true },
                        ));
                        n
                    }
                };
                series[k].1.points.push((x_of(key[x_at]), y, sd.number(row)));
            }
            if series.iter().all(|(_, s)| s.points.is_empty()) {
                continue;
            }
            let case_name = case.map(|c| study.axes[case_axis].labels[c].clone());
            let seeds = study.axes.iter().filter(|a| a.is_seed()).map(|a| a.labels.len()).product::<usize>();
            let title = format!(
                "{}: {}{} (mean ± sd over {seeds} seed{})",
                study.name,
                y_label.split(',').next().unwrap_or(metric),
                case_name.as_ref().map_or(String::new(), |c| format!(", {c}")),
                if seeds == 1 { "" } else { "s" }
            );
            let chart = Chart {
                title,
                x_label: if x_axis == case_axis {
                    "case".into()
                } else {
                    axis_label(&study.axes[x_axis].name)
                },
                y_label: y_label.into(),
                x: x.clone(),
                series: series.into_iter().map(|(_, s)| s).collect(),
                right: None,
            };
            let stem = match &case_name {
                Some(c) => format!("{metric}-{}", axis_column(c)),
                None => metric.to_string(),
            };
            let (png, svg) = (out.join(format!("{stem}.png")), out.join(format!("{stem}.svg")));
            draw(&chart, &png, Some(&svg), 900, 520)?;
            files.extend([png, svg]);
        }
    }
    Ok(files)
}
