//! Time functions of external torques: constant, harmonic, steps, chirps and tables.

use serde::Serialize;

/// A torque as a function of time, N m.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TimeFunction {
    /// `torque_nm`.
    Constant { torque_nm: f64 },
    /// `mean_nm + amplitude_nm sin(2 pi frequency_hz t + phase_rad)`.
    Harmonic {
        mean_nm: f64,
        amplitude_nm: f64,
        frequency_hz: f64,
        phase_rad: f64,
    },
    /// `before_nm` until `time_s`, then `after_nm`.
    Step {
        time_s: f64,
        before_nm: f64,
        after_nm: f64,
    },
    /// Linear chirp from `f0_hz` at t = 0 to `f1_hz` at `duration_s`, amplitude `amplitude_nm`
    /// about `mean_nm`: `sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T)))`.
    Chirp {
        mean_nm: f64,
        amplitude_nm: f64,
        f0_hz: f64,
        f1_hz: f64,
        duration_s: f64,
    },
    /// Piecewise-linear table (time s, torque N m), held constant outside.
    Table { points: Vec<(f64, f64)> },
    /// A rectangular pulse: `base_nm`, plus `amplitude_nm` for `time_s <= t < time_s +
    /// width_s` (an impulse of `amplitude_nm width_s` N m s when the width is short against the
    /// train's periods).
    Pulse {
        base_nm: f64,
        amplitude_nm: f64,
        time_s: f64,
        width_s: f64,
    },
    /// The sum of several functions (two tones, a harmonic on a step).
    Sum { parts: Vec<TimeFunction> },
}

impl TimeFunction {
    /// Value at `t_s`, N m.
    pub fn at(&self, t_s: f64) -> f64 {
        use std::f64::consts::PI;
        match self {
            TimeFunction::Constant { torque_nm } => *torque_nm,
            TimeFunction::Harmonic {
                mean_nm,
                amplitude_nm,
                frequency_hz,
                phase_rad,
            } => mean_nm + amplitude_nm * (2.0 * PI * frequency_hz * t_s + phase_rad).sin(),
            TimeFunction::Step {
                time_s,
                before_nm,
                after_nm,
            } => {
                if t_s < *time_s {
                    *before_nm
                } else {
                    *after_nm
                }
            }
            TimeFunction::Chirp {
                mean_nm,
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
            } => {
                let t = t_s.min(*duration_s);
                let phase = 2.0 * PI * (f0_hz * t + (f1_hz - f0_hz) * t * t / (2.0 * duration_s));
                let extra = if t_s > *duration_s {
                    2.0 * PI * f1_hz * (t_s - duration_s)
                } else {
                    0.0
                };
                mean_nm + amplitude_nm * (phase + extra).sin()
            }
            TimeFunction::Table { points } => {
                if points.is_empty() {
                    return 0.0;
                }
                if t_s <= points[0].0 {
                    return points[0].1;
                }
                for w in points.windows(2) {
                    if t_s <= w[1].0 {
                        let u = (t_s - w[0].0) / (w[1].0 - w[0].0);
                        return w[0].1 + u * (w[1].1 - w[0].1);
                    }
                }
                points[points.len() - 1].1
            }
            TimeFunction::Pulse {
                base_nm,
                amplitude_nm,
                time_s,
                width_s,
            } => {
                if t_s >= *time_s && t_s < time_s + width_s {
                    base_nm + amplitude_nm
                } else {
                    *base_nm
                }
            }
            TimeFunction::Sum { parts } => parts.iter().map(|p| p.at(t_s)).sum(),
        }
    }

    /// The torque about which the function varies, N m: the constant, the harmonic's or chirp's
    /// mean, the level before a step, a table's first value (the start of a run).
    pub fn mean_nm(&self) -> f64 {
        match self {
            TimeFunction::Constant { torque_nm } => *torque_nm,
            TimeFunction::Harmonic { mean_nm, .. } | TimeFunction::Chirp { mean_nm, .. } => {
                *mean_nm
            }
            TimeFunction::Step { before_nm, .. } => *before_nm,
            TimeFunction::Table { points } => points.first().map_or(0.0, |p| p.1),
            TimeFunction::Pulse { base_nm, .. } => *base_nm,
            TimeFunction::Sum { parts } => parts.iter().map(TimeFunction::mean_nm).sum(),
        }
    }

