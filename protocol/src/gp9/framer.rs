//! Cutting packets out of a byte stream (docs/gp9.md §1 layout, §3 lessons from the ROS driver).
//!
//! The length of a packet comes from its PT byte, never from where the next `snp` appears, so a
//! payload containing `73 6E 70` is not split (the rsl-comm-py limitation in docs/gp9.md §4). When a
//! candidate is rejected (bad checksum, or a PT byte announcing a batch of 0) only its leading
//! `s` is dropped and the scan restarts at the next byte, so a real packet that began inside the
//! rejected bytes is still found (unlike ROSUM7's `Comms::receive`, docs/gp9.md §3).

use nom::bytes::streaming::{tag, take};
use nom::number::streaming::{be_u16, be_u8};

use super::packet::{Error, Packet, PacketRepr};
use super::packet_type::PacketType;
use super::registers::Address;
use super::{checksum, checksum_accepted, MAX_PACKET_LEN, SYNC};

/// One complete packet with a correct checksum, copied out of the framer's buffer.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    bytes: [u8; MAX_PACKET_LEN],
    len: u8,
}

impl Frame {
    /// The packet's bytes, `snp` to checksum.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// A view over the packet.
    pub fn packet(&self) -> Packet<&[u8]> {
        Packet::new_unchecked(self.as_bytes())
    }

    /// The packet's address.
    pub fn address(&self) -> Address {
        self.packet().address()
    }

    /// The packet's PT byte.
    pub fn packet_type(&self) -> PacketType {
        self.packet().packet_type()
    }

    /// The validated representation (cannot fail for a frame the framer produced).
    pub fn repr(&self) -> Result<PacketRepr, Error> {
        PacketRepr::parse(&self.packet())
    }
}

impl core::fmt::Debug for Frame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Frame({:02X?})", self.as_bytes())
    }
}

/// What the framer found next in the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FramerEvent {
    /// A packet whose checksum matched.
    Packet(Frame),
    /// `bytes` bytes that cannot start a packet were discarded.
    Junk {
        /// Bytes discarded.
        bytes: usize,
    },
    /// A candidate packet failed its checksum; its `s` was dropped and the scan resumed after.
    BadChecksum {
        /// Address byte of the rejected candidate.
        address: u8,
        /// Checksum it carried.
        sent: u16,
        /// Sum of its bytes.
        computed: u16,
    },
    /// A candidate whose PT byte announces a batch of length 0; its `s` was dropped.
    InvalidHeader {
        /// The PT byte.
        packet_type: u8,
    },
}

/// Running counts of what the framer saw (saturating).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FramerStats {
    /// Good packets produced.
    pub packets: u32,
    /// Bytes discarded as junk.
    pub junk_bytes: u32,
    /// Candidates rejected for their checksum.
    pub bad_checksums: u32,
    /// Candidates rejected for their PT byte.
    pub invalid_headers: u32,
}

enum Split {
    Incomplete,
    Invalid(u8),
    Complete(usize),
}

/// Length of the packet at the start of `input` (which starts with `snp`), from its PT.
fn split(input: &[u8]) -> Split {
    type E<'a> = nom::error::Error<&'a [u8]>;
    let header = |i| -> nom::IResult<&[u8], u8, E> {
        let (i, _) = tag(&SYNC[..])(i)?;
        let (i, pt) = be_u8(i)?;
        let (i, _addr) = be_u8(i)?;
        Ok((i, pt))
    };
    let (rest, pt_byte) = match header(input) {
        Ok(v) => v,
        Err(nom::Err::Incomplete(_)) => return Split::Incomplete,
        Err(_) => return Split::Invalid(input.get(3).copied().unwrap_or(0)),
    };
    let pt = PacketType::from_byte(pt_byte);
    if !pt.is_valid() {
        return Split::Invalid(pt_byte);
    }
    let body = |i| -> nom::IResult<&[u8], u16, E> {
        let (i, _data) = take(pt.data_len())(i)?;
        be_u16(i)
    };
    match body(rest) {
        Ok(_) => Split::Complete(pt.packet_len()),
        Err(nom::Err::Incomplete(_)) => Split::Incomplete,
        Err(_) => Split::Invalid(pt_byte),
    }
}

/// Index of the first byte that could start `snp` given what has arrived (a trailing `s` or
/// `sn` counts), or `buf.len()`.
fn candidate_start(buf: &[u8]) -> usize {
    (0..buf.len())
        .find(|&i| {
            let tail = &buf[i..];
            let n = tail.len().min(SYNC.len());
            tail[..n] == SYNC[..n]
        })
        .unwrap_or(buf.len())
}

/// A streaming packet framer with an `N`-byte buffer (at least one longest packet, 67 bytes).
///
/// Feed bytes with [`Framer::feed`] and take events with [`Framer::poll`] until it returns
/// `None`; the result does not depend on how the stream was chunked.
#[derive(Debug, Clone)]
pub struct Framer<const N: usize = 128> {
    buf: [u8; N],
    len: usize,
    stats: FramerStats,
}

