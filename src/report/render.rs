//! Pictures of packed specimens like the paper's Fig. 6: shaded spheres in an orthographic
//! view (side, top or isometric), coloured by size, height or number of contacts, with a
//! legend line.

use std::path::Path;

use super::raster::{BLACK, Canvas, Rgb, WHITE};
use crate::Result;

/// The direction the specimen is seen from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From −y, z up.
    Side,
    /// From above.
    Top,
    /// From (1, −1, 1), z up.
    Iso,
}

/// What the colour shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coloring {
    /// Diameter, small blue to large red.
    Size,
    /// Centre height.
    Height,
    /// Number of touching neighbours.
    Contacts,
}

/// A blue–cyan–yellow–red ramp of t in [0, 1].
fn ramp(t: f64) -> [f64; 3] {
    let t = t.clamp(0.0, 1.0);
    let stops = [[0.17, 0.32, 0.75], [0.2, 0.75, 0.8], [0.95, 0.85, 0.25], [0.85, 0.2, 0.15]];
    let s = t * 3.0;
    let k = (s.floor() as usize).min(2);
    let f = s - k as f64;
    [0, 1, 2].map(|c| stops[k][c] * (1.0 - f) + stops[k + 1][c] * f)
}

/// The screen axes (right, up) and the viewing direction (towards the viewer) of `view`.
fn axes(view: View) -> ([f64; 3], [f64; 3], [f64; 3]) {
    match view {
        View::Side => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]),
        View::Top => ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        View::Iso => {
            let s2 = std::f64::consts::FRAC_1_SQRT_2;
            let s6 = 1.0 / 6f64.sqrt();
            let s3 = 1.0 / 3f64.sqrt();
            ([s2, s2, 0.0], [-s6, s6, 2.0 * s6], [s3, -s3, s3])
        }
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Draws spheres (centres `x`, diameters `d`, mm; `contacts[i]` touching neighbours) into a
/// `width`-pixel-wide PNG at `path`, with `legend` written under the picture.
#[allow(clippy::too_many_arguments)]
pub fn render(
    path: &Path,
    x: &[[f64; 3]],
    d: &[f64],
    contacts: &[u32],
    view: View,
    coloring: Coloring,
    legend: &str,
    width: usize,
) -> Result<()> {
    let value = |i: usize| match coloring {
        Coloring::Size => d[i],
        Coloring::Height => x[i][2],
        Coloring::Contacts => contacts.get(i).copied().unwrap_or(0) as f64,
    };
    let (vmin, vmax) =
        (0..x.len()).map(value).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let colors: Vec<[f64; 3]> = (0..x.len())
        .map(|i| ramp(if vmax > vmin { (value(i) - vmin) / (vmax - vmin) } else { 0.5 }))
        .collect();
    let what = match coloring {
        Coloring::Size => format!("colour: diameter {vmin:.1}-{vmax:.1} mm"),
        Coloring::Height => format!("colour: height {vmin:.0}-{vmax:.0} mm"),
        Coloring::Contacts => format!("colour: contacts {vmin:.0}-{vmax:.0}"),
    };
    draw(path, x, d, &colors, view, legend, &what, true, width)
}

pub use crate::specimen::Mark;

/// A crack picture in the style of the paper's Fig. 9: particles that lost a bond in red, the
/// load-application zone white, the rest grey.
pub fn render_marked(
    path: &Path,
    x: &[[f64; 3]],
    d: &[f64],
    marks: &[Mark],
    view: View,
    legend: &str,
    width: usize,
) -> Result<()> {
    let colors: Vec<[f64; 3]> = marks
        .iter()
        .map(|m| match m {
            Mark::Intact => [0.55, 0.57, 0.6],
            Mark::Cracked => [0.9, 0.15, 0.1],
            Mark::Loaded => [1.0, 1.0, 1.0],
        })
        .collect();
    draw(path, x, d, &colors, view, legend, "red: lost a bond during loading; white: load zone", false, width)
}

/// Draws spheres with given colours (linear RGB in [0, 1]) and a legend line.
pub fn render_colors(
    path: &Path,
    x: &[[f64; 3]],
    d: &[f64],
    colors: &[[f64; 3]],
    view: View,
    legend: &str,
    width: usize,
) -> Result<()> {
    draw(path, x, d, colors, view, legend, "", false, width)
}

