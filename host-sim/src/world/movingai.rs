//! Moving AI `.map` grids (docs/interfaces.md "World files"; ../movingai/README.md): parsing, a
//! two-level DDA ray cast, and footprint clearance against blocked cells.
//!
//! Cells are stored bottom row first (`g = H − 1 − row`), so grid coordinates grow with world y:
//! u = x/M + W/2 (column), g = y/M + H/2.

use super::shapes::{exit_distance, inside_distance, Aabb, Rect};
use super::vector::axis_setup;
use super::WorldError;

/// Coarse block edge, cells: a ray skips an empty 8 x 8 block in one step.
const BLOCK: usize = 8;
/// Largest accepted side, cells (a hostile header must not allocate gigabytes).
const MAX_SIDE: usize = 16_384;
/// Largest accepted cell count.
const MAX_CELLS: usize = 64 * 1024 * 1024;

/// A blocked/free cell grid centred on the origin.
#[derive(Debug, Clone)]
pub(crate) struct GridMap {
    w: usize,
    h: usize,
    m: f64,
    /// 1 = blocked, bottom row first.
    cells: Vec<u8>,
    /// Blocked-cell count per BLOCK x BLOCK block.
    coarse: Vec<u16>,
    bw: usize,
    bh: usize,
    /// The map's own extent.
    extent: Aabb,
    /// The free region's box: the extent, clipped by optional bounds.
    bounds: Aabb,
}

fn perr(line: usize, message: impl Into<String>) -> WorldError {
    WorldError::Parse {
        line,
        message: message.into(),
    }
}

