//! The thesis's obstacle "vertices" (4.2.3, 4.2.4): the blocking obstacle's 8-connected component
//! in the dilated map (`bwlabel(…, 8)`), cropped, thinned to a one-pixel skeleton
//! (`bwmorph(…, 'skel', inf)`) and its branch ends (`bwmorph(…, 'endpoints')`).
//!
//! Thinning: sequential hit-or-miss thinning with two 3x3 elements (a flat edge and a corner) and
//! their four rotations, applied in turn until nothing changes. Like MATLAB's `skel` (which also runs
//! a fixed sequence of directional lookup tables) it keeps branches out to the convex corners of a
//! rectangle, which is what makes the thesis's branch ends usable as vertices; Zhang–Suen thinning
//! would not (it leaves a rectangle only its centre line). A disc keeps a few short spurs that end
//! well inside it, which [`super`] filters out by asking that a vertex touch the obstacle's
//! boundary — giving the cylinder behaviour the thesis reports (no vertices).
//!
//! Only the cropped window of one component is thinned (thinning is local, so this equals
//! cropping the skeleton of the whole map). All-zero bytes are a valid empty state.

use super::budget::Budget;
use super::dilation::{Dilation, GRID_H, GRID_W};

/// Pixels the cropped image can hold: the whole grid plus a one-pixel background border.
pub const IMAGE_CAP: usize = (GRID_W + 2) * (GRID_H + 2);
/// Edge of the tiles [`skeletonise`] tracks changes in, pixels.
pub const TILE: usize = 32;
const MAX_TILES: usize = (GRID_W + 2).div_ceil(TILE) * (GRID_H + 2).div_ceil(TILE);
/// Seeds the flood fill keeps at once; on overflow it rescans its box for missed cells.
pub const FILL_STACK: usize = 4096;
const BITMAP_WORDS: usize = (GRID_W * GRID_H).div_ceil(32);

// Neighbour bits, clockwise from north: a 90° clockwise turn is a 2-bit rotation.
const N: u8 = 1;
const NE: u8 = 1 << 1;
const E: u8 = 1 << 2;
const SE: u8 = 1 << 3;
const S: u8 = 1 << 4;
const SW: u8 = 1 << 5;
const W: u8 = 1 << 6;
const NW: u8 = 1 << 7;

/// Thinning elements as (neighbours that must be set, neighbours that must be clear).
const EDGE: (u8, u8) = (SW | S | SE, NW | N | NE);
const CORNER: (u8, u8) = (W | S, N | NE | E);

/// A binary image (the cropped window), row-major, 1 = object.
pub struct Image {
    px: [u8; IMAGE_CAP],
    w: usize,
    h: usize,
}

impl Image {
    /// An empty 0 x 0 image, equal to all-zero bytes.
    pub const EMPTY: Self = Self {
        px: [0; IMAGE_CAP],
        w: 0,
        h: 0,
    };

    /// Clears to a `w` x `h` background image; false (and empty) if it does not fit.
    pub fn clear(&mut self, w: usize, h: usize) -> bool {
        if w.checked_mul(h).is_none_or(|n| n > IMAGE_CAP) {
            self.w = 0;
            self.h = 0;
            return false;
        }
        self.w = w;
        self.h = h;
        if let Some(s) = self.px.get_mut(..w * h) {
            s.fill(0);
        }
        true
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.w
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.h
    }

    /// True if (`x`, `y`) is an object pixel; outside the image is background.
    pub fn get(&self, x: i32, y: i32) -> bool {
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return false;
        }
        self.px
            .get(y as usize * self.w + x as usize)
            .is_some_and(|&v| v != 0)
    }

    /// Sets (`x`, `y`) to object (`on`) or background; ignored outside the image.
    pub fn set(&mut self, x: i32, y: i32, on: bool) {
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return;
        }
        if let Some(v) = self.px.get_mut(y as usize * self.w + x as usize) {
            *v = u8::from(on);
        }
    }

    /// The 8-neighbour code of (`x`, `y`) (bits clockwise from north).
    pub fn neighbours(&self, x: i32, y: i32) -> u8 {
        let mut code = 0;
        let offs = [
            (0, -1),
            (1, -1),
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
        ];
        for (bit, (dx, dy)) in offs.iter().enumerate() {
            if self.get(x + dx, y + dy) {
                code |= 1 << bit;
            }
        }
        code
    }

    /// The 8-neighbour code of in-image pixel (`x`, `y`), fast when it is not on the edge.
    fn code(&self, x: usize, y: usize) -> u8 {
        let w = self.w;
        if x == 0 || y == 0 || x + 1 >= w || y + 1 >= self.h {
            return self.neighbours(x as i32, y as i32);
        }
        let i = y * w + x;
        let at = |j: usize| u8::from(self.px.get(j).is_some_and(|&v| v != 0));
        at(i - w)
            | at(i - w + 1) << 1
            | at(i + 1) << 2
            | at(i + w + 1) << 3
            | at(i + w) << 4
            | at(i + w - 1) << 5
            | at(i - 1) << 6
            | at(i - w - 1) << 7
    }

    /// Number of object pixels.
    pub fn count(&self) -> usize {
        self.px
            .get(..self.w * self.h)
            .map_or(0, |s| s.iter().filter(|&&v| v != 0).count())
    }
}

