//! ethercrab 0.7.1, unmodified, against the emulated youBot segment in process: bring-up to OP,
//! cyclic process data into SimBase, raw TMCL through the mailbox registers, and the fault
//! hooks as the master sees them.
//!
//! These check our emulation against ethercrab and against youbot_driver's documented
//! behaviour (docs/youbot.md §1), not against a real base: the SII contents are assumptions
//! (docs/ethercat-emulation.md).
//!
//! Pattern (the one a youBot backend over ethercrab should follow): one thread,
//! `futures_lite::future::block_on(future::or(master, link.run(&segment)))`; the master is an
//! `async` block that uses the `MainDevice` and may touch the segment (advance time, inject
//! faults) between awaits.

use std::cell::RefCell;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ethercrab::error::Error;
use ethercrab::subdevice_group::Op;
use ethercrab::{
    AlStatusCode, Command, DefaultLock, MainDevice, MainDeviceConfig, PduStorage, SubDeviceGroup,
    SubDeviceState, Timeouts,
};
use futures_lite::future;
use rota_firmware::drivers::base::Wheel;
use rota_host_sim::devices::base::SimBaseConfig;
use rota_host_sim::ethercat::sii::{
    DeviceSpec, PRODUCT_KR_845, PRODUCT_TMCM_1632, VENDOR_TRINAMIC,
};
use rota_host_sim::ethercat::{wheel_device, EscConfig, InProcessLink, YoubotSegment};
use rota_protocol::youbot::{
    ControllerMode, FirmwareVersion, Opcode, StatusFlags, TmclReplyRepr, TmclRequestRepr,
    TmclStatus, WheelCommandRepr, WheelStatusRepr,
};

const MAX_SUBDEVICES: usize = 8;
const MAX_PDI: usize = 256;
const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// Mailbox size the TMCM SII declares (our assumption), bytes.
const MBX: usize = 128;

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;
type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, Op>;

/// One storage per test (a `PduStorage` splits once; tests run in parallel).
fn storage() -> &'static Storage {
    Box::leak(Box::new(Storage::new()))
}

/// Generous wall-clock timeouts: every frame is answered within the poll that sends it, so
/// these only fire for a frame that is really lost, or when a loaded machine stalls the test
/// thread (ethercrab's default EEPROM timeout, 10 ms, is short enough for that to happen).
fn timeouts() -> Timeouts {
    Timeouts {
        pdu: Duration::from_secs(2),
        eeprom: Duration::from_secs(2),
        state_transition: Duration::from_secs(5),
        ..Timeouts::default()
    }
}

/// [`timeouts`] with a short PDU timeout, for tests that lose frames on purpose.
fn lossy_timeouts() -> Timeouts {
    Timeouts {
        pdu: Duration::from_millis(100),
        ..timeouts()
    }
}

/// [`timeouts`] with a short state-transition timeout, for tests that expect one.
fn impatient_timeouts() -> Timeouts {
    Timeouts {
        state_transition: Duration::from_millis(300),
        ..timeouts()
    }
}

fn config() -> MainDeviceConfig {
    MainDeviceConfig {
        dc_static_sync_iterations: 0,
        ..MainDeviceConfig::default()
    }
}

/// Runs `master` with the segment pumped on the same thread.
fn run_with<F: core::future::Future<Output = ()>>(
    segment: &RefCell<YoubotSegment>,
    link: InProcessLink<'static>,
    master: F,
) {
    future::block_on(future::or(master, async {
        let r = link.run(segment).await;
        panic!("the link stopped: {:?}", r.err());
    }));
}

/// Bring-up as SOEM does it for the youBot: PRE-OP, SAFE-OP, request OP, then cyclic process
/// data until every SubDevice reports OP. Returns the group and how many cycles OP took.
async fn bring_up(md: &MainDevice<'static>) -> (OpGroup, usize) {
    let group = md
        .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
        .await
        .expect("init to PRE-OP");
    let group = group.into_safe_op(md).await.expect("PRE-OP -> SAFE-OP");
    let group = group.request_into_op(md).await.expect("request OP");
    for cycle in 1..=10 {
        let r = group.tx_rx(md).await.expect("tx_rx");
        if r.all_op() {
            return (group, cycle);
        }
    }
    panic!("not all SubDevices reached OP in 10 cycles");
}

