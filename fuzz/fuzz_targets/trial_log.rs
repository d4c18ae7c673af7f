//! The whole-file trial-log reader (`reach replay`): any bytes, strict and skipping modes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for skip in [false, true] {
        if let Ok(log) = reach_cli::trial::parse_trial(&text, "fuzz.csv", skip) {
            assert!(log.rows.len() >= 2);
            assert!(log.rows.windows(2).all(|w| w[1].t > w[0].t));
            // An empty cell is a missing sample (NaN, formats.md); nothing is ever infinite.
            assert!(log.rows.iter().all(|r| r.signal.iter().all(|v| !v.is_infinite())));
            assert!(log.rows.iter().all(|r| {
                r.health.iter().chain(&r.flow).flatten().all(|v| !v.is_infinite())
            }));
            let p = log.period();
            assert!(p > 0.0 || p.is_nan() || p.is_infinite());
        }
    }
});
