//! One software EtherCAT SubDevice controller (ESC): register file, process RAM, SII interface,
//! SyncManagers, FMMUs, the AL state machine and the datagram command semantics with their
//! working counters (ETG.1000.4 §5.4, §6; ETG.1000.6 §5.3, §6.4).
//!
//! Memory map (byte addresses):
//!
//! | range | what |
//! |---|---|
//! | 0x0000–0x000F | type, revision, build, FMMU/SM counts, RAM size, port descriptor, features (read-only) |
//! | 0x0010 / 0x0012 | configured station address (writable) / alias (read-only, loaded from SII word 4) |
//! | 0x0100 / 0x0110 | DL control (writable) / DL status (read-only: link per port) |
//! | 0x0120 / 0x0130 / 0x0134 | AL control (writable) / AL status / AL status code (read-only) |
//! | 0x0500–0x050F | SII interface: owner, control/status, address, 8-byte data window |
//! | 0x0600–0x06FF | 16 FMMUs × 16 bytes |
//! | 0x0800–0x087F | 16 SyncManagers × 8 bytes (start, length, control, status, activate, PDI control) |
//! | 0x0900–0x09FF | DC: absent (no DC is advertised), accesses do not count |
//! | 0x1000– | process RAM ([`EscConfig::ram_kb`] KB) |
//!
//! Every other register below 0x1000 is plain read/write memory. An access increments the
//! working counter when at least one of its bytes is backed and not blocked; blocked means a
//! mailbox SyncManager refusing it (writing a full write mailbox, reading an empty read
//! mailbox) or a process-data SM accessed against its direction.
//!
//! Everything here is driven by the EtherCAT side (datagrams) and by the device application
//! through the `pdi_*` methods; nothing reads a clock. State transitions take effect at once
//! (within the datagram that writes AL control), except SAFE-OP → OP when
//! [`EscConfig::op_waits_for_outputs`] is set: that one completes in [`Esc::pdi_poll`] after the
//! first process-data outputs arrive, as Beckhoff's slave stack code delays it.

use super::frame::{Command, Datagram};
use super::sii::{DeviceSpec, SmUsage, SII_CRC};

/// Number of FMMUs and SyncManagers the register file holds.
pub const CHANNELS: usize = 16;
/// Size of the register file, bytes.
pub const REGISTER_FILE_LEN: usize = 0x1000;
/// First process-RAM address.
pub const RAM_START: u32 = 0x1000;

/// Register addresses used here.
pub mod reg {
    /// ESC type (u8).
    pub const TYPE: u16 = 0x0000;
    /// ESC revision (u8).
    pub const REVISION: u16 = 0x0001;
    /// ESC build (u16).
    pub const BUILD: u16 = 0x0002;
    /// FMMUs supported (u8).
    pub const FMMU_COUNT: u16 = 0x0004;
    /// SyncManagers supported (u8).
    pub const SM_COUNT: u16 = 0x0005;
    /// Process RAM size, KB (u8).
    pub const RAM_SIZE: u16 = 0x0006;
    /// Port descriptor (u8).
    pub const PORT_DESCRIPTOR: u16 = 0x0007;
    /// ESC features supported (u16): bit 2 = DC.
    pub const FEATURES: u16 = 0x0008;
    /// Configured station address (u16).
    pub const STATION_ADDRESS: u16 = 0x0010;
    /// Configured station alias (u16).
    pub const STATION_ALIAS: u16 = 0x0012;
    /// DL control (u32); bit 24 enables alias addressing.
    pub const DL_CONTROL: u16 = 0x0100;
    /// DL status (u16).
    pub const DL_STATUS: u16 = 0x0110;
    /// AL control (u16).
    pub const AL_CONTROL: u16 = 0x0120;
    /// AL status (u16).
    pub const AL_STATUS: u16 = 0x0130;
    /// AL status code (u16).
    pub const AL_STATUS_CODE: u16 = 0x0134;
    /// PDI control (u8).
    pub const PDI_CONTROL: u16 = 0x0140;
    /// Watchdog divider (u16).
    pub const WATCHDOG_DIVIDER: u16 = 0x0400;
    /// PDI watchdog time (u16).
    pub const WATCHDOG_PDI: u16 = 0x0410;
    /// SM watchdog time (u16).
    pub const WATCHDOG_SM: u16 = 0x0420;
    /// Process-data watchdog status (u16): bit 0 = 0 when expired.
    pub const WATCHDOG_STATUS: u16 = 0x0440;
    /// Process-data watchdog counter (u8): expiries.
    pub const WATCHDOG_COUNTER: u16 = 0x0442;
    /// SII configuration / ownership (u16).
    pub const SII_CONFIG: u16 = 0x0500;
    /// SII control/status (u16).
    pub const SII_CONTROL: u16 = 0x0502;
    /// SII address, words (u32).
    pub const SII_ADDRESS: u16 = 0x0504;
    /// SII data window (8 bytes).
    pub const SII_DATA: u16 = 0x0508;
    /// FMMU 0 (16 bytes each).
    pub const FMMU0: u16 = 0x0600;
    /// SyncManager 0 (8 bytes each).
    pub const SM0: u16 = 0x0800;
    /// First DC register.
    pub const DC_START: u16 = 0x0900;
    /// One past the last DC register.
    pub const DC_END: u16 = 0x0A00;
}

/// AL states (the low nibble of AL control / AL status).
pub mod al {
    /// INIT.
    pub const INIT: u8 = 0x01;
    /// PRE-OP.
    pub const PRE_OP: u8 = 0x02;
    /// BOOT.
    pub const BOOT: u8 = 0x03;
    /// SAFE-OP.
    pub const SAFE_OP: u8 = 0x04;
    /// OP.
    pub const OP: u8 = 0x08;
    /// Error indication (AL status) / error acknowledge (AL control).
    pub const ERROR: u8 = 0x10;
}

/// AL status codes used here (ETG.1000.6 Table 11).
pub mod al_code {
    /// Invalid requested state change.
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    /// Unknown requested state.
    pub const UNKNOWN_STATE: u16 = 0x0012;
    /// Bootstrap not supported.
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    /// Invalid mailbox configuration (PRE-OP).
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    /// SyncManager watchdog.
    pub const SM_WATCHDOG: u16 = 0x001B;
    /// Invalid output configuration.
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    /// Invalid input configuration.
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
}

