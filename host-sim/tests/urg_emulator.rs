//! The emulated URG-04LX-UG01 alone, checked with rota-protocol's parsers and byte fixtures
//! re-declared from docs/scip.md.

use rota_host_sim::devices::urg::{UrgEmulator, UrgEmulatorConfig, DEVICE_STEPS};
use rota_protocol::scip::{Encoding, Reply, ReplyFramer, Status, StatusLine};

fn readings(k: u16) -> [u16; DEVICE_STEPS] {
    let mut r = [0u16; DEVICE_STEPS];
    for (i, v) in r.iter_mut().enumerate() {
        *v = 20 + ((i as u16).wrapping_mul(11).wrapping_add(k * 97)) % 5000;
    }
    r[100] = 0;
    r[101] = 7;
    r
}

struct Bench {
    emu: UrgEmulator,
    framer: ReplyFramer,
    k: u16,
    now_us: u64,
}

impl Bench {
    fn new(config: UrgEmulatorConfig) -> Self {
        Self {
            emu: UrgEmulator::new(config),
            framer: ReplyFramer::new(),
            k: 0,
            now_us: 0,
        }
    }

    /// Sends `bytes`, advances to `until_us` in 10 ms polls, returns the replies (raw bytes).
    fn exchange(&mut self, bytes: &[u8], until_us: u64) -> Vec<Vec<u8>> {
        self.emu.receive(self.now_us, bytes);
        let mut raw = Vec::new();
        loop {
            let k = &mut self.k;
            self.emu.poll(self.now_us, &mut |r| {
                *r = readings(*k);
                *k += 1;
            });
            self.emu.drain_output(&mut raw);
            if self.now_us >= until_us {
                break;
            }
            self.now_us = (self.now_us + 10_000).min(until_us);
        }
        let mut replies = Vec::new();
        for &b in &raw {
            if let Some(r) = self.framer.push(b).expect("emulator output frames") {
                replies.push(r.to_vec());
            }
        }
        assert!(!self.framer.is_mid_reply(), "a reply was cut short");
        replies
    }

    /// One request, answered at once: returns that single reply.
    fn ask(&mut self, line: &[u8]) -> Vec<u8> {
        let mut bytes = line.to_vec();
        bytes.push(b'\n');
        let t = self.now_us;
        let mut r = self.exchange(&bytes, t);
        assert_eq!(r.len(), 1, "{:?}", String::from_utf8_lossy(line));
        r.remove(0)
    }

    fn status(&mut self, line: &[u8]) -> [u8; 2] {
        let raw = self.ask(line);
        let reply = Reply::parse(&raw).unwrap();
        assert_eq!(reply.echo(), line);
        match reply.status() {
            StatusLine::Scip2(s) => s.code(),
            StatusLine::Scip1(c) => [c, b' '],
        }
    }
}

const PP_R1: &[u8] = b"PP\n00P\nMODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\nDMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e\n\n";
const VV_UG01: &[u8] = b"VV\n00P\nVEND:Hokuyo Automatic Co.,Ltd.;[\nPROD:SOKUIKI Sensor URG-04LX-UG01(Simple-URG);[\nFIRM:3.4.03(17/Dec./2012);T\nPROT:SCIP 2.0;N\nSERI:H1510998;V\n\n";

#[test]
fn info_commands_give_the_real_texts() {
    let mut b = Bench::new(UrgEmulatorConfig::default());
    assert_eq!(b.ask(b"PP"), PP_R1);
    assert_eq!(b.ask(b"VV"), VV_UG01);
    b.now_us = 0x6A_55F8 * 1000;
    let ii = b.ask(b"II");
    let reply = Reply::parse(&ii).unwrap();
    assert_eq!(reply.lines().count(), 7);
    assert_eq!(reply.info(b"LASR"), Some(&b"OFF"[..]));
    assert_eq!(reply.info(b"TIME"), Some(&b"6A55F8"[..]));
    assert_eq!(reply.info(b"STAT"), Some(&b"Sensor works well."[..]));
    assert!(ii.windows(10).any(|w| w == b"LASR:OFF;7"));
    assert_eq!(b.status(b"BM"), *b"00");
    let ii = b.ask(b"II");
    assert!(ii.windows(9).any(|w| w == b"LASR:ON;9"));
}