fn wheel_outputs(group: &OpGroup, md: &MainDevice<'static>, wheel: Wheel, cmd: WheelCommandRepr) {
    let sd = group.subdevice(md, wheel_device(wheel)).expect("wheel");
    let mut io = sd.io_raw_mut();
    io.outputs().copy_from_slice(&cmd.to_bytes());
}

fn wheel_inputs(group: &OpGroup, md: &MainDevice<'static>, wheel: Wheel) -> Vec<u8> {
    let sd = group.subdevice(md, wheel_device(wheel)).expect("wheel");
    let io = sd.io_raw();
    io.inputs().to_vec()
}

/// One raw TMCL transaction through ethercrab's public register API, as youbot_driver does it
/// with SOEM: write the whole SM0 area (8 TMCL bytes, zero padding), poll SM1's "mailbox full"
/// (0x080D bit 3), read the whole SM1 area (which empties it).
async fn tmcl_via_registers(
    group: &OpGroup,
    md: &MainDevice<'static>,
    wheel: Wheel,
    request: TmclRequestRepr,
) -> [u8; 8] {
    let sd = group.subdevice(md, wheel_device(wheel)).expect("wheel");
    let sm0: [u8; 8] = sd.register_read(0x0800u16).await.expect("SM0 registers");
    let sm1: [u8; 8] = sd.register_read(0x0808u16).await.expect("SM1 registers");
    let (sm0_start, sm0_len) = (
        u16::from_le_bytes([sm0[0], sm0[1]]),
        u16::from_le_bytes([sm0[2], sm0[3]]),
    );
    let (sm1_start, sm1_len) = (
        u16::from_le_bytes([sm1[0], sm1[1]]),
        u16::from_le_bytes([sm1[2], sm1[3]]),
    );
    assert_eq!((usize::from(sm0_len), usize::from(sm1_len)), (MBX, MBX));
    let mut out = [0u8; MBX];
    out[..8].copy_from_slice(&request.to_bytes());
    sd.register_write(sm0_start, out).await.expect("write SM0");
    let mut full = false;
    for _ in 0..10 {
        let status: u8 = sd.register_read(0x080Du16).await.expect("SM1 status");
        if status & 0x08 != 0 {
            full = true;
            break;
        }
    }
    assert!(full, "no TMCL reply");
    let reply: [u8; MBX] = sd.register_read(sm1_start).await.expect("read SM1");
    assert!(reply[8..].iter().all(|&b| b == 0), "rest of SM1 is zero");
    let status: u8 = sd.register_read(0x080Du16).await.expect("SM1 status");
    assert_eq!(status & 0x08, 0, "reading SM1 completely empties it");
    let mut r = [0u8; 8];
    r.copy_from_slice(&reply[..8]);
    r
}