/// Fixed properties of one ESC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EscConfig {
    /// ESC type (register 0x0000); 0x11 = ET1100 (our assumption for both boards).
    pub esc_type: u8,
    /// ESC revision (0x0001).
    pub revision: u8,
    /// ESC build (0x0002).
    pub build: u16,
    /// Process RAM, KB (0x0006); addresses 0x1000..0x1000 + 1024·ram_kb are backed.
    pub ram_kb: u8,
    /// Which of ports 0–3 have a link (DL status). The segment opens port 1 on every device but
    /// the last so the frame travels on and the ring closes at the end.
    pub ports_open: [bool; 4],
    /// SAFE-OP → OP waits until process-data outputs have been written once (as the SOEM
    /// youBot bring-up provides them before requesting OP); otherwise it is immediate.
    pub op_waits_for_outputs: bool,
    /// The SII data window is 8 bytes (SII control bit 6 set); otherwise 4.
    pub sii_8_byte_reads: bool,
    /// After an SII command, how many EtherCAT reads of SII control (0x0503) still see the busy
    /// bit (15); 0 (the default) = never busy. A real EEPROM is busy for some µs; a master that
    /// polls only once per bus cycle then sees it, and ethercrab's 10 ms default EEPROM timeout
    /// covers only a few such polls.
    pub sii_busy_polls: u8,
    /// The SyncManager watchdog is enforced: a device in OP whose outputs SM (with its
    /// watchdog bit, control bit 6) has not been written for the time registers 0x0400/0x0420
    /// give (100 ms by default) drops to SAFE-OP with 0x001B. Off by default: whether a TMCM
    /// does this is not known.
    pub sm_watchdog: bool,
}

impl Default for EscConfig {
    fn default() -> Self {
        Self {
            esc_type: 0x11,
            revision: 0x00,
            build: 0x0002,
            ram_kb: 8,
            ports_open: [true, false, false, false],
            op_waits_for_outputs: true,
            sii_8_byte_reads: true,
            sii_busy_polls: 0,
            sm_watchdog: false,
        }
    }
}

/// One ESC's AL status as the master sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AlStatus {
    /// State (one of [`al`]'s state values).
    pub state: u8,
    /// Error indication bit.
    pub error: bool,
    /// AL status code.
    pub code: u16,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct SmRegs {
    start: u16,
    len: u16,
    control: u8,
    enabled: bool,
}

impl SmRegs {
    fn is_mailbox(&self) -> bool {
        self.control & 0x03 == 0x02
    }
    fn master_writes(&self) -> bool {
        self.control & 0x0C == 0x04
    }
    fn contains(&self, a: u32) -> bool {
        self.enabled
            && a >= u32::from(self.start)
            && a < u32::from(self.start) + u32::from(self.len)
    }
    fn last(&self) -> u32 {
        u32::from(self.start) + u32::from(self.len).saturating_sub(1)
    }
}

/// A software ESC with its SII and its device's SyncManager layout.
#[derive(Debug, Clone)]
pub struct Esc {
    config: EscConfig,
    spec: DeviceSpec,
    regs: Vec<u8>,
    ram: Vec<u8>,
    sii: Vec<u8>,
    /// Mailbox "full" per SM.
    full: [bool; CHANNELS],
    /// SM registers as last applied (to notice reconfiguration).
    applied: [[u8; 8]; CHANNELS],
    /// An outputs SM's last byte was written since the application last took it.
    fresh_outputs: bool,
    /// Outputs were written since SAFE-OP was entered from below.
    outputs_since_safe_op: bool,
    /// OP was requested and waits for outputs.
    op_pending: bool,
    /// Reads of SII control left that show busy.
    sii_busy_left: u8,
}

enum Access {
    Read,
    Write,
    ReadWrite,
}

impl Esc {
    /// An ESC at power-on (INIT), its registers loaded from `spec`'s SII image.
    pub fn new(config: EscConfig, spec: DeviceSpec) -> Self {
        let sii = spec.image();
        let ram_len = usize::from(config.ram_kb) * 1024;
        let mut esc = Self {
            config,
            spec,
            regs: vec![0; REGISTER_FILE_LEN],
            ram: vec![0; ram_len],
            sii,
            full: [false; CHANNELS],
            applied: [[0; 8]; CHANNELS],
            fresh_outputs: false,
            outputs_since_safe_op: false,
            op_pending: false,
            sii_busy_left: 0,
        };
        esc.power_on();
        esc
    }

    fn power_on(&mut self) {
        let c = self.config;
        self.regs[usize::from(reg::TYPE)] = c.esc_type;
        self.regs[usize::from(reg::REVISION)] = c.revision;
        self.set16(reg::BUILD, c.build);
        self.regs[usize::from(reg::FMMU_COUNT)] = CHANNELS as u8;
        self.regs[usize::from(reg::SM_COUNT)] = CHANNELS as u8;
        self.regs[usize::from(reg::RAM_SIZE)] = c.ram_kb;
        // Ports 0 and 1 MII (0b11 each), 2 and 3 not implemented.
        self.regs[usize::from(reg::PORT_DESCRIPTOR)] = 0x0F;
        // Features: no FMMU bit operations beyond bytes, no DC (bit 2 clear).
        self.set16(reg::FEATURES, 0x0000);
        self.update_dl_status();
        self.set16(reg::AL_CONTROL, u16::from(al::INIT));
        self.set16(reg::AL_STATUS, u16::from(al::INIT));
        self.set16(reg::WATCHDOG_DIVIDER, 0x09C2);
        self.set16(reg::WATCHDOG_PDI, 0x03E8);
        self.set16(reg::WATCHDOG_SM, 0x03E8);
        // Process-data watchdog status: 1 = active or disabled (not expired).
        self.set16(reg::WATCHDOG_STATUS, 0x0001);
        // SII control: bit 6 = 8-byte reads.
        self.set16(
            reg::SII_CONTROL,
            if c.sii_8_byte_reads { 0x0040 } else { 0x0000 },
        );
        self.load_sii_config();
    }

    fn update_dl_status(&mut self) {
        let mut dl = 0x0003u16; // PDI operational, PDI watchdog reloaded
        for (p, open) in self.config.ports_open.iter().enumerate() {
            if *open {
                dl |= 1 << (4 + p); // link
                dl |= 1 << (9 + 2 * p); // communication established
            } else {
                dl |= 1 << (8 + 2 * p); // loop closed
            }
        }
        self.set16(reg::DL_STATUS, dl);
    }

    /// Opens or closes port `port` (0..4): DL status shows its link and loop state. Out-of-range
    /// ports are ignored.
    pub fn set_port_open(&mut self, port: usize, open: bool) {
        if let Some(p) = self.config.ports_open.get_mut(port) {
            *p = open;
            self.update_dl_status();
        }
    }

    /// Loads the ESC configuration area from the SII (alias, PDI control), or flags a checksum
    /// error in SII control bit 11 and loads nothing, as an ESC does.
    fn load_sii_config(&mut self) {
        let ok = self.sii.len() >= 16 && SII_CRC.checksum(&self.sii[..14]) == self.sii[14];
        let ctl = self.get16(reg::SII_CONTROL);
        if ok {
            self.set16(reg::SII_CONTROL, ctl & !0x0800);
            let alias = u16::from_le_bytes([self.sii[8], self.sii[9]]);
            self.set16(reg::STATION_ALIAS, alias);
            self.regs[usize::from(reg::PDI_CONTROL)] = self.sii[0];
        } else {
            self.set16(reg::SII_CONTROL, ctl | 0x0800);
        }
    }