#[test]
fn stateful_statuses() {
    let mut b = Bench::new(UrgEmulatorConfig::default());
    assert_eq!(b.status(b"GD0044072501"), *b"10");
    assert_eq!(b.status(b"BM"), *b"00");
    assert!(b.emu.laser_on());
    assert_eq!(b.status(b"BM"), *b"02");
    assert_eq!(b.ask(b"BM"), b"BM\n02R\n\n");
    assert_eq!(b.status(b"QT"), *b"00");
    assert!(!b.emu.laser_on());
    assert_eq!(b.ask(b"CR00"), b"CR00\n03S\n\n");
    assert_eq!(b.status(b"CR05"), *b"00");
    assert_eq!(b.status(b"CR05"), *b"03");
    assert_eq!(b.status(b"CR11"), *b"02");
    assert_eq!(b.status(b"CR0x"), *b"01");
    assert_eq!(b.status(b"CR99"), *b"00");
    assert_eq!(b.status(b"SS019200"), *b"03");
    assert_eq!(b.status(b"SS115200"), *b"00");
    assert_eq!(b.status(b"SS115200"), *b"03");
    assert_eq!(b.status(b"SS123456"), *b"02");
    assert_eq!(b.status(b"SS11520x"), *b"01");
    assert_eq!(b.status(b"HS0"), *b"02");
    assert_eq!(b.status(b"HS1"), *b"00");
    assert_eq!(b.status(b"HS2"), *b"01");
    assert_eq!(b.status(b"BM"), *b"00");
    assert_eq!(b.status(b"RS"), *b"00");
    assert!(!b.emu.laser_on());
    assert_eq!(b.status(b"SS019200"), *b"03", "RS restores the bit rate");
    assert_eq!(b.status(b"GD0044076901"), *b"04");
    assert_eq!(b.status(b"GD0725004401"), *b"05");
    assert_eq!(b.status(b"MD0044072501x00"), *b"06");
}

#[test]
fn unknown_commands_and_bad_requests() {
    let mut b = Bench::new(UrgEmulatorConfig::default());
    for line in [
        &b"ME0044072501001"[..],
        b"GE0044072501",
        b"%ST",
        b"RB",
        b"DB",
    ] {
        assert_eq!(
            b.status(line),
            *b"0E",
            "{:?}",
            String::from_utf8_lossy(line)
        );
    }
    assert_eq!(b.status(b"GD00440725"), *b"0C");
    assert_eq!(b.status(b"QT;12345678901234567"), *b"0G");
    assert_eq!(b.status(b"QT;a-b"), *b"0H");
    assert_eq!(b.ask(b"QT;tag 1"), b"QT;tag 1\n00P\n\n");
}

#[test]
fn gd_with_the_laser_on_is_2134_bytes_of_the_measurement() {
    let mut b = Bench::new(UrgEmulatorConfig {
        clock_offset_ms: 6_968_000,
        ..Default::default()
    });
    assert_eq!(b.status(b"BM"), *b"00");
    b.now_us = 830_000;
    // Not at once: the scan that begins at 900 ms, complete at 1000 ms.
    assert!(b.exchange(b"GD0044072501\n", 990_000).is_empty());
    let raw = b.exchange(b"", 1_000_000).remove(0);
    assert_eq!(raw.len(), 2134);
    let reply = Reply::parse(&raw).unwrap();
    assert!(reply.status().is_ok());
    let scan = reply.scan(Encoding::Three).unwrap();
    assert_eq!(scan.timestamp, 6_968_900, "stamped with the scan's start");
    let mut v = [0u16; 682];
    assert_eq!(scan.decode_into(&mut v), Ok(682));
    let expected = readings(0);
    assert_eq!(&v[..], &expected[44..=725]);

    // Clustering: smallest valid value of each group; GS caps at 4095. Asked again at once:
    // the next scan, one period later.
    let raw = b.exchange(b"GS0099010303\n", 1_100_000).remove(0);
    let reply = Reply::parse(&raw).unwrap();
    let values: Vec<u32> = reply
        .scan(Encoding::Two)
        .unwrap()
        .values()
        .map(Result::unwrap)
        .collect();
    let r = readings(1);
    assert_eq!(values.len(), 2);
    let g0 = r[99..102]
        .iter()
        .copied()
        .filter(|&x| x >= 20)
        .min()
        .unwrap();
    let g1 = r[102..=103].iter().copied().min().unwrap();
    assert_eq!(
        values,
        vec![u32::from(g0.min(4095)), u32::from(g1.min(4095))]
    );
}

#[test]
fn md_countdown_and_laser_off_after_the_last_scan() {
    let mut b = Bench::new(UrgEmulatorConfig::default());
    let replies = b.exchange(b"MD0044072501003\n", 600_000);
    assert_eq!(replies[0], b"MD0044072501003\n00P\n\n");
    assert_eq!(replies.len(), 4);
    let mut times = Vec::new();
    for (i, raw) in replies[1..].iter().enumerate() {
        let reply = Reply::parse(raw).unwrap();
        let left = 2 - i;
        assert_eq!(reply.echo(), format!("MD00440725010{left:02}").as_bytes());
        assert_eq!(reply.status(), StatusLine::Scip2(Status::ScanData));
        assert_eq!(raw.len(), 2137);
        let scan = reply.scan(Encoding::Three).unwrap();
        let mut v = [0u16; 682];
        scan.decode_into(&mut v).unwrap();
        assert_eq!(&v[..], &readings(i as u16)[44..=725]);
        times.push(scan.timestamp);
    }
    assert_eq!(times, vec![0, 100, 200]);
    assert!(!b.emu.laser_on());
    assert!(!b.emu.streaming());

    // Interval 1: every other scan; unlimited: the field stays 00 until QT.
    let replies = b.exchange(b"MS0044072501100\n", 1_200_000);
    assert_eq!(replies[0], b"MS0044072501100\n00P\n\n");
    let times: Vec<u32> = replies[1..]
        .iter()
        .map(|r| {
            let reply = Reply::parse(r).unwrap();
            assert_eq!(reply.echo(), b"MS0044072501100");
            reply.scan(Encoding::Two).unwrap().timestamp
        })
        .collect();
    assert_eq!(times, vec![600, 800, 1000]);
    assert_eq!(b.status(b"MD0044072501000"), *b"0B");
    let replies = b.exchange(b"QT\n", 1_500_000);
    assert_eq!(replies, vec![b"QT\n00P\n\n".to_vec()]);
    assert!(!b.emu.laser_on());
}

