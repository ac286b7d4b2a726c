//! Proves that Rota's no_std crates link without std: exercises code from each (a scan into a
//! small grid, its clearance, a SCIP reply, a GP9 packet) so it is really linked in.
#![no_std]
#![no_main]

use core::panic::PanicInfo;
use rota_firmware::geometry::Pose2;
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid, ScanRay};

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// Entry point for the static, start-file-less link.
#[no_mangle]
pub extern "C" fn _start() -> ! {
    let mut grid: OccupancyGrid<64, 64> = OccupancyGrid::new(GridGeometry::default());
    let mut clearance: ClearanceGrid<16, 16> = ClearanceGrid::new();
    clearance.reset(&grid);
    let ray = ScanRay {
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
    core::hint::black_box((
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