    /// The function about zero (its mean removed: a step from 0 by the step's height), for an
    /// ideal drive that balances the means; None for a constant. A table is taken as given.
    pub fn dynamic_part(&self) -> Option<TimeFunction> {
        Some(match self.clone() {
            TimeFunction::Constant { .. } => return None,
            TimeFunction::Harmonic {
                amplitude_nm,
                frequency_hz,
                phase_rad,
                ..
            } => TimeFunction::Harmonic {
                mean_nm: 0.0,
                amplitude_nm,
                frequency_hz,
                phase_rad,
            },
            TimeFunction::Step {
                time_s,
                before_nm,
                after_nm,
            } => TimeFunction::Step {
                time_s,
                before_nm: 0.0,
                after_nm: after_nm - before_nm,
            },
            TimeFunction::Chirp {
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
                ..
            } => TimeFunction::Chirp {
                mean_nm: 0.0,
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
            },
            table @ TimeFunction::Table { .. } => table,
            TimeFunction::Pulse {
                amplitude_nm,
                time_s,
                width_s,
                ..
            } => TimeFunction::Pulse {
                base_nm: 0.0,
                amplitude_nm,
                time_s,
                width_s,
            },
            TimeFunction::Sum { parts } => {
                let parts: Vec<TimeFunction> = parts
                    .iter()
                    .filter_map(TimeFunction::dynamic_part)
                    .collect();
                if parts.is_empty() {
                    return None;
                }
                TimeFunction::Sum { parts }
            }
        })
    }

    /// Parse a two-column CSV (time_s, torque_nm; a header line is allowed).
    pub fn from_csv(text: &str) -> Result<TimeFunction, String> {
        let mut points = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(str::trim).collect();
            let parsed =
                (cols.len() == 2).then(|| (cols[0].parse::<f64>(), cols[1].parse::<f64>()));
            match parsed {
                Some((Ok(t), Ok(v))) if t.is_finite() && v.is_finite() => points.push((t, v)),
                _ if n == 0 && points.is_empty() => continue, // header
                _ => {
                    return Err(format!(
                        "line {}: expected `time_s, torque_nm`, found `{line}`",
                        n + 1
                    ))
                }
            }
        }
        if points.windows(2).any(|w| w[1].0 <= w[0].0) {
            return Err("times must increase strictly".into());
        }
        if points.is_empty() {
            return Err("no data rows".into());
        }
        Ok(TimeFunction::Table { points })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamic_part_is_the_function_less_its_mean() {
        let functions = [
            TimeFunction::Harmonic {
                mean_nm: -10.0,
                amplitude_nm: 2.5,
                frequency_hz: 54.4,
                phase_rad: 0.3,
            },
            TimeFunction::Step {
                time_s: 0.05,
                before_nm: 2.0,
                after_nm: 5.0,
            },
            TimeFunction::Chirp {
                mean_nm: 1.0,
                amplitude_nm: 0.5,
                f0_hz: 10.0,
                f1_hz: 100.0,
                duration_s: 0.1,
            },
        ];
        for f in &functions {
            let d = f.dynamic_part().unwrap();
            for t in [0.0, 0.013, 0.049, 0.05, 0.08, 0.2] {
                assert!(
                    (d.at(t) - (f.at(t) - f.mean_nm())).abs() < 1e-12,
                    "{f:?} at {t}"
                );
            }
        }
        assert!(TimeFunction::Constant { torque_nm: 3.0 }
            .dynamic_part()
            .is_none());
        let table = TimeFunction::Table {
            points: vec![(0.0, 1.0), (1.0, 2.0)],
        };
        assert_eq!(table.dynamic_part(), Some(table));
    }

