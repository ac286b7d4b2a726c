//! The emulated youBot base segment: the KR-845 power board, then four TMCM-1632 wheel
//! controllers (FL, FR, BL, BR), in bus order, with the wheels' application behind
//! [`SimBase`].
//!
//! A frame travels the line as on the real bus: it passes device 0 (every datagram), then
//! device 1, and so on; the last device's closed port sends it back through the others to the
//! master. The reply is the same frame with datagram data, ADP and working counters as the
//! devices left them and the source MAC's U/L bit set (a real first ESC does that, and
//! ethercrab drops frames that still carry its own source address 10:10:10:10:10:10).
//!
//! After each frame the devices' applications run once:
//! - mailbox: a wheel in PRE-OP or above whose write mailbox (SM0) is full and read mailbox
//!   (SM1) empty takes the first 8 bytes as a raw TMCL request, asks
//!   [`SimBase`]'s mailbox, and puts the 8-byte reply at the start of SM1 (rest zero, SM1
//!   full); reading SM1 to its last byte empties it.
//! - process data: when any wheel in OP had its outputs (SM2) completely written by the frame,
//!   the four commands go to [`SimBase`]'s `exchange` (a wheel without fresh outputs repeats
//!   its last accepted command) and the statuses come back into SM3. SimBase's EtherCAT
//!   timeout (parameter 90) therefore runs on these cycles.
//! - inputs also follow simulated time: before a frame, if [`SimBase::time_s`] moved since the
//!   inputs were last written, every wheel's SM3 is rewritten from its current status (the
//!   TMCM firmware keeps its TxPDO current).
//!
//! SM3 holds 32 bytes: the 16 certain status bytes, then youbot_driver's tail, filled by us:
//! target position (the setpoint in position mode, else 0), target current (setpoint in
//! current mode, else 0), target velocity (setpoint in velocity mode, else 0) and the
//! ramp-generator velocity (the actual velocity: SimBase's ramp is the motor's).

use rota_firmware::drivers::base::{BaseLink, Wheel};
use rota_protocol::youbot::{
    ControllerMode, WheelCommandRepr, WheelStatus, WheelStatusRepr, YoubotDriverTail,
    WHEEL_COMMAND_LEN, WHEEL_STATUS_YOUBOT_DRIVER_LEN,
};

use super::esc::{al, al_code, Esc, EscConfig};
use super::frame::{EthercatFrame, FrameError};
use super::sii::DeviceSpec;
use crate::devices::base::{SimBase, SimBaseConfig};

/// Number of devices on the segment.
pub const DEVICES: usize = 5;
/// Bus position of the KR-845 power board.
pub const POWER_BOARD: usize = 0;
/// Number of wheels (the firmware's count: one controller per [`Wheel`]).
pub use rota_firmware::drivers::base::WHEELS;

/// Bus position (0-based) of `wheel`'s controller: right after the power board, in
/// [`Wheel::ALL`]'s order.
pub const fn wheel_device(wheel: Wheel) -> usize {
    POWER_BOARD + 1 + wheel.index()
}

/// What became of a well-formed frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// The frame went round; the reply buffer holds it.
    Replied,
    /// The frame was lost (fault injection): no reply, no device saw it.
    Lost,
}

/// Counters of what the segment has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SegmentCounters {
    /// Well-formed EtherCAT frames received (including lost ones).
    pub frames: u64,
    /// Frames dropped as malformed.
    pub bad_frames: u64,
    /// Frames swallowed by [`YoubotSegment::lose_frames`].
    pub lost_frames: u64,
    /// Process-data cycles handed to [`SimBase`] (calls of its `exchange`).
    pub pd_cycles: u64,
    /// TMCL requests taken from wheel mailboxes.
    pub mailbox_requests: u64,
}

#[derive(Debug, Clone)]
struct Node {
    esc: Esc,
    silent: bool,
}

/// The emulated segment. See the module docs.
#[derive(Debug, Clone)]
pub struct YoubotSegment {
    nodes: Vec<Node>,
    base: SimBase,
    counters: SegmentCounters,
    lose_next: u32,
    /// SimBase time when SM3 was last written, seconds.
    inputs_time_s: Option<f64>,
    /// SimBase time when each wheel's outputs were last written completely, seconds.
    outputs_time_s: [Option<f64>; WHEELS],
    /// The cable is cut after this device: frames turn back there.
    cut_after: Option<usize>,
}

