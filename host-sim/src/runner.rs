//! The lockstep mission runner behind `rota-sim run`.
//!
//! One process, one simulated clock. Every control cycle (10 ms of simulated time):
//! 1. the emulated URG and GP9 read what the firmware sent, advance to the current time (the URG
//!    ray-casts a scan from the scanner's true pose every 100 ms) and queue their replies;
//! 2. the firmware's [`Controller::poll`] runs once over in-memory byte links and the simulated
//!    base (its wall time is measured whenever it processed a scan);
//! 3. the simulated wheel controllers advance, and their wheel speeds move the true robot
//!    through the mecanum forward kinematics; the footprint's whole motion is checked against the
//!    world (no tunnelling between steps).
//!
//! Nothing here reads the wall clock except to time the firmware, so the same world, goal and seed
//! give the same bytes on every link.
//!
//! For debugging, `ROTA_TRACE=1` prints the true pose, phase, motion, command, the estimator's
//! error and counters, the route and the last match once per simulated second
//! (`ROTA_TRACE=MICROSECONDS`: that often), and `ROTA_DEBUG=1` the state at a collision, on stderr.

use crate::devices::base::{SimBase, SimBaseConfig};
use crate::devices::gp9::{Gp9Emulator, Gp9EmulatorConfig};
use crate::devices::urg::{UrgEmulator, UrgEmulatorConfig, DEVICE_STEPS};
use crate::ethercat::{wheel_device, YoubotSegment};
use crate::faults::{Edge, Injector, Serial};
pub use crate::faults::{FaultLink, Outage};
use crate::link::{BaseTap, ByteLink, DevicePort, HostPort, LinkTaps, TappedBase};
use crate::metrics::{gps_goal, map_quality, FrameOffset, PoseErrorTracker};
use crate::noise::Noise;
use crate::physics::{gp9_reading, measure_scan, ned_yaw, sensor_pose, Step, TrueRobot};
use crate::rig::{
    clearway_config, controller_config_for, firmware_goal, grid_geometry_for, grid_geometry_in,
    with_planner_for, FirmwareSetup, PlannerRun, CYCLE_US, DEFAULT_HOME,
};
/// The mission's description lives with the rest of the firmware's assembly in [`crate::rig`].
pub use crate::rig::{BaseBus, MissionSpec};
use crate::stack::{on_big_stack, FIRMWARE_STACK_BYTES};
use crate::world::{Pose, World};
use rota::ethercat::{EthercatError, LockstepBase};
use rota_firmware::controller::{Controller, FaultReason, Maps, Phase, Report};
use rota_firmware::drivers::base::{BaseLink, BaseState, LinkError, Wheel, STATUS_LEN, WHEELS};
use rota_firmware::drivers::gp9::GeoPoint;
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::nav::NavMode;
use rota_firmware::plan::clearway::ClearwayPlanner;
use rota_firmware::plan::{MarkerKind, Planner, PlannerKind};
use rota_firmware::time::Instant;
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::sync::atomic::Ordering;

/// The simulated base behind one of the two [`BaseBus`]es. One per mission, so the direct
/// variant's half kilobyte inline is no waste; the segment (tens of kB) is boxed.
#[allow(clippy::large_enum_variant)]
enum RigBase {
    Direct(TappedBase<SimBase>, BusFaults),
    EtherCat(Box<TappedBase<LockstepBase<YoubotSegment>>>),
}

/// Bus faults the direct link imitates (on the EtherCAT bus the emulated segment has them).
#[derive(Debug, Default, Clone, Copy)]
struct BusFaults {
    wheel_silent: bool,
    safe_op: bool,
    lose_next: bool,
}

impl RigBase {
    fn new(bus: BaseBus, sim: SimBaseConfig, tap: Option<Box<dyn BaseTap + Send>>) -> Self {
        match bus {
            BaseBus::Direct => Self::Direct(
                TappedBase::new(SimBase::new(sim), tap),
                BusFaults::default(),
            ),
            BaseBus::EtherCat => {
                let link = LockstepBase::bring_up(
                    YoubotSegment::new(sim),
                    &rota::config::EthercatSettings::default(),
                )
                .unwrap_or_else(|e| panic!("the emulated EtherCAT segment did not come up: {e}"));
                Self::EtherCat(Box::new(TappedBase::new(link, tap)))
            }
        }
    }

    fn sim(&self) -> &SimBase {
        match self {
            Self::Direct(b, _) => b,
            Self::EtherCat(b) => b.wire().base(),
        }
    }

    fn sim_mut(&mut self) -> &mut SimBase {
        match self {
            Self::Direct(b, _) => b,
            Self::EtherCat(b) => b.wire_mut().base_mut(),
        }
    }
}

