//! [`CaptureWriter`]: buffers records and hands the runner the taps that fill them.

use super::format::{
    base_sub, dir_code, kind, CaptureLink, FORMAT_VERSION, MAGIC, MAILBOX_REQUEST_LEN,
    MAX_PARAMS_LEN, MAX_PAYLOAD,
};
use super::link_error::encode_link_error;
use super::params::CaptureParams;
use super::record::encode_record;
use crate::link::{BaseTap, Direction, LinkTaps, Tap};
use rota_firmware::drivers::base::{LinkErrorKind, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::io::{self, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// Serial bytes not yet written: consecutive chunks of one link, direction and cycle.
struct Pending {
    link: CaptureLink,
    dir: u8,
    time_us: u64,
    bytes: Vec<u8>,
}

struct WriterState<W> {
    out: Option<W>,
    /// Encoded records waiting for `out` (flushed in blocks, so taps stay cheap).
    buf: Vec<u8>,
    pending: Option<Pending>,
    records: u64,
    bytes_written: u64,
    error: Option<io::Error>,
}

const FLUSH_AT: usize = 256 << 10;

impl<W: Write> WriterState<W> {
    fn record(&mut self, kind: u8, link: u8, dir: u8, sub: u8, time_us: u64, payload: &[u8]) {
        encode_record(&mut self.buf, kind, link, dir, sub, time_us, payload);
        self.records += 1;
        if self.buf.len() >= FLUSH_AT {
            self.flush_buf();
        }
    }

    fn flush_buf(&mut self) {
        if self.buf.is_empty() {
            return;
        }
        if self.error.is_none() {
            if let Some(out) = self.out.as_mut() {
                match out.write_all(&self.buf) {
                    Ok(()) => self.bytes_written += self.buf.len() as u64,
                    Err(e) => self.error = Some(e),
                }
            }
        }
        self.buf.clear();
    }

    fn flush_pending(&mut self) {
        if let Some(p) = self.pending.take() {
            for chunk in p.bytes.chunks(MAX_PAYLOAD) {
                self.record(kind::DATA, p.link.code(), p.dir, 0, p.time_us, chunk);
            }
        }
    }

    fn serial(&mut self, link: CaptureLink, dir: u8, time_us: u64, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        if let Some(p) = self.pending.as_mut() {
            if p.link == link && p.dir == dir && p.time_us == time_us {
                p.bytes.extend_from_slice(bytes);
                return;
            }
        }
        self.flush_pending();
        self.pending = Some(Pending {
            link,
            dir,
            time_us,
            bytes: bytes.to_vec(),
        });
    }

    fn base(&mut self, dir: u8, sub: u8, time_us: u64, payload: &[u8]) {
        self.flush_pending();
        self.record(
            kind::DATA,
            CaptureLink::Base.code(),
            dir,
            sub,
            time_us,
            payload,
        );
    }
}

type Shared<W> = Arc<Mutex<WriterState<W>>>;

fn lock<W>(s: &Shared<W>) -> std::sync::MutexGuard<'_, WriterState<W>> {
    // A panic while holding the lock leaves whole records behind: keep going.
    s.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Writes a capture file (module docs): create it, hand [`CaptureWriter::taps`] to the runner,
/// then [`CaptureWriter::finish`].
pub struct CaptureWriter<W: Write + Send + 'static> {
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl CaptureWriter<io::BufWriter<std::fs::File>> {
    /// Creates (or truncates) the file at `path` and writes the header and `params`.
    pub fn create(path: &Path, params: &CaptureParams) -> io::Result<Self> {
        let file = std::fs::File::create(path)?;
        Self::new(io::BufWriter::new(file), params)
    }
}

impl<W: Write + Send + 'static> CaptureWriter<W> {
    /// A capture into `out`, beginning with the header and `params`.
    pub fn new(out: W, params: &CaptureParams) -> io::Result<Self> {
        let text = params.to_text();
        if text.len() > MAX_PARAMS_LEN {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "capture parameters too long",
            ));
        }
        let mut state = WriterState {
            out: Some(out),
            buf: Vec::with_capacity(FLUSH_AT + MAX_PAYLOAD),
            pending: None,
            records: 0,
            bytes_written: 0,
            error: None,
        };
        state.buf.extend_from_slice(&MAGIC);
        state.buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        state.buf.extend_from_slice(&0u16.to_le_bytes());
        state.record(kind::PARAMS, 0, 0, 0, 0, text.as_bytes());
        state.flush_buf();
        if let Some(e) = state.error.take() {
            return Err(e);
        }
        Ok(Self {
            shared: Arc::new(Mutex::new(state)),
            clock: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Taps for [`crate::runner::run_mission`]; they share this writer and its clock.
    pub fn taps(&self) -> LinkTaps {
        LinkTaps {
            urg: Box::new(SerialTap {
                link: CaptureLink::Urg,
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            gp9: Box::new(SerialTap {
                link: CaptureLink::Gp9,
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            base: Box::new(BaseRecorder {
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            clock: self.clock.clone(),
        }
    }

    /// The simulated clock records are stamped with, µs (the runner sets it every cycle).
    pub fn clock(&self) -> &Arc<AtomicU64> {
        &self.clock
    }

    /// Writes the end record (stamped with the clock's time: the last cycle's), flushes, and
    /// returns the output; the first write error, if any tap hit one, is returned here.
    pub fn finish(self) -> io::Result<W> {
        let mut s = lock(&self.shared);
        s.flush_pending();
        let count = s.records;
        let end = self.clock.load(Ordering::Relaxed);
        s.record(kind::END, 0, 0, 0, end, &count.to_le_bytes());
        s.flush_buf();
        if let Some(e) = s.error.take() {
            return Err(e);
        }
        let mut out = s
            .out
            .take()
            .ok_or_else(|| io::Error::other("capture already finished"))?;
        out.flush()?;
        Ok(out)
    }
}

struct SerialTap<W> {
    link: CaptureLink,
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl<W: Write> Tap for SerialTap<W> {
    fn bytes(&mut self, direction: Direction, bytes: &[u8]) {
        let t = self.clock.load(Ordering::Relaxed);
        lock(&self.shared).serial(self.link, dir_code(direction), t, bytes);
    }
}

struct BaseRecorder<W> {
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl<W: Write> BaseTap for BaseRecorder<W> {
    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        result: Result<&[[u8; STATUS_LEN]; WHEELS], LinkErrorKind>,
    ) {
        let t = self.clock.load(Ordering::Relaxed);
        let mut s = lock(&self.shared);
        s.base(0, base_sub::EXCHANGE, t, commands.as_flattened());
        match result {
            Ok(st) => s.base(1, base_sub::STATUSES, t, st.as_flattened()),
            Err(e) => s.base(1, base_sub::LINK_ERROR, t, &encode_link_error(e)),
        }
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
        result: Result<&[u8; 8], LinkErrorKind>,
    ) {
        let t = self.clock.load(Ordering::Relaxed);
        let mut req = [0u8; MAILBOX_REQUEST_LEN];
        req[..4].copy_from_slice(&u32::from(u8::from(wheel)).to_le_bytes());
        req[4..].copy_from_slice(request);
        let mut s = lock(&self.shared);
        s.base(0, base_sub::MAILBOX_REQUEST, t, &req);
        match result {
            Ok(reply) => s.base(1, base_sub::MAILBOX_REPLY, t, reply),
            Err(e) => s.base(1, base_sub::LINK_ERROR, t, &encode_link_error(e)),
        }
    }
}
