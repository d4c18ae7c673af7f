//! The scenarios the reader targets map logs onto: the default (five bend sensors), the IMU
//! fixture, the laboratory fish ucsd-3 (three bend sensors at 12 Hz), a GPS beside an IMU, and
//! the default's bend sensors fed by one JointState topic (by index, and by joint name), and the
//! GPS fed by NavSatFix from a `[log] gps_origin`.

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
            Scenario::from_toml(
                "[[sensors]]\nkind = \"gps\"\nrate = 10.0\n\n[[sensors]]\nkind = \"imu\"\nactuators = [2]\n",
                "gps.toml",
            )
            .expect("the GPS scenario parses"),
            Scenario::from_toml(
                "[log.topics]\n\"/joint_states\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\", \"bend_5\"]\n",
                "joints.toml",
            )
            .expect("the JointState scenario parses"),
            Scenario::from_toml(
                "[log.topics.\"/joint_states\"]\nfin_a1 = \"bend_1\"\nfin_a2 = \"bend_2\"\nfin_a3 = \"bend_3\"\n\
                 fin_a4 = \"bend_4\"\nfin_a5 = \"bend_5\"\npump = \"\"\n",
                "named-joints.toml",
            )
            .expect("the named-JointState scenario parses"),
            Scenario::from_toml(
                "[[sensors]]\nkind = \"gps\"\nrate = 10.0\n\n[[sensors]]\nkind = \"imu\"\nactuators = [2]\n\n\
                 [log]\ngps_origin = { latitude = 32.8665, longitude = -117.2571, heading_deg = 57 }\n",
                "navsatfix.toml",
            )
            .expect("the NavSatFix scenario parses"),
        ]
    })
}
