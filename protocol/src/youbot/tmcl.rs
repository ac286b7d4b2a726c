//! Raw TMCL mailbox messages, as youbot_driver writes them into the wheel's SM0 mailbox and reads
//! them from SM1 (docs/youbot.md §1.7). Not CoE: no mailbox header, the value is big-endian.
//!
//! ```text
//! request, 8 bytes                         reply, 8 bytes
//!  0      1      2      3      4..8         0       1      2      3      4..8
//! +------+------+------+------+------+     +-------+------+------+------+------+
//! |module|opcode| type | bank |i32 BE|     |reply  |module|status|opcode|i32 BE|
//! +------+------+------+------+------+     |address|      |      |      |      |
//!  0 = drive, 1 = gripper; bank always 0   +-------+------+------+------+------+
//! ```
//!
//! The firmware-version query (opcode 136) is answered with 8 ASCII bytes such as `1632V200`
//! instead of a structured reply; [`FirmwareVersion::parse`] reads them.

use nom::{
    bytes::complete::tag,
    character::complete::{digit1, space0},
    combinator::map_res,
    IResult,
};

use super::{check_len, read4, write4, Error};

/// Length of every TMCL request and reply, bytes.
pub const TMCL_LEN: usize = 8;

/// TMCL parameter numbers the base path uses (docs/youbot.md §1.7 table).
pub mod param {
    /// Axis parameter 15: "init BLDC"; reads whether commutation is done.
    pub const INITIALIZE_JOINT: u8 = 15;
    /// Axis parameter 29: SAP clears the I²t-exceeded flag (status bit 17).
    pub const CLEAR_I2T: u8 = 29;
    /// Global parameter 90 (SGP/GGP): MotorControllerTimeout, milliseconds; password-protected,
    /// stored in EEPROM, default unknown.
    pub const MOTOR_CONTROLLER_TIMEOUT: u8 = 90;
    /// Axis parameter 151: motor voltage (read-only; unit unverified).
    pub const MOTOR_VOLTAGE: u8 = 151;
    /// Axis parameter 152: driver temperature (read-only; unit unverified).
    pub const DRIVER_TEMPERATURE: u8 = 152;
    /// Axis parameter 156: error and status flags (same bits as the process-data flags).
    pub const STATUS_FLAGS: u8 = 156;
    /// Axis parameter 157: supply current (read-only; unit unverified).
    pub const SUPPLY_CURRENT: u8 = 157;
    /// Axis parameter 158: SAP clears the EtherCAT-timeout flag (status bit 16).
    pub const CLEAR_ETHERCAT_TIMEOUT: u8 = 158;
    /// Axis parameter 159: commutation mode (microblx writes 3 at start-up).
    pub const COMMUTATION_MODE: u8 = 159;
    /// Axis parameter 250: encoder steps per motor revolution (microblx writes 4000).
    pub const ENCODER_STEPS: u8 = 250;
    /// Axis parameter 253: motor poles (microblx writes 16).
    pub const MOTOR_POLES: u8 = 253;
}

mod field {
    pub const MODULE: usize = 0;
    pub const OPCODE: usize = 1;
    pub const TYPE: usize = 2;
    pub const BANK: usize = 3;
    pub const VALUE: usize = 4;

    pub const REPLY_ADDRESS: usize = 0;
    pub const REPLY_MODULE: usize = 1;
    pub const STATUS: usize = 2;
    pub const REPLY_OPCODE: usize = 3;
}

