//! Hostile input for the emulated EtherCAT segment: nothing panics, malformed frames are
//! counted, well-formed ones come back the same length with their headers intact.

use proptest::prelude::*;
use rota_host_sim::devices::base::SimBaseConfig;
use rota_host_sim::ethercat::frame::{emit_datagram, emit_frame, Command, EthercatFrame};
use rota_host_sim::ethercat::{Delivery, YoubotSegment};

/// Addresses worth hitting: registers with side effects, SM/FMMU blocks, RAM, the end of the
/// address space.
fn address() -> impl Strategy<Value = u32> {
    let ado = prop_oneof![
        Just(0x0010u16),
        Just(0x0120),
        Just(0x0500),
        Just(0x0502),
        0x0600u16..0x0700,
        0x0800u16..0x0880,
        0x0900u16..0x0A00,
        0x1000u16..0x1200,
        0xFFF0u16..=0xFFFF,
        any::<u16>(),
    ];
    let adp = prop_oneof![0u16..8, 0x1000u16..0x1006, any::<u16>()];
    prop_oneof![
        (adp, ado).prop_map(|(p, o)| u32::from(p) | (u32::from(o) << 16)),
        0u32..0x200,
        any::<u32>(),
    ]
}

fn datagram() -> impl Strategy<Value = (u8, u32, Vec<u8>)> {
    (
        0u8..=16,
        address(),
        prop::collection::vec(any::<u8>(), 0..48),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        match seg.process_frame(&bytes, &mut reply) {
            Ok(Delivery::Replied) => prop_assert_eq!(reply.len(), bytes.len()),
            Ok(Delivery::Lost) => prop_assert!(reply.is_empty()),
            Err(_) => {
                prop_assert!(reply.is_empty());
                prop_assert_eq!(seg.counters().bad_frames, 1);
            }
        }
    }

    #[test]
    fn arbitrary_bytes_after_an_ethercat_header_never_panic(
        tail in prop::collection::vec(any::<u8>(), 0..200),
        len in 0u16..0x800,
    ) {
        let mut bytes = vec![0xFF; 6];
        bytes.extend_from_slice(&[0x10; 6]);
        bytes.extend_from_slice(&[0x88, 0xA4]);
        bytes.extend_from_slice(&(len | 0x1000).to_le_bytes());
        bytes.extend_from_slice(&tail);
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        let _ = seg.process_frame(&bytes, &mut reply);
    }

    #[test]
    fn random_well_formed_datagram_streams_never_panic(
        frames in prop::collection::vec(prop::collection::vec(datagram(), 1..6), 1..24),
        advance in prop::collection::vec(0.0f64..0.05, 24),
    ) {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        for (k, dgs) in frames.iter().enumerate() {
            let mut chain = Vec::new();
            for (i, (cmd, addr, data)) in dgs.iter().enumerate() {
                emit_datagram(&mut chain, Command::from(*cmd), i as u8, *addr, data, i + 1 < dgs.len(), 0);
            }
            let frame = emit_frame([0x10; 6], &chain);
            let r = seg.process_frame(&frame, &mut reply);
            prop_assert_eq!(r, Ok(Delivery::Replied));
            prop_assert_eq!(reply.len(), frame.len());
            let back = EthercatFrame::new_checked(&reply[..]).expect("reply parses");
            prop_assert_eq!(back.src_mac()[0], 0x12);
            for (i, d) in back.datagrams().enumerate() {
                prop_assert_eq!(d.index(), i as u8);
                prop_assert_eq!(u8::from(d.command()), dgs[i].0);
                prop_assert!(d.wkc() <= 15, "at most 3 per device");
            }
            seg.base_mut().advance(advance[k % advance.len()]);
        }
    }
}