/// Thins `img` in place to a one-pixel skeleton (`skel`, `inf`); returns the number of element
/// passes run. The unsliced form of [`Thinning`] (it keeps its 4 kB of tile state on the stack).
pub fn skeletonise(img: &mut Image) -> usize {
    let mut t = Thinning::EMPTY;
    t.start(img);
    t.run(img, &mut Budget::unlimited()).unwrap_or(0)
}

/// Resumable thinning of an [`Image`] to a one-pixel skeleton (`skel`, `inf`).
///
/// Elements are applied in turn (the edge and the corner, each in four rotations) until eight
/// passes in a row change nothing. The image is swept in tiles of [`TILE`] pixels. An element is
/// only re-applied to a tile when the tile or a neighbour changed since that element last ran
/// there: otherwise every 3x3 neighbourhood in it is as it was then, so the answer would be the
/// same. The result equals a full sweep of every element over the whole image, at a fraction of
/// the cost on sparse windows.
///
/// [`Self::run`] stops between tiles when its budget is spent (a tile swept costs its pixels, a
/// tile skipped one unit). Within a pass the pixels an element removes are only marked while the
/// tiles are swept and cleared after the whole sweep, so a pass split across calls gives the same
/// image as one run at once, provided nothing else writes the image in between. All-zero bytes
/// are a valid idle state.
pub struct Thinning {
    /// Per tile: the pass in which it last changed (+1 while marked in the current pass).
    last_change: [u32; MAX_TILES],
    /// Element passes begun.
    pass: u32,
    /// Passes in a row that changed nothing.
    quiet: u32,
    /// True between the start and the end of a pass.
    in_pass: bool,
    /// True while the current pass marks pixels, false while it clears them.
    marking: bool,
    /// Next tile of the current sweep, row-major.
    tile: usize,
    /// True if the current pass marked a pixel.
    changed_any: bool,
    /// True once the skeleton is complete (or the image had too many tiles to thin).
    done: bool,
}

impl Thinning {
    /// The idle state, equal to all-zero bytes.
    pub const EMPTY: Self = Self {
        last_change: [0; MAX_TILES],
        pass: 0,
        quiet: 0,
        in_pass: false,
        marking: false,
        tile: 0,
        changed_any: false,
        done: false,
    };

    /// Prepares to thin `img` (which [`Self::run`] must then be given unchanged).
    pub fn start(&mut self, img: &Image) {
        let tiles = img.w.div_ceil(TILE) * img.h.div_ceil(TILE);
        *self = Self {
            last_change: self.last_change,
            pass: 0,
            quiet: 0,
            in_pass: false,
            marking: false,
            tile: 0,
            changed_any: false,
            // Larger than the image this module allocates for: left as it is.
            done: tiles > MAX_TILES,
        };
        for t in self.last_change.iter_mut().take(tiles) {
            *t = 1;
        }
    }

