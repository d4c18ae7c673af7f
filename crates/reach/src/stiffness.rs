//! Per-actuator stiffness scales: a real robot's actuators differ from the nominal design
//! (casting, material batch), and a filter model with the wrong bending stiffness reads a
//! stiffer or softer actuator as a weaker or stronger one.

use assrsim::{FishDesign, SegmentKind};

use crate::error::ConfigError;

/// The design with actuator i's Young's modulus multiplied by `scale[i]` (head to tail).
/// Errors, naming `stiffness_scale`, when the count differs from the actuators or a scale is
/// not a positive number.
pub fn scale_stiffness(design: &FishDesign, scale: &[f64]) -> Result<FishDesign, ConfigError> {
    let n = design.n_actuators();
    if scale.len() != n {
        return Err(ConfigError {
            field: "stiffness_scale".into(),
            message: format!("{} scales for a fish with {n} actuators", scale.len()),
        });
    }
    if let Some((i, v)) = scale
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v > 0.0))
    {
        return Err(ConfigError {
            field: format!("stiffness_scale[{i}]"),
            message: format!("must be a positive number, got {v}"),
        });
    }
    let mut d = design.clone();
    let mut k = 0;
    for s in &mut d.segments {
        if s.kind == SegmentKind::Actuator {
            s.youngs_modulus *= scale[k];
            k += 1;
        }
    }
    Ok(d)
}