enum_with_unknown! {
    /// TMCL instruction numbers (docs/youbot.md §1.7).
    pub enum Opcode {
        /// 1: rotate right.
        Ror = 1,
        /// 2: rotate left.
        Rol = 2,
        /// 3: motor stop.
        Mst = 3,
        /// 4: move to position.
        Mvp = 4,
        /// 5: set axis parameter.
        Sap = 5,
        /// 6: get axis parameter.
        Gap = 6,
        /// 7: store axis parameter to EEPROM.
        Stap = 7,
        /// 8: restore axis parameter from EEPROM.
        Rsap = 8,
        /// 9: set global parameter.
        Sgp = 9,
        /// 10: get global parameter.
        Ggp = 10,
        /// 11: store global parameter to EEPROM.
        Stgp = 11,
        /// 12: restore global parameter from EEPROM.
        Rsgp = 12,
        /// 136: firmware version (reply is ASCII, see [`FirmwareVersion`]).
        FirmwareVersion = 136,
    }
}

enum_with_unknown! {
    /// TMCL reply status byte (docs/youbot.md §1.7, `ProtocolDefinitions.hpp`).
    pub enum TmclStatus {
        /// 100: success.
        Ok = 100,
        /// 2: invalid command.
        InvalidCommand = 2,
        /// 3: wrong type.
        WrongType = 3,
        /// 4: invalid value.
        InvalidValue = 4,
        /// 5: configuration EEPROM locked.
        EepromLocked = 5,
        /// 6: command not available.
        CommandNotAvailable = 6,
        /// 8: parameter write-protected.
        WriteProtected = 8,
    }
}

fn byte(buffer: &[u8], at: usize) -> u8 {
    buffer.get(at).copied().unwrap_or(0)
}

fn set_byte(buffer: &mut [u8], at: usize, v: u8) {
    if let Some(b) = buffer.get_mut(at) {
        *b = v;
    }
}

/// A zero-copy view of a TMCL request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TmclRequest<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> TmclRequest<T> {
    /// Wraps a buffer without checking its length (for emit targets the caller sized).
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps a buffer after checking it holds [`TMCL_LEN`] bytes.
    pub fn new_checked(buffer: T) -> Result<Self, Error> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer holds [`TMCL_LEN`] bytes.
    pub fn check_len(&self) -> Result<(), Error> {
        check_len(self.buffer.as_ref(), TMCL_LEN)
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// Module address (0 = drive, 1 = gripper).
    pub fn module(&self) -> u8 {
        byte(self.buffer.as_ref(), field::MODULE)
    }

    /// Instruction.
    pub fn opcode(&self) -> Opcode {
        Opcode::from(byte(self.buffer.as_ref(), field::OPCODE))
    }

    /// Type byte: the parameter number for SAP/GAP/SGP/GGP.
    pub fn type_number(&self) -> u8 {
        byte(self.buffer.as_ref(), field::TYPE)
    }

    /// Motor or bank number (always 0 on the base).
    pub fn bank(&self) -> u8 {
        byte(self.buffer.as_ref(), field::BANK)
    }

    /// Value, big-endian on the wire.
    pub fn value(&self) -> i32 {
        i32::from_be_bytes(read4(self.buffer.as_ref(), field::VALUE))
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> TmclRequest<T> {
    /// Sets the module address.
    pub fn set_module(&mut self, v: u8) {
        set_byte(self.buffer.as_mut(), field::MODULE, v);
    }
    /// Sets the instruction.
    pub fn set_opcode(&mut self, v: Opcode) {
        set_byte(self.buffer.as_mut(), field::OPCODE, v.into());
    }
    /// Sets the type byte.
    pub fn set_type_number(&mut self, v: u8) {
        set_byte(self.buffer.as_mut(), field::TYPE, v);
    }
    /// Sets the motor/bank byte.
    pub fn set_bank(&mut self, v: u8) {
        set_byte(self.buffer.as_mut(), field::BANK, v);
    }
    /// Sets the value (written big-endian).
    pub fn set_value(&mut self, v: i32) {
        write4(self.buffer.as_mut(), field::VALUE, v.to_be_bytes());
    }
}

/// A TMCL request, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TmclRequestRepr {
    /// Module address: 0 = drive, 1 = gripper.
    pub module: u8,
    /// Instruction.
    pub opcode: Opcode,
    /// Type byte (parameter number).
    pub type_number: u8,
    /// Motor/bank (0 on the base).
    pub bank: u8,
    /// Value.
    pub value: i32,
}

impl TmclRequestRepr {
    /// A drive-module (module 0, bank 0) request.
    pub const fn drive(opcode: Opcode, type_number: u8, value: i32) -> Self {
        Self {
            module: 0,
            opcode,
            type_number,
            bank: 0,
            value,
        }
    }

    /// Reads a request from a view.
    pub fn parse<T: AsRef<[u8]>>(packet: &TmclRequest<T>) -> Result<Self, Error> {
        packet.check_len()?;
        Ok(Self {
            module: packet.module(),
            opcode: packet.opcode(),
            type_number: packet.type_number(),
            bank: packet.bank(),
            value: packet.value(),
        })
    }

    /// Parses the first 8 bytes of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        Self::parse(&TmclRequest::new_checked(bytes)?)
    }

    /// Bytes [`emit`](Self::emit) writes.
    pub const fn buffer_len(&self) -> usize {
        TMCL_LEN
    }

    /// Writes the request into a view of at least [`TMCL_LEN`] bytes.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut TmclRequest<T>) {
        packet.set_module(self.module);
        packet.set_opcode(self.opcode);
        packet.set_type_number(self.type_number);
        packet.set_bank(self.bank);
        packet.set_value(self.value);
    }

    /// The request as its 8 wire bytes.
    pub fn to_bytes(&self) -> [u8; TMCL_LEN] {
        let mut out = [0u8; TMCL_LEN];
        self.emit(&mut TmclRequest::new_unchecked(&mut out[..]));
        out
    }
}

