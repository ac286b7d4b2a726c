//! Streaming framers: bytes in any chunking in, whole replies (host side) or request lines
//! (device side) out, from fixed buffers.

/// Longest reply line accepted, content without LF, bytes. The longest legal line is a data
/// line (64 + sum = 65) or a long II line (~50); the margin tolerates firmware variants.
pub const MAX_LINE_LEN: usize = 128;

/// Longest legal reply, bytes: an MS/MD scan message over all 769 steps with a 16-character
/// tag: echo 31+1, status 4, time 6, 769·3 = 2307 data characters in 37 lines (+2 each),
/// final LF (docs/scip.md §1 "Data blocks").
const LARGEST_LEGAL_REPLY: usize = 32 + 4 + 6 + 2307 + 2 * 37 + 1;

/// Capacity of [`ReplyFramer`]'s buffer, bytes: the largest legal reply plus margin.
pub const MAX_REPLY_LEN: usize = LARGEST_LEGAL_REPLY + 512;

/// Longest request line [`RequestSplitter`] keeps by default, bytes. Long enough that an
/// overlong `;` string still reaches the parser (which answers `0G`).
pub const MAX_REQUEST_LINE_LEN: usize = 64;

/// Why the framer dropped bytes. After any error it discards input up to the next empty line
/// (`"\n\n"`), where the next reply starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FramerError {
    /// `byte` cannot occur in a reply (only LF and printable ASCII `0x20..=0x7E` can; replies
    /// use LF only, docs/scip.md §1).
    InvalidByte {
        /// The offending byte.
        byte: u8,
    },
    /// A line grew past [`MAX_LINE_LEN`].
    LineTooLong {
        /// The limit, bytes.
        max: usize,
    },
    /// The reply grew past the buffer.
    ReplyTooLong {
        /// The limit, bytes.
        max: usize,
    },
}

impl core::fmt::Display for FramerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::InvalidByte { byte } => {
                write!(f, "byte {byte:#04x} cannot occur in a SCIP reply")
            }
            Self::LineTooLong { max } => write!(f, "SCIP reply line over {max} bytes"),
            Self::ReplyTooLong { max } => write!(f, "SCIP reply over {max} bytes"),
        }
    }
}

impl core::error::Error for FramerError {}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FramerState {
    /// Between replies: empty lines skipped.
    Boundary,
    /// Inside a reply.
    InReply,
    /// After an error: skipping to the next `"\n\n"`.
    Resync,
    /// A whole reply sits in the buffer; cleared by the next byte.
    Complete,
}

/// Host-side framer: cuts the sensor's byte stream into whole replies (echo line first, ending
/// with `"\n\n"`). It checks framing only; check the reply itself with
/// [`super::Reply::parse`].
#[derive(Debug, Clone)]
pub struct ReplyFramer<const N: usize = MAX_REPLY_LEN> {
    buf: [u8; N],
    len: usize,
    line_len: usize,
    prev: u8,
    state: FramerState,
}

