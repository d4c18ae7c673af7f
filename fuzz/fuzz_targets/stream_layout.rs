//! The layout chooser behind `reach replay` and `reach stream` (`samples::RowLayout`): a header
//! line read as a trial log or as a table of measurement columns, for no scenario (the embedded
//! one is chosen by the sensor count) or for the default, the IMU and the ucsd-3 scenarios, then
//! every data line. Contract: a refused header has a message; an accepted row has a finite time
//! after the previous accepted one, one value per measurement row of its scenario, and no
//! infinite value (NaN is "no sample"); a bad row names its own line.
#![no_main]


use libfuzzer_sys::fuzz_target;
use reach::config::MAX_GAP_S;
use reach_cli::samples::{RowLayout, measurement_names};

#[path = "support/scenarios.rs"]
mod support;
use support::scenarios;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    let config = match pick % 4 {
        0 => None,
        k => Some(&scenarios()[k as usize - 1]),
    };
    let text = String::from_utf8_lossy(rest);
    let mut lines = text.split('\n');
    let Some(first) = lines.next() else { return };
    let (layout, sc, _note) = match RowLayout::parse(first, config, None) {
        Ok(parsed) => parsed,
        Err(e) => {
            assert!(!e.is_empty());
            return;
        }
    };
    let dim = measurement_names(&sc).len();
    let mut last_t: Option<f64> = None;
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match layout.parse_row(line, i + 2, last_t) {
            Ok(row) => {
                assert!(row.t.is_finite());
                assert!(last_t.is_none_or(|p| row.t > p));
                assert_eq!(row.z.len(), dim);
                assert!(row.z.iter().all(|v| !v.is_infinite()), "{row:?}");
                if last_t.is_none_or(|p| row.t - p <= MAX_GAP_S) {
                    last_t = Some(row.t);
                }
            }
            Err(bad) => {
                assert_eq!(bad.line, i + 2);
                assert!(!bad.describe().is_empty());
            }
        }
    }
});
