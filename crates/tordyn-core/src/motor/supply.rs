//! Stator supplies: the grid, and an inverter that ramps voltage and frequency together (V/f).

use serde::Serialize;
use std::f64::consts::PI;

/// Voltage source of a machine's stator: `u_as = sqrt(2) U(t) cos(theta(t))`,
/// `u_bs = sqrt(2) U(t) sin(theta(t))`, `theta' = 2 pi f(t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Supply {
    /// Sinusoidal grid: phase voltage, V rms, and frequency, Hz, from t = 0 (direct on line).
    Grid {
        phase_voltage_v: f64,
        frequency_hz: f64,
    },
    /// Inverter with a linear V/f ramp: the frequency rises from 0 to `frequency_hz` over
    /// `ramp_s`, the voltage with it from `boost_v` (to overcome the stator resistance at low
    /// frequency) to `phase_voltage_v`; constant after the ramp.
    VfRamp {
        phase_voltage_v: f64,
        frequency_hz: f64,
        ramp_s: f64,
        boost_v: f64,
    },
}

impl Supply {
    /// Final (steady) phase voltage, V rms, and frequency, Hz.
    pub fn steady(&self) -> (f64, f64) {
        match *self {
            Supply::Grid {
                phase_voltage_v,
                frequency_hz,
            }
            | Supply::VfRamp {
                phase_voltage_v,
                frequency_hz,
                ..
            } => (phase_voltage_v, frequency_hz),
        }
    }

    /// `(U(t), theta(t))`: rms phase voltage, V, and the voltage vector's angle, rad.
    pub fn amplitude_and_angle(&self, t_s: f64) -> (f64, f64) {
        match *self {
            Supply::Grid {
                phase_voltage_v,
                frequency_hz,
            } => (phase_voltage_v, 2.0 * PI * frequency_hz * t_s),
            Supply::VfRamp {
                phase_voltage_v,
                frequency_hz,
                ramp_s,
                boost_v,
            } => {
                if t_s >= ramp_s {
                    let theta = 2.0 * PI * frequency_hz * (0.5 * ramp_s + (t_s - ramp_s));
                    (phase_voltage_v, theta)
                } else {
                    let x = t_s.max(0.0) / ramp_s;
                    let u = boost_v + (phase_voltage_v - boost_v) * x;
                    (u, 2.0 * PI * frequency_hz * 0.5 * x * t_s.max(0.0))
                }
            }
        }
    }

    /// Stator voltage space vector `[u_as, u_bs]`, V, at `t_s`.
    pub fn voltage(&self, t_s: f64) -> [f64; 2] {
        let (u, theta) = self.amplitude_and_angle(t_s);
        let peak = 2f64.sqrt() * u;
        [peak * theta.cos(), peak * theta.sin()]
    }

    /// Supply frequency at `t_s`, Hz.
    pub fn frequency_hz(&self, t_s: f64) -> f64 {
        match *self {
            Supply::Grid { frequency_hz, .. } => frequency_hz,
            Supply::VfRamp {
                frequency_hz,
                ramp_s,
                ..
            } => frequency_hz * (t_s / ramp_s).clamp(0.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_angle_is_the_integral_of_its_frequency() {
        let s = Supply::VfRamp {
            phase_voltage_v: 230.0,
            frequency_hz: 50.0,
            ramp_s: 2.0,
            boost_v: 10.0,
        };
        // Trapezoidal integral of 2 pi f(t) against the closed-form angle, across the ramp end.
        let (n, t_end) = (40_000, 3.0);
        let h = t_end / n as f64;
        let mut theta = 0.0;
        for k in 0..n {
            let t = k as f64 * h;
            theta += 0.5 * h * 2.0 * PI * (s.frequency_hz(t) + s.frequency_hz(t + h));
        }
        let (_, closed) = s.amplitude_and_angle(t_end);
        assert!((theta - closed).abs() < 1e-6 * closed, "{theta} {closed}");
        let u = s.voltage(1.0);
        let magnitude = (u[0] * u[0] + u[1] * u[1]).sqrt();
        assert!((magnitude - 2f64.sqrt() * 120.0).abs() < 1e-9);
    }
}
