//! Recordings of real simulated missions for the benches: the robot's pose and the URG's raw
//! readings at every scan the firmware processed, so a bench can replay the exact sequence of map
//! updates a mission made without running the simulator (under valgrind, that would take hours).
//!
//! A mission is run by [`rota_host_sim::runner::run_mission`] (noise-free, seed 1); its driven
//! path is then cut into as many equally spaced poses as the firmware processed scans, each facing
//! along the path (the omni base drives its segments along its long axis), and the world is
//! ray-cast from each pose's scanner exactly as the emulated URG does. The runner keeps no
//! per-scan log of its own, so this is the closest public record of what the firmware saw.
#![allow(dead_code)]

use rota_firmware::drivers::urg::{Scan, STEPS};
use rota_firmware::geometry::{Point2, Pose2, URG_MOUNT};
use rota_firmware::map::GridGeometry;
use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::rig::grid_geometry_for;
use rota_host_sim::runner::{run_mission, MissionSpec};
use rota_host_sim::world::{Pose, World, WorldOptions};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The URG's range limit (PP DMAX), metres.
const URG_MAX_RANGE_M: f64 = 5.6;
/// First step of a firmware scan (AMIN).
const FIRST_STEP: usize = 44;

/// One mission to record.
pub struct Case {
    /// Short name for tables and JSON.
    pub name: String,
    /// The world.
    pub world: World,
    /// Start pose.
    pub start: Pose,
    /// Goal, metres.
    pub goal: (f64, f64),
}

/// One recorded scan: where the robot stood and what the URG read (firmware order, mm).
#[derive(Clone)]
pub struct Frame {
    /// Robot pose, metres and radians.
    pub pose: Pose2,
    /// Raw readings of steps 44..=725, millimetres (0 = no return, 19 = too close).
    pub ranges_mm: [u16; STEPS],
}

impl Frame {
    /// The frame as the firmware's scan type, to map it through [`Scan::rays`].
    pub fn scan(&self) -> Scan {
        Scan {
            ranges_mm: self.ranges_mm,
            ..Scan::empty()
        }
    }

    /// The scanner's pose (robot pose composed with the URG mount).
    pub fn sensor(&self) -> Pose2 {
        self.pose.compose(&URG_MOUNT)
    }
}

