//! Where everything goes: the title band on top, the map below it on the left, the legend (with
//! the scale bar) on the right. Both the PNG and the SVG writers draw exactly this layout, so the
//! tests can read the title and legend here rather than from pixels.

use super::palette::*;
use super::text::{wrap, TextStyle};
use super::{finite, PictureInput, Rgba, View};

/// Margin around and between the parts, pixels.
pub const MARGIN_PX: u32 = 14;
/// Width of the legend panel, pixels.
pub const LEGEND_W_PX: u32 = 270;
/// Width of a legend swatch, pixels.
const SWATCH_W_PX: u32 = 30;
/// Legend entry pitch, pixels.
const ENTRY_H_PX: u32 = 24;
/// Longest scale bar, pixels.
const MAX_BAR_PX: f64 = 200.0;
/// Nice lengths for the scale bar and grid, metres.
const NICE_M: [f64; 13] = [
    0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0,
];

/// How a legend entry's swatch looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A filled square, optionally outlined.
    Fill(Rgba, Option<Rgba>),
    /// A line of this width (px), dashed or not.
    Line(Rgba, f32, bool),
    /// The route: a dashed line with a corner dot.
    Route,
    /// A ring (tree node).
    Ring(Rgba),
    /// A cross (ruled-out node).
    Cross(Rgba),
    /// A disc with a white halo (start).
    Disc(Rgba),
    /// A target: ring and dot (goal).
    Target(Rgba),
    /// A diamond outline and dot (GPS goal).
    Diamond(Rgba),
    /// A rectangle outline with a heading tick (footprint).
    Footprint(Rgba),
}

/// One line of the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// The swatch.
    pub swatch: Swatch,
    /// Label lines.
    pub label: Vec<String>,
    /// Top of the entry, picture pixels.
    pub y: u32,
}

/// One piece of text.
#[derive(Debug, Clone, PartialEq)]
pub struct TextItem {
    /// Left edge, pixels.
    pub x: u32,
    /// Top edge, pixels.
    pub y: u32,
    /// The text.
    pub text: String,
    /// Its style.
    pub style: TextStyle,
}

/// The scale bar: `metres` long, `len_px` pixels, its left end at (`x`, `y`).
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleBar {
    /// Left end, pixels.
    pub x: u32,
    /// Top of the bar, pixels.
    pub y: u32,
    /// Length, pixels.
    pub len_px: f64,
    /// Length, metres.
    pub metres: f64,
    /// Its label, e.g. `1 m`.
    pub label: String,
}

/// The whole picture's layout.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Picture width, pixels.
    pub width: u32,
    /// Picture height, pixels.
    pub height: u32,
    /// The map area's world-to-pixel mapping (map-area pixels).
    pub view: View,
    /// Top-left corner of the map area in the picture, pixels.
    pub map_origin: (u32, u32),
    /// The title lines, as drawn.
    pub title: Vec<TextItem>,
    /// The legend panel: x, y, width, height, pixels.
    pub legend_box: [u32; 4],
    /// Legend entries, top to bottom.
    pub legend: Vec<LegendEntry>,
    /// Left edge of the legend's labels, pixels.
    pub label_x: u32,
    /// The scale bar.
    pub scale_bar: ScaleBar,
    /// Spacing of the grid lines, metres.
    pub grid_m: f64,
    /// Other text (legend heading, scale note, axes), as drawn.
    pub notes: Vec<TextItem>,
}

impl Layout {
    /// Every piece of text the picture draws, in order.
    pub fn texts(&self) -> Vec<String> {
        let mut v: Vec<String> = self.title.iter().map(|t| t.text.clone()).collect();
        v.extend(self.notes.iter().map(|t| t.text.clone()));
        for e in &self.legend {
            v.extend(e.label.iter().cloned());
        }
        v.push(self.scale_bar.label.clone());
        v
    }
}

/// The nice length (from 0.1 m to 500 m) closest below `max_m`, or the shortest.
fn nice_below(max_m: f64) -> f64 {
    NICE_M
        .iter()
        .copied()
        .rfind(|&m| m <= max_m)
        .unwrap_or(NICE_M[0])
}

/// The nice length closest above `min_m`, or the longest.
fn nice_above(min_m: f64) -> f64 {
    NICE_M
        .iter()
        .copied()
        .find(|&m| m >= min_m)
        .unwrap_or(NICE_M[NICE_M.len() - 1])
}

/// Formats metres for labels: `0.25 m`, `1 m`, `20 m`.
pub fn metres_label(m: f64) -> String {
    if (m - m.round()).abs() < 1e-9 {
        format!("{} m", m.round() as i64)
    } else {
        format!("{m} m")
    }
}