#[test]
fn ethercrab_brings_the_segment_to_op_and_drives_the_wheels() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    let link = InProcessLink::new(tx, rx);
    run_with(&segment, link, async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
            .await
            .expect("init to PRE-OP");
        assert_eq!(group.len(), 5);
        let names: Vec<String> = group.iter(&md).map(|sd| sd.name().to_string()).collect();
        assert_eq!(
            names,
            ["KR-845", "TMCM-1632", "TMCM-1632", "TMCM-1632", "TMCM-1632"]
        );
        for (i, sd) in group.iter(&md).enumerate() {
            let id = sd.identity();
            assert_eq!(id.vendor_id, VENDOR_TRINAMIC);
            if i == 0 {
                assert_eq!(id.product_id, PRODUCT_KR_845);
            } else {
                assert_eq!(id.product_id, PRODUCT_TMCM_1632);
                assert_eq!(id.serial, 0x1632_0001 + (i as u32 - 1));
            }
            assert_eq!(sd.configured_address(), 0x1000 + i as u16);
        }
        // ethercrab reads back exactly the SII we built, through the SII registers.
        {
            let sd = group.iter(&md).nth(1).expect("wheel 0");
            let mut head = [0u8; 128];
            let n = sd
                .eeprom_read_raw(&md, 0, &mut head)
                .await
                .expect("SII read");
            assert_eq!(n, 128);
            assert_eq!(
                &head[..],
                &DeviceSpec::tmcm_1632(Wheel::FrontLeft).image()[..128]
            );
        }
        let group = group.into_safe_op(&md).await.expect("PRE-OP -> SAFE-OP");
        for (i, sd) in group.iter(&md).enumerate() {
            let io = sd.io_raw();
            let (inputs, outputs) = (io.inputs().len(), io.outputs().len());
            if i == 0 {
                assert_eq!((inputs, outputs), (0, 0), "the KR-845 has no process data");
            } else {
                assert_eq!((inputs, outputs), (32, 5), "TMCM {i}");
            }
        }
        let group = group.request_into_op(&md).await.expect("request OP");
        // The wheels wait for outputs before they enter OP (as SOEM's bring-up provides).
        let first = group.tx_rx(&md).await.expect("first cycle");
        assert!(!first.all_op());
        assert_eq!(first.subdevice_states[0], SubDeviceState::Op);
        assert_eq!(first.subdevice_states[1], SubDeviceState::SafeOp);
        let second = group.tx_rx(&md).await.expect("second cycle");
        assert!(second.all_op());
        // LRW: per TMCM read +1 and write +2; the KR-845 maps nothing.
        assert_eq!(second.working_counter, 12);

        // Velocity mode, 100 motor rpm on every wheel (youbot_driver's commutation command).
        let cmd = WheelCommandRepr {
            setpoint: 100,
            mode: ControllerMode::Velocity,
        };
        for w in Wheel::ALL {
            wheel_outputs(&group, &md, w, cmd);
        }
        group.tx_rx(&md).await.expect("cycle");
        for w in Wheel::ALL {
            assert_eq!(
                segment.borrow().base().wheel_command(w),
                (ControllerMode::Velocity, 100)
            );
        }
        let ticks_before = segment
            .borrow()
            .base()
            .wheel_status(Wheel::FrontLeft)
            .position_ticks;
        let mut expected = [WheelStatusRepr::default(); 4];
        for _ in 0..50 {
            segment.borrow_mut().base_mut().advance(0.01);
            expected = Wheel::ALL.map(|w| segment.borrow().base().wheel_status(w));
            let r = group.tx_rx(&md).await.expect("cycle");
            assert_eq!(r.working_counter, 12);
        }
        for (w, want) in Wheel::ALL.into_iter().zip(&expected) {
            let inputs = wheel_inputs(&group, &md, w);
            assert_eq!(inputs.len(), 32);
            let got = WheelStatusRepr::from_bytes(&inputs).unwrap();
            assert_eq!(&got, want, "wheel {w} inputs are SimBase's status");
            assert!(got.flags.contains(StatusFlags::VELOCITY_MODE));
            assert_eq!(
                i32::from_le_bytes(inputs[24..28].try_into().unwrap()),
                100,
                "target velocity in the tail"
            );
        }
        let ticks_after = segment
            .borrow()
            .base()
            .wheel_status(Wheel::FrontLeft)
            .position_ticks;
        // 0.5 s at up to 100 rpm, 4000 ticks/rev: a few thousand ticks.
        assert!(
            ticks_after - ticks_before > 2000,
            "{ticks_before} -> {ticks_after}"
        );
        assert!(segment.borrow().counters().pd_cycles >= 51);

        // Raw TMCL: firmware version (opcode 136) on every wheel.
        for w in Wheel::ALL {
            let reply = tmcl_via_registers(
                &group,
                &md,
                w,
                TmclRequestRepr::drive(Opcode::FirmwareVersion, 0, 0),
            )
            .await;
            assert_eq!(&reply, b"1632V200");
            assert_eq!(
                FirmwareVersion::parse(&reply).unwrap(),
                FirmwareVersion {
                    controller_type: 1632,
                    version: 200
                }
            );
        }
        // GGP 90 (EtherCAT timeout) through ethercrab's Command API with runtime lengths.
        let sd = group
            .subdevice(&md, wheel_device(Wheel::BackRight))
            .unwrap();
        let addr = sd.configured_address();
        let mut req = [0u8; MBX];
        let mut ggp = TmclRequestRepr::drive(Opcode::Ggp, 90, 0);
        ggp.module = 0;
        req[..8].copy_from_slice(&ggp.to_bytes());
        Command::fpwr(addr, 0x1000)
            .send(&md, &req[..])
            .await
            .expect("write SM0");
        let status = Command::fprd(addr, 0x080D)
            .receive::<u8>(&md)
            .await
            .expect("SM1 status");
        assert_eq!(status & 0x08, 0x08);
        let reply = Command::fprd(addr, 0x1080)
            .receive_slice(&md, MBX as u16)
            .await
            .expect("read SM1");
        let reply = TmclReplyRepr::from_bytes(&reply[..8]).unwrap();
        assert_eq!(reply.status, TmclStatus::Ok);
        assert_eq!(reply.opcode, Opcode::Ggp);
        assert_eq!(reply.value, SimBaseConfig::default().timeout_ms);
        assert_eq!(segment.borrow().counters().mailbox_requests, 5);
    });
}

