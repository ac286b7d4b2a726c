//! Vector worlds (`.toml` scenes and `.csv` cylinders): obstacle shapes bucketed in a uniform
//! grid so a ray or a footprint query only looks at the shapes near it.

use super::limits::{MAX_INDEX_ENTRIES, MAX_SHAPES};
use super::shapes::{
    box_surface_distance, clip_ray, exit_distance, inside_distance, Aabb, Rect, Shape,
};

/// Smallest bucket edge, metres: about a youBot's half length, so a footprint query touches
/// a handful of buckets and a 4 m ray crosses at most ~32.
const MIN_BUCKET_M: f64 = 0.25;
/// Upper bound on the bucket count, so hostile bounds cannot make the index huge.
const MAX_BUCKETS: f64 = 262_144.0;

/// Obstacle shapes inside closed bounds (everything outside `bounds` is solid).
#[derive(Debug, Clone)]
pub(crate) struct VectorScene {
    shapes: Vec<Shape>,
    bounds: Aabb,
    cell: f64,
    nx: usize,
    ny: usize,
    /// CSR index: bucket `k` holds `items[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl VectorScene {
    /// Builds the index. `bounds` must be finite with x0 < x1, y0 < y1, and there may be at most
    /// [`MAX_SHAPES`] shapes (both checked by the loaders, [`super::limits`]).
    ///
    /// The index holds at most [`MAX_INDEX_ENTRIES`] (bucket, shape) entries whatever the
    /// shapes: the buckets start at [`MIN_BUCKET_M`] (or coarser, for at most [`MAX_BUCKETS`]
    /// of them) and double in size until the shapes' entries fit; with one bucket there is
    /// one entry per shape.
    pub fn new(shapes: Vec<Shape>, bounds: Aabb) -> Self {
        debug_assert!(shapes.len() <= MAX_SHAPES);
        let w = bounds[2] - bounds[0];
        let h = bounds[3] - bounds[1];
        let mut cell = MIN_BUCKET_M.max((w * h / MAX_BUCKETS).sqrt());
        let dims = |cell: f64| {
            let n = |len: f64| ((len / cell).ceil() as usize).max(1);
            (n(w), n(h))
        };
        let (mut nx, mut ny) = dims(cell);
        let aabbs: Vec<Aabb> = shapes.iter().map(Shape::aabb).collect();
        loop {
            let entries = aabbs
                .iter()
                .filter_map(|b| Self::span_of(bounds, cell, nx, ny, b))
                .fold(0usize, |acc, (i0, j0, i1, j1)| {
                    acc.saturating_add((i1 - i0 + 1).saturating_mul(j1 - j0 + 1))
                });
            if entries <= MAX_INDEX_ENTRIES || (nx == 1 && ny == 1) {
                break;
            }
            cell *= 2.0;
            (nx, ny) = dims(cell);
        }
        let mut counts = vec![0u32; nx * ny + 1];
        let mut spans = Vec::with_capacity(shapes.len());
        for b in &aabbs {
            let span = Self::span_of(bounds, cell, nx, ny, b);
            if let Some((i0, j0, i1, j1)) = span {
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        counts[j * nx + i] += 1;
                    }
                }
            }
            spans.push(span);
        }
        let mut offsets = vec![0u32; nx * ny + 1];
        for k in 0..nx * ny {
            offsets[k + 1] = offsets[k] + counts[k];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[nx * ny] as usize];
        for (idx, span) in spans.iter().enumerate() {
            if let Some((i0, j0, i1, j1)) = *span {
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        let k = j * nx + i;
                        items[fill[k] as usize] = idx as u32;
                        fill[k] += 1;
                    }
                }
            }
        }
        VectorScene {
            shapes,
            bounds,
            cell,
            nx,
            ny,
            offsets,
            items,
        }
    }

    /// (bucket, shape) entries in the index (at most [`MAX_INDEX_ENTRIES`] for a checked world).
    #[cfg(test)]
    pub(crate) fn index_entries(&self) -> usize {
        self.items.len()
    }

    /// Bucket index range (inclusive) covered by a box, or None if it misses the bounds.
    fn span_of(
        bounds: Aabb,
        cell: f64,
        nx: usize,
        ny: usize,
        b: &Aabb,
    ) -> Option<(usize, usize, usize, usize)> {
        if b[2] < bounds[0] || b[0] > bounds[2] || b[3] < bounds[1] || b[1] > bounds[3] {
            return None;
        }
        let idx = |v: f64, lo: f64, n: usize| -> usize {
            let f = ((v - lo) / cell).floor();
            if f <= 0.0 {
                0
            } else {
                (f as usize).min(n - 1)
            }
        };
        Some((
            idx(b[0], bounds[0], nx),
            idx(b[1], bounds[1], ny),
            idx(b[2], bounds[0], nx),
            idx(b[3], bounds[1], ny),
        ))
    }

    fn bucket(&self, i: usize, j: usize) -> &[u32] {
        let k = j * self.nx + i;
        let a = self.offsets[k] as usize;
        let b = self.offsets[k + 1] as usize;
        &self.items[a..b]
    }

    /// The shapes, for pictures.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// The free region's box.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// True if the point is outside the bounds or inside a shape.
    pub fn is_blocked(&self, x: f64, y: f64) -> bool {
        let b = self.bounds;
        if !(x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]) {
            return true;
        }
        match Self::span_of(b, self.cell, self.nx, self.ny, &[x, y, x, y]) {
            Some((i, j, _, _)) => self
                .bucket(i, j)
                .iter()
                .any(|&k| self.shapes[k as usize].contains(x, y)),
            None => true,
        }
    }

    /// Distance along the unit direction (dx, dy) to the first solid surface, if within
    /// `max_range`. Walks the buckets in ray order (Amanatides–Woo) and stops at the first
    /// bucket whose exit lies beyond the best hit so far.
    pub fn raycast(&self, ox: f64, oy: f64, dx: f64, dy: f64, max_range: f64) -> Option<f64> {
        if self.is_blocked(ox, oy) {
            return Some(0.0);
        }
        let b = self.bounds;
        let t_wall = exit_distance(&b, ox, oy, dx, dy);
        let limit = t_wall.min(max_range);
        let mut best = t_wall;
        // The origin is inside the bounds (not blocked), so the clip always succeeds.
        let (_, t_end) = clip_ray(&b, ox, oy, dx, dy).unwrap_or((0.0, 0.0));
        let limit = limit.min(t_end);
        let cell = self.cell;
        let clamp = |f: f64, n: usize| -> i64 { (f.floor().max(0.0) as i64).min(n as i64 - 1) };
        let mut i = clamp((ox - b[0]) / cell, self.nx);
        let mut j = clamp((oy - b[1]) / cell, self.ny);
        let (si, t_dx, mut t_mx) = axis_setup(ox - b[0], dx, i, cell);
        let (sj, t_dy, mut t_my) = axis_setup(oy - b[1], dy, j, cell);
        loop {
            for &k in self.bucket(i as usize, j as usize) {
                if let Some(t) = self.shapes[k as usize].raycast(ox, oy, dx, dy) {
                    if t < best {
                        best = t;
                    }
                }
            }
            let t_exit = t_mx.min(t_my);
            if best <= t_exit || t_exit > limit {
                break;
            }
            if t_mx < t_my {
                i += si;
                t_mx += t_dx;
            } else {
                j += sj;
                t_my += t_dy;
            }
            if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                break;
            }
        }
        (best <= max_range).then_some(best)
    }

    /// min(clearance between the rectangle and any solid, `cap`), metres; exact when below `cap`.
    pub fn clearance_capped(&self, fp: &Rect, cap: f64) -> f64 {
        let mut best = inside_distance(fp, &self.bounds).min(cap);
        if best <= 0.0 {
            return 0.0;
        }
        let a = fp.aabb();
        let win = [a[0] - best, a[1] - best, a[2] + best, a[3] + best];
        if let Some((i0, j0, i1, j1)) =
            Self::span_of(self.bounds, self.cell, self.nx, self.ny, &win)
        {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    for &k in self.bucket(i, j) {
                        let s = &self.shapes[k as usize];
                        let sb = s.aabb();
                        // Cheap reject: the boxes' gap already exceeds the best distance.
                        let gx = (sb[0] - a[2]).max(a[0] - sb[2]).max(0.0);
                        let gy = (sb[1] - a[3]).max(a[1] - sb[3]).max(0.0);
                        if gx * gx + gy * gy >= best * best {
                            continue;
                        }
                        best = best.min(s.rect_distance(fp));
                        if best <= 0.0 {
                            return 0.0;
                        }
                    }
                }
            }
        }
        best
    }

    /// min(distance from the point to the nearest obstacle surface or bounds face, `cap`), metres.
    pub fn surface_distance_capped(&self, x: f64, y: f64, cap: f64) -> f64 {
        let mut best = box_surface_distance(&self.bounds, x, y).min(cap);
        let win = [x - best, y - best, x + best, y + best];
        if let Some((i0, j0, i1, j1)) =
            Self::span_of(self.bounds, self.cell, self.nx, self.ny, &win)
        {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    for &k in self.bucket(i, j) {
                        best = best.min(self.shapes[k as usize].surface_distance(x, y));
                    }
                }
            }
        }
        best
    }

    /// Upper bound on any footprint's clearance: its distance to the bounds.
    pub fn clearance_upper_bound(&self, fp: &Rect) -> f64 {
        inside_distance(fp, &self.bounds)
    }
}

