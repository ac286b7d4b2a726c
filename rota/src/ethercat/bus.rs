//! The youBot base as an EtherCAT segment, over ethercrab: bring-up to OP, one process-data
//! cycle, one raw TMCL mailbox transaction. Async, executor-agnostic; [`super::link`] drives it.
//!
//! Facts relied on (docs/ethercat.md, from youbot_driver and its SOEM):
//! - wheels are the SubDevices named `TMCM-1632` (or the older `TMCM-174`), numbered in bus
//!   order FL, FR, BL, BR; a `KR-845` power board sits in front of them; an arm on the same bus
//!   uses other names and is left alone;
//! - each wheel has 5 output bytes (i32 setpoint + mode) and at least 16 input bytes;
//! - the mailbox carries raw 8-byte TMCL, not CoE: the request is written over the whole SM0
//!   area (SOEM `ec_mbxsend` writes the full length), the reply is read from SM1 once its status
//!   says "mailbox full" (0x080D bit 3);
//! - SOEM's bring-up sends process data before requesting OP, so the group goes SAFE-OP, then
//!   OP is requested while cycles run.

use super::EthercatError;
use ethercrab::subdevice_group::{Op, PreOp};
use ethercrab::{Command, MainDevice, SubDeviceGroup, SubDeviceState};
use rota_firmware::drivers::base::{Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::time::{Duration, Instant};

/// Most SubDevices the group holds (power board, four wheels, and an arm's six if present).
pub const MAX_SUBDEVICES: usize = 16;
/// Process image, bytes: 4 × (5 + 32) for the wheels and room for an arm.
pub const MAX_PDI: usize = 1024;
/// SII names of the wheel controllers (youbot_driver `youbot-ethercat.cfg`).
pub const WHEEL_NAMES: [&str; 2] = ["TMCM-1632", "TMCM-174"];
/// SII name of the power board.
pub const POWER_BOARD_NAME: &str = "KR-845";
/// Largest mailbox area accepted, bytes (a TMCL request is 8).
const MAX_MAILBOX: usize = 512;
/// SyncManager 0 and 1 configuration registers (ETG.1000.4 / ESC datasheet: 8 bytes each).
const SM0: u16 = 0x0800;
const SM1: u16 = 0x0808;
/// SM1's status byte, and its "mailbox full" bit.
const SM1_STATUS: u16 = 0x080D;
const SM_STATUS_FULL: u8 = 1 << 3;
/// How long OP may take once requested.
const OP_TIMEOUT: Duration = Duration::from_secs(5);

/// The group type once in OP.
pub type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, ethercrab::DefaultLock, Op>;

/// One wheel's place on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelSlot {
    /// Index in the group (bus order).
    pub index: usize,
    /// Configured station address.
    pub address: u16,
    /// SM0 (master → wheel mailbox) physical start and length, bytes.
    pub mailbox_out: (u16, u16),
    /// SM1 (wheel → master mailbox) physical start and length, bytes.
    pub mailbox_in: (u16, u16),
}

/// What bring-up found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentInfo {
    /// Every SubDevice's SII name, bus order.
    pub names: Vec<String>,
    /// The wheels, indexed by [`Wheel::index`].
    pub wheels: [WheelSlot; WHEELS],
    /// Whether a KR-845 is on the bus.
    pub power_board: bool,
    /// Working counter a good process-data cycle returns.
    pub expected_wkc: u16,
}

/// The youBot base on an ethercrab MainDevice, in OP.
pub struct YoubotBus {
    maindevice: &'static MainDevice<'static>,
    group: OpGroup,
    info: SegmentInfo,
}

/// Checks the SubDevice names: exactly four wheel controllers, and returns their group indices.
pub fn find_wheels(names: &[String]) -> Result<[usize; WHEELS], EthercatError> {
    let found: Vec<usize> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| WHEEL_NAMES.contains(&n.as_str()))
        .map(|(i, _)| i)
        .collect();
    <[usize; WHEELS]>::try_from(found.as_slice()).map_err(|_| EthercatError::NotAYoubot {
        wheels: found.len(),
        names: names.join(", "),
    })
}