#[test]
fn plain_into_op_times_out_when_the_wheels_wait_for_outputs() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, impatient_timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
            .await
            .expect("init");
        match group.into_op(&md).await {
            Err(Error::Timeout(_)) => {}
            Err(e) => panic!("expected a state-transition timeout, got {e:?}"),
            Ok(_) => panic!("OP without process data should not happen with these ESCs"),
        }
    });
}

#[test]
fn plain_into_op_works_when_the_escs_do_not_wait() {
    let esc = EscConfig {
        op_waits_for_outputs: false,
        ..EscConfig::default()
    };
    let segment = RefCell::new(YoubotSegment::with_esc_config(
        SimBaseConfig::default(),
        esc,
    ));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
            .await
            .expect("init");
        let group = group.into_op(&md).await.expect("into_op");
        let r = group.tx_rx(&md).await.expect("cycle");
        assert!(r.all_op());
        assert_eq!(r.working_counter, 12);
    });
}

#[test]
fn a_silent_wheel_shows_as_a_working_counter_mismatch() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        segment
            .borrow_mut()
            .set_silent(wheel_device(Wheel::BackLeft), true);
        // ethercrab's tx_rx returns the working counter and leaves checking it to the caller.
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(r.working_counter, 9, "one TMCM short of 12");
        assert_eq!(
            r.subdevice_states[wheel_device(Wheel::BackLeft)],
            SubDeviceState::None
        );
        assert_eq!(
            r.subdevice_states[wheel_device(Wheel::FrontRight)],
            SubDeviceState::Op
        );
        // A register access to it is an ethercrab working-counter error.
        let sd = group.subdevice(&md, wheel_device(Wheel::BackLeft)).unwrap();
        match sd.register_read::<u16>(0x0130u16).await {
            Err(Error::WorkingCounter {
                expected: 1,
                received: 0,
            }) => {}
            other => panic!("expected a working-counter error, got {other:?}"),
        }
        segment
            .borrow_mut()
            .set_silent(wheel_device(Wheel::BackLeft), false);
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(r.working_counter, 12);
        assert!(r.all_op());
    });
}

