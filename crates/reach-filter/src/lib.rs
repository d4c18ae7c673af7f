//! reach-filter: a generic sigma-point (unscented) Kalman filter with windowed NIS
//! chi-square consistency testing.
