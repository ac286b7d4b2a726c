//! Property tests: encode/parse round trips, chunking-independent framing, hostile bytes.

use proptest::prelude::*;
use rota_protocol::scip::{
    Body, Command, Encoding, InfoLine, Reply, ReplyFramer, ReplyRepr, Request, RequestSplitter,
    ScanRange, Status, StatusLine, Tag,
};

/// The sum, re-declared: low 6 bits of the byte total, plus 0x30.
fn sum(bytes: &[u8]) -> u8 {
    (bytes.iter().map(|&b| u32::from(b)).sum::<u32>() & 0x3F) as u8 + 0x30
}

fn encoding() -> impl Strategy<Value = Encoding> {
    prop_oneof![Just(Encoding::Two), Just(Encoding::Three)]
}

fn range() -> impl Strategy<Value = ScanRange> {
    (0u16..=9999, 0u16..=9999, 0u8..=99).prop_map(|(start, end, cluster)| ScanRange {
        start,
        end,
        cluster,
    })
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        Just(Command::Version),
        Just(Command::Parameters),
        Just(Command::Info),
        Just(Command::LaserOn),
        Just(Command::Quit),
        Just(Command::Reset),
        Just(Command::Scip2),
        (0u8..=9).prop_map(Command::TimeAdjust),
        (0u8..=9).prop_map(Command::Sensitivity),
        (0u32..=999_999).prop_map(Command::BitRate),
        (0u8..=99).prop_map(Command::MotorSpeed),
        (encoding(), range()).prop_map(|(encoding, range)| Command::Single { encoding, range }),
        (encoding(), range(), 0u8..=9, 0u8..=99).prop_map(|(encoding, range, interval, scans)| {
            Command::Stream {
                encoding,
                range,
                interval,
                scans,
            }
        }),
    ]
}

fn tag_bytes() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![
            proptest::char::range('a', 'z'),
            proptest::char::range('A', 'Z'),
            proptest::char::range('0', '9'),
            Just(' '),
            Just('.'),
            Just('_'),
            Just('+'),
            Just('@'),
        ]
        .prop_map(|c| c as u8),
        0..=16,
    )
}

fn printable(max: usize, forbid: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(0x20u8..=0x7E, 0..=max)
        .prop_map(move |v| v.into_iter().filter(|b| !forbid.contains(b)).collect())
}

/// A request line as echoed: never empty (an empty first line is skipped as a boundary).
fn echo() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(0x20u8..=0x7E, 1..=40)
}

fn status() -> impl Strategy<Value = Status> {
    prop_oneof![
        Just(Status::Ok),
        Just(Status::ScanData),
        Just(Status::UndefinedCommandAlt),
        (1u8..=97).prop_map(Status::Command),
    ]
}

/// An arbitrary well-formed reply, as bytes.
fn reply_bytes() -> impl Strategy<Value = Vec<u8>> {
    let echo = echo();
    let info = proptest::collection::vec((printable(8, b":;"), printable(40, b";")), 0..6);
    let scan = (
        0u32..(1 << 24),
        encoding(),
        proptest::collection::vec(0u16..=4095, 0..800),
    );
    (
        echo,
        status(),
        prop_oneof![
            Just(None),
            info.prop_map(|i| Some((Some(i), None))),
            scan.prop_map(|s| Some((None, Some(s)))),
        ],
    )
        .prop_map(|(echo, status, body)| {
            let infos: Vec<InfoLine>;
            let storage;
            let body = match &body {
                None => Body::Empty,
                Some((Some(i), _)) => {
                    storage = i.clone();
                    infos = storage
                        .iter()
                        .filter(|(n, _)| !n.is_empty())
                        .map(|(n, v)| InfoLine { name: n, value: v })
                        .collect();
                    Body::Info(&infos)
                }
                Some((_, Some((t, e, v)))) => Body::Scan {
                    timestamp: *t,
                    encoding: *e,
                    values: v,
                },
                _ => Body::Empty,
            };
            let repr = ReplyRepr {
                echo: &echo,
                status: StatusLine::Scip2(status),
                body,
            };
            let mut out = vec![0u8; repr.buffer_len()];
            let n = repr.emit(&mut out).expect("emit");
            assert_eq!(n, out.len());
            out
        })
}

