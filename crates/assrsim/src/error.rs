//! Typed errors. Every message names the offending field path and its value.

use thiserror::Error;

/// A fish design (or a model built from it) is invalid.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DesignError {
    /// The preset name is not one of [`crate::FishDesign::preset_names`].
    #[error("fish preset: unknown preset `{name}` (known: {known})")]
    UnknownPreset {
        /// The name that was asked for.
        name: String,
        /// Comma-separated list of the known presets.
        known: String,
    },
    /// A field has a value outside its allowed range.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field path, e.g. `segments[2].length`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// Why the value is refused.
        reason: String,
    },
    /// The design has no segments at all.
    #[error("segments: the design has no segments")]
    NoSegments,
    /// The design has no actuator segment.
    #[error("segments: the design has no segment of kind `actuator`")]
    NoActuator,
}

/// A gait is invalid for the fish it is used with.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GaitError {
    /// The preset name is not known.
    #[error("gait preset: unknown preset `{name}` (known: {known})")]
    UnknownPreset {
        /// The name that was asked for.
        name: String,
        /// Comma-separated list of the known presets.
        known: String,
    },
    /// A per-actuator vector has the wrong length.
    #[error("{field}: has {found} entries, the fish has {expected} actuators")]
    LengthMismatch {
        /// Field path, e.g. `gait.amplitude`.
        field: String,
        /// Number of actuators of the fish.
        expected: usize,
        /// Number of entries given.
        found: usize,
    },
    /// A field has a value outside its allowed range.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field path, e.g. `gait.omega`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// Why the value is refused.
        reason: String,
    },
}

/// A health schedule is invalid.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HealthError {
    /// A field has a value outside its allowed range.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field path, e.g. `health[0].actuator`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// Why the value is refused.
        reason: String,
    },
}

/// A sensor definition is invalid.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A field has a value outside its allowed range.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field path, e.g. `sensor.actuator`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// Why the value is refused.
        reason: String,
    },
}

/// A stepper cannot be built with the requested step.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StepError {
    /// A field has a value outside its allowed range.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field name, e.g. `dt`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// Why the value is refused.
        reason: String,
    },
}

pub(crate) fn check_pos(field: impl FnOnce() -> String, v: f64) -> Result<(), DesignError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(DesignError::InvalidValue {
            field: field(),
            value: crate::Num(v).to_string(),
            reason: "must be a finite number > 0".into(),
        })
    }
}

pub(crate) fn check_nonneg(field: impl FnOnce() -> String, v: f64) -> Result<(), DesignError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(DesignError::InvalidValue {
            field: field(),
            value: crate::Num(v).to_string(),
            reason: "must be a finite number >= 0".into(),
        })
    }
}