#[test]
fn time_adjust_mode_refuses_other_commands() {
    let mut b = Bench::new(UrgEmulatorConfig {
        clock_offset_ms: 1000,
        ..Default::default()
    });
    assert_eq!(b.status(b"TM1"), *b"04");
    assert_eq!(b.status(b"TM2"), *b"03");
    assert_eq!(b.status(b"TM0"), *b"00");
    assert_eq!(b.status(b"TM0"), *b"02");
    assert_eq!(b.ask(b"QT"), b"QT\n0Ee\n\n");
    assert_eq!(b.status(b"BM"), *b"0E");
    b.now_us = 234_000;
    let raw = b.ask(b"TM1;a");
    let reply = Reply::parse(&raw).unwrap();
    assert_eq!(reply.echo(), b"TM1;a");
    assert_eq!(reply.timestamp(), Ok(1234));
    assert_eq!(b.status(b"TM5"), *b"01");
    assert_eq!(b.status(b"TM2"), *b"00");
    assert_eq!(b.status(b"QT"), *b"00");
}

#[test]
fn scip1_unit_switches_on_request() {
    let mut b = Bench::new(UrgEmulatorConfig {
        scip1_at_power_up: true,
        ..Default::default()
    });
    assert!(b.emu.in_scip1());
    assert_eq!(b.ask(b"QT"), b"QT\nE\n\n");
    assert_eq!(b.ask(b"SCIP2.0"), b"SCIP2.0\n0\n\n");
    assert!(!b.emu.in_scip1());
    assert_eq!(b.ask(b"QT"), b"QT\n00P\n\n");
}

#[test]
fn terminators_partial_lines_and_empty_lines() {
    let mut b = Bench::new(UrgEmulatorConfig::default());
    assert!(b.exchange(b"\n", 0).is_empty());
    assert!(b.exchange(b"Q", 0).is_empty());
    let r = b.exchange(b"T\r\nBM\rV", 0);
    assert_eq!(r, vec![b"QT\n00P\n\n".to_vec(), b"BM\n00P\n\n".to_vec()]);
    let r = b.exchange(b"V\n\r\n\n", 0);
    assert_eq!(r, vec![VV_UG01.to_vec()]);
}

#[test]
fn same_inputs_same_bytes() {
    let script: &[(u64, &[u8])] = &[
        (0, b"\n"),
        (5_000, b"QT\n"),
        (20_000, b"PP\nVV\nII\n"),
        (50_000, b"MD0044072501005\n"),
        (450_000, b"QT\n"),
    ];
    let run = || {
        let mut emu = UrgEmulator::new(UrgEmulatorConfig::default());
        let mut out = Vec::new();
        let mut k = 0u16;
        for t in (0..700_000u64).step_by(7_000) {
            for (at, bytes) in script {
                if *at >= t && *at < t + 7_000 {
                    emu.receive(t, bytes);
                }
            }
            emu.poll(t, &mut |r| {
                *r = readings(k);
                k += 1;
            });
            emu.drain_output(&mut out);
        }
        out
    };
    let a = run();
    assert!(a.len() > 3 * 2137);
    assert_eq!(a, run());
}

#[test]
fn requests_past_the_queue_limit_are_dropped_and_counted_but_only_behind_a_scan() {
    use rota_host_sim::devices::urg::MAX_QUEUED_REQUESTS;
    let mut b = Bench::new(UrgEmulatorConfig::default());
    // Laser off: each GD is answered at once (status 10), so none waits and none is lost.
    let many = b"GD0044072501\n".repeat(100);
    let replies = b.exchange(&many, 0);
    assert_eq!(replies.len(), 100);
    assert_eq!(b.emu.overflowed_requests(), 0);
    assert_eq!(b.status(b"BM"), *b"00");
    // Laser on: GDs wait for their scan; past the limit they are dropped.
    let replies = b.exchange(&many, 300_000);
    assert_eq!(replies.len(), MAX_QUEUED_REQUESTS);
    assert_eq!(
        b.emu.overflowed_requests(),
        (100 - MAX_QUEUED_REQUESTS) as u64
    );
}
