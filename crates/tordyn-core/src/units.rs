//! Unit conversions at the interface: Hz outside, rad/s inside.

use std::f64::consts::PI;

/// Hz to rad/s.
pub fn hz_to_rad_s(f_hz: f64) -> f64 {
    2.0 * PI * f_hz
}

/// rad/s to Hz.
pub fn rad_s_to_hz(omega_rad_s: f64) -> f64 {
    omega_rad_s / (2.0 * PI)
}
