//! Checks a record's length-prefixed fields against the record before `mcap` parses it.
//!
//! The `mcap` crate reads a string, a byte field or a map by allocating the length its prefix
//! claims, so a damaged record whose string claims 2 GB inside a 100-byte record asks for
//! 2 GB (found by tests/tests/fuzz.rs). Every field's length is checked against what is left of
//! the record here first, by the record layouts of the MCAP specification
//! (mcap.dev/spec, "Records"): a record that does not fit is damage, read as the recording's
//! end.

/// One field of a record layout.
#[derive(Clone, Copy)]
enum Field {
    /// A fixed number of bytes.
    Fixed(usize),
    /// A `uint32` length and that many bytes (a string, or `Bytes` with a 32-bit length).
    Len32,
    /// A `uint64` length and that many bytes.
    Len64,
    /// A `uint32` byte length and a map of string keys to string values in it.
    StringMap,
    /// A `uint32` byte length and that many bytes of fixed-size entries.
    Array32,
    /// Everything left (a message's data).
    Rest,
}

use Field::*;

/// The layout of the records that hold length-prefixed fields, by opcode; `None` for the
/// fixed-size ones and unknown opcodes (which `mcap` skips).
fn layout(opcode: u8) -> Option<&'static [Field]> {
    Some(match opcode {
        0x01 => &[Len32, Len32],                      // Header: profile, library
        0x03 => &[Fixed(2), Len32, Len32, Len32],     // Schema
        0x04 => &[Fixed(4), Len32, Len32, StringMap], // Channel
        0x05 => &[Fixed(22), Rest],                   // Message
        0x06 => &[Fixed(28), Len32, Len64],           // Chunk
        0x07 => &[Fixed(2), Array32],                 // Message index
        0x08 => &[Fixed(32), Array32, Fixed(8), Len32, Fixed(16)], // Chunk index
        0x09 => &[Fixed(16), Len32, Len32, Len64, Fixed(4)], // Attachment
        0x0A => &[Fixed(40), Len32, Len32],           // Attachment index
        0x0B => &[Fixed(42), Array32],                // Statistics
        0x0C => &[Len32, StringMap],                  // Metadata
        0x0D => &[Fixed(16), Len32],                  // Metadata index
        _ => return None,
    })
}

fn take<'a>(data: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
    if data.len() < n {
        return None;
    }
    let (head, rest) = data.split_at(n);
    *data = rest;
    Some(head)
}

fn len32(data: &mut &[u8]) -> Option<usize> {
    take(data, 4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
}

/// Whether the summary section of the MCAP file `file` (between the footer's `summary_start`
/// and the footer) is whole: every record's length within the section and every record's
/// fields within the record. `mcap::Summary::read` trusts them all, so a damaged summary asked
/// for what its lengths claimed (tests/tests/fuzz.rs, the latency reader's surface). A file
/// with no summary passes (the reader finds none).
pub fn summary_fits(file: &[u8]) -> bool {
    const MAGIC: usize = 8;
    const FOOTER: usize = 1 + 8 + 20;
    let Some(footer_at) = file.len().checked_sub(MAGIC + FOOTER) else {
        return true; // too short for a footer: the reader finds no summary
    };
    let footer = &file[footer_at..footer_at + FOOTER];
    if footer[0] != 0x02 {
        return true;
    }
    let start = u64::from_le_bytes(footer[9..17].try_into().expect("8 bytes"));
    if start == 0 {
        return true;
    }
    let Ok(mut at) = usize::try_from(start) else {
        return false;
    };
    if at > footer_at {
        return false;
    }
    while at < footer_at {
        let Some(head) = file.get(at..at + 9) else {
            return false;
        };
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .filter(|&e| e <= footer_at)
        else {
            return false;
        };
        if !fits(head[0], &file[at + 9..end]) {
            return false;
        }
        at = end;
    }
    true
}

/// Whether the `length` bytes at `offset` of `file` are one whole record of `opcode` whose
/// fields fit (what a summary's index points at: `mcap` reads it trusting its lengths).
pub fn record_at(file: &[u8], offset: u64, length: u64, opcode: u8) -> bool {
    let Some(record) = usize::try_from(offset)
        .ok()
        .zip(usize::try_from(length).ok())
        .and_then(|(at, len)| file.get(at..at.checked_add(len)?))
    else {
        return false;
    };
    let Some(head) = record.get(..9) else {
        return false;
    };
    let body_len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
    head[0] == opcode && body_len == length.saturating_sub(9) && fits(opcode, &record[9..])
}

/// Whether every length-prefixed field of the record `(opcode, data)` fits in it.
pub fn fits(opcode: u8, mut data: &[u8]) -> bool {
    let Some(fields) = layout(opcode) else {
        return true;
    };
    for f in fields {
        let ok = match *f {
            Fixed(n) => take(&mut data, n).is_some(),
            Len32 | Array32 => len32(&mut data).and_then(|n| take(&mut data, n)).is_some(),
            Len64 => take(&mut data, 8)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
                .and_then(|n| usize::try_from(n).ok())
                .and_then(|n| take(&mut data, n))
                .is_some(),
            StringMap => match len32(&mut data).and_then(|n| take(&mut data, n)) {
                Some(mut map) => {
                    let mut ok = true;
                    while ok && !map.is_empty() {
                        ok = len32(&mut map).and_then(|n| take(&mut map, n)).is_some()
                            && len32(&mut map).and_then(|n| take(&mut map, n)).is_some();
                    }
                    ok
                }
                None => false,
            },
            Rest => true,
        };
        if !ok {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut b = (s.len() as u32).to_le_bytes().to_vec();
        b.extend(s.as_bytes());
        b
    }

    #[test]
    fn a_metadata_record_fits_and_a_string_claiming_more_than_the_record_does_not() {
        let mut map = string("config");
        map.extend(string("drones = 16"));
        let mut rec = string("genswarms");
        rec.extend((map.len() as u32).to_le_bytes());
        rec.extend(&map);
        assert!(fits(0x0C, &rec));
        // The value's length now claims 2 GB.
        let at = rec.len() - "drones = 16".len() - 4;
        rec[at..at + 4].copy_from_slice(&0x8000_0000u32.to_le_bytes());
        assert!(!fits(0x0C, &rec));
        assert!(!fits(0x0C, &rec[..3]));
        assert!(fits(0x0F, &[]), "fixed-size records are not checked here");
    }
}
