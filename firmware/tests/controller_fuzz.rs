//! Regressions found by the `controller` fuzz target (fuzz/fuzz_targets/controller.rs), replayed
//! through `Controller::poll` with well-formed device bytes (correct checksums: these tests are
//! built without `cfg(fuzzing)`). Under overflow checks (`cargo test` without `--release`, and
//! the fuzz builds) each panicked before its fix.

mod common;

use common::{big_stack, Port};
use rota_firmware::controller::{Controller, ControllerConfig, Goal, Maps};
use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel};
use rota_firmware::geometry::Point2;
use rota_firmware::map::GridGeometry;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::time::Instant;
use rota_protocol::gp9::registers::{f32_to_word, i16_pair, Health};
use rota_protocol::gp9::{Address, GpsStatus, PacketRepr, MAX_PACKET_LEN};

impl Port {
    fn packet(&mut self, address: Address, words: &[u32]) {
        let repr = PacketRepr::with_data(address, words).expect("a valid batch");
        let mut buf = [0u8; MAX_PACKET_LEN];
        let n = repr.emit_into(&mut buf).expect("fits");
        self.0.extend(&buf[..n]);
    }
}

/// Four wheels, initialised, in velocity mode, standing still.
struct Wheels;

impl BaseLink for Wheels {
    type Error = ();

    fn exchange(
        &mut self,
        _: &[[u8; 5]; 4],
        statuses: &mut [[u8; 16]; 4],
    ) -> Result<(), LinkError<()>> {
        for s in statuses.iter_mut() {
            *s = [0; 16];
            s[12..16].copy_from_slice(&((1u32 << 15) | (1 << 9)).to_le_bytes());
        }
        Ok(())
    }

    fn mailbox(&mut self, _: Wheel, request: &[u8; 8]) -> Result<[u8; 8], LinkError<()>> {
        if request[1] == 136 {
            return Ok(*b"1632V200");
        }
        Ok([2, 1, 100, request[1], 0, 0, 0, 0])
    }
}

/// GP9 broadcasts of a position `north`, `east` (metres), heading north and a good GPS lock,
/// every 40 ms for 2 s, into a controller with a silent URG. Returns (fix refusals, pose).
fn gp9_fixes_at(north: f32, east: f32) -> (u32, Option<Point2>) {
    big_stack(move || {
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
        let (mut urg, mut gp9) = (Port::default(), Port::default());
        let health = Health {
            sats_used: 9,
            hdop_x10: 9,
            sats_in_view: 12,
            overflow: false,
            gps_status: GpsStatus::Good,
            pressure_failed: false,
            accel_failed: false,
            gyro_failed: false,
            mag_failed: false,
            gps_timeout: false,
        };
        for i in 0..200u64 {
            if i % 4 == 0 {
                gp9.packet(Address::Health, &[health.to_word()]);
                gp9.packet(Address::EulerPsi, &[i16_pair(0, 0)]);
                gp9.packet(Address::PositionN, &[f32_to_word(north), f32_to_word(east)]);
            }
            let r = c.poll(
                Instant::from_micros(i * 10_000),
                &mut urg,
                &mut gp9,
                &mut Wheels,
            );
            assert_eq!(r.command.vx_m_s, 0.0, "no scan, no motion");
        }
        (
            c.estimator().stats().fix_rejects,
            c.estimator().pose().map(|p| p.position),
        )
    })
}

/// Fuzz crash 1 (2026-12-16, 3 708 executions in): a GP9 position of about 1e30 m overflowed
/// `OccupancyGrid::cell_coords` (map/grid.rs) when `poll` checked whether the fix lies on the
/// map. Such a fix is off the map: refused, every time, and the pose never goes there.
#[test]
fn a_gp9_fix_of_1e30_m_is_refused_not_overflowed() {
    for (n, e) in [
        (1e30, 1e30),
        (-1e30, 3.0),
        (f32::MAX, -f32::MAX),
        (3e9, 0.0),
    ] {
        let (rejects, pose) = gp9_fixes_at(n, e);
        assert!(rejects >= 40, "({n}, {e}): {rejects} refusals");
        assert!(
            pose.is_none_or(|p| p.x.abs() < 1e3 && p.y.abs() < 1e3),
            "({n}, {e}): {pose:?}"
        );
    }
}

/// The same broadcasts with a fix on the map are taken (the test above is not vacuous).
#[test]
fn a_gp9_fix_on_the_map_is_taken() {
    let (rejects, pose) = gp9_fixes_at(2.0, 1.0);
    assert_eq!(rejects, 0);
    let p = pose.expect("a pose from the fixes");
    assert!(
        (p.x - 1.0).abs() < 0.05 && (p.y - 2.0).abs() < 0.05,
        "{p:?}"
    );
}