impl YoubotSegment {
    /// The segment at power-on (all devices INIT), wheels simulated by `SimBase::new(config)`,
    /// ESCs as [`EscConfig::default`] (SAFE-OP → OP waits for outputs).
    pub fn new(config: SimBaseConfig) -> Self {
        Self::with_esc_config(config, EscConfig::default())
    }

    /// As [`new`](Self::new) with `esc` for every device (its `ports_open` is replaced: port 0
    /// on all, port 1 on all but the last).
    pub fn with_esc_config(config: SimBaseConfig, esc: EscConfig) -> Self {
        let nodes = (0..DEVICES)
            .map(|i| {
                let wheel = Wheel::ALL.into_iter().find(|&w| wheel_device(w) == i);
                let spec = match wheel {
                    Some(w) => DeviceSpec::tmcm_1632(w),
                    None => DeviceSpec::kr_845(),
                };
                let cfg = EscConfig {
                    ports_open: [true, i + 1 < DEVICES, false, false],
                    ..esc
                };
                Node {
                    esc: Esc::new(cfg, spec),
                    silent: false,
                }
            })
            .collect();
        Self {
            nodes,
            base: SimBase::new(config),
            counters: SegmentCounters::default(),
            lose_next: 0,
            inputs_time_s: None,
            outputs_time_s: [None; WHEELS],
            cut_after: None,
        }
    }

    /// The simulated wheels.
    pub fn base(&self) -> &SimBase {
        &self.base
    }

    /// The simulated wheels, mutable (advance time, inject faults).
    pub fn base_mut(&mut self) -> &mut SimBase {
        &mut self.base
    }

    /// Counters.
    pub fn counters(&self) -> SegmentCounters {
        self.counters
    }

    /// The ESC at bus position `device` (0 = KR-845, 1..=4 wheels).
    pub fn esc(&self, device: usize) -> Option<&Esc> {
        self.nodes.get(device).map(|n| &n.esc)
    }

    /// The ESC at bus position `device`, mutable (fault injection, SII changes).
    pub fn esc_mut(&mut self, device: usize) -> Option<&mut Esc> {
        self.nodes.get_mut(device).map(|n| &mut n.esc)
    }

    /// Fault: device `device` stops answering (`true`) or answers again (`false`). A silent
    /// device passes frames on untouched: no data, no working-counter increments, no ADP
    /// increment (it has dropped out of the ring as far as addressing goes).
    pub fn set_silent(&mut self, device: usize, silent: bool) {
        if let Some(n) = self.nodes.get_mut(device) {
            n.silent = silent;
        }
    }

    /// Fault: device `device`'s application drops it to SAFE-OP with the error bit and AL
    /// status `code` (e.g. 0x001B, SyncManager watchdog). Its outputs stop reaching SimBase.
    pub fn force_safe_op(&mut self, device: usize, code: u16) {
        if let Some(n) = self.nodes.get_mut(device) {
            n.esc.force_al_state(al::SAFE_OP, code);
        }
    }

    /// Fault: device `device` drops to SAFE-OP with 0x001B (SyncManager watchdog).
    pub fn force_safe_op_watchdog(&mut self, device: usize) {
        self.force_safe_op(device, al_code::SM_WATCHDOG);
    }

    /// Fault: the cable after device `device` is cut (`Some`) or mended (`None`). Frames turn
    /// back at that device, whose port 1 closes (DL status shows no link), so devices after it
    /// are gone from the bus: a master counts fewer SubDevices ("not enough EtherCAT slaves",
    /// docs/youbot.md §5), and running cycles lose their working counters.
    pub fn cut_cable_after(&mut self, device: Option<usize>) {
        if let Some(old) = self.cut_after.take() {
            if let Some(n) = self.nodes.get_mut(old) {
                n.esc.set_port_open(1, old + 1 < DEVICES);
            }
        }
        if let Some(d) = device.filter(|&d| d < DEVICES) {
            self.nodes[d].esc.set_port_open(1, false);
            self.cut_after = Some(d);
        }
    }