    #[test]
    fn pulse_and_sum_evaluate_and_split_into_mean_and_dynamic_part() {
        let pulse = TimeFunction::Pulse {
            base_nm: -10.0,
            amplitude_nm: 4.0,
            time_s: 0.1,
            width_s: 0.002,
        };
        assert_eq!(pulse.at(0.0999), -10.0);
        assert_eq!(pulse.at(0.1), -6.0);
        assert_eq!(pulse.at(0.1019), -6.0);
        assert_eq!(pulse.at(0.1021), -10.0);
        let tones = TimeFunction::Sum {
            parts: vec![
                TimeFunction::Harmonic {
                    mean_nm: -10.0,
                    amplitude_nm: 1.0,
                    frequency_hz: 52.0,
                    phase_rad: 0.0,
                },
                TimeFunction::Harmonic {
                    mean_nm: 0.0,
                    amplitude_nm: 1.0,
                    frequency_hz: 56.0,
                    phase_rad: 0.0,
                },
                TimeFunction::Constant { torque_nm: 2.0 },
            ],
        };
        assert_eq!(tones.mean_nm(), -8.0);
        // sin a + sin b = 2 sin((a + b) / 2) cos((a - b) / 2): the beating at |52 - 56| / 2 Hz.
        for t in [0.0, 0.01, 0.0625, 0.1, 0.3] {
            let w = 2.0 * std::f64::consts::PI;
            let beat = 2.0 * (w * 54.0 * t).sin() * (w * 2.0 * t).cos();
            // Reason: the two forms differ by rounding of sines of arguments up to ~100 rad.
            assert!((tones.at(t) - (-8.0 + beat)).abs() < 1e-12, "t = {t}");
        }
        for f in [&pulse, &tones] {
            let d = f.dynamic_part().unwrap();
            for t in [0.0, 0.05, 0.1, 0.101, 0.2] {
                assert!(
                    (d.at(t) - (f.at(t) - f.mean_nm())).abs() < 1e-12,
                    "{f:?} at {t}"
                );
            }
        }
    }

    #[test]
    fn chirp_instantaneous_frequency_sweeps_linearly() {
        let (f0, f1, duration) = (10.0, 30.0, 2.0);
        let c = TimeFunction::Chirp {
            mean_nm: 0.0,
            amplitude_nm: 1.0,
            f0_hz: f0,
            f1_hz: f1,
            duration_s: duration,
        };
        // The k-th zero crossing of the chirp's own values (bisection between samples)...
        let step = 1e-4;
        let mut crossings = Vec::new();
        let mut t = step;
        while t < duration {
            let (a, b) = (c.at(t), c.at(t + step));
            if a * b < 0.0 {
                let (mut lo, mut hi) = (t, t + step);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if c.at(lo) * c.at(mid) <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                crossings.push(0.5 * (lo + hi));
            }
            t += step;
        }
        // ...is where the analytic phase 2 pi (f0 t + (f1 - f0) t^2 / (2 T)) reaches k pi, the
        // phase whose derivative is the linear sweep f0 + (f1 - f0) t / T: the positive root of
        // (f1 - f0) / (2 T) t^2 + f0 t - k / 2 = 0. Over 2 s the phase passes 80 pi.
        let a = (f1 - f0) / (2.0 * duration);
        assert_eq!(crossings.len(), 80, "{crossings:?}");
        for (i, tc) in crossings.iter().enumerate() {
            let k = (i + 1) as f64;
            let exact = (-f0 + (f0 * f0 + 2.0 * a * k).sqrt()) / (2.0 * a);
            // Reason: bisection to 1e-4 / 2^60 s, the sine's rounding near a zero crossing
            // (1e-16 / (2 pi f) s): 1e-12 s.
            assert!((tc - exact).abs() < 1e-12, "crossing {k}: {tc} vs {exact}");
        }
    }

    #[test]
    fn table_interpolates_and_csv_parses_with_header() {
        let f = TimeFunction::from_csv("time_s,torque_nm\n0,0\n1,10\n2,0\n").unwrap();
        assert_eq!(f.at(0.5), 5.0);
        assert_eq!(f.at(3.0), 0.0);
        assert!(TimeFunction::from_csv("0,1\n0,2\n").is_err());
        assert!(TimeFunction::from_csv("0,1\nx,2\n")
            .unwrap_err()
            .contains("line 2"));
    }
}