/// A zero-copy view of a TMCL reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TmclReply<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> TmclReply<T> {
    /// Wraps a buffer without checking its length (for emit targets the caller sized).
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps a buffer after checking it holds [`TMCL_LEN`] bytes.
    pub fn new_checked(buffer: T) -> Result<Self, Error> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer holds [`TMCL_LEN`] bytes.
    pub fn check_len(&self) -> Result<(), Error> {
        check_len(self.buffer.as_ref(), TMCL_LEN)
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// Reply (host) address.
    pub fn reply_address(&self) -> u8 {
        byte(self.buffer.as_ref(), field::REPLY_ADDRESS)
    }

    /// Module address.
    pub fn module(&self) -> u8 {
        byte(self.buffer.as_ref(), field::REPLY_MODULE)
    }

    /// Status.
    pub fn status(&self) -> TmclStatus {
        TmclStatus::from(byte(self.buffer.as_ref(), field::STATUS))
    }

    /// Instruction the reply answers.
    pub fn opcode(&self) -> Opcode {
        Opcode::from(byte(self.buffer.as_ref(), field::REPLY_OPCODE))
    }

    /// Value, big-endian on the wire.
    pub fn value(&self) -> i32 {
        i32::from_be_bytes(read4(self.buffer.as_ref(), field::VALUE))
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> TmclReply<T> {
    /// Sets the reply address.
    pub fn set_reply_address(&mut self, v: u8) {
        set_byte(self.buffer.as_mut(), field::REPLY_ADDRESS, v);
    }
    /// Sets the module address.
    pub fn set_module(&mut self, v: u8) {
        set_byte(self.buffer.as_mut(), field::REPLY_MODULE, v);
    }
    /// Sets the status.
    pub fn set_status(&mut self, v: TmclStatus) {
        set_byte(self.buffer.as_mut(), field::STATUS, v.into());
    }
    /// Sets the instruction.
    pub fn set_opcode(&mut self, v: Opcode) {
        set_byte(self.buffer.as_mut(), field::REPLY_OPCODE, v.into());
    }
    /// Sets the value (written big-endian).
    pub fn set_value(&mut self, v: i32) {
        write4(self.buffer.as_mut(), field::VALUE, v.to_be_bytes());
    }
}

/// A TMCL reply, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TmclReplyRepr {
    /// Reply (host) address.
    pub reply_address: u8,
    /// Module address.
    pub module: u8,
    /// Status.
    pub status: TmclStatus,
    /// Instruction answered.
    pub opcode: Opcode,
    /// Value.
    pub value: i32,
}

impl TmclReplyRepr {
    /// Reads a reply from a view.
    pub fn parse<T: AsRef<[u8]>>(packet: &TmclReply<T>) -> Result<Self, Error> {
        packet.check_len()?;
        Ok(Self {
            reply_address: packet.reply_address(),
            module: packet.module(),
            status: packet.status(),
            opcode: packet.opcode(),
            value: packet.value(),
        })
    }

    /// Parses the first 8 bytes of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        Self::parse(&TmclReply::new_checked(bytes)?)
    }

    /// Bytes [`emit`](Self::emit) writes.
    pub const fn buffer_len(&self) -> usize {
        TMCL_LEN
    }

    /// Writes the reply into a view of at least [`TMCL_LEN`] bytes.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut TmclReply<T>) {
        packet.set_reply_address(self.reply_address);
        packet.set_module(self.module);
        packet.set_status(self.status);
        packet.set_opcode(self.opcode);
        packet.set_value(self.value);
    }

    /// The reply as its 8 wire bytes.
    pub fn to_bytes(&self) -> [u8; TMCL_LEN] {
        let mut out = [0u8; TMCL_LEN];
        self.emit(&mut TmclReply::new_unchecked(&mut out[..]));
        out
    }
}

