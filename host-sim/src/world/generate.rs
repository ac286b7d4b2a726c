//! Seeded world generator behind `rota-sim generate`: `.toml` scenes in the schema of
//! `worlds/README.md`, 10 x 10 m (bounds −5..5 on both axes).
//!
//! Kinds ([`Kind`]): `scatter` (random boxes and cylinders), `forest` (a dense BARN-like field of
//! thin cylinders, r 0.05–0.15 m, with a passable lane carved through it), `maze` (8 x 8 cells of
//! 1.25 m, 0.05 m walls, a depth-first maze), `longwall` (one long wall with a gap or an end to go
//! round), `corridor` (a serpentine of 1.0–1.5 m corridors), `office` (rooms with 0.75–0.95 m
//! doors), `trap` (U-shaped traps open toward the start), `empty` (almost empty). With
//! `walled_in` the goal is enclosed by a closed square wall ring, so no route exists.
//!
//! Every world is checked after drawing, by loading the rendered text as the simulator does: the
//! start footprint (0.58 x 0.38 m) has at least [`START_CLEARANCE_M`] of clearance, the goal has
//! at least [`GOAL_CLEARANCE_M`], the goal lies at least [`MIN_START_GOAL_M`] from the start, and
//! the world is solvable for the footprint plus a 2 cm margin
//! ([`footprint_route_exists`](super::shortest::footprint_route_exists)) and for the inscribed
//! circle ([`shortest_path_m`](super::shortest::shortest_path_m)) — or, walled in, for neither.
//! A draw that fails is replaced by the next sub-seed's; the file records the sub-seed used.
//! The same kind, seed and variant always give the same bytes.

use std::f64::consts::PI;
use std::fmt::Write as _;

use super::shortest::{footprint_route_exists, shortest_path_m};
use super::{World, WorldFormat, WorldOptions};
use crate::rng::Rng;

/// Smallest clearance (m) between the start footprint and any obstacle.
pub const START_CLEARANCE_M: f64 = 0.45;
/// Smallest clearance (m) between the goal point and any obstacle.
pub const GOAL_CLEARANCE_M: f64 = 0.3;
/// Smallest start–goal distance, metres.
pub const MIN_START_GOAL_M: f64 = 6.0;
/// Margin (m) the footprint gets in the solvability check.
pub const ROUTE_MARGIN_M: f64 = 0.02;
/// Draws tried before giving up.
const MAX_DRAWS: u64 = 400;
/// Half the world's side, metres.
const HALF: f64 = 5.0;

/// What kind of world to draw (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Random boxes and cylinders.
    Scatter,
    /// Dense thin cylinders with a carved lane.
    Forest,
    /// An 8 x 8 cell maze.
    Maze,
    /// One long wall.
    Longwall,
    /// Serpentine corridors.
    Corridor,
    /// Rooms and doors.
    Office,
    /// U-shaped traps facing the start.
    Trap,
    /// Almost empty.
    Empty,
}

impl Kind {
    /// Every kind, in a fixed order.
    pub const ALL: [Kind; 8] = [
        Kind::Scatter,
        Kind::Forest,
        Kind::Maze,
        Kind::Longwall,
        Kind::Corridor,
        Kind::Office,
        Kind::Trap,
        Kind::Empty,
    ];

    /// Parses a kind's name.
    pub fn from_name(s: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == s)
    }

    /// The kind's name (`scatter`, `forest`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Scatter => "scatter",
            Kind::Forest => "forest",
            Kind::Maze => "maze",
            Kind::Longwall => "longwall",
            Kind::Corridor => "corridor",
            Kind::Office => "office",
            Kind::Trap => "trap",
            Kind::Empty => "empty",
        }
    }
}

/// A scene under construction (metres, radians).
#[derive(Debug, Clone, Default)]
struct Draft {
    start: (f64, f64, f64),
    goal: (f64, f64),
    /// centre x, y, size x, y, rotation (rad).
    boxes: Vec<[f64; 5]>,
    /// centre x, y, radius.
    cylinders: Vec<[f64; 3]>,
    /// polyline points, thickness.
    walls: Vec<(Vec<(f64, f64)>, f64)>,
}

impl Draft {
    fn wall(&mut self, a: (f64, f64), b: (f64, f64), t: f64) {
        self.walls.push((vec![a, b], t));
    }

