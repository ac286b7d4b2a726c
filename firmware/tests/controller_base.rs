//! The controller's view of the base: what stops the robot is the base driver's state, not the
//! outcome of one call. A permanent fault found at start-up shows as `Phase::Fault(Base)`; one
//! failed exchange among good ones does not. Wire bytes are re-declared from docs/devices.md.

mod common;

use common::{big_stack, Port};
use rota_firmware::controller::{Controller, ControllerConfig, FaultReason, Goal, Maps, Phase};
use rota_firmware::drivers::base::{BaseFault, BaseLink, BaseState, LinkError, Wheel};
use rota_firmware::geometry::Point2;
use rota_firmware::map::GridGeometry;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::time::Instant;

/// Four wheels that answer TMCL 136 with `firmware` and report "initialised, velocity mode";
/// exchanges listed in `fail_at` fail.
struct Wheels {
    firmware: [u8; 8],
    exchanges: usize,
    fail_at: Vec<usize>,
    /// Exchanges that come back with the wrong working counter.
    wkc_at: Vec<usize>,
}

const BIT_VELOCITY: u32 = 1 << 9;
const BIT_INIT: u32 = 1 << 15;
const OP_FW: u8 = 136;

impl BaseLink for Wheels {
    type Error = ();

    fn exchange(
        &mut self,
        _: &[[u8; 5]; 4],
        statuses: &mut [[u8; 16]; 4],
    ) -> Result<(), LinkError<()>> {
        self.exchanges += 1;
        if self.fail_at.contains(&self.exchanges) {
            return Err(LinkError::Transport(()));
        }
        if self.wkc_at.contains(&self.exchanges) {
            return Err(LinkError::WorkingCounter {
                expected: 12,
                received: 9,
            });
        }
        for s in statuses.iter_mut() {
            *s = [0; 16];
            s[12..16].copy_from_slice(&(BIT_INIT | BIT_VELOCITY).to_le_bytes());
        }
        Ok(())
    }

    fn mailbox(&mut self, _: Wheel, request: &[u8; 8]) -> Result<[u8; 8], LinkError<()>> {
        if request[1] == OP_FW {
            return Ok(self.firmware);
        }
        // status 100 (ok), the opcode echoed.
        Ok([2, 1, 100, request[1], 0, 0, 0, 0])
    }
}

/// Polls a controller for `cycles` 10 ms cycles against `wheels`; returns the phases seen and
/// the base's final state.
fn run(wheels: Wheels, cycles: u64) -> (Vec<Phase>, BaseState) {
    big_stack(move || {
        let mut wheels = wheels;
        let mut maps = Box::new(Maps {
            grid: rota_firmware::map::OccupancyGrid::new(GridGeometry::default()),
            clearance: rota_firmware::map::ClearanceGrid::new(),
        });
        maps.reset(GridGeometry::default());
        let mut planner = Box::new(ClearwayPlanner::new(ClearwayConfig::default()));
        let mut c = Controller::new(
            ControllerConfig::default(),
            &mut maps,
            &mut *planner,
            Goal::Metres(Point2::new(1.0, 0.0)),
        );
        let mut phases = Vec::new();
        for i in 0..cycles {
            let r = c.poll(
                Instant::from_micros(i * 10_000),
                &mut Port::default(),
                &mut Port::default(),
                &mut wheels,
            );
            if phases.last() != Some(&r.phase) {
                phases.push(r.phase);
            }
        }
        (phases, c.base().state())
    })
}

#[test]
fn a_firmware_mismatch_at_start_up_is_a_base_fault() {
    // "1632V100": a type the driver accepts with a version it does not.
    let (phases, state) = run(
        Wheels {
            firmware: *b"1632V100",
            exchanges: 0,
            fail_at: vec![],
            wkc_at: vec![],
        },
        50,
    );
    assert!(
        matches!(state, BaseState::Fault(BaseFault::FirmwareMismatch { .. })),
        "{state:?}"
    );
    assert_eq!(
        phases.last(),
        Some(&Phase::Fault(FaultReason::Base)),
        "{phases:?}"
    );
}

#[test]
fn one_failed_exchange_is_not_a_base_fault() {
    let (phases, state) = run(
        Wheels {
            firmware: *b"1632V200",
            exchanges: 0,
            fail_at: vec![10, 30],
            wkc_at: vec![],
        },
        50,
    );
    assert_eq!(state, BaseState::Ready);
    assert!(
        !phases.contains(&Phase::Fault(FaultReason::Base)),
        "{phases:?}"
    );
    // Without a scan or a fix the mission has not started.
    assert_eq!(phases, vec![Phase::Starting]);
}

#[test]
fn a_run_of_failed_exchanges_is_a_base_fault_that_clears() {
    let (phases, state) = run(
        Wheels {
            firmware: *b"1632V200",
            exchanges: 0,
            fail_at: (10..40).collect(),
            wkc_at: vec![],
        },
        80,
    );
    assert!(
        phases.contains(&Phase::Fault(FaultReason::Base)),
        "{phases:?}"
    );
    assert_eq!(state, BaseState::Ready, "recovered once exchanges work");
}

#[test]
fn a_wrong_working_counter_stops_the_base_in_that_cycle_and_clears_on_the_next_good_one() {
    let (phases, state) = run(
        Wheels {
            firmware: *b"1632V200",
            exchanges: 0,
            fail_at: vec![],
            wkc_at: vec![20],
        },
        40,
    );
    assert_eq!(
        phases,
        vec![
            Phase::Starting,
            Phase::Fault(FaultReason::Base),
            Phase::Starting
        ]
    );
    assert_eq!(state, BaseState::Ready);
}