    fn get16(&self, r: u16) -> u16 {
        let i = usize::from(r);
        u16::from_le_bytes([self.regs[i], self.regs[i + 1]])
    }

    fn set16(&mut self, r: u16, v: u16) {
        let i = usize::from(r);
        self.regs[i..i + 2].copy_from_slice(&v.to_le_bytes());
    }

    /// The device's SII description.
    pub fn spec(&self) -> &DeviceSpec {
        &self.spec
    }

    /// The SII image as the ESC holds it now (the master may write it).
    pub fn sii(&self) -> &[u8] {
        &self.sii
    }

    /// Replaces the SII image (fault injection: e.g. a corrupt checksum) and reloads the
    /// configuration area from it, as a power cycle of the EEPROM would.
    pub fn set_sii(&mut self, image: Vec<u8>) {
        self.sii = image;
        self.load_sii_config();
    }

    /// `len` bytes of the register file or process RAM from `addr`, as the ESC holds them (no
    /// SyncManager side effects; unbacked bytes read 0).
    pub fn peek(&self, addr: u16, len: usize) -> Vec<u8> {
        (0..len)
            .map(|i| self.peek_byte(u32::from(addr) + i as u32).unwrap_or(0))
            .collect()
    }

    fn peek_byte(&self, a: u32) -> Option<u8> {
        if a < REGISTER_FILE_LEN as u32 {
            if self.is_dc(a) {
                return None;
            }
            return self.regs.get(a as usize).copied();
        }
        self.ram.get((a - RAM_START) as usize).copied()
    }

    fn is_dc(&self, a: u32) -> bool {
        a >= u32::from(reg::DC_START) && a < u32::from(reg::DC_END)
    }

    /// The configured station address (register 0x0010).
    pub fn station_address(&self) -> u16 {
        self.get16(reg::STATION_ADDRESS)
    }

    /// AL status and status code.
    pub fn al_status(&self) -> AlStatus {
        let s = self.get16(reg::AL_STATUS) as u8;
        AlStatus {
            state: s & 0x0F,
            error: s & al::ERROR != 0,
            code: self.get16(reg::AL_STATUS_CODE),
        }
    }

    fn set_al(&mut self, state: u8, error: bool, code: u16) {
        let prev = self.al_status().state;
        let s = state | if error { al::ERROR } else { 0 };
        self.set16(reg::AL_STATUS, u16::from(s));
        self.set16(reg::AL_STATUS_CODE, code);
        if state != al::OP {
            self.op_pending = false;
        }
        if state == al::SAFE_OP && prev < al::SAFE_OP {
            self.outputs_since_safe_op = false;
        }
        if state < al::SAFE_OP {
            self.fresh_outputs = false;
            self.outputs_since_safe_op = false;
        }
        if state == al::INIT {
            self.full = [false; CHANNELS];
            self.refresh_sm_status();
        }
    }

    /// The SyncManager watchdog time the registers give: (divider 0x0400 + 2) × 40 ns × the SM
    /// watchdog 0x0420, seconds; `None` when it is 0 (disabled), when the device has no outputs
    /// SM, or when that SM does not enable its watchdog.
    pub fn sm_watchdog_s(&self) -> Option<f64> {
        let (n, _) = self.spec.sm(SmUsage::Outputs)?;
        if self.sm(n).control & 0x40 == 0 {
            return None;
        }
        let div = f64::from(self.get16(reg::WATCHDOG_DIVIDER));
        let wd = self.get16(reg::WATCHDOG_SM);
        (wd != 0).then(|| (div + 2.0) * 40e-9 * f64::from(wd))
    }

    /// Whether [`EscConfig::sm_watchdog`] is on.
    pub fn enforces_sm_watchdog(&self) -> bool {
        self.config.sm_watchdog
    }

    /// The SM watchdog expired: status bit cleared, counter incremented, and the application
    /// drops to SAFE-OP with 0x001B (if it was in OP).
    pub fn expire_sm_watchdog(&mut self) {
        let status = self.get16(reg::WATCHDOG_STATUS);
        self.set16(reg::WATCHDOG_STATUS, status & !0x0001);
        let c = &mut self.regs[usize::from(reg::WATCHDOG_COUNTER)];
        *c = c.saturating_add(1);
        if self.al_status().state == al::OP {
            self.force_al_state(al::SAFE_OP, al_code::SM_WATCHDOG);
        }
    }

    /// The application drops the device to `state` with the error bit and `code` set (e.g.
    /// SAFE-OP with 0x001B, SyncManager watchdog), as a TMCM would on its own.
    pub fn force_al_state(&mut self, state: u8, code: u16) {
        self.set_al(state & 0x0F, true, code);
    }

    fn sm(&self, n: usize) -> SmRegs {
        let b = usize::from(reg::SM0) + 8 * n;
        let r = &self.regs[b..b + 8];
        SmRegs {
            start: u16::from_le_bytes([r[0], r[1]]),
            len: u16::from_le_bytes([r[2], r[3]]),
            control: r[4],
            enabled: r[6] & 0x01 != 0,
        }
    }

    fn sm_at(&self, a: u32) -> Option<(usize, SmRegs)> {
        (0..CHANNELS)
            .map(|n| (n, self.sm(n)))
            .find(|(_, s)| s.contains(a))
    }

    fn refresh_sm_status(&mut self) {
        for n in 0..CHANNELS {
            let s = self.sm(n);
            let status = if s.is_mailbox() && self.full[n] {
                0x08 | if s.master_writes() { 0x01 } else { 0x02 }
            } else {
                0x00
            };
            self.regs[usize::from(reg::SM0) + 8 * n + 5] = status;
        }
    }

    /// Bits of register byte `a` the master may write.
    fn write_mask(a: u32) -> u8 {
        match a {
            0x0000..=0x000F => 0x00,
            0x0012..=0x0013 => 0x00,
            0x0110..=0x0111 => 0x00,
            0x0130..=0x013F => 0x00,
            0x0140..=0x014F => 0x00,
            0x0500 => 0x03,
            0x0501 => 0x00,
            0x0502 => 0x01,
            0x0503 => 0x07,
            0x0800..=0x087F => match (a - 0x0800) % 8 {
                5 | 7 => 0x00,
                6 => 0xC3,
                _ => 0xFF,
            },
            _ => 0xFF,
        }
    }

    /// EtherCAT-side read of one physical byte with SyncManager semantics; `None` when the
    /// byte is unbacked or blocked.
    fn read_byte(&mut self, a: u32) -> Option<u8> {
        if a < REGISTER_FILE_LEN as u32 {
            if self.is_dc(a) {
                return None;
            }
            let v = self.regs.get(a as usize).copied();
            if a == u32::from(reg::SII_CONTROL) + 1 && self.sii_busy_left > 0 {
                self.sii_busy_left -= 1;
                if self.sii_busy_left == 0 {
                    let ctl = self.get16(reg::SII_CONTROL);
                    self.set16(reg::SII_CONTROL, ctl & !0x8000);
                }
            }
            return v;
        }
        let i = (a - RAM_START) as usize;
        let v = *self.ram.get(i)?;
        if let Some((n, s)) = self.sm_at(a) {
            if s.master_writes() {
                return None;
            }
            if s.is_mailbox() {
                if !self.full[n] {
                    return None;
                }
                if a == s.last() {
                    self.full[n] = false;
                    self.refresh_sm_status();
                }
            }
        }
        Some(v)
    }

