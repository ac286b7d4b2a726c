//! Random bytes as every youBot message: wheel command, wheel status (any length), TMCL request
//! and reply, firmware-version string. Nothing may panic; whatever parses must re-emit to the
//! same bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;
use rota_protocol::youbot::{
    FirmwareVersion, TmclReplyRepr, TmclRequestRepr, WheelCommand, WheelCommandRepr, WheelStatus,
    WheelStatusRepr,
};

fuzz_target!(|data: &[u8]| {
    if let Ok(view) = WheelCommand::new_checked(data) {
        if let Ok(repr) = WheelCommandRepr::parse(&view) {
            assert_eq!(&repr.to_bytes()[..], &data[..5]);
        }
    }
    let _ = WheelCommandRepr::parse(&WheelCommand::new_unchecked(data));

    let unchecked = WheelStatus::new_unchecked(data);
    let _ = (
        unchecked.position_ticks(),
        unchecked.flags(),
        unchecked.tail(),
    );
    if let Ok(view) = WheelStatus::new_checked(data) {
        let _ = view.youbot_driver_tail();
        if let Ok(repr) = WheelStatusRepr::parse(&view) {
            let out: [u8; 16] = repr.to_bytes();
            assert_eq!(&out[..], &data[..16]);
        }
    }

    if let Ok(req) = TmclRequestRepr::from_bytes(data) {
        assert_eq!(&req.to_bytes()[..], &data[..8]);
    }
    if let Ok(reply) = TmclReplyRepr::from_bytes(data) {
        assert_eq!(&reply.to_bytes()[..], &data[..8]);
    }
    if let Ok(fw) = FirmwareVersion::parse(data) {
        // Re-emitting drops leading zeros and padding, and cuts at 8 bytes; anything that fits
        // ("9999V999" at most) must parse back to the same value.
        if fw.controller_type < 10_000 && fw.version < 1000 {
            assert_eq!(FirmwareVersion::parse(&fw.to_bytes()), Ok(fw));
        }
    }
});