#[test]
fn a_safe_op_drop_is_visible_and_stops_the_outputs() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        let go = WheelCommandRepr {
            setpoint: 100,
            mode: ControllerMode::Velocity,
        };
        wheel_outputs(&group, &md, Wheel::FrontRight, go);
        group.tx_rx(&md).await.expect("cycle");
        assert_eq!(
            segment.borrow().base().wheel_command(Wheel::FrontRight),
            (ControllerMode::Velocity, 100)
        );
        segment
            .borrow_mut()
            .force_safe_op_watchdog(wheel_device(Wheel::FrontRight));
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(
            r.subdevice_states[wheel_device(Wheel::FrontRight)],
            SubDeviceState::SafeOp
        );
        assert!(!r.all_op());
        let sd = group
            .subdevice(&md, wheel_device(Wheel::FrontRight))
            .unwrap();
        match sd.status().await {
            Err(Error::SubDevice(AlStatusCode::SyncManagerWatchdog)) => {}
            other => panic!("expected the SM watchdog code, got {other:?}"),
        }
        // Its outputs no longer reach the wheel.
        wheel_outputs(
            &group,
            &md,
            Wheel::FrontRight,
            WheelCommandRepr {
                setpoint: -300,
                mode: ControllerMode::Velocity,
            },
        );
        group.tx_rx(&md).await.expect("cycle");
        assert_eq!(
            segment.borrow().base().wheel_command(Wheel::FrontRight),
            (ControllerMode::Velocity, 100)
        );
    });
}

#[test]
fn a_lost_frame_is_an_ethercrab_timeout_and_the_next_cycle_works() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, lossy_timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        segment.borrow_mut().lose_frames(1);
        match group.tx_rx(&md).await {
            Err(Error::Timeout(_)) => {}
            other => panic!("expected a PDU timeout, got {other:?}"),
        }
        let r = group.tx_rx(&md).await.expect("cycle after the loss");
        assert!(r.all_op());
        assert_eq!(segment.borrow().counters().lost_frames, 1);
    });
}

#[test]
fn the_wheels_latch_the_ethercat_timeout_when_cycles_stop() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        for _ in 0..10 {
            segment.borrow_mut().base_mut().advance(0.01);
            group.tx_rx(&md).await.expect("cycle");
        }
        let flags = |inputs: &[u8]| WheelStatusRepr::from_bytes(inputs).unwrap().flags;
        assert!(!flags(&wheel_inputs(&group, &md, Wheel::FrontLeft))
            .contains(StatusFlags::ETHERCAT_TIMEOUT));
        // No cycles for 200 ms of simulated time (parameter 90 is 100 ms).
        segment.borrow_mut().base_mut().advance(0.2);
        group.tx_rx(&md).await.expect("cycle");
        for w in Wheel::ALL {
            assert!(
                flags(&wheel_inputs(&group, &md, w)).contains(StatusFlags::ETHERCAT_TIMEOUT),
                "wheel {w}"
            );
        }
    });
}

#[test]
fn the_link_also_runs_on_its_own_thread() {
    let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig::default())));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let link = InProcessLink::new(tx, rx);
    let pump_segment = Arc::clone(&segment);
    let pump = std::thread::spawn(move || link.run_blocking(pump_segment).map(|_| ()));
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    future::block_on(async {
        let (group, _) = bring_up(&md).await;
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(r.working_counter, 12);
    });
    // SAFETY: no group is used after this; it only stops the pump thread.
    let _pdu_loop = unsafe { md.release_all() };
    pump.join().expect("pump thread").expect("pump result");
    assert!(segment.lock().unwrap().counters().frames > 100);
}

#[test]
fn init_works_with_a_4_byte_sii_window_and_a_slow_eeprom() {
    let esc = EscConfig {
        sii_8_byte_reads: false,
        sii_busy_polls: 3,
        ..EscConfig::default()
    };
    let segment = RefCell::new(YoubotSegment::with_esc_config(
        SimBaseConfig::default(),
        esc,
    ));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        let names: Vec<String> = group.iter(&md).map(|sd| sd.name().to_string()).collect();
        assert_eq!(names[0], "KR-845");
        assert_eq!(names[4], "TMCM-1632");
        let sd = group
            .subdevice(&md, wheel_device(Wheel::FrontLeft))
            .unwrap();
        assert_eq!(sd.io_raw().inputs().len(), 32);
    });
}