    /// Fault: the next `n` well-formed frames are lost before reaching the first device.
    pub fn lose_frames(&mut self, n: u32) {
        self.lose_next = self.lose_next.saturating_add(n);
    }

    /// Processes one whole Ethernet frame. On [`Delivery::Replied`], `reply` holds the whole
    /// reply frame; otherwise it is empty. Malformed frames are counted and refused; nothing
    /// panics on any input.
    pub fn process_frame(
        &mut self,
        frame: &[u8],
        reply: &mut Vec<u8>,
    ) -> Result<Delivery, FrameError> {
        reply.clear();
        let offsets: Vec<usize> = match EthercatFrame::new_checked(frame) {
            Ok(f) => f.datagram_offsets().collect(),
            Err(e) => {
                self.counters.bad_frames += 1;
                return Err(e);
            }
        };
        self.counters.frames += 1;
        if self.lose_next > 0 {
            self.lose_next -= 1;
            self.counters.lost_frames += 1;
            return Ok(Delivery::Lost);
        }
        self.check_sm_watchdogs();
        self.refresh_inputs_if_time_moved();
        reply.extend_from_slice(frame);
        // Checked above; the copy is the same bytes.
        let Ok(mut out) = EthercatFrame::new_checked(&mut reply[..]) else {
            reply.clear();
            self.counters.bad_frames += 1;
            return Err(FrameError::Empty);
        };
        let mut src = out.src_mac();
        src[0] |= 0x02;
        out.set_src_mac(src);
        let reached = self.cut_after.map_or(DEVICES, |c| c + 1);
        for node in self.nodes.iter_mut().take(reached).filter(|n| !n.silent) {
            for &off in &offsets {
                if let Some(mut dg) = out.datagram_at_mut(off) {
                    node.esc.process(&mut dg);
                }
            }
        }
        self.run_applications();
        Ok(Delivery::Replied)
    }

    fn inputs_bytes(
        &self,
        wheel: Wheel,
        status: &[u8; 16],
    ) -> [u8; WHEEL_STATUS_YOUBOT_DRIVER_LEN] {
        let mut b = [0u8; WHEEL_STATUS_YOUBOT_DRIVER_LEN];
        b[..16].copy_from_slice(status);
        let (mode, setpoint) = self.base.wheel_command(wheel);
        let pick = |m: ControllerMode| if mode == m { setpoint } else { 0 };
        let ramp = WheelStatusRepr::from_bytes(status)
            .map(|s| s.velocity_rpm)
            .unwrap_or(0);
        WheelStatus::new_unchecked(&mut b[..]).set_youbot_driver_tail(&YoubotDriverTail {
            target_position_ticks: pick(ControllerMode::Position),
            target_current_ma: pick(ControllerMode::Current),
            target_velocity_rpm: pick(ControllerMode::Velocity),
            ramp_velocity_rpm: ramp,
        });
        b
    }

    fn refresh_inputs_if_time_moved(&mut self) {
        let now = self.base.time_s();
        if self.inputs_time_s == Some(now) {
            return;
        }
        for w in Wheel::ALL {
            let st = self.base.wheel_status(w);
            let bytes = self.inputs_bytes(w, &st.to_bytes::<16>());
            self.nodes[wheel_device(w)].esc.pdi_write_inputs(&bytes);
        }
        self.inputs_time_s = Some(now);
    }

    /// Before a frame: a wheel in OP whose outputs are older than its SM watchdog time (in
    /// simulated time) expires, when its ESC enforces the watchdog.
    fn check_sm_watchdogs(&mut self) {
        let now = self.base.time_s();
        for w in Wheel::ALL {
            let esc = &mut self.nodes[wheel_device(w)].esc;
            if !esc.enforces_sm_watchdog() || esc.al_status().state != al::OP {
                continue;
            }
            let (Some(wd), Some(last)) = (esc.sm_watchdog_s(), self.outputs_time_s[w.index()])
            else {
                continue;
            };
            if now - last > wd {
                esc.expire_sm_watchdog();
            }
        }
    }

