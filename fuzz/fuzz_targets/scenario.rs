//! The scenario reader: any TOML text must resolve or be refused with an error naming the
//! file, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match reach_cli::scenario::Scenario::from_toml(text, "fuzz.toml") {
        Ok(sc) => {
            assert!(sc.dt > 0.0 && sc.duration >= sc.dt);
            assert!(sc.alarm.alpha > 0.0 && sc.alarm.alpha < 1.0);
        }
        Err(e) => assert!(e.to_string().contains("fuzz.toml")),
    }
});
