//! Current characteristic of an MR damper (paper Fig. 4): friction torque M_F(i) and viscous
//! coefficient d(i) by monotone piecewise-linear interpolation of the file's table, with
//! extrapolation only where the file allows it, and flagged.
//!
//! Piecewise linear is the monotone interpolant with no overshoot between points: a
//! quadratic through the paper's three d points dips below d(0) (physics-notes §3).

use serde::Serialize;

use crate::limits::readable;
use crate::model::CurrentCharacteristic;

/// A value read off a characteristic, with whether it needed extrapolation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interpolated {
    pub value: f64,
    /// True when the current lies beyond the table (allowed by `extrapolate = true`).
    pub extrapolated: bool,
}

/// Why a characteristic could not be evaluated or inverted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CharacteristicError {
    #[error("current {} A lies outside what `{name}` admits ({} to {} A{})", readable(*current_a), readable(*min_a), readable(*max_a), if *can_widen { "; set extrapolate = true and max_current_a in the file to widen it" } else { "" })]
    OutOfTable {
        name: String,
        current_a: f64,
        min_a: f64,
        /// The largest admissible current: the table's end, or `max_current_a` when
        /// extrapolating.
        max_a: f64,
        /// Whether the file could widen the range (it does not extrapolate yet).
        can_widen: bool,
    },
    #[error("d = {} N m s/rad lies outside what `{name}` can realize ({} to {} N m s/rad)", readable(*d_nms_per_rad), readable(*min), readable(*max))]
    Unrealizable {
        name: String,
        d_nms_per_rad: f64,
        min: f64,
        max: f64,
    },
}

/// Evaluation of a [`CurrentCharacteristic`].
#[derive(Debug, Clone, Copy)]
pub struct Characteristic<'a> {
    pub table: &'a CurrentCharacteristic,
}

impl<'a> Characteristic<'a> {
    pub fn new(table: &'a CurrentCharacteristic) -> Self {
        Characteristic { table }
    }

    /// The largest current the characteristic admits, A: `max_current_a` when extrapolating,
    /// else the table's last current (or `max_current_a` if lower).
    pub fn max_admissible_current_a(&self) -> f64 {
        let xs = &self.table.current_a;
        let hi = xs[xs.len() - 1];
        if self.table.extrapolate {
            self.table.max_current_a
        } else {
            hi.min(self.table.max_current_a)
        }
    }

    /// The viscous coefficients the characteristic realizes, N m s/rad: from d at its lowest
    /// current to d at [`Self::max_admissible_current_a`] (d(i) is monotone).
    pub fn damping_range_nms_per_rad(&self) -> (f64, f64) {
        let ys = &self.table.viscous_damping_nms_per_rad;
        let top = self
            .viscous_damping_nms_per_rad(self.max_admissible_current_a())
            .map_or(ys[ys.len() - 1], |v| v.value);
        (ys[0], top.max(ys[0]))
    }

    fn eval(&self, ys: &[f64], current_a: f64) -> Result<Interpolated, CharacteristicError> {
        let xs = &self.table.current_a;
        let (lo, hi) = (xs[0], xs[xs.len() - 1]);
        let outside = current_a < lo || current_a > hi;
        let max_a = self.max_admissible_current_a();
        // A NaN or negative current is never admissible: a coil current is a magnitude and the
        // characteristic is defined from 0 A up.
        if !(current_a >= 0.0 && current_a <= max_a) || (outside && !self.table.extrapolate) {
            return Err(CharacteristicError::OutOfTable {
                name: self.table.name.clone(),
                current_a,
                min_a: lo,
                max_a,
                can_widen: !self.table.extrapolate,
            });
        }
        if xs.len() == 1 {
            return Ok(Interpolated {
                value: ys[0],
                extrapolated: outside,
            });
        }
        let i = match xs.iter().position(|&x| x >= current_a) {
            Some(0) => 0,
            Some(i) => i - 1,
            None => xs.len() - 2,
        };
        let t = (current_a - xs[i]) / (xs[i + 1] - xs[i]);
        // Below the table extrapolation would run to negative values: hold the first point.
        let value = if current_a < lo {
            ys[0]
        } else {
            (ys[i] + t * (ys[i + 1] - ys[i])).max(0.0)
        };
        Ok(Interpolated {
            value,
            extrapolated: outside,
        })
    }