    fn run_applications(&mut self) {
        for n in &mut self.nodes {
            n.esc.pdi_poll();
        }
        // Mailboxes: raw TMCL.
        for w in Wheel::ALL {
            let node = &mut self.nodes[wheel_device(w)];
            let state = node.esc.al_status().state;
            if node.silent || !matches!(state, al::PRE_OP | al::SAFE_OP | al::OP) {
                continue;
            }
            let Some(req) = node.esc.pdi_take_mailbox_request() else {
                continue;
            };
            self.counters.mailbox_requests += 1;
            let mut tmcl = [0u8; 8];
            let n = req.len().min(8);
            tmcl[..n].copy_from_slice(&req[..n]);
            if let Ok(reply) = self.base.mailbox(w, &tmcl) {
                self.nodes[wheel_device(w)]
                    .esc
                    .pdi_put_mailbox_reply(&reply);
            }
        }
        // Process data.
        let mut commands = [[0u8; WHEEL_COMMAND_LEN]; WHEELS];
        let mut fresh = false;
        for (w, cmd) in Wheel::ALL.into_iter().zip(commands.iter_mut()) {
            let (mode, setpoint) = self.base.wheel_command(w);
            *cmd = WheelCommandRepr { setpoint, mode }.to_bytes();
            let node = &mut self.nodes[wheel_device(w)];
            if node.silent {
                continue;
            }
            let Some(out) = node.esc.pdi_take_outputs() else {
                continue;
            };
            self.outputs_time_s[w.index()] = Some(self.base.time_s());
            let s = node.esc.al_status();
            if s.state == al::OP && !s.error && out.len() >= WHEEL_COMMAND_LEN {
                cmd.copy_from_slice(&out[..WHEEL_COMMAND_LEN]);
                fresh = true;
            }
        }
        if !fresh {
            return;
        }
        let mut statuses = [[0u8; 16]; WHEELS];
        // SimBase's link cannot fail.
        let _ = self.base.exchange(&commands, &mut statuses);
        self.counters.pd_cycles += 1;
        for (w, st) in Wheel::ALL.into_iter().zip(statuses.iter()) {
            let bytes = self.inputs_bytes(w, st);
            self.nodes[wheel_device(w)].esc.pdi_write_inputs(&bytes);
        }
        self.inputs_time_s = Some(self.base.time_s());
    }
}

#[cfg(test)]
mod tests {
    use super::super::frame::{emit_datagram, emit_frame, Command};
    use super::*;

    fn frame(dgs: &[(Command, u32, Vec<u8>)]) -> Vec<u8> {
        let mut chain = Vec::new();
        for (i, (c, a, d)) in dgs.iter().enumerate() {
            emit_datagram(&mut chain, *c, i as u8, *a, d, i + 1 < dgs.len(), 0);
        }
        emit_frame([0x10; 6], &chain)
    }

    fn datagrams(reply: &[u8]) -> Vec<(u16, Vec<u8>, u16)> {
        EthercatFrame::new_checked(reply)
            .unwrap()
            .datagrams()
            .map(|d| (d.adp(), d.data().to_vec(), d.wkc()))
            .collect()
    }

    #[test]
    fn the_ring_counts_and_addresses_every_device_in_order() {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        let f = frame(&[
            (Command::Brd, 0, vec![0]),
            // APWR station addresses 0x1000 + position, one datagram per position.
            (Command::Apwr, 0x0010_0000, vec![0x00, 0x10]),
            (Command::Apwr, 0x0010_FFFF, vec![0x01, 0x10]),
            (Command::Apwr, 0x0010_FFFC, vec![0x04, 0x10]),
        ]);
        assert_eq!(seg.process_frame(&f, &mut reply), Ok(Delivery::Replied));
        let d = datagrams(&reply);
        assert_eq!(d[0].2, 5, "BRD: every device");
        assert_eq!(d[0].0, 5, "ADP incremented by each device");
        assert_eq!((d[1].0, d[1].2), (5, 1));
        assert_eq!((d[2].0, d[2].2), (4, 1));
        assert_eq!((d[3].0, d[3].2), (1, 1));
        let addrs: Vec<u16> = (0..DEVICES)
            .map(|i| seg.esc(i).unwrap().station_address())
            .collect();
        assert_eq!(addrs, vec![0x1000, 0x1001, 0, 0, 0x1004]);
        // The reply comes from "the first ESC": U/L bit set, same length, same frame otherwise.
        assert_eq!(reply[6], 0x12);
        assert_eq!(reply.len(), f.len());
        assert_eq!(seg.counters().frames, 1);
    }

