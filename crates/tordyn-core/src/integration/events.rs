//! Event location inside a step (stick and break-away of the rings) and the periodicity test
//! of steady-state runs.

use super::stepper::{Problem, Ring, State};
use super::types::TimeHistory;

/// Whether the last `period` samples of every watched sensor repeat the `period` before them.
pub(super) fn periodic(
    history: &TimeHistory,
    watched: &[bool],
    period: usize,
    tolerance: f64,
) -> bool {
    history
        .sensors
        .iter()
        .zip(watched)
        .filter(|(_, w)| **w)
        .all(|((_, y), _)| {
            if y.len() < 2 * period + 1 {
                return false;
            }
            let n = y.len();
            let last = &y[n - period..];
            let before = &y[n - 2 * period..n - period];
            let scale = last
                .iter()
                .fold(0.0f64, |a, v| a.max(v.abs()))
                .max(f64::MIN_POSITIVE);
            last.iter()
                .zip(before)
                .all(|(a, b)| (a - b).abs() <= tolerance * scale)
        })
}

/// Fraction theta in (0, 1] of the step h at which ring k's event function reaches zero
/// (Illinois regula falsi on the sub-step length).
pub(super) fn locate(p: &Problem, x: &State, h: f64, k: usize) -> Option<f64> {
    let g = |theta: f64| -> Option<f64> {
        let st = p.step(x, theta * h)?;
        let hold = if st.next.rings[k] == Ring::Stuck {
            p.holding_torques(&st.next)
        } else {
            None
        };
        Some(p.event_value(&st.next, k, &hold))
    };
    let (mut a, mut b) = (0.0, 1.0);
    let hold0 = if x.rings[k] == Ring::Stuck {
        p.holding_torques(x)
    } else {
        None
    };
    let mut ga = p.event_value(x, k, &hold0);
    let mut gb = g(1.0)?;
    if ga <= 0.0 {
        return Some(1e-9);
    }
    let mut side = 0;
    for _ in 0..60 {
        let c = (a * gb - b * ga) / (gb - ga);
        let c = if c.is_finite() && c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        };
        let gc = g(c)?;
        if gc > 0.0 {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
        if b - a < 1e-12 {
            break;
        }
    }
    Some(b.max(1e-9))
}
