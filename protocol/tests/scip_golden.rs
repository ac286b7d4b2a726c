//! Golden vectors from docs/scip.md (real recordings R1/R3 and computed tables), re-declared here.

use rota_protocol::scip::{
    countdown_echo, decode, encode, sum, Body, Command, EncodeError, Encoding, InfoLine, Reply,
    ReplyError, ReplyFramer, ReplyRepr, Request, RequestError, RequestSplitter, ScanRange, Status,
    StatusLine, Tag,
};

const VV_R1: &[u8] = b"VV\n00P\nVEND:Hokuyo Automatic Co.,Ltd.;[\nPROD:SOKUIKI Sensor URG-04LX;[\nFIRM:3.1.04(02/Aug./2007);a\nPROT:SCIP 2.0;N\nSERI:H0706400;F\n\n";
const PP_R1: &[u8] = b"PP\n00P\nMODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\nDMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e\n\n";
const II_R1: &[u8] = b"II\n00P\nMODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\nLASR:ON;9\nSCSP:Initial(600[rpm])<-Default setting by user;A\nMESM:CLASSIC;^\nSBPS:19200[bps]<-Default setting by user;A\nTIME:6A55F8;8\nSTAT:Sensor works well.;8\n\n";

#[test]
fn real_info_replies_parse_and_sums_check() {
    let vv = Reply::parse(VV_R1).unwrap();
    assert_eq!(vv.echo(), b"VV");
    assert!(vv.status().is_ok());
    assert_eq!(vv.lines().count(), 5);
    assert_eq!(vv.info(b"PROT"), Some(&b"SCIP 2.0"[..]));
    let pp = Reply::parse(PP_R1).unwrap();
    assert_eq!(pp.lines().count(), 8);
    assert_eq!(pp.info(b"AMAX"), Some(&b"725"[..]));
    assert_eq!(pp.info(b"ARES"), Some(&b"1024"[..]));
    let ii = Reply::parse(II_R1).unwrap();
    assert_eq!(ii.lines().count(), 7);
    assert_eq!(ii.info(b"TIME"), Some(&b"6A55F8"[..]));
    for line in [
        &b"PROD:SOKUIKI Sensor URG-04LX-UG01(Simple-URG);["[..],
        b"FIRM:3.4.03(17/Dec./2012);T",
        b"SERI:H1510998;V",
        b"DMIN:20;4",
        b"LASR:OFF;7",
    ] {
        let (s, content) = line.split_last().unwrap();
        assert_eq!(sum(&content[..content.len() - 1]), *s, "{line:?}");
    }
}

#[test]
fn info_lines_re_encode_byte_for_byte() {
    for real in [VV_R1, PP_R1, II_R1] {
        let reply = Reply::parse(real).unwrap();
        let lines: Vec<InfoLine> = reply.info_lines().map(Result::unwrap).collect();
        let repr = ReplyRepr {
            echo: reply.echo(),
            status: reply.status(),
            body: Body::Info(&lines),
        };
        let mut out = [0u8; 512];
        let n = repr.emit(&mut out).unwrap();
        assert_eq!(n, repr.buffer_len());
        assert_eq!(&out[..n], real);
    }
}

#[test]
fn a_corrupted_info_sum_is_rejected() {
    let mut bad = PP_R1.to_vec();
    let pos = bad.windows(9).position(|w| w == b"DMIN:20;4").unwrap();
    bad[pos + 8] = b'5';
    assert_eq!(
        Reply::parse(&bad),
        Err(ReplyError::LineChecksum { line: 1 })
    );
}

#[test]
fn encodings_match_the_spec_examples() {
    assert_eq!(decode(b"CB"), Ok(1234));
    assert_eq!(decode(b"1Dh"), Ok(5432));
    assert_eq!(decode(b"m2@0"), Ok(16_000_000));
    assert_eq!(decode(b"JUGn"), Ok(6_968_830));
    let mut b = [0u8; 4];
    assert_eq!(encode(1234, Encoding::Two, &mut b), Ok(2));
    assert_eq!(&b[..2], b"CB");
    assert_eq!(encode(5432, Encoding::Three, &mut b), Ok(3));
    assert_eq!(&b[..3], b"1Dh");
    assert_eq!(encode(16_000_000, Encoding::Four, &mut b), Ok(4));
    assert_eq!(&b, b"m2@0");
    assert_eq!(
        encode(4096, Encoding::Two, &mut b),
        Err(EncodeError::ValueTooLarge {
            value: 4096,
            max: 4095
        })
    );
}

