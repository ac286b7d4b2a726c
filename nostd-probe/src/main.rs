//! Proves that Rota's no_std crates link without std: exercises code from each (a scan into a
//! small grid, its clearance, a SCIP reply, a GP9 packet, and a whole `Controller::poll` at the
//! deployed map sizes, with the maps and planner in static memory) so it is really linked in, and
//! that every error type implements `core::error::Error`.
#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use core::panic::PanicInfo;
use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{ErrorKind, ErrorType, Read, Write};
use rota_firmware::controller::{Controller, ControllerConfig, Goal, Maps};
use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel, STATUS_LEN, WHEELS};
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::time::Instant;
use rota_protocol::youbot::WHEEL_COMMAND_LEN;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// A serial port that never has a byte: enough to link the drivers' paths.
struct Silent;

impl ErrorType for Silent {
    type Error = ErrorKind;
}

impl Read<u8> for Silent {
    fn read(&mut self) -> nb::Result<u8, ErrorKind> {
        Err(nb::Error::WouldBlock)
    }
}

impl Write<u8> for Silent {
    fn write(&mut self, _: u8) -> nb::Result<(), ErrorKind> {
        Ok(())
    }

    fn flush(&mut self) -> nb::Result<(), ErrorKind> {
        Ok(())
    }
}

/// A base whose mailbox never answers.
struct Unplugged;

impl BaseLink for Unplugged {
    type Error = ();

    fn exchange(
        &mut self,
        _commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        _statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<()>> {
        Err(LinkError::NotOperational)
    }

    fn mailbox(&mut self, _wheel: Wheel, _request: &[u8; 8]) -> Result<[u8; 8], LinkError<()>> {
        Err(LinkError::MailboxTimeout)
    }
}

/// The controller's storage, in .bss as on a target without a heap (zeroed maps are valid).
static mut MAPS: MaybeUninit<Maps> = MaybeUninit::zeroed();
static mut PLANNER: MaybeUninit<ClearwayPlanner> = MaybeUninit::uninit();

/// Compiles only if `E` is an error in the no_std sense.
fn is_error<E: core::error::Error>() {}

/// Entry point for the static, start-file-less link.
#[no_mangle]
pub extern "C" fn _start() -> ! {
    let mut grid: OccupancyGrid<64, 64> = OccupancyGrid::new(GridGeometry::default());
    let mut clearance: ClearanceGrid<16, 16> = ClearanceGrid::new();
    clearance.reset(&grid);
    let ray = ScanRay {
        beam: 0,
        bearing_rad: 0.1,
        range_m: Some(0.2),
    };
    grid.integrate_scan(&Pose2::new(0.0, 0.0, 0.3), [ray].into_iter(), 4.0);
    clearance.apply_changes(&grid);
    let reply = rota_protocol::scip::Reply::parse(b"BM\n02R\n\n").is_ok();
    let mut buf = [0u8; 16];
    let packet = rota_protocol::gp9::PacketRepr::read(rota_protocol::gp9::Address::Health)
        .emit_into(&mut buf)
        .is_ok();
    is_error::<rota_protocol::scip::framer::FramerError>();
    is_error::<rota_protocol::scip::framer::LineError>();
    is_error::<rota_protocol::scip::RequestError>();
    is_error::<rota_protocol::scip::EncodingError>();
    is_error::<rota_protocol::scip::EncodeError>();
    is_error::<rota_protocol::scip::ReplyError>();
    is_error::<rota_protocol::gp9::Error>();
    is_error::<rota_protocol::youbot::Error>();
    is_error::<rota_firmware::plan::clearway::astar::SearchError>();
    is_error::<rota_firmware::estimate::scan_match::MatchError>();
    is_error::<rota_firmware::controller::FaultReason>();
    is_error::<LinkError<()>>();
    is_error::<rota_firmware::drivers::base::BaseError>();
    is_error::<rota_firmware::drivers::base::BaseFault>();

    // SAFETY: `_start` runs once, single-threaded; nothing else touches the statics.
    let (maps, planner) = unsafe {
        let maps = &mut *core::ptr::addr_of_mut!(MAPS).cast::<Maps>();
        maps.reset(GridGeometry::default());
        let planner = (*core::ptr::addr_of_mut!(PLANNER))
            .write(ClearwayPlanner::new(ClearwayConfig::default()));
        (maps, planner)
    };
    let goal = Goal::Metres(Point2::new(1.0, 0.0));
    let mut controller = Controller::new(ControllerConfig::default(), maps, planner, goal);
    let report = controller.poll(
        Instant::from_millis(10),
        &mut Silent,
        &mut Silent,
        &mut Unplugged,
    );
    core::hint::black_box((
        report.scan_processed,
        grid.occupied_count(),
        clearance.cell_size_m(),
        reply,
        packet,
    ));
    loop {}
}

/// The precompiled `core` keeps a DWARF reference to the unwinding personality routine even with
/// `panic = "abort"`; nothing ever unwinds here, so an empty definition satisfies the linker.
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}

// With `-nostdlib` there is no libc to provide the memory routines the compiler calls; the probe
// only has to link (it never runs), so plain loops do.

/// `memset` for the link.
#[no_mangle]
pub unsafe extern "C" fn memset(dest: *mut u8, c: i32, n: usize) -> *mut u8 {
    for i in 0..n {
        *dest.add(i) = c as u8;
    }
    dest
}

/// `memcpy` for the link.
#[no_mangle]
pub unsafe extern "C" fn memcpy(dest: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    for i in 0..n {
        *dest.add(i) = *src.add(i);
    }
    dest
}

/// `memmove` for the link.
#[no_mangle]
pub unsafe extern "C" fn memmove(dest: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dest as usize) < (src as usize) {
        for i in 0..n {
            *dest.add(i) = *src.add(i);
        }
    } else {
        for i in (0..n).rev() {
            *dest.add(i) = *src.add(i);
        }
    }
    dest
}

/// `memcmp` for the link.
#[no_mangle]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    for i in 0..n {
        let (x, y) = (*a.add(i), *b.add(i));
        if x != y {
            return x as i32 - y as i32;
        }
    }
    0
}

/// `bcmp` for the link.
#[no_mangle]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    memcmp(a, b, n)
}