/// A controller's answer to TMCL 136: ASCII `<type>V<version>`, e.g. `1632V200` (docs/youbot.md
/// §1.1); bytes after the version (padding) are ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareVersion {
    /// Controller type: 1632 (TMCM-1632) or 174 (TMCM-174) on youBot bases.
    pub controller_type: u16,
    /// Firmware version: 148 (1.48) or 200 (2.00) accepted by youbot_driver.
    pub version: u16,
}

fn number(i: &[u8]) -> IResult<&[u8], u16> {
    map_res(digit1, |d: &[u8]| {
        core::str::from_utf8(d)
            .map_err(|_| ())
            .and_then(|s| s.parse::<u16>().map_err(|_| ()))
    })(i)
}

fn do_parse_version(i: &[u8]) -> IResult<&[u8], FirmwareVersion> {
    let (i, _) = space0(i)?;
    let (i, controller_type) = number(i)?;
    let (i, _) = tag(b"V".as_slice())(i)?;
    let (i, version) = number(i)?;
    Ok((
        i,
        FirmwareVersion {
            controller_type,
            version,
        },
    ))
}

impl FirmwareVersion {
    /// Reads the version string from the 8 reply bytes (or any slice).
    pub fn parse(bytes: &[u8]) -> Result<Self, Error> {
        do_parse_version(bytes)
            .map(|(_, v)| v)
            .map_err(|_| Error::BadFirmwareString)
    }

    /// The 8 reply bytes for this version, ASCII, padded with NULs (the simulator's answer);
    /// digits that do not fit are cut off.
    pub fn to_bytes(&self) -> [u8; TMCL_LEN] {
        let mut w = AsciiWriter {
            out: [0u8; TMCL_LEN],
            len: 0,
        };
        // Writing into AsciiWriter never fails: it truncates instead.
        let _ = core::fmt::write(
            &mut w,
            format_args!("{}V{}", self.controller_type, self.version),
        );
        w.out
    }
}

/// A fixed 8-byte sink for formatting, truncating on overflow.
struct AsciiWriter {
    out: [u8; TMCL_LEN],
    len: usize,
}

impl core::fmt::Write for AsciiWriter {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for b in s.bytes() {
            if let Some(slot) = self.out.get_mut(self.len) {
                *slot = b;
                self.len += 1;
            }
        }
        Ok(())
    }
}