    /// Drops boxes and cylinders whose bounding circle comes within `r` of `p`.
    fn clear_around(&mut self, p: (f64, f64), r: f64) {
        let far = |x: f64, y: f64, rad: f64| (x - p.0).hypot(y - p.1) > r + rad;
        self.cylinders.retain(|c| far(c[0], c[1], c[2]));
        self.boxes
            .retain(|b| far(b[0], b[1], 0.5 * b[2].hypot(b[3])));
    }

    fn render(&self, header: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# {header}");
        let _ = writeln!(s, "bounds = [-5.0, -5.0, 5.0, 5.0]");
        let _ = writeln!(
            s,
            "start = [{:.3}, {:.3}, {:.4}]",
            self.start.0, self.start.1, self.start.2
        );
        let _ = writeln!(s, "goal = [{:.3}, {:.3}]", self.goal.0, self.goal.1);
        for b in &self.boxes {
            let _ = write!(
                s,
                "\n[[box]]\ncentre = [{:.3}, {:.3}]\nsize = [{:.3}, {:.3}]\nrotation_deg = {:.1}\n",
                b[0],
                b[1],
                b[2],
                b[3],
                b[4].to_degrees()
            );
        }
        for c in &self.cylinders {
            let _ = write!(
                s,
                "\n[[cylinder]]\ncentre = [{:.3}, {:.3}]\nradius = {:.3}\n",
                c[0], c[1], c[2]
            );
        }
        for (pts, t) in &self.walls {
            let p: Vec<String> = pts
                .iter()
                .map(|(x, y)| format!("[{x:.3}, {y:.3}]"))
                .collect();
            let _ = write!(
                s,
                "\n[[wall]]\npoints = [{}]\nthickness = {t:.3}\n",
                p.join(", ")
            );
        }
        s
    }
}

/// Why no world came out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GenerateError(pub String);

impl std::fmt::Display for GenerateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GenerateError {}

/// A generated world: its `.toml` text and the sub-seed of the draw that passed the checks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Generated {
    /// The scene, in the `worlds/README.md` schema.
    pub text: String,
    /// Which draw (0, 1, ...) passed.
    pub draw: u64,
}

fn sub_seed(kind: Kind, seed: u64, walled_in: bool, draw: u64) -> u64 {
    let k = Kind::ALL.iter().position(|&x| x == kind).unwrap_or(0) as u64;
    let mut r = Rng::new(seed ^ (k << 56) ^ (u64::from(walled_in) << 55));
    let base = r.next_u64();
    Rng::new(base.wrapping_add(draw.wrapping_mul(0xA076_1D64_78BD_642F))).next_u64()
}

/// Draws a world of `kind` from `seed` (module docs); `walled_in` closes a ring round the goal.
pub fn generate(kind: Kind, seed: u64, walled_in: bool) -> Result<Generated, GenerateError> {
    for draw in 0..MAX_DRAWS {
        let mut rng = Rng::new(sub_seed(kind, seed, walled_in, draw));
        let mut d = draw_kind(kind, &mut rng);
        if walled_in {
            ring(&mut d, kind);
        }
        let header = format!(
            "generated by `rota-sim generate --kind {} --seed {seed}{}` (draw {draw})",
            kind.name(),
            if walled_in { " --walled-in" } else { "" }
        );
        let text = d.render(&header);
        if accept(&text, walled_in) {
            return Ok(Generated { text, draw });
        }
    }
    Err(GenerateError(format!(
        "no acceptable {} world in {MAX_DRAWS} draws from seed {seed}",
        kind.name()
    )))
}

/// The checks of the module docs on the rendered text.
fn accept(text: &str, walled_in: bool) -> bool {
    let Ok(w) = World::parse(text, WorldFormat::Scene, &WorldOptions::default()) else {
        return false;
    };
    let (Some(s), Some(g)) = (w.start(), w.goal()) else {
        return false;
    };
    if (s.x - g.0).hypot(s.y - g.1) < MIN_START_GOAL_M
        || w.footprint_clearance(s, 0.29, 0.19) < START_CLEARANCE_M
        || w.point_clearance(g.0, g.1, GOAL_CLEARANCE_M) < GOAL_CLEARANCE_M
    {
        return false;
    }
    let circle = shortest_path_m(&w, (s.x, s.y), g).is_some();
    if walled_in {
        return !circle && !footprint_route_exists(&w, s, g, 0.0);
    }
    circle && footprint_route_exists(&w, s, g, ROUTE_MARGIN_M)
}

fn uniform(r: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.uniform()
}

fn below(r: &mut Rng, n: usize) -> usize {
    ((r.uniform() * n as f64) as usize).min(n.saturating_sub(1))
}

