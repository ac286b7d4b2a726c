//! Non-blocking stream helpers: the device loop reads and writes what is there now and never
//! waits for a client.

use std::io::{ErrorKind, Read, Write};

/// Writes as much of `pending` as `w` takes now; returns false when the writer is gone.
pub(super) fn flush_pending<W: Write>(w: &mut W, pending: &mut Vec<u8>) -> bool {
    while !pending.is_empty() {
        match w.write(pending) {
            Ok(0) => return false,
            Ok(n) => {
                pending.drain(..n);
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return true
            }
            Err(_) => return false,
        }
    }
    true
}

/// Reads what a non-blocking stream has, up to `budget` bytes in `out`; false once the peer
/// closed or failed.
pub(super) fn read_stream<R: Read>(r: &mut R, out: &mut Vec<u8>, budget: usize) -> bool {
    let mut buf = [0u8; 4096];
    while out.len() < budget {
        let want = (budget - out.len()).min(buf.len());
        match r.read(&mut buf[..want]) {
            Ok(0) => return false,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == ErrorKind::WouldBlock => return true,
            Err(_) => return false,
        }
    }
    true
}
