//! The damper laws and the coil lag in the time domain, each against an independent
//! reference: a direct RK4 integration (written here, with the laws' formulas written out
//! again) of the same two-inertia train, the exact Bingham law as the limit of tanh, energy
//! conservation of the rest of the train for the Bouc-Wen loop, the closed-form coil step
//! response, and the ring's own equation of motion for the recorded torque.

mod common;

use std::f64::consts::PI;

use common::model;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{
    simulate, simulate_with_coils, CoilCurrents, Excitation, SimOptions, Start, TimeHistory,
};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::signal::spectrum::amplitude_at;
use tordyn_core::Model;

/// Two inertias J0 (s0, excited) and J1 (s1, damper) joined by a spring-damper.
const J0: f64 = 0.01;
const J1: f64 = 0.01;
const K: f64 = 400.0;
const C: f64 = 0.02;
const JR: f64 = 0.004;
/// The characteristic: linear from (0 A: M_F0, d0) to (1 A: M_F1, d1).
const MF: [f64; 2] = [0.05, 0.4];
const D: [f64; 2] = [0.1, 0.6];
/// Load: amplitude, N m, and frequency, Hz.
const LOAD: (f64, f64) = (0.4, 40.0);
/// Bouc-Wen parameters (Spencer-like, rotary): z_max = (A / (beta + gamma))^(1/n).
const BW: (f64, f64, f64, f64) = (1.0, 300.0, 300.0, 2.0);

fn chain(law: &str, coil_s: f64) -> Model {
    model(&format!(
        "[[station]]\nname = \"s0\"\n[[station]]\nname = \"s1\"\n\
         [[rigid_body]]\nname = \"j0\"\nstation = \"s0\"\ninertia_kg_m2 = {J0}\n\
         [[rigid_body]]\nname = \"j1\"\nstation = \"s1\"\ninertia_kg_m2 = {J1}\n\
         [[coupling]]\nname = \"k\"\nfrom = \"s0\"\nto = \"s1\"\nstiffness_nm_per_rad = {K}\ndamping_nms_per_rad = {C}\n\
         [[characteristic]]\nname = \"mr\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [{}, {}]\nviscous_damping_nms_per_rad = [{}, {}]\n\
         [[damper]]\nname = \"d\"\nstation = \"s1\"\nring_inertia_kg_m2 = {JR}\ncharacteristic = \"mr\"\ncoil_time_constant_s = {coil_s}\n{law}\n\
         [[sensor]]\nname = \"w1\"\nkind = \"speed\"\nstation = \"s1\"\n\
         [[sensor]]\nname = \"spring\"\nkind = \"torque\"\nelement = \"k\"\n",
        MF[0], MF[1], D[0], D[1]
    ))
}

fn bouc_wen_law() -> String {
    let (a, beta, gamma, n) = BW;
    format!("law = \"bouc-wen\"\nbouc_wen = {{ a = {a}, beta = {beta}, gamma = {gamma}, n = {n} }}")
}

fn tanh_law(eps: f64) -> String {
    format!("law = \"tanh\"\nregularization_speed_rad_s = {eps}")
}

fn load(m: &Model) -> Vec<Excitation> {
    vec![Excitation {
        station: m.station("s0").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: LOAD.0,
            frequency_hz: LOAD.1,
            phase_rad: 0.0,
        },
    }]
}

fn options(per_period: usize, periods: usize, mf: Vec<f64>, d: Vec<f64>) -> SimOptions {
    SimOptions {
        steady: None,
        dt_s: 1.0 / (LOAD.1 * per_period as f64),
        duration_s: periods as f64 / LOAD.1,
        record_every: 1,
        start: Start::Rest,
        friction_nm: mf,
        viscous_nms_per_rad: d,
        coupling: Default::default(),
    }
}

/// Held current `i`: (M_F, d) of the linear characteristic.
fn at_current(i: f64) -> (f64, f64) {
    (MF[0] + i * (MF[1] - MF[0]), D[0] + i * (D[1] - D[0]))
}