/// A recorded mission.
pub struct Recording {
    /// Case name.
    pub name: String,
    /// The fine grid's geometry the firmware used in this world.
    pub geometry: GridGeometry,
    /// Goal, metres.
    pub goal: Point2,
    /// Outcome of the mission that was recorded.
    pub outcome: String,
    /// Every scan, in order.
    pub frames: Vec<Frame>,
}

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn load(file: &str, options: &WorldOptions) -> World {
    let path = root().join(file);
    World::load(&path, options).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn scene(name: &str, file: &str) -> Case {
    let world = load(file, &WorldOptions::default());
    Case {
        name: name.into(),
        start: world.start().expect("scene has a start"),
        goal: world.goal().expect("scene has a goal"),
        world,
    }
}

/// The first scenario of a Moving AI `.scen` file whose optimal length is 4..12 m and whose
/// start and goal leave the robot room to turn.
fn movingai(map: &str, cell: f64) -> Option<Case> {
    let file = format!("data/movingai/{map}");
    let options = WorldOptions {
        cell_size_m: Some(cell),
        bounds: None,
    };
    let world = load(&file, &options);
    let scen = std::fs::read_to_string(root().join(format!("{file}.scen"))).ok()?;
    let [x0, _, _, y1] = world.bounds();
    let to_world = |col: f64, row: f64| (x0 + (col + 0.5) * cell, y1 - (row + 0.5) * cell);
    for line in scen.lines().skip(1) {
        let f: Vec<f64> = line
            .split('\t')
            .map(|s| s.trim().parse().unwrap_or(f64::NAN))
            .collect();
        if f.len() < 9 || !(4.0..=12.0).contains(&(f[8] * cell)) {
            continue;
        }
        let (s, g) = (to_world(f[4], f[5]), to_world(f[6], f[7]));
        if world.roomy_at(s, 0.15) && world.roomy_at(g, 0.15) {
            let theta = (g.1 - s.1).atan2(g.0 - s.0);
            return Some(Case {
                name: format!("{map}@{cell}m"),
                start: Pose {
                    x: s.0,
                    y: s.1,
                    theta,
                },
                goal: g,
                world,
            });
        }
    }
    None
}

/// The missions the replanning comparison runs: both thesis worlds, a generated world, a BARN
/// world and a Moving AI map.
pub fn cases() -> Vec<Case> {
    let mut cases = vec![
        scene("thesis-simple", "worlds/thesis-simple.toml"),
        scene("thesis-complex", "worlds/thesis-complex.toml"),
        scene("generated maze-1", "worlds/generated/maze-1.toml"),
    ];
    let barn = load(
        "data/barn/world_0_cylinders.csv",
        &WorldOptions {
            cell_size_m: None,
            bounds: Some([-4.5, 0.0, 0.0, 14.0]),
        },
    );
    cases.push(Case {
        name: "barn world_0".into(),
        world: barn,
        start: Pose {
            x: -2.0,
            y: 3.0,
            theta: PI / 2.0,
        },
        goal: (-2.0, 13.0),
    });
    cases.extend(movingai("64room_000.map", 0.05));
    cases
}

/// Runs `case` as a real mission and records its scans (see the module docs).
pub fn record(case: &Case) -> Recording {
    let spec = MissionSpec {
        start: case.start,
        goal: case.goal,
        planner: PlannerKind::Clearway,
        noise: NoiseModel::None,
        seed: 1,
        max_sim_time_s: 600.0,
        goal_as_latlon: false,
        progress: false,
        faults: Vec::new(),
        base: Default::default(),
    };
    let result = run_mission(&case.world, &spec, None);
    let poses = resample(
        &result.trajectory,
        case.start.theta,
        result.cycles.max(1) as usize,
    );
    let frames = poses
        .into_iter()
        .map(|pose| Frame {
            pose,
            ranges_mm: ray_cast(&case.world, pose),
        })
        .collect();
    Recording {
        name: case.name.clone(),
        geometry: grid_geometry_for(&case.world, NoiseModel::None),
        goal: Point2::new(case.goal.0 as f32, case.goal.1 as f32),
        outcome: result.outcome.name().into(),
        frames,
    }
}

/// `n` poses equally spaced along the polyline `path`, each facing along it (the first faces
/// `theta0` until the path turns away from it).
fn resample(path: &[(f64, f64)], theta0: f64, n: usize) -> Vec<Pose2> {
    let mut cumulative = vec![0.0f64];
    for w in path.windows(2) {
        let d = ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt();
        cumulative.push(cumulative.last().copied().unwrap_or(0.0) + d);
    }
    let total = cumulative.last().copied().unwrap_or(0.0);
    let mut out = Vec::with_capacity(n);
    let mut seg = 0usize;
    let mut theta = theta0;
    for k in 0..n {
        let s = if n > 1 {
            total * k as f64 / (n - 1) as f64
        } else {
            0.0
        };
        while seg + 2 < cumulative.len() && cumulative[seg + 1] < s {
            seg += 1;
        }
        let (a, b) = match (path.get(seg), path.get(seg + 1)) {
            (Some(&a), Some(&b)) => (a, b),
            (Some(&a), None) => (a, a),
            _ => ((0.0, 0.0), (0.0, 0.0)),
        };
        let len = cumulative.get(seg + 1).copied().unwrap_or(total) - cumulative[seg];
        let t = if len > 0.0 {
            ((s - cumulative[seg]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        if len > 0.0 {
            theta = (b.1 - a.1).atan2(b.0 - a.0);
        }
        out.push(Pose2::new(
            (a.0 + (b.0 - a.0) * t) as f32,
            (a.1 + (b.1 - a.1) * t) as f32,
            theta as f32,
        ));
    }
    out
}

/// The URG's readings from the scanner of a robot at `pose`, as the emulated URG (noise-free)
/// produces them, in firmware order (steps 44..=725).
pub fn ray_cast(world: &World, pose: Pose2) -> [u16; STEPS] {
    let sensor = pose.compose(&URG_MOUNT);
    let mut out = [0u16; STEPS];
    for (i, v) in out.iter_mut().enumerate() {
        let step = FIRST_STEP + i;
        let bearing = (step as f64 - 384.0) * 2.0 * PI / 1024.0;
        let hit = world.raycast(
            (f64::from(sensor.position.x), f64::from(sensor.position.y)),
            f64::from(sensor.theta) + bearing,
            URG_MAX_RANGE_M,
        );
        *v = match hit {
            Some(r) => {
                let mm = (r * 1000.0).round();
                if mm > 5600.0 {
                    0
                } else if mm < 20.0 {
                    19
                } else {
                    mm as u16
                }
            }
            None => 0,
        };
    }
    out
}

/// Writes recordings in a small binary format (little-endian; see [`read`]).
pub fn write(path: &Path, recordings: &[Recording]) -> std::io::Result<()> {
    let mut b = Vec::new();
    b.extend_from_slice(b"ROTAREC1");
    b.extend_from_slice(&(recordings.len() as u32).to_le_bytes());
    for r in recordings {
        for s in [&r.name, &r.outcome] {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        for f in [
            r.geometry.centre.x,
            r.geometry.centre.y,
            r.geometry.resolution_m,
            r.goal.x,
            r.goal.y,
        ] {
            b.extend_from_slice(&f.to_le_bytes());
        }
        b.extend_from_slice(&(r.frames.len() as u32).to_le_bytes());
        for fr in &r.frames {
            for f in [fr.pose.position.x, fr.pose.position.y, fr.pose.theta] {
                b.extend_from_slice(&f.to_le_bytes());
            }
            for v in fr.ranges_mm {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, b)
}

/// Reads what [`write`] wrote; `None` if the bytes are not such a file.
pub fn read(bytes: &[u8]) -> Option<Vec<Recording>> {
    let mut cur = Cursor { bytes, at: 0 };
    if cur.take::<8>()? != *b"ROTAREC1" {
        return None;
    }
    let n = cur.u32()?;
    let mut out = Vec::new();
    for _ in 0..n {
        let name = cur.string()?;
        let outcome = cur.string()?;
        let (cx, cy, res, gx, gy) = (cur.f32()?, cur.f32()?, cur.f32()?, cur.f32()?, cur.f32()?);
        let frames_n = cur.u32()? as usize;
        let mut frames = Vec::with_capacity(frames_n);
        for _ in 0..frames_n {
            let pose = Pose2::new(cur.f32()?, cur.f32()?, cur.f32()?);
            let mut ranges_mm = [0u16; STEPS];
            for v in ranges_mm.iter_mut() {
                *v = cur.u16()?;
            }
            frames.push(Frame { pose, ranges_mm });
        }
        out.push(Recording {
            name,
            geometry: GridGeometry {
                centre: Point2::new(cx, cy),
                resolution_m: res,
            },
            goal: Point2::new(gx, gy),
            outcome,
            frames,
        });
    }
    Some(out)
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let s = self.bytes.get(self.at..self.at + N)?;
        self.at += N;
        s.try_into().ok()
    }
    fn u16(&mut self) -> Option<u16> {
        self.take::<2>().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take::<4>().map(u32::from_le_bytes)
    }
    fn f32(&mut self) -> Option<f32> {
        self.take::<4>().map(f32::from_le_bytes)
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        let s = self.bytes.get(self.at..self.at + n)?;
        self.at += n;
        String::from_utf8(s.to_vec()).ok()
    }
}