    /// Thins on within `budget`; the number of element passes run once the skeleton is complete,
    /// `None` while work is left for another call.
    pub fn run(&mut self, img: &mut Image, budget: &mut Budget) -> Option<usize> {
        let (w, h) = (img.w, img.h);
        let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let tiles = tw * th;
        let elements = [EDGE, CORNER];
        loop {
            if self.done {
                return Some(self.pass as usize);
            }
            if !self.in_pass {
                if self.quiet >= 8 {
                    self.done = true;
                    continue;
                }
                self.pass += 1;
                self.in_pass = true;
                self.marking = true;
                self.tile = 0;
                self.changed_any = false;
            }
            let pass = self.pass;
            if self.marking {
                let k = (pass - 1) as usize % 8;
                let turn = (k / 2) as u32;
                let (ones, zeros) = elements[k % 2];
                let (ones, zeros) = (ones.rotate_left(2 * turn), zeros.rotate_left(2 * turn));
                while self.tile < tiles {
                    if budget.is_spent() {
                        return None;
                    }
                    let (ty, tx) = (self.tile / tw, self.tile % tw);
                    self.tile += 1;
                    let mut recent = 0;
                    for ny in ty.saturating_sub(1)..(ty + 2).min(th) {
                        for nx in tx.saturating_sub(1)..(tx + 2).min(tw) {
                            recent = recent
                                .max(self.last_change.get(ny * tw + nx).copied().unwrap_or(0));
                        }
                    }
                    // Changed at or after this element's last run here (8 passes ago): run it again.
                    if recent + 8 < pass {
                        budget.spend(1);
                        continue;
                    }
                    budget.spend((TILE * TILE) as u64);
                    let (x0, y0) = (tx * TILE, ty * TILE);
                    let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
                    let mut marked = false;
                    for y in y0..y1 {
                        for x in x0..x1 {
                            let i = y * w + x;
                            if img.px.get(i).copied().unwrap_or(0) == 0 {
                                continue;
                            }
                            let code = img.code(x, y);
                            if code & ones == ones && code & zeros == 0 {
                                if let Some(v) = img.px.get_mut(i) {
                                    *v = 2;
                                }
                                marked = true;
                            }
                        }
                    }
                    if marked {
                        // Tiles are swept in order, so a later tile's codes must still see these
                        // as object: they are cleared after the whole pass (parallel within an
                        // element).
                        if let Some(t) = self.last_change.get_mut(ty * tw + tx) {
                            *t = pass + 1;
                        }
                        self.changed_any = true;
                    }
                }
                if !self.changed_any {
                    self.quiet += 1;
                    self.in_pass = false;
                    continue;
                }
                self.marking = false;
                self.tile = 0;
            }
            while self.tile < tiles {
                if budget.is_spent() {
                    return None;
                }
                let (ty, tx) = (self.tile / tw, self.tile % tw);
                self.tile += 1;
                if self.last_change.get(ty * tw + tx) != Some(&(pass + 1)) {
                    budget.spend(1);
                    continue;
                }
                budget.spend((TILE * TILE) as u64);
                if let Some(t) = self.last_change.get_mut(ty * tw + tx) {
                    *t = pass;
                }
                let (x0, y0) = (tx * TILE, ty * TILE);
                for y in y0..(y0 + TILE).min(h) {
                    let row = y * w;
                    if let Some(s) = img.px.get_mut(row + x0..row + (x0 + TILE).min(w)) {
                        for v in s.iter_mut().filter(|v| **v == 2) {
                            *v = 0;
                        }
                    }
                }
            }
            self.quiet = 0;
            self.in_pass = false;
        }
    }
}

/// True if (`x`, `y`) is a branch end of a skeleton: one neighbour, or two adjacent ones.
pub fn is_endpoint(img: &Image, x: i32, y: i32) -> bool {
    if !img.get(x, y) {
        return false;
    }
    let code = img.neighbours(x, y);
    match code.count_ones() {
        1 => true,
        2 => code & code.rotate_left(1) != 0,
        _ => false,
    }
}

/// Calls `f(x, y)` for every branch end, in MATLAB `find` order (column by column, top to bottom).
pub fn endpoints(img: &Image, f: impl FnMut(i32, i32)) {
    let mut x = 0;
    endpoints_from(img, &mut x, &mut Budget::unlimited(), f);
}

/// [`endpoints`] in slices: from column `*x` on, a column (its height in units) at a time while
/// `budget` lasts; `*x` is left at the next column. True once the last column is done.
pub fn endpoints_from(
    img: &Image,
    x: &mut i32,
    budget: &mut Budget,
    mut f: impl FnMut(i32, i32),
) -> bool {
    while *x < img.w as i32 {
        if budget.is_spent() {
            return false;
        }
        for y in 0..img.h as i32 {
            if is_endpoint(img, *x, y) {
                f(*x, y);
            }
        }
        budget.spend(img.h as u64);
        *x += 1;
    }
    true
}

