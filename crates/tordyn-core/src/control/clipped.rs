//! Clipped-optimal semi-active control (physics-notes §6.1; Dyke, Spencer, Sain and Carlson
//! 1996): the desired damper torque from the LQR on the linear model, clipped to what a
//! dissipative MR damper can give at the present slip, and the coil current that gives it by
//! inverting the Bingham law (paper eq. 2.1) through the damper's characteristic.
//!
//! With slip `s = Omega_shaft - Omega_ring`, the damper torque on the shaft is
//! `M_D = -(M_F(i) + d(i) |s|) sgn(s)`: its power `M_D s` is never positive. A desired torque
//! `M*` is realizable only if `M* s <= 0` and `|M*|` lies between the 0 A and the i_max
//! torques at that slip; otherwise the nearest realizable torque is taken (0 A for a torque
//! that would push the ring, i_max beyond the top). `g(i) = M_F(i) + d(i) |s|` is
//! piecewise linear on the characteristic's current grid (both tables interpolate linearly on
//! it), so its inverse on each segment is exact.

use crate::damper::characteristic::{Characteristic, CharacteristicError};

use super::lqr::Lqr;

/// How a desired torque was realized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clip {
    /// Realizable as asked.
    None,
    /// It would inject energy (`M* s > 0`): the damper gives its least torque (0 A).
    WouldInject,
    /// Dissipative but below the 0 A torque at this slip: 0 A.
    BelowPassive,
    /// Beyond the i_max torque at this slip: i_max.
    AboveMaximum,
}

/// A realized damper command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realized {
    /// Coil current set-point, A.
    pub current_a: f64,
    /// The torque on the shaft at that current and slip, N m (`-g(i) sgn(s)`; during stick,
    /// the desired torque within the breakaway limit).
    pub torque_nm: f64,
    pub clip: Clip,
}

/// Why a command could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClipError {
    #[error(
        "the desired torque ({torque_nm} N m) and the slip ({slip_rad_s} rad/s) must be finite"
    )]
    NotFinite { torque_nm: f64, slip_rad_s: f64 },
    #[error("the characteristic `{0}` does not rise with the current (M_F(i) + d(i) |slip| must be non-decreasing to be inverted)")]
    NotMonotone(String),
    #[error(transparent)]
    Characteristic(#[from] CharacteristicError),
}

/// Largest admissible current of the characteristic, A (the table's end, or `max_current_a`
/// when it extrapolates), as [`Characteristic`] admits.
pub fn max_current_a(characteristic: &Characteristic) -> f64 {
    let t = characteristic.table;
    let top = t.current_a[t.current_a.len() - 1];
    if t.extrapolate {
        t.max_current_a
    } else {
        top.min(t.max_current_a)
    }
}

/// `g(i) = M_F(i) + d(i) |s|`, N m.
fn torque_magnitude(
    characteristic: &Characteristic,
    current_a: f64,
    slip_abs: f64,
) -> Result<f64, CharacteristicError> {
    Ok(characteristic.friction_torque_nm(current_a)?.value
        + characteristic.viscous_damping_nms_per_rad(current_a)?.value * slip_abs)
}