/// Start in the south, goal in the north, the start facing the goal.
fn south_north(d: &mut Draft, r: &mut Rng, sy: f64, gy: f64) {
    let sx = uniform(r, -3.0, 3.0);
    let gx = uniform(r, -3.5, 3.5);
    d.start = (sx, sy, (gy - sy).atan2(gx - sx));
    d.goal = (gx, gy);
}

fn draw_kind(kind: Kind, r: &mut Rng) -> Draft {
    let mut d = Draft::default();
    match kind {
        Kind::Empty => {
            south_north(&mut d, r, -4.0, 4.0);
            for _ in 0..below(r, 4) {
                scatter_one(&mut d, r, 0.4);
            }
            clear_ends(&mut d);
        }
        Kind::Scatter => {
            south_north(&mut d, r, -4.0, 4.0);
            for _ in 0..12 + below(r, 10) {
                scatter_one(&mut d, r, 1.2);
            }
            clear_ends(&mut d);
        }
        Kind::Forest => forest(&mut d, r),
        Kind::Maze => maze(&mut d, r),
        Kind::Longwall => longwall(&mut d, r),
        Kind::Corridor => corridor(&mut d, r),
        Kind::Office => office(&mut d, r),
        Kind::Trap => trap(&mut d, r),
    }
    d
}

/// Room the start footprint and the goal keep free of boxes and cylinders.
fn clear_ends(d: &mut Draft) {
    let (s, g) = ((d.start.0, d.start.1), d.goal);
    d.clear_around(s, 0.35 + START_CLEARANCE_M + 0.05);
    d.clear_around(g, GOAL_CLEARANCE_M + 0.25);
}

/// One random box (sides 0.2..`max`) or cylinder (r 0.1..`max`/3) in the middle band.
fn scatter_one(d: &mut Draft, r: &mut Rng, max: f64) {
    let x = uniform(r, -4.5, 4.5);
    let y = uniform(r, -3.2, 3.4);
    if r.uniform() < 0.5 {
        let a = uniform(r, 0.2, max);
        let b = uniform(r, 0.2, max);
        d.boxes.push([x, y, a, b, uniform(r, 0.0, PI)]);
    } else {
        d.cylinders
            .push([x, y, uniform(r, 0.1, (max / 3.0).max(0.12))]);
    }
}

fn forest(d: &mut Draft, r: &mut Rng) {
    south_north(d, r, -4.2, 4.2);
    // A lane from start to goal through a few random waypoints, kept 0.5 m clear either side.
    let mut lane = vec![(d.start.0, d.start.1)];
    for k in 1..4 {
        lane.push((uniform(r, -3.5, 3.5), -4.2 + 2.1 * k as f64));
    }
    lane.push(d.goal);
    let spacing = uniform(r, 0.6, 0.8);
    let mut y = -3.4;
    let mut row = 0;
    while y < 3.5 {
        let mut x = -4.7 + if row % 2 == 1 { spacing / 2.0 } else { 0.0 };
        while x < 4.7 {
            let cx = x + uniform(r, -0.15, 0.15);
            let cy = y + uniform(r, -0.15, 0.15);
            let rad = uniform(r, 0.05, 0.15);
            let near_lane = lane
                .windows(2)
                .any(|w| segment_distance((cx, cy), w[0], w[1]) < 0.5 + rad);
            if !near_lane {
                d.cylinders.push([cx, cy, rad]);
            }
            x += spacing;
        }
        y += spacing * 0.87;
        row += 1;
    }
    clear_ends(d);
}

fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