impl<const N: usize> Default for ReplyFramer<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> ReplyFramer<N> {
    /// An empty framer, at a reply boundary.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            line_len: 0,
            prev: 0,
            state: FramerState::Boundary,
        }
    }

    /// Forgets any partial reply; the next byte starts a reply.
    pub fn reset(&mut self) {
        self.len = 0;
        self.line_len = 0;
        self.prev = 0;
        self.state = FramerState::Boundary;
    }

    /// Whether a reply is partly buffered.
    pub fn is_mid_reply(&self) -> bool {
        matches!(self.state, FramerState::InReply | FramerState::Resync)
    }

    fn fail(&mut self, e: FramerError) -> Result<Option<&[u8]>, FramerError> {
        self.len = 0;
        self.line_len = 0;
        self.prev = 0;
        self.state = FramerState::Resync;
        Err(e)
    }

    /// Takes one byte; returns a whole reply (valid until the next call) when this byte
    /// completes one.
    pub fn push(&mut self, byte: u8) -> Result<Option<&[u8]>, FramerError> {
        if self.state == FramerState::Complete {
            self.len = 0;
            self.line_len = 0;
            self.state = FramerState::Boundary;
        }
        if self.state == FramerState::Resync {
            if self.prev == b'\n' && byte == b'\n' {
                self.state = FramerState::Boundary;
            }
            self.prev = byte;
            return Ok(None);
        }
        if byte != b'\n' && !(0x20..=0x7E).contains(&byte) {
            return self.fail(FramerError::InvalidByte { byte });
        }
        if self.state == FramerState::Boundary {
            if byte == b'\n' {
                return Ok(None);
            }
            self.state = FramerState::InReply;
            self.prev = 0;
        }
        if self.len >= N {
            return self.fail(FramerError::ReplyTooLong { max: N });
        }
        self.buf[self.len] = byte;
        self.len += 1;
        if byte == b'\n' {
            self.line_len = 0;
            if self.prev == b'\n' {
                self.state = FramerState::Complete;
                self.prev = 0;
                return Ok(Some(&self.buf[..self.len]));
            }
        } else {
            self.line_len += 1;
            if self.line_len > MAX_LINE_LEN {
                return self.fail(FramerError::LineTooLong { max: MAX_LINE_LEN });
            }
        }
        self.prev = byte;
        Ok(None)
    }

    /// Takes bytes from the front of `input` until a reply completes or an error occurs;
    /// advances `input` past the bytes taken. Call again while `input` is not empty.
    pub fn push_slice(&mut self, input: &mut &[u8]) -> Result<Option<&[u8]>, FramerError> {
        while let Some((&b, rest)) = input.split_first() {
            *input = rest;
            match self.push(b) {
                Ok(Some(_)) => return Ok(self.reply()),
                Ok(None) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(None)
    }

    /// The reply completed by the last byte pushed, if the last byte completed one.
    pub fn reply(&self) -> Option<&[u8]> {
        (self.state == FramerState::Complete).then(|| &self.buf[..self.len])
    }
}

/// Why the request splitter dropped a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineError {
    /// A line grew past `max` bytes; the rest up to its terminator is dropped.
    LineTooLong {
        /// The limit, bytes.
        max: usize,
    },
}

impl core::fmt::Display for LineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::LineTooLong { max } => write!(f, "SCIP request line over {max} bytes"),
        }
    }
}

impl core::error::Error for LineError {}

/// Device-side splitter: cuts the host's bytes into request lines terminated by LF, CR or CRLF
/// (docs/scip.md §1 "Request"), keeps partial lines across calls and skips empty lines (so CRLF and
/// urg_library's bare `\n` yield nothing extra).
#[derive(Debug, Clone)]
pub struct RequestSplitter<const N: usize = MAX_REQUEST_LINE_LEN> {
    buf: [u8; N],
    len: usize,
    discarding: bool,
    complete: bool,
}

impl<const N: usize> Default for RequestSplitter<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> RequestSplitter<N> {
    /// An empty splitter.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            discarding: false,
            complete: false,
        }
    }

    /// Takes one byte; returns a whole request line (without terminator, valid until the next
    /// call) when this byte ends one.
    pub fn push(&mut self, byte: u8) -> Result<Option<&[u8]>, LineError> {
        if self.complete {
            self.complete = false;
            self.len = 0;
        }
        if byte == b'\n' || byte == b'\r' {
            if self.discarding {
                self.discarding = false;
                self.len = 0;
                return Ok(None);
            }
            if self.len == 0 {
                return Ok(None);
            }
            self.complete = true;
            return Ok(Some(&self.buf[..self.len]));
        }
        if self.discarding {
            return Ok(None);
        }
        if self.len >= N {
            self.discarding = true;
            self.len = 0;
            return Err(LineError::LineTooLong { max: N });
        }
        self.buf[self.len] = byte;
        self.len += 1;
        Ok(None)
    }

    /// Whether a partial line is buffered.
    pub fn has_partial(&self) -> bool {
        !self.complete && (self.len > 0 || self.discarding)
    }
}
