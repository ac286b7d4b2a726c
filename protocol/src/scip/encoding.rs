//! SCIP character encodings (docs/scip.md §1 "Encodings"): each character carries 6 bits plus 0x30,
//! most significant first.

use super::EncodeError;

/// How many characters encode one value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// 2 characters, 12 bits (GS/MS ranges, millimetres, at most 4095).
    Two,
    /// 3 characters, 18 bits (GD/MD ranges, millimetres, at most 262143).
    Three,
    /// 4 characters, 24 bits (timestamps, milliseconds).
    Four,
}

impl Encoding {
    /// Characters per value.
    pub const fn chars(self) -> usize {
        match self {
            Encoding::Two => 2,
            Encoding::Three => 3,
            Encoding::Four => 4,
        }
    }

    /// The largest value the encoding can carry.
    pub const fn max(self) -> u32 {
        (1u32 << (6 * self.chars() as u32)) - 1
    }
}

/// Why characters could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodingError {
    /// `byte` is outside `0x30..=0x6F`.
    InvalidChar {
        /// The offending byte.
        byte: u8,
    },
    /// `len` characters were given; 1 to 4 are decodable.
    BadLength {
        /// Characters given.
        len: usize,
    },
}

impl core::fmt::Display for EncodingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::InvalidChar { byte } => {
                write!(
                    f,
                    "byte {byte:#04x} is outside the SCIP character range 0x30..=0x6F"
                )
            }
            Self::BadLength { len } => write!(f, "{len} characters given, 1 to 4 decodable"),
        }
    }
}

impl core::error::Error for EncodingError {}

/// Decodes 1 to 4 characters into their value.
pub fn decode(chars: &[u8]) -> Result<u32, EncodingError> {
    if chars.is_empty() || chars.len() > 4 {
        return Err(EncodingError::BadLength { len: chars.len() });
    }
    let mut v: u32 = 0;
    for &c in chars {
        if !(0x30..=0x6F).contains(&c) {
            return Err(EncodingError::InvalidChar { byte: c });
        }
        v = (v << 6) | u32::from(c - 0x30);
    }
    Ok(v)
}

/// Encodes `value` into the first `encoding.chars()` bytes of `out`; returns that length.
pub fn encode(value: u32, encoding: Encoding, out: &mut [u8]) -> Result<usize, EncodeError> {
    let n = encoding.chars();
    if value > encoding.max() {
        return Err(EncodeError::ValueTooLarge {
            value,
            max: encoding.max(),
        });
    }
    super::ensure_len(out, n)?;
    for (i, c) in out[..n].iter_mut().enumerate() {
        let shift = 6 * (n - 1 - i);
        *c = ((value >> shift) & 0x3F) as u8 + 0x30;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_extremes() {
        for enc in [Encoding::Two, Encoding::Three, Encoding::Four] {
            let mut b = [0u8; 4];
            for v in [0, 1, enc.max()] {
                let n = encode(v, enc, &mut b).unwrap();
                assert_eq!(decode(&b[..n]), Ok(v));
            }
            assert!(encode(enc.max() + 1, enc, &mut b).is_err());
        }
        assert_eq!(
            decode(b"0p"),
            Err(EncodingError::InvalidChar { byte: b'p' })
        );
    }
}