impl GridMap {
    /// Parses a `.map` text with `m` metres per cell; `clip` optionally narrows the free region.
    pub fn parse(text: &str, m: f64, clip: Option<Aabb>) -> Result<Self, WorldError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
        let mut height = None;
        let mut width = None;
        let mut saw_type = false;
        let mut last_line = 0;
        loop {
            let Some((n, line)) = lines.next() else {
                return Err(perr(last_line, "missing `map` line"));
            };
            last_line = n;
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            let mut it = line.split_whitespace();
            let key = it.next().unwrap_or("");
            let val = it.next();
            match (key, val) {
                ("type", Some(_)) if !saw_type => saw_type = true,
                ("height", Some(v)) if height.is_none() => {
                    height = Some(parse_side(v).map_err(|e| perr(n, e))?)
                }
                ("width", Some(v)) if width.is_none() => {
                    width = Some(parse_side(v).map_err(|e| perr(n, e))?)
                }
                ("map", None) => break,
                _ => return Err(perr(n, format!("unexpected header line `{line}`"))),
            }
            if it.next().is_some() {
                return Err(perr(n, format!("unexpected header line `{line}`")));
            }
        }
        if !saw_type {
            return Err(perr(last_line, "missing `type` line"));
        }
        let (Some(h), Some(w)) = (height, width) else {
            return Err(perr(last_line, "missing `height` or `width` line"));
        };
        if w.checked_mul(h).is_none_or(|c| c > MAX_CELLS) {
            return Err(perr(
                last_line,
                format!("map of {w} x {h} cells is too large"),
            ));
        }
        let mut cells = vec![0u8; w * h];
        for row in 0..h {
            let Some((n, line)) = lines.next() else {
                return Err(perr(
                    last_line + 1,
                    format!("expected {h} map rows, found {row}"),
                ));
            };
            last_line = n;
            if line.len() != w {
                return Err(perr(
                    n,
                    format!("map row has {} characters, expected {w}", line.len()),
                ));
            }
            let g = h - 1 - row;
            for (col, c) in line.bytes().enumerate() {
                let free = matches!(c, b'.' | b'G' | b'S');
                cells[g * w + col] = u8::from(!free);
            }
        }
        for (n, line) in lines {
            if !line.trim().is_empty() {
                return Err(perr(n, "text after the last map row"));
            }
        }
        Ok(Self::from_cells(w, h, m, cells, clip))
    }

    fn from_cells(w: usize, h: usize, m: f64, cells: Vec<u8>, clip: Option<Aabb>) -> Self {
        let bw = w.div_ceil(BLOCK);
        let bh = h.div_ceil(BLOCK);
        let mut coarse = vec![0u16; bw * bh];
        for g in 0..h {
            for c in 0..w {
                if cells[g * w + c] != 0 {
                    coarse[(g / BLOCK) * bw + c / BLOCK] += 1;
                }
            }
        }
        let hx = 0.5 * w as f64 * m;
        let hy = 0.5 * h as f64 * m;
        let extent = [-hx, -hy, hx, hy];
        let bounds = match clip {
            Some(c) => [
                c[0].max(extent[0]),
                c[1].max(extent[1]),
                c[2].min(extent[2]),
                c[3].min(extent[3]),
            ],
            None => extent,
        };
        GridMap {
            w,
            h,
            m,
            cells,
            coarse,
            bw,
            bh,
            extent,
            bounds,
        }
    }

    /// Width, height (cells) and metres per cell.
    pub fn dims(&self) -> (usize, usize, f64) {
        (self.w, self.h, self.m)
    }

    /// The map's extent (m).
    pub fn extent(&self) -> Aabb {
        self.extent
    }

    /// The free region's box (m).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// True if cell (column, row counted from the top) is blocked.
    pub fn cell_blocked(&self, col: usize, row: usize) -> bool {
        col < self.w && row < self.h && self.cells[(self.h - 1 - row) * self.w + col] != 0
    }

    /// The runs of blocked cells, row by row from the top: `(row, first column, one past the
    /// last column)` (pictures draw one rectangle per run).
    pub fn blocked_runs(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        (0..self.h).flat_map(move |row| {
            let mut col = 0;
            core::iter::from_fn(move || {
                while col < self.w && !self.cell_blocked(col, row) {
                    col += 1;
                }
                if col >= self.w {
                    return None;
                }
                let c0 = col;
                while col < self.w && self.cell_blocked(col, row) {
                    col += 1;
                }
                Some((row, c0, col))
            })
        })
    }

    #[inline]
    fn blocked_g(&self, c: i64, g: i64) -> bool {
        if c < 0 || g < 0 || c >= self.w as i64 || g >= self.h as i64 {
            return true;
        }
        self.cells[g as usize * self.w + c as usize] != 0
    }

    /// min(distance from the point to the nearest edge between a blocked and a free cell, or to
    /// a face of the free region, `cap`), metres.
    pub fn surface_distance_capped(&self, x: f64, y: f64, cap: f64) -> f64 {
        let mut best = super::shapes::box_surface_distance(&self.bounds, x, y).min(cap);
        let here = self.is_blocked(x, y);
        let u = (x - self.extent[0]) / self.m;
        let g = (y - self.extent[1]) / self.m;
        let reach = (best / self.m).ceil() as i64 + 1;
        let (c0, g0) = (u.floor() as i64, g.floor() as i64);
        for gg in g0 - reach..=g0 + reach {
            for cc in c0 - reach..=c0 + reach {
                if self.blocked_g(cc, gg) == here {
                    continue;
                }
                // Distance from the point to this cell's square.
                let x0 = self.extent[0] + cc as f64 * self.m;
                let y0 = self.extent[1] + gg as f64 * self.m;
                let dx = (x0 - x).max(x - (x0 + self.m)).max(0.0);
                let dy = (y0 - y).max(y - (y0 + self.m)).max(0.0);
                best = best.min((dx * dx + dy * dy).sqrt());
            }
        }
        best
    }

    /// True if the point is in a blocked cell or outside the free region.
    pub fn is_blocked(&self, x: f64, y: f64) -> bool {
        let b = self.bounds;
        if !(x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]) {
            return true;
        }
        let u = (x - self.extent[0]) / self.m;
        let g = (y - self.extent[1]) / self.m;
        let c = (u.floor() as i64).min(self.w as i64 - 1);
        let g = (g.floor() as i64).min(self.h as i64 - 1);
        self.blocked_g(c, g)
    }

    /// Distance along the unit direction (dx, dy) to the first blocked cell edge or the edge of
    /// the free region, if within `max_range`.
    pub fn raycast(&self, ox: f64, oy: f64, dx: f64, dy: f64, max_range: f64) -> Option<f64> {
        if self.is_blocked(ox, oy) {
            return Some(0.0);
        }
        let t_wall = exit_distance(&self.bounds, ox, oy, dx, dy);
        let limit = t_wall.min(max_range);
        let hit = self.walk(ox, oy, dx, dy, limit);
        let t = hit.unwrap_or(t_wall).min(t_wall);
        (t <= max_range).then_some(t)
    }

    /// Two-level DDA up to parameter `limit`: blocks first, cells only inside occupied blocks.
    fn walk(&self, ox: f64, oy: f64, dx: f64, dy: f64, limit: f64) -> Option<f64> {
        let m = self.m;
        // Work in metres relative to the map's lower-left corner.
        let px = ox - self.extent[0];
        let py = oy - self.extent[1];
        let bs = BLOCK as f64 * m;
        let mut bi = ((px / bs).floor() as i64).clamp(0, self.bw as i64 - 1);
        let mut bj = ((py / bs).floor() as i64).clamp(0, self.bh as i64 - 1);
        let (sbi, tdbi, mut tmbi) = axis_setup(px, dx, bi, bs);
        let (sbj, tdbj, mut tmbj) = axis_setup(py, dy, bj, bs);
        let mut t_in = 0.0f64;
        loop {
            let t_out = tmbi.min(tmbj);
            if self.coarse[bj as usize * self.bw + bi as usize] != 0 {
                if let Some(t) = self.walk_block(px, py, dx, dy, bi, bj, t_in, t_out.min(limit)) {
                    return Some(t);
                }
            }
            if t_out > limit {
                return None;
            }
            t_in = t_out;
            if tmbi < tmbj {
                bi += sbi;
                tmbi += tdbi;
            } else {
                bj += sbj;
                tmbj += tdbj;
            }
            if bi < 0 || bj < 0 || bi >= self.bw as i64 || bj >= self.bh as i64 {
                return None;
            }
        }
    }

    /// Cell DDA inside block (bi, bj) over ray parameters [t0, t1]; the entry parameter of the
    /// first blocked cell.
    #[allow(clippy::too_many_arguments)]
    fn walk_block(
        &self,
        px: f64,
        py: f64,
        dx: f64,
        dy: f64,
        bi: i64,
        bj: i64,
        t0: f64,
        t1: f64,
    ) -> Option<f64> {
        let m = self.m;
        let lo_c = bi * BLOCK as i64;
        let lo_g = bj * BLOCK as i64;
        let hi_c = (lo_c + BLOCK as i64 - 1).min(self.w as i64 - 1);
        let hi_g = (lo_g + BLOCK as i64 - 1).min(self.h as i64 - 1);
        // Start cell from the point at t0 (the block entry), clamped against rounding.
        let sx = px + dx * t0;
        let sy = py + dy * t0;
        let mut c = ((sx / m).floor() as i64).clamp(lo_c, hi_c);
        let mut g = ((sy / m).floor() as i64).clamp(lo_g, hi_g);
        let (sc, tdc, mut tmc) = axis_setup(px, dx, c, m);
        let (sg, tdg, mut tmg) = axis_setup(py, dy, g, m);
        let mut t_in = t0;
        loop {
            if self.blocked_g(c, g) {
                return Some(t_in);
            }
            let t_out = tmc.min(tmg);
            if t_out > t1 {
                return None;
            }
            t_in = t_out;
            if tmc < tmg {
                c += sc;
                tmc += tdc;
            } else {
                g += sg;
                tmg += tdg;
            }
            if c < lo_c || g < lo_g || c > hi_c || g > hi_g {
                return None;
            }
        }
    }

    /// min(clearance between the rectangle and any blocked cell or the region's edge, `cap`).
    pub fn clearance_capped(&self, fp: &Rect, cap: f64) -> f64 {
        let mut best = inside_distance(fp, &self.bounds).min(cap);
        if best <= 0.0 {
            return 0.0;
        }
        let m = self.m;
        let a = fp.aabb();
        let win = [a[0] - best, a[1] - best, a[2] + best, a[3] + best];
        let to_c = |x: f64| (((x - self.extent[0]) / m).floor() as i64).clamp(0, self.w as i64 - 1);
        let to_g = |y: f64| (((y - self.extent[1]) / m).floor() as i64).clamp(0, self.h as i64 - 1);
        let (c0, c1, g0, g1) = (to_c(win[0]), to_c(win[2]), to_g(win[1]), to_g(win[3]));
        let half_diag = m * std::f64::consts::FRAC_1_SQRT_2;
        let (b0, b1, bj0, bj1) = (
            c0 as usize / BLOCK,
            c1 as usize / BLOCK,
            g0 as usize / BLOCK,
            g1 as usize / BLOCK,
        );
        for bj in bj0..=bj1 {
            for bi in b0..=b1 {
                if self.coarse[bj * self.bw + bi] == 0 {
                    continue;
                }
                let gs = (bj * BLOCK).max(g0 as usize);
                let ge = (bj * BLOCK + BLOCK - 1).min(g1 as usize);
                let cs = (bi * BLOCK).max(c0 as usize);
                let ce = (bi * BLOCK + BLOCK - 1).min(c1 as usize);
                for g in gs..=ge {
                    let row = &self.cells[g * self.w..(g + 1) * self.w];
                    for (c, &v) in row.iter().enumerate().take(ce + 1).skip(cs) {
                        if v == 0 {
                            continue;
                        }
                        let x0 = self.extent[0] + c as f64 * m;
                        let y0 = self.extent[1] + g as f64 * m;
                        let lb = fp.point_distance(x0 + 0.5 * m, y0 + 0.5 * m) - half_diag;
                        if lb >= best {
                            continue;
                        }
                        let cell = Rect::from_aabb([x0, y0, x0 + m, y0 + m]);
                        best = best.min(cell.distance(fp));
                        if best <= 0.0 {
                            return 0.0;
                        }
                    }
                }
            }
        }
        best
    }

    /// Upper bound on any footprint's clearance: its distance to the region's edge.
    pub fn clearance_upper_bound(&self, fp: &Rect) -> f64 {
        inside_distance(fp, &self.bounds)
    }
}

fn parse_side(v: &str) -> Result<usize, String> {
    match v.parse::<usize>() {
        Ok(n) if (1..=MAX_SIDE).contains(&n) => Ok(n),
        _ => Err(format!("bad map size `{v}` (1..={MAX_SIDE})")),
    }
}