impl RigBase {
    /// Applies a base fault's edge.
    fn fault_edge(&mut self, edge: Edge) {
        const OVER_CURRENT: u32 = 1;
        const TIMEOUT_LATCH: u32 = 1 << 16;
        const I2T: u32 = 1 << 17;
        let (link, on) = match edge {
            Edge::Begin(l) => (l, true),
            Edge::End(l) => (l, false),
        };
        match (link, on) {
            (FaultLink::OverCurrent, true) => {
                self.sim_mut().inject_fault(Wheel::FrontLeft, OVER_CURRENT)
            }
            (FaultLink::OverCurrent, false) => {
                self.sim_mut().clear_fault(Wheel::FrontLeft, OVER_CURRENT)
            }
            // Cleared by the firmware (SAP 29 after its cool-down; SAP 158).
            (FaultLink::I2t, true) => self.sim_mut().inject_fault(Wheel::FrontLeft, I2T),
            (FaultLink::TimeoutLatch, true) => {
                for w in Wheel::ALL {
                    self.sim_mut().inject_fault(w, TIMEOUT_LATCH);
                }
            }
            (FaultLink::WheelSilent, on) => match self {
                Self::Direct(_, f) => f.wheel_silent = on,
                Self::EtherCat(b) => b.wire_mut().set_silent(wheel_device(Wheel::BackLeft), on),
            },
            // On the bus the segment is pushed back to SAFE-OP every cycle of the window (see
            // `hold_faults`): the master's request for OP only succeeds once it is over.
            (FaultLink::SafeOp, on) => {
                if let Self::Direct(_, f) = self {
                    f.safe_op = on
                }
            }
            _ => {}
        }
    }

    /// Faults that last for their whole window on the bus: a SubDevice that keeps dropping to
    /// SAFE-OP (Rota's master asks it back to OP at once, so one drop would last one cycle).
    fn hold_faults(&mut self, safe_op: bool) {
        if let (Self::EtherCat(b), true) = (self, safe_op) {
            b.wire_mut()
                .force_safe_op(wheel_device(Wheel::FrontRight), 0x001B);
        }
    }

    /// Loses the next process-data frame.
    fn lose_frame(&mut self) {
        match self {
            Self::Direct(_, f) => f.lose_next = true,
            Self::EtherCat(b) => b.wire_mut().lose_frames(1),
        }
    }
}

/// The direct link cannot fail in transport; its other errors carry over.
fn widen(e: LinkError<core::convert::Infallible>) -> LinkError<EthercatError> {
    e.map_transport(|never| match never {})
}

impl BaseLink for RigBase {
    type Error = EthercatError;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<EthercatError>> {
        match self {
            Self::Direct(b, f) => {
                if core::mem::take(&mut f.lose_next) {
                    return Err(LinkError::Transport(EthercatError::Lost { missed: 1 }));
                }
                if f.wheel_silent {
                    // Three of four wheels answered: 9 of 12.
                    return Err(LinkError::WorkingCounter {
                        expected: 12,
                        received: 9,
                    });
                }
                if f.safe_op {
                    return Err(LinkError::NotOperational);
                }
                b.exchange(commands, statuses).map_err(widen)
            }
            Self::EtherCat(b) => b.exchange(commands, statuses),
        }
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<EthercatError>> {
        match self {
            Self::Direct(b, _) => b.mailbox(wheel, request).map_err(widen),
            Self::EtherCat(b) => b.mailbox(wheel, request),
        }
    }
}

/// A fault phase that lasts longer than this ends the mission as [`Outcome::Fault`], µs: the
/// `rota` program's default `fault_exit_s` (10 s), so the simulation gives up when the robot
/// would. (It was 5 s: a 4 s URG outage plus the driver's 1.2 s to bring the scanner back
/// ended missions the robot would have finished.)
pub const FAULT_EXIT_US: u64 = 10_000_000;

/// How a mission ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The robot stands at the goal.
    Reached,
    /// Declared impossible (see [`MissionResult::returned_to_start`]).
    Impossible,
    /// The true footprint touched an obstacle.
    Collision,
    /// Out of simulated time.
    Timeout,
    /// The firmware stayed in a fault for too long.
    Fault,
    /// The given goal is out of reach: the robot stands at the reachable point nearest to it
    /// within the goal's uncertainty (`near_goal_distance_m` says how far from the given goal).
    NearGoal,
    /// The firmware gave up after failing to get out of one spot (`Phase::Stuck`) before any
    /// verdict (wedged on the way back after one, the outcome is [`Outcome::Impossible`]).
    Stuck,
}

impl Outcome {
    /// The name used in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Reached => "reached",
            Self::Impossible => "impossible",
            Self::Collision => "collision",
            Self::Timeout => "timeout",
            Self::Fault => "fault",
            Self::NearGoal => "near_goal",
            Self::Stuck => "stuck",
        }
    }
}

