//! SII (EEPROM) images of the emulated youBot base devices (ETG.1000.6 §5.4, ETG.2010).
//!
//! The SII is word-addressed, little-endian. Words 0x00–0x3F are fixed fields; categories start at
//! word 0x40, each a type word, a length word (in words) and that many words of data, closed by
//! type 0xFFFF. ESC configuration words 0–6 are covered by a CRC-8 (poly 0x07, init 0xFF, no
//! reflection, the same algorithm ethercrab's `eeprom` module declares) stored in word 7.
//!
//! ```text
//! word  0x00 PDI control      0x04 station alias    0x07 checksum (CRC-8 in the low byte)
//!       0x08 vendor ID (u32)  0x0A product code     0x0C revision       0x0E serial number
//!       0x18 rx mailbox offset, 0x19 rx size, 0x1A tx offset, 0x1B tx size, 0x1C protocols
//!       0x3E EEPROM size (kbit − 1)   0x3F version   0x40.. categories
//! ```
//!
//! What is ours and unverified (docs/ethercat-emulation.md): the vendor ID 0x0286 (Trinamic's
//! CoE identity in its manuals, not read from a TMCM-1632 SII), the product codes (the model
//! numbers 1632 and 845 as integers), revisions and serials, the mailbox offsets and sizes
//! (0x1000/0x1080, 128 bytes each), the process-data SM addresses (0x1100, 0x1180), the 32-byte
//! TxPDO (youbot_driver's `SlaveMessageInput` cast), the PDO object indices, and that the
//! TMCM declares no mailbox protocol (it speaks raw TMCL in SM0/SM1, docs/youbot.md §1.7; declaring
//! CoE would make a master read PDO assignments over SDOs, which a TMCM does not answer).

use crc::{Algorithm, Crc};
use rota_firmware::drivers::base::Wheel;

/// Trinamic's vendor ID as its CoE manuals state it (unverified for the TMCM-1632 SII).
pub const VENDOR_TRINAMIC: u32 = 0x0000_0286;
/// Our product code for the TMCM-1632 (assumption: the model number).
pub const PRODUCT_TMCM_1632: u32 = 1632;
/// Our product code for the KR-845 power board (assumption: the model number).
pub const PRODUCT_KR_845: u32 = 845;
/// SII device name of a wheel controller (youbot_driver matches on it).
pub const NAME_TMCM_1632: &str = "TMCM-1632";
/// SII device name of the power board (microblx's bus order starts with it).
pub const NAME_KR_845: &str = "KR-845";

/// Word address where categories start.
pub const FIRST_CATEGORY_WORD: usize = 0x40;

/// The SII CRC-8 (ETG.1000.6 §5.4: poly x⁸+x²+x+1, init 0xFF, no reflection), the parameters
/// ethercrab's `eeprom` module uses. (ethercrab's declaration says `check: 0x80`; the `crc` crate
/// does not use that field, and the real check value of these parameters is 0xFB.)
pub const SII_CRC_ALGORITHM: Algorithm<u8> = Algorithm {
    width: 8,
    poly: 0x07,
    init: 0xFF,
    refin: false,
    refout: false,
    xorout: 0x00,
    check: 0xFB,
    residue: 0x00,
};

/// The SII CRC-8.
pub const SII_CRC: Crc<u8> = Crc::<u8>::new(&SII_CRC_ALGORITHM);

/// Category type codes (ETG.1000.6 Table 19).
pub mod category {
    /// Strings.
    pub const STRINGS: u16 = 10;
    /// General.
    pub const GENERAL: u16 = 30;
    /// FMMU usage.
    pub const FMMU: u16 = 40;
    /// SyncManagers.
    pub const SYNC_MANAGER: u16 = 41;
    /// TxPDOs (device → master, inputs).
    pub const TXPDO: u16 = 50;
    /// RxPDOs (master → device, outputs).
    pub const RXPDO: u16 = 51;
    /// End marker.
    pub const END: u16 = 0xFFFF;
}

/// What a SyncManager is for (the SII SyncManager category's type byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmUsage {
    /// 1: master → device mailbox.
    MailboxWrite,
    /// 2: device → master mailbox.
    MailboxRead,
    /// 3: process-data outputs (master → device).
    Outputs,
    /// 4: process-data inputs (device → master).
    Inputs,
}

impl SmUsage {
    /// The SII type byte.
    pub fn code(self) -> u8 {
        match self {
            SmUsage::MailboxWrite => 1,
            SmUsage::MailboxRead => 2,
            SmUsage::Outputs => 3,
            SmUsage::Inputs => 4,
        }
    }

