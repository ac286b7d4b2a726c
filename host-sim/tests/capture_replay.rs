//! `rota-sim run --capture` and `rota-sim replay`: a short mission captured and replayed, edited
//! captures, damaged captures, determinism (docs/interfaces.md "rota-sim replay CAPTURE").

use rota_host_sim::capture::{fix_record_crc, read_capture, record_spans, CaptureError};
use rota_host_sim::replay::{replay, ReplayOutcome};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

// Re-declared from docs/capture-format.md, not imported.
const FILE_HEADER: usize = 12;
const RECORD_HEADER: usize = 16;
const KIND_DATA: u8 = 2;
const LINK_URG: u8 = 1;
const LINK_GP9: u8 = 2;
const LINK_BASE: u8 = 3;
const TO_DEVICE: u8 = 0;
const TO_HOST: u8 = 1;
const SUB_EXCHANGE: u8 = 1;
// docs/gp9.md register map: POSITION_N, a big-endian float32, metres north of home.
/// DREG_EULER_PHI_THETA: the Euler batch (roll/pitch word, then yaw in the next word's top half).
const GP9_EULER: u8 = 0x78;

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rota-sim"))
}

fn world() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/thesis-simple.toml")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rota-capture-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Runs a 15 s mission (datasheet noise, so the seed matters) with a capture; its bytes.
fn capture_run(name: &str) -> Vec<u8> {
    let path = scratch(name);
    let out = sim()
        .args(["run", "--world"])
        .arg(world())
        .args([
            "--max-sim-time",
            "15",
            "--noise",
            "datasheet",
            "--seed",
            "7",
        ])
        .args(["--quiet", "--json", "--capture"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read(&path).unwrap()
}

/// The capture every test starts from (made once).
fn base_capture() -> &'static [u8] {
    static CAP: OnceLock<Vec<u8>> = OnceLock::new();
    CAP.get_or_init(|| capture_run("base.rcap"))
}

fn replay_cli(name: &str, bytes: &[u8]) -> Output {
    let path = scratch(name);
    std::fs::write(&path, bytes).unwrap();
    sim().arg("replay").arg(&path).output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// (offset, length, codes, time) of every record.
fn records(bytes: &[u8]) -> Vec<(usize, usize, [u8; 4], u64)> {
    record_spans(bytes)
        .into_iter()
        .map(|(off, len)| {
            let h = &bytes[off..off + RECORD_HEADER];
            let t = u64::from_le_bytes(h[4..12].try_into().unwrap());
            (off, len, [h[0], h[1], h[2], h[3]], t)
        })
        .collect()
}

#[test]
fn a_capture_replays_identically() {
    let bytes = base_capture();
    let out = replay_cli("identical.rcap", bytes);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}{}",
        stdout(&out),
        stderr(&out)
    );
    let line = stdout(&out);
    assert!(line.contains("identical"), "{line}");
    // The capture holds all three links in both directions.
    let codes: Vec<[u8; 4]> = records(bytes).iter().map(|r| r.2).collect();
    for (link, dir) in [
        (LINK_URG, TO_DEVICE),
        (LINK_URG, TO_HOST),
        (LINK_GP9, TO_DEVICE),
        (LINK_GP9, TO_HOST),
        (LINK_BASE, TO_DEVICE),
        (LINK_BASE, TO_HOST),
    ] {
        assert!(
            codes
                .iter()
                .any(|c| c[0] == KIND_DATA && c[1] == link && c[2] == dir),
            "no records for link {link} dir {dir}"
        );
    }
    // One base exchange per 10 ms cycle, the last one at the end record's time.
    let recs = records(bytes);
    let exchanges = recs
        .iter()
        .filter(|r| r.2 == [KIND_DATA, LINK_BASE, TO_DEVICE, SUB_EXCHANGE])
        .count() as u64;
    let end_time = recs.last().unwrap().3;
    assert_eq!(exchanges, end_time / 10_000 + 1);
    assert!(end_time > 1_000_000);
}

#[test]
fn the_same_seed_gives_byte_identical_captures() {
    let again = capture_run("again.rcap");
    assert!(again == base_capture(), "captures differ");
}