/// What a mission produced.
#[derive(Debug, Clone)]
pub struct MissionResult {
    /// How it ended.
    pub outcome: Outcome,
    /// After `impossible`: true if the robot is back at its start.
    pub returned_to_start: bool,
    /// Distance the true robot centre travelled, metres.
    pub path_length_m: f64,
    /// Simulated seconds.
    pub sim_time_s: f64,
    /// Navigation cycles (scans processed by the firmware).
    pub cycles: u64,
    /// Control cycles stepped ([`CYCLE_US`] of simulated time each, one `Controller::poll`).
    pub control_cycles: u64,
    /// Contacts between the true footprint and an obstacle (0 or 1: a contact ends the run).
    pub collisions: u32,
    /// Smallest distance between the true footprint and an obstacle, metres.
    pub min_clearance_m: f64,
    /// Distance between the true final position and the goal, metres.
    pub final_error_m: f64,
    /// CPU time of each firmware poll that did the heavy work (mapped a scan or stepped the
    /// planner), microseconds: the running thread's own CPU time (`CLOCK_THREAD_CPUTIME_ID`), so
    /// other processes on a shared machine do not inflate it as they do wall time.
    pub cycle_us: Vec<u64>,
    /// True robot centre, sampled every 2 cm of travel.
    pub trajectory: Vec<(f64, f64)>,
    /// Final true pose.
    pub final_pose: Pose,
    /// Centres of the firmware's occupied map cells at the end, metres.
    pub map_occupied: Vec<(f64, f64)>,
    /// Map cell size, metres.
    pub map_cell_m: f64,
    /// Planner markers at the end (waypoints, tree nodes, dead nodes).
    pub markers: Vec<((f64, f64), MarkerKind)>,
    /// True once the planner declared the goal impossible.
    pub declared_impossible: bool,
    /// Safety-check interventions by the navigator.
    pub safety_interventions: u32,
    /// What the firmware's pose filter took and refused (scan matches, fixes, odometry steps).
    pub estimator: rota_firmware::estimate::EstimatorStats,
    /// Fastest wheel command (m/s of body translation) the firmware gave while a link outage had
    /// lasted longer than the 250 ms the firmware tolerates (plus one cycle); 0 if it stopped.
    pub max_speed_in_outage_m_s: f64,
    /// Control cycles the firmware spent in a fault phase.
    pub fault_cycles: u64,
    /// Largest position error of the firmware's estimate over the mission, start offset left
    /// out ([`crate::metrics`]), metres; `None` if there never was an estimate.
    pub pose_error_m_max: Option<f64>,
    /// 95th percentile over control cycles of that position error, metres.
    pub pose_error_m_p95: Option<f64>,
    /// Largest heading error of the estimate, start offset left out, degrees.
    pub heading_error_deg_max: Option<f64>,
    /// 95th percentile over control cycles of that heading error, degrees.
    pub heading_error_deg_p95: Option<f64>,
    /// Share (0..=1) of the occupied map cells at the end whose centre, in the true frame, lies
    /// within 3 cm of a true obstacle surface ([`crate::metrics::map_quality`]); `None` for an
    /// empty map or without an estimate.
    pub map_quality: Option<f64>,
    /// Occupied cells of the firmware's map at the end.
    pub map_occupied_cells: usize,
    /// Where the firmware was really heading: the given goal carried from the firmware's frame
    /// into the true one by the start-up frame offset ([`crate::metrics::gps_goal`]), metres,
    /// true world frame; `None` if there never was an estimate.
    pub gps_goal: Option<(f64, f64)>,
    /// When the firmware's base driver first reported `Ready` (start-up over: firmware checked,
    /// wheels commutated), simulated seconds; `None` if it never did.
    pub base_ready_s: Option<f64>,
    /// When the firmware began the mission (its start pose and first route), simulated seconds.
    pub mission_start_s: Option<f64>,
    /// Faults injected (`--faults`): bytes flipped or dropped, bursts, duplicates, lost frames,
    /// fault windows begun.
    pub faults_injected: u64,
    /// Device resets injected (`urg-reset`, `gp9-reset`).
    pub device_resets: u64,
    /// Times the firmware's drivers resynchronised with a device: URG reconnects and SCIP 1.1
    /// switches, GP9 restarts.
    pub resyncs: u64,
    /// Times the controller stopped for missing or stale data (entries into a fault phase other
    /// than a base fault).
    pub stops_for_data_loss: u64,
    /// Scans the URG measured that the firmware did not take (lost, damaged or refused).
    pub dropped_scans: u64,
    /// Damaged packets the firmware's drivers dropped: URG checksum, framing and length errors,
    /// GP9 checksum and header errors.
    pub bad_packets: u64,
}

/// Runs one mission in `world` (see the module docs).
///
/// Builds the megabyte-sized maps and planner on a thread with a large stack, so it may be called
/// from any thread.
pub fn run_mission(world: &World, spec: &MissionSpec, taps: Option<LinkTaps>) -> MissionResult {
    run_mission_observed(world, spec, taps, None)
}

/// What a [`MissionObserver`] is shown of a mission (a firmware map of `W` x `H` cells; default:
/// the deployed size).
pub struct Snapshot<'a, const W: usize = 1001, const H: usize = 1001> {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// The robot's true pose.
    pub pose: Pose,
    /// The true path so far (as [`MissionResult::trajectory`]), metres.
    pub trajectory: &'a [(f64, f64)],
    /// The firmware's map.
    pub grid: &'a OccupancyGrid<W, H>,
    /// The planner's markers now, metres.
    pub markers: &'a [((f64, f64), MarkerKind)],
    /// How the mission ended, on the last call; `None` while it runs.
    pub outcome: Option<Outcome>,
    /// The transform from the firmware's frame (its map and markers) to the true one, fixed at
    /// the first cycle with an estimate ([`crate::metrics`]); `None` before that.
    pub frame_offset: Option<FrameOffset>,
}