/// DDA set-up for one axis: (step, parameter per cell, parameter of the first cell boundary).
pub(crate) fn axis_setup(o: f64, d: f64, i: i64, cell: f64) -> (i64, f64, f64) {
    if d > 0.0 {
        (1, cell / d, ((i + 1) as f64 * cell - o) / d)
    } else if d < 0.0 {
        (-1, -cell / d, (i as f64 * cell - o) / d)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::shapes::Disc;

    /// `n` cylinders of radius `r`, centres on a regular lattice over `lo..hi` (both axes).
    fn discs(n: usize, r: f64, lo: f64, hi: f64) -> Vec<Shape> {
        let side = (n as f64).sqrt().ceil() as usize;
        (0..n)
            .map(|k| {
                let (i, j) = (k % side, k / side);
                Shape::Disc(Disc {
                    cx: lo + (i as f64 + 0.5) * (hi - lo) / side as f64,
                    cy: lo + (j as f64 + 0.5) * (hi - lo) / side as f64,
                    r,
                })
            })
            .collect()
    }

    fn brute_raycast(shapes: &[Shape], b: Aabb, o: (f64, f64), d: (f64, f64)) -> f64 {
        shapes
            .iter()
            .filter_map(|s| s.raycast(o.0, o.1, d.0, d.1))
            .fold(exit_distance(&b, o.0, o.1, d.0, d.1), f64::min)
    }

    #[test]
    fn large_shapes_cannot_blow_up_the_index() {
        // 16384 cylinders of radius 400 m around the middle of 1000 m bounds: each covers most
        // of the world. At the fine bucket size (1.95 m) they would take 16384 x ~168 000
        // entries (wrapping the u32 offsets); the index coarsens until it fits.
        let b = [0.0, 0.0, 1000.0, 1000.0];
        let shapes = discs(16_384, 400.0, 450.0, 550.0);
        let scene = VectorScene::new(shapes.clone(), b);
        assert!(
            scene.index_entries() <= MAX_INDEX_ENTRIES,
            "{} entries",
            scene.index_entries()
        );
        assert!(scene.cell > MIN_BUCKET_M, "cell {}", scene.cell);
        // Still exact: rays from the free corner agree with a brute-force cast.
        assert!(!scene.is_blocked(1.0, 1.0));
        for k in 0..16 {
            let a = k as f64 * 0.1;
            let (o, d) = ((1.0, 1.0), (a.cos(), a.sin()));
            let got = scene.raycast(o.0, o.1, d.0, d.1, 2000.0);
            let want = brute_raycast(&shapes, b, o, d);
            let got = got.expect("the bounds end every ray");
            assert!((got - want).abs() < 1e-9, "angle {a}: {got} vs {want}");
        }
    }

    #[test]
    fn small_worlds_keep_the_fine_buckets() {
        let b = [0.0, 0.0, 1000.0, 1000.0];
        let scene = VectorScene::new(discs(1000, 0.3, 0.0, 1000.0), b);
        // 1000 m x 1000 m over at most 262 144 buckets: about 1.95 m each, as before the limit.
        assert!((scene.cell - (1e6f64 / MAX_BUCKETS).sqrt()).abs() < 1e-9);
    }
}
