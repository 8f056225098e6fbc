//! CRC-16/CCITT-FALSE (a.k.a. CRC-16/IBM-3740): width 16, polynomial 0x1021, initial
//! value 0xFFFF, no input or output reflection, no final XOR; check value over
//! `b"123456789"` is 0x29B1.
//!
//! The BASELINE of `benches/codec.rs`: the hand-written implementation hapbrake-hw had
//! before it used the `crc` crate (issue 14), kept here only to be measured against it.
//! Table-driven, slicing-by-4 (four 256 × u16 tables built at compile time, 2 KiB):
//! four bytes per step with four independent lookups, then byte-wise for the tail.
#![allow(dead_code)]

/// The 256-entry lookup table, one entry per value of the high byte.
const TABLE: [u16; 256] = build_table();
/// `TABLES[k][i]`: the CRC register contribution of byte `i` followed by `k` zero bytes.
const TABLES: [[u16; 256]; 4] = build_slices();

// Evaluated at compile time: an out-of-range index would be a compile error, not a panic.
#[allow(clippy::indexing_slicing)]
const fn build_slices() -> [[u16; 256]; 4] {
    let mut t = [[0u16; 256]; 4];
    t[0] = build_table();
    let mut k = 1;
    while k < 4 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev << 8) ^ t[0][(prev >> 8) as usize];
            i += 1;
        }
        k += 1;
    }
    t
}

#[inline(always)]
fn lookup(table: usize, idx: u8) -> u16 {
    // `table` < 4 and `idx` < 256 at every call site; `get` keeps the contract visible
    // and compiles to a plain load.
    match TABLES.get(table) {
        Some(t) => t.get(usize::from(idx)).copied().unwrap_or(0),
        None => 0,
    }
}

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
    let mut chunks = bytes.chunks_exact(4);
    for c in &mut chunks {
        if let &[b0, b1, b2, b3] = c {
            crc = lookup(3, (crc >> 8) as u8 ^ b0)
                ^ lookup(2, crc as u8 ^ b1)
                ^ lookup(1, b2)
                ^ lookup(0, b3);
        }
    }
    for &b in chunks.remainder() {
        crc = (crc << 8) ^ lookup(0, (crc >> 8) as u8 ^ b);
    }
    crc
}

/// Byte-at-a-time reference implementation (for tests).
pub fn crc16_bytewise(bytes: &[u8]) -> u16 {
    let mut crc = CRC16_INIT;
    for &b in bytes {
        let idx = usize::from((crc >> 8) as u8 ^ b);
        crc = (crc << 8) ^ TABLE.get(idx).copied().unwrap_or(0);
    }
    crc
}

/// CRC-16/CCITT-FALSE of `bytes`.
#[inline]
pub fn crc16(bytes: &[u8]) -> u16 {
    crc16_update(CRC16_INIT, bytes)
}