/// Watches a mission (pictures as it runs): shown it at the start of the first cycle at or after
/// every multiple of [`MissionObserver::period_us`], from t = 0, and once more at the end. `W` x
/// `H`: the size of the firmware's map it is shown (default: the deployed size).
pub trait MissionObserver<const W: usize = 1001, const H: usize = 1001> {
    /// Simulated microseconds between looks; `None`: only at the end.
    fn period_us(&self) -> Option<u64>;
    /// Looks at the mission.
    fn observe(&mut self, snapshot: &Snapshot<'_, W, H>);
    /// Called just before every `Controller::poll`, with the scans the firmware has processed so
    /// far; with [`Self::after_poll`] it lets a bench count the instructions of single polls.
    fn before_poll(&mut self, _scans: u32) {}
    /// Called just after every `Controller::poll`, with its report.
    fn after_poll(&mut self, _report: &Report) {}
}

/// [`run_mission`], shown to `observer` as it runs. The observer only reads: the mission's bytes
/// are the same with or without it.
pub fn run_mission_observed(
    world: &World,
    spec: &MissionSpec,
    taps: Option<LinkTaps>,
    observer: Option<&mut (dyn MissionObserver + Send)>,
) -> MissionResult {
    run_full(world, spec, taps, &FirmwareSetup::default(), observer)
}

/// [`run_mission`] with a firmware told `setup` about the robot (the simulated robot itself stays
/// the true one).
pub fn run_mission_with(
    world: &World,
    spec: &MissionSpec,
    taps: Option<LinkTaps>,
    setup: &FirmwareSetup,
) -> MissionResult {
    run_full(world, spec, taps, setup, None)
}

fn run_full(
    world: &World,
    spec: &MissionSpec,
    taps: Option<LinkTaps>,
    setup: &FirmwareSetup,
    observer: Option<&mut (dyn MissionObserver + Send)>,
) -> MissionResult {
    on_big_stack(FIRMWARE_STACK_BYTES, "simulation", || {
        run_on_this_thread(world, spec, taps, setup, observer)
    })
}

/// Runs one mission like [`run_mission`] (no taps, no observer) with the firmware's maps at
/// `W` x `H` fine and `PW` x `PH` planning cells instead of the deployed sizes, and the clearway
/// planner at the planning grid's size: a small world on small, cheap maps, as tests want. The
/// map's cell is the world's span over `W.min(H) - 1` cells, 1 cm at the finest.
///
/// # Panics
///
/// If `spec.planner` is not clearway: the thesis planner runs at the deployed sizes only.
pub fn run_mission_sized<const W: usize, const H: usize, const PW: usize, const PH: usize>(
    world: &World,
    spec: &MissionSpec,
) -> MissionResult {
    assert_eq!(
        spec.planner,
        PlannerKind::Clearway,
        "only clearway runs at map sizes other than the deployed ones"
    );
    on_big_stack(FIRMWARE_STACK_BYTES, "simulation", || {
        let setup = FirmwareSetup::default();
        let geometry = grid_geometry_in(world, spec.noise, W.min(H));
        let mission = Mission {
            world,
            spec,
            setup: &setup,
            taps: None,
            maps: boxed_maps::<W, H, PW, PH>(geometry),
            observer: None,
        };
        let mut planner = Box::new(ClearwayPlanner::<PW, PH>::new(clearway_config(
            spec.noise, &setup,
        )));
        simulate(mission, &mut *planner, NavMode::Omni)
    })
}

struct Mission<
    'w,
    'o,
    const W: usize = 1001,
    const H: usize = 1001,
    const PW: usize = 251,
    const PH: usize = 251,
> {
    world: &'w World,
    spec: &'w MissionSpec,
    setup: &'w FirmwareSetup,
    taps: Option<LinkTaps>,
    maps: Box<Maps<W, H, PW, PH>>,
    observer: Option<&'o mut (dyn MissionObserver<W, H> + Send)>,
}

/// Empty maps with `geometry`, boxed (built on the caller's stack first: call it on a big one).
fn boxed_maps<const W: usize, const H: usize, const PW: usize, const PH: usize>(
    geometry: GridGeometry,
) -> Box<Maps<W, H, PW, PH>> {
    let mut maps = Box::new(Maps {
        grid: OccupancyGrid::new(geometry),
        clearance: ClearanceGrid::new(),
    });
    maps.reset(geometry);
    maps
}

impl PlannerRun for Mission<'_, '_> {
    type Output = MissionResult;
    fn run<P: Planner>(self, planner: &mut P, nav_mode: NavMode) -> MissionResult {
        simulate(self, planner, nav_mode)
    }
}

fn run_on_this_thread(
    world: &World,
    spec: &MissionSpec,
    taps: Option<LinkTaps>,
    setup: &FirmwareSetup,
    observer: Option<&mut (dyn MissionObserver + Send)>,
) -> MissionResult {
    let geometry = grid_geometry_for(world, spec.noise);
    let mission = Mission {
        world,
        spec,
        setup,
        taps,
        maps: boxed_maps(geometry),
        observer,
    };
    with_planner_for(spec.planner, spec.noise, setup, mission)
}

struct Devices {
    urg: UrgEmulator,
    urg_port: DevicePort,
    gp9: Gp9Emulator,
    gp9_port: DevicePort,
    base: RigBase,
    faults: Injector,
    /// The GP9's heading when a heading freeze began, NED radians.
    frozen_yaw: Option<f64>,
    /// URG scans measured (the device's count, against the firmware's).
    scans_measured: u64,
    home: GeoPoint,
    noise: Noise,
    scratch: Vec<u8>,
}

fn simulate<P, const W: usize, const H: usize, const PW: usize, const PH: usize>(
    mission: Mission<'_, '_, W, H, PW, PH>,
    planner: &mut P,
    nav_mode: NavMode,
) -> MissionResult
where
    P: Planner<W, H, PW, PH>,
{
    let Mission {
        world,
        spec,
        setup,
        taps,
        mut maps,
        mut observer,
    } = mission;
    let maps = &mut *maps;
    let home = world
        .gp9_home()
        .map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
        .unwrap_or(DEFAULT_HOME);
    let (urg_link, gp9_link, base_tap, clock) = match taps {
        Some(t) => (
            ByteLink::with_tap(t.urg),
            ByteLink::with_tap(t.gp9),
            Some(t.base),
            Some(t.clock),
        ),
        None => (ByteLink::new(), ByteLink::new(), None, None),
    };
    let (mut urg_host, urg_port): (HostPort, DevicePort) = urg_link.split();
    let (mut gp9_host, gp9_port) = gp9_link.split();
    let noise = Noise::new(spec.noise, spec.seed);
    let mut dev = Devices {
        urg: UrgEmulator::new(UrgEmulatorConfig::default()),
        urg_port,
        gp9: Gp9Emulator::new(Gp9EmulatorConfig {
            home,
            ..Default::default()
        }),
        gp9_port,
        base: RigBase::new(
            spec.base,
            SimBaseConfig {
                slip: spec.noise.wheel_slip(),
                grip_bias: spec.noise.wheel_grip_bias(),
                seed: spec.seed,
                ..Default::default()
            },
            base_tap,
        ),
        faults: Injector::new(&spec.faults, spec.seed),
        frozen_yaw: None,
        scans_measured: 0,
        home,
        noise,
        scratch: Vec::with_capacity(4096),
    };
    let goal = firmware_goal(spec.goal, spec.goal_as_latlon, home);
    let mut controller = Controller::new_sized(
        controller_config_for(nav_mode, spec.noise, setup),
        maps,
        planner,
        goal,
    );

    let mut robot = TrueRobot::new(spec.start);
    let mut pose = robot.pose;
    let mut result = MissionResult {
        outcome: Outcome::Timeout,
        returned_to_start: false,
        path_length_m: 0.0,
        sim_time_s: 0.0,
        cycles: 0,
        control_cycles: 0,
        collisions: 0,
        min_clearance_m: f64::INFINITY,
        final_error_m: 0.0,
        cycle_us: Vec::new(),
        trajectory: vec![(pose.x, pose.y)],
        final_pose: pose,
        map_occupied: Vec::new(),
        map_cell_m: geometry_cell(&controller),
        markers: Vec::new(),
        declared_impossible: false,
        safety_interventions: 0,
        estimator: Default::default(),
        max_speed_in_outage_m_s: 0.0,
        fault_cycles: 0,
        pose_error_m_max: None,
        pose_error_m_p95: None,
        heading_error_deg_max: None,
        heading_error_deg_p95: None,
        map_quality: None,
        map_occupied_cells: 0,
        gps_goal: None,
        base_ready_s: None,
        mission_start_s: None,
        faults_injected: 0,
        device_resets: 0,
        resyncs: 0,
        stops_for_data_loss: 0,
        dropped_scans: 0,
        bad_packets: 0,
    };
    let mut pose_errors = PoseErrorTracker::new();
    let max_us = (spec.max_sim_time_s * 1e6) as u64;
    let mut now_us = 0u64;
    let mut fault_since: Option<u64> = None;
    let mut wrong_ticks = crate::rng::Rng::new(spec.seed ^ 0x7469_636b);
    let mut last_phase: Option<Phase> = None;
    // ROTA_TRACE traces once per simulated second, ROTA_TRACE=MICROSECONDS that often; read once,
    // not every cycle.
    let trace_every_us: Option<u64> = std::env::var("ROTA_TRACE").ok().map(|v| {
        v.parse()
            .ok()
            .filter(|&us: &u64| us >= CYCLE_US)
            .unwrap_or(1_000_000)
    });
    let mut last_progress = std::time::Instant::now();
    let mut progress = spec
        .progress
        .then(|| crate::progress::Progress::stderr(Some(spec.max_sim_time_s)));
    let dt = CYCLE_US as f64 * 1e-6;
    let observe_every_us = observer
        .as_ref()
        .and_then(|o| o.period_us())
        .map(|p| p.max(1));
    let mut next_look_us = 0u64;
    loop {
        if let Some(c) = &clock {
            c.store(now_us, Ordering::Relaxed);
        }
        if let (Some(o), Some(every)) = (observer.as_mut(), observe_every_us) {
            if now_us >= next_look_us {
                while next_look_us <= now_us {
                    next_look_us = next_look_us.saturating_add(every);
                }
                let mut markers = Vec::new();
                controller.planner().markers(&mut |m| {
                    markers.push(((m.position.x as f64, m.position.y as f64), m.kind));
                });
                o.observe(&Snapshot {
                    t_s: now_us as f64 * 1e-6,
                    pose,
                    trajectory: &result.trajectory,
                    grid: &controller.maps().grid,
                    markers: &markers,
                    outcome: None,
                    frame_offset: pose_errors.offset(),
                });
            }
        }
        let wrong_fix = dev.faults.value(FaultLink::GpsFix, now_us);
        if dev.faults.active(FaultLink::WheelTicks, now_us) {
            let r = wrong_ticks.next_u64();
            dev.base
                .sim_mut()
                .corrupt_next_status(Wheel::ALL[(r % WHEELS as u64) as usize], (r >> 32) as i32);
        }
        for edge in dev.faults.edges(now_us) {
            match edge {
                Edge::End(FaultLink::Reset(Serial::Urg)) => {
                    // Back on, as a URG-04LX powers up in SCIP 1.1 (docs/scip.md): the driver has
                    // to bring it to SCIP 2.0 and streaming again.
                    dev.urg = UrgEmulator::new(UrgEmulatorConfig {
                        scip1_at_power_up: true,
                        ..UrgEmulatorConfig::default()
                    });
                }
                Edge::End(FaultLink::Reset(Serial::Gp9)) => {
                    dev.gp9 = Gp9Emulator::new(Gp9EmulatorConfig {
                        home: dev.home,
                        ..Default::default()
                    });
                }
                Edge::Begin(FaultLink::HeadingFreeze) => dev.frozen_yaw = None,
                e => dev.base.fault_edge(e),
            }
        }
        if let Some(p) = dev.faults.value(FaultLink::Frames, now_us) {
            if wrong_ticks.uniform() < p {
                dev.base.lose_frame();
                dev.faults.injected += 1;
            }
        }
        let safe_op = dev.faults.active(FaultLink::SafeOp, now_us);
        dev.base.hold_faults(safe_op);
        serve_devices(&mut dev, world, pose, now_us, dt, wrong_fix);
        if let Some(o) = observer.as_mut() {
            o.before_poll(controller.scans());
        }
        let t0 = thread_cpu_time_ns();
        let report = controller.poll(
            Instant::from_micros(now_us),
            &mut urg_host,
            &mut gp9_host,
            &mut dev.base,
        );
        let poll_cpu_us = thread_cpu_time_ns().saturating_sub(t0) / 1_000;
        if let Some(o) = observer.as_mut() {
            o.after_poll(&report);
        }
        result.control_cycles += 1;
        if report.scan_processed || report.planned {
            result.cycle_us.push(poll_cpu_us);
        }
        if report.scan_processed {
            result.cycles += 1;
        }
        pose_errors.observe(report.pose, pose);
        let t_s = now_us as f64 * 1e-6;
        if result.base_ready_s.is_none() && controller.base().state() == BaseState::Ready {
            result.base_ready_s = Some(t_s);
        }
        if result.mission_start_s.is_none() && controller.mission().is_some() {
            result.mission_start_s = Some(t_s);
        }
        if matches!(report.phase, Phase::Fault(_)) {
            result.fault_cycles += 1;
        }
        let long_outage = spec.faults.iter().any(|f| {
            let t = now_us as f64 * 1e-6;
            f.link.is_data_loss() && t >= f.from_s + 0.26 && t < f.to_s
        });
        if let Phase::Fault(r) = report.phase {
            if r != FaultReason::Base && !matches!(last_phase, Some(Phase::Fault(_))) {
                result.stops_for_data_loss += 1;
            }
        }
        last_phase = Some(report.phase);
        if long_outage {
            let c = report.command;
            let speed = ((c.vx_m_s as f64).powi(2) + (c.vy_m_s as f64).powi(2)).sqrt()
                + c.omega_rad_s.abs() as f64;
            result.max_speed_in_outage_m_s = result.max_speed_in_outage_m_s.max(speed);
        }
        // Physics: the wheels move the true robot.
        dev.base.sim_mut().advance(dt);
        let (vx, vy, w) = dev.base.sim().body_velocity();
        match robot.step(world, (vx, vy, w), dt) {
            Step::Contact { next } => {
                result.collisions += 1;
                if std::env::var_os("ROTA_DEBUG").is_some() {
                    eprintln!("collision at t={} pose={:?} next={:?} body=({vx:.3},{vy:.3},{w:.3}) cmd={:?} est={:?}", now_us, pose, next, report.command, report.pose);
                }
                result.outcome = Outcome::Collision;
                // The run reports where the touching step would have ended.
                pose = next;
                now_us += CYCLE_US;
                break;
            }
            // Standing still near an obstacle still counts, sampled every 100 ms.
            Step::Moved(moved) if moved == 0.0 && now_us % 100_000 == 0 => {
                robot.sample_clearance(world)
            }
            Step::Moved(_) => {}
        }
        pose = robot.pose;
        if let Some(&(lx, ly)) = result.trajectory.last() {
            if ((pose.x - lx).powi(2) + (pose.y - ly).powi(2)).sqrt() >= 0.02 {
                result.trajectory.push((pose.x, pose.y));
            }
        }
        now_us += CYCLE_US;
        match report.phase {
            Phase::Arrived => {
                result.outcome = Outcome::Reached;
                break;
            }
            Phase::BackAtStart => {
                result.outcome = Outcome::Impossible;
                result.returned_to_start = true;
                break;
            }
            Phase::NearGoal => {
                result.outcome = Outcome::NearGoal;
                break;
            }
            Phase::Stuck => {
                // Wedged on the way back after the verdict: the verdict is the outcome, as when
                // time runs out on the way back (`returned_to_start` stays false).
                result.outcome = if controller.planner().impossible_declared() {
                    Outcome::Impossible
                } else {
                    Outcome::Stuck
                };
                break;
            }
            Phase::Fault(_) => {
                let since = *fault_since.get_or_insert(now_us);
                if now_us - since > FAULT_EXIT_US {
                    result.outcome = Outcome::Fault;
                    break;
                }
            }
            _ => fault_since = None,
        }
        if now_us >= max_us {
            result.outcome = if controller.planner().impossible_declared() {
                Outcome::Impossible
            } else {
                Outcome::Timeout
            };
            break;
        }
        if trace_every_us.is_some_and(|us| now_us % us == 0) {
            // The same error the JSON reports, from the same tracker.
            let err = pose_errors.latest().map_or(String::new(), |(m, deg)| {
                format!(" est_err={m:.3}m/{deg:.2}deg")
            });
            let st = controller.estimator().stats();
            let mut wps = Vec::new();
            controller.planner().markers(&mut |m| {
                if wps.len() < 3 {
                    wps.push((m.position.x, m.position.y));
                }
            });
            let cov = controller
                .estimator()
                .covariance()
                .map(|c| (c[(0, 0)], c[(1, 1)], c[(2, 2)]));
            eprintln!(
                "  route {wps:.2?} est {:?} cov {cov:?} match {:?}",
                report.pose.map(|p| (p.position.x, p.position.y, p.theta)),
                controller.estimator().last_match()
            );
            eprintln!(
                "t={:.0} pose=({:.4},{:.4},{:.4}) {:?} {:?} cmd={:?}{err} match={}/{} rej h{} f{} o{} est={:?}",
                now_us as f64 * 1e-6,
                pose.x,
                pose.y,
                pose.theta,
                report.phase,
                controller.nav().motion(),
                report.command,
                st.scan_matches,
                st.match_rejects,
                st.heading_rejects,
                st.fix_rejects,
                st.odometry_rejects,
                report.pose,
            );
        }
        if let Some(p) = progress.as_mut() {
            if last_progress.elapsed().as_millis() >= 500 {
                last_progress = std::time::Instant::now();
                let what = format!("({:.1}, {:.1})  {:?}", pose.x, pose.y, report.phase);
                p.update(now_us as f64 * 1e-6, &what);
            }
        }
    }
    if let Some(p) = progress {
        p.finish();
    }
    result.sim_time_s = now_us as f64 * 1e-6;
    result.final_pose = pose;
    result.path_length_m = robot.path_length_m;
    result.min_clearance_m = robot.min_clearance_m;
    result.final_error_m = ((pose.x - spec.goal.0).powi(2) + (pose.y - spec.goal.1).powi(2)).sqrt();
    result.declared_impossible = controller.planner().impossible_declared();
    result.safety_interventions = controller.nav().safety_interventions;
    result.estimator = *controller.estimator().stats();
    if result.min_clearance_m.is_infinite() {
        result.min_clearance_m = robot.clearance(world);
    }
    let grid = &controller.maps().grid;
    result.map_occupied = grid
        .occupied_cells()
        .map(|c| {
            let p = grid.cell_centre(c);
            (p.x as f64, p.y as f64)
        })
        .collect();
    result.map_occupied_cells = result.map_occupied.len();
    result.pose_error_m_max = pose_errors.position_max_m();
    result.pose_error_m_p95 = pose_errors.position_p95_m();
    result.heading_error_deg_max = pose_errors.heading_max_deg();
    result.heading_error_deg_p95 = pose_errors.heading_p95_deg();
    result.map_quality = pose_errors
        .offset()
        .and_then(|f| map_quality(world, f, &result.map_occupied));
    result.gps_goal = pose_errors.offset().map(|f| gps_goal(f, spec.goal));
    result.faults_injected = dev.faults.injected;
    result.device_resets = dev.faults.resets;
    let (u, g) = (controller.urg().faults(), controller.gp9().faults());
    result.resyncs = u64::from(u.reconnects) + u64::from(u.scip1_switches) + u64::from(g.restarts);
    result.bad_packets = u64::from(u.checksum)
        + u64::from(u.framing)
        + u64::from(u.bad_length)
        + u64::from(g.bad_checksums)
        + u64::from(g.invalid_headers);
    result.dropped_scans = dev
        .scans_measured
        .saturating_sub(u64::from(controller.scans()));
    let mut markers = Vec::new();
    controller.planner().markers(&mut |m| {
        markers.push(((m.position.x as f64, m.position.y as f64), m.kind));
    });
    result.markers = markers;
    if let Some(o) = observer {
        o.observe(&Snapshot {
            t_s: result.sim_time_s,
            pose,
            trajectory: &result.trajectory,
            grid: &controller.maps().grid,
            markers: &result.markers,
            outcome: Some(result.outcome),
            frame_offset: pose_errors.offset(),
        });
    }
    result
}

fn geometry_cell<P, const W: usize, const H: usize, const PW: usize, const PH: usize>(
    c: &Controller<'_, P, W, H, PW, PH>,
) -> f64
where
    P: Planner<W, H, PW, PH>,
{
    c.maps().grid.resolution_m() as f64
}

/// Lets the emulated devices read the firmware's bytes, advance to `now_us`, and answer.
/// `wrong_fix`: a position the GP9 reports instead of the true one, metres north and east.
#[allow(clippy::too_many_arguments)]
fn serve_devices(
    dev: &mut Devices,
    world: &World,
    pose: Pose,
    now_us: u64,
    dt: f64,
    wrong_fix: Option<f64>,
) {
    dev.scratch.clear();
    dev.urg_port.read_all(&mut dev.scratch);
    if !dev.scratch.is_empty() {
        dev.urg.receive(now_us, &dev.scratch);
    }
    let sensor = sensor_pose(pose);
    let noise = &mut dev.noise;
    let scans = &mut dev.scans_measured;
    dev.urg
        .poll(now_us, &mut |ranges: &mut [u16; DEVICE_STEPS]| {
            measure_scan(world, sensor, noise, ranges);
            *scans += 1;
        });
    dev.scratch.clear();
    dev.urg.drain_output(&mut dev.scratch);
    dev.faults.serial(Serial::Urg, now_us, &mut dev.scratch);
    dev.urg_port.write(&dev.scratch);

    dev.scratch.clear();
    dev.gp9_port.read_all(&mut dev.scratch);
    if !dev.scratch.is_empty() {
        dev.gp9.receive(now_us, &dev.scratch);
    }
    let (en, ee) = dev.noise.gps_error(dt);
    let (vx, vy, _) = dev.base.sim().body_velocity();
    let no_fix = dev.faults.active(FaultLink::NoFix, now_us);
    let mut yaw = ned_yaw(pose.theta, dev.noise.heading_error());
    if dev.faults.active(FaultLink::HeadingFreeze, now_us) {
        yaw = *dev.frozen_yaw.get_or_insert(yaw);
    }
    let fix = (
        wrong_fix.unwrap_or(pose.y + en),
        wrong_fix.unwrap_or(pose.x + ee),
    );
    let reading = gp9_reading(pose, (vx, vy), fix, yaw, !no_fix);
    dev.gp9.poll(now_us, &reading);
    dev.scratch.clear();
    dev.gp9.drain_output(&mut dev.scratch);
    dev.faults.serial(Serial::Gp9, now_us, &mut dev.scratch);
    dev.gp9_port.write(&dev.scratch);
}

/// The `p`-th percentile (0..=100) of `samples`, or 0 for none.
pub fn percentile(samples: &[u64], p: f64) -> u64 {
    if samples.is_empty() {
        return 0;
    }
    let mut v = samples.to_vec();
    v.sort_unstable();
    let idx = ((p / 100.0) * (v.len() - 1) as f64).round() as usize;
    v[idx.min(v.len() - 1)]
}

/// CPU time the calling thread has used so far, nanoseconds (`CLOCK_THREAD_CPUTIME_ID`); 0 if
/// the clock cannot be read. Times the firmware's work without the time the thread waited for
/// a core.
fn thread_cpu_time_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the call to write; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    let secs = u64::try_from(ts.tv_sec).unwrap_or(0);
    let nanos = u64::try_from(ts.tv_nsec).unwrap_or(0);
    secs.saturating_mul(1_000_000_000).saturating_add(nanos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(percentile(&v, 50.0), 51);
        assert_eq!(percentile(&v, 99.0), 99);
        assert_eq!(percentile(&v, 100.0), 100);
        assert_eq!(percentile(&[], 50.0), 0);
    }
}
