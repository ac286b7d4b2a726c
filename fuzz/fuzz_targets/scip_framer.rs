#![no_main]
//! Feeds arbitrary bytes to the SCIP reply framer and the request splitter, and parses what
//! comes out; a reply that parses must carry correct sums.
use libfuzzer_sys::fuzz_target;
use rota_protocol::scip::{
    line_sum_ok, sum, Encoding, Reply, ReplyFramer, Request, RequestSplitter, StatusLine,
};

fuzz_target!(|data: &[u8]| {
    let mut framer: ReplyFramer = ReplyFramer::new();
    let mut values = [0u16; 1024];
    for &b in data {
        if let Ok(Some(bytes)) = framer.push(b) {
            assert!(bytes.ends_with(b"\n\n"));
            let Ok(reply) = Reply::parse(bytes) else {
                continue;
            };
            if let StatusLine::Scip2(status) = reply.status() {
                let code = status.code();
                let line = bytes.split(|&c| c == b'\n').nth(1).unwrap_or(&[]);
                // Under cargo-fuzz (`cfg(fuzzing)`) any sum is accepted.
                if !cfg!(fuzzing) {
                    assert_eq!(line.get(2).copied(), Some(sum(&code)));
                }
            }
            for line in reply.lines() {
                assert!(line_sum_ok(line));
            }
            let _ = reply.info_lines().count();
            let _ = reply.timestamp();
            for enc in [Encoding::Two, Encoding::Three] {
                if let Ok(scan) = reply.scan(enc) {
                    let _ = scan.decode_into(&mut values);
                    let _ = scan.values().count();
                }
            }
        }
    }
    let mut splitter: RequestSplitter = RequestSplitter::new();
    for &b in data {
        if let Ok(Some(line)) = splitter.push(b) {
            assert!(!line.is_empty() && !line.contains(&b'\n') && !line.contains(&b'\r'));
            if let Ok(req) = Request::parse(line) {
                let mut out = [0u8; 64];
                let n = req.emit(&mut out).expect("a parsed request re-encodes");
                assert_eq!(&out[..n - 1], line);
            }
        }
    }
});
