//! CRC-16/CCITT-FALSE (a.k.a. CRC-16/IBM-3740): width 16, polynomial 0x1021, initial
//! value 0xFFFF, no input or output reflection, no final XOR; check value over
//! `b"123456789"` is 0x29B1.
//!
//! Table-driven (256 × u16 table built at compile time). Panic contract: never panics.

/// The 256-entry lookup table, one entry per value of the high byte.
const TABLE: [u16; 256] = build_table();

// Evaluated at compile time: an out-of-range index would be a compile error, not a panic.
#[allow(clippy::indexing_slicing)]
const fn build_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Initial register value of CRC-16/CCITT-FALSE.
pub const CRC16_INIT: u16 = 0xFFFF;

/// Feed `bytes` into a running CRC-16/CCITT-FALSE register `crc`.
#[inline]
pub fn crc16_update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let idx = ((crc >> 8) as u8 ^ b) as usize;
        // `idx` is < 256 by construction; `get` keeps the no-panic contract visible.
        let t = TABLE.get(idx).copied().unwrap_or(0);
        crc = (crc << 8) ^ t;
    }
    crc
}

/// CRC-16/CCITT-FALSE of `bytes`.
#[inline]
pub fn crc16(bytes: &[u8]) -> u16 {
    crc16_update(CRC16_INIT, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
        assert_eq!(crc16(b""), 0xFFFF);
    }

    #[test]
    fn incremental_equals_one_shot() {
        let a = crc16_update(crc16(b"1234"), b"56789");
        assert_eq!(a, 0x29B1);
    }
}
