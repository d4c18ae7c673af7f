//! An MCAP file's record structure checked before the reader sees it: truncated records, chunks
//! and attachments that do not fit, each named by its offset.

use super::*;

/// The MCAP attachment and chunk opcodes.
pub(super) const OP_ATTACHMENT: u8 = 0x09;
pub(super) const OP_CHUNK: u8 = 0x06;

/// An opcode and a record length: what every record starts with.
pub(super) const RECORD_HEAD: usize = 9;

/// mcap 0.26 reads an uncompressed chunk's records without checking that each fits in the
/// chunk (`compressed_remaining -= 9 + len` overflows: a panic with overflow checks, records
/// read past the chunk without them; found by fuzz/fuzz_targets/mcap_log.rs). This walks the
/// top-level records and the records of every uncompressed chunk, refusing a record that runs
/// past its chunk and an attachment too short for its header (see [`check_attachments`]).
/// Records past the file's end are left to the message reader, which calls the file truncated.
/// Returns whether the file has a compressed chunk, whose records this walk cannot see.
pub(super) fn check_structure(bytes: &[u8]) -> Result<bool, String> {
    let mut compressed = false;
    let u32_at = |b: &[u8], at: usize| -> Option<usize> {
        Some(u32::from_le_bytes(b.get(at..at.checked_add(4)?)?.try_into().ok()?) as usize)
    };
    let u64_at = |b: &[u8], at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(
            b.get(at..at.checked_add(8)?)?.try_into().ok()?,
        ))
    };
    // A record's opcode, the start of its body and its declared end, which may lie past `b`
    // (a file cut short); None where not even the opcode and length are there.
    let head = |b: &[u8], at: usize| -> Option<(u8, usize, usize)> {
        let op = *b.get(at)?;
        let len = usize::try_from(u64_at(b, at + 1)?).unwrap_or(usize::MAX);
        let start = at + RECORD_HEAD;
        Some((op, start, start.saturating_add(len)))
    };
    let mut at = MCAP_MAGIC.len();
    while let Some((op, start, end)) = head(bytes, at) {
        // mcap streams a chunk's records before the whole chunk is read, so a chunk cut short
        // is checked as far as it goes.
        let body = &bytes[start..end.min(bytes.len())];
        let whole = end <= bytes.len();
        if op == OP_ATTACHMENT && whole && !attachment_fits(body) {
            return Err(format!(
                "the attachment record at byte {at} ({} bytes) is shorter than its header and CRC",
                body.len()
            ));
        }
        if op == OP_CHUNK {
            // Start and end times, uncompressed size and CRC, then the compression's name.
            let name = 8 + 8 + 8 + 4;
            let Some(name_len) = u32_at(body, name) else {
                break;
            };
            let records_at = name + 4 + name_len;
            let Some(records_len) = u64_at(body, records_at) else {
                break;
            };
            let first = records_at + 8;
            let declared = usize::try_from(records_len).unwrap_or(usize::MAX);
            if declared > (end - start).saturating_sub(first) {
                return Err(format!(
                    "the chunk at byte {at} declares {records_len} bytes of records, more than \
                     the chunk holds"
                ));
            }
            compressed |= name_len != 0;
            if name_len == 0 {
                let inner = &body[first.min(body.len())..(first + declared).min(body.len())];
                let mut i = 0;
                while i < declared {
                    if declared - i < RECORD_HEAD {
                        return Err(format!(
                            "the uncompressed chunk at byte {at} ends inside a record's opcode \
                             and length"
                        ));
                    }
                    let Some((op, s, e)) = head(inner, i) else {
                        break;
                    };
                    if e > declared {
                        return Err(format!(
                            "a record at byte {i} of the uncompressed chunk at byte {at} runs \
                             past the chunk's {records_len} bytes of records"
                        ));
                    }
                    if e > inner.len() {
                        break;
                    }
                    if op == OP_ATTACHMENT && !attachment_fits(&inner[s..e]) {
                        return Err(format!(
                            "an attachment record in the chunk at byte {at} is shorter than its \
                             header and CRC"
                        ));
                    }
                    i = e;
                }
            }
        }
        if !whole {
            break;
        }
        at = end;
    }
    Ok(compressed)
}

/// mcap 0.26's `parse_record` slices an attachment's body before checking its length, so an
/// attachment shorter than its own header and CRC panics inside the crate (found by
/// fuzz/fuzz_targets/mcap_log.rs; mcap's message reader parses every record, in chunks too).
/// This pass reads the records as the message reader will (chunks decompressed), and refuses
/// such an attachment first. It checks no CRC: mcap checks a chunk's only after emitting its
/// records, so the checks would not come sooner, and the message reader checks them all
/// (35 ms instead of 43 ms on a 7.9 MB `run.mcap` of 60 s, whose whole parse takes 112 ms).
/// Errors other than that one are left to the message reader, which names the message they
/// follow.
pub(super) fn check_attachments(bytes: &[u8]) -> Result<(), String> {
    let opts =
        mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(opts);
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event {
            Err(_) => return Ok(()),
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { opcode, data }) => {
                if opcode == OP_ATTACHMENT && !attachment_fits(data) {
                    return Err(format!(
                        "an attachment record of {} bytes is shorter than its header and CRC",
                        data.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Whether an attachment's body holds its header (two times, name, media type, data length)
/// and its 4-byte CRC: what mcap slices before its own checks (a data length beyond the body is
/// an error there).
pub(super) fn attachment_fits(body: &[u8]) -> bool {
    let u32_at = |at: usize| -> Option<usize> {
        let b = body.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes(b.try_into().ok()?) as usize)
    };
    let u64_at = |at: usize| -> Option<u64> {
        let b = body.get(at..at.checked_add(8)?)?;
        Some(u64::from_le_bytes(b.try_into().ok()?))
    };
    let fits = || -> Option<bool> {
        let name = 16usize;
        let media = name.checked_add(4)?.checked_add(u32_at(name)?)?;
        let len_at = media.checked_add(4)?.checked_add(u32_at(media)?)?;
        u64_at(len_at)?;
        Some(len_at.checked_add(8)?.checked_add(4)? <= body.len())
    };
    fits().unwrap_or(false)
}
