//! The space–time picture of a 1D spall run, in the style of the paper's Fig. 3: every sample
//! is a row, every segment a short bar at its current position, coloured by its strain:
//! compression blue, tension orange to yellow (yellow at the failure strain). Cracks are black
//! lines from the moment they open; the gaps between fragments stay white.

use std::path::Path;

use super::raster::{BLACK, Canvas, Rgb, WHITE, tick_label, ticks};
use crate::Result;
use crate::spall1d::{Crack, Series};

/// Geometry and colour scale of the picture.
#[derive(Debug, Clone, Copy)]
pub struct SpacetimeStyle {
    /// The title.
    pub title: &'static str,
    /// What the colour shows (legend).
    pub quantity: &'static str,
    /// Image width, px. Default 1000.
    pub width: usize,
    /// Image height, px. Default 800.
    pub height: usize,
    /// Strain drawn as full yellow (tension), dimensionless; the failure strain σ_max/E is the
    /// natural choice.
    pub tension_full: f64,
    /// Strain drawn as full blue (compression), dimensionless, a positive number.
    pub compression_full: f64,
}

const LEFT: i64 = 80;
const RIGHT: i64 = 190;
const TOP: i64 = 50;
const BOTTOM: i64 = 60;

/// Colour of `strain` (tension positive) on the scale of `style`.
pub fn strain_color(strain: f64, style: &SpacetimeStyle) -> Rgb {
    let mix = |a: Rgb, b: Rgb, t: f64| -> Rgb {
        let t = t.clamp(0.0, 1.0);
        [0, 1, 2].map(|i| (f64::from(a[i]) + (f64::from(b[i]) - f64::from(a[i])) * t).round() as u8)
    };
    const PALE: Rgb = [236, 236, 236];
    const ORANGE: Rgb = [245, 120, 20];
    const YELLOW: Rgb = [255, 225, 0];
    const LIGHT_BLUE: Rgb = [120, 170, 235];
    const DARK_BLUE: Rgb = [10, 30, 140];
    if strain >= 0.0 {
        let s = strain / style.tension_full;
        if s < 0.6 { mix(PALE, ORANGE, s / 0.6) } else { mix(ORANGE, YELLOW, (s - 0.6) / 0.4) }
    } else {
        let s = -strain / style.compression_full;
        if s < 0.5 { mix(PALE, LIGHT_BLUE, s / 0.5) } else { mix(LIGHT_BLUE, DARK_BLUE, (s - 0.5) / 0.5) }
    }
}

/// Draws `series` (of a chain of `segments` segments of length `a_mm`) and its `cracks` into a
/// PNG at `path`.
pub fn draw(
    path: &Path,
    series: &Series,
    segments: usize,
    a_mm: f64,
    cracks: &[Crack],
    style: &SpacetimeStyle,
) -> Result<()> {
    let canvas = render(series, segments, a_mm, cracks, style);
    canvas.save_png(path)
}

/// Renders the picture into a canvas (see [`draw`]).
pub fn render(
    series: &Series,
    segments: usize,
    a_mm: f64,
    cracks: &[Crack],
    style: &SpacetimeStyle,
) -> Canvas {
    let mut c = Canvas::new(style.width, style.height, WHITE);
    let samples = series.samples(segments);
    let plot_w = style.width as i64 - LEFT - RIGHT;
    let plot_h = style.height as i64 - TOP - BOTTOM;
    if samples == 0 || plot_w < 10 || plot_h < 10 {
        return c;
    }
    let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &x in &series.x_mm {
        x_lo = x_lo.min(x - a_mm / 2.0);
        x_hi = x_hi.max(x + a_mm / 2.0);
    }
    let t_lo = series.t_ms[0];
    let t_hi = series.t_ms[(samples - 1) * segments].max(t_lo + 1e-12);
    let px = |x: f64| LEFT + ((x - x_lo) / (x_hi - x_lo) * plot_w as f64).round() as i64;
    // Time runs upwards: t = 0 at the bottom of the plot.
    let py = |t: f64| TOP + plot_h - ((t - t_lo) / (t_hi - t_lo) * plot_h as f64).round() as i64;

    for k in 0..samples {
        let row = k * segments;
        let t = series.t_ms[row];
        let t_next = if k + 1 < samples { series.t_ms[row + segments] } else { t_hi };
        let (y1, y0) = (py(t), py(t_next).min(py(t) - 1));
        for i in 0..segments {
            let x = series.x_mm[row + i];
            let color = strain_color(series.strain[row + i], style);
            c.fill_rect(px(x - a_mm / 2.0), y0, px(x + a_mm / 2.0).max(px(x - a_mm / 2.0) + 1), y1, color);
        }
        for crack in cracks.iter().filter(|cr| cr.t_ms <= t_next) {
            let b = crack.bond;
            let x_gap = 0.5 * (series.x_mm[row + b] + series.x_mm[row + b + 1]);
            c.fill_rect(px(x_gap) - 1, y0, px(x_gap) + 1, y1, BLACK);
        }
    }
    draw_axes(&mut c, (x_lo, x_hi), (t_lo, t_hi), plot_w, plot_h, &px, &py);
    draw_legend(&mut c, style, plot_h);
    c.text(LEFT, 16, style.title, 2, BLACK);
    c
}

