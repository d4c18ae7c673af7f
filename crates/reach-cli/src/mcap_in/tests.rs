use super::*;

/// `[log.topics]` takes a name, a list of names or a table of joint names; any other value
/// is refused naming the entry and what it should be.
#[test]
fn a_topic_target_is_a_name_a_list_or_a_joint_table() {
    let read = |t: &str| toml::from_str::<LogSection>(&format!("[topics]\n{t}\n"));
    let ok = read(
        "\"/a\" = \"bend_1\"\n\"/b\" = [\"bend_2\", \"\"]\n\"/c\" = { j1 = \"bend_3\", j2 = \"\" }",
    )
    .unwrap();
    assert!(matches!(&ok.topics["/a"], TopicTarget::One(n) if n == "bend_1"));
    assert!(matches!(&ok.topics["/b"], TopicTarget::Many(v) if v.len() == 2));
    assert!(
        matches!(&ok.topics["/c"], TopicTarget::Named(m) if m["j1"] == "bend_3" && m["j2"].is_empty())
    );
    for (t, want) in [
        (
            "\"/a\" = 3",
            "a list of names, or a table of joint names, got 3",
        ),
        (
            "\"/b\" = [\"bend_1\", 2]",
            "entry 1: expected a measurement name (a string), got 2",
        ),
        (
            "\"/c\" = { j1 = true }",
            "joint \"j1\": expected a measurement name (a string), got true",
        ),
    ] {
        let e = read(t).unwrap_err().to_string();
        assert!(e.contains(want), "{t}: no {want:?} in {e}");
    }
}

/// Regression (fuzz/fuzz_targets/mcap_log.rs, raw mode, crash-a148489): an uncompressed chunk
/// whose one record claims more bytes than the chunk holds overflowed mcap's count of the
/// chunk's remaining bytes (a panic with overflow checks). It must be an error naming the
/// file; the same chunk with the record's true length is not refused by this check.
#[test]
fn a_record_longer_than_its_uncompressed_chunk_is_an_error_not_a_panic() {
    let chunk = |claimed: u64| {
        let mut inner = vec![0x05u8]; // a message record
        inner.extend(claimed.to_le_bytes());
        inner.extend([0u8; 22]); // channel, sequence, two times: 22 bytes, no data
        let mut body = vec![0u8; 24]; // start and end times, uncompressed size
        body.extend(0u32.to_le_bytes()); // CRC 0: none computed
        body.extend(0u32.to_le_bytes()); // compression "" (uncompressed)
        body.extend((inner.len() as u64).to_le_bytes());
        body.extend(&inner);
        let mut bytes = MCAP_MAGIC.to_vec();
        bytes.push(OP_CHUNK);
        bytes.extend((body.len() as u64).to_le_bytes());
        bytes.extend(body);
        bytes
    };
    let e = McapLog::parse(&chunk(1000), "crash.mcap").expect_err("refused");
    let e = e.to_string();
    assert!(
        e.starts_with("crash.mcap: ") && e.contains("runs past"),
        "{e}"
    );
    assert!(check_structure(&chunk(1000)).is_err());
    assert_eq!(check_structure(&chunk(22)), Ok(false));
    // crash-a148489: the file ends inside the chunk; mcap streams the chunk's records
    // before it has all of them, so the check goes as far as the bytes do.
    let cut = chunk(1000);
    assert!(check_structure(&cut[..cut.len() - 5]).is_err());
    let cut = chunk(22);
    assert!(check_structure(&cut[..cut.len() - 5]).is_ok());
}

/// Regression (fuzz/fuzz_targets/mcap_log.rs, raw mode, crash-4cd3add): a 32-byte attachment
/// record, whose header and CRC need 36, panicked inside mcap's `parse_record` (a slice
/// 32..28). It must be a corrupt-file error naming the file; an attachment that fits reads.
#[test]
fn an_attachment_shorter_than_its_header_is_an_error_not_a_panic() {
    let mut bytes = MCAP_MAGIC.to_vec();
    bytes.push(OP_ATTACHMENT);
    bytes.extend(32u64.to_le_bytes());
    bytes.extend([0u8; 16]); // log and create time
    bytes.extend(0u32.to_le_bytes()); // name ""
    bytes.extend(0u32.to_le_bytes()); // media type ""
    bytes.extend(0u64.to_le_bytes()); // data length 0, and no room for the CRC
    let e = McapLog::parse(&bytes, "crash.mcap").expect_err("refused");
    let e = e.to_string();
    assert!(
        e.starts_with("crash.mcap: ") && e.contains("attachment"),
        "{e}"
    );
    // Well formed: 16 + 4 + 4 + 8 bytes of header, no data, a CRC of 0 (none computed).
    let mut body = vec![0u8; 16];
    body.extend(0u32.to_le_bytes());
    body.extend(0u32.to_le_bytes());
    body.extend(0u64.to_le_bytes());
    body.extend(0u32.to_le_bytes());
    assert!(attachment_fits(&body));
    assert!(!attachment_fits(&body[..body.len() - 1]));
}

/// Regression (fuzz/fuzz_targets/mcap_log.rs, raw mode): a record whose length is near
/// u64::MAX made mcap's `MessageStream` overflow (a panic in the test profile, a wrapped
/// length in release). It must be a corrupt-file error naming the file.
#[test]
fn a_record_length_near_u64_max_is_an_error_not_a_panic() {
    let tail = "0affffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffff05ffffffffffffffffffffff4e4effffffffffffffffffffffffffff000a08";
    let mut bytes = MCAP_MAGIC.to_vec();
    bytes.extend(
        (0..tail.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&tail[i..i + 2], 16).expect("hex")),
    );
    let e = McapLog::parse(&bytes, "crash.mcap").expect_err("refused");
    let m = e.to_string();
    assert!(
        m.starts_with("crash.mcap: ") && m.contains("corrupt"),
        "{m}"
    );
}

/// A hand-encoded little-endian Float64 decodes; a short one names the type.
#[test]
fn float64_cdr() {
    let d0 = [&[0u8, 1, 0, 0][..], &0.25f64.to_le_bytes()[..]].concat();
    assert!(matches!(decode("std_msgs/msg/Float64", &d0), Ok(Decoded::Float64(x)) if x == 0.25));
    let e = decode("std_msgs/msg/Float64", &d0[..7]).err().unwrap();
    assert!(e.contains("std_msgs/msg/Float64"), "{e}");
    let long = [&d0[..], &[0u8; 8][..]].concat();
    let e = decode("std_msgs/msg/Float64", &long).err().unwrap();
    assert!(e.contains("8 bytes left"), "{e}");
    let padded = [&d0[..], &[0u8; 3][..]].concat();
    assert!(decode("std_msgs/msg/Float64", &padded).is_ok());
    let e = decode("geometry_msgs/msg/Twist", &d0).err().unwrap();
    assert!(e.contains("wrong message type"), "{e}");
    assert!(e.contains("sensor_msgs/msg/NavSatFix"), "{e}");
    // A channel without a schema: it was `wrong message type ""`.
    let e = decode("", &d0).err().unwrap();
    assert!(
        e.starts_with("the channel has no schema (schema id 0)"),
        "{e}"
    );
}
