//! Interference (Campbell) diagram of the torsional train: natural frequencies against running
//! speed with the excitation lines, their crossings and the API 684 separation-margin rule.
//!
//! The torsional natural frequencies of the linear train do not depend on the running speed
//! (no gyroscopic or centrifugal terms in torsion): they are horizontal lines. Every
//! excitation frequency is linear in the speed n (rpm): `f = a + b n` — a shaft order k has
//! `a = 0, b = k / 60`; the supply frequency f_s and its harmonics are constant; twice the
//! slip frequency of an induction motor with p pole pairs is `2 s f_s = 2 (f_s - p n / 60)`,
//! zero at synchronous speed. A crossing of a natural frequency f_n with a sloped line lies at
//! `n = (f_n - a) / b`. API 684 (torsional analysis) asks each crossing's speed to lie at least
//! a separation margin (10 % by default) away from the operating speed range, relative to the
//! nearest operating speed; a constant line has no crossing and is checked by its frequency
//! separation `|f_n - f| / f` instead.

use serde::Serialize;

/// The default separation margin of API 684: 10 %.
pub const API_684_MARGIN: f64 = 0.10;

/// One excitation: `f = offset_hz + slope_hz_per_rpm n`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Excitation {
    /// Its name in the diagram and the tables: `order 2`, `supply x1`, `2 x slip`.
    pub label: String,
    /// Frequency at standstill, Hz.
    pub offset_hz: f64,
    /// Frequency per rpm, Hz/rpm.
    pub slope_hz_per_rpm: f64,
}

impl Excitation {
    /// Shaft order `k` (k times per revolution).
    pub fn order(k: f64) -> Self {
        Excitation {
            label: format!("order {k}"),
            offset_hz: 0.0,
            slope_hz_per_rpm: k / 60.0,
        }
    }

    /// Harmonic `h` of the supply frequency (constant in speed).
    pub fn supply(h: u32, supply_hz: f64) -> Self {
        Excitation {
            label: format!("supply x{h} ({} Hz)", h as f64 * supply_hz),
            offset_hz: h as f64 * supply_hz,
            slope_hz_per_rpm: 0.0,
        }
    }

    /// Twice the slip frequency of an induction motor: `2 (f_s - p n / 60)`.
    pub fn twice_slip(supply_hz: f64, pole_pairs: u32) -> Self {
        Excitation {
            label: "2 x slip frequency".into(),
            offset_hz: 2.0 * supply_hz,
            slope_hz_per_rpm: -2.0 * pole_pairs as f64 / 60.0,
        }
    }

    /// The frequency at speed `n_rpm`, Hz.
    pub fn at(&self, n_rpm: f64) -> f64 {
        self.offset_hz + self.slope_hz_per_rpm * n_rpm
    }
}

/// One natural frequency of the diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NaturalFrequency {
    /// Its name: `mode 1 (rings free)`.
    pub label: String,
    pub frequency_hz: f64,
}

/// A natural frequency against an excitation: where they cross and whether the operating
/// range keeps the margin.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Crossing {
    pub natural: String,
    pub natural_hz: f64,
    pub excitation: String,
    /// Crossing speed, rpm (None for a constant excitation line: no crossing).
    pub speed_rpm: Option<f64>,
    /// Separation margin: of the crossing speed from the operating range relative to the
    /// nearest operating speed (0 inside it), or for a constant line `|f_n - f| / f`.
    pub margin: f64,
    /// `margin >= required`.
    pub pass: bool,
}

/// The separation margin of speed `n` from the operating range `[a, b]`, rpm: 0 inside,
/// `(a - n) / a` below, `(n - b) / b` above.
pub fn speed_margin(n_rpm: f64, range_rpm: [f64; 2]) -> f64 {
    let [a, b] = range_rpm;
    if n_rpm < a {
        (a - n_rpm) / a
    } else if n_rpm > b {
        (n_rpm - b) / b
    } else {
        0.0
    }
}