    /// The SM control byte a master copies into register 0x0804: mode (bits 0–1: 0 buffered,
    /// 2 mailbox), direction (bits 2–3: 0 master reads, 1 master writes), PDI interrupt (bit 5),
    /// watchdog (bit 6, outputs only).
    pub fn control(self) -> u8 {
        match self {
            SmUsage::MailboxWrite => 0x26,
            SmUsage::MailboxRead => 0x22,
            SmUsage::Outputs => 0x64,
            SmUsage::Inputs => 0x20,
        }
    }

    /// Whether this SM is a mailbox.
    pub fn is_mailbox(self) -> bool {
        matches!(self, SmUsage::MailboxWrite | SmUsage::MailboxRead)
    }

    /// Whether the master writes through this SM.
    pub fn master_writes(self) -> bool {
        matches!(self, SmUsage::MailboxWrite | SmUsage::Outputs)
    }
}

/// One SyncManager as the SII declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SmSpec {
    /// Physical start address in the ESC, byte address.
    pub start: u16,
    /// Length, bytes.
    pub len: u16,
    /// Usage.
    pub usage: SmUsage,
}

/// One PDO entry (ETG.2010 Table 15).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoEntrySpec {
    /// Object index.
    pub index: u16,
    /// Object sub-index.
    pub sub_index: u8,
    /// CoE data type code (0x0004 INTEGER32, 0x0005 UNSIGNED8, 0x0007 UNSIGNED32).
    pub data_type: u8,
    /// Length, bits.
    pub bits: u8,
}

/// One PDO with its entries (ETG.2010 Table 14).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PdoSpec {
    /// PDO index (0x16xx RxPDO, 0x1Axx TxPDO).
    pub index: u16,
    /// The SyncManager it is assigned to.
    pub sm: u8,
    /// Entries, in process-image order.
    pub entries: Vec<PdoEntrySpec>,
}

impl PdoSpec {
    /// Total length, bits.
    pub fn bits(&self) -> u32 {
        self.entries.iter().map(|e| u32::from(e.bits)).sum()
    }
}

/// Everything that goes into one device's SII image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceSpec {
    /// Device name (General category's order and name string).
    pub name: &'static str,
    /// Vendor ID.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
    /// SyncManagers, in SM index order (SM0 first).
    pub sync_managers: Vec<SmSpec>,
    /// FMMU usage bytes (1 outputs, 2 inputs, 3 SM status), in FMMU order.
    pub fmmus: Vec<u8>,
    /// TxPDOs (inputs).
    pub tx_pdos: Vec<PdoSpec>,
    /// RxPDOs (outputs).
    pub rx_pdos: Vec<PdoSpec>,
    /// Mailbox protocol word (0x01 AoE, 0x02 EoE, 0x04 CoE, 0x08 FoE, 0x10 SoE, 0x20 VoE).
    pub mailbox_protocols: u16,
}

impl DeviceSpec {
    /// The TMCM-1632 controller of `wheel` (its serial number counts up in [`Wheel::ALL`]'s
    /// order): mailbox SM0/SM1 of 128 bytes at 0x1000/0x1080, SM2 5 output bytes at 0x1100, SM3
    /// 32 input bytes at 0x1180, no mailbox protocol declared.
    pub fn tmcm_1632(wheel: Wheel) -> Self {
        const I32: u8 = 0x04;
        const U8: u8 = 0x05;
        const U32: u8 = 0x07;
        let e = |index, sub_index, data_type, bits| PdoEntrySpec {
            index,
            sub_index,
            data_type,
            bits,
        };
        Self {
            name: NAME_TMCM_1632,
            vendor_id: VENDOR_TRINAMIC,
            product_code: PRODUCT_TMCM_1632,
            revision: 0x0000_0200,
            serial: 0x1632_0001 + u32::from(u8::from(wheel)),
            sync_managers: vec![
                SmSpec {
                    start: 0x1000,
                    len: 128,
                    usage: SmUsage::MailboxWrite,
                },
                SmSpec {
                    start: 0x1080,
                    len: 128,
                    usage: SmUsage::MailboxRead,
                },
                SmSpec {
                    start: 0x1100,
                    len: 5,
                    usage: SmUsage::Outputs,
                },
                SmSpec {
                    start: 0x1180,
                    len: 32,
                    usage: SmUsage::Inputs,
                },
            ],
            fmmus: vec![1, 2, 3],
            tx_pdos: vec![PdoSpec {
                index: 0x1A00,
                sm: 3,
                entries: vec![
                    e(0x6000, 1, I32, 32), // actual position, ticks
                    e(0x6000, 2, I32, 32), // actual current, mA
                    e(0x6000, 3, I32, 32), // actual velocity, motor rpm
                    e(0x6000, 4, U32, 32), // error/status flags
                    e(0x6000, 5, I32, 32), // target position, ticks
                    e(0x6000, 6, I32, 32), // target current, mA
                    e(0x6000, 7, I32, 32), // target velocity, rpm
                    e(0x6000, 8, I32, 32), // ramp-generator velocity, rpm
                ],
            }],
            rx_pdos: vec![PdoSpec {
                index: 0x1600,
                sm: 2,
                entries: vec![
                    e(0x7000, 1, I32, 32), // setpoint
                    e(0x7000, 2, U8, 8),   // controller mode
                ],
            }],
            mailbox_protocols: 0,
        }
    }