    /// EtherCAT-side write of one physical byte; `false` when unbacked or blocked.
    fn write_byte(&mut self, a: u32, v: u8) -> bool {
        if a < REGISTER_FILE_LEN as u32 {
            if self.is_dc(a) {
                return false;
            }
            let m = Self::write_mask(a);
            let r = &mut self.regs[a as usize];
            *r = (*r & !m) | (v & m);
            return true;
        }
        let i = (a - RAM_START) as usize;
        if i >= self.ram.len() {
            return false;
        }
        if let Some((n, s)) = self.sm_at(a) {
            if !s.master_writes() {
                return false;
            }
            if s.is_mailbox() {
                if self.full[n] {
                    return false;
                }
                self.ram[i] = v;
                if a == s.last() {
                    self.full[n] = true;
                    self.refresh_sm_status();
                }
                return true;
            }
            self.ram[i] = v;
            if a == s.last() {
                self.fresh_outputs = true;
                self.regs[usize::from(reg::WATCHDOG_STATUS)] |= 0x01;
                if self.al_status().state >= al::SAFE_OP {
                    self.outputs_since_safe_op = true;
                }
            }
            return true;
        }
        self.ram[i] = v;
        true
    }

    fn phys_read(&mut self, ado: u16, data: &mut [u8], or: bool) -> bool {
        let mut hit = false;
        for (k, d) in data.iter_mut().enumerate() {
            if let Some(v) = self.read_byte(u32::from(ado) + k as u32) {
                *d = if or { *d | v } else { v };
                hit = true;
            }
        }
        hit
    }

    fn phys_write(&mut self, ado: u16, data: &[u8]) -> bool {
        let mut hit = false;
        for (k, d) in data.iter().enumerate() {
            hit |= self.write_byte(u32::from(ado) + k as u32, *d);
        }
        if hit {
            self.after_write(u32::from(ado), data.len() as u32);
        }
        hit
    }

    /// Register side effects of a write covering `[start, start + len)`.
    fn after_write(&mut self, start: u32, len: u32) {
        let end = start + len;
        let touches = |lo: u16, hi: u16| start < u32::from(hi) && end > u32::from(lo);
        if touches(reg::SM0, reg::SM0 + 8 * CHANNELS as u16) {
            self.sm_config_written();
        }
        if touches(reg::SII_CONTROL, reg::SII_CONTROL + 2) {
            self.sii_command();
        }
        if touches(reg::AL_CONTROL, reg::AL_CONTROL + 2) {
            self.al_control_written();
        }
    }

    fn sm_config_written(&mut self) {
        for n in 0..CHANNELS {
            let b = usize::from(reg::SM0) + 8 * n;
            let mut now = [0u8; 8];
            now.copy_from_slice(&self.regs[b..b + 8]);
            // Status (5) and PDI control (7) are the ESC's; compare the master's bytes.
            let key = |r: &[u8; 8]| [r[0], r[1], r[2], r[3], r[4], r[6]];
            if key(&now) != key(&self.applied[n]) {
                self.full[n] = false;
                self.applied[n] = now;
            }
        }
        self.refresh_sm_status();
    }

    fn sii_command(&mut self) {
        let ctl = self.get16(reg::SII_CONTROL);
        let cmd = (ctl >> 8) & 0x07;
        // Commands self-clear; errors from an earlier command are cleared by a new one.
        let mut status = (ctl & 0x0841) & !0x0700;
        let pdi_owns = self.regs[usize::from(reg::SII_CONFIG)] & 0x01 != 0;
        if self.sii_busy_left > 0 {
            // Busy: the command bits are dropped, the running command goes on.
            self.set16(reg::SII_CONTROL, (ctl & !0x0700) | 0x8000);
            return;
        }
        if cmd == 0 || pdi_owns {
            self.set16(reg::SII_CONTROL, status | (ctl & 0x2000));
            return;
        }
        let addr = u32::from_le_bytes([
            self.regs[usize::from(reg::SII_ADDRESS)],
            self.regs[usize::from(reg::SII_ADDRESS) + 1],
            self.regs[usize::from(reg::SII_ADDRESS) + 2],
            self.regs[usize::from(reg::SII_ADDRESS) + 3],
        ]) as usize;
        match cmd {
            0x01 => {
                let window = if self.config.sii_8_byte_reads { 8 } else { 4 };
                for k in 0..window {
                    let v = addr
                        .checked_mul(2)
                        .and_then(|b| self.sii.get(b + k).copied())
                        .unwrap_or(0xFF);
                    self.regs[usize::from(reg::SII_DATA) + k] = v;
                }
            }
            0x02 => {
                let write_enable = ctl & 0x0001 != 0;
                let at = addr.checked_mul(2);
                match at {
                    Some(b) if write_enable && b + 1 < self.sii.len() => {
                        let d = usize::from(reg::SII_DATA);
                        self.sii[b] = self.regs[d];
                        self.sii[b + 1] = self.regs[d + 1];
                    }
                    _ => status |= 0x2000, // command error
                }
            }
            0x04 => self.load_sii_config(),
            _ => status |= 0x2000, // more than one command bit
        }
        // A reload may have changed the checksum-error bit.
        let now = self.get16(reg::SII_CONTROL);
        status = (status & !0x0800) | (now & 0x0800);
        // Write enable is cleared after every command; busy while the command "runs".
        self.sii_busy_left = self.config.sii_busy_polls;
        let busy = if self.sii_busy_left > 0 { 0x8000 } else { 0 };
        self.set16(reg::SII_CONTROL, (status & !0x0001) | busy);
    }

    fn sm_matches(&self, usage: SmUsage) -> bool {
        let Some((n, want)) = self.spec.sm(usage) else {
            return true;
        };
        let s = self.sm(n);
        s.enabled
            && s.start == want.start
            && s.len == want.len
            && (s.control & 0x0F) == (usage.control() & 0x0F)
    }

