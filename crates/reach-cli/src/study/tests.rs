use super::*;
use crate::scenario::DEFAULT_SCENARIO;
use assrsim::Sensor;

fn elements(spec: &RunSpec) -> Vec<usize> {
    spec.scenario
        .filter_design
        .segments
        .iter()
        .map(|s| s.elements)
        .collect()
}

/// Run together, the numbers of A1, A2, A13 and of A12, A13 were both `S1213`: the tables
/// and figures, which group runs by label, merged two placements into one row.
#[test]
fn placement_labels_stay_distinct_on_a_fish_of_ten_or_more_actuators() {
    assert_eq!(placement_label(&[2, 4, 5], 5), "S245");
    assert_eq!(placement_label(&[1, 2, 13], 13), "S1.2.13");
    for n in [9, 10, 13, 25] {
        let mut labels: Vec<String> = (1..=4)
            .flat_map(|k| combinations(n, k))
            .map(|p| placement_label(&p, n))
            .collect();
        let all = labels.len();
        labels.sort();
        labels.dedup();
        assert_eq!(labels.len(), all, "{n} actuators");
    }
}

/// Without an explicit `[filter_model]`, IMU runs get the two elements per segment an IMU
/// needs and bend runs keep one; an explicit resolution holds for every sensor type.
#[test]
fn the_plan_gives_each_sensor_type_its_resolution() {
    let base = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
    let imu = plan(
        StudyKind::Placement {
            sensor: SensorKind::Imu,
        },
        &base,
    )
    .unwrap();
    assert!(!imu.is_empty());
    assert!(imu.iter().all(|s| elements(s).iter().all(|&k| k >= 2)));
    let bend = plan(
        StudyKind::Placement {
            sensor: SensorKind::Bend,
        },
        &base,
    )
    .unwrap();
    assert!(bend.iter().all(|s| elements(s).iter().all(|&k| k == 1)));
    for s in plan(StudyKind::Sensors, &base).unwrap() {
        let want = if s.sensor == "imu" { 2 } else { 1 };
        assert!(elements(&s).iter().all(|&k| k == want), "{}", s.id);
    }
    let explicit =
        Scenario::from_toml("[filter_model]\nelements_per_segment = 3\n", "x.toml").unwrap();
    assert!(!explicit.filter_resolution_default);
    for s in plan(
        StudyKind::Placement {
            sensor: SensorKind::Imu,
        },
        &explicit,
    )
    .unwrap()
    {
        assert!(elements(&s).iter().all(|&k| k == 3), "{}", s.id);
    }
}

/// The tuned IMU preset's R (and its Q, which lives in `[filter]`) reach every IMU run of a
/// study on it; sensor types the preset has no sensor of keep their defaults.
#[test]
fn placed_sensors_keep_the_base_scenarios_noise_for_their_type() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/scenarios/tuned/imu-linear.toml"
    );
    let base = Scenario::from_path(std::path::Path::new(path)).unwrap();
    let tuned_r = base.filter_covariance[0].clone();
    assert_ne!(tuned_r, Sensor::default_covariance(SensorKind::Imu));
    let imu = plan(
        StudyKind::Placement {
            sensor: SensorKind::Imu,
        },
        &base,
    )
    .unwrap();
    for s in &imu {
        assert_eq!(s.scenario.filter_covariance.len(), s.scenario.sensors.len());
        assert!(
            s.scenario.filter_covariance.iter().all(|r| *r == tuned_r),
            "{}",
            s.id
        );
        assert_eq!(s.scenario.filter.q_rate_sd, base.filter.q_rate_sd);
    }
    for s in plan(StudyKind::Sensors, &base).unwrap() {
        for (sensor, r) in s.scenario.sensors.iter().zip(&s.scenario.filter_covariance) {
            let want = if sensor.kind == SensorKind::Imu {
                tuned_r.clone()
            } else {
                Sensor::default_covariance(sensor.kind)
            };
            assert_eq!(*r, want, "{}", s.id);
        }
    }
}