    /// The KR-845 power board: identity and name only, no SyncManagers, no process data, no
    /// mailbox (nothing in docs/youbot.md says it has any).
    pub fn kr_845() -> Self {
        Self {
            name: NAME_KR_845,
            vendor_id: VENDOR_TRINAMIC,
            product_code: PRODUCT_KR_845,
            revision: 0x0000_0001,
            serial: 0x0845_0001,
            sync_managers: Vec::new(),
            fmmus: Vec::new(),
            tx_pdos: Vec::new(),
            rx_pdos: Vec::new(),
            mailbox_protocols: 0,
        }
    }

    /// The SM with `usage`, with its index.
    pub fn sm(&self, usage: SmUsage) -> Option<(usize, SmSpec)> {
        self.sync_managers
            .iter()
            .enumerate()
            .find(|(_, s)| s.usage == usage)
            .map(|(i, s)| (i, *s))
    }

    /// The SII image, little-endian bytes (a whole number of words, padded with 0xFF to the
    /// EEPROM size it declares).
    pub fn image(&self) -> Vec<u8> {
        let mut words = vec![0u16; FIRST_CATEGORY_WORD];
        // ESC configuration area (assumptions): PDI control 0x05 (SPI slave), nothing else.
        words[0x00] = 0x0005;
        let mb_rx = self.sm(SmUsage::MailboxWrite).map(|(_, s)| s);
        let mb_tx = self.sm(SmUsage::MailboxRead).map(|(_, s)| s);
        let put32 = |w: &mut [u16], at: usize, v: u32| {
            w[at] = v as u16;
            w[at + 1] = (v >> 16) as u16;
        };
        put32(&mut words, 0x08, self.vendor_id);
        put32(&mut words, 0x0A, self.product_code);
        put32(&mut words, 0x0C, self.revision);
        put32(&mut words, 0x0E, self.serial);
        if let (Some(rx), Some(tx)) = (mb_rx, mb_tx) {
            words[0x18] = rx.start;
            words[0x19] = rx.len;
            words[0x1A] = tx.start;
            words[0x1B] = tx.len;
        }
        words[0x1C] = self.mailbox_protocols;
        words[0x3F] = 1;

        push_category(&mut words, category::STRINGS, &strings(&[self.name]));
        push_category(&mut words, category::GENERAL, &general());
        if !self.fmmus.is_empty() {
            push_category(&mut words, category::FMMU, &self.fmmus);
        }
        if !self.sync_managers.is_empty() {
            let mut b = Vec::new();
            for s in &self.sync_managers {
                b.extend_from_slice(&s.start.to_le_bytes());
                b.extend_from_slice(&s.len.to_le_bytes());
                b.push(s.usage.control());
                b.push(0); // status (reserved in the SII)
                b.push(0x01); // enable
                b.push(s.usage.code());
            }
            push_category(&mut words, category::SYNC_MANAGER, &b);
        }
        for (code, pdos) in [
            (category::TXPDO, &self.tx_pdos),
            (category::RXPDO, &self.rx_pdos),
        ] {
            if !pdos.is_empty() {
                push_category(&mut words, code, &pdo_bytes(pdos));
            }
        }
        words.push(category::END);
        words.push(0xFFFF);

        // EEPROM size: the smallest standard part that holds the image, at least 2 kbit.
        let bytes = words.len() * 2;
        let mut kbit = 2usize;
        while kbit * 128 < bytes {
            kbit *= 2;
        }
        words[0x3E] = (kbit - 1) as u16;
        words.resize(kbit * 64, 0xFFFF);

        let mut out: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        out[14] = SII_CRC.checksum(&out[..14]);
        out[15] = 0;
        out
    }
}

