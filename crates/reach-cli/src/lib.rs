//! REACH: the FEM state of an eel augmented with actuator health, estimated by a sigma-point filter.
pub mod output;
