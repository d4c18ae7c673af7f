//! The stream's row path: header, rows one at a time with the previous accepted time, the
//! filter-time check and the mapping to the default scenario's measurement vector.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use reach::config::MAX_GAP_S;
use reach_cli::log_input::Feed;
use reach_cli::scenario::Scenario;
use reach_cli::trial::TrialHeader;

fn scenario() -> &'static Scenario {
    static SC: OnceLock<Scenario> = OnceLock::new();
    SC.get_or_init(Scenario::default_scenario)
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let mut lines = text.split('\n');
    let Some(first) = lines.next() else { return };
    let Ok(header) = TrialHeader::parse(first) else {
        return;
    };
    let feed = Feed::new(scenario(), &header, None).ok();
    let mut z = vec![0.0; feed.as_ref().map_or(0, |f| f.dim())];
    let mut present = vec![false; z.len()];
    let mut last_t = None;
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match header.parse_row(line, i + 2, last_t) {
            Ok(row) => {
                assert!(row.t.is_finite());
                assert!(last_t.is_none_or(|p| row.t > p));
                assert_eq!(row.signal.len(), header.n);
                if let Some(f) = &feed {
                    f.fill(&row, &mut z, &mut present);
                    assert!(z.iter().zip(&present).all(|(v, p)| !p || v.is_finite()));
                }
                let gap_ok = last_t.is_none_or(|p: f64| row.t - p <= MAX_GAP_S);
                if gap_ok {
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