/// Lays out the picture of `input`.
pub fn layout(input: &PictureInput) -> Layout {
    let view = View::for_world(input.world);
    let m = MARGIN_PX;
    let width = m + view.width + m + LEGEND_W_PX + m;
    let text_w = width - 2 * m;

    let mut y = m;
    let mut title = Vec::new();
    for (k, line) in input.title.iter().enumerate() {
        let style = if k == 0 {
            TextStyle::Title
        } else {
            TextStyle::Subtitle
        };
        for part in wrap(line, style, text_w) {
            title.push(TextItem {
                x: m,
                y,
                text: part,
                style,
            });
            y += style.line_px() + 2;
        }
    }
    let top = y + m / 2;
    let map_origin = (m, top);

    // The legend: heading, entries, scale bar, notes.
    let lx = m + view.width + m;
    let pad = 10;
    let label_x = lx + pad + SWATCH_W_PX + 8;
    let label_w = lx + LEGEND_W_PX - pad - label_x;
    let mut notes = Vec::new();
    let mut ly = top + pad;
    notes.push(TextItem {
        x: lx + pad,
        y: ly,
        text: "Legend".into(),
        style: TextStyle::Subtitle,
    });
    ly += TextStyle::Subtitle.line_px() + 8;
    let mut entries: Vec<(Swatch, &str)> = vec![
        (Swatch::Fill(UNKNOWN, None), "firmware map: unknown"),
        (Swatch::Fill(FREE, Some(UNKNOWN)), "firmware map: seen free"),
        (Swatch::Fill(OCCUPIED, None), "firmware map: occupied"),
        (
            Swatch::Fill(OBSTACLE, Some(OBSTACLE_EDGE)),
            "true obstacles (world)",
        ),
        (Swatch::Line(PATH, 3.0, false), "driven path (true)"),
    ];
    // Only what is drawn is listed.
    let drawn = |pts: &[(f64, f64)]| pts.iter().any(|p| finite(input.firmware_to_true(*p)));
    if drawn(input.waypoints) {
        entries.push((Swatch::Route, "planned route, corners"));
    }
    if drawn(input.tree_nodes) {
        entries.push((Swatch::Ring(NODE), "thesis tree nodes (open)"));
    }
    if drawn(input.dead_nodes) {
        entries.push((Swatch::Cross(DEAD), "tree nodes ruled out"));
    }
    if input.footprint_at_end.is_some() {
        entries.push((Swatch::Footprint(FOOTPRINT), "youBot footprint, last pose"));
    }
    entries.push((Swatch::Disc(START), "start"));
    if input.gps_goal_drawn().is_some() {
        entries.push((Swatch::Target(GOAL), "true goal (world)"));
        entries.push((
            Swatch::Diamond(GPS_GOAL),
            "GPS goal (where the firmware was sent)",
        ));
    } else {
        entries.push((Swatch::Target(GOAL), "goal"));
    }
    let mut legend = Vec::new();
    for (swatch, label) in entries {
        let label = wrap(label, TextStyle::Label, label_w);
        let h = (label.len() as u32 * TextStyle::Label.line_px()).max(ENTRY_H_PX - 4) + 4;
        legend.push(LegendEntry {
            swatch,
            label,
            y: ly,
        });
        ly += h.max(ENTRY_H_PX);
    }

    // Scale bar: the longest nice length that fits.
    ly += 10;
    notes.push(TextItem {
        x: lx + pad,
        y: ly,
        text: "Scale".into(),
        style: TextStyle::Subtitle,
    });
    ly += TextStyle::Subtitle.line_px() + 6;
    let bar_m = nice_below(MAX_BAR_PX / view.scale);
    let scale_bar = ScaleBar {
        x: lx + pad + 4,
        y: ly,
        len_px: bar_m * view.scale,
        metres: bar_m,
        label: metres_label(bar_m),
    };
    ly += 10 + TextStyle::Label.line_px() + 10;
    // The thesis's 1 m floor tiles, unless they would be closer than 30 px.
    let grid_m = if view.scale >= 30.0 {
        1.0
    } else {
        nice_above(30.0 / view.scale)
    };
    let mut lines = vec![
        format!("grid lines every {}", metres_label(grid_m)),
        format!("{:.0} px per metre", view.scale),
        "x east, y north".to_string(),
    ];
    if let Some(f) = input.firmware_frame {
        // One decimal, and + 0.0 so a tiny negative turn does not read "-0.0".
        let turn_deg = (f.rotation_rad().to_degrees() * 10.0).round() / 10.0 + 0.0;
        lines.push(format!(
            "firmware map, route and tree carried into the true frame: moved {:.2} m, turned {turn_deg:.1} deg (start-up GPS and heading error)",
            f.shift_m()
        ));
    }
    for line in lines {
        for part in wrap(&line, TextStyle::Label, LEGEND_W_PX - 2 * pad) {
            notes.push(TextItem {
                x: lx + pad,
                y: ly,
                text: part,
                style: TextStyle::Label,
            });
            ly += TextStyle::Label.line_px() + 2;
        }
    }
    let legend_h = ly + pad - top;
    let height = top + view.height.max(legend_h) + m;
    Layout {
        width,
        height,
        view,
        map_origin,
        title,
        legend_box: [lx, top, LEGEND_W_PX, legend_h],
        legend,
        label_x,
        scale_bar,
        grid_m,
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_lengths() {
        assert_eq!(nice_below(2.0), 2.0);
        assert_eq!(nice_below(1.99), 1.0);
        assert_eq!(nice_below(0.01), 0.1);
        assert_eq!(nice_below(1e9), 500.0);
        assert_eq!(nice_above(0.3), 0.5);
        assert_eq!(nice_above(1e9), 500.0);
        assert_eq!(metres_label(1.0), "1 m");
        assert_eq!(metres_label(0.25), "0.25 m");
    }
}