/// Every crossing of `naturals` with `excitations` at speeds in `(0, max_speed_rpm]`, and
/// every constant line, checked against `required` for the operating range `range_rpm`.
pub fn crossings(
    naturals: &[NaturalFrequency],
    excitations: &[Excitation],
    range_rpm: [f64; 2],
    max_speed_rpm: f64,
    required: f64,
) -> Vec<Crossing> {
    let mut out = Vec::new();
    for e in excitations {
        for nf in naturals {
            let (speed, margin) = if e.slope_hz_per_rpm == 0.0 {
                (
                    None,
                    (nf.frequency_hz - e.offset_hz).abs() / e.offset_hz.abs(),
                )
            } else {
                let n = (nf.frequency_hz - e.offset_hz) / e.slope_hz_per_rpm;
                if !(n > 0.0 && n <= max_speed_rpm) {
                    continue;
                }
                (Some(n), speed_margin(n, range_rpm))
            };
            out.push(Crossing {
                natural: nf.label.clone(),
                natural_hz: nf.frequency_hz,
                excitation: e.label.clone(),
                speed_rpm: speed,
                margin,
                pass: margin >= required,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nat(f: f64) -> NaturalFrequency {
        NaturalFrequency {
            label: format!("{f} Hz"),
            frequency_hz: f,
        }
    }

    #[test]
    fn an_order_line_crosses_a_constant_frequency_at_60_f_over_the_order() {
        let c = crossings(
            &[nat(54.4)],
            &[Excitation::order(1.0), Excitation::order(2.0)],
            [1420.0, 1500.0],
            3000.0,
            API_684_MARGIN,
        );
        // Order 1 crosses at 3264 rpm (beyond the diagram), order 2 at 1632 rpm.
        assert_eq!(c.len(), 1);
        let n = c[0].speed_rpm.unwrap();
        assert!((n - 60.0 * 54.4 / 2.0).abs() < 1e-9, "{n}");
        // 1632 rpm is 8.8 % above 1500 rpm: below the 10 % of API 684.
        assert!((c[0].margin - (1632.0 - 1500.0) / 1500.0).abs() < 1e-12);
        assert!(!c[0].pass);
    }

    #[test]
    fn twice_slip_frequency_falls_to_zero_at_synchronous_speed() {
        let e = Excitation::twice_slip(50.0, 2);
        assert!(e.at(1500.0).abs() < 1e-12);
        assert!((e.at(1420.0) - 2.0 * 50.0 * (80.0 / 1500.0)).abs() < 1e-12);
        // It meets 40 Hz where 2 (50 - 2 n / 60) = 40: n = 900 rpm.
        let c = crossings(&[nat(40.0)], &[e], [1420.0, 1500.0], 1800.0, 0.1);
        let n = c[0].speed_rpm.unwrap();
        assert!((n - 900.0).abs() < 1e-9, "{n}");
        assert!((c[0].margin - 520.0 / 1420.0).abs() < 1e-12 && c[0].pass);
    }

    #[test]
    fn constant_lines_are_checked_by_their_frequency_separation() {
        let c = crossings(
            &[nat(54.4), nat(112.7)],
            &[Excitation::supply(1, 50.0), Excitation::supply(2, 50.0)],
            [1420.0, 1500.0],
            1800.0,
            0.1,
        );
        let m: Vec<(f64, bool)> = c.iter().map(|x| (x.margin, x.pass)).collect();
        // 54.4 vs 50: 8.8 % (fail); 112.7 vs 50: 125 %; 54.4 vs 100: 45.6 %; 112.7 vs 100: 12.7 %.
        let want = [
            (4.4 / 50.0, false),
            (62.7 / 50.0, true),
            (45.6 / 100.0, true),
            (12.7 / 100.0, true),
        ];
        for ((got, pass), (w, p)) in m.iter().zip(want) {
            assert!(
                (got - w).abs() < 1e-12 && *pass == p,
                "{got} {pass} vs {w} {p}"
            );
        }
        assert!(c.iter().all(|x| x.speed_rpm.is_none()));
    }

    #[test]
    fn inside_the_operating_range_the_margin_is_zero() {
        assert_eq!(speed_margin(1450.0, [1420.0, 1500.0]), 0.0);
        assert!((speed_margin(1278.0, [1420.0, 1500.0]) - 0.1).abs() < 1e-12);
    }
}
