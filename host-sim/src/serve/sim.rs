//! The simulated side of a session: the true robot, moved by the emulated wheels in fixed
//! [`CYCLE_US`] steps, and what the URG and GP9 measure of it.

use super::spec::ServeSpec;
use crate::devices::gp9::Gp9Reading;
use crate::devices::urg::{UrgEmulator, DEVICE_STEPS};
use crate::ethercat::YoubotSegment;
use crate::noise::Noise;
use crate::physics::{gp9_reading, measure_scan, ned_yaw, sensor_pose, Step, TrueRobot};
use crate::rig::CYCLE_US;
use crate::world::World;
use std::sync::{Arc, Mutex, MutexGuard};

/// The state the device loop owns.
pub(super) struct Sim<'w> {
    pub(super) world: &'w World,
    pub(super) segment: Arc<Mutex<YoubotSegment>>,
    pub(super) noise: Noise,
    pub(super) robot: TrueRobot,
    pub(super) gps_error: (f64, f64),
    pub(super) collided: bool,
    pub(super) scans: u64,
}

pub(super) fn lock(segment: &Mutex<YoubotSegment>) -> MutexGuard<'_, YoubotSegment> {
    // A panicking socket thread leaves the segment as it was between two calls: still usable.
    segment.lock().unwrap_or_else(|p| p.into_inner())
}

impl<'w> Sim<'w> {
    /// The true robot at `spec.start` in `world`, driven by the wheels of `segment`.
    pub(super) fn new(
        world: &'w World,
        segment: Arc<Mutex<YoubotSegment>>,
        spec: &ServeSpec,
    ) -> Self {
        let mut sim = Sim {
            world,
            segment,
            noise: Noise::new(spec.noise, spec.seed),
            robot: TrueRobot::new(spec.start),
            gps_error: (0.0, 0.0),
            collided: false,
            scans: 0,
        };
        sim.robot.sample_clearance(world);
        sim
    }

    /// One physics step of `CYCLE_US` (the runner's step, minus the firmware).
    pub(super) fn step(&mut self) {
        let dt = CYCLE_US as f64 * 1e-6;
        let (vx, vy, w) = {
            let mut segment = lock(&self.segment);
            let base = segment.base_mut();
            base.advance(dt);
            base.body_velocity()
        };
        self.gps_error = self.noise.gps_error(dt);
        if self.collided {
            return;
        }
        if let Step::Contact { .. } = self.robot.step(self.world, (vx, vy, w), dt) {
            // The robot stays where it touched; the outcome is final.
            self.collided = true;
        }
    }

    /// Lets `urg` advance to `now_us` (µs since the start), measuring the scans it takes from
    /// the true pose, and appends its output to `out`.
    pub(super) fn poll_urg(&mut self, urg: &mut UrgEmulator, now_us: u64, out: &mut Vec<u8>) {
        let sensor = sensor_pose(self.robot.pose);
        let (world, noise, scans) = (self.world, &mut self.noise, &mut self.scans);
        urg.poll(now_us, &mut |r: &mut [u16; DEVICE_STEPS]| {
            measure_scan(world, sensor, noise, r);
            *scans += 1;
        });
        urg.drain_output(out);
    }

    /// What the GP9 measures now: the true pose with GPS and heading noise.
    pub(super) fn gp9_reading(&mut self) -> Gp9Reading {
        let (vx, vy, _) = lock(&self.segment).base().body_velocity();
        let (vx, vy) = if self.collided { (0.0, 0.0) } else { (vx, vy) };
        let pose = self.robot.pose;
        let (en, ee) = self.gps_error;
        let yaw = ned_yaw(pose.theta, self.noise.heading_error());
        gp9_reading(pose, (vx, vy), (pose.y + en, pose.x + ee), yaw, true)
    }

    /// Speed of the true robot, m/s (0 once it touched an obstacle).
    pub(super) fn speed(&self) -> f64 {
        if self.collided {
            return 0.0;
        }
        let (vx, vy, _) = lock(&self.segment).base().body_velocity();
        (vx * vx + vy * vy).sqrt()
    }
}
