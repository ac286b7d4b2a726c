//! Fuzzes the GP9 framer: never panic, every packet it yields has a correct checksum and
//! parses, and the result does not depend on how the stream is chunked. Under cargo-fuzz
//! (`cfg(fuzzing)`) checksums are not checked (any is accepted), so the sums are asserted only
//! in the plain build.
#![no_main]
use libfuzzer_sys::fuzz_target;
use rota_protocol::gp9::{Framer, FramerEvent, PacketRepr};

fn run(data: &[u8], chunk: usize) -> (Vec<Vec<u8>>, rota_protocol::gp9::FramerStats) {
    let mut f: Framer = Framer::new();
    let mut out = Vec::new();
    for c in data.chunks(chunk.max(1)) {
        f.push(c, |e| {
            if let FramerEvent::Packet(p) = e {
                out.push(p.as_bytes().to_vec());
            }
        });
    }
    (out, f.stats())
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, stream)) = data.split_first() else {
        return;
    };
    let whole = run(stream, stream.len());
    for p in &whole.0 {
        let n = p.len();
        assert!(n >= 7 && &p[..3] == b"snp");
        // Under cargo-fuzz (`cfg(fuzzing)`) the protocol crate accepts any checksum.
        if !cfg!(fuzzing) {
            let sum: u16 = p[..n - 2].iter().map(|&b| u16::from(b)).sum();
            assert_eq!(sum.to_be_bytes(), [p[n - 2], p[n - 1]]);
        }
        assert!(PacketRepr::parse_bytes(p).is_ok());
    }
    assert_eq!(run(stream, usize::from(first % 17) + 1), whole);
});