    #[test]
    fn broadcast_al_status_reads_or_together() {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        seg.force_safe_op(wheel_device(Wheel::BackRight), 0x001B);
        let f = frame(&[(Command::Brd, 0x0130_0000, vec![0, 0])]);
        seg.process_frame(&f, &mut reply).unwrap();
        let d = datagrams(&reply);
        assert_eq!(d[0].1, vec![al::INIT | al::SAFE_OP | al::ERROR, 0]);
        assert_eq!(d[0].2, 5);
    }

    #[test]
    fn faults_silence_lose_and_count_bad_frames() {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        let f = frame(&[(Command::Brd, 0, vec![0])]);
        seg.set_silent(wheel_device(Wheel::FrontLeft), true);
        seg.process_frame(&f, &mut reply).unwrap();
        assert_eq!(datagrams(&reply)[0].2, 4);
        seg.set_silent(wheel_device(Wheel::FrontLeft), false);
        seg.lose_frames(2);
        assert_eq!(seg.process_frame(&f, &mut reply), Ok(Delivery::Lost));
        assert!(reply.is_empty());
        assert_eq!(seg.process_frame(&f, &mut reply), Ok(Delivery::Lost));
        assert_eq!(seg.process_frame(&f, &mut reply), Ok(Delivery::Replied));
        assert_eq!(datagrams(&reply)[0].2, 5);
        assert!(seg.process_frame(&f[..10], &mut reply).is_err());
        let c = seg.counters();
        assert_eq!((c.frames, c.lost_frames, c.bad_frames), (4, 2, 1));
    }

    #[test]
    fn a_cut_cable_hides_the_devices_behind_it() {
        let mut seg = YoubotSegment::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        let f = frame(&[
            (Command::Brd, 0, vec![0]),
            (Command::Aprd, 0x0110_FFFE, vec![0, 0]),
        ]);
        seg.cut_cable_after(Some(wheel_device(Wheel::FrontRight)));
        seg.process_frame(&f, &mut reply).unwrap();
        let d = datagrams(&reply);
        assert_eq!(d[0].2, 3, "KR-845 and two wheels");
        // Position 2 (wheel 1): port 0 link only now.
        assert_eq!(d[1].1[0] & 0xF0, 0x10);
        seg.cut_cable_after(None);
        seg.process_frame(&f, &mut reply).unwrap();
        let d = datagrams(&reply);
        assert_eq!(d[0].2, 5);
        assert_eq!(d[1].1[0] & 0xF0, 0x30, "ports 0 and 1 again");
    }

    #[test]
    fn inputs_follow_simulated_time_without_cycles() {
        let mut seg = YoubotSegment::new(SimBaseConfig {
            start_initialised: true,
            ..SimBaseConfig::default()
        });
        let mut reply = Vec::new();
        let read = |seg: &mut YoubotSegment, reply: &mut Vec<u8>| {
            // FPRD at configured address 0 (never set): position read instead, wheel 0 = pos 1.
            let f = frame(&[(Command::Aprd, 0x1180_FFFF, vec![0; 32])]);
            seg.process_frame(&f, reply).unwrap();
            datagrams(reply)[0].1.clone()
        };
        let before = read(&mut seg, &mut reply);
        assert_eq!(
            WheelStatusRepr::from_bytes(&before).unwrap(),
            seg.base().wheel_status(Wheel::FrontLeft)
        );
        seg.base_mut().inject_fault(Wheel::FrontLeft, 1 << 3);
        // Time has not moved: SM3 still shows the old status.
        assert_eq!(read(&mut seg, &mut reply), before);
        seg.base_mut().advance(0.001);
        let after = read(&mut seg, &mut reply);
        assert_eq!(
            WheelStatusRepr::from_bytes(&after).unwrap(),
            seg.base().wheel_status(Wheel::FrontLeft)
        );
        assert_ne!(after, before);
    }
}
