//! The maps of one log side by side: odometry-only on the left, scan-matched on the right (a
//! grey placeholder panel until a second [`super::LogEstimator`] is given).
//!
//! One pixel per grid cell (two while the mapped area is under 500 cells across), cropped to the
//! cells any map observed plus a margin. Occupied cells black, seen-free white, unknown grey; the
//! path each scan was mapped from in blue, its start green. Above each panel, a caption in the
//! mission pictures' bundled font ([`crate::picture::text`]) names the estimator and its
//! sharpness figures; a scale bar in metres sits at the top right. The same text goes into the
//! PNG's `tEXt` chunks (`Title`, `Description`).

use std::io;
use std::path::Path;

use rota_firmware::geometry::Pose2;
use rota_firmware::map::{Cell, OccupancyGrid};

use super::pipeline::{LogMapping, MapRun};
use super::sharpness::Sharpness;
use crate::picture::text::TextStyle;
use crate::picture::{write_png, Canvas, Rgb};

const OCCUPIED: Rgb = [0, 0, 0];
const FREE: Rgb = [255, 255, 255];
const UNKNOWN: Rgb = [170, 170, 170];
const PLACEHOLDER: Rgb = [120, 120, 120];
const PATH: Rgb = [30, 90, 210];
const START: Rgb = [30, 160, 60];
const BACKGROUND: Rgb = [235, 235, 235];
const INK: Rgb = [0, 0, 0];
/// Cells of margin around the observed area.
const MARGIN_CELLS: i64 = 10;
/// Pixels between and around panels.
const GAP_PX: u32 = 12;

/// The caption of a map's figures, one line.
pub fn caption(s: &Sharpness) -> String {
    let consistency = match s.consistency.fraction {
        Some(f) => format!("{:.1} %", 100.0 * f),
        None => "n/a".to_string(),
    };
    format!(
        "occupied {}  wall {:.1} cm mean, {:.1} median  consistency {}",
        s.occupied_cells,
        100.0 * s.walls.mean_m,
        100.0 * s.walls.median_m,
        consistency
    )
}

/// Writes the picture of `mapping` to `path` (PNG); `heading` goes on the top line.
pub fn write_map_picture(path: &Path, heading: &str, mapping: &LogMapping) -> io::Result<()> {
    let Some(first) = mapping.runs.first() else {
        return Err(io::Error::other("nothing was mapped"));
    };
    let crop = observed_area(&mapping.runs);
    let side = (crop[2] - crop[0] + 1).max(crop[3] - crop[1] + 1);
    let scale: u32 = if side < 500 { 2 } else { 1 };
    let pw = (crop[2] - crop[0] + 1) as u32 * scale;
    let ph = (crop[3] - crop[1] + 1) as u32 * scale;
    let line_h = TextStyle::Subtitle.line_px() + 4;
    let head_h = GAP_PX + 2 * line_h;
    let w = 3 * GAP_PX + 2 * pw;
    let h = head_h + line_h * 2 + ph + GAP_PX;
    let mut cv = Canvas::filled(w, h, BACKGROUND);
    let cell_cm = 100.0 * f64::from(first.grid.resolution_m());
    // The scale bar at the top right: the longest of 0.5, 1, 2, 5 m within 200 px.
    let px_per_m = f64::from(scale) / (cell_cm / 100.0);
    let bar_m = [5.0, 2.0, 1.0, 0.5]
        .into_iter()
        .find(|m| m * px_per_m <= 200.0)
        .unwrap_or(0.5);
    let bar_w = 200 + 60;
    scale_bar(
        &mut cv,
        i64::from(w - GAP_PX),
        GAP_PX as i64 + 6,
        bar_m * px_per_m,
        bar_m,
    );
    text(
        &mut cv,
        GAP_PX as i64,
        GAP_PX as i64,
        heading,
        w.saturating_sub(2 * GAP_PX + bar_w),
    );
    let legend = format!(
        "{} scans mapped of {}; 1 px = {:.1} cm; black occupied, white seen free, grey unknown, blue path",
        mapping.scans_mapped,
        mapping.scans_in_log,
        cell_cm / f64::from(scale)
    );
    text(
        &mut cv,
        GAP_PX as i64,
        (GAP_PX + line_h) as i64,
        &legend,
        w - 2 * GAP_PX,
    );
    let mut description = format!("{heading}\n{legend}");
    for k in 0..2 {
        let x0 = GAP_PX + k * (pw + GAP_PX);
        let y_caption = head_h;
        let y0 = head_h + 2 * line_h;
        let (title, figures) = match mapping.runs.get(k as usize) {
            Some(run) => {
                draw_grid(&mut cv, run, crop, scale, x0, y0);
                draw_path(&mut cv, &run.grid, &run.trajectory, crop, scale, x0, y0);
                (panel_title(k, run), caption(&run.sharpness))
            }
            None => {
                cv.fill_rect(
                    f64::from(x0),
                    f64::from(y0),
                    f64::from(x0 + pw),
                    f64::from(y0 + ph),
                    PLACEHOLDER,
                );
                (
                    "scan-matched: not wired yet".to_string(),
                    "(waiting for the firmware's scan matcher)".to_string(),
                )
            }
        };
        text(&mut cv, x0 as i64, y_caption as i64, &title, pw);
        text(
            &mut cv,
            x0 as i64,
            (y_caption + line_h) as i64,
            &figures,
            pw,
        );
        description.push_str(&format!("\n{title}: {figures}"));
    }
    write_png(
        path,
        cv.w,
        cv.h,
        &cv.data,
        &[("Title", heading), ("Description", &description)],
    )
}