#[test]
fn status_sums_table() {
    let table =
        "00P 01Q 02R 03S 04T 05U 06V 07W 10Q 98a 99b 0Aa 0Bb 0Cc 0Dd 0Ee 0Ff 0Gg 0Hh 0Ii 0Ll 0Mm";
    for entry in table.split(' ') {
        let b = entry.as_bytes();
        assert_eq!(sum(&b[..2]), b[2], "{entry}");
        let reply = [b[0], b[1], b[2]];
        let mut bytes = b"XX\n".to_vec();
        bytes.extend_from_slice(&reply);
        bytes.extend_from_slice(b"\n\n");
        let parsed = Reply::parse(&bytes).unwrap();
        let StatusLine::Scip2(st) = parsed.status() else {
            panic!("not scip2")
        };
        assert_eq!(st.code(), [b[0], b[1]]);
    }
    assert_eq!(Status::from_code(*b"10"), Status::Command(10));
    assert_eq!(Status::from_code(*b"0E"), Status::UndefinedCommandAlt);
    assert_eq!(Status::from_code(*b"0L"), Status::Unknown(*b"0L"));
    assert_eq!(Status::from_code(*b"99"), Status::ScanData);
}

#[test]
fn real_gd_first_lines() {
    // R1: GD0044072501 reply head; `_` is the first data line's sum, and its last `0` starts a
    // value that continues on the next line.
    let head = b"GD0044072501\n00P\nJUGnD\n06806806706105m05m05h05c05c05c05`05]05Z05W05W05U05S05O05S05P05P0_\n5P05P";
    let mut bytes = head.to_vec();
    // Close the second line with its sum to make a whole reply.
    let second = b"5P05P";
    bytes.push(sum(second));
    bytes.extend_from_slice(b"\n\n");
    let reply = Reply::parse(&bytes).unwrap();
    assert_eq!(reply.echo(), b"GD0044072501");
    let scan = reply.scan(Encoding::Three).unwrap();
    assert_eq!(scan.timestamp, 6_968_830);
    let values: Vec<u32> = scan.values().map(Result::unwrap).collect();
    assert_eq!(values.len(), (64 + 5) / 3);
    assert_eq!(values[0], decode(b"068").unwrap());
    assert_eq!(values[0], 6 * 64 + 8);
    // The value spanning the line break: "0" + "5P".
    assert_eq!(values[21], decode(b"05P").unwrap());
}

#[test]
fn gd_full_scan_is_2134_bytes() {
    let values: Vec<u16> = (0..682).map(|i| (i * 7 % 5600) as u16 + 20).collect();
    let repr = ReplyRepr {
        echo: b"GD0044072501",
        status: StatusLine::Scip2(Status::Ok),
        body: Body::Scan {
            timestamp: 6_968_830,
            encoding: Encoding::Three,
            values: &values,
        },
    };
    assert_eq!(repr.buffer_len(), 2134);
    let mut out = vec![0u8; 3000];
    let n = repr.emit(&mut out).unwrap();
    assert_eq!(n, 2134);
    let bytes = &out[..n];
    // echo 13 + status 4 + timestamp 6 + 31 x (64+2) + (62+2) + final LF 1
    let lines: Vec<&[u8]> = bytes[..n - 1].split(|&b| b == b'\n').collect();
    assert_eq!(lines.len(), 1 + 1 + 1 + 32 + 1);
    assert_eq!(lines[0].len(), 12);
    assert_eq!(lines[2].len(), 5);
    for l in &lines[3..34] {
        assert_eq!(l.len(), 65);
    }
    assert_eq!(lines[34].len(), 63);
    assert_eq!(lines[35].len(), 0);
    let reply = Reply::parse(bytes).unwrap();
    let scan = reply.scan(Encoding::Three).unwrap();
    assert_eq!(scan.len(), 682);
    let mut back = [0u16; 682];
    assert_eq!(scan.decode_into(&mut back), Ok(682));
    assert_eq!(&back[..], &values[..]);
    let mut small = [0u8; 2133];
    assert_eq!(
        repr.emit(&mut small),
        Err(EncodeError::BufferTooShort {
            needed: 2134,
            got: 2133
        })
    );
}

