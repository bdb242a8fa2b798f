//! A minimal RGB raster: filled rectangles, lines, 8×8-font text and PNG output. Enough for
//! plots with axes and labels, without a plotting stack.

use std::io::BufWriter;
use std::path::Path;

use font8x8::UnicodeFonts;

use crate::files::write_atomically;
use crate::{Error, Result};

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];

/// An RGB image, row-major from the top left.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

impl Canvas {
    /// A `width` × `height` canvas filled with `background`.
    pub fn new(width: usize, height: usize, background: Rgb) -> Self {
        let mut pixels = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            pixels.extend_from_slice(&background);
        }
        Self { width, height, pixels }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The colour at (x, y).
    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let i = 3 * (y * self.width + x);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// Sets one pixel; coordinates outside the canvas are ignored.
    pub fn set(&mut self, x: i64, y: i64, color: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.pixels[i..i + 3].copy_from_slice(&color);
        }
    }

    /// Fills the rectangle [x0, x1) × [y0, y1), clipped to the canvas.
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: Rgb) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                self.set(x, y, color);
            }
        }
    }

    /// Draws `text` with its top left corner at (x, y), each font pixel `scale` pixels wide.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, color: Rgb) {
        for (k, ch) in text.chars().enumerate() {
            let glyph =
                font8x8::BASIC_FONTS.get(ch).or_else(|| font8x8::GREEK_FONTS.get(ch)).unwrap_or([0; 8]);
            let gx = x + 8 * scale * k as i64;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let px = gx + col * scale;
                        let py = y + row as i64 * scale;
                        self.fill_rect(px, py, px + scale, py + scale, color);
                    }
                }
            }
        }
    }

    /// Width of `text` in pixels at `scale`.
    pub fn text_width(text: &str, scale: i64) -> i64 {
        8 * scale * text.chars().count() as i64
    }

    /// Writes the canvas as an 8-bit RGB PNG, crash-safely ([`write_atomically`]).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        write_rgb_png(path, self.width as u32, self.height as u32, &self.pixels)
    }
}

/// Writes `pixels` (8-bit RGB, row-major from the top left, `width` × `height`) as a PNG,
/// crash-safely ([`write_atomically`]).
pub fn write_rgb_png(path: &Path, width: u32, height: u32, pixels: &[u8]) -> Result<()> {
    let png_err = |e: png::EncodingError| Error::Png { path: path.to_path_buf(), message: e.to_string() };
    write_atomically(path, |file| {
        let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(png_err)?;
        writer.write_image_data(pixels).map_err(png_err)?;
        writer.finish().map_err(png_err)
    })
}

/// Tick positions for an axis over [lo, hi]: multiples of 1, 2 or 5 × 10^k, about `target` of
/// them.
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mut step = 1.0;
    while step > raw {
        step /= 10.0;
    }
    while step * 10.0 <= raw {
        step *= 10.0;
    }
    for m in [1.0, 2.0, 5.0, 10.0] {
        if step * m >= raw {
            step *= m;
            break;
        }
    }
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: as few decimals as the step needs.
pub fn tick_label(value: f64, step: f64) -> String {
    let mut decimals = 0;
    let mut s = step.abs();
    while decimals < 6 && (s - s.round()).abs() > 1e-6 * s.max(1.0) {
        s *= 10.0;
        decimals += 1;
    }
    format!("{value:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 7.0, 7), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        let t = ticks(-3.2, 221.7, 8);
        assert_eq!(t.first().copied(), Some(0.0));
        assert_eq!(t.last().copied(), Some(200.0));
        assert!(t.windows(2).all(|w| (w[1] - w[0] - 50.0).abs() < 1e-9));
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(200.0, 50.0), "200");
    }

    #[test]
    fn text_draws_pixels_inside_its_box_only() {
        let mut c = Canvas::new(40, 20, WHITE);
        c.text(2, 2, "A1", 1, BLACK);
        let mut inked = 0;
        for y in 0..20 {
            for x in 0..40 {
                if c.pixel(x, y) == BLACK {
                    inked += 1;
                    assert!((2..18).contains(&x) && (2..10).contains(&y));
                }
            }
        }
        assert!(inked > 10);
    }
}