/// Bounding box of a component, grid cells, inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BBox {
    /// Westmost column.
    pub col0: usize,
    /// Northmost row.
    pub row0: usize,
    /// Eastmost column.
    pub col1: usize,
    /// Southmost row.
    pub row1: usize,
}

/// One 8-connected component of the dilated map, as a bit per grid cell (about 125 kB).
///
/// Labelling is resumable ([`Self::label_start`], [`Self::label_run`]): the flood fill's stack and
/// its rescan position stay here between calls. The dilated map must not change in between.
pub struct Component {
    bits: [u32; BITMAP_WORDS],
    stack: [(u16, u16); FILL_STACK],
    bbox: BBox,
    /// Seeds on the stack.
    len: usize,
    /// True if a seed was dropped because the stack was full (a rescan will find it again).
    overflow: bool,
    /// True while rescanning the box for marked cells with unmarked dilated neighbours.
    rescanning: bool,
    /// Next row of the rescan.
    rescan_row: usize,
}

impl Component {
    /// An empty component, equal to all-zero bytes.
    pub const EMPTY: Self = Self {
        bits: [0; BITMAP_WORDS],
        stack: [(0, 0); FILL_STACK],
        bbox: BBox {
            col0: 0,
            row0: 0,
            col1: 0,
            row1: 0,
        },
        len: 0,
        overflow: false,
        rescanning: false,
        rescan_row: 0,
    };

    /// True if grid cell (`col`, `row`) belongs to the component last labelled.
    pub fn contains(&self, col: i32, row: i32) -> bool {
        if col < 0 || row < 0 || col as usize >= GRID_W || row as usize >= GRID_H {
            return false;
        }
        let i = row as usize * GRID_W + col as usize;
        self.bits
            .get(i / 32)
            .is_some_and(|w| w & (1 << (i % 32)) != 0)
    }

    fn mark(&mut self, col: usize, row: usize) {
        let i = row * GRID_W + col;
        if let Some(w) = self.bits.get_mut(i / 32) {
            *w |= 1 << (i % 32);
        }
    }

    /// The component's bounding box.
    pub fn bbox(&self) -> BBox {
        self.bbox
    }

    /// Labels the component of dilated cells 8-connected to `seed` (col, row); its box, or `None` if
    /// the seed is not dilated. The unsliced form of [`Self::label_start`] and [`Self::label_run`].
    pub fn label(&mut self, dil: &Dilation, seed: (i32, i32)) -> Option<BBox> {
        if !self.label_start(dil, seed) {
            return None;
        }
        self.label_run(dil, &mut Budget::unlimited())
    }

    /// Starts labelling the component of dilated cells 8-connected to `seed` (col, row); false
    /// (nothing to label) if the seed is not dilated.
    pub fn label_start(&mut self, dil: &Dilation, seed: (i32, i32)) -> bool {
        if !dil.is_dilated(seed.0, seed.1) {
            return false;
        }
        self.bits.fill(0);
        let (sc, sr) = (seed.0 as usize, seed.1 as usize);
        self.bbox = BBox {
            col0: sc,
            row0: sr,
            col1: sc,
            row1: sr,
        };
        self.len = 0;
        self.overflow = false;
        self.rescanning = false;
        self.rescan_row = 0;
        self.mark(sc, sr);
        if let Some(s) = self.stack.get_mut(0) {
            *s = (sc as u16, sr as u16);
            self.len = 1;
        }
        true
    }