#[allow(clippy::too_many_arguments)]
fn draw(
    path: &Path,
    x: &[[f64; 3]],
    d: &[f64],
    colors: &[[f64; 3]],
    view: View,
    legend: &str,
    what: &str,
    bar: bool,
    width: usize,
) -> Result<()> {
    let (right, up, toward) = axes(view);
    let proj: Vec<[f64; 3]> = x.iter().map(|p| [dot(*p, right), dot(*p, up), dot(*p, toward)]).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (p, &di) in proj.iter().zip(d) {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a] - di / 2.0);
            hi[a] = hi[a].max(p[a] + di / 2.0);
        }
    }
    let margin = 20.0;
    let legend_h = 40;
    let scale = (width as f64 - 2.0 * margin) / (hi[0] - lo[0]).max(1e-9);
    let height = ((hi[1] - lo[1]) * scale + 2.0 * margin) as usize + legend_h;
    let mut canvas = Canvas::new(width, height, WHITE);
    let mut depth = vec![f64::NEG_INFINITY; width * height];
    let light = {
        let l = [-0.4, 0.5, 0.75];
        let n = dot(l, l).sqrt();
        l.map(|c| c / n)
    };
    for (i, p) in proj.iter().enumerate() {
        let r = d[i] / 2.0 * scale;
        let cx = margin + (p[0] - lo[0]) * scale;
        let cy = margin + (hi[1] - p[1]) * scale;
        let base = colors[i];
        let (x0, x1) = ((cx - r).floor().max(0.0) as usize, ((cx + r).ceil() as usize).min(width - 1));
        let (y0, y1) = ((cy - r).floor().max(0.0) as usize, ((cy + r).ceil() as usize).min(height - 1));
        for py in y0..=y1 {
            for px in x0..=x1 {
                let (u, v) = ((px as f64 + 0.5 - cx) / r, (cy - py as f64 - 0.5) / r);
                let w2 = 1.0 - u * u - v * v;
                if w2 < 0.0 {
                    continue;
                }
                let w = w2.sqrt();
                let z = p[2] + w * d[i] / 2.0;
                let k = py * width + px;
                if z <= depth[k] {
                    continue;
                }
                depth[k] = z;
                // Lambert shading with some ambient light, and a dark rim.
                let shade = 0.35 + 0.65 * (u * light[0] + v * light[1] + w * light[2]).max(0.0);
                let rim = if w < 0.18 { 0.55 } else { 1.0 };
                let c: Rgb = base.map(|c| (255.0 * (c * shade * rim).clamp(0.0, 1.0)) as u8);
                canvas.set(px as i64, py as i64, c);
            }
        }
    }
    let y = (height - legend_h + 8) as i64;
    canvas.text(10, y, legend, 1, BLACK);
    canvas.text(10, y + 14, what, 1, BLACK);
    if bar {
        let bar_x = 10 + Canvas::text_width(what, 1) + 10;
        for k in 0..100 {
            let c = ramp(k as f64 / 99.0).map(|c| (255.0 * c) as u8);
            canvas.fill_rect(bar_x + k, y + 13, bar_x + k + 1, y + 22, c);
        }
    }
    canvas.save_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spheres_are_drawn_where_they_are_shaded_towards_the_light_with_the_legend_below() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.png");
        // Two spheres of 10 mm side by side, seen from the side: 10 mm apart at the centres' gap.
        render(
            &path,
            &[[0.0, 0.0, 5.0], [20.0, 0.0, 5.0]],
            &[10.0, 10.0],
            &[0, 0],
            View::Side,
            Coloring::Size,
            "two",
            300,
        )
        .unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let (w, h) = (info.width as usize, info.height as usize);
        let px =
            |x: usize, y: usize| [buf[3 * (y * w + x)], buf[3 * (y * w + x) + 1], buf[3 * (y * w + x) + 2]];
        // Scale: 260 px over 30 mm; the first centre at x = 20 + 5·s, z = 5 at y = 20 + 5·s.
        let s = 260.0 / 30.0;
        let (cx, cy) = ((20.0 + 5.0 * s) as usize, (20.0 + 5.0 * s) as usize);
        assert_ne!(px(cx, cy), [255, 255, 255], "sphere centre drawn");
        assert_eq!(px((20.0 + 15.0 * s) as usize, cy), [255, 255, 255], "the gap between them is empty");
        // Lit from the upper left: the upper-left of a sphere is brighter than its lower right.
        let lum = |p: [u8; 3]| p.iter().map(|&c| c as u32).sum::<u32>();
        let d = (2.5 * s) as usize;
        assert!(lum(px(cx - d, cy - d)) > lum(px(cx + d, cy + d)));
        assert_eq!(w, 300);
        assert!(h as f64 > 10.0 * s + 40.0, "picture plus legend");
    }
}