impl YoubotBus {
    /// Discovers the segment, checks it is a youBot base, and brings it to OP with process data
    /// running. `now` is ethercrab's clock (nanoseconds since 2000; DC is not used).
    pub async fn bring_up(
        maindevice: &'static MainDevice<'static>,
        now: impl Fn() -> u64 + Copy,
    ) -> Result<Self, EthercatError> {
        let group: SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, ethercrab::DefaultLock, PreOp> =
            maindevice
                .init_single_group(now)
                .await
                .map_err(EthercatError::Bus)?;
        let names: Vec<String> = group
            .iter(maindevice)
            .map(|s| s.name().to_string())
            .collect();
        let wheel_indices = find_wheels(&names)?;
        let power_board = names.iter().any(|n| n == POWER_BOARD_NAME);
        if !power_board {
            log::warn!(
                "no {POWER_BOARD_NAME} on the bus (SubDevices: {})",
                names.join(", ")
            );
        }
        // Mailbox areas, as the master configured them from the SII (PRE-OP).
        let unset = WheelSlot {
            index: 0,
            address: 0,
            mailbox_out: (0, 0),
            mailbox_in: (0, 0),
        };
        let mut wheels = [unset; WHEELS];
        for (wheel, &i) in Wheel::ALL.iter().zip(&wheel_indices) {
            let sd = group.subdevice(maindevice, i).map_err(EthercatError::Bus)?;
            let address = sd.configured_address();
            let sm0: [u8; 8] = sd.register_read(SM0).await.map_err(EthercatError::Bus)?;
            let sm1: [u8; 8] = sd.register_read(SM1).await.map_err(EthercatError::Bus)?;
            let area = |r: [u8; 8]| {
                (
                    u16::from_le_bytes([r[0], r[1]]),
                    u16::from_le_bytes([r[2], r[3]]),
                )
            };
            let (out, inp) = (area(sm0), area(sm1));
            for (start, len) in [out, inp] {
                if !(8..=MAX_MAILBOX as u16).contains(&len) || start < 0x1000 {
                    return Err(EthercatError::Mailbox {
                        wheel: *wheel,
                        what: "mailbox SyncManager not configured as expected",
                    });
                }
            }
            wheels[wheel.index()] = WheelSlot {
                index: i,
                address,
                mailbox_out: out,
                mailbox_in: inp,
            };
        }
        let group = group
            .into_safe_op(maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        // Process data sizes are known now.
        let mut expected_wkc = 0u16;
        for (i, sd) in group.iter(maindevice).enumerate() {
            let io = sd.io_raw();
            let (inputs, outputs) = (io.inputs().len(), io.outputs().len());
            let wheel = Wheel::ALL
                .into_iter()
                .find(|w| wheel_indices[w.index()] == i);
            if let Some(wheel) = wheel {
                if outputs != WHEEL_COMMAND_LEN || inputs < STATUS_LEN {
                    return Err(EthercatError::ProcessData {
                        wheel,
                        inputs,
                        outputs,
                    });
                }
            }
            expected_wkc += u16::from(inputs > 0) + 2 * u16::from(outputs > 0);
        }
        let group = group
            .request_into_op(maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        let info = SegmentInfo {
            names,
            wheels,
            power_board,
            expected_wkc,
        };
        let bus = Self {
            maindevice,
            group,
            info,
        };
        // Motor-stop outputs while the SubDevices go to OP (they need process data to do so).
        let stop = [[0u8; WHEEL_COMMAND_LEN]; WHEELS];
        let mut statuses = [[0u8; STATUS_LEN]; WHEELS];
        let t0 = Instant::now();
        loop {
            match bus.cycle(&stop, &mut statuses).await {
                Ok(()) => return Ok(bus),
                Err(EthercatError::NotOperational { .. }) if t0.elapsed() < OP_TIMEOUT => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// What bring-up found.
    pub fn info(&self) -> &SegmentInfo {
        &self.info
    }

    /// One process-data exchange: `outputs` to the wheels, their first [`STATUS_LEN`] input
    /// bytes into `inputs`. Fails on a lost frame, a wrong working counter (a SubDevice
    /// missing or not exchanging) or any SubDevice not in OP; `inputs` is then untouched.
    pub async fn cycle(
        &self,
        outputs: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        inputs: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), EthercatError> {
        for (slot, out) in self.info.wheels.iter().zip(outputs) {
            let sd = self
                .group
                .subdevice(self.maindevice, slot.index)
                .map_err(EthercatError::Bus)?;
            let mut o = sd.outputs_raw_mut();
            if let Some(dst) = o.get_mut(..WHEEL_COMMAND_LEN) {
                dst.copy_from_slice(out);
            }
        }
        let r = self
            .group
            .tx_rx(self.maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        // A SubDevice that does not answer at all also fails its state check: the working
        // counter names the cause.
        if r.working_counter != self.info.expected_wkc {
            return Err(EthercatError::WorkingCounter {
                expected: self.info.expected_wkc,
                received: r.working_counter,
            });
        }
        if let Some(i) = r
            .subdevice_states
            .iter()
            .position(|s| *s != SubDeviceState::Op)
        {
            self.request_op(&r.subdevice_states).await;
            return Err(EthercatError::NotOperational {
                subdevice: i,
                state: format!("{:?}", r.subdevice_states[i]),
            });
        }
        for (slot, inp) in self.info.wheels.iter().zip(inputs.iter_mut()) {
            let sd = self
                .group
                .subdevice(self.maindevice, slot.index)
                .map_err(EthercatError::Bus)?;
            let i = sd.inputs_raw();
            if let Some(src) = i.get(..STATUS_LEN) {
                inp.copy_from_slice(src);
            }
        }
        Ok(())
    }

    /// Asks every SubDevice not in OP to go back to OP, acknowledging its error (AL control
    /// 0x0120: state 8 = OP, bit 4 = error acknowledge). A wheel that dropped to SAFE-OP (its
    /// sync-manager watchdog after a stalled master, say) is back on the next cycles; meanwhile
    /// the base is stopped by the firmware. Failures are left to the next cycle's check.
    async fn request_op(&self, states: &[SubDeviceState]) {
        const AL_CONTROL: u16 = 0x0120;
        const OP_WITH_ACK: u16 = 0x0008 | 0x0010;
        for (i, state) in states.iter().enumerate() {
            if *state == SubDeviceState::Op {
                continue;
            }
            if let Ok(sd) = self.group.subdevice(self.maindevice, i) {
                let _ = sd.register_write(AL_CONTROL, OP_WITH_ACK).await;
            }
        }
    }

    /// One raw TMCL transaction with `wheel`: the 8 request bytes written over the
    /// whole SM0 area, the reply read from SM1 once it is full, at most `timeout` after the
    /// write. A reply left over from an earlier, timed-out transaction is read and dropped
    /// first, so replies never answer the wrong request.
    pub async fn tmcl(
        &self,
        wheel: Wheel,
        request: &[u8; 8],
        timeout: Duration,
    ) -> Result<[u8; 8], EthercatError> {
        let slot = self.info.wheels[wheel.index()];
        let md = self.maindevice;
        let mailbox = |what| EthercatError::Mailbox { wheel, what };
        let (in_start, in_len) = slot.mailbox_in;
        if self.sm1_full(slot).await? {
            Command::fprd(slot.address, in_start)
                .receive_slice(md, in_len)
                .await
                .map_err(EthercatError::Bus)?;
        }
        let (out_start, out_len) = slot.mailbox_out;
        let mut buf = [0u8; MAX_MAILBOX];
        buf[..8].copy_from_slice(request);
        let area = buf
            .get(..usize::from(out_len))
            .ok_or(mailbox("SM0 longer than supported"))?;
        Command::fpwr(slot.address, out_start)
            .send(md, area)
            .await
            .map_err(EthercatError::Bus)?;
        let t0 = Instant::now();
        while !self.sm1_full(slot).await? {
            if t0.elapsed() > timeout {
                return Err(EthercatError::MailboxTimeout { wheel });
            }
            // Yield to the other tasks between polls.
            futures_lite::future::yield_now().await;
        }
        let reply = Command::fprd(slot.address, in_start)
            .receive_slice(md, in_len)
            .await
            .map_err(EthercatError::Bus)?;
        let mut out = [0u8; 8];
        out.copy_from_slice(reply.get(..8).ok_or(mailbox("SM1 shorter than a reply"))?);
        Ok(out)
    }

    async fn sm1_full(&self, slot: WheelSlot) -> Result<bool, EthercatError> {
        let status: u8 = Command::fprd(slot.address, SM1_STATUS)
            .receive(self.maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        Ok(status & SM_STATUS_FULL != 0)
    }

    /// Back to SAFE-OP (outputs ignored by the wheels), then PRE-OP and INIT.
    pub async fn shut_down(self) -> Result<(), EthercatError> {
        let g = self
            .group
            .into_safe_op(self.maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        let g = g
            .into_pre_op(self.maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        g.into_init(self.maindevice)
            .await
            .map_err(EthercatError::Bus)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_youbot_base_is_four_wheel_controllers_in_bus_order() {
        let base = names(&["KR-845", "TMCM-1632", "TMCM-1632", "TMCM-1632", "TMCM-1632"]);
        assert_eq!(find_wheels(&base), Ok([1, 2, 3, 4]));
        // An arm behind the base: its joints have other names.
        let arm = names(&[
            "KR-845",
            "TMCM-174",
            "TMCM-174",
            "TMCM-174",
            "TMCM-174",
            "KR-843",
            "TMCM-1610",
        ]);
        assert_eq!(find_wheels(&arm), Ok([1, 2, 3, 4]));
        for bad in [
            names(&["KR-845", "TMCM-1632", "TMCM-1632", "TMCM-1632"]),
            names(&["EK1100", "EL2008"]),
            names(&[]),
            names(&["TMCM-1632"; 5]),
        ] {
            assert!(
                matches!(find_wheels(&bad), Err(EthercatError::NotAYoubot { .. })),
                "{bad:?}"
            );
        }
    }
}
