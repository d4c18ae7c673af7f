//! The filter-model settings a scenario leaves out, derived from its sensors: the resolution,
//! the end masses and the positions-only damping.

use assrsim::{FishDesign, ModelOptions, Sensor, SensorKind};

/// Default filter-model resolution: one element per segment (`docs/design/model.md` section 7),
/// enough for bend and GPS sensors.
pub const DEFAULT_FILTER_ELEMENTS: usize = 1;

/// Filter-model resolution an IMU needs: two elements per segment. An IMU sits at its
/// actuator's midpoint and measures acceleration there; with one element per segment the
/// midpoint is no node, and the model interpolates the acceleration linearly between the
/// segment's end nodes, which misses the bending curvature the IMU feels (the README's
/// "one element cannot predict accelerations"). Two elements put a node at the IMU site.
pub const IMU_FILTER_ELEMENTS: usize = 2;

/// The cheapest filter-model resolution the sensors need: [`IMU_FILTER_ELEMENTS`] with any
/// IMU, else [`DEFAULT_FILTER_ELEMENTS`]. Units: elements per segment.
pub fn default_filter_elements(sensors: &[Sensor]) -> usize {
    if sensors.iter().any(|s| s.kind == SensorKind::Imu) {
        IMU_FILTER_ELEMENTS
    } else {
        DEFAULT_FILTER_ELEMENTS
    }
}

/// The filter model's end mass when `[filter_model] end_mass` is left out: corrected with any
/// IMU, lumped otherwise. An IMU reads accelerations, which depend on the model's dynamics; on
/// held-out seeds the corrected ends lowered every health RMS of the five-IMU filter and raised
/// its windowed-NIS consistency on average (seeds 3-7: 7.6-10.5 points; 11-18: 0.1-11.0, mean
/// 6.4), while bend filters gained nothing (at one
/// element per segment they lost 2.9 points; `docs/results/noise.md`).
pub fn default_filter_end_mass(sensors: &[Sensor]) -> assrsim::EndMass {
    if sensors.iter().any(|s| s.kind == SensorKind::Imu) {
        assrsim::EndMass::Corrected
    } else {
        assrsim::EndMass::Lumped
    }
}

/// Damping ratio that a filter model which sees positions only (GPS, no bend sensor and no
/// IMU) gives its second flexible mode, and through the stiffness-proportional damping every
/// mode above it. Nothing measures such a model's shape, so its bending modes above the
/// swimming one are held only by material damping (the water's drag, quadratic in velocity,
/// has no linear part): at the fish's own beta = 1e-4 s the paper fish's mode near 100 rad/s
/// keeps a ratio of 0.5 %. The sigma points' health spread drives those modes every step, their
/// angular-rate variance grows without bound, and on the GPS fixture the filter diverged at
/// 9.25 s with nodal-rate sds of 800 rad/s. On seeds 301-305 the smallest damping that kept
/// every run from diverging gave the second wet mode 0.71-1.0 % on the paper fish's hardest
/// gait (turn-high) and 0.75-1.13 % on the ucsd-3 fish (`docs/results/reliability.md` section
/// 6); 3 % leaves a margin of at least 2.6, and held all 60 runs of seeds 306-315.
pub const POSITION_ONLY_DAMPING_RATIO: f64 = 0.03;

/// The flexible mode (1 = the first above the rigid-body ones) that gets
/// [`POSITION_ONLY_DAMPING_RATIO`]: the second, so that the first, the swimming mode, keeps
/// less (1.2 % on the paper fish) and its swimming stays the fish's.
pub const POSITION_ONLY_DAMPED_MODE: usize = 2;

/// The filter model's material damping when `[filter_model] structural_damping` is left out:
/// the fish's, unless no sensor measures the body's shape (no bend sensor, no IMU). Then it is
/// the larger of the fish's and the beta that gives the model's [`POSITION_ONLY_DAMPED_MODE`]-th
/// wet mode, straight and at rest, the ratio [`POSITION_ONLY_DAMPING_RATIO`], held to
/// [`assrsim::MAX_STRUCTURAL_DAMPING`]. A model that cannot be built or analysed keeps the
/// fish's (building it later reports why). Units: s.
pub fn default_filter_damping(
    fish_damping: f64,
    filter_design: &FishDesign,
    filter_options: ModelOptions,
    sensors: &[Sensor],
) -> f64 {
    if sensors
        .iter()
        .any(|s| matches!(s.kind, SensorKind::Bend | SensorKind::Imu))
    {
        return fish_damping;
    }
    let Ok(model) = assrsim::Model::with_options(filter_design, filter_options) else {
        return fish_damping;
    };
    let mut modal = assrsim::ModalAnalysis::new(&model);
    if modal.compute(&model, &model.initial_state(), true).is_err() {
        return fish_damping;
    }
    modal
        .stiffness_damping_for(POSITION_ONLY_DAMPED_MODE, POSITION_ONLY_DAMPING_RATIO)
        .map_or(fish_damping, |b| {
            b.clamp(
                fish_damping,
                assrsim::MAX_STRUCTURAL_DAMPING.max(fish_damping),
            )
        })
}
