//! Line plots with axes, ticks and labels (stress–strain curves), on the minimal raster.

use std::path::Path;

use super::raster::{BLACK, Canvas, Rgb, WHITE, tick_label, ticks};
use crate::Result;

/// One line of a plot: its legend name, colour and points (x, y).
#[derive(Debug, Clone, Copy)]
pub struct Line<'a> {
    /// Legend name.
    pub name: &'a str,
    /// Colour.
    pub color: Rgb,
    /// Points (x, y), in x order.
    pub points: &'a [(f64, f64)],
}

/// A plot: title, axis labels, lines on the left axis and (optionally) one line on a right
/// axis with its own scale.
#[derive(Debug, Clone, Copy)]
pub struct Plot<'a> {
    /// Title, drawn above the frame.
    pub title: &'a str,
    /// x axis label (with unit).
    pub x_label: &'a str,
    /// Left y axis label (with unit).
    pub y_label: &'a str,
    /// Lines on the left axis.
    pub lines: &'a [Line<'a>],
    /// A line on the right axis, and that axis's label.
    pub right: Option<(Line<'a>, &'a str)>,
}

fn range(points: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = points
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let (lo, hi) = (lo.min(0.0), hi.max(0.0));
    if hi > lo { (lo, hi + 0.05 * (hi - lo)) } else { (lo, lo + 1.0) }
}

/// Draws the line from (x0, y0) to (x1, y1), 2 pixels wide.
fn segment(c: &mut Canvas, (x0, y0): (f64, f64), (x1, y1): (f64, f64), color: Rgb) {
    let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        c.fill_rect(x as i64, y as i64, x as i64 + 2, y as i64 + 2, color);
    }
}

/// Writes `plot` as a `width` × `height` PNG at `path`.
pub fn line_plot(path: &Path, plot: &Plot<'_>, width: usize, height: usize) -> Result<()> {
    let mut c = Canvas::new(width, height, WHITE);
    let (left, right, top, bottom) = (80.0, if plot.right.is_some() { 80.0 } else { 20.0 }, 40.0, 50.0);
    let (w, h) = (width as f64 - left - right, height as f64 - top - bottom);
    let all = || {
        plot.lines
            .iter()
            .flat_map(|l| l.points.iter())
            .chain(plot.right.iter().flat_map(|r| r.0.points.iter()))
    };
    let (x_lo, x_hi) = range(all().map(|p| p.0));
    let (y_lo, y_hi) = range(plot.lines.iter().flat_map(|l| l.points.iter()).map(|p| p.1));
    let px = |x: f64| left + (x - x_lo) / (x_hi - x_lo) * w;
    let py = |y: f64, lo: f64, hi: f64| top + h - (y - lo) / (hi - lo) * h;
    let grey = [215, 215, 215];
    // Frame and grid.
    let xt = ticks(x_lo, x_hi, 6);
    let yt = ticks(y_lo, y_hi, 6);
    for &t in &xt {
        let x = px(t) as i64;
        c.fill_rect(x, top as i64, x + 1, (top + h) as i64, grey);
        let label = tick_label(t, if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 });
        c.text(x - Canvas::text_width(&label, 1) / 2, (top + h) as i64 + 6, &label, 1, BLACK);
    }
    for &t in &yt {
        let y = py(t, y_lo, y_hi) as i64;
        c.fill_rect(left as i64, y, (left + w) as i64, y + 1, grey);
        let label = tick_label(t, if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 });
        c.text(left as i64 - 6 - Canvas::text_width(&label, 1), y - 4, &label, 1, BLACK);
    }
    c.fill_rect(left as i64, top as i64, (left + w) as i64, top as i64 + 1, BLACK);
    c.fill_rect(left as i64, (top + h) as i64, (left + w) as i64 + 1, (top + h) as i64 + 1, BLACK);
    c.fill_rect(left as i64, top as i64, left as i64 + 1, (top + h) as i64, BLACK);
    c.fill_rect((left + w) as i64, top as i64, (left + w) as i64 + 1, (top + h) as i64, BLACK);
    for l in plot.lines {
        for p in l.points.windows(2) {
            segment(
                &mut c,
                (px(p[0].0), py(p[0].1, y_lo, y_hi)),
                (px(p[1].0), py(p[1].1, y_lo, y_hi)),
                l.color,
            );
        }
    }
    if let Some((l, label)) = &plot.right {
        let (lo, hi) = range(l.points.iter().map(|p| p.1));
        for p in l.points.windows(2) {
            segment(&mut c, (px(p[0].0), py(p[0].1, lo, hi)), (px(p[1].0), py(p[1].1, lo, hi)), l.color);
        }
        let rt = ticks(lo, hi, 6);
        for &t in &rt {
            let y = py(t, lo, hi) as i64;
            let label = tick_label(t, if rt.len() > 1 { rt[1] - rt[0] } else { 1.0 });
            c.text((left + w) as i64 + 6, y - 4, &label, 1, l.color);
        }
        c.text((left + w) as i64 + 6, top as i64 - 14, label, 1, l.color);
    }
    c.text(left as i64, 12, plot.title, 1, BLACK);
    c.text(
        (left + w / 2.0) as i64 - Canvas::text_width(plot.x_label, 1) / 2,
        (top + h) as i64 + 24,
        plot.x_label,
        1,
        BLACK,
    );
    c.text(8, top as i64 - 14, plot.y_label, 1, BLACK);
    // Legend, top right inside the frame.
    let mut y = top as i64 + 8;
    let mut legend: Vec<&Line<'_>> = plot.lines.iter().collect();
    if let Some((l, _)) = &plot.right {
        legend.push(l);
    }
    for l in legend {
        let x = (left + w) as i64 - 10 - Canvas::text_width(l.name, 1) - 24;
        c.fill_rect(x, y + 3, x + 18, y + 5, l.color);
        c.text(x + 24, y, l.name, 1, BLACK);
        y += 14;
    }
    c.save_png(path)
}