/// Appends a category (type, length in words, data padded to a word).
fn push_category(words: &mut Vec<u16>, code: u16, data: &[u8]) {
    let len_words = data.len().div_ceil(2);
    words.push(code);
    words.push(len_words as u16);
    for pair in data.chunks(2) {
        let lo = pair[0];
        let hi = pair.get(1).copied().unwrap_or(0);
        words.push(u16::from_le_bytes([lo, hi]));
    }
}

/// Strings category: count, then length-prefixed strings (1-based indices).
fn strings(list: &[&str]) -> Vec<u8> {
    let mut b = vec![list.len() as u8];
    for s in list {
        let s = &s.as_bytes()[..s.len().min(255)];
        b.push(s.len() as u8);
        b.extend_from_slice(s);
    }
    b
}

/// General category (ETG.2010 Table 7), 32 bytes: group 0, image 0, order 1, name 1, no CoE,
/// FoE or EoE, no flags, 0 mA on E-bus, ports 0 and 1 MII (copper between the boards).
fn general() -> Vec<u8> {
    let mut b = vec![0u8; 32];
    b[2] = 1; // order string index: ethercrab's SubDevice::name()
    b[3] = 1; // name string index: SOEM's ec_slave.name, what youbot_driver matches
    b[14] = 0x11; // physical ports 0 and 1: MII
    b
}

/// TxPDO/RxPDO category bytes: per PDO an 8-byte header then 8 bytes per entry.
fn pdo_bytes(pdos: &[PdoSpec]) -> Vec<u8> {
    let mut b = Vec::new();
    for p in pdos {
        b.extend_from_slice(&p.index.to_le_bytes());
        b.push(p.entries.len() as u8);
        b.push(p.sm);
        b.push(0); // DC sync
        b.push(0); // name string index
        b.extend_from_slice(&0u16.to_le_bytes()); // flags
        for e in &p.entries {
            b.extend_from_slice(&e.index.to_le_bytes());
            b.push(e.sub_index);
            b.push(0); // name string index
            b.push(e.data_type);
            b.push(e.bits);
            b.extend_from_slice(&0u16.to_le_bytes()); // flags
        }
    }
    b
}

/// A category found in an image: its type and its data bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Category<'a> {
    /// Category type.
    pub code: u16,
    /// Data (length from the category's length word).
    pub data: &'a [u8],
}