    /// Labels on within `budget` (a seed expanded or a rescanned cell costs one unit); the box once
    /// the component is complete, `None` while work is left for another call.
    pub fn label_run(&mut self, dil: &Dilation, budget: &mut Budget) -> Option<BBox> {
        loop {
            if !self.rescanning {
                while self.len > 0 {
                    if budget.is_spent() {
                        return None;
                    }
                    budget.spend(1);
                    self.len -= 1;
                    let Some(&(c, r)) = self.stack.get(self.len) else {
                        break;
                    };
                    let (c, r) = (c as i32, r as i32);
                    for dr in -1..=1 {
                        for dc in -1..=1 {
                            let (nc, nr) = (c + dc, r + dr);
                            if !dil.is_dilated(nc, nr) || self.contains(nc, nr) {
                                continue;
                            }
                            let (uc, ur) = (nc as usize, nr as usize);
                            self.mark(uc, ur);
                            self.grow(uc, ur);
                            self.push(uc, ur);
                        }
                    }
                }
                if !self.overflow {
                    return Some(self.bbox);
                }
                // Some marked cells were never expanded: find marked cells with unmarked dilated
                // neighbours in (and just around) the box and start again from them.
                self.overflow = false;
                self.rescanning = true;
                self.rescan_row = self.bbox.row0;
            }
            let b = self.bbox;
            while self.rescan_row <= b.row1 {
                if budget.is_spent() {
                    return None;
                }
                budget.spend((b.col1 - b.col0 + 1) as u64);
                let r = self.rescan_row;
                self.rescan_row += 1;
                for c in b.col0..=b.col1 {
                    let (ci, ri) = (c as i32, r as i32);
                    if !self.contains(ci, ri) {
                        continue;
                    }
                    let open = (-1..=1).any(|dr| {
                        (-1..=1).any(|dc| {
                            dil.is_dilated(ci + dc, ri + dr) && !self.contains(ci + dc, ri + dr)
                        })
                    });
                    if open {
                        self.push(c, r);
                    }
                }
            }
            self.rescanning = false;
            if self.len == 0 {
                return Some(self.bbox);
            }
        }
    }

    /// Pushes a seed, or notes the overflow for a later rescan.
    fn push(&mut self, c: usize, r: usize) {
        if let Some(s) = self.stack.get_mut(self.len) {
            *s = (c as u16, r as u16);
            self.len += 1;
        } else {
            self.overflow = true;
        }
    }

    fn grow(&mut self, c: usize, r: usize) {
        let b = &mut self.bbox;
        b.col0 = b.col0.min(c);
        b.col1 = b.col1.max(c);
        b.row0 = b.row0.min(r);
        b.row1 = b.row1.max(r);
    }

    /// Copies the component into `img` with a one-pixel border: image (x, y) is grid
    /// (`col0 + x − 1`, `row0 + y − 1`). False if it does not fit. The unsliced form of
    /// [`Self::crop_start`] and [`Self::crop_rows`].
    pub fn crop_into(&self, img: &mut Image) -> bool {
        if !self.crop_start(img) {
            return false;
        }
        let mut row = self.bbox.row0;
        self.crop_rows(img, &mut row, &mut Budget::unlimited());
        true
    }

    /// Clears `img` to the cropped window's size (one memset); false if it does not fit.
    pub fn crop_start(&self, img: &mut Image) -> bool {
        let b = self.bbox;
        img.clear(b.col1 - b.col0 + 3, b.row1 - b.row0 + 3)
    }

