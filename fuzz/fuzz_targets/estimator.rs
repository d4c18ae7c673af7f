//! `reach::Estimator::push` on arbitrary sample sequences: times (jittered, repeated,
//! backwards, NaN, infinite, beyond the maximum gap), values (missing, NaN, infinite, huge,
//! arbitrary bits), coasting and injected model faults, on three cheap configurations. The
//! contract checked is in `tests/support/estimator_props.rs` (shared with the seeded test
//! `tests/estimator_props.rs`): no panic, no NaN in any estimate, refused times leave the
//! estimator unchanged, every recovery counted and flagged.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use reach::EstimatorConfig;

#[path = "../../tests/support/estimator_props.rs"]
mod estimator_props;

fn configs() -> &'static [EstimatorConfig] {
    static C: OnceLock<Vec<EstimatorConfig>> = OnceLock::new();
    C.get_or_init(estimator_props::configs)
}

fuzz_target!(|data: &[u8]| {
    estimator_props::check_case(configs(), data);
});