/// Packets inside a GP9 record payload: (start, total length), per docs/gp9.md (PT bits 7 has data,
/// 6 batch, 5..2 batch length; 16-bit big-endian sum checksum).
fn gp9_packets(p: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 7 <= p.len() {
        if &p[i..i + 3] != b"snp" {
            i += 1;
            continue;
        }
        let pt = p[i + 3];
        let data = match (pt & 0x80 != 0, pt & 0x40 != 0) {
            (false, _) => 0,
            (true, false) => 4,
            (true, true) => 4 * usize::from((pt >> 2) & 0x0f),
        };
        let len = 5 + data + 2;
        if i + len > p.len() {
            break;
        }
        out.push((i, len));
        i += len;
    }
    out
}

#[test]
fn an_edited_device_answer_makes_a_difference() {
    let mut bytes = base_capture().to_vec();
    // A GP9 Euler packet in the middle of the mission, while the robot drives.
    let (off, len, pkt) = records(&bytes)
        .into_iter()
        .filter(|r| r.2 == [KIND_DATA, LINK_GP9, TO_HOST, 0] && r.3 >= 5_000_000)
        .find_map(|(off, len, _, _)| {
            let payload = &bytes[off + RECORD_HEADER..off + len - 4];
            gp9_packets(payload)
                .into_iter()
                .find(|&(start, l)| l >= 19 && payload[start + 4] == GP9_EULER)
                .map(|pkt| (off, len, pkt))
        })
        .expect("a GP9 Euler packet after 5 s");
    let p0 = off + RECORD_HEADER + pkt.0;
    // The yaw (int16 at the second word's top half, 5215.19 per radian) turned by 2°: plausible
    // for the AHRS's ±1°, so the firmware takes it (a wildly wrong one would be refused, and a
    // wrong GPS position barely moves the estimate by design).
    let yaw = i16::from_be_bytes([bytes[p0 + 9], bytes[p0 + 10]]);
    bytes[p0 + 9..p0 + 11].copy_from_slice(&yaw.wrapping_add(182).to_be_bytes());
    // Keep the GP9 packet valid, so the firmware uses the edited value.
    let sum: u16 = bytes[p0..p0 + pkt.1 - 2]
        .iter()
        .fold(0u16, |s, &b| s.wrapping_add(u16::from(b)));
    bytes[p0 + pkt.1 - 2..p0 + pkt.1].copy_from_slice(&sum.to_be_bytes());
    assert!(fix_record_crc(&mut bytes, off, len));
    // Not damaged: the record's CRC is right.
    let capture = read_capture(&bytes).expect("the edited capture still reads");

    let out = replay_cli("edited-answer.rcap", &bytes);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}{}",
        stdout(&out),
        stderr(&out)
    );
    let line = stdout(&out);
    assert!(
        line.contains("difference") && line.contains("offset") && line.contains("expected"),
        "{line}"
    );
    match replay(&capture).unwrap() {
        ReplayOutcome::Different(d) => {
            // The firmware can only react after it got the edited packet.
            let t = u64::from_le_bytes(bytes[off + 4..off + 12].try_into().unwrap());
            assert!(d.time_us >= t, "{d:?} before the edit at {t} µs");
            assert_ne!(d.expected, d.got);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_edited_firmware_byte_is_reported_where_it_is() {
    let original = base_capture();
    let recs = records(original);
    // The 3rd byte the firmware sent the URG, and the 7th of a base exchange near the end.
    let mut urg_seen = 0usize;
    let mut target = None;
    for &(off, len, codes, t) in &recs {
        if codes == [KIND_DATA, LINK_URG, TO_DEVICE, 0] {
            let n = len - RECORD_HEADER - 4;
            if urg_seen + n > 2 {
                target = Some((off, len, off + RECORD_HEADER + (2 - urg_seen), t));
                break;
            }
            urg_seen += n;
        }
    }
    let (off, len, at, t) = target.expect("URG commands");
    let mut bytes = original.to_vec();
    let was = bytes[at];
    bytes[at] ^= 0x01;
    assert!(fix_record_crc(&mut bytes, off, len));
    let capture = read_capture(&bytes).unwrap();
    match replay(&capture).unwrap() {
        ReplayOutcome::Different(d) => {
            assert_eq!(d.link.name(), "urg");
            assert_eq!(d.offset, 2);
            assert_eq!(d.expected, Some(was ^ 0x01));
            assert_eq!(d.got, Some(was));
            assert_eq!(d.time_us, t);
        }
        other => panic!("{other:?}"),
    }

    // Base: exchange n has its subtype byte at stream offset 21·n (after the start-up mailbox
    // transactions, 13 bytes each).
    let mut base_offset = 0u64;
    let mut exchanges = 0;
    let mut target = None;
    for &(off, len, codes, t) in &recs {
        match codes {
            [KIND_DATA, LINK_BASE, TO_DEVICE, sub] => {
                let n = (len - RECORD_HEADER - 4) as u64;
                if sub == SUB_EXCHANGE {
                    exchanges += 1;
                    if exchanges == 300 {
                        target = Some((off, len, t, base_offset));
                        break;
                    }
                }
                base_offset += 1 + n;
            }
            _ => continue,
        }
    }
    let (off, len, t, stream_at) = target.expect("300 exchanges");
    let mut bytes = original.to_vec();
    // Command byte 6 of the payload: wheel FR's setpoint, lowest byte.
    let at = off + RECORD_HEADER + 5;
    let was = bytes[at];
    bytes[at] ^= 0x80;
    assert!(fix_record_crc(&mut bytes, off, len));
    match replay(&read_capture(&bytes).unwrap()).unwrap() {
        ReplayOutcome::Different(d) => {
            assert_eq!(d.link.name(), "base");
            assert_eq!(d.offset, stream_at + 1 + 5);
            assert_eq!(d.expected, Some(was ^ 0x80));
            assert_eq!(d.got, Some(was));
            assert_eq!(d.time_us, t);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_corrupted_byte_is_damage_not_a_difference() {
    let original = base_capture();
    let recs = records(original);
    let (index, &(off, len, _, _)) = recs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.2 == [KIND_DATA, LINK_URG, TO_HOST, 0])
        .nth(20)
        .expect("URG replies");
    let mut bytes = original.to_vec();
    bytes[off + len / 2] ^= 0x04;
    assert!(matches!(
        read_capture(&bytes),
        Err(CaptureError::BadCrc { record, offset, .. }) if record == index as u64 && offset == off as u64
    ));
    let out = replay_cli("corrupted.rcap", &bytes);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}{}",
        stdout(&out),
        stderr(&out)
    );
    let msg = stderr(&out);
    assert!(msg.contains("damaged"), "{msg}");
    assert!(msg.contains(&format!("record {index}")), "{msg}");
    assert!(msg.contains(&format!("offset {off}")), "{msg}");
    assert!(!stdout(&out).contains("identical"));
}

#[test]
fn truncated_captures_are_damaged() {
    let original = base_capture();
    let recs = records(original);
    let (last_off, _, _, _) = *recs.last().unwrap();
    let cuts = [
        FILE_HEADER - 3,
        FILE_HEADER + 5,
        recs[10].0 + 7,
        original.len() / 2,
        // Exactly at a record boundary: only the end record is missing.
        last_off,
        original.len() - 1,
    ];
    for cut in cuts {
        let out = replay_cli(&format!("cut-{cut}.rcap"), &original[..cut]);
        assert_eq!(out.status.code(), Some(2), "cut at {cut}: {}", stdout(&out));
        let msg = stderr(&out);
        assert!(
            msg.contains("damaged") && msg.contains("truncated"),
            "cut at {cut}: {msg}"
        );
    }
    assert!(matches!(
        read_capture(&original[..last_off]),
        Err(CaptureError::Truncated { record, offset }) if record == recs.len() as u64 - 1 && offset == last_off as u64
    ));
}

#[test]
fn bad_replay_arguments_exit_2() {
    let out = sim().arg("replay").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = sim()
        .arg("replay")
        .arg(scratch("does-not-exist.rcap"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = replay_cli("not-a-capture.rcap", b"type octile\nheight 1\n");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn the_thesis_planner_with_a_metres_goal_replays_identically() {
    let path = scratch("thesis.rcap");
    let out = sim()
        .args(["run", "--world"])
        .arg(world())
        .args([
            "--planner",
            "thesis",
            "--goal-metres",
            "--max-sim-time",
            "6",
        ])
        .args(["--quiet", "--capture"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&path).unwrap();
    let capture = read_capture(&bytes).unwrap();
    assert_eq!(capture.params.planner.name(), "thesis");
    assert!(!capture.params.goal_as_latlon);
    let out = sim().arg("replay").arg(&path).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}{}",
        stdout(&out),
        stderr(&out)
    );
    assert!(stdout(&out).contains("identical"));
}
