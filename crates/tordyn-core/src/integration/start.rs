//! Initial states of a run: at rest, in the linear harmonic steady state, or in steady
//! operation at the motors' operating speed.

use num_complex::Complex64;

use super::stepper::{Problem, State};
use super::structure::LinearStructure;
use super::types::{SimError, Start};
use crate::model::StationId;
use crate::signal::excitation::TimeFunction;

/// The warping bound of a run: a steady-state run (a sweep point) accepts half its own
/// tolerance, so that the step's warping cannot move its amplitudes beyond what it reports;
/// any other run [`WARPING_SHIFT_BOUND`].
pub(super) fn warping_bound(steady: Option<&super::types::SteadyState>) -> f64 {
    steady.map_or(WARPING_SHIFT_BOUND, |s| {
        (0.5 * s.tolerance).min(WARPING_SHIFT_BOUND)
    })
}

/// Set `x` (at rest on entry) to the start `start` asks for; `bound` is the run's
/// [`warping_bound`], held at each of `sensors` too when given
/// ([`super::types::SteadyState::sensor_warping`]).
pub(super) fn initial_state(
    p: &Problem,
    x: &mut State,
    start: Start,
    bound: f64,
    sensors: Option<&[crate::model::SensorKind]>,
) -> Result<(), SimError> {
    let (speed, harmonic_hz) = match start {
        Start::Rest => return Ok(()),
        Start::Harmonic { frequency_hz } => (None, Some(frequency_hz)),
        Start::Operating {
            speed_rad_s,
            frequency_hz,
        } => (Some(speed_rad_s), frequency_hz),
    };
    let electrical = match harmonic_hz {
        Some(frequency_hz) => harmonic_state(p, x, frequency_hz, speed, bound, sensors)?,
        None => Vec::new(),
    };
    if let Some(speed) = speed {
        operating_state(p, x, speed)?;
        // The machines' electrical oscillation about their steady states (after them: the
        // operating state sets the steady part).
        for (e, part) in x.e.iter_mut().zip(&electrical) {
            for (ek, pk) in e.iter_mut().zip(part) {
                *ek += pk;
            }
        }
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

/// The frequency at which the continuous harmonic response equals the periodic solution of the
/// trapezoidal rule with step `h_s` under a load of `omega_rad_s`: with phasors `y_n = Y z^n`,
/// `z = e^{j omega h}`, the rule `y_{n+1} - y_n = h/2 (y'_{n+1} + y'_n)` makes the derivative
/// `(2/h)(z - 1)/(z + 1) = j (2/h) tan(omega h / 2)` times the phasor (Tustin's warping), and
/// the load is sampled exactly at the step ends. Starting from the continuous state instead
/// leaves a transient of relative size ~(omega h)^2 / (12 zeta) that a lightly damped locked
/// train sheds only over a hundred load periods.
pub(super) fn discrete_frequency(omega_rad_s: f64, h_s: f64) -> f64 {
    let half = 0.5 * omega_rad_s * h_s;
    // Below the step's Nyquist limit (omega h < pi) tan is finite and increasing.
    if half > 0.0 && half < std::f64::consts::FRAC_PI_2 {
        2.0 / h_s * half.tan()
    } else {
        omega_rad_s
    }
}

/// Largest relative change of the linear steady state between the load frequency and its warped
/// image ([`discrete_frequency`]) that a run which is not a steady-state point accepts: the lab
/// rig at 128 steps per period moves by at most 6.4e-3 (at its 0 A resonance); an undamped
/// resonance at the load frequency moves by ~1 (the continuous state is unbounded, the step's
/// is not). A steady-state point accepts half its tolerance ([`warping_bound`]).
pub(crate) const WARPING_SHIFT_BOUND: f64 = 0.05;

/// The linear harmonic state at `frequency_hz` of the excitations' harmonic parts: the periodic
/// solution of the trapezoidal steps ([`discrete_frequency`]), so that a linear run starts in
/// its own steady state.
///
/// With the train turning at `speed` (an operating start), each speed-dependent machine takes
/// part through its small-signal impedance, and the returned phasor parts of its electrical
/// states (per drive, to add to the steady states) put it in its own steady oscillation too:
/// otherwise the electro-mechanical transient of the motor would take tens of load periods to
/// decay.
fn harmonic_state(
    p: &Problem,
    x: &mut State,
    frequency_hz: f64,
    speed: Option<f64>,
    bound: f64,
    sensors: Option<&[crate::model::SensorKind]>,
) -> Result<Vec<[f64; 4]>, SimError> {
    let continuous = 2.0 * std::f64::consts::PI * frequency_hz;
    let w = discrete_frequency(continuous, p.nominal_h);
    let discrete = linear_harmonic(p, w, frequency_hz, speed)?;
    // The continuous steady state exists (no undamped resonance at the load frequency) and the
    // step's warping moves it little: else the run's periodic solution is the step's artefact.
    let exact = linear_harmonic(p, continuous, frequency_hz, speed)?;
    let (num, den) = discrete
        .qs
        .iter()
        .zip(&exact.qs)
        .fold((0.0f64, 0.0f64), |(n, d), (a, b)| {
            (n + (a - b).norm_sqr(), d + a.norm_sqr())
        });
    let shift = (num / den.max(f64::MIN_POSITIVE)).sqrt();
    if !shift.is_finite() {
        // The continuous solve overflowed: the load frequency is an undamped resonance.
        return Err(SimError::Start);
    }
    if shift > bound {
        return Err(SimError::StepTooCoarse {
            frequency_hz,
            shift,
            bound,
            at_sensor: false,
        });
    }
    if let Some(kinds) = sensors {
        let at_sensors = sensor_shift(p.s, kinds, (&discrete.qs, w), (&exact.qs, continuous));
        if at_sensors > bound {
            return Err(SimError::StepTooCoarse {
                frequency_hz,
                shift: at_sensors,
                bound,
                at_sensor: true,
            });
        }
    }
    let Linear {
        qs,
        rings,
        holds,
        controlled,
        machines,
    } = discrete;
    let structure = p.s;
    let nd = p.j.len();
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
    let mut electrical = vec![[0.0; 4]; p.drives.len()];
    for (j, states, mean) in controlled {
        // The operating state sets the steady states at t = 0 (the reference's value there):
        // replaced by those at the mean plus the oscillation.
        let at_start = p.drives[j].source.steady_states(speed.unwrap_or(0.0), 0.0);
        for k in 0..4 {
            electrical[j][k] = mean[k] - at_start[k] + states[k].re;
        }
    }
    for (j, states) in machines {
        let speed = Complex64::new(0.0, w)
            * complex_of(&qs, |x| structure.at_station(p.drives[j].station, x));
        for (e, s) in electrical[j].iter_mut().zip(&states) {
            *e = (s * speed).re;
        }
    }
    Ok(electrical)
}

/// The largest relative difference between two harmonic states `(q, w)` read at `kinds` (angles
/// left out: a rotating train's angle is no amplitude), each relative to the second's reading.
fn sensor_shift(
    s: &dyn LinearStructure,
    kinds: &[crate::model::SensorKind],
    discrete: (&[Complex64], f64),
    exact: (&[Complex64], f64),
) -> f64 {
    let read = |kind: &crate::model::SensorKind, (qs, w): (&[Complex64], f64)| {
        let part = |f: fn(&Complex64) -> f64| -> f64 {
            let q: Vec<f64> = qs.iter().map(f).collect();
            let v: Vec<f64> = qs
                .iter()
                .map(|z| f(&(Complex64::new(0.0, w) * z)))
                .collect();
            s.sensor(kind, &q, &v)
        };
        Complex64::new(part(|z| z.re), part(|z| z.im))
    };
    kinds
        .iter()
        .filter(|k| !matches!(k, crate::model::SensorKind::Angle { .. }))
        .map(|k| {
            let (a, b) = (read(k, discrete), read(k, exact));
            (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max)
}

/// The linear harmonic state at `w` (the load's harmonic parts at `frequency_hz`), with the
/// machines' small-signal parts (see [`harmonic_state`]).
struct Linear {
    qs: Vec<Complex64>,
    rings: Vec<Complex64>,
    /// Whether the rings are locked to their stations.
    holds: bool,
    /// Torque-controlled drives: (index, state phasors, steady states at the mean reference).
    controlled: Vec<(usize, Vec<Complex64>, Vec<f64>)>,
    /// Speed-dependent drives: (index, state phasors per unit speed).
    machines: Vec<(usize, Vec<Complex64>)>,
}

fn linear_harmonic(
    p: &Problem,
    w: f64,
    frequency_hz: f64,
    speed: Option<f64>,
) -> Result<Linear, SimError> {
    let structure = p.s;
    let nd = p.j.len();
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
    // A torque-controlled machine gives its reference's harmonic through its current loops:
    // in steady operation with their lag and their states' oscillation, else as programmed.
    let mut controlled: Vec<(usize, Vec<Complex64>, Vec<f64>)> = Vec::new();
    for (j, d) in p.drives.iter().enumerate() {
        if let crate::motor::TorqueSource::FieldOriented { control, .. } = &d.source {
            let Some((station, reference)) = harmonic_part(d.station, &control.reference) else {
                continue;
            };
            match speed.and(d.source.reference_response_at(w)) {
                Some(r) => {
                    loads.push((station, r.torque_per_reference * reference));
                    let states = r.states.iter().map(|s| s * reference).collect();
                    controlled.push((j, states, r.mean_states));
                }
                None => loads.push((station, reference)),
            }
        }
    }
    let mut machines: Vec<(usize, Vec<Complex64>)> = Vec::new();
    let mut stations: Vec<(StationId, Complex64)> = Vec::new();
    if let Some(speed) = speed {
        for (j, d) in p.drives.iter().enumerate() {
            if !d.source.speed_dependent() {
                continue;
            }
            let r = d
                .source
                .speed_response_at(speed, w)
                .ok_or(SimError::Start)?;
            stations.push((d.station, -Complex64::new(0.0, w) * r.torque_nms_per_rad));
            machines.push((j, r.states));
        }
    }
    let stations = &stations[..];
    // If the rings locked to their stations would need less than M_F to follow them, the
    // steady state has them stuck: start from the locked linear state (the viscous one
    // would leave a transient that the lightly damped locked train sheds only slowly).
    let locked = structure
        .harmonic_with_stations(w, &loads, &vec![1e12; nd], stations)
        .ok_or(SimError::Start)?;
    let holds = nd > 0
        && (0..nd).all(|k| {
            let theta = complex_of(&locked.0, |x| structure.at_damper(k, x));
            p.mf[k] > 0.0 && p.j[k] * w * w * theta.norm() < p.mf[k]
        });
    let (qs, rings) = if holds {
        locked
    } else {
        equivalent_linear(structure, w, &loads, stations, &p.mf, &p.d).ok_or(SimError::Start)?
    };
    Ok(Linear {
        qs,
        rings,
        holds,
        controlled,
        machines,
    })
}

/// The harmonic state with each ring's friction replaced by its describing-function viscous
/// equivalent `d_eq = 4 M_F / (pi omega |Theta_s - Theta_r|)` (harmonic balance of a Coulomb
/// torque), found by a damped fixed-point iteration: a start much closer to the stick-slip
/// steady state than the friction-free one.
fn equivalent_linear(
    s: &dyn LinearStructure,
    w: f64,
    loads: &[(StationId, Complex64)],
    stations: &[(StationId, Complex64)],
    mf: &[f64],
    d: &[f64],
) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
    let mut d_eq = d.to_vec();
    let mut state = s.harmonic_with_stations(w, loads, &d_eq, stations)?;
    if mf.iter().all(|&m| m == 0.0) {
        return Some(state);
    }
    for _ in 0..30 {
        let next: Vec<f64> = (0..d.len())
            .map(|k| {
                let station = complex_of(&state.0, |x| s.at_damper(k, x));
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
        state = s.harmonic_with_stations(w, loads, &d_eq, stations)?;
        if change < 1e-6 {
            break;
        }
    }
    Some(state)
}

/// A real linear functional of the coordinates (`b_k^T`, a station's angle) applied to complex
/// ones: to their real and imaginary parts.
fn complex_of(z: &[Complex64], f: impl Fn(&[f64]) -> f64) -> Complex64 {
    let re: Vec<f64> = z.iter().map(|c| c.re).collect();
    let im: Vec<f64> = z.iter().map(|c| c.im).collect();
    Complex64::new(f(&re), f(&im))
}