    fn al_control_written(&mut self) {
        let ctl = self.get16(reg::AL_CONTROL) as u8;
        let requested = ctl & 0x0F;
        let ack = ctl & al::ERROR != 0;
        let now = self.al_status();
        if now.error && !ack {
            // Requests are not processed while an error is indicated and not acknowledged.
            return;
        }
        let fail = |code| (now.state, true, code);
        let (state, error, code) = match requested {
            al::INIT => (al::INIT, false, 0),
            al::PRE_OP => match now.state {
                al::INIT => {
                    if self.sm_matches(SmUsage::MailboxWrite)
                        && self.sm_matches(SmUsage::MailboxRead)
                    {
                        (al::PRE_OP, false, 0)
                    } else {
                        fail(al_code::INVALID_MAILBOX_CONFIG)
                    }
                }
                _ => (al::PRE_OP, false, 0),
            },
            al::BOOT => fail(al_code::BOOTSTRAP_NOT_SUPPORTED),
            al::SAFE_OP => match now.state {
                al::PRE_OP => {
                    if !self.sm_matches(SmUsage::Outputs) {
                        fail(al_code::INVALID_OUTPUT_CONFIG)
                    } else if !self.sm_matches(SmUsage::Inputs) {
                        fail(al_code::INVALID_INPUT_CONFIG)
                    } else {
                        (al::SAFE_OP, false, 0)
                    }
                }
                al::SAFE_OP | al::OP => (al::SAFE_OP, false, 0),
                _ => fail(al_code::INVALID_STATE_CHANGE),
            },
            al::OP => match now.state {
                al::SAFE_OP => {
                    let has_outputs = self.spec.sm(SmUsage::Outputs).is_some();
                    if self.config.op_waits_for_outputs
                        && has_outputs
                        && !self.outputs_since_safe_op
                    {
                        self.set_al(al::SAFE_OP, false, 0);
                        self.op_pending = true;
                        return;
                    }
                    (al::OP, false, 0)
                }
                al::OP => (al::OP, false, 0),
                _ => fail(al_code::INVALID_STATE_CHANGE),
            },
            _ => fail(al_code::UNKNOWN_STATE),
        };
        self.set_al(state, error, code);
    }

    /// The device application's poll, once per frame: completes a pending SAFE-OP → OP when
    /// outputs have arrived.
    pub fn pdi_poll(&mut self) {
        if self.op_pending && self.outputs_since_safe_op {
            let s = self.al_status();
            if s.state == al::SAFE_OP && !s.error {
                self.set_al(al::OP, false, 0);
            }
            self.op_pending = false;
        }
    }

    /// Application side: if the write mailbox (the SM declared [`SmUsage::MailboxWrite`]) is
    /// full and the read mailbox is free, takes the request (the whole SM area) and empties the
    /// write mailbox. A TMCM only answers when it can put the reply somewhere.
    pub fn pdi_take_mailbox_request(&mut self) -> Option<Vec<u8>> {
        let (wn, _) = self.spec.sm(SmUsage::MailboxWrite)?;
        let (rn, _) = self.spec.sm(SmUsage::MailboxRead)?;
        let w = self.sm(wn);
        let r = self.sm(rn);
        if !(w.enabled && w.is_mailbox() && self.full[wn]) {
            return None;
        }
        if !(r.enabled && r.is_mailbox()) || self.full[rn] {
            return None;
        }
        let start = (u32::from(w.start).checked_sub(RAM_START)?) as usize;
        let bytes = self.ram.get(start..start + usize::from(w.len))?.to_vec();
        self.full[wn] = false;
        self.refresh_sm_status();
        Some(bytes)
    }

    /// Application side: puts `reply` at the start of the read mailbox, zeros after it, and
    /// marks it full. `false` when the read mailbox is not configured or still full.
    pub fn pdi_put_mailbox_reply(&mut self, reply: &[u8]) -> bool {
        let Some((rn, _)) = self.spec.sm(SmUsage::MailboxRead) else {
            return false;
        };
        let r = self.sm(rn);
        if !(r.enabled && r.is_mailbox()) || self.full[rn] {
            return false;
        }
        let Some(start) = u32::from(r.start).checked_sub(RAM_START) else {
            return false;
        };
        let start = start as usize;
        let Some(area) = self.ram.get_mut(start..start + usize::from(r.len)) else {
            return false;
        };
        area.fill(0);
        let n = reply.len().min(area.len());
        area[..n].copy_from_slice(&reply[..n]);
        self.full[rn] = true;
        self.refresh_sm_status();
        true
    }

    /// Application side: the outputs SM's bytes, if the master wrote them completely since the
    /// last call.
    pub fn pdi_take_outputs(&mut self) -> Option<Vec<u8>> {
        if !self.fresh_outputs {
            return None;
        }
        self.fresh_outputs = false;
        let (n, _) = self.spec.sm(SmUsage::Outputs)?;
        let s = self.sm(n);
        let start = (u32::from(s.start).checked_sub(RAM_START)?) as usize;
        self.ram
            .get(start..start + usize::from(s.len))
            .map(<[u8]>::to_vec)
    }

    /// Application side: writes `bytes` into the inputs area the SII declares (the PDI writes
    /// its process RAM whatever the master configured).
    pub fn pdi_write_inputs(&mut self, bytes: &[u8]) {
        let Some((_, want)) = self.spec.sm(SmUsage::Inputs) else {
            return;
        };
        let Some(start) = u32::from(want.start).checked_sub(RAM_START) else {
            return;
        };
        let start = start as usize;
        let n = bytes.len().min(usize::from(want.len));
        if let Some(area) = self.ram.get_mut(start..start + n) {
            area.copy_from_slice(&bytes[..n]);
        }
    }

    /// Processes one datagram as this ESC sees it passing through: addressing (and the ADP
    /// increment of position and broadcast commands), data, working counter.
    pub fn process(&mut self, dg: &mut Datagram<&mut [u8]>) {
        let cmd = dg.command();
        let adp = dg.adp();
        let ado = dg.ado();
        let mut inc = 0u16;
        match cmd {
            Command::Nop | Command::Unknown(_) => {}
            Command::Aprd | Command::Apwr | Command::Aprw | Command::Armw => {
                dg.set_adp(adp.wrapping_add(1));
                if adp == 0 {
                    inc = self.access(cmd, ado, dg.data_mut(), false);
                } else if cmd == Command::Armw {
                    inc = u16::from(self.phys_write(ado, dg.data()));
                }
            }
            Command::Fprd | Command::Fpwr | Command::Fprw | Command::Frmw => {
                if self.addressed(adp) {
                    inc = self.access(cmd, ado, dg.data_mut(), false);
                } else if cmd == Command::Frmw {
                    inc = u16::from(self.phys_write(ado, dg.data()));
                }
            }
            Command::Brd | Command::Bwr | Command::Brw => {
                dg.set_adp(adp.wrapping_add(1));
                inc = self.access(cmd, ado, dg.data_mut(), true);
            }
            Command::Lrd | Command::Lwr | Command::Lrw => {
                let addr = dg.logical_address();
                inc = self.logical(cmd, addr, dg.data_mut());
            }
        }
        if inc > 0 {
            dg.set_wkc(dg.wkc().wrapping_add(inc));
        }
    }

    fn addressed(&self, adp: u16) -> bool {
        let alias_enabled = self.regs[usize::from(reg::DL_CONTROL) + 3] & 0x01 != 0;
        adp == self.station_address() || (alias_enabled && adp == self.get16(reg::STATION_ALIAS))
    }