#[test]
fn a_corrupt_sii_checksum_is_flagged_but_ethercrab_carries_on() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    {
        let mut seg = segment.borrow_mut();
        let esc = seg.esc_mut(wheel_device(Wheel::FrontRight)).unwrap();
        let mut image = esc.sii().to_vec();
        image[14] ^= 0x5A;
        esc.set_sii(image);
    }
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        // ethercrab "clears" SII errors by writing SII control and trusting the FPWR echo, so a
        // checksum error does not stop it; the bit stays visible to anyone who reads it.
        let group = md
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
            .await
            .expect("init despite the checksum error");
        for (i, sd) in group.iter(&md).enumerate() {
            let ctl: u16 = sd.register_read(0x0502u16).await.expect("SII control");
            assert_eq!(
                ctl & 0x0800 != 0,
                i == wheel_device(Wheel::FrontRight),
                "checksum-error bit on device {i}"
            );
        }
    });
}

#[test]
fn the_power_board_and_the_wheels_can_be_separate_groups() {
    #[derive(Default)]
    struct Groups {
        power: SubDeviceGroup<1, 8>,
        wheels: SubDeviceGroup<4, MAX_PDI>,
    }
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let Groups { power, wheels } = md
            .init::<MAX_SUBDEVICES, _>(
                || 0,
                Groups::default(),
                |g: &Groups, sd| match sd.name() {
                    "KR-845" => Ok(&g.power),
                    "TMCM-1632" => Ok(&g.wheels),
                    _ => Err(Error::UnknownSubDevice),
                },
            )
            .await
            .expect("init");
        assert_eq!((power.len(), wheels.len()), (1, 4));
        let power = power.into_op(&md).await.expect("KR-845 to OP");
        let wheels = wheels.into_safe_op(&md).await.expect("wheels to SAFE-OP");
        let wheels = wheels.request_into_op(&md).await.expect("request OP");
        let mut all_op = false;
        for _ in 0..5 {
            let r = wheels.tx_rx(&md).await.expect("wheels cycle");
            assert_eq!(r.working_counter, 12);
            if r.all_op() {
                all_op = true;
                break;
            }
        }
        assert!(all_op);
        let r = power.tx_rx(&md).await.expect("power cycle");
        assert!(r.all_op());
        assert_eq!(r.working_counter, 0, "no process data on the KR-845");
        // Wheel 0 is the group's first SubDevice now.
        let sd = wheels.subdevice(&md, 0).unwrap();
        sd.io_raw_mut().outputs().copy_from_slice(
            &WheelCommandRepr {
                setpoint: -50,
                mode: ControllerMode::Velocity,
            }
            .to_bytes(),
        );
        wheels.tx_rx(&md).await.expect("cycle");
        assert_eq!(
            segment.borrow().base().wheel_command(Wheel::FrontLeft),
            (ControllerMode::Velocity, -50)
        );
    });
}