fn panel_title(k: u32, run: &MapRun) -> String {
    match (k, run.name.as_str()) {
        (0, "odometry") => "odometry only".to_string(),
        (_, name) => name.to_string(),
    }
}

/// Columns and rows [c0, r0, c1, r1] (inclusive) of every observed cell of every map, plus the
/// margin, clamped to the grid.
fn observed_area(runs: &[MapRun]) -> [i64; 4] {
    let (w, h) = (
        OccupancyGrid::<1001, 1001>::WIDTH,
        OccupancyGrid::<1001, 1001>::HEIGHT,
    );
    let mut b = [i64::MAX, i64::MAX, i64::MIN, i64::MIN];
    for run in runs {
        for r in 0..h {
            for c in 0..w {
                if !run.grid.is_unknown(Cell::new(c as u16, r as u16)) {
                    let (c, r) = (c as i64, r as i64);
                    b = [b[0].min(c), b[1].min(r), b[2].max(c), b[3].max(r)];
                }
            }
        }
    }
    if b[0] > b[2] {
        return [0, 0, w as i64 - 1, h as i64 - 1];
    }
    [
        (b[0] - MARGIN_CELLS).max(0),
        (b[1] - MARGIN_CELLS).max(0),
        (b[2] + MARGIN_CELLS).min(w as i64 - 1),
        (b[3] + MARGIN_CELLS).min(h as i64 - 1),
    ]
}

fn draw_grid(cv: &mut Canvas, run: &MapRun, crop: [i64; 4], scale: u32, x0: u32, y0: u32) {
    let s = i64::from(scale);
    for r in crop[1]..=crop[3] {
        for c in crop[0]..=crop[2] {
            let cell = Cell::new(c as u16, r as u16);
            let colour = if run.grid.is_occupied(cell) {
                OCCUPIED
            } else if run.grid.is_unknown(cell) {
                UNKNOWN
            } else {
                FREE
            };
            let (px, py) = (
                i64::from(x0) + (c - crop[0]) * s,
                i64::from(y0) + (r - crop[1]) * s,
            );
            for j in 0..s {
                for i in 0..s {
                    cv.set(px + i, py + j, colour);
                }
            }
        }
    }
}

fn draw_path(
    cv: &mut Canvas,
    grid: &OccupancyGrid,
    path: &[Pose2],
    crop: [i64; 4],
    scale: u32,
    x0: u32,
    y0: u32,
) {
    let g = grid.geometry();
    let (half_w, half_h) = (
        (OccupancyGrid::<1001, 1001>::WIDTH / 2) as f64,
        (OccupancyGrid::<1001, 1001>::HEIGHT / 2) as f64,
    );
    let res = f64::from(g.resolution_m);
    let s = f64::from(scale);
    // Continuous cell coordinates (cell centres at integers), then pixels.
    let to_px = |p: &Pose2| {
        let c = (f64::from(p.position.x) - f64::from(g.centre.x)) / res + half_w;
        let r = (f64::from(g.centre.y) - f64::from(p.position.y)) / res + half_h;
        (
            f64::from(x0) + (c - crop[0] as f64 + 0.5) * s,
            f64::from(y0) + (r - crop[1] as f64 + 0.5) * s,
        )
    };
    let pts: Vec<(f64, f64)> = path
        .iter()
        .filter(|p| p.position.x.is_finite() && p.position.y.is_finite())
        .map(to_px)
        .collect();
    for pair in pts.windows(2) {
        cv.line(pair[0], pair[1], 1.5 * s, PATH);
    }
    if let Some(&(x, y)) = pts.first() {
        cv.disc(x, y, 4.0 * s, START);
    }
}

/// Writes `s` at (x, y) (top left, pixels) in the pictures' 20 px font, or the 16 px one if that
/// does not fit in `max_w` pixels; characters past `max_w` are dropped.
fn text(cv: &mut Canvas, x: i64, y: i64, s: &str, max_w: u32) {
    let style = if TextStyle::Subtitle.width_px(s) <= max_w {
        TextStyle::Subtitle
    } else {
        TextStyle::Label
    };
    cv.text(x, y, s, style, INK, max_w);
}

/// A scale bar `metres` long, `len_px` pixels, its right end (label included) at `right`.
fn scale_bar(cv: &mut Canvas, right: i64, y: i64, len_px: f64, metres: f64) {
    let label = crate::picture::layout::metres_label(metres);
    let lw = i64::from(TextStyle::Label.width_px(&label));
    let x1 = right - lw - 8;
    let x0 = x1 - len_px.round() as i64;
    let (x0f, x1f, yf) = (x0 as f64, x1 as f64, y as f64);
    let mid = (x0f + x1f) / 2.0;
    cv.fill_rect(x0f, yf, x1f, yf + 8.0, INK);
    cv.fill_rect(mid, yf + 1.0, x1f - 1.0, yf + 7.0, FREE);
    cv.text(x1 + 6, y - 4, &label, TextStyle::Label, INK, lw as u32 + 4);
}