proptest! {
    #[test]
    fn requests_round_trip(cmd in command(), tag in proptest::option::of(tag_bytes())) {
        let req = Request { command: cmd, tag: tag.as_deref().map(|t| Tag::new(t).unwrap()) };
        let mut out = [0u8; 64];
        let n = req.emit(&mut out).unwrap();
        prop_assert_eq!(n, req.buffer_len());
        prop_assert_eq!(out[n - 1], b'\n');
        let back = Request::parse(&out[..n - 1]).unwrap();
        prop_assert_eq!(back, req);
        let short = n - 1;
        prop_assert!(req.emit(&mut out[..short]).is_err());
    }

    #[test]
    fn scan_replies_round_trip(
        echo in echo(),
        time in 0u32..(1 << 24),
        enc in encoding(),
        values in proptest::collection::vec(0u16..=4095, 0..800),
    ) {
        let repr = ReplyRepr {
            echo: &echo,
            status: StatusLine::Scip2(Status::ScanData),
            body: Body::Scan { timestamp: time, encoding: enc, values: &values },
        };
        let mut out = vec![0u8; repr.buffer_len()];
        let n = repr.emit(&mut out).unwrap();
        let reply = Reply::parse(&out[..n]).unwrap();
        prop_assert_eq!(reply.echo(), &echo[..]);
        prop_assert_eq!(reply.status(), StatusLine::Scip2(Status::ScanData));
        let scan = reply.scan(enc).unwrap();
        prop_assert_eq!(scan.timestamp, time);
        let mut back = vec![0u16; values.len()];
        prop_assert_eq!(scan.decode_into(&mut back), Ok(values.len()));
        prop_assert_eq!(back, values);
        // Every line fits the 64-character rule.
        for line in reply.lines().skip(1) {
            prop_assert!(line.len() <= 65);
        }
    }

    #[test]
    fn info_replies_round_trip(
        echo in printable(20, b""),
        lines in proptest::collection::vec((printable(8, b":;"), printable(40, b";")), 0..8),
    ) {
        let lines: Vec<_> = lines.into_iter().filter(|(n, _)| !n.is_empty()).collect();
        let info: Vec<InfoLine> = lines.iter().map(|(n, v)| InfoLine { name: n, value: v }).collect();
        let repr = ReplyRepr { echo: &echo, status: StatusLine::Scip2(Status::Ok), body: Body::Info(&info) };
        let mut out = vec![0u8; repr.buffer_len()];
        let n = repr.emit(&mut out).unwrap();
        let reply = Reply::parse(&out[..n]).unwrap();
        let back: Vec<InfoLine> = reply.info_lines().map(Result::unwrap).collect();
        prop_assert_eq!(back, info);
    }

    #[test]
    fn framing_does_not_depend_on_chunking(
        replies in proptest::collection::vec(reply_bytes(), 1..4),
        cuts in proptest::collection::vec(0usize..5000, 0..12),
    ) {
        let stream: Vec<u8> = replies.concat();
        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c % (stream.len() + 1)).collect();
        cuts.sort_unstable();
        let mut framer: ReplyFramer = ReplyFramer::new();
        let mut got = Vec::new();
        let mut last = 0;
        for end in cuts.into_iter().chain([stream.len()]) {
            let mut chunk = &stream[last..end];
            last = end;
            while !chunk.is_empty() {
                if let Some(r) = framer.push_slice(&mut chunk).unwrap() {
                    got.push(r.to_vec());
                }
            }
        }
        prop_assert_eq!(got, replies);
    }

    #[test]
    fn hostile_bytes_never_panic_nor_yield_bad_sums(
        bytes in proptest::collection::vec(
            prop_oneof![Just(b'\n'), 0x30u8..0x70, any::<u8>()], 0..4000),
    ) {
        let mut framer: ReplyFramer = ReplyFramer::new();
        for &b in &bytes {
            if let Ok(Some(r)) = framer.push(b) {
                prop_assert!(r.ends_with(b"\n\n"));
                if let Ok(reply) = Reply::parse(r) {
                    if let StatusLine::Scip2(_) = reply.status() {
                        let lines: Vec<&[u8]> = r.split(|&b| b == b'\n').collect();
                        let st = lines[1];
                        prop_assert_eq!(sum(&st[..2]), st[2]);
                    }
                    for line in reply.lines() {
                        let (s, body) = line.split_last().unwrap();
                        let info_ok = body.last() == Some(&b';') && sum(&body[..body.len() - 1]) == *s;
                        prop_assert!(sum(body) == *s || info_ok);
                    }
                    if let Ok(scan) = reply.scan(Encoding::Three) {
                        let mut out = vec![0u16; scan.len()];
                        let _ = scan.decode_into(&mut out);
                    }
                }
            }
        }
        let mut splitter: RequestSplitter = RequestSplitter::new();
        for &b in &bytes {
            if let Ok(Some(line)) = splitter.push(b) {
                prop_assert!(!line.is_empty() && line.len() <= 64);
                prop_assert!(!line.contains(&b'\n') && !line.contains(&b'\r'));
                let _ = Request::parse(line);
            }
        }
    }
}
