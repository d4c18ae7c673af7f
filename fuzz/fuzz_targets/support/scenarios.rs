//! The scenarios the reader targets map logs onto: the default (five bend sensors), the IMU
//! fixture and the laboratory fish ucsd-3 (three bend sensors at 12 Hz).

use std::sync::OnceLock;

use reach_cli::scenario::Scenario;

/// Built once per process (libFuzzer calls the target millions of times).
pub fn scenarios() -> &'static [Scenario] {
    static S: OnceLock<Vec<Scenario>> = OnceLock::new();
    S.get_or_init(|| {
        vec![
            Scenario::default_scenario(),
            Scenario::from_toml(
                include_str!("../../../fixtures/scenarios/imu-linear.toml"),
                "imu-linear.toml",
            )
            .expect("the IMU fixture parses"),
            reach_cli::lab::ucsd3_scenario(),
        ]
    })
}
