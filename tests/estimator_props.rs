//! The estimator's per-sample contract (see `support/estimator_props.rs`) on many seeded random
//! sample sequences: times jittered, repeated, backwards, non-finite and beyond the maximum
//! gap; measurements missing, NaN, infinite, huge or arbitrary bit patterns; coasting and
//! injected model faults. The fuzz target `fuzz/fuzz_targets/estimator.rs` runs the same check
//! on libFuzzer's inputs; the inputs it found crashing are replayed here first.
#[path = "support/estimator_props.rs"]
mod contract;

use contract::{CaseStats, check_case, configs};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Inputs the fuzzer found crashing (hex), each replayed as a regression test.
const FUZZ_CRASHES: &[&str] = &[];

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn fuzz_crashes_stay_fixed() {
    let cfgs = configs();
    for hex in FUZZ_CRASHES {
        check_case(&cfgs, &unhex(hex));
    }
}

#[test]
fn random_sample_sequences_keep_the_contract() {
    let cfgs = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut total = CaseStats::default();
    let cases = 24;
    for case in 0..cases {
        let len = rng.random_range(1..1000);
        let mut data: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        // Every third case mostly well-formed (forward steps, small present values), so that
        // long accepted runs, NIS windows and alarms are reached, not only refusals.
        if case % 3 == 0 {
            for (i, b) in data.iter_mut().enumerate().skip(1) {
                if i % 7 == 0 {
                    *b &= 0b1111_1000;
                } else if *b >> 6 != 0 {
                    *b = 0b0100_0000 | (*b & 63);
                }
            }
        }
        data[0] = case as u8;
        let s = check_case(&cfgs, &data);
        total.pushed += s.pushed;
        total.accepted += s.accepted;
        total.refused += s.refused;
        total.recoveries += s.recoveries;
        total.skipped_steps += s.skipped_steps;
    }
    eprintln!("{total:?}");
    // The generator reaches every branch of the contract, so the test can fail. These are
    // coverage guards, not estimates: the counts follow the random case lengths (seed 17:
    // accepted 912; 25 other seeds: 523-1077, refused 218-383, recoveries 626-1062), so each
    // mark sits below half the smallest count seen. The former accepted > 500 was within 5 %
    // of one of them.
    assert!(total.accepted > 250, "{total:?}");
    assert!(total.refused > 100, "{total:?}");
    assert!(total.recoveries > 10, "{total:?}");
}

/// The same check on many more sequences, for as long as asked (not in CI):
/// `REACH_PROPS_SECONDS=600 cargo test -p reach-cli --test e2e estimator_props -- --ignored --nocapture`
/// (seeds from `REACH_PROPS_SEED`, default 1).
#[test]
#[ignore = "long: random sequences for REACH_PROPS_SECONDS (default 600 s)"]
fn many_random_sample_sequences_keep_the_contract() {
    let seconds: f64 = std::env::var("REACH_PROPS_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(600.0);
    let seed: u64 = std::env::var("REACH_PROPS_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let cfgs = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start = std::time::Instant::now();
    let mut total = CaseStats::default();
    let mut cases = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        let len = rng.random_range(1..2000);
        let mut data: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        if cases % 2 == 0 {
            for b in data.iter_mut().skip(1) {
                if *b >> 6 >= 2 && rng.random_bool(0.9) {
                    *b = 0b0100_0000 | (*b & 63);
                }
            }
        }
        let s = check_case(&cfgs, &data);
        cases += 1;
        total.pushed += s.pushed;
        total.accepted += s.accepted;
        total.refused += s.refused;
        total.recoveries += s.recoveries;
        total.skipped_steps += s.skipped_steps;
    }
    eprintln!(
        "{cases} sequences in {:.0} s: {total:?}",
        start.elapsed().as_secs_f64()
    );
}
