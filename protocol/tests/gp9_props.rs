//! Property tests for the GP9 packet codec and framer.

use proptest::prelude::*;
use rota_protocol::gp9::{Address, Framer, FramerEvent, PacketRepr, PacketType};

/// Sum of all bytes, re-declared (docs/gp9.md §1 "Checksum").
fn sum(bytes: &[u8]) -> u16 {
    bytes.iter().map(|&b| u16::from(b)).sum()
}

fn arb_repr() -> impl Strategy<Value = PacketRepr> {
    (
        any::<u8>(),
        any::<bool>(),
        any::<bool>(),
        1u8..=15,
        prop::collection::vec(any::<u32>(), 15),
    )
        .prop_map(|(addr, has_data, cf, count, words)| {
            let mut r = if has_data {
                PacketRepr::with_data(Address::from(addr), &words[..usize::from(count)]).unwrap()
            } else {
                PacketRepr::batch_read(Address::from(addr), count).unwrap()
            };
            r.packet_type.command_failed = cf;
            r
        })
}

fn encode(r: &PacketRepr) -> Vec<u8> {
    let mut buf = [0u8; 67];
    let n = r.emit_into(&mut buf).unwrap();
    buf[..n].to_vec()
}

fn run(chunks: &[&[u8]]) -> (Vec<Vec<u8>>, usize, rota_protocol::gp9::FramerStats) {
    let mut f: Framer = Framer::new();
    let mut out = Vec::new();
    let mut errors = 0;
    for c in chunks {
        f.push(c, |e| match e {
            FramerEvent::Packet(p) => out.push(p.as_bytes().to_vec()),
            FramerEvent::BadChecksum { .. } | FramerEvent::InvalidHeader { .. } => errors += 1,
            FramerEvent::Junk { .. } => {}
        });
    }
    (out, errors, f.stats())
}

proptest! {
    #[test]
    fn emit_parse_round_trip(r in arb_repr()) {
        let bytes = encode(&r);
        prop_assert_eq!(bytes.len(), 7 + if r.packet_type.has_data { 4 * r.data.len() } else { 0 });
        prop_assert_eq!(&bytes[..3], b"snp");
        let n = bytes.len();
        prop_assert_eq!(u16::from_be_bytes([bytes[n - 2], bytes[n - 1]]), sum(&bytes[..n - 2]));
        prop_assert_eq!(PacketRepr::parse_bytes(&bytes).unwrap(), r);
    }

    #[test]
    fn framer_is_independent_of_chunking(
        reprs in prop::collection::vec(arb_repr(), 1..8),
        junk in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..6), 8),
        cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..20),
    ) {
        let mut stream = Vec::new();
        let mut expected = Vec::new();
        for (r, j) in reprs.iter().zip(junk.iter()) {
            // Junk made only of bytes that can never begin a packet, so every packet survives.
            stream.extend(j.iter().map(|b| if *b == b's' { b'x' } else { *b }));
            let bytes = encode(r);
            expected.push(bytes.clone());
            stream.extend(bytes);
        }
        let whole = run(&[&stream]);
        prop_assert_eq!(&whole.0, &expected);
        let mut points: Vec<usize> = cuts.iter().map(|i| i.index(stream.len() + 1)).collect();
        points.sort_unstable();
        let mut chunks: Vec<&[u8]> = Vec::new();
        let mut at = 0;
        for p in points { chunks.push(&stream[at..p]); at = p; }
        chunks.push(&stream[at..]);
        let chunked = run(&chunks);
        prop_assert_eq!(&chunked.0, &whole.0);
        prop_assert_eq!(chunked.2, whole.2);
        let bytewise: Vec<&[u8]> = stream.chunks(1).collect();
        prop_assert_eq!(run(&bytewise), whole);
    }

    #[test]
    fn random_bytes_never_panic_and_only_yield_valid_packets(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        seeds in prop::collection::vec(any::<u8>(), 0..5),
    ) {
        // Sprinkle `snp` so candidates actually occur.
        let mut stream = bytes.clone();
        for (i, s) in seeds.iter().enumerate() {
            let at = (usize::from(*s) * 7 + i * 13) % (stream.len() + 1);
            stream.splice(at..at, b"snp".iter().copied());
        }
        let (packets, _, _) = run(&[&stream]);
        for p in packets {
            prop_assert!(p.len() >= 7 && p.len() <= 67);
            prop_assert_eq!(&p[..3], b"snp");
            let pt = PacketType::from_byte(p[3]);
            prop_assert_eq!(p.len(), pt.packet_len());
            let n = p.len();
            prop_assert_eq!(u16::from_be_bytes([p[n - 2], p[n - 1]]), sum(&p[..n - 2]));
            prop_assert!(PacketRepr::parse_bytes(&p).is_ok());
        }
    }

    #[test]
    fn payload_containing_snp_is_never_split(
        addr in any::<u8>(),
        count in 1usize..=15,
        slot in 0usize..57,
        prefix in prop::collection::vec(any::<u8>(), 0..10),
    ) {
        let mut data = vec![0x11u8; count * 4];
        let at = slot % (data.len().saturating_sub(2)).max(1);
        if data.len() >= 3 { data[at..at + 3].copy_from_slice(b"snp"); }
        let words: Vec<u32> = data.chunks(4).map(|c| u32::from_be_bytes([c[0], c[1], c[2], c[3]])).collect();
        let r = PacketRepr::with_data(Address::from(addr), &words).unwrap();
        let bytes = encode(&r);
        let mut stream: Vec<u8> = prefix.iter().map(|b| if *b == b's' { 0 } else { *b }).collect();
        stream.extend_from_slice(&bytes);
        stream.extend_from_slice(&bytes);
        let (packets, errors, _) = run(&[&stream]);
        prop_assert_eq!(errors, 0);
        prop_assert_eq!(packets, vec![bytes.clone(), bytes]);
    }
}