#[test]
fn md_countdown_echo() {
    // R2: "ME0000108001101" acknowledged as sent; its only scan carries "00".
    let mut out = [0u8; 32];
    let n = countdown_echo(b"MD0044072501003", 2, &mut out).unwrap();
    assert_eq!(&out[..n], b"MD0044072501002");
    let n = countdown_echo(b"MS0044072501103;abc", 0, &mut out).unwrap();
    assert_eq!(&out[..n], b"MS0044072501100;abc");
    assert_eq!(
        countdown_echo(b"GD0044072501", 0, &mut out),
        Err(EncodeError::NotAStreamEcho)
    );
    let ack = b"MD0044072501003\n00P\n\n";
    let r = Reply::parse(ack).unwrap();
    assert_eq!(r.lines().count(), 0);
    assert!(r.status().is_ok());
}

#[test]
fn requests_parse_and_encode() {
    let cases: &[(&[u8], Command)] = &[
        (b"VV", Command::Version),
        (b"PP", Command::Parameters),
        (b"II", Command::Info),
        (b"BM", Command::LaserOn),
        (b"QT", Command::Quit),
        (b"RS", Command::Reset),
        (b"TM0", Command::TimeAdjust(0)),
        (b"TM1", Command::TimeAdjust(1)),
        (b"TM2", Command::TimeAdjust(2)),
        (b"SS115200", Command::BitRate(115_200)),
        (b"CR00", Command::MotorSpeed(0)),
        (b"HS1", Command::Sensitivity(1)),
        (b"SCIP2.0", Command::Scip2),
        (
            b"GD0044072501",
            Command::Single {
                encoding: Encoding::Three,
                range: ScanRange {
                    start: 44,
                    end: 725,
                    cluster: 1,
                },
            },
        ),
        (
            b"GS0000076802",
            Command::Single {
                encoding: Encoding::Two,
                range: ScanRange {
                    start: 0,
                    end: 768,
                    cluster: 2,
                },
            },
        ),
        (
            b"MD0044072501000",
            Command::Stream {
                encoding: Encoding::Three,
                range: ScanRange {
                    start: 44,
                    end: 725,
                    cluster: 1,
                },
                interval: 0,
                scans: 0,
            },
        ),
        (
            b"MS0100020003907",
            Command::Stream {
                encoding: Encoding::Two,
                range: ScanRange {
                    start: 100,
                    end: 200,
                    cluster: 3,
                },
                interval: 9,
                scans: 7,
            },
        ),
    ];
    for (line, command) in cases {
        let req = Request::parse(line).unwrap();
        assert_eq!(req.command, *command, "{line:?}");
        assert_eq!(req.tag, None);
        let mut out = [0u8; 40];
        let n = req.emit(&mut out).unwrap();
        assert_eq!(&out[..n - 1], *line);
        assert_eq!(out[n - 1], b'\n');
    }
    let tagged = Request::parse(b"TM1;a").unwrap();
    assert_eq!(tagged.command, Command::TimeAdjust(1));
    assert_eq!(tagged.tag.unwrap().as_bytes(), b"a");
    let mut out = [0u8; 40];
    let n = Request::parse(b"MD0044072501000;x 1.y_+@Z")
        .unwrap()
        .emit(&mut out)
        .unwrap();
    assert_eq!(&out[..n], b"MD0044072501000;x 1.y_+@Z\n");
}

