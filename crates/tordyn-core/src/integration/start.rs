//! Initial states of a run: at rest, in the linear harmonic steady state, or in steady
//! operation at the motors' operating speed.

use num_complex::Complex64;

use super::stepper::{Problem, State};
use super::structure::LinearStructure;
use super::types::{SimError, Start};
use crate::model::StationId;
use crate::signal::excitation::TimeFunction;

/// Set `x` (at rest on entry) to the start `start` asks for.
pub(super) fn initial_state(p: &Problem, x: &mut State, start: Start) -> Result<(), SimError> {
    let (speed, harmonic_hz) = match start {
        Start::Rest => return Ok(()),
        Start::Harmonic { frequency_hz } => (None, Some(frequency_hz)),
        Start::Operating {
            speed_rad_s,
            frequency_hz,
        } => (Some(speed_rad_s), frequency_hz),
    };
    if let Some(frequency_hz) = harmonic_hz {
        harmonic_state(p, x, frequency_hz)?;
    }
    if let Some(speed) = speed {
        operating_state(p, x, speed)?;
    }
    Ok(())
}

/// Add the uniform rotation at `speed`, the static twist under the mean torques, and put the
/// drives' electrical states in their steady state at that speed.
fn operating_state(p: &Problem, x: &mut State, speed: f64) -> Result<(), SimError> {
    let s = p.s;
    let u = s.uniform_rotation().ok_or(SimError::Grounded)?;
    let n = s.dofs();
    for (j, d) in p.drives.iter().enumerate() {
        x.e[j] = crate::motor::drive::states(&d.source.steady_states(speed, 0.0));
    }
    // Mean torques: drives at their steady torque, excitations at their means, minus the
    // external damping of the rotation. K q = f has a solution when they balance (the
    // operating point); (M + B K) x = f with B large gives q = B x to 1 / (B omega_1^2).
    let mut f = vec![0.0; n];
    for d in p.drives {
        s.add_torque(d.station, d.source.steady_torque_nm(speed), &mut f);
    }
    for e in p.excitations {
        s.add_torque(e.station, e.torque.mean_nm(), &mut f);
    }
    let cu = s.mul_damping(&u);
    for i in 0..n {
        f[i] -= speed * cu[i];
    }
    const B: f64 = 1e6;
    let twist = s
        .solve(0.0, B, &vec![0.0; p.j.len()], &f)
        .ok_or(SimError::Start)?;
    for i in 0..n {
        x.q[i] += B * twist[i];
        x.v[i] += speed * u[i];
    }
    for w in &mut x.w {
        *w += speed;
    }
    Ok(())
}

/// The linear harmonic state at `frequency_hz` of the excitations' harmonic parts.
fn harmonic_state(p: &Problem, x: &mut State, frequency_hz: f64) -> Result<(), SimError> {
    let structure = p.s;
    let nd = p.j.len();
    let w = 2.0 * std::f64::consts::PI * frequency_hz;
    // A sin(w t + phi) = Re(-i A e^{i phi} e^{i w t}).
    let harmonic_part = |station: StationId, f: &TimeFunction| match *f {
        TimeFunction::Harmonic {
            amplitude_nm,
            frequency_hz: fh,
            phase_rad,
            ..
        } if (fh - frequency_hz).abs() <= 1e-12 * fh.max(1.0) => Some((
            station,
            Complex64::new(0.0, -amplitude_nm) * Complex64::from_polar(1.0, phase_rad),
        )),
        _ => None,
    };
    let mut loads: Vec<(StationId, Complex64)> = p
        .excitations
        .iter()
        .filter_map(|e| harmonic_part(e.station, &e.torque))
        .collect();
    for d in p.drives {
        if let crate::motor::TorqueSource::FieldOriented { control, .. } = &d.source {
            loads.extend(harmonic_part(d.station, &control.reference));
        }
    }
    // If the rings locked to their stations would need less than M_F to follow them, the
    // steady state has them stuck: start from the locked linear state (the viscous one
    // would leave a transient that the lightly damped locked train sheds only slowly).
    let locked = structure
        .harmonic(w, &loads, &vec![1e12; nd])
        .ok_or(SimError::Start)?;
    let holds = nd > 0
        && (0..nd).all(|k| {
            let theta = at_damper_complex(structure, k, &locked.0);
            p.mf[k] > 0.0 && p.j[k] * w * w * theta.norm() < p.mf[k]
        });
    let (qs, rings) = if holds {
        locked
    } else {
        equivalent_linear(structure, w, &loads, &p.mf, &p.d).ok_or(SimError::Start)?
    };
    x.q = qs.iter().map(|z| z.re).collect();
    x.v = qs.iter().map(|z| (Complex64::new(0.0, w) * z).re).collect();
    x.w = if holds {
        (0..nd).map(|k| structure.at_damper(k, &x.v)).collect()
    } else {
        rings
            .iter()
            .map(|z| (Complex64::new(0.0, w) * z).re)
            .collect()
    };
    Ok(())
}

/// The harmonic state with each ring's friction replaced by its describing-function viscous
/// equivalent `d_eq = 4 M_F / (pi omega |Theta_s - Theta_r|)` (harmonic balance of a Coulomb
/// torque), found by a damped fixed-point iteration: a start much closer to the stick-slip
/// steady state than the friction-free one.
fn equivalent_linear(
    s: &dyn LinearStructure,
    w: f64,
    loads: &[(StationId, Complex64)],
    mf: &[f64],
    d: &[f64],
) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
    let mut d_eq = d.to_vec();
    let mut state = s.harmonic(w, loads, &d_eq)?;
    if mf.iter().all(|&m| m == 0.0) {
        return Some(state);
    }
    for _ in 0..30 {
        let next: Vec<f64> = (0..d.len())
            .map(|k| {
                let station = at_damper_complex(s, k, &state.0);
                let relative = (station - state.1[k]).norm();
                if relative > 0.0 {
                    d[k] + 4.0 * mf[k] / (std::f64::consts::PI * w * relative)
                } else {
                    d[k]
                }
            })
            .map(|v| v.min(1e6))
            .collect();
        let change = next
            .iter()
            .zip(&d_eq)
            .fold(0.0f64, |a, (n, o)| a.max((n - o).abs() / o.max(1e-12)));
        d_eq = d_eq.iter().zip(&next).map(|(o, n)| 0.5 * (o + n)).collect();
        state = s.harmonic(w, loads, &d_eq)?;
        if change < 1e-6 {
            break;
        }
    }
    Some(state)
}

/// `b_k^T z` for complex coordinates.
fn at_damper_complex(s: &dyn LinearStructure, k: usize, z: &[Complex64]) -> Complex64 {
    let re: Vec<f64> = z.iter().map(|c| c.re).collect();
    let im: Vec<f64> = z.iter().map(|c| c.im).collect();
    Complex64::new(s.at_damper(k, &re), s.at_damper(k, &im))
}