    /// Copies the box's grid rows from `*row` on into `img` (prepared by [`Self::crop_start`]),
    /// a row (its width in units) at a time while `budget` lasts; `*row` is left at the next row.
    /// True once the last row is done.
    pub fn crop_rows(&self, img: &mut Image, row: &mut usize, budget: &mut Budget) -> bool {
        let b = self.bbox;
        while *row <= b.row1 {
            if budget.is_spent() {
                return false;
            }
            budget.spend((b.col1 - b.col0 + 1) as u64);
            let r = *row;
            *row += 1;
            for c in b.col0..=b.col1 {
                if self.contains(c as i32, r as i32) {
                    img.set((c - b.col0 + 1) as i32, (r - b.row0 + 1) as i32, true);
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::dilation::tests::boxed_zeroed;
    use super::*;
    use std::vec::Vec;

    fn fill(img: &mut Image, w: usize, h: usize, inside: impl Fn(i32, i32) -> bool) {
        assert!(img.clear(w, h));
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                img.set(x, y, inside(x, y));
            }
        }
    }

    fn ends(img: &Image) -> Vec<(i32, i32)> {
        let mut v = Vec::new();
        endpoints(img, |x, y| v.push((x, y)));
        v
    }

    #[test]
    fn rectangle_skeleton_ends_at_its_corners() {
        let mut img = boxed_zeroed::<Image>();
        // A 120 x 60 rectangle at (5..125, 5..65).
        fill(&mut img, 130, 70, |x, y| {
            (5..125).contains(&x) && (5..65).contains(&y)
        });
        skeletonise(&mut img);
        let e = ends(&img);
        assert_eq!(e.len(), 4, "{e:?}");
        for corner in [(5, 5), (124, 5), (5, 64), (124, 64)] {
            assert!(
                e.iter()
                    .any(|&(x, y)| (x - corner.0).abs() <= 2 && (y - corner.1).abs() <= 2),
                "no end near {corner:?}: {e:?}"
            );
        }
        // One pixel thin: no 2x2 block of object pixels survives.
        for y in 0..69 {
            for x in 0..129 {
                let block = img.get(x, y)
                    && img.get(x + 1, y)
                    && img.get(x, y + 1)
                    && img.get(x + 1, y + 1);
                assert!(!block, "thick at ({x},{y})");
            }
        }
        // Still connected through the middle: the centre line is kept.
        assert!((40..90).all(|x| img.get(x, 34) || img.get(x, 35)));
    }

    #[test]
    fn disc_skeleton_has_no_ends_near_its_boundary() {
        let mut img = boxed_zeroed::<Image>();
        let (cx, cy, r) = (60i32, 60i32, 50i32);
        fill(&mut img, 121, 121, |x, y| {
            (x - cx).pow(2) + (y - cy).pow(2) <= r * r
        });
        skeletonise(&mut img);
        assert!(img.count() > 0 && img.count() < 400);
        for (x, y) in ends(&img) {
            let d = (((x - cx).pow(2) + (y - cy).pow(2)) as f32).sqrt();
            // Thinning spurs stop well inside: nothing within 3 cells of the rim.
            assert!(d < (r - 3) as f32, "end at ({x},{y}) d={d}");
        }
    }

    /// The plain definition: every element over every pixel, rounds until nothing changes.
    fn reference_thinning(img: &mut Image) {
        let (w, h) = (img.w as i32, img.h as i32);
        loop {
            let mut changed = false;
            for turn in 0..4u32 {
                for (ones, zeros) in [EDGE, CORNER] {
                    let (ones, zeros) = (ones.rotate_left(2 * turn), zeros.rotate_left(2 * turn));
                    let mut del = Vec::new();
                    for y in 0..h {
                        for x in 0..w {
                            let c = img.neighbours(x, y);
                            if img.get(x, y) && c & ones == ones && c & zeros == 0 {
                                del.push((x, y));
                            }
                        }
                    }
                    changed |= !del.is_empty();
                    for (x, y) in del {
                        img.set(x, y, false);
                    }
                }
            }
            if !changed {
                return;
            }
        }
    }

    #[test]
    fn tiled_thinning_equals_the_plain_definition() {
        let mut a = boxed_zeroed::<Image>();
        let mut b = boxed_zeroed::<Image>();
        let mut seed: u32 = 7;
        for _ in 0..6 {
            // Unions of random squares, as dilated scan points look, some crossing tile edges.
            let mut squares = Vec::new();
            for _ in 0..12 {
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                let x = (seed >> 8) % 150;
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                let y = (seed >> 8) % 90;
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                let r = 3 + (seed >> 8) % 20;
                squares.push((x as i32 + 10, y as i32 + 10, r as i32));
            }
            let inside = |x: i32, y: i32| {
                squares
                    .iter()
                    .any(|&(cx, cy, r)| (x - cx).abs() <= r && (y - cy).abs() <= r)
            };
            fill(&mut a, 180, 120, inside);
            fill(&mut b, 180, 120, inside);
            skeletonise(&mut a);
            reference_thinning(&mut b);
            for y in 0..120 {
                for x in 0..180 {
                    assert_eq!(a.get(x, y), b.get(x, y), "({x},{y})");
                }
            }
        }
    }

    #[test]
    fn endpoints_of_a_line_and_a_cross() {
        let mut img = boxed_zeroed::<Image>();
        fill(&mut img, 20, 20, |x, y| y == 10 && (3..17).contains(&x));
        assert_eq!(ends(&img), [(3, 10), (16, 10)]);
        fill(&mut img, 20, 20, |x, y| {
            (y == 10 && (3..17).contains(&x)) || (x == 10 && (3..17).contains(&y))
        });
        assert_eq!(ends(&img).len(), 4);
    }

    #[test]
    fn component_labelling_is_eight_connected_and_survives_stack_overflow() {
        use super::super::dilation::tests::{empty_grid, hit};
        use crate::geometry::Point2;
        let mut grid = empty_grid();
        // A long diagonal staircase of hits dilated by 1 cm: one component only through corners.
        for i in 0..300 {
            hit(
                &mut grid,
                Point2::new(-1.5 + i as f32 * 0.01, -1.5 + i as f32 * 0.01),
            );
        }
        // A separate blob.
        hit(&mut grid, Point2::new(3.0, -3.0));
        let mut dil = boxed_zeroed::<Dilation>();
        dil.update(&grid, 0.3);
        let mut comp = boxed_zeroed::<Component>();
        let seed = grid.cell_at(Point2::new(-1.5, -1.5)).unwrap();
        let b = comp
            .label(&dil, (seed.col as i32, seed.row as i32))
            .unwrap();
        let far = grid.cell_at(Point2::new(1.49, 1.49)).unwrap();
        assert!(comp.contains(far.col as i32, far.row as i32));
        let blob = grid.cell_at(Point2::new(3.0, -3.0)).unwrap();
        assert!(!comp.contains(blob.col as i32, blob.row as i32));
        assert_eq!(b.col1 - b.col0, 299 + 60);
        // Every dilated cell in the box along the staircase is labelled (the band holds ~20 000
        // cells, so the depth-first fill may run out of stack and fall back to its rescans).
        let mut missed = 0;
        for r in b.row0..=b.row1 {
            for c in b.col0..=b.col1 {
                if dil.is_dilated(c as i32, r as i32) != comp.contains(c as i32, r as i32) {
                    missed += 1;
                }
            }
        }
        assert_eq!(missed, 0);
    }

    #[test]
    fn sliced_thinning_labelling_and_ends_equal_the_unsliced_ones() {
        use super::super::dilation::tests::{empty_grid, hit};
        use crate::geometry::Point2;
        let mut grid = empty_grid();
        let mut seed: u32 = 3;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 8) & 0xFFFF
        };
        // A ragged blob of scan points: one component once dilated by 0.2 m.
        for _ in 0..400 {
            let p = Point2::new(
                -1.0 + (rnd() % 200) as f32 * 0.01,
                -0.5 + (rnd() % 100) as f32 * 0.01,
            );
            hit(&mut grid, p);
        }
        let mut dil = boxed_zeroed::<Dilation>();
        dil.update(&grid, 0.2);
        let seed_cell = grid.cell_at(Point2::new(0.0, 0.0)).unwrap();
        let seed_cell = (seed_cell.col as i32, seed_cell.row as i32);
        let mut whole = boxed_zeroed::<Component>();
        let b = whole.label(&dil, seed_cell).expect("dilated");
        let mut img_whole = boxed_zeroed::<Image>();
        assert!(whole.crop_into(&mut img_whole));
        let passes = skeletonise(&mut img_whole);
        let mut ends_whole = Vec::new();
        endpoints(&img_whole, |x, y| ends_whole.push((x, y)));
        assert!(passes > 8 && !ends_whole.is_empty());

        for units in [0u64, 1, 500, 7_000] {
            let mut c = boxed_zeroed::<Component>();
            assert!(c.label_start(&dil, seed_cell));
            let mut calls = 0;
            let bs = loop {
                calls += 1;
                if let Some(bs) = c.label_run(&dil, &mut Budget::new(units)) {
                    break bs;
                }
            };
            assert_eq!(bs, b);
            let mut img = boxed_zeroed::<Image>();
            assert!(c.crop_start(&mut img));
            let mut row = bs.row0;
            while !c.crop_rows(&mut img, &mut row, &mut Budget::new(units)) {
                calls += 1;
            }
            let mut t = boxed_zeroed::<Thinning>();
            t.start(&img);
            let n = loop {
                calls += 1;
                if let Some(n) = t.run(&mut img, &mut Budget::new(units)) {
                    break n;
                }
            };
            assert_eq!(n, passes);
            let mut ends = Vec::new();
            let mut x = 0;
            while !endpoints_from(&img, &mut x, &mut Budget::new(units), |x, y| {
                ends.push((x, y))
            }) {
                calls += 1;
            }
            assert_eq!(ends, ends_whole, "{units}");
            assert_eq!(
                (img.width(), img.height()),
                (img_whole.width(), img_whole.height())
            );
            for y in 0..img.height() as i32 {
                for x in 0..img.width() as i32 {
                    assert_eq!(img.get(x, y), img_whole.get(x, y), "({x},{y}) at {units}");
                }
            }
            assert!(calls > 10, "{units}: {calls} calls");
        }
    }
}