    /// Friction torque M_F(i), N m.
    pub fn friction_torque_nm(&self, current_a: f64) -> Result<Interpolated, CharacteristicError> {
        self.eval(&self.table.friction_torque_nm, current_a)
    }

    /// Viscous coefficient d(i), N m s/rad.
    pub fn viscous_damping_nms_per_rad(
        &self,
        current_a: f64,
    ) -> Result<Interpolated, CharacteristicError> {
        self.eval(&self.table.viscous_damping_nms_per_rad, current_a)
    }

    /// The current realizing `d` (inverse of d(i), the lowest such current on a flat part).
    pub fn current_for_damping(
        &self,
        d_nms_per_rad: f64,
    ) -> Result<Interpolated, CharacteristicError> {
        let xs = &self.table.current_a;
        let ys = &self.table.viscous_damping_nms_per_rad;
        let top = if self.table.extrapolate {
            self.table.max_current_a.max(xs[xs.len() - 1])
        } else {
            xs[xs.len() - 1]
        };
        let d_top = self
            .viscous_damping_nms_per_rad(top)
            .map(|v| v.value)
            .unwrap_or(ys[ys.len() - 1]);
        let unrealizable = || CharacteristicError::Unrealizable {
            name: self.table.name.clone(),
            d_nms_per_rad,
            min: ys[0],
            max: d_top,
        };
        if d_nms_per_rad < ys[0] || d_nms_per_rad > d_top {
            return Err(unrealizable());
        }
        let mut grid: Vec<f64> = xs.clone();
        if top > xs[xs.len() - 1] {
            grid.push(top);
        }
        let at = |i: f64| {
            self.viscous_damping_nms_per_rad(i)
                .map(|v| v.value)
                .unwrap_or(f64::NAN)
        };
        for w in grid.windows(2) {
            let (d0, d1) = (at(w[0]), at(w[1]));
            if d_nms_per_rad >= d0 && d_nms_per_rad <= d1 {
                let t = if d1 > d0 {
                    (d_nms_per_rad - d0) / (d1 - d0)
                } else {
                    0.0
                };
                let current = w[0] + t * (w[1] - w[0]);
                return Ok(Interpolated {
                    value: current,
                    extrapolated: current > xs[xs.len() - 1],
                });
            }
        }
        Err(unrealizable())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rd_2087(extrapolate: bool) -> CurrentCharacteristic {
        CurrentCharacteristic {
            name: "RD-2087-01".into(),
            current_a: vec![0.0, 0.5, 1.0],
            friction_torque_nm: vec![0.02, 0.23, 0.40],
            viscous_damping_nms_per_rad: vec![0.2, 0.25, 1.3],
            extrapolate,
            max_current_a: if extrapolate { 2.0 } else { 1.0 },
        }
    }

    #[test]
    fn table_points_are_reproduced_and_interpolation_is_monotone() {
        let t = rd_2087(false);
        let c = Characteristic::new(&t);
        assert_eq!(c.viscous_damping_nms_per_rad(0.5).unwrap().value, 0.25);
        assert_eq!(c.friction_torque_nm(1.0).unwrap().value, 0.40);
        let mut last = 0.0;
        for k in 0..=100 {
            let d = c.viscous_damping_nms_per_rad(k as f64 * 0.01).unwrap();
            assert!(d.value >= last && !d.extrapolated);
            assert!(d.value >= 0.2, "never below d(0), unlike a quadratic fit");
            last = d.value;
        }
    }

    #[test]
    fn extrapolation_only_where_allowed_and_flagged() {
        let strict = rd_2087(false);
        assert!(matches!(
            Characteristic::new(&strict).viscous_damping_nms_per_rad(1.5),
            Err(CharacteristicError::OutOfTable { .. })
        ));
        let loose = rd_2087(true);
        let d = Characteristic::new(&loose)
            .viscous_damping_nms_per_rad(1.5)
            .unwrap();
        assert!(d.extrapolated);
        assert!((d.value - (1.3 + 0.5 * (1.3 - 0.25) / 0.5)).abs() < 1e-12);
    }

    #[test]
    fn nan_negative_and_too_large_currents_are_refused_even_when_extrapolating() {
        for extrapolate in [false, true] {
            let t = rd_2087(extrapolate);
            let c = Characteristic::new(&t);
            for i in [f64::NAN, -0.1, -1e-300, 2.5, f64::INFINITY] {
                for r in [c.friction_torque_nm(i), c.viscous_damping_nms_per_rad(i)] {
                    assert!(
                        matches!(r, Err(CharacteristicError::OutOfTable { .. })),
                        "{i} A with extrapolate = {extrapolate} gave {r:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_refusal_says_whether_the_file_can_widen_the_range() {
        for extrapolate in [false, true] {
            let t = rd_2087(extrapolate);
            match Characteristic::new(&t).friction_torque_nm(2.5) {
                Err(CharacteristicError::OutOfTable { can_widen, .. }) => {
                    assert_eq!(can_widen, !extrapolate, "extrapolate = {extrapolate}")
                }
                other => panic!("2.5 A accepted: {other:?}"),
            }
        }
    }

    #[test]
    fn beyond_the_table_the_last_segment_continues_and_below_it_the_first_point_holds() {
        // Five points, so the last segment (1 -> 2 A, index len - 2 = 3) is not the one at
        // len / 2 = 2, as it is for three or four points.
        let t = CurrentCharacteristic {
            name: "five".into(),
            current_a: vec![0.2, 0.5, 0.8, 1.0, 2.0],
            friction_torque_nm: vec![0.05, 0.2, 0.3, 0.4, 0.9],
            viscous_damping_nms_per_rad: vec![0.3, 0.4, 0.5, 0.6, 1.6],
            extrapolate: true,
            max_current_a: 3.0,
        };
        let c = Characteristic::new(&t);
        let above = c.viscous_damping_nms_per_rad(2.5).unwrap();
        assert!(above.extrapolated);
        assert!((above.value - (1.6 + 0.5 * (1.6 - 0.6) / 1.0)).abs() < 1e-12);
        // A library-built table may start above 0 A: below it the first value holds rather
        // than a line running towards negative damping.
        let below = c.viscous_damping_nms_per_rad(0.1).unwrap();
        assert!(below.extrapolated);
        assert_eq!(below.value, 0.3);
    }

    #[test]
    fn current_for_damping_inverts_d_of_i() {
        let t = rd_2087(true);
        let c = Characteristic::new(&t);
        for i in [0.1, 0.5, 0.77, 1.0, 1.4] {
            let d = c.viscous_damping_nms_per_rad(i).unwrap().value;
            let back = c.current_for_damping(d).unwrap();
            assert!(
                (back.value - i).abs() < 1e-12,
                "{i} -> {d} -> {}",
                back.value
            );
            assert_eq!(back.extrapolated, i > 1.0);
        }
        assert!(matches!(
            c.current_for_damping(0.1),
            Err(CharacteristicError::Unrealizable { .. })
        ));
    }

    #[test]
    fn on_a_flat_part_the_lowest_current_realizes_d() {
        // d stays at 0.2 up to 0.5 A (the fluid's viscosity before the field takes hold).
        let t = CurrentCharacteristic {
            name: "flat".into(),
            current_a: vec![0.0, 0.5, 1.0],
            friction_torque_nm: vec![0.0, 0.1, 0.4],
            viscous_damping_nms_per_rad: vec![0.2, 0.2, 1.0],
            extrapolate: false,
            max_current_a: 1.0,
        };
        let c = Characteristic::new(&t);
        let i = c.current_for_damping(0.2).unwrap();
        assert_eq!(i.value, 0.0, "{i:?}");
        let i = c.current_for_damping(0.6).unwrap();
        assert!((i.value - 0.75).abs() < 1e-12, "{i:?}");
    }

    #[test]
    fn current_for_damping_reaches_both_ends_of_the_range_exactly() {
        for extrapolate in [false, true] {
            let t = rd_2087(extrapolate);
            let c = Characteristic::new(&t);
            let top = t.max_current_a;
            let d_top = c.viscous_damping_nms_per_rad(top).unwrap().value;
            // d(0) is realized by 0 A and the largest d by the largest admissible current.
            assert_eq!(c.current_for_damping(0.2).unwrap().value, 0.0);
            let at_top = c.current_for_damping(d_top).unwrap();
            assert!((at_top.value - top).abs() < 1e-12, "{at_top:?}");
            assert_eq!(at_top.extrapolated, extrapolate);
            for beyond in [d_top * (1.0 + 1e-9), 0.2 * (1.0 - 1e-9)] {
                assert!(matches!(
                    c.current_for_damping(beyond),
                    Err(CharacteristicError::Unrealizable { .. })
                ));
            }
        }
    }
}
