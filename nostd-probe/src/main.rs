//! Proves that Rota's no_std crates link without std: touches code from each so it is kept.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// Entry point for the static, start-file-less link.
#[no_mangle]
pub extern "C" fn _start() -> ! {
    let t = rota_firmware::time::Instant::from_millis(5);
    let p = rota_firmware::geometry::Pose2::new(1.0, 2.0, t.as_secs_f32());
    let q = p.transform(rota_firmware::geometry::Point2::new(0.5, 0.0));
    core::hint::black_box(q);
    loop {}
}

/// The precompiled `core` keeps a DWARF reference to the unwinding personality routine even with
/// `panic = "abort"`; nothing ever unwinds here, so an empty definition satisfies the linker.
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}