/// The current in `[0, i_max]` with `g(i) = target` (the lowest on a flat part), `target`
/// between `g(0)` and `g(i_max)`. `slip_abs = 0` inverts M_F alone. Walks the grid
/// `0, table currents below i_max, i_max` without collecting it: no allocation (the
/// strategies call it at every sample).
fn invert(characteristic: &Characteristic, target: f64, slip_abs: f64) -> Result<f64, ClipError> {
    let t = characteristic.table;
    let top = max_current_a(characteristic);
    // Below the table the characteristic holds its first point: flat from 0 A.
    let start = (t.current_a[0] > 0.0).then_some(0.0);
    let grid = start
        .into_iter()
        .chain(t.current_a.iter().copied().filter(|&i| i < top))
        .chain(std::iter::once(top));
    let mut previous: Option<(f64, f64)> = None;
    let mut found: Option<f64> = None;
    for i in grid {
        let g = torque_magnitude(characteristic, i, slip_abs)?;
        if let Some((i0, g0)) = previous {
            if g < g0 {
                return Err(ClipError::NotMonotone(t.name.clone()));
            }
            if found.is_none() && target <= g {
                let frac = if g > g0 {
                    ((target - g0) / (g - g0)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                found = Some(i0 + frac * (i - i0));
            }
        }
        previous = Some((i, g));
    }
    Ok(found.unwrap_or(top))
}

/// The realizable torque nearest to `desired_torque_nm` (on the shaft) at the slip
/// `slip_rad_s` and the current that gives it (see the module doc). At zero slip (stick) the
/// damper transmits whatever holds the ring up to its breakaway torque M_F(i): the current is
/// the lowest whose M_F covers `|M*|` (clipped to `[M_F(0), M_F(i_max)]`) and the power is
/// zero either way.
pub fn clipped_command(
    characteristic: &Characteristic,
    desired_torque_nm: f64,
    slip_rad_s: f64,
) -> Result<Realized, ClipError> {
    if !desired_torque_nm.is_finite() || !slip_rad_s.is_finite() {
        return Err(ClipError::NotFinite {
            torque_nm: desired_torque_nm,
            slip_rad_s,
        });
    }
    let i_max = max_current_a(characteristic);
    let slip_abs = slip_rad_s.abs();
    let g_min = torque_magnitude(characteristic, 0.0, slip_abs)?;
    let g_max = torque_magnitude(characteristic, i_max, slip_abs)?;
    let want = desired_torque_nm.abs();
    if slip_rad_s == 0.0 {
        let held = want.min(g_max);
        let clip = if want > g_max {
            Clip::AboveMaximum
        } else {
            Clip::None
        };
        let current_a = invert(characteristic, held.max(g_min), 0.0)?;
        return Ok(Realized {
            current_a,
            torque_nm: held.copysign(desired_torque_nm),
            clip,
        });
    }
    // The direction a dissipative damper can push the shaft: against the slip.
    let sign = -slip_rad_s.signum();
    let (magnitude, clip) = if desired_torque_nm * slip_rad_s > 0.0 {
        (g_min, Clip::WouldInject)
    } else if want < g_min {
        (g_min, Clip::BelowPassive)
    } else if want > g_max {
        (g_max, Clip::AboveMaximum)
    } else {
        (want, Clip::None)
    };
    let current_a = match clip {
        Clip::WouldInject | Clip::BelowPassive => 0.0,
        Clip::AboveMaximum => i_max,
        Clip::None => invert(characteristic, magnitude, slip_abs)?,
    };
    Ok(Realized {
        current_a,
        torque_nm: sign * torque_magnitude(characteristic, current_a, slip_abs)?,
        clip,
    })
}

/// Desired damper torques (on the shaft, N m) from the LQR: `M*_j = -d_j s_j + u_j` with
/// `u = -K x` (the LQR input acts on top of the viscous `d_j` its model was linearized at)
/// for the state estimate `estimate` and slip estimates `slip_rad_s`. Writes into `out`; no
/// allocation. Lengths: `estimate` = K's columns, the others = K's rows (else an error).
pub fn desired_torques(
    lqr: &Lqr,
    model_d_nms_per_rad: &[f64],
    estimate: &[f64],
    slip_rad_s: &[f64],
    out: &mut [f64],
) -> Result<(), DesiredTorqueError> {
    let k = &lqr.gain;
    let (m, n) = (k.nrows(), k.ncols());
    if estimate.len() != n
        || slip_rad_s.len() != m
        || model_d_nms_per_rad.len() != m
        || out.len() != m
    {
        return Err(DesiredTorqueError {
            inputs: m,
            states: n,
        });
    }
    for (j, o) in out.iter_mut().enumerate() {
        let u: f64 = (0..n).map(|i| k[(j, i)] * estimate[i]).sum();
        *o = -model_d_nms_per_rad[j] * slip_rad_s[j] - u;
    }
    Ok(())
}

/// Wrong lengths for [`desired_torques`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the regulator has {inputs} inputs and {states} states: d, slips and out need {inputs} values, the estimate {states}")]
pub struct DesiredTorqueError {
    pub inputs: usize,
    pub states: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::CurrentCharacteristic;

    /// The paper's RD-2087-01 (physics-notes §3), extrapolated to the admissible 1.5 A.
    fn rd_2087() -> CurrentCharacteristic {
        CurrentCharacteristic {
            name: "RD-2087-01".into(),
            current_a: vec![0.0, 0.5, 1.0],
            friction_torque_nm: vec![0.02, 0.23, 0.40],
            viscous_damping_nms_per_rad: vec![0.2, 0.25, 1.3],
            extrapolate: true,
            max_current_a: 1.5,
        }
    }

    #[test]
    fn torque_to_current_to_torque_round_trip() {
        let t = rd_2087();
        let c = Characteristic::new(&t);
        let mut worst = 0.0f64;
        for slip in [-30.0, -2.0, -0.01, 0.05, 1.0, 12.0] {
            let (g0, g1) = (
                torque_magnitude(&c, 0.0, f64::abs(slip)).unwrap(),
                torque_magnitude(&c, 1.5, f64::abs(slip)).unwrap(),
            );
            for k in 0..=50 {
                let want = -f64::signum(slip) * (g0 + (g1 - g0) * k as f64 / 50.0);
                let r = clipped_command(&c, want, slip).unwrap();
                // The ends may round to just outside the range: clipped there to itself.
                if k > 0 && k < 50 {
                    assert_eq!(r.clip, Clip::None, "{want} at {slip}");
                }
                assert!((0.0..=1.5).contains(&r.current_a));
                // Linear on each segment: the inverse is exact to rounding.
                worst = worst.max((r.torque_nm - want).abs() / want.abs());
            }
        }
        eprintln!("round trip torque -> current -> torque: worst relative {worst:.1e}");
        assert!(worst < 1e-14, "round trip {worst:.1e}");
        // A table point: 1 A at 2 rad/s gives 0.40 + 1.3 x 2 N m.
        let r = clipped_command(&c, -(0.40 + 2.6), 2.0).unwrap();
        assert!((r.current_a - 1.0).abs() < 1e-14, "{}", r.current_a);
    }

    #[test]
    fn clipping_cases() {
        let t = rd_2087();
        let c = Characteristic::new(&t);
        let slip = 2.0;
        // Pushing the ring (same sign as the slip): 0 A, the passive torque against the slip.
        let r = clipped_command(&c, 0.5, slip).unwrap();
        assert_eq!((r.clip, r.current_a), (Clip::WouldInject, 0.0));
        assert!((r.torque_nm + (0.02 + 0.2 * slip)).abs() < 1e-15);
        // Less than the 0 A torque: 0 A.
        let r = clipped_command(&c, -0.1, slip).unwrap();
        assert_eq!((r.clip, r.current_a), (Clip::BelowPassive, 0.0));
        // More than the 1.5 A torque (extrapolated: M_F 0.57, d 2.35): 1.5 A.
        let r = clipped_command(&c, -50.0, slip).unwrap();
        assert_eq!((r.clip, r.current_a), (Clip::AboveMaximum, 1.5));
        assert!(
            (r.torque_nm + (0.57 + 2.35 * slip)).abs() < 1e-13,
            "{}",
            r.torque_nm
        );
        // Stick: the breakaway torque covers |M*| with the lowest current, either sign.
        let r = clipped_command(&c, 0.23, 0.0).unwrap();
        assert!((r.current_a - 0.5).abs() < 1e-14 && r.torque_nm == 0.23);
        let r = clipped_command(&c, -3.0, 0.0).unwrap();
        assert_eq!(r.clip, Clip::AboveMaximum);
        assert!((r.torque_nm + 0.57).abs() < 1e-14 && r.current_a == 1.5);
        assert!(clipped_command(&c, f64::NAN, 1.0).is_err());
    }

    #[test]
    fn the_damper_never_injects_energy() {
        let t = rd_2087();
        let c = Characteristic::new(&t);
        let mut checked = 0;
        for a in -40..=40 {
            for b in -40..=40 {
                let want = 0.25 * a as f64;
                let slip = 0.1 * b as f64 * f64::abs(b as f64);
                let r = clipped_command(&c, want, slip).unwrap();
                // Power into the damper's two bodies: M_D s <= 0, strictly when slipping.
                assert!(r.torque_nm * slip <= 0.0, "{want} at {slip}: {r:?}");
                if slip != 0.0 {
                    assert!(r.torque_nm * slip < 0.0);
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 81 * 81);
    }
}
