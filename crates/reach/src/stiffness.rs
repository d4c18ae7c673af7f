//! Per-actuator stiffness scales: a real robot's actuators differ from the nominal design
//! (casting, material batch), and a filter model with the wrong bending stiffness reads a
//! stiffer or softer actuator as a weaker or stronger one.

use assrsim::{FishDesign, SegmentKind};

use crate::error::{ConfigError, Num};

/// The widest a stiffness scale may range, either way of nominal. Units: 1. A fitted scale
/// lies near 1 (the committed lab trials: 0.86 to 1.02); a modulus a thousand times off its
/// nominal is another material, which belongs in the design, not in a correction of it.
pub const MAX_SCALE_RATIO: f64 = 1e3;

/// Why the stiffness scale `v` cannot be used, else None.
pub fn scale_problem(v: f64) -> Option<String> {
    if !(v.is_finite() && v > 0.0) {
        return Some(format!("must be a positive number, got {}", Num(v)));
    }
    if !(1.0 / MAX_SCALE_RATIO..=MAX_SCALE_RATIO).contains(&v) {
        return Some(format!(
            "{} lies outside 1e-3..=1e3: a modulus a thousand times off its nominal is another \
             material; give it as the segment's youngs_modulus in the design instead",
            Num(v)
        ));
    }
    None
}

/// The design with actuator i's Young's modulus multiplied by `scale[i]` (head to tail).
/// Errors, naming `stiffness_scale`, when the count differs from the actuators or a scale is
/// not usable ([`scale_problem`]).
pub fn scale_stiffness(design: &FishDesign, scale: &[f64]) -> Result<FishDesign, ConfigError> {
    let n = design.n_actuators();
    if scale.len() != n {
        return Err(ConfigError {
            field: "stiffness_scale".into(),
            message: format!("{} scales for a fish with {n} actuators", scale.len()),
        });
    }
    if let Some((i, why)) = scale
        .iter()
        .enumerate()
        .find_map(|(i, &v)| scale_problem(v).map(|w| (i, w)))
    {
        return Err(ConfigError {
            field: format!("stiffness_scale[{i}]"),
            message: why,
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