#[test]
fn a_stall_trips_the_sm_watchdog_and_the_youbot_recovery_brings_the_wheels_back() {
    let esc = EscConfig {
        sm_watchdog: true,
        ..EscConfig::default()
    };
    let segment = RefCell::new(YoubotSegment::with_esc_config(
        SimBaseConfig {
            start_initialised: true,
            ..SimBaseConfig::default()
        },
        esc,
    ));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        let go = WheelCommandRepr {
            setpoint: 200,
            mode: ControllerMode::Velocity,
        };
        for w in Wheel::ALL {
            wheel_outputs(&group, &md, w, go);
        }
        for _ in 0..5 {
            segment.borrow_mut().base_mut().advance(0.01);
            let r = group.tx_rx(&md).await.expect("cycle");
            assert!(r.all_op());
        }
        // The master stalls for 200 ms of simulated time: past the 100 ms SM watchdog and
        // SimBase's 100 ms EtherCAT timeout (parameter 90).
        segment.borrow_mut().base_mut().advance(0.2);
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(
            r.subdevice_states[0],
            SubDeviceState::Op,
            "the KR-845 has no watchdog"
        );
        for w in Wheel::ALL {
            assert_eq!(r.subdevice_states[wheel_device(w)], SubDeviceState::SafeOp);
            let sd = group.subdevice(&md, wheel_device(w)).unwrap();
            match sd.status().await {
                Err(Error::SubDevice(AlStatusCode::SyncManagerWatchdog)) => {}
                other => panic!("wheel {w}: expected the SM watchdog code, got {other:?}"),
            }
            // The next outputs re-armed the watchdog; its counter keeps the expiry.
            let expiries: u8 = sd.register_read(0x0442u16).await.unwrap();
            assert_eq!(expiries, 1, "SM watchdog counter");
        }
        // Recovery with public ethercrab calls only: acknowledge (SAFE-OP + error ack), request
        // OP, cycle until OP, and only then clear the TMCM's EtherCAT-timeout flag with SAP 158
        // over the mailbox: cleared earlier, it latches again while no outputs are applied.
        for w in Wheel::ALL {
            let sd = group.subdevice(&md, wheel_device(w)).unwrap();
            sd.register_write(0x0120u16, 0x0014u16).await.expect("ack");
            sd.register_write(0x0120u16, 0x0008u16)
                .await
                .expect("request OP");
        }
        let mut back = false;
        for _ in 0..5 {
            segment.borrow_mut().base_mut().advance(0.01);
            if group.tx_rx(&md).await.expect("cycle").all_op() {
                back = true;
                break;
            }
        }
        assert!(back, "all wheels back in OP");
        let latched =
            WheelStatusRepr::from_bytes(&wheel_inputs(&group, &md, Wheel::FrontLeft)).unwrap();
        assert!(latched.flags.contains(StatusFlags::ETHERCAT_TIMEOUT));
        for w in Wheel::ALL {
            let reply =
                tmcl_via_registers(&group, &md, w, TmclRequestRepr::drive(Opcode::Sap, 158, 0))
                    .await;
            assert_eq!(
                TmclReplyRepr::from_bytes(&reply).unwrap().status,
                TmclStatus::Ok
            );
        }
        for _ in 0..20 {
            segment.borrow_mut().base_mut().advance(0.01);
            group.tx_rx(&md).await.expect("cycle");
        }
        for w in Wheel::ALL {
            let st = WheelStatusRepr::from_bytes(&wheel_inputs(&group, &md, w)).unwrap();
            assert!(
                !st.flags.contains(StatusFlags::ETHERCAT_TIMEOUT),
                "wheel {w}"
            );
            assert!(
                st.velocity_rpm > 150,
                "wheel {w} turns again: {} rpm",
                st.velocity_rpm
            );
        }
    });
}

#[test]
fn a_cut_cable_leaves_ethercrab_with_fewer_subdevices() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    segment
        .borrow_mut()
        .cut_cable_after(Some(wheel_device(Wheel::FrontRight)));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0)
            .await
            .expect("init");
        // A youBot backend must refuse this: two wheels are missing.
        assert_eq!(group.len(), 3);
        assert_eq!(md.num_subdevices(), 3);
    });
}

#[test]
fn a_cable_cut_while_cycling_shortens_the_working_counter() {
    let segment = RefCell::new(YoubotSegment::new(SimBaseConfig::default()));
    let (tx, rx, pdu_loop) = storage().try_split().expect("split");
    let md = MainDevice::new(pdu_loop, timeouts(), config());
    run_with(&segment, InProcessLink::new(tx, rx), async {
        let (group, _) = bring_up(&md).await;
        segment
            .borrow_mut()
            .cut_cable_after(Some(wheel_device(Wheel::FrontRight)));
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(r.working_counter, 6, "two TMCMs left");
        assert_eq!(
            r.subdevice_states[wheel_device(Wheel::BackLeft)],
            SubDeviceState::None
        );
        assert_eq!(
            r.subdevice_states[wheel_device(Wheel::BackRight)],
            SubDeviceState::None
        );
        segment.borrow_mut().cut_cable_after(None);
        let r = group.tx_rx(&md).await.expect("cycle");
        assert_eq!(r.working_counter, 12);
        assert!(r.all_op());
    });
}
