//! Line plots (stress–strain curves, a table's columns): lines on a left axis and optionally one
//! on a right axis, drawn by [`super::chart`].

use std::path::Path;

use super::chart::{Chart, Series, XAxis, write};
use super::raster::Rgb;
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

/// Writes `plot` as a `width` × `height` PNG at `path`.
pub fn line_plot(path: &Path, plot: &Plot<'_>, width: usize, height: usize) -> Result<()> {
    let series = |l: &Line<'_>| Series {
        name: l.name.to_string(),
        color: l.color,
        points: l.points.iter().map(|&(x, y)| (x, y, None)).collect(),
        line: true,
        markers: false,
    };
    let chart = Chart {
        title: plot.title.to_string(),
        x_label: plot.x_label.to_string(),
        y_label: plot.y_label.to_string(),
        x: XAxis::Numeric { log: false },
        series: plot.lines.iter().map(series).collect(),
        right: plot.right.as_ref().map(|(l, label)| (series(l), label.to_string())),
    };
    write(&chart, path, None, width as u32, height as u32)
}