#[test]
fn request_errors() {
    assert_eq!(
        Request::parse(b"QT;12345678901234567"),
        Err(RequestError::TagTooLong { len: 17 })
    );
    assert!(Request::parse(b"QT;1234567890123456").is_ok());
    assert_eq!(
        Request::parse(b"QT;a-b"),
        Err(RequestError::TagInvalidChar { byte: b'-' })
    );
    assert_eq!(
        Tag::new(b"a;b"),
        Err(RequestError::TagInvalidChar { byte: b';' })
    );
    assert_eq!(
        Request::parse(b"ME0044072501000"),
        Err(RequestError::UnknownCommand { symbol: *b"ME" })
    );
    assert_eq!(
        Request::parse(b"%ST"),
        Err(RequestError::UnknownCommand { symbol: *b"%S" })
    );
    assert_eq!(
        Request::parse(b"GD00440725"),
        Err(RequestError::TooFewParameters { needed: 10, got: 8 })
    );
    assert_eq!(
        Request::parse(b"GD0044072501X"),
        Err(RequestError::TrailingParameters { extra: 1 })
    );
    assert_eq!(
        Request::parse(b"MD00440725010x0"),
        Err(RequestError::NotNumeric {
            symbol: *b"MD",
            field: 4
        })
    );
    assert_eq!(
        Request::parse(b"SS01920a"),
        Err(RequestError::NotNumeric {
            symbol: *b"SS",
            field: 0
        })
    );
    let mut short = [0u8; 3];
    assert_eq!(Request::parse(b"VV").unwrap().emit(&mut short), Ok(3));
    assert_eq!(
        Request::parse(b"BM").unwrap().emit(&mut short[..2]),
        Err(EncodeError::BufferTooShort { needed: 3, got: 2 })
    );
}

#[test]
fn framer_handles_three_replies_at_once_and_garbage() {
    let mut stream = Vec::new();
    stream.extend_from_slice(b"\x00\xffjunk\n\n");
    stream.extend_from_slice(VV_R1);
    stream.extend_from_slice(PP_R1);
    stream.extend_from_slice(b"QT\n00P\n\n");
    let mut f: ReplyFramer = ReplyFramer::new();
    let mut got: Vec<Vec<u8>> = Vec::new();
    let mut errors = 0;
    let mut input = &stream[..];
    while !input.is_empty() {
        match f.push_slice(&mut input) {
            Ok(Some(r)) => got.push(r.to_vec()),
            Ok(None) => {}
            Err(_) => errors += 1,
        }
    }
    assert_eq!(errors, 1);
    assert_eq!(
        got,
        vec![VV_R1.to_vec(), PP_R1.to_vec(), b"QT\n00P\n\n".to_vec()]
    );
}

#[test]
fn framer_rejects_overlong_line_and_recovers() {
    let mut f: ReplyFramer = ReplyFramer::new();
    let mut errs = 0;
    for _ in 0..300 {
        if f.push(b'A').is_err() {
            errs += 1;
        }
    }
    assert_eq!(errs, 1);
    let mut got = None;
    for &b in b"\n\nBM\n02R\n\n" {
        if let Ok(Some(r)) = f.push(b) {
            got = Some(r.to_vec());
        }
    }
    assert_eq!(got.as_deref(), Some(&b"BM\n02R\n\n"[..]));
}

#[test]
fn splitter_accepts_lf_cr_crlf_and_partial_lines() {
    let mut s: RequestSplitter = RequestSplitter::new();
    let mut lines: Vec<Vec<u8>> = Vec::new();
    for chunk in [&b"\nQT"[..], b"\r\nP", b"P\rVV\n\n", b"BM"] {
        for &b in chunk {
            if let Ok(Some(l)) = s.push(b) {
                lines.push(l.to_vec());
            }
        }
    }
    assert_eq!(lines, vec![b"QT".to_vec(), b"PP".to_vec(), b"VV".to_vec()]);
    assert!(s.has_partial());
    let mut errs = 0;
    for _ in 0..100 {
        if s.push(b'x').is_err() {
            errs += 1;
        }
    }
    assert_eq!(errs, 1);
    assert_eq!(s.push(b'\n'), Ok(None));
    for &b in b"II" {
        assert_eq!(s.push(b), Ok(None));
    }
    assert_eq!(s.push(b'\n'), Ok(Some(&b"II"[..])));
}

#[test]
fn reply_packet_checks_its_buffer() {
    use rota_protocol::scip::ReplyPacket;
    let p = ReplyPacket::new_checked(&b"QT\n00P\n\n"[..]).unwrap();
    assert_eq!(p.reply().unwrap().echo(), b"QT");
    assert_eq!(
        ReplyPacket::new_checked(&b"QT\n00Q\n\n"[..]),
        Err(ReplyError::StatusChecksum {
            got: b'Q',
            expected: b'P'
        })
    );
    assert_eq!(
        ReplyPacket::new_unchecked(&b"QT\n00P\n"[..]).check_len(),
        Err(ReplyError::Unterminated)
    );
}