/// Walks an image's categories from word 0x40 up to the end marker (or a length that runs off
/// the image, which ends the walk).
pub fn categories(image: &[u8]) -> Vec<Category<'_>> {
    let mut out = Vec::new();
    let mut at = FIRST_CATEGORY_WORD * 2;
    while let Some(h) = image.get(at..at + 4) {
        let code = u16::from_le_bytes([h[0], h[1]]);
        if code == category::END {
            break;
        }
        let len = usize::from(u16::from_le_bytes([h[2], h[3]])) * 2;
        let Some(data) = image.get(at + 4..at + 4 + len) else {
            break;
        };
        out.push(Category { code, data });
        at += 4 + len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn word(image: &[u8], w: usize) -> u16 {
        u16::from_le_bytes([image[2 * w], image[2 * w + 1]])
    }

    fn dword(image: &[u8], w: usize) -> u32 {
        u32::from(word(image, w)) | (u32::from(word(image, w + 1)) << 16)
    }

    #[test]
    fn crc_is_the_sii_algorithm() {
        // The check value of CRC-8 poly 0x07 init 0xFF unreflected over "123456789".
        assert_eq!(SII_CRC.checksum(b"123456789"), 0xFB);
        // A hand-computed case: one 0x00 byte. 0xFF shifted through poly 0x07 eight times.
        let mut c = 0xFFu8;
        for _ in 0..8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ 0x07
            } else {
                c << 1
            };
        }
        assert_eq!(SII_CRC.checksum(&[0x00]), c);
    }

    #[test]
    fn tmcm_image_fixed_words_and_checksum() {
        let img = DeviceSpec::tmcm_1632(Wheel::BackLeft).image();
        assert_eq!(img.len() % 2, 0);
        assert_eq!(word(&img, 7), u16::from(SII_CRC.checksum(&img[..14])));
        assert_ne!(word(&img, 7), 0);
        assert_eq!(dword(&img, 0x08), 0x0286);
        assert_eq!(dword(&img, 0x0A), 1632);
        assert_eq!(dword(&img, 0x0E), 0x1632_0003);
        assert_eq!(
            [
                word(&img, 0x18),
                word(&img, 0x19),
                word(&img, 0x1A),
                word(&img, 0x1B)
            ],
            [0x1000, 128, 0x1080, 128]
        );
        assert_eq!(word(&img, 0x1C) & 0x04, 0, "no CoE");
        // Declared size in kbit − 1 matches the image.
        assert_eq!((usize::from(word(&img, 0x3E)) + 1) * 128, img.len());
        assert_eq!(word(&img, 0x3F), 1);
    }

    #[test]
    fn a_changed_identity_changes_nothing_in_the_checksum_but_a_changed_pdi_word_does() {
        let a = DeviceSpec::tmcm_1632(Wheel::FrontLeft).image();
        let b = DeviceSpec::tmcm_1632(Wheel::FrontRight).image();
        assert_eq!(a[14], b[14], "serial is outside words 0–6");
        let mut c = a.clone();
        c[0] ^= 1;
        assert_ne!(SII_CRC.checksum(&c[..14]), a[14]);
    }

    #[test]
    fn tmcm_category_layout() {
        let img = DeviceSpec::tmcm_1632(Wheel::FrontLeft).image();
        let cats = categories(&img);
        let codes: Vec<u16> = cats.iter().map(|c| c.code).collect();
        assert_eq!(
            codes,
            vec![
                category::STRINGS,
                category::GENERAL,
                category::FMMU,
                category::SYNC_MANAGER,
                category::TXPDO,
                category::RXPDO
            ]
        );
        // Strings: one string, "TMCM-1632".
        assert_eq!(cats[0].data[0], 1);
        assert_eq!(usize::from(cats[0].data[1]), 9);
        assert_eq!(&cats[0].data[2..11], b"TMCM-1632");
        // General: order and name point at string 1, no CoE details.
        assert_eq!(cats[1].data.len(), 32);
        assert_eq!(
            (cats[1].data[2], cats[1].data[3], cats[1].data[5]),
            (1, 1, 0)
        );
        // SyncManagers: 4 × 8 bytes.
        let sm = cats[3].data;
        assert_eq!(sm.len(), 32);
        let entry = |i: usize| &sm[i * 8..i * 8 + 8];
        assert_eq!(entry(0), &[0x00, 0x10, 128, 0, 0x26, 0, 1, 1]);
        assert_eq!(entry(1), &[0x80, 0x10, 128, 0, 0x22, 0, 1, 2]);
        assert_eq!(entry(2), &[0x00, 0x11, 5, 0, 0x64, 0, 1, 3]);
        assert_eq!(entry(3), &[0x80, 0x11, 32, 0, 0x20, 0, 1, 4]);
        // TxPDO: one PDO on SM3 with 8 entries of 32 bits = 32 bytes.
        let tx = cats[4].data;
        assert_eq!(tx.len(), 8 + 8 * 8);
        assert_eq!(u16::from_le_bytes([tx[0], tx[1]]), 0x1A00);
        assert_eq!((tx[2], tx[3]), (8, 3));
        let tx_bits: u32 = (0..8).map(|i| u32::from(tx[8 + i * 8 + 5])).sum();
        assert_eq!(tx_bits, 256);
        // RxPDO: one PDO on SM2, 32 + 8 bits = 5 bytes.
        let rx = cats[5].data;
        assert_eq!(rx.len(), 8 + 2 * 8);
        assert_eq!((rx[2], rx[3]), (2, 2));
        assert_eq!(u32::from(rx[8 + 5]) + u32::from(rx[16 + 5]), 40);
        // The end marker follows the last category.
        let end = FIRST_CATEGORY_WORD * 2 + cats.iter().map(|c| 4 + c.data.len()).sum::<usize>();
        assert_eq!(word(&img, end / 2), category::END);
    }

    #[test]
    fn kr845_has_name_and_no_process_data() {
        let img = DeviceSpec::kr_845().image();
        let cats = categories(&img);
        assert_eq!(
            cats.iter().map(|c| c.code).collect::<Vec<_>>(),
            vec![category::STRINGS, category::GENERAL]
        );
        assert_eq!(&cats[0].data[2..8], b"KR-845");
        assert_eq!(word(&img, 0x19), 0, "no mailbox");
        assert_eq!(word(&img, 0x1B), 0, "no mailbox");
        assert_eq!(dword(&img, 0x0A), 845);
    }
}