fn draw_axes(
    c: &mut Canvas,
    (x_lo, x_hi): (f64, f64),
    (t_lo, t_hi): (f64, f64),
    plot_w: i64,
    plot_h: i64,
    px: &dyn Fn(f64) -> i64,
    py: &dyn Fn(f64) -> i64,
) {
    let bottom = TOP + plot_h;
    c.fill_rect(LEFT - 1, TOP, LEFT, bottom + 1, BLACK);
    c.fill_rect(LEFT - 1, bottom, LEFT + plot_w, bottom + 1, BLACK);
    let xt = ticks(x_lo, x_hi, 8);
    let step = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    for &x in &xt {
        let label = tick_label(x, step);
        c.fill_rect(px(x), bottom, px(x) + 1, bottom + 6, BLACK);
        c.text(px(x) - Canvas::text_width(&label, 1) / 2, bottom + 10, &label, 1, BLACK);
    }
    let label = "x (mm)";
    c.text(LEFT + plot_w / 2 - Canvas::text_width(label, 1) / 2, bottom + 30, label, 1, BLACK);
    let tt = ticks(t_lo, t_hi, 7);
    let step = if tt.len() > 1 { tt[1] - tt[0] } else { 1.0 };
    for &t in &tt {
        let label = tick_label(t, step);
        c.fill_rect(LEFT - 7, py(t), LEFT - 1, py(t) + 1, BLACK);
        c.text(LEFT - 12 - Canvas::text_width(&label, 1), py(t) - 4, &label, 1, BLACK);
    }
    c.text(8, TOP - 14, "t (ms)", 1, BLACK);
}

fn draw_legend(c: &mut Canvas, style: &SpacetimeStyle, plot_h: i64) {
    let x0 = c.width() as i64 - RIGHT + 30;
    let h = plot_h.min(300);
    let top = TOP + 10;
    // From +tension_full at the top to −compression_full at the bottom.
    for j in 0..h {
        let f = j as f64 / (h - 1) as f64;
        let strain = style.tension_full - f * (style.tension_full + style.compression_full);
        let color = strain_color(strain, style);
        c.fill_rect(x0, top + j, x0 + 20, top + j + 1, color);
    }
    let zero = top
        + (style.tension_full / (style.tension_full + style.compression_full) * (h - 1) as f64).round()
            as i64;
    c.text(x0 + 26, top - 4, &format!("{:+.2e}", style.tension_full), 1, BLACK);
    c.text(x0 + 26, top + 10, "tension", 1, BLACK);
    c.text(x0 + 26, zero - 4, "0", 1, BLACK);
    c.text(x0 + 26, top + h - 20, "compression", 1, BLACK);
    c.text(x0 + 26, top + h - 6, &format!("{:+.2e}", -style.compression_full), 1, BLACK);
    c.text(x0, top + h + 14, style.quantity, 1, BLACK);
    c.fill_rect(x0, top + h + 34, x0 + 2, top + h + 50, BLACK);
    c.text(x0 + 8, top + h + 38, "crack", 1, BLACK);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tension_is_warm_and_compression_is_blue() {
        let style = SpacetimeStyle {
            title: "t",
            quantity: "strain",
            width: 100,
            height: 100,
            tension_full: 1e-4,
            compression_full: 2e-4,
        };
        let [r, g, b] = strain_color(1e-4, &style);
        assert!(r > 200 && g > 150 && b < 50, "full tension is yellow: {r},{g},{b}");
        let [r, _, b] = strain_color(0.5e-4, &style);
        assert!(r > b + 100, "tension is orange");
        let [r, _, b] = strain_color(-2e-4, &style);
        assert!(b > r + 100, "compression is blue");
    }
}
