//! JSON-schema validation for the MCAP tests, by Python's `jsonschema` (the reference
//! implementation, tests/python/validate_json.py) rather than a Rust crate: the Rust validators
//! pull some 45 crates (URL, IDNA and ICU tables, two regex engines) into every clean test build,
//! and an independent implementation is a better cross-check anyway. The test fails, rather than
//! skips, when `python3` or the module is missing, because CI installs them
//! (`pip install jsonschema`).

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use serde_json::Value;

/// Validates each `(schema index, instance)` against `schemas[index]`; one verdict per instance,
/// `None` when valid, else the error message with its JSON path. Panics (failing the test) when a
/// schema is not itself a valid JSON schema or Python cannot run the check.
pub fn validate(schemas: &[Value], instances: &[(usize, &Value)]) -> Vec<Option<String>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/validate_json.py");
    let request = serde_json::json!({
        "schemas": schemas,
        "instances": instances.iter().map(|(k, v)| serde_json::json!([k, v])).collect::<Vec<_>>(),
    });
    let mut child = Command::new("python3")
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run python3 (CI installs it with jsonschema): {e}"));
    let body = serde_json::to_vec(&request).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(&body));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{} failed ({}); is the `jsonschema` module installed (`pip install jsonschema`)?\n{}",
        script.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let verdicts: Vec<Option<String>> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(verdicts.len(), instances.len());
    verdicts
}

/// Whether `instance` is valid against `schema`.
#[allow(dead_code)] // the crate tests use it; the e2e binary includes this file too
pub fn is_valid(schema: &Value, instance: &Value) -> bool {
    validate(std::slice::from_ref(schema), &[(0, instance)])[0].is_none()
}