impl<const N: usize> Default for Framer<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Framer<N> {
    const BIG_ENOUGH: () = assert!(N >= MAX_PACKET_LEN, "framer buffer below 67 bytes");

    /// An empty framer.
    pub const fn new() -> Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::BIG_ENOUGH;
        Self {
            buf: [0; N],
            len: 0,
            stats: FramerStats {
                packets: 0,
                junk_bytes: 0,
                bad_checksums: 0,
                invalid_headers: 0,
            },
        }
    }

    /// Copies as many of `bytes` as fit and returns how many. Call [`Framer::poll`] until it
    /// returns `None` before feeding more; then at least one byte always fits.
    pub fn feed(&mut self, bytes: &[u8]) -> usize {
        let n = bytes.len().min(N - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&bytes[..n]);
        self.len += n;
        n
    }

    /// Bytes held, waiting for the rest of a packet.
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// Counts so far.
    pub fn stats(&self) -> FramerStats {
        self.stats
    }

    /// Forgets buffered bytes (counts are kept).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// The next event, or `None` when more bytes are needed.
    pub fn poll(&mut self) -> Option<FramerEvent> {
        let start = candidate_start(&self.buf[..self.len]);
        if start > 0 {
            self.drop_front(start);
            self.stats.junk_bytes = self
                .stats
                .junk_bytes
                .saturating_add(u32::try_from(start).unwrap_or(u32::MAX));
            return Some(FramerEvent::Junk { bytes: start });
        }
        match split(&self.buf[..self.len]) {
            Split::Incomplete => None,
            Split::Invalid(packet_type) => {
                self.drop_front(1);
                self.stats.invalid_headers = self.stats.invalid_headers.saturating_add(1);
                Some(FramerEvent::InvalidHeader { packet_type })
            }
            Split::Complete(total) => {
                let bytes = &self.buf[..total];
                let body = total - 2;
                let sent = u16::from_be_bytes([bytes[body], bytes[body + 1]]);
                let computed = checksum(&bytes[..body]);
                if checksum_accepted(sent, computed) {
                    let mut frame = Frame {
                        bytes: [0; MAX_PACKET_LEN],
                        len: total as u8,
                    };
                    frame.bytes[..total].copy_from_slice(bytes);
                    self.drop_front(total);
                    self.stats.packets = self.stats.packets.saturating_add(1);
                    Some(FramerEvent::Packet(frame))
                } else {
                    let address = bytes[4];
                    self.drop_front(1);
                    self.stats.bad_checksums = self.stats.bad_checksums.saturating_add(1);
                    Some(FramerEvent::BadChecksum {
                        address,
                        sent,
                        computed,
                    })
                }
            }
        }
    }

    /// Feeds all of `bytes`, handing every event to `on_event`.
    pub fn push(&mut self, mut bytes: &[u8], mut on_event: impl FnMut(FramerEvent)) {
        loop {
            while let Some(ev) = self.poll() {
                on_event(ev);
            }
            if bytes.is_empty() {
                return;
            }
            let n = self.feed(bytes);
            bytes = &bytes[n..];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packets(bytes: &[u8]) -> (std::vec::Vec<std::vec::Vec<u8>>, FramerStats) {
        let mut f: Framer = Framer::new();
        let mut out = std::vec::Vec::new();
        f.push(bytes, |e| {
            if let FramerEvent::Packet(p) = e {
                out.push(p.as_bytes().to_vec());
            }
        });
        (out, f.stats())
    }

    #[test]
    fn packet_starting_inside_a_bad_candidate_is_found() {
        // A truncated health read `s n p 00 55` followed at once by a good one: the first
        // candidate swallows the start of the second and fails its checksum.
        let good = [0x73, 0x6E, 0x70, 0x00, 0x55, 0x01, 0xA6];
        let mut stream = std::vec![0x73, 0x6E, 0x70, 0x00, 0x55];
        stream.extend_from_slice(&good);
        let (got, stats) = packets(&stream);
        assert_eq!(got, std::vec![good.to_vec()]);
        assert_eq!(stats.bad_checksums, 1);
    }

    #[test]
    fn batch_of_zero_is_rejected_without_losing_the_next_packet() {
        let good = [0x73, 0x6E, 0x70, 0x00, 0xAA, 0x01, 0xFB];
        let mut stream = std::vec![0x73, 0x6E, 0x70, 0xC0, 0x78];
        stream.extend_from_slice(&good);
        let (got, stats) = packets(&stream);
        assert_eq!(got, std::vec![good.to_vec()]);
        assert_eq!(stats.invalid_headers, 1);
        assert_eq!(stats.junk_bytes, 4);
    }
}
