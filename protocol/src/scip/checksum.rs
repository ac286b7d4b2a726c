//! The SCIP line sum (docs/scip.md §1 "Checksum"): add the bytes before the sum character, keep the
//! low 6 bits, add 0x30, so a sum is always in `0x30..=0x6F`.

/// The sum character of `bytes`.
pub const fn sum(bytes: &[u8]) -> u8 {
    let mut total: u32 = 0;
    let mut i = 0;
    while i < bytes.len() {
        total += bytes[i] as u32;
        i += 1;
    }
    (total & 0x3F) as u8 + 0x30
}

/// Whether a line (its content, without the LF) ends in a correct sum.
///
/// Two forms are accepted, as urg_c does (docs/scip.md §1): the sum of everything before the sum
/// character, or, for info lines `NAME:value;S`, the sum of everything before the `;`. Real
/// sensors use the second form on every info line.
///
/// Under `cfg(fuzzing)` (cargo-fuzz builds) any sum character is accepted, so a fuzzer reaches
/// what lies behind the check; the line must still have content before its sum character.
pub fn line_sum_ok(line: &[u8]) -> bool {
    let Some((&s, body)) = line.split_last() else {
        return false;
    };
    if body.is_empty() {
        return false;
    }
    if cfg!(fuzzing) || sum(body) == s {
        return true;
    }
    match body.split_last() {
        Some((&b';', info)) => !info.is_empty() && sum(info) == s,
        _ => false,
    }
}

/// Whether a received sum character `got` is accepted where `expected` was computed: equality,
/// or anything under `cfg(fuzzing)` (see [`line_sum_ok`]).
pub(crate) const fn sum_accepted(got: u8, expected: u8) -> bool {
    cfg!(fuzzing) || got == expected
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_and_info_sums() {
        assert_eq!(sum(b"00"), b'P');
        assert_eq!(sum(b"99"), b'b');
        assert!(line_sum_ok(b"DMIN:20;4"));
        assert!(line_sum_ok(b"00P"));
        assert!(!line_sum_ok(b"00Q"));
        assert!(!line_sum_ok(b"P"));
        assert!(!line_sum_ok(b";"));
    }
}
