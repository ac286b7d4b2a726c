//! Text in pictures: Noto Sans Mono as the `noto-sans-mono-bitmap` crate ships it, pre-rasterised
//! with anti-aliasing at fixed pixel heights. Monospace, so a string's width is its character
//! count times one advance, and layout needs no font file.

use noto_sans_mono_bitmap::{get_raster, get_raster_width, FontWeight, RasterHeight};
use tiny_skia::{Pixmap, PremultipliedColorU8};

/// A style of text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextStyle {
    /// The first title line: bold, 24 px line.
    Title,
    /// The other title lines: regular, 20 px line.
    Subtitle,
    /// Legend labels and notes: regular, 16 px line.
    Label,
}

impl TextStyle {
    fn font(self) -> (FontWeight, RasterHeight) {
        match self {
            TextStyle::Title => (FontWeight::Bold, RasterHeight::Size24),
            TextStyle::Subtitle => (FontWeight::Regular, RasterHeight::Size20),
            TextStyle::Label => (FontWeight::Regular, RasterHeight::Size16),
        }
    }

    /// Height of one line, pixels.
    pub fn line_px(self) -> u32 {
        self.font().1.val() as u32
    }

    /// Advance of one character, pixels.
    pub fn advance_px(self) -> u32 {
        let (w, h) = self.font();
        get_raster_width(w, h) as u32
    }

    /// Width of `s` in this style, pixels.
    pub fn width_px(self, s: &str) -> u32 {
        self.advance_px()
            .saturating_mul(s.chars().count().min(u32::MAX as usize) as u32)
    }
}

/// Splits `s` into lines at most `max_px` wide in `style`, breaking at spaces (a word longer than
/// a line is cut). Always at least one line.
pub fn wrap(s: &str, style: TextStyle, max_px: u32) -> Vec<String> {
    let max_chars = (max_px / style.advance_px().max(1)).max(1) as usize;
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in s.split(' ') {
        let mut word: Vec<char> = word.chars().collect();
        loop {
            let used = line.chars().count();
            let need = if used == 0 {
                word.len()
            } else {
                used + 1 + word.len()
            };
            if need <= max_chars {
                if used > 0 {
                    line.push(' ');
                }
                line.extend(word.iter());
                break;
            }
            if used > 0 {
                lines.push(std::mem::take(&mut line));
                continue;
            }
            // A word alone longer than a line: cut it.
            let rest = word.split_off(max_chars);
            lines.push(word.into_iter().collect());
            word = rest;
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// Draws `s` with its top-left corner at (`x`, `y`) pixels, blending `rgb` over the pixmap by each
/// glyph pixel's coverage. Characters the font lacks draw as `?`; pixels off the pixmap are
/// dropped.
pub fn draw(pixmap: &mut Pixmap, x: i32, y: i32, s: &str, style: TextStyle, rgb: [u8; 3]) {
    let (pw, ph) = (i64::from(pixmap.width()), i64::from(pixmap.height()));
    let pixels = pixmap.pixels_mut();
    glyphs(i64::from(x), i64::from(y), s, style, |px, py, a| {
        if px >= 0 && py >= 0 && px < pw && py < ph {
            let p = &mut pixels[(py * pw + px) as usize];
            *p = blend(*p, rgb, a);
        }
    });
}

/// Calls `put(x, y, coverage)` for every inked pixel of `s` drawn from (`x`, `y`) (top left).
pub(crate) fn glyphs(x: i64, y: i64, s: &str, style: TextStyle, mut put: impl FnMut(i64, i64, u8)) {
    let (weight, height) = style.font();
    let advance = get_raster_width(weight, height) as i64;
    for (k, ch) in s.chars().enumerate() {
        let Some(glyph) =
            get_raster(ch, weight, height).or_else(|| get_raster('?', weight, height))
        else {
            continue;
        };
        let gx = x + k as i64 * advance;
        for (j, row) in glyph.rows().enumerate() {
            for (i, &a) in row.iter().enumerate() {
                if a != 0 {
                    put(gx + i as i64, y + j as i64, a);
                }
            }
        }
    }
}

/// `rgb` at coverage `a` (0..=255) over an opaque premultiplied pixel.
fn blend(under: PremultipliedColorU8, rgb: [u8; 3], a: u8) -> PremultipliedColorU8 {
    let a = u32::from(a);
    let mix = |u: u8, c: u8| ((u32::from(c) * a + u32::from(u) * (255 - a) + 127) / 255) as u8;
    PremultipliedColorU8::from_rgba(
        mix(under.red(), rgb[0]),
        mix(under.green(), rgb[1]),
        mix(under.blue(), rgb[2]),
        255,
    )
    .unwrap_or(under)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_keeps_words_and_cuts_only_overlong_ones() {
        let adv = TextStyle::Label.advance_px();
        let lines = wrap("planner clearway noise none", TextStyle::Label, 16 * adv);
        assert_eq!(lines, vec!["planner clearway", "noise none"]);
        let lines = wrap("abcdefghij", TextStyle::Label, 4 * adv);
        assert_eq!(lines, vec!["abcd", "efgh", "ij"]);
        assert_eq!(wrap("", TextStyle::Label, 0), vec![String::new()]);
    }

    #[test]
    fn text_changes_pixels_only_where_drawn() {
        let mut p = Pixmap::new(60, 30).unwrap();
        p.fill(tiny_skia::Color::WHITE);
        draw(&mut p, 2, 2, "Ab", TextStyle::Label, [0, 0, 0]);
        let dark = p.pixels().iter().filter(|c| c.red() < 128).count();
        assert!(dark > 10, "{dark}");
        let right = (0..30)
            .flat_map(|y| (40..60).map(move |x| (x, y)))
            .all(|(x, y)| p.pixel(x, y).unwrap().red() == 255);
        assert!(right);
    }
}