fn run(m: &Model, per_period: usize, periods: usize, i: f64) -> TimeHistory {
    let (mf, d) = at_current(i);
    let s = FemStructure::new(m, &m.mesh);
    simulate(
        m,
        &s,
        &load(m),
        &[],
        &options(per_period, periods, vec![mf], vec![d]),
    )
    .unwrap()
}

/// The laws written out again for the reference: torque on the shaft (slip, z, M_F, d).
#[derive(Clone, Copy)]
enum RefLaw {
    Tanh(f64),
    BoucWen,
    Viscous,
}

/// Direct RK4 integration of the train with states (theta0, theta1, Omega0, Omega1, Omega_r,
/// z), the coil current `i(t)` given in closed form; returns (slip, damper torque) at every
/// multiple of `sample_s` up to `end_s`.
fn rk4_reference(
    law: RefLaw,
    current: &dyn Fn(f64) -> f64,
    sample_s: f64,
    end_s: f64,
    sub: usize,
) -> Vec<(f64, f64)> {
    let (a, beta, gamma, n) = BW;
    let z_max = (a / (beta + gamma)).powf(1.0 / n);
    let torque = |t: f64, y: &[f64; 6]| {
        let (mf, d) = at_current(current(t));
        let slip = y[3] - y[4];
        match law {
            RefLaw::Tanh(eps) => -mf * (slip / eps).tanh() - d * slip,
            RefLaw::BoucWen => -(d * slip + mf / z_max * y[5]),
            RefLaw::Viscous => -d * slip,
        }
    };
    let f = |t: f64, y: &[f64; 6]| -> [f64; 6] {
        let m = torque(t, y);
        let spring = K * (y[0] - y[1]) + C * (y[2] - y[3]);
        let slip = y[3] - y[4];
        let z = y[5];
        let zdot = match law {
            RefLaw::BoucWen => {
                -gamma * slip.abs() * z * z.abs().powf(n - 1.0) - beta * slip * z.abs().powf(n)
                    + a * slip
            }
            _ => 0.0,
        };
        let load = LOAD.0 * (2.0 * PI * LOAD.1 * t).sin();
        [
            y[2],
            y[3],
            (load - spring) / J0,
            (spring + m) / J1,
            -m / JR,
            zdot,
        ]
    };
    let h = sample_s / sub as f64;
    let mut y = [0.0; 6];
    let mut out = vec![(0.0, torque(0.0, &y))];
    let samples = (end_s / sample_s).round() as usize;
    for k in 0..samples {
        for j in 0..sub {
            let t = k as f64 * sample_s + j as f64 * h;
            let add = |y: &[f64; 6], k: &[f64; 6], s: f64| -> [f64; 6] {
                std::array::from_fn(|i| y[i] + s * k[i])
            };
            let k1 = f(t, &y);
            let k2 = f(t + 0.5 * h, &add(&y, &k1, 0.5 * h));
            let k3 = f(t + 0.5 * h, &add(&y, &k2, 0.5 * h));
            let k4 = f(t + h, &add(&y, &k3, h));
            y = std::array::from_fn(|i| {
                y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        let t = (k + 1) as f64 * sample_s;
        out.push((y[3] - y[4], torque(t, &y)));
    }
    out
}

/// Largest |recorded - reference| damper torque over the common samples, relative to the
/// largest reference torque; `stride` recorded samples per reference sample.
fn torque_error(h: &TimeHistory, reference: &[(f64, f64)], stride: usize) -> f64 {
    let scale = reference.iter().fold(0.0f64, |m, r| m.max(r.1.abs()));
    reference
        .iter()
        .enumerate()
        .map(|(k, r)| (h.damper_torque_nm[0][k * stride] - r.1).abs())
        .fold(0.0f64, f64::max)
        / scale
}

#[test]
fn smooth_laws_match_a_direct_rk4_integration_at_second_order() {
    // Four load periods from rest at 0.6 A: the transient, where slip and z change fastest.
    let (periods, i) = (4, 0.6);
    for (name, text, law) in [
        ("bouc-wen", bouc_wen_law(), RefLaw::BoucWen),
        ("tanh", tanh_law(0.05), RefLaw::Tanh(0.05)),
    ] {
        let m = chain(&text, 0.0);
        // RK4 at 1/32 of the coarsest sample: its error (~h^4) is far below the trapezoidal one.
        let sample = 1.0 / (LOAD.1 * 100.0);
        let reference = rk4_reference(law, &|_| i, sample, periods as f64 / LOAD.1, 64);
        let errors: Vec<f64> = [200, 400, 800]
            .iter()
            .map(|&per| {
                let h = run(&m, per, periods, i);
                eprintln!("{name}: energy residual {:.2e}", h.energy.relative_residual);
                // The discrete energy identity is exact for any end torque: rounding (<= 8e-14).
                assert!(h.energy.relative_residual < 1e-11, "{name}: {:?}", h.energy);
                torque_error(&h, &reference, per / 100)
            })
            .collect();
        let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("{name}: torque errors {errors:?}, observed orders {orders:?}");
        // The trapezoidal rule is second order: halving h divides the error by 4 (order 2 within
        // 0.1; observed 2.00 and 1.96-2.00 from 200 steps per period of the 40 Hz load on). An
        // integrator converging to anything but the reference would show the ratio falling to 1.
        for o in &orders {
            assert!((o - 2.0).abs() < 0.1, "{name}: orders {orders:?}");
        }
    }
}

/// `-sum (M_n + M_n+1)/2 (theta_n+1 - theta_n)` over samples `from..to` with the relative
/// angle advanced by the trapezoidal rule from the recorded slip: the area of the loop of
/// torque over relative angle, J (dissipated: positive).
fn loop_area(h: &TimeHistory, from: usize, to: usize, dt: f64) -> f64 {
    let (m, s) = (&h.damper_torque_nm[0], &h.slip_rad_s[0]);
    -(from..to)
        .map(|n| 0.5 * (m[n] + m[n + 1]) * 0.5 * dt * (s[n] + s[n + 1]))
        .sum::<f64>()
}

#[test]
fn bouc_wen_loop_area_equals_the_energy_the_rest_of_the_train_loses() {
    let m = chain(&bouc_wen_law(), 0.0);
    let (per, settle, i) = (400, 30, 0.6);
    let dt = 1.0 / (LOAD.1 * per as f64);
    // The first `settle` periods of both runs are the same deterministic steps.
    let (a, b) = (run(&m, per, settle, i), run(&m, per, settle + 1, i));
    let energy = |h: &TimeHistory| {
        let e = &h.energy;
        let structural: f64 = e.structural_dissipation_j.iter().map(|x| x.1).sum();
        (
            e.work_in_j,
            structural,
            e.stored_change_j,
            e.damper_dissipation_j[0],
        )
    };
    let ((w0, s0, e0, d0), (w1, s1, e1, d1)) = (energy(&a), energy(&b));
    // What the load put in over the last period, less what the coupling dissipated and the
    // train stored: what the damper took, by conservation alone.
    let by_balance = (w1 - w0) - (s1 - s0) - (e1 - e0);
    let area = loop_area(&b, settle * per, (settle + 1) * per, dt);
    // The loop is closed: the relative angle returns to within 1e-3 of its swing.
    let slip = &b.slip_rad_s[0][settle * per..=(settle + 1) * per];
    let angle: Vec<f64> = slip
        .windows(2)
        .scan(0.0, |th, w| {
            *th += 0.5 * dt * (w[0] + w[1]);
            Some(*th)
        })
        .collect();
    let swing = angle.iter().fold(f64::MIN, |m, v| m.max(*v))
        - angle.iter().fold(f64::MAX, |m, v| m.min(*v));
    eprintln!(
        "loop area {area:.9e} J, by balance {by_balance:.9e} J, accounted {:.9e} J, drift {:.2e} of swing {swing:.3e} rad",
        d1 - d0,
        angle.last().unwrap() / swing
    );
    assert!(area > 0.0 && (angle.last().unwrap() / swing).abs() < 1e-3);
    // Exact in exact arithmetic (the trapezoidal energy identity); what is left is the rounding
    // of the differenced run totals (1.7e-13 and 4.4e-14 of the period's energy observed).
    eprintln!(
        "relative differences: area vs balance {:.2e}, vs accounted {:.2e}",
        (area - by_balance).abs() / area,
        (area - (d1 - d0)).abs() / area
    );
    assert!(
        (area - by_balance).abs() < 2e-11 * area,
        "{area} vs {by_balance}"
    );
    assert!((area - (d1 - d0)).abs() < 2e-11 * area);
    // The same loop from the direct RK4 integration, sampled alike: second-order close, the
    // difference falling 4-fold per halving of h (order 2 within 0.1, as the trajectories).
    let rk4_area = |per: usize| {
        let dt = 1.0 / (LOAD.1 * per as f64);
        let r = rk4_reference(RefLaw::BoucWen, &|_| i, dt, (settle + 1) as f64 / LOAD.1, 8);
        -(settle * per..(settle + 1) * per)
            .map(|n| 0.5 * (r[n].1 + r[n + 1].1) * 0.5 * dt * (r[n].0 + r[n + 1].0))
            .sum::<f64>()
    };
    let fine = run(&m, 2 * per, settle + 1, i);
    let fine_area = loop_area(&fine, 2 * settle * per, 2 * (settle + 1) * per, 0.5 * dt);
    let (e1, e2) = (
        (area - rk4_area(per)).abs() / area,
        (fine_area - rk4_area(2 * per)).abs() / fine_area,
    );
    eprintln!(
        "loop area vs RK4: relative differences {e1:.3e} and {e2:.3e} (order {:.3})",
        (e1 / e2).log2()
    );
    assert!(((e1 / e2).log2() - 2.0).abs() < 0.1, "{e1} {e2}");
}

#[test]
fn tanh_converges_to_the_exact_bingham_law_as_its_speed_goes_to_zero() {
    let (per, periods, i) = (800, 60, 0.6);
    let tail = 4 * per;
    let bingham = run(&chain("", 0.0), per, periods, i);
    assert!(
        !bingham.events.is_empty(),
        "the reference run must stick and slip"
    );
    let spring = |h: &TimeHistory| {
        let y = &h.sensors[1].1;
        amplitude_at(&y[y.len() - 1 - tail..y.len() - 1], 4)
    };
    // The damper's energy per period (its loop area): an integral, insensitive to where a
    // torque jump of the exact law falls between two samples.
    let dt = 1.0 / (LOAD.1 * per as f64);
    let energy = |h: &TimeHistory| loop_area(h, h.time_s.len() - 1 - per, h.time_s.len() - 1, dt);
    let (a_exact, e_exact) = (spring(&bingham), energy(&bingham));
    let mut errors = Vec::new();
    for eps in [0.1, 0.03, 0.01, 0.003, 0.001] {
        let h = run(&chain(&tanh_law(eps), 0.0), per, periods, i);
        eprintln!(
            "eps {eps}: energy residual {:.2e}",
            h.energy.relative_residual
        );
        assert!(h.energy.relative_residual < 1e-11, "{:?}", h.energy);
        errors.push((
            eps,
            (spring(&h) - a_exact).abs() / a_exact,
            (energy(&h) - e_exact).abs() / e_exact,
        ));
    }
    let rate = |k: usize, f: fn(&(f64, f64, f64)) -> f64| {
        (f(&errors[k]) / f(&errors[k + 1])).log10() / (errors[k].0 / errors[k + 1].0).log10()
    };
    for k in 0..errors.len() - 1 {
        eprintln!(
            "eps {:.0e}: spring amplitude error {:.3e}, damper energy error {:.3e}; rates {:.2} {:.2}",
            errors[k + 1].0,
            errors[k + 1].1,
            errors[k + 1].2,
            rate(k, |e| e.1),
            rate(k, |e| e.2)
        );
    }
    // First order in eps: the band |slip| < eps where tanh departs from sgn is crossed in a
    // time proportional to eps. Observed rates 0.84-1.05 (amplitude) and 0.48-0.90 (energy,
    // pre-asymptotic at eps = 0.1); required: monotone, and at least 0.7 from eps = 1e-2 on.
    for k in 0..errors.len() - 1 {
        assert!(
            errors[k + 1].1 < errors[k].1 && errors[k + 1].2 < errors[k].2,
            "{errors:?}"
        );
    }
    for k in 1..errors.len() - 1 {
        assert!(
            rate(k, |e| e.1) > 0.7 && rate(k, |e| e.2) > 0.7,
            "{errors:?}"
        );
    }
    // The constant of that first order: 0.63 relative per rad/s of eps observed.
    assert!(errors[4].1 < 1e-3, "{errors:?}");
}

/// Step of the coil current from 0 to 1 A with the coil lag `T`.
fn coil_step(friction: bool) -> CoilCurrents {
    CoilCurrents {
        initial_a: vec![0.0],
        command_a: vec![1.0],
        friction,
    }
}

fn run_coils(m: &Model, per: usize, periods: usize, coils: &CoilCurrents) -> TimeHistory {
    let s = FemStructure::new(m, &m.mesh);
    let o = options(per, periods, Vec::new(), Vec::new());
    simulate_with_coils(m, &s, &load(m), &[], &o, coils).unwrap()
}

#[test]
fn coil_current_follows_its_step_response_and_the_torque_follows_the_current() {
    let t_coil = 0.02;
    let current = |t: f64| 1.0 - (-t / t_coil).exp();
    // The tanh law with friction (M_F(i(t)) and d(i(t))), and a Bingham ring without friction
    // (d(i(t)) in the slipping ring's implicit step), over 5 time constants.
    for (name, law, ref_law, friction) in [
        ("tanh", tanh_law(0.05), RefLaw::Tanh(0.05), true),
        ("viscous", String::new(), RefLaw::Viscous, false),
    ] {
        let m = chain(&law, t_coil);
        let periods = 4;
        let sample = 1.0 / (LOAD.1 * 100.0);
        let reference = rk4_reference(ref_law, &current, sample, periods as f64 / LOAD.1, 64);
        let mut errors = Vec::new();
        for per in [200, 400, 800] {
            let h = run_coils(&m, per, periods, &coil_step(friction));
            assert!(h.energy.relative_residual < 1e-11, "{name}: {:?}", h.energy);
            // The lag is advanced exactly for a held command: the closed form to rounding
            // (products of up to 3200 rounded factors exp(-h/T); 4.2e-15 A observed).
            let worst = h
                .time_s
                .iter()
                .zip(&h.coil_current_a[0])
                .fold(0.0f64, |m, (t, i)| m.max((i - current(*t)).abs()));
            eprintln!("{name}, {per} steps per period: coil current error {worst:.2e} A, energy residual {:.2e}", h.energy.relative_residual);
            assert!(worst < 4e-13, "{name}: {worst}");
            errors.push(torque_error(&h, &reference, per / 100));
        }
        let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("{name} with coil lag: torque errors {errors:?}, orders {orders:?}");
        // Second order as without the lag (module doc of the integrator's laws): within 0.1.
        for o in &orders {
            assert!((o - 2.0).abs() < 0.1, "{name}: {orders:?}");
        }
    }
}

#[test]
fn a_coil_that_never_changes_is_the_constant_current_run_bit_for_bit() {
    let i = 0.6;
    for (law, t_coil, initial) in [("", 0.0, 0.0), ("", 0.02, i), (&*tanh_law(0.05), 0.0, 0.2)] {
        let m = chain(law, t_coil);
        let held = run(&m, 200, 3, i);
        let coils = CoilCurrents {
            initial_a: vec![initial],
            command_a: vec![i],
            friction: true,
        };
        let programmed = run_coils(&m, 200, 3, &coils);
        // No current changes: no current history, and every other number identical.
        assert!(programmed.coil_current_a.is_empty());
        assert_eq!(
            held, programmed,
            "law {law:?}, T {t_coil}, from {initial} A"
        );
    }
}

#[test]
fn the_recorded_damper_torque_drives_the_ring_by_its_own_equation_of_motion() {
    // Stick-slip at 0.6 A (four events per period in the steady state), and through a coil
    // step from 0.2 to 1 A (M_F and d changing within the slipping steps).
    let (per, periods) = (400, 12);
    let m = chain("", 0.0);
    let lagged = chain("", 0.02);
    let coils = CoilCurrents {
        initial_a: vec![0.2],
        command_a: vec![1.0],
        friction: true,
    };
    for (name, h) in [
        ("held 0.6 A", run(&m, per, periods, 0.6)),
        ("coil step", run_coils(&lagged, per, periods, &coils)),
    ] {
        check_ring_equation(name, &h, 1.0 / (LOAD.1 * per as f64));
    }
}

fn check_ring_equation(name: &str, h: &TimeHistory, dt: f64) {
    let scale = h.damper_torque_nm[0]
        .iter()
        .fold(0.0f64, |a, t| a.max(t.abs()));
    // J dOmega_r/dt = -M_D at the integrator's order: the trapezoidal rule's difference
    // J (w1 - w0) / h = -(M_D0 + M_D1) / 2 holds exactly in a slipping step (ring equation) and
    // in a stuck one (the ring moves with the station, M_D is its holding torque); a step split
    // at an event holds two trapezoids, which the recorded ends do not see (left out).
    let (mut slipping, mut stuck) = (0, 0);
    let (worst, _) = common::ring_equation_residual(h, &h.sensors[0].1, 0, JR, dt, |n| {
        if h.slip_rad_s[0][n] == 0.0 && h.slip_rad_s[0][n + 1] == 0.0 {
            stuck += 1;
        } else {
            slipping += 1;
        }
        true
    });
    // Rounding: ring speeds of ~1 rad/s to 1e-16 differenced over h = 6e-5 s, times J, is
    // ~1e-14 of the peak torque (4.4e-14 observed; the flipped viscous sign gives 1e-4).
    assert!(
        worst < 4e-12 * scale,
        "{name}: residual {worst} N m of {scale}"
    );
    eprintln!(
        "{name}: {slipping} slipping and {stuck} stuck steps checked, {} events, largest residual {:.2e} of the peak torque",
        h.events.len(),
        worst / scale
    );
    assert!(slipping > 100 && stuck > 100, "{name}: {slipping} {stuck}");
}

fn lab_rig_with(law: &str) -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let text = text.replace(
        "characteristic = \"RD-2087-01\"\n",
        &format!("characteristic = \"RD-2087-01\"\n{law}\n"),
    );
    model(&text)
}

#[test]
fn without_friction_every_law_is_the_frfs_viscous_ring() {
    use tordyn_core::frequency_response::{evaluator, Path};
    use tordyn_core::integration::steady::{damper_parameters, steady_point, SteadySettings};
    // The FRF linearizes the damper to d(i) alone; with M_F = 0 tanh is -d dOmega and Bouc-Wen's
    // hysteretic part (alpha = M_F / z_max) vanishes: the time domain meets the FRF under
    // every law, the laws differ only through the friction the FRF leaves out.
    let (f, i) = (54.0, 1.0);
    let point = |law: &str| {
        let rig = lab_rig_with(law);
        let s = FemStructure::new(&rig, &rig.mesh);
        let settings = SteadySettings {
            load: (rig.station("brake").unwrap(), 2.5),
            friction: false,
            ..SteadySettings::default()
        };
        let p = steady_point(&rig, &s, f, i, &settings).unwrap();
        assert!(p.periodic);
        p.amplitudes[0].fft
    };
    let rig = lab_rig_with("");
    let brake = rig.station("brake").unwrap();
    let d = damper_parameters(&rig, i).unwrap().1;
    let frf = evaluator(&rig, Path::Fem, 150.0)
        .unwrap()
        .response(
            brake,
            &rig.sensor("torque-meter-I").unwrap().kind,
            &d,
            f * 2.0 * PI,
        )
        .unwrap()
        .norm()
        * 2.5;
    let viscous = point("");
    for law in [tanh_law(0.01), bouc_wen_law()] {
        let sim = point(&law);
        eprintln!(
            "{law}: {sim:.9} vs Bingham without friction {viscous:.9} ({:.2e}), FRF {frf:.6}",
            (sim - viscous).abs() / viscous
        );
        // The same linear ODE by the same steps, the smooth path's end torque by Newton (exact
        // in one step for a linear law): the same numbers to rounding (7.4e-15 observed).
        assert!(
            (sim - viscous).abs() < 7e-13 * viscous,
            "{sim} vs {viscous}"
        );
        // And the FRF to the steady-state detection's 2e-3 period-to-period tolerance.
        assert!(((sim - frf) / frf).abs() < 2e-3, "{sim} vs {frf}");
    }
}

#[test]
fn smooth_laws_run_with_the_machines_in_the_loop() {
    use tordyn_core::integration::steady::{steady_point, SteadyDrive, SteadySettings};
    use tordyn_core::integration::Coupling;
    // The drives' end torques and the tanh rings' are one Newton system (monolithic) or the
    // drives' are extrapolated; as eps -> 0 both meet the exact law's stick-slip steady state.
    let (f, i) = (54.0, 1.0);
    for coupling in [Coupling::Monolithic, Coupling::Extrapolated] {
        // Periodic to 1e-7 and 512 steps per period: the default 2e-3 and 128 would hide the
        // O(eps) differences sought.
        let settings = SteadySettings {
            load: (lab_rig_with("").station("brake").unwrap(), 2.5),
            drive: SteadyDrive::Machines(coupling),
            tolerance: 1e-7,
            min_steps_per_period: 512,
            ..SteadySettings::default()
        };
        let amplitude = |law: &str| {
            let rig = lab_rig_with(law);
            let s = FemStructure::new(&rig, &rig.mesh);
            let p = steady_point(&rig, &s, f, i, &settings).unwrap();
            assert!(p.periodic, "{law}");
            p.amplitudes[0].fft
        };
        let exact = amplitude("");
        let errors: Vec<f64> = [0.03, 0.01, 0.003]
            .iter()
            .map(|&eps| (amplitude(&tanh_law(eps)) - exact).abs() / exact)
            .collect();
        eprintln!("{coupling:?}: tanh 3e-2, 1e-2, 3e-3 vs Bingham: {errors:?}");
        // Observed 5.0e-4, 2.6e-4, 4-5e-5: monotone, and at eps = 3e-3 within 10x of that.
        assert!(errors[1] < errors[0] && errors[2] < errors[1], "{errors:?}");
        assert!(errors[2] < 5e-4, "{errors:?}");
    }
}

#[test]
fn a_tanh_band_too_narrow_to_resolve_is_refused_before_any_step() {
    // eps = 1e-9 rad/s needs ~2.6e5 substeps per step of 1/(40 * 200) s: 1.6e9 in 0.2 s.
    let m = chain(&tanh_law(1e-9), 0.0);
    let s = FemStructure::new(&m, &m.mesh);
    let (mf, d) = at_current(0.6);
    let err = simulate(&m, &s, &load(&m), &[], &options(200, 8, vec![mf], vec![d])).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("substeps") && text.contains("regularization_speed_rad_s"),
        "{text}"
    );
}
