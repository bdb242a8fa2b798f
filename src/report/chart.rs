//! Charts drawn with `plotters`, as PNG and SVG: series of points with markers, lines and error
//! bars, on a numeric (linear or logarithmic) or categorical x axis, an optional right axis,
//! axis labels with units, and the legend in its own column beside the plot, so that it never
//! covers the data. Text is DejaVu Sans (assets/fonts, its licence beside it).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::files::write_atomically;
use crate::{Error, Result};

/// One series: its legend name, colour, and points (x, y, ± error).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// sRGB colour.
    pub color: [u8; 3],
    /// Points (x, y, error): the error bar spans y ± error (none where it is `None`).
    pub points: Vec<(f64, f64, Option<f64>)>,
    /// Join the points with a line.
    pub line: bool,
    /// Draw a marker at each point.
    pub markers: bool,
}

/// The x axis.
#[derive(Debug, Clone, PartialEq)]
pub enum XAxis {
    /// Numbers, on a logarithmic scale if `log` (all x must be > 0).
    Numeric {
        /// Logarithmic.
        log: bool,
    },
    /// Named positions 0, 1, …: the x of a point is its category's index.
    Categories(Vec<String>),
}

/// A chart.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title, above the plot.
    pub title: String,
    /// x axis label, with its unit.
    pub x_label: String,
    /// y axis label, with its unit.
    pub y_label: String,
    /// The x axis.
    pub x: XAxis,
    /// Series on the left axis.
    pub series: Vec<Series>,
    /// A series on a right axis of its own, with that axis's label.
    pub right: Option<(Series, String)>,
}

/// A colour of the chart palette (Okabe–Ito, readable by colour-blind eyes).
pub fn color(k: usize) -> [u8; 3] {
    const P: [[u8; 3]; 7] = [
        [0, 114, 178],
        [213, 94, 0],
        [0, 158, 115],
        [204, 121, 167],
        [86, 180, 233],
        [230, 159, 0],
        [0, 0, 0],
    ];
    P[k % P.len()]
}

const LEGEND_W: u32 = 210;
const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The font is embedded and known to parse (tested); a failure leaves text undrawn.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, bytes);
    });
}

/// The range of `v` padded by 5 %, including 0 if `zero` (a degenerate range widened).
fn range(v: impl Iterator<Item = f64>, zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if zero {
        (lo, hi) = (lo.min(0.0), hi.max(0.0));
    }
    if hi <= lo {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - pad, hi + pad);
    }
    let pad = 0.05 * (hi - lo);
    (if zero && lo == 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

/// A tick label: 4 significant digits, in exponent form outside 1e-3 … 1e5.
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        return s.replace(".00e", "e").replace("0e", "e");
    }
    let s = format!("{:.4}", (v * 1e4).round() / 1e4);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn y_extent(s: &Series) -> impl Iterator<Item = f64> + '_ {
    s.points.iter().flat_map(|&(_, y, e)| [y - e.unwrap_or(0.0), y + e.unwrap_or(0.0)])
}

