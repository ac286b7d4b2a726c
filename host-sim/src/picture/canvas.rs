//! A plain RGB raster and a PNG writer: what the real-log map pictures ([`crate::urglog`]) draw
//! on, one pixel per grid cell, and the last step of every PNG picture.

use std::io::{self, BufWriter};
use std::path::Path;

use super::text::TextStyle;

/// A colour: red, green, blue.
pub(crate) type Rgb = [u8; 3];

/// Writes an 8-bit RGB image of `width` x `height` pixels (`rgb`: 3 bytes per pixel, row-major,
/// top row first) as a PNG, with `text` as PNG `tEXt` chunks (keyword, value).
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
    text: &[(&str, &str)],
) -> io::Result<()> {
    let file = BufWriter::new(std::fs::File::create(path)?);
    encode_png(file, width, height, rgb, text)
}

/// Encodes an RGB image (as [`write_png`]) into `out`.
pub(crate) fn encode_png<W: io::Write>(
    out: W,
    width: u32,
    height: u32,
    rgb: &[u8],
    text: &[(&str, &str)],
) -> io::Result<()> {
    let mut enc = png::Encoder::new(out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    for (keyword, value) in text {
        enc.add_text_chunk(keyword.to_string(), value.to_string())
            .map_err(io::Error::other)?;
    }
    let mut writer = enc.write_header().map_err(io::Error::other)?;
    writer.write_image_data(rgb).map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)
}

/// An RGB raster, row-major, top row first.
pub(crate) struct Canvas {
    pub(crate) w: u32,
    pub(crate) h: u32,
    pub(crate) data: Vec<u8>,
}

impl Canvas {
    /// A `w` x `h` canvas filled with `c`.
    pub(crate) fn filled(w: u32, h: u32, c: Rgb) -> Canvas {
        let mut data = Vec::with_capacity(3 * w as usize * h as usize);
        for _ in 0..w as usize * h as usize {
            data.extend_from_slice(&c);
        }
        Canvas { w, h, data }
    }

    pub(crate) fn set(&mut self, i: i64, j: i64, c: Rgb) {
        if i >= 0 && j >= 0 && (i as u32) < self.w && (j as u32) < self.h {
            let k = 3 * (j as usize * self.w as usize + i as usize);
            self.data[k..k + 3].copy_from_slice(&c);
        }
    }

    /// Fills pixels whose centres lie in [x0, x1) x [y0, y1) (pixel units); at least one pixel.
    pub(crate) fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let i0 = (x0 - 0.5).ceil() as i64;
        let j0 = (y0 - 0.5).ceil() as i64;
        let i1 = ((x1 - 0.5).ceil() as i64).max(i0 + 1);
        let j1 = ((y1 - 0.5).ceil() as i64).max(j0 + 1);
        for j in j0.max(0)..j1.min(self.h as i64) {
            for i in i0.max(0)..i1.min(self.w as i64) {
                self.set(i, j, c);
            }
        }
    }

    pub(crate) fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let r2 = r * r;
        for j in (cy - r).floor() as i64..=(cy + r).ceil() as i64 {
            for i in (cx - r).floor() as i64..=(cx + r).ceil() as i64 {
                let dx = i as f64 + 0.5 - cx;
                let dy = j as f64 + 0.5 - cy;
                if dx * dx + dy * dy <= r2 {
                    self.set(i, j, c);
                }
            }
        }
    }

    /// Writes `s` with its top-left corner at (`x`, `y`) in `style`, blended by coverage;
    /// characters that would end past `x + max_w` are dropped.
    pub(crate) fn text(&mut self, x: i64, y: i64, s: &str, style: TextStyle, c: Rgb, max_w: u32) {
        let fit = (max_w / style.advance_px().max(1)) as usize;
        let s: String = s.chars().take(fit).collect();
        let (w, h) = (i64::from(self.w), i64::from(self.h));
        super::text::glyphs(x, y, &s, style, |i, j, a| {
            if i >= 0 && j >= 0 && i < w && j < h {
                let k = 3 * (j as usize * self.w as usize + i as usize);
                let a = u32::from(a);
                for (d, &ink) in self.data[k..k + 3].iter_mut().zip(&c) {
                    *d = ((u32::from(ink) * a + u32::from(*d) * (255 - a) + 127) / 255) as u8;
                }
            }
        });
    }

    /// A line `width` px wide: discs stamped every half pixel along it.
    pub(crate) fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, c: Rgb) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if !len.is_finite() || len > 1e6 {
            return;
        }
        let n = (len * 2.0).ceil().max(1.0) as usize;
        let r = (0.5 * width).max(0.5);
        for k in 0..=n {
            let t = k as f64 / n as f64;
            self.disc(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, r, c);
        }
    }
}