fn maze(d: &mut Draft, r: &mut Rng) {
    const N: usize = 8;
    let cell = 2.0 * HALF / N as f64;
    let t = 0.05;
    // Walls between cells: east of (i, j) and north of (i, j); true = standing.
    let mut east = [[true; N]; N];
    let mut north = [[true; N]; N];
    let mut seen = [[false; N]; N];
    let mut stack = vec![(below(r, N), below(r, N))];
    seen[stack[0].0][stack[0].1] = true;
    while let Some(&(i, j)) = stack.last() {
        let mut next = Vec::new();
        if i > 0 && !seen[i - 1][j] {
            next.push((i - 1, j));
        }
        if i + 1 < N && !seen[i + 1][j] {
            next.push((i + 1, j));
        }
        if j > 0 && !seen[i][j - 1] {
            next.push((i, j - 1));
        }
        if j + 1 < N && !seen[i][j + 1] {
            next.push((i, j + 1));
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (a, b) = next[below(r, next.len())];
        if a != i {
            east[i.min(a)][j] = false;
        } else {
            north[i][j.min(b)] = false;
        }
        seen[a][b] = true;
        stack.push((a, b));
    }
    // The start stands on the grid vertex between cells (v-1, 0), (v, 0), (v-1, 1), (v, 1):
    // the four wall halves that meet there are taken away so the footprint has room.
    let v = 2 + below(r, N - 3);
    east[v - 1][0] = false;
    east[v - 1][1] = false;
    north[v - 1][0] = false;
    north[v][0] = false;
    let x0 = -HALF;
    let y0 = -HALF;
    for i in 0..N {
        for j in 0..N {
            let (cx, cy) = (x0 + i as f64 * cell, y0 + j as f64 * cell);
            if i + 1 < N && east[i][j] {
                d.wall((cx + cell, cy), (cx + cell, cy + cell), t);
            }
            if j + 1 < N && north[i][j] {
                d.wall((cx, cy + cell), (cx + cell, cy + cell), t);
            }
        }
    }
    let sx = x0 + v as f64 * cell;
    let sy = y0 + cell;
    let gi = below(r, N);
    let gx = x0 + (gi as f64 + 0.5) * cell;
    let gy = y0 + (N as f64 - 0.5) * cell;
    d.start = (sx, sy, PI / 2.0);
    d.goal = (gx, gy);
}

fn longwall(d: &mut Draft, r: &mut Rng) {
    south_north(d, r, -4.0, 4.0);
    let y = uniform(r, -1.5, 1.5);
    let t = uniform(r, 0.1, 0.2);
    let gap = uniform(r, 1.0, 2.5);
    match below(r, 3) {
        // Open at the east end.
        0 => d.wall((-HALF, y), (HALF - gap, y), t),
        // Open at the west end.
        1 => d.wall((-HALF + gap, y), (HALF, y), t),
        // A gap somewhere along it, away from the straight line.
        _ => {
            let c = uniform(r, -4.0 + gap / 2.0, 4.0 - gap / 2.0);
            d.wall((-HALF, y), (c - gap / 2.0, y), t);
            d.wall((c + gap / 2.0, y), (HALF, y), t);
        }
    }
    for _ in 0..below(r, 4) {
        scatter_one(d, r, 0.6);
    }
    clear_ends(d);
}

fn corridor(d: &mut Draft, r: &mut Rng) {
    // A start room at the bottom, a serpentine of corridors, a goal room at the top.
    let t = 0.1;
    let gap = 1.2;
    let mut y = -3.2;
    let top = 3.2;
    let mut east = r.uniform() < 0.5;
    let mut levels = vec![y];
    while y < top - 1.0 {
        y += uniform(r, 1.0, 1.5) + t;
        levels.push(y.min(top));
    }
    for &ly in &levels {
        if east {
            d.wall((-HALF, ly), (HALF - gap, ly), t);
        } else {
            d.wall((-HALF + gap, ly), (HALF, ly), t);
        }
        east = !east;
    }
    let last = *levels.last().unwrap_or(&top);
    let sy = -HALF + (levels[0] + HALF) / 2.0;
    let gy = last + (HALF - last) / 2.0;
    let sx = uniform(r, -3.0, 3.0);
    let gx = uniform(r, -3.5, 3.5);
    d.start = (sx, sy, PI / 2.0);
    d.goal = (gx, gy);
}

fn office(d: &mut Draft, r: &mut Rng) {
    let t = 0.1;
    let rows = 3;
    let h = 2.0 * HALF / rows as f64;
    // Rooms per row, and their x splits.
    let mut splits: Vec<Vec<f64>> = Vec::new();
    for _ in 0..rows {
        let n = 2 + below(r, 2);
        let mut xs = vec![-HALF];
        for k in 1..n {
            let base = -HALF + 2.0 * HALF * k as f64 / n as f64;
            xs.push(base + uniform(r, -0.5, 0.5));
        }
        xs.push(HALF);
        splits.push(xs);
    }
    let door = |r: &mut Rng| uniform(r, 0.75, 0.95);
    // Vertical walls between rooms of a row, each with a door (or, sometimes, none).
    for (row, xs) in splits.iter().enumerate() {
        let (ya, yb) = (-HALF + row as f64 * h, -HALF + (row + 1) as f64 * h);
        for &x in &xs[1..xs.len() - 1] {
            if r.uniform() < 0.75 {
                let w = door(r);
                let c = uniform(r, ya + 0.3 + w / 2.0, yb - 0.3 - w / 2.0);
                d.wall((x, ya), (x, c - w / 2.0), t);
                d.wall((x, c + w / 2.0), (x, yb), t);
            } else {
                d.wall((x, ya), (x, yb), t);
            }
        }
    }
    // Horizontal walls between rows: one door per room below, sometimes two.
    for (row, xs) in splits.iter().enumerate().take(rows - 1) {
        let y = -HALF + (row + 1) as f64 * h;
        let mut doors: Vec<(f64, f64)> = Vec::new();
        for k in 0..xs.len() - 1 {
            if k == 0 || r.uniform() < 0.6 {
                let w = door(r);
                let c = uniform(r, xs[k] + 0.3 + w / 2.0, xs[k + 1] - 0.3 - w / 2.0);
                doors.push((c - w / 2.0, c + w / 2.0));
            }
        }
        let mut x = -HALF;
        for (a, b) in doors {
            d.wall((x, y), (a, y), t);
            x = b;
        }
        d.wall((x, y), (HALF, y), t);
    }
    // Start in a bottom room, goal in a top room, at the rooms' middles.
    let pick = |xs: &Vec<f64>, r: &mut Rng| {
        let k = below(r, xs.len() - 1);
        0.5 * (xs[k] + xs[k + 1]) + uniform(r, -0.3, 0.3)
    };
    let sx = pick(&splits[0], r);
    let gx = pick(&splits[rows - 1], r);
    let sy = -HALF + h / 2.0;
    let gy = HALF - h / 2.0;
    d.start = (sx, sy, (gy - sy).atan2(gx - sx));
    d.goal = (gx, gy);
}

fn trap(d: &mut Draft, r: &mut Rng) {
    south_north(d, r, -4.2, 4.2);
    let t = 0.1;
    // The first trap straight ahead of the start, the others anywhere in the middle band.
    let n = 2 + below(r, 3);
    for k in 0..n {
        let w = uniform(r, 1.5, 3.0);
        let depth = uniform(r, 1.0, 2.0);
        let (cx, by) = if k == 0 {
            (d.start.0 + uniform(r, -0.3, 0.3), uniform(r, -2.8, -1.5))
        } else {
            (uniform(r, -3.5, 3.5), uniform(r, -2.0, 2.0))
        };
        // Open toward the south (the start): sides and the far (north) wall.
        d.walls.push((
            vec![
                (cx - w / 2.0, by),
                (cx - w / 2.0, by + depth),
                (cx + w / 2.0, by + depth),
                (cx + w / 2.0, by),
            ],
            t,
        ));
    }
    for _ in 0..below(r, 3) {
        scatter_one(d, r, 0.5);
    }
    clear_ends(d);
}

/// A closed square wall ring round the goal (inner half side 0.55 m; 0.45 m in a maze cell).
fn ring(d: &mut Draft, kind: Kind) {
    let h = if kind == Kind::Maze { 0.45 } else { 0.6 };
    let (gx, gy) = d.goal;
    d.walls.push((
        vec![
            (gx - h, gy - h),
            (gx + h, gy - h),
            (gx + h, gy + h),
            (gx - h, gy + h),
            (gx - h, gy - h),
        ],
        0.1,
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_text_and_kinds_parse() {
        for kind in [Kind::Empty, Kind::Longwall] {
            let a = generate(kind, 3, false).unwrap();
            let b = generate(kind, 3, false).unwrap();
            assert_eq!(a, b);
            assert_ne!(a.text, generate(kind, 4, false).unwrap().text);
        }
        for k in Kind::ALL {
            assert_eq!(Kind::from_name(k.name()), Some(k));
        }
    }

    #[test]
    fn walled_in_has_no_route_and_solvable_has_one() {
        let g = generate(Kind::Empty, 1, true).unwrap();
        let w = World::parse(&g.text, WorldFormat::Scene, &WorldOptions::default()).unwrap();
        let (s, goal) = (w.start().unwrap(), w.goal().unwrap());
        assert_eq!(shortest_path_m(&w, (s.x, s.y), goal), None);
        let g = generate(Kind::Empty, 1, false).unwrap();
        let w = World::parse(&g.text, WorldFormat::Scene, &WorldOptions::default()).unwrap();
        let s: crate::world::Pose = w.start().unwrap();
        assert!(footprint_route_exists(
            &w,
            s,
            w.goal().unwrap(),
            ROUTE_MARGIN_M
        ));
    }
}