type DrawResult<DB> = std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Chart) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (plot, legend) = root.split_horizontally(w.saturating_sub(LEGEND_W));
    let (x_of, x_lo, x_hi): (fn(f64) -> f64, f64, f64) = match &c.x {
        XAxis::Categories(names) => (|x| x, -0.5, names.len() as f64 - 0.5),
        XAxis::Numeric { log } => {
            let f: fn(f64) -> f64 = if *log { f64::log10 } else { |x| x };
            let all = c
                .series
                .iter()
                .chain(c.right.iter().map(|r| &r.0))
                .flat_map(|s| s.points.iter().map(move |p| f(p.0)));
            let (lo, hi) = range(all, false);
            (f, lo, hi)
        }
    };
    let (y_lo, y_hi) = range(c.series.iter().flat_map(y_extent), true);
    let mut chart = ChartBuilder::on(&plot)
        .caption(&c.title, (FONT, 20))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .right_y_label_area_size(if c.right.is_some() { 78 } else { 0 })
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?
        .set_secondary_coord(x_lo..x_hi, {
            let (a, b) = c.right.as_ref().map_or((0.0, 1.0), |(s, _)| range(y_extent(s), true));
            a..b
        });
    let labels = match &c.x {
        XAxis::Categories(n) => n.clone(),
        _ => Vec::new(),
    };
    let log = matches!(c.x, XAxis::Numeric { log: true });
    let x_fmt = move |v: &f64| -> String {
        if !labels.is_empty() {
            let k = v.round();
            return if (v - k).abs() < 1e-6 && k >= 0.0 {
                labels.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            };
        }
        if !log {
            return number(*v);
        }
        // On a log axis only the ticks at 1, 2 and 5 × 10^k are labelled (within 3 %).
        let k = v.floor();
        [1.0f64, 2.0, 5.0, 10.0]
            .iter()
            .find(|n| (v - k - n.log10()).abs() < 0.012)
            .map_or_else(String::new, |n| number(n * 10f64.powf(k)))
    };
    let n_x = match &c.x {
        XAxis::Categories(n) => n.len().max(1),
        XAxis::Numeric { log: true } => 60,
        XAxis::Numeric { log: false } => 8,
    };
    let mut mesh = chart.configure_mesh();
    if log {
        mesh.disable_x_mesh();
    }
    mesh.x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .x_labels(n_x)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|v| number(*v))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(WHITE)
        .draw()?;
    if let Some((_, label)) = &c.right {
        chart
            .configure_secondary_axes()
            .y_desc(label)
            .y_label_formatter(&|v| number(*v))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
    }
    let every: Vec<(&Series, bool)> =
        c.series.iter().map(|s| (s, false)).chain(c.right.iter().map(|(s, _)| (s, true))).collect();
    for (k, (s, right)) in every.iter().enumerate() {
        let color = rgb(s.color);
        let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y, _)| (x_of(x), y)).collect();
        let style = ShapeStyle { color: color.to_rgba(), filled: true, stroke_width: 2 };
        macro_rules! on_axis {
            ($draw:expr) => {
                if *right {
                    chart.draw_secondary_series($draw)?;
                } else {
                    chart.draw_series($draw)?;
                }
            };
        }
        if s.line {
            on_axis!(LineSeries::new(pts.iter().copied(), style));
        }
        let bars: Vec<_> = s
            .points
            .iter()
            .filter_map(|&(x, y, e)| e.map(|e| ErrorBar::new_vertical(x_of(x), y - e, y, y + e, style, 10)))
            .collect();
        on_axis!(bars);
        if s.markers {
            match k % 3 {
                0 => on_axis!(pts.iter().map(|&p| Circle::new(p, 5, style))),
                1 => on_axis!(pts.iter().map(|&p| TriangleMarker::new(p, 6, style))),
                _ => on_axis!(pts.iter().map(|&p| Cross::new(p, 5, style))),
            }
        }
    }
    // The legend, in its own column.
    let font = (FONT, 14).into_font().color(&BLACK);
    for (k, (s, right)) in every.iter().enumerate() {
        let y = 50 + 24 * k as i32;
        let style = ShapeStyle { color: rgb(s.color).to_rgba(), filled: true, stroke_width: 2 };
        if s.line {
            legend.draw(&PathElement::new(vec![(6, y), (30, y)], style))?;
        }
        if s.markers {
            match k % 3 {
                0 => legend.draw(&Circle::new((18, y), 5, style))?,
                1 => legend.draw(&TriangleMarker::new((18, y), 6, style))?,
                _ => legend.draw(&Cross::new((18, y), 5, style))?,
            }
        }
        let name = if *right { format!("{} (right)", s.name) } else { s.name.clone() };
        legend.draw(&Text::new(name, (38, y - 8), font.clone()))?;
    }
    root.present()?;
    Ok(())
}

/// Draws `chart` as a `width` × `height` PNG at `png` and, if given, as SVG at `svg`.
pub fn write(chart: &Chart, png: &Path, svg: Option<&Path>, width: u32, height: u32) -> Result<()> {
    register_font();
    let mut pixels = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root, chart).map_err(|e| Error::Png { path: png.to_path_buf(), message: e.to_string() })?;
    }
    super::raster::write_rgb_png(png, width, height, &pixels)?;
    if let Some(svg) = svg {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (width, height)).into_drawing_area();
            draw(&root, chart).map_err(|e| Error::Png { path: svg.to_path_buf(), message: e.to_string() })?;
        }
        write_atomically(svg, |f| {
            std::io::Write::write_all(f, text.as_bytes()).map_err(|e| Error::io(svg, e))
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short_and_exact_enough() {
        let got: Vec<String> =
            [0.0, 2.5, -0.1, 1e-7, 3.2e-7, 32837.0, 2e6, 0.00012].iter().map(|&v| number(v)).collect();
        assert_eq!(got, ["0", "2.5", "-0.1", "1e-7", "3.2e-7", "32837", "2e6", "1.2e-4"]);
    }

    #[test]
    fn the_embedded_font_parses_and_a_chart_draws_its_text() {
        let bytes: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        assert!(plotters::style::register_font("test-font", FontStyle::Normal, bytes).is_ok());
        let dir = tempfile::tempdir().unwrap();
        let (png, svg) = (dir.path().join("c.png"), dir.path().join("c.svg"));
        let s = |name: &str, k| Series {
            name: name.into(),
            color: color(k),
            points: vec![(1e-5, 1.0, Some(0.1)), (1e-4, 2.0, None), (1e-3, 2.5, Some(0.3))],
            line: true,
            markers: true,
        };
        let chart = Chart {
            title: "peak".into(),
            x_label: "κ".into(),
            y_label: "peak stress, MPa".into(),
            x: XAxis::Numeric { log: true },
            series: vec![s("compression", 0), s("tension", 1)],
            right: None,
        };
        write(&chart, &png, Some(&svg), 640, 400).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(
            text.contains("peak stress, MPa") && text.contains("compression") && text.contains("<circle")
        );
        // The legend column (right of the plot) holds dark text pixels: the font drew.
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let (w, h) = (info.width as usize, info.height as usize);
        let dark = (0..h)
            .flat_map(|y| (w - LEGEND_W as usize + 36..w).map(move |x| (y * w + x) * 3))
            .filter(|&i| buf[i] < 80 && buf[i + 1] < 80 && buf[i + 2] < 80)
            .count();
        assert!(dark > 50, "the legend's text drew {dark} dark pixels");
    }
}
