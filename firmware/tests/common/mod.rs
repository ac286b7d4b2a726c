//! Test helpers: a tiny analytic world of axis-aligned boxes, synthetic URG-like scans, and a
//! big-stack runner for the megabyte-sized maps.
#![allow(dead_code)]

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{ErrorKind, ErrorType, Read, Write};
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2, URG_MOUNT};
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use std::collections::VecDeque;

/// An axis-aligned box: min and max corners, metres.
#[derive(Clone, Copy, Debug)]
pub struct Aabb {
    pub min: Point2,
    pub max: Point2,
}

impl Aabb {
    pub fn new(x0: f32, y0: f32, x1: f32, y1: f32) -> Self {
        Self {
            min: Point2::new(x0.min(x1), y0.min(y1)),
            max: Point2::new(x0.max(x1), y0.max(y1)),
        }
    }
}

/// Distance along the ray from `o` in direction `angle` to the first box, if any within `max`.
pub fn raycast(boxes: &[Aabb], o: Point2, angle: f32, max: f32) -> Option<f32> {
    let d = Point2::new(angle.cos(), angle.sin());
    let mut best: Option<f32> = None;
    for b in boxes {
        let (mut t0, mut t1) = (0.0f32, max);
        let mut hit = true;
        for (oc, dc, lo, hi) in [(o.x, d.x, b.min.x, b.max.x), (o.y, d.y, b.min.y, b.max.y)] {
            if dc.abs() < 1e-9 {
                if oc < lo || oc > hi {
                    hit = false;
                }
            } else {
                let (a, c) = ((lo - oc) / dc, (hi - oc) / dc);
                t0 = t0.max(a.min(c));
                t1 = t1.min(a.max(c));
            }
        }
        if hit && t0 <= t1 && t0 > 0.0 {
            best = Some(best.map_or(t0, |b: f32| b.min(t0)));
        }
    }
    best
}

/// A 682-ray URG-04LX scan from a robot at `pose`, in the scanner frame.
pub fn scan(boxes: &[Aabb], pose: &Pose2) -> Vec<ScanRay> {
    let sensor = pose.compose(&URG_MOUNT);
    (44..=725)
        .map(|step| {
            let bearing = (step as f32 - 384.0) * 2.0 * core::f32::consts::PI / 1024.0;
            let r = raycast(boxes, sensor.position, sensor.theta + bearing, 5.6);
            ScanRay {
                beam: (step - 44) as u16,
                bearing_rad: bearing,
                range_m: r,
            }
        })
        .collect()
}

/// Integrates a scan from `pose` into `grid` and brings `clearance` up to date.
pub fn observe(
    grid: &mut OccupancyGrid,
    clearance: &mut ClearanceGrid,
    boxes: &[Aabb],
    pose: &Pose2,
) {
    let rays = scan(boxes, pose);
    grid.integrate_scan(
        &pose.compose(&URG_MOUNT),
        rota_firmware::geometry::consecutive_beams(rays.into_iter()),
        4.0,
    );
    clearance.apply_changes(grid);
    grid.clear_changes();
}

/// Fresh maps with the thesis's geometry.
pub fn maps() -> (Box<OccupancyGrid>, Box<ClearanceGrid>) {
    maps_with(0.01)
}

/// Empty maps centred on the origin with `resolution_m` fine cells (rota-sim uses 2.3 cm ones
/// under datasheet GPS noise).
#[allow(dead_code)]
pub fn maps_with(resolution_m: f32) -> (Box<OccupancyGrid>, Box<ClearanceGrid>) {
    // Built by value before boxing (13 MB): on a thread with room for it, whoever calls.
    big_stack(move || {
        let grid = Box::new(OccupancyGrid::new(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m,
        }));
        let mut clearance = Box::new(ClearanceGrid::new());
        clearance.reset(&grid);
        (grid, clearance)
    })
}

/// Runs `f` on a thread with a 256 MB stack (the maps are built by value before boxing).
pub fn big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap()
}

/// A serial port that hands out queued bytes and swallows what is written (empty: a device
/// that never says anything).
#[derive(Default)]
pub struct Port(pub VecDeque<u8>);

impl ErrorType for Port {
    type Error = ErrorKind;
}

impl Read<u8> for Port {
    fn read(&mut self) -> nb::Result<u8, ErrorKind> {
        self.0.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

impl Write<u8> for Port {
    fn write(&mut self, _: u8) -> nb::Result<(), ErrorKind> {
        Ok(())
    }
    fn flush(&mut self) -> nb::Result<(), ErrorKind> {
        Ok(())
    }
}