    fn access(&mut self, cmd: Command, ado: u16, data: &mut [u8], broadcast: bool) -> u16 {
        let kind = match cmd {
            Command::Aprd | Command::Fprd | Command::Brd | Command::Armw | Command::Frmw => {
                Access::Read
            }
            Command::Apwr | Command::Fpwr | Command::Bwr => Access::Write,
            _ => Access::ReadWrite,
        };
        match kind {
            Access::Read => u16::from(self.phys_read(ado, data, broadcast)),
            Access::Write => u16::from(self.phys_write(ado, data)),
            Access::ReadWrite => {
                let incoming = data.to_vec();
                let r = self.phys_read(ado, data, broadcast);
                let w = self.phys_write(ado, &incoming);
                u16::from(r) + 2 * u16::from(w)
            }
        }
    }

    fn logical(&mut self, cmd: Command, addr: u32, data: &mut [u8]) -> u16 {
        let reads = matches!(cmd, Command::Lrd | Command::Lrw);
        let writes = matches!(cmd, Command::Lwr | Command::Lrw);
        let incoming = data.to_vec();
        let (mut read_hit, mut write_hit) = (false, false);
        let d_start = u64::from(addr);
        let d_end = d_start + data.len() as u64;
        for f in 0..CHANNELS {
            let b = usize::from(reg::FMMU0) + 16 * f;
            let r = &self.regs[b..b + 16];
            if r[12] & 0x01 == 0 {
                continue;
            }
            let l_start = u64::from(u32::from_le_bytes([r[0], r[1], r[2], r[3]]));
            let len = u64::from(u16::from_le_bytes([r[4], r[5]]));
            let p_start = u64::from(u16::from_le_bytes([r[8], r[9]]));
            let (f_read, f_write) = (r[11] & 0x01 != 0, r[11] & 0x02 != 0);
            let lo = l_start.max(d_start);
            let hi = (l_start + len).min(d_end);
            if lo >= hi {
                continue;
            }
            let mut wrote = false;
            for k in lo..hi {
                let di = (k - d_start) as usize;
                let pa = p_start + (k - l_start);
                if pa > u64::from(u16::MAX) {
                    continue;
                }
                let pa = pa as u32;
                if f_read && reads {
                    if let Some(v) = self.read_byte(pa) {
                        data[di] = v;
                        read_hit = true;
                    }
                }
                if f_write && writes && self.write_byte(pa, incoming[di]) {
                    write_hit = true;
                    wrote = true;
                }
            }
            if wrote {
                let pa_lo = (p_start + (lo - l_start)) as u32;
                self.after_write(pa_lo, (hi - lo) as u32);
            }
        }
        match cmd {
            Command::Lrd => u16::from(read_hit),
            Command::Lwr => u16::from(write_hit),
            _ => u16::from(read_hit) + 2 * u16::from(write_hit),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::frame::{emit_datagram, emit_frame, EthercatFrame};
    use super::*;
    use rota_firmware::drivers::base::Wheel;

    fn tmcm() -> Esc {
        Esc::new(
            EscConfig {
                sii_busy_polls: 1,
                ..EscConfig::default()
            },
            DeviceSpec::tmcm_1632(Wheel::FrontLeft),
        )
    }

    /// Runs one datagram through `esc`; returns (data, wkc, adp after).
    fn run(esc: &mut Esc, cmd: Command, address: u32, data: &[u8]) -> (Vec<u8>, u16, u16) {
        let mut d = Vec::new();
        emit_datagram(&mut d, cmd, 1, address, data, false, 0);
        let mut f = emit_frame([0x10; 6], &d);
        let mut frame = EthercatFrame::new_checked(&mut f[..]).unwrap();
        let mut dg = frame.datagram_at_mut(16).unwrap();
        esc.process(&mut dg);
        (dg.data().to_vec(), dg.wkc(), dg.adp())
    }

    fn fp(station: u16, register: u16) -> u32 {
        u32::from(station) | (u32::from(register) << 16)
    }

    #[test]
    fn identity_registers_and_position_addressing() {
        let mut esc = tmcm();
        let (d, wkc, adp) = run(&mut esc, Command::Aprd, 0, &[0; 2]);
        assert_eq!((d[0], wkc, adp), (0x11, 1, 1));
        // Not at position 0: passes through, ADP still incremented.
        let (d, wkc, adp) = run(&mut esc, Command::Aprd, 0xFFFF, &[0; 2]);
        assert_eq!((d, wkc, adp), (vec![0, 0], 0, 0));
        // Set the station address by position, then read by it.
        let (_, wkc, _) = run(&mut esc, Command::Apwr, 0x0010_0000, &[0x00, 0x10]);
        assert_eq!(wkc, 1);
        assert_eq!(esc.station_address(), 0x1000);
        let (d, wkc, _) = run(&mut esc, Command::Fprd, fp(0x1000, 0x0130), &[0; 2]);
        assert_eq!((d, wkc), (vec![al::INIT, 0], 1));
        let (_, wkc, _) = run(&mut esc, Command::Fprd, fp(0x1001, 0x0130), &[0; 2]);
        assert_eq!(wkc, 0);
        // Read-only registers ignore writes but the write still counts.
        let (_, wkc, _) = run(&mut esc, Command::Fpwr, fp(0x1000, 0x0000), &[0x99]);
        assert_eq!(wkc, 1);
        assert_eq!(esc.peek(0, 1), vec![0x11]);
    }

    #[test]
    fn dc_registers_are_absent() {
        let mut esc = tmcm();
        let (_, wkc, _) = run(&mut esc, Command::Bwr, 0x0900_0000, &[0; 4]);
        assert_eq!(wkc, 0);
        let (_, wkc, _) = run(&mut esc, Command::Brd, 0x0008_0000, &[0; 2]);
        assert_eq!(wkc, 1);
    }

    #[test]
    fn broadcast_read_ors() {
        let mut esc = tmcm();
        let (d, wkc, adp) = run(&mut esc, Command::Brd, 0x0130_0005, &[0x04, 0x00]);
        assert_eq!((d, wkc, adp), (vec![0x05, 0x00], 1, 6));
    }

    #[test]
    fn sii_read_via_registers() {
        let mut esc = tmcm();
        // Word address 8: vendor ID.
        let (_, wkc, _) = run(
            &mut esc,
            Command::Bwr,
            0x0502_0000,
            &[0x00, 0x01, 0x08, 0x00, 0x00, 0x00],
        );
        assert_eq!(wkc, 1);
        assert_eq!(
            esc.peek(reg::SII_CONTROL, 2),
            vec![0x40, 0x80],
            "busy, 8-byte reads"
        );
        // The first read of SII control still sees busy, the next does not.
        let (d, _, _) = run(&mut esc, Command::Aprd, 0x0502_0000, &[0; 2]);
        assert_eq!(d, vec![0x40, 0x80]);
        let (d, _, _) = run(&mut esc, Command::Aprd, 0x0502_0000, &[0; 2]);
        assert_eq!(
            d,
            vec![0x40, 0x00],
            "not busy, 8-byte reads, command cleared"
        );
        assert_eq!(esc.peek(reg::SII_DATA, 8), esc.sii()[16..24].to_vec());
        // While the PDI owns the EEPROM, commands are ignored.
        run(&mut esc, Command::Bwr, 0x0500_0000, &[0x01]);
        run(&mut esc, Command::Bwr, 0x0504_0000, &[0x00, 0x00]);
        run(
            &mut esc,
            Command::Bwr,
            0x0502_0000,
            &[0x00, 0x01, 0x00, 0x00, 0x00, 0x00],
        );
        assert_eq!(esc.peek(reg::SII_DATA, 8), esc.sii()[16..24].to_vec());
        // Beyond the image: blank EEPROM.
        run(&mut esc, Command::Bwr, 0x0500_0000, &[0x00]);
        run(
            &mut esc,
            Command::Bwr,
            0x0502_0000,
            &[0x00, 0x01, 0xFF, 0xFF, 0x00, 0x00],
        );
        assert_eq!(esc.peek(reg::SII_DATA, 8), vec![0xFF; 8]);
        // A command while busy is dropped.
        run(
            &mut esc,
            Command::Bwr,
            0x0502_0000,
            &[0x00, 0x01, 0x08, 0x00, 0x00, 0x00],
        );
        assert_eq!(esc.peek(reg::SII_DATA, 8), vec![0xFF; 8]);
    }

    #[test]
    fn four_byte_sii_window() {
        let mut esc = Esc::new(
            EscConfig {
                sii_8_byte_reads: false,
                sii_busy_polls: 0,
                ..EscConfig::default()
            },
            DeviceSpec::tmcm_1632(Wheel::FrontLeft),
        );
        assert_eq!(esc.peek(reg::SII_CONTROL, 2), vec![0x00, 0x00]);
        run(
            &mut esc,
            Command::Bwr,
            0x0502_0000,
            &[0x00, 0x01, 0x08, 0x00, 0x00, 0x00],
        );
        let mut want = esc.sii()[16..20].to_vec();
        want.extend_from_slice(&[0; 4]);
        assert_eq!(esc.peek(reg::SII_DATA, 8), want);
    }

    #[test]
    fn bad_checksum_is_flagged() {
        let mut esc = tmcm();
        let mut img = esc.sii().to_vec();
        img[14] ^= 0xFF;
        esc.set_sii(img);
        assert_eq!(esc.peek(reg::SII_CONTROL + 1, 1)[0] & 0x08, 0x08);
    }

    fn configure_mailboxes(esc: &mut Esc) {
        run(
            esc,
            Command::Bwr,
            0x0800_0000,
            &[
                0x00, 0x10, 128, 0, 0x26, 0, 1, 0, 0x80, 0x10, 128, 0, 0x22, 0, 1, 0,
            ],
        );
    }

    #[test]
    fn al_state_machine() {
        let mut esc = tmcm();
        // PRE-OP without mailbox SMs: refused with 0x0016, stays INIT with error.
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::PRE_OP, 0]);
        assert_eq!(
            esc.al_status(),
            AlStatus {
                state: al::INIT,
                error: true,
                code: al_code::INVALID_MAILBOX_CONFIG
            }
        );
        // Not acknowledged: ignored even with the config right.
        configure_mailboxes(&mut esc);
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::PRE_OP, 0]);
        assert!(esc.al_status().error);
        // Acknowledged.
        run(
            &mut esc,
            Command::Bwr,
            0x0120_0000,
            &[al::PRE_OP | al::ERROR, 0],
        );
        assert_eq!(esc.al_status().state, al::PRE_OP);
        assert!(!esc.al_status().error);
        // PRE-OP → OP is not allowed.
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::OP, 0]);
        assert_eq!(esc.al_status().code, al_code::INVALID_STATE_CHANGE);
        run(
            &mut esc,
            Command::Bwr,
            0x0120_0000,
            &[al::PRE_OP | al::ERROR, 0],
        );
        // SAFE-OP needs the process-data SMs.
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::SAFE_OP, 0]);
        assert_eq!(esc.al_status().code, al_code::INVALID_OUTPUT_CONFIG);
        run(
            &mut esc,
            Command::Bwr,
            0x0120_0000,
            &[al::PRE_OP | al::ERROR, 0],
        );
        run(
            &mut esc,
            Command::Bwr,
            0x0810_0000,
            &[
                0x00, 0x11, 5, 0, 0x64, 0, 1, 0, 0x80, 0x11, 32, 0, 0x20, 0, 1, 0,
            ],
        );
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::SAFE_OP, 0]);
        assert_eq!(esc.al_status().state, al::SAFE_OP);
        // OP waits for outputs.
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::OP, 0]);
        esc.pdi_poll();
        assert_eq!(esc.al_status().state, al::SAFE_OP);
        run(&mut esc, Command::Fpwr, fp(0, 0x1100), &[1, 2, 3, 4, 5]);
        esc.pdi_poll();
        assert_eq!(esc.al_status().state, al::OP);
        assert_eq!(esc.pdi_take_outputs(), Some(vec![1, 2, 3, 4, 5]));
        assert_eq!(esc.pdi_take_outputs(), None);
        // BOOT is not supported; unknown states are refused.
        run(&mut esc, Command::Bwr, 0x0120_0000, &[al::BOOT, 0]);
        assert_eq!(esc.al_status().code, al_code::BOOTSTRAP_NOT_SUPPORTED);
        assert_eq!(esc.al_status().state, al::OP);
        run(
            &mut esc,
            Command::Bwr,
            0x0120_0000,
            &[al::OP | al::ERROR, 0],
        );
        run(&mut esc, Command::Bwr, 0x0120_0000, &[0x07, 0]);
        assert_eq!(esc.al_status().code, al_code::UNKNOWN_STATE);
        // Reset (INIT + ack) always works.
        run(
            &mut esc,
            Command::Bwr,
            0x0120_0000,
            &[al::INIT | al::ERROR, 0],
        );
        assert_eq!(
            esc.al_status(),
            AlStatus {
                state: al::INIT,
                error: false,
                code: 0
            }
        );
    }

    #[test]
    fn mailbox_semantics() {
        let mut esc = tmcm();
        configure_mailboxes(&mut esc);
        // Read mailbox empty: reading is blocked.
        let (_, wkc, _) = run(&mut esc, Command::Fprd, fp(0, 0x1080), &[0; 128]);
        assert_eq!(wkc, 0);
        // A partial write does not fill it.
        run(&mut esc, Command::Fpwr, fp(0, 0x1000), &[7; 8]);
        assert_eq!(esc.peek(0x0805, 1)[0] & 0x08, 0);
        assert_eq!(esc.pdi_take_mailbox_request(), None);
        // Writing the last byte fills it; a second write is refused.
        let mut req = vec![0u8; 128];
        req[..8].copy_from_slice(&[0, 136, 0, 0, 0, 0, 0, 0]);
        let (_, wkc, _) = run(&mut esc, Command::Fpwr, fp(0, 0x1000), &req);
        assert_eq!(wkc, 1);
        assert_eq!(esc.peek(0x0805, 1)[0] & 0x08, 0x08);
        let (_, wkc, _) = run(&mut esc, Command::Fpwr, fp(0, 0x1000), &req);
        assert_eq!(wkc, 0);
        // The application takes it and answers.
        assert_eq!(esc.pdi_take_mailbox_request(), Some(req.clone()));
        assert_eq!(esc.peek(0x0805, 1)[0] & 0x08, 0);
        assert!(esc.pdi_put_mailbox_reply(b"1632V200"));
        assert!(!esc.pdi_put_mailbox_reply(b"again"), "still full");
        assert_eq!(esc.peek(0x080D, 1)[0] & 0x08, 0x08);
        // Reading part of it leaves it full; reading the last byte empties it.
        let (d, wkc, _) = run(&mut esc, Command::Fprd, fp(0, 0x1080), &[0; 8]);
        assert_eq!((&d[..], wkc), (&b"1632V200"[..], 1));
        assert_eq!(esc.peek(0x080D, 1)[0] & 0x08, 0x08);
        let (d, wkc, _) = run(&mut esc, Command::Fprd, fp(0, 0x1080), &[0; 128]);
        assert_eq!((&d[..8], wkc), (&b"1632V200"[..], 1));
        assert!(d[8..].iter().all(|&b| b == 0));
        assert_eq!(esc.peek(0x080D, 1)[0] & 0x08, 0);
        // Reconfiguring an SM empties it.
        run(&mut esc, Command::Fpwr, fp(0, 0x1000), &req);
        assert_eq!(esc.peek(0x0805, 1)[0] & 0x08, 0x08);
        run(&mut esc, Command::Fpwr, fp(0, 0x0802), &[64, 0]);
        assert_eq!(esc.peek(0x0805, 1)[0] & 0x08, 0);
    }

    #[test]
    fn logical_commands_through_fmmus() {
        let mut esc = tmcm();
        // SM2 outputs at 0x1100 (5), SM3 inputs at 0x1180 (32).
        run(
            &mut esc,
            Command::Bwr,
            0x0810_0000,
            &[
                0x00, 0x11, 5, 0, 0x64, 0, 1, 0, 0x80, 0x11, 32, 0, 0x20, 0, 1, 0,
            ],
        );
        // FMMU0: logical 0x100..0x105 → 0x1100 write; FMMU1: logical 0x0..0x20 ← 0x1180 read.
        let mut fmmus = vec![0u8; 32];
        fmmus[0..4].copy_from_slice(&0x100u32.to_le_bytes());
        fmmus[4..6].copy_from_slice(&5u16.to_le_bytes());
        fmmus[7] = 7;
        fmmus[8..10].copy_from_slice(&0x1100u16.to_le_bytes());
        fmmus[11] = 0x02;
        fmmus[12] = 0x01;
        fmmus[16..20].copy_from_slice(&0u32.to_le_bytes());
        fmmus[20..22].copy_from_slice(&32u16.to_le_bytes());
        fmmus[23] = 7;
        fmmus[24..26].copy_from_slice(&0x1180u16.to_le_bytes());
        fmmus[27] = 0x01;
        fmmus[28] = 0x01;
        run(&mut esc, Command::Bwr, 0x0600_0000, &fmmus);
        let inputs: Vec<u8> = (0..32).collect();
        esc.pdi_write_inputs(&inputs);
        // LRW over inputs (32) then a gap then outputs: read +1, write +2.
        let mut pdi = vec![0xAAu8; 0x105];
        pdi[0x100..].copy_from_slice(&[9, 8, 7, 6, 5]);
        let (d, wkc, _) = run(&mut esc, Command::Lrw, 0, &pdi);
        assert_eq!(wkc, 3);
        assert_eq!(&d[..32], &inputs[..]);
        assert_eq!(d[40], 0xAA, "unmapped bytes pass unchanged");
        assert_eq!(esc.pdi_take_outputs(), Some(vec![9, 8, 7, 6, 5]));
        // LRD counts only reads, LWR only writes, one each.
        let (_, wkc, _) = run(&mut esc, Command::Lrd, 0, &pdi);
        assert_eq!(wkc, 1);
        let (_, wkc, _) = run(&mut esc, Command::Lwr, 0, &pdi);
        assert_eq!(wkc, 1);
        // A logical range this device does not map: untouched.
        let (_, wkc, _) = run(&mut esc, Command::Lrw, 0x1_0000, &[0; 8]);
        assert_eq!(wkc, 0);
        // Writes into an inputs SM from the EtherCAT side are refused.
        let (_, wkc, _) = run(&mut esc, Command::Fpwr, fp(0, 0x1180), &[0; 4]);
        assert_eq!(wkc, 0);
    }

    #[test]
    fn read_write_commands_count_three() {
        let mut esc = tmcm();
        let (d, wkc, _) = run(&mut esc, Command::Fprw, fp(0, 0x0010), &[0x34, 0x12]);
        assert_eq!((d, wkc), (vec![0, 0], 3));
        assert_eq!(esc.station_address(), 0x1234);
        // FRMW: the addressed device reads (+1).
        let (d, wkc, _) = run(&mut esc, Command::Frmw, fp(0x1234, 0x0010), &[0, 0]);
        assert_eq!((d, wkc), (vec![0x34, 0x12], 1));
        // Others write (+1).
        let (_, wkc, _) = run(&mut esc, Command::Frmw, fp(0x9999, 0x0F00), &[5, 6]);
        assert_eq!(wkc, 1);
        assert_eq!(esc.peek(0x0F00, 2), vec![5, 6]);
        // NOP and unknown commands change nothing.
        let (_, wkc, _) = run(&mut esc, Command::Nop, 0, &[1, 2]);
        assert_eq!(wkc, 0);
        let (_, wkc, _) = run(&mut esc, Command::Unknown(0x42), 0, &[1, 2]);
        assert_eq!(wkc, 0);
    }

    #[test]
    fn out_of_range_addresses_are_unbacked() {
        let mut esc = tmcm();
        let (_, wkc, _) = run(&mut esc, Command::Fprd, fp(0, 0xFFF0), &[0; 64]);
        assert_eq!(wkc, 0);
        let (_, wkc, _) = run(&mut esc, Command::Fpwr, fp(0, 0x3000), &[1; 4]);
        assert_eq!(wkc, 0);
        let (_, wkc, _) = run(&mut esc, Command::Fprd, fp(0, 0x2FFE), &[0; 4]);
        assert_eq!(wkc, 1, "partly backed still counts");
    }
}
