//! What a session produced: [`ServeResult`], summarised from the true robot at the end.

use super::limits::{GOAL_RADIUS_M, STANDING_SPEED_M_S};
use super::sim::{lock, Sim};
use super::spec::ServeSpec;
use crate::ethercat::raw::RawCounters;
use crate::world::Pose;
use std::sync::atomic::{AtomicU64, Ordering};

/// How a served session looked from the simulator at its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServeOutcome {
    /// The robot touched an obstacle (it stops moving at the contact).
    Collision,
    /// The robot stands at the world's goal.
    Reached,
    /// Neither.
    Running,
}

impl ServeOutcome {
    /// The name used in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Collision => "collision",
            Self::Reached => "reached",
            Self::Running => "running",
        }
    }
}

/// What a session produced.
#[derive(Debug, Clone)]
pub struct ServeResult {
    /// See [`ServeOutcome`].
    pub outcome: ServeOutcome,
    /// Distance the true robot centre travelled, metres.
    pub path_length_m: f64,
    /// Seconds served (simulated time = wall time).
    pub sim_time_s: f64,
    /// Scans the emulated URGs measured (all clients together).
    pub scans: u64,
    /// Contacts between the true footprint and an obstacle (0 or 1: the robot stops at the first).
    pub collisions: u32,
    /// Smallest distance between the true footprint and an obstacle, metres.
    pub min_clearance_m: f64,
    /// Distance between the true final position and the goal (0 without a goal), metres.
    pub final_error_m: f64,
    /// Final true pose.
    pub final_pose: Pose,
    /// Speed of the true robot at the end, m/s.
    pub final_speed_m_s: f64,
    /// What the EtherCAT endpoint saw, when `--base-ethercat` was served.
    pub ethercat: Option<EthercatServed>,
}

/// What the EtherCAT endpoint saw in a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EthercatServed {
    /// The interface served.
    pub iface: String,
    /// EtherCAT frames received from a master.
    pub frames: u64,
    /// Replies sent.
    pub replies: u64,
    /// Frames refused (malformed or truncated).
    pub dropped: u64,
    /// Receive or send calls the kernel failed.
    pub io_errors: u64,
    /// The responder thread got real-time priority (`SCHED_FIFO`; without it replies wait for
    /// the scheduler on a loaded host).
    pub realtime: bool,
    /// Process-data cycles that reached the wheels (over EtherCAT: the segment's count).
    pub pd_cycles: u64,
    /// TMCL requests the wheels took from their mailboxes.
    pub mailbox_requests: u64,
}

/// The result of a session that ran `sim_us` µs of physics; `raw` are the EtherCAT
/// responder's counters when `--base-ethercat` was served.
pub(super) fn summarise(
    spec: &ServeSpec,
    sim: &Sim<'_>,
    sim_us: u64,
    raw: Option<&RawCounters>,
) -> ServeResult {
    let final_error_m = spec.goal.map_or(0.0, |(gx, gy)| {
        ((sim.robot.pose.x - gx).powi(2) + (sim.robot.pose.y - gy).powi(2)).sqrt()
    });
    let final_speed_m_s = sim.speed();
    let ethercat = spec.base_ethercat.as_ref().zip(raw).map(|(iface, raw)| {
        let c = lock(&sim.segment).counters();
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        EthercatServed {
            iface: iface.clone(),
            frames: get(&raw.received),
            replies: get(&raw.replied),
            dropped: get(&raw.dropped),
            io_errors: get(&raw.io_errors),
            realtime: raw.realtime.load(Ordering::Relaxed),
            pd_cycles: c.pd_cycles,
            mailbox_requests: c.mailbox_requests,
        }
    });
    let outcome = if sim.collided {
        ServeOutcome::Collision
    } else if spec.goal.is_some()
        && final_error_m <= GOAL_RADIUS_M
        && final_speed_m_s < STANDING_SPEED_M_S
    {
        ServeOutcome::Reached
    } else {
        ServeOutcome::Running
    };
    ServeResult {
        outcome,
        path_length_m: sim.robot.path_length_m,
        sim_time_s: sim_us as f64 * 1e-6,
        scans: sim.scans,
        collisions: u32::from(sim.collided),
        min_clearance_m: sim.robot.min_clearance_m,
        final_error_m,
        final_pose: sim.robot.pose,
        final_speed_m_s,
        ethercat,
    }
}
