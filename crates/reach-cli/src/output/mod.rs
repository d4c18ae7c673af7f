//! Output layer: atomic files, the MCAP recording and SVG figures.
//!
//! Everything here takes plain data (slices, `f64`, strings) so it does not depend on the
//! simulator or filter types.
