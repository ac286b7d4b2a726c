//! Status codes (docs/scip.md §1 "Status codes", §2 per command).

/// A two-character SCIP 2.0 status. Codes whose meaning depends on the command (`01`–`97`) are
/// kept as their number; codes outside every known form are kept as their bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// `00`: done.
    Ok,
    /// `01`–`97`: a command-specific code (e.g. `02` "laser already on" to BM, `10` "laser off"
    /// to GD), as its decimal value.
    Command(u8),
    /// `98`: MD/MS resumed after recovering from a fault.
    Resumed,
    /// `99`: a scan-data message inside an MD/MS stream.
    ScanData,
    /// `0A`: the reply could not be built.
    ReplyFailed,
    /// `0B`: buffer shortage, or the same command repeated.
    BufferShortage,
    /// `0C`: too few parameters.
    TooFewParameters,
    /// `0D`: undefined command.
    UndefinedCommand,
    /// `0E`: undefined command (second variant; what urg_c reads as "in TM mode" after QT).
    UndefinedCommandAlt,
    /// `0F`: too few parameters (second variant).
    TooFewParametersAlt,
    /// `0G`: the `;` string is longer than 16 characters.
    TagTooLong,
    /// `0H`: the `;` string holds an invalid character.
    TagInvalidChar,
    /// `0I`: firmware-update mode.
    FirmwareUpdateMode,
    /// Any other pair of bytes.
    Unknown([u8; 2]),
}

impl Status {
    /// The status for the two code bytes.
    pub fn from_code(code: [u8; 2]) -> Status {
        match code {
            [b'0', b'0'] => Status::Ok,
            [b'9', b'8'] => Status::Resumed,
            [b'9', b'9'] => Status::ScanData,
            [b'0', b'A'] => Status::ReplyFailed,
            [b'0', b'B'] => Status::BufferShortage,
            [b'0', b'C'] => Status::TooFewParameters,
            [b'0', b'D'] => Status::UndefinedCommand,
            [b'0', b'E'] => Status::UndefinedCommandAlt,
            [b'0', b'F'] => Status::TooFewParametersAlt,
            [b'0', b'G'] => Status::TagTooLong,
            [b'0', b'H'] => Status::TagInvalidChar,
            [b'0', b'I'] => Status::FirmwareUpdateMode,
            [a @ b'0'..=b'9', b @ b'0'..=b'9'] => {
                let n = (a - b'0') * 10 + (b - b'0');
                Status::Command(n)
            }
            other => Status::Unknown(other),
        }
    }

    /// The two code bytes. `Command(n)` with `n` outside 1..=97 writes its decimal digits anyway
    /// (`n` modulo 100), so `from_code(code())` may normalise it to `Ok`/`Resumed`/`ScanData`.
    pub fn code(self) -> [u8; 2] {
        match self {
            Status::Ok => *b"00",
            Status::Resumed => *b"98",
            Status::ScanData => *b"99",
            Status::ReplyFailed => *b"0A",
            Status::BufferShortage => *b"0B",
            Status::TooFewParameters => *b"0C",
            Status::UndefinedCommand => *b"0D",
            Status::UndefinedCommandAlt => *b"0E",
            Status::TooFewParametersAlt => *b"0F",
            Status::TagTooLong => *b"0G",
            Status::TagInvalidChar => *b"0H",
            Status::FirmwareUpdateMode => *b"0I",
            Status::Command(n) => {
                let n = n % 100;
                [b'0' + n / 10, b'0' + n % 10]
            }
            Status::Unknown(c) => c,
        }
    }
}

/// A reply's status line: SCIP 2.0's two characters plus sum, or SCIP 1.1's single character
/// (docs/scip.md §4: what a 1.1 unit sends after the QT echo, and the answer to `SCIP2.0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StatusLine {
    /// `<2-char code><sum>`.
    Scip2(Status),
    /// A one-character status, no sum (SCIP 1.1 form; `0` means done).
    Scip1(u8),
}

impl StatusLine {
    /// Whether this is SCIP 2.0's `00`.
    pub fn is_ok(self) -> bool {
        self == StatusLine::Scip2(Status::Ok)
    }
}
