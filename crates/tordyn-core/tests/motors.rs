//! Asynchronous machines by Park's equations (paper eq. 4.1): the time-integrated model
//! against the T-equivalent circuit, its power balance, the no-load speed, and the machines
//! coupled to the lab rig (operating point, monolithic against extrapolated coupling).

mod common;

use common::lab_rig;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, Coupling, Excitation, SimOptions, Start, TimeHistory};
use tordyn_core::motor::{
    model_drives, operating_point_on, Drive, InductionMachine, Supply, TorqueSource,
};
use tordyn_core::parse_model;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::signal::spectrum::amplitude_at;

/// MATLAB/SimPowerSystems 5 HP, 400 V, 50 Hz, 4 poles (physics-notes sec. 5).
fn five_hp() -> (InductionMachine, f64, f64) {
    let m = InductionMachine {
        stator_resistance_ohm: 1.405,
        rotor_resistance_ohm: 1.395,
        stator_leakage_h: 0.178039 - 0.1722,
        rotor_leakage_h: 0.178039 - 0.1722,
        magnetizing_h: 0.1722,
        pole_pairs: 2,
    };
    (m, 400.0 / 3f64.sqrt(), 50.0)
}

/// Krause's 50 hp, 460 V, 60 Hz, 4 poles (X at 60 Hz: 0.302, 13.08, 0.302 ohm).
fn fifty_hp() -> (InductionMachine, f64, f64) {
    let w = 2.0 * std::f64::consts::PI * 60.0;
    let m = InductionMachine {
        stator_resistance_ohm: 0.087,
        rotor_resistance_ohm: 0.228,
        stator_leakage_h: 0.302 / w,
        rotor_leakage_h: 0.302 / w,
        magnetizing_h: 13.08 / w,
        pole_pairs: 2,
    };
    (m, 460.0 / 3f64.sqrt(), 60.0)
}

/// Integrate Park's equations at constant speed with the trapezoidal rule until the transient
/// has died out; return (mean torque, mean input power, mean copper loss) over the last
/// supply period.
fn park_at_constant_speed(machine: InductionMachine, u: f64, f: f64, slip: f64) -> [f64; 3] {
    let source = TorqueSource::Induction {
        machine,
        supply: Supply::Grid {
            phase_voltage_v: u,
            frequency_hz: f,
        },
    };
    let omega = (1.0 - slip) * machine.synchronous_speed_rad_s(f);
    let per = 2000;
    let h = 1.0 / (f * per as f64);
    // The slowest electrical transient: the rotor's open-circuit time constant L_r / R_r.
    let settle = 50.0 * machine.rotor_inductance_h() / machine.rotor_resistance_ohm;
    let periods = (settle * f).ceil() as usize + 1;
    let mut x = vec![0.0; 4];
    let mut sums = [0.0; 3];
    for k in 0..periods * per {
        let t = k as f64 * h;
        x = source.step(t, &x, omega, t + h, omega).unwrap();
        if k >= (periods - 1) * per {
            let (input, copper) = source.electrical_power_w(t + h, &x).unwrap();
            sums[0] += source.torque_nm(&x, omega) / per as f64;
            sums[1] += input / per as f64;
            sums[2] += copper / per as f64;
        }
    }
    sums
}

#[test]
fn park_torque_against_slip_equals_the_t_circuit() {
    for (name, (machine, u, f)) in [("5 hp", five_hp()), ("50 hp", fifty_hp())] {
        for slip in [0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 0.6, 1.0] {
            let park = park_at_constant_speed(machine, u, f, slip)[0];
            let circuit = machine.circuit(slip, u, f).torque_nm;
            let rel = (park - circuit).abs() / circuit.abs();
            assert!(
                rel < 5e-3,
                "{name}, s = {slip}: Park {park} N m, circuit {circuit}"
            );
            // Far tighter than the 0.5 %: the fluxes are constant in the supply frame,
            // so the steady state is the exact one; what remains is rounding and the transient.
            assert!(rel < 1e-7, "{name}, s = {slip}: {rel:e}");
        }
    }
}

#[test]
fn steady_power_balance_closes() {
    for (machine, u, f) in [five_hp(), fifty_hp()] {
        for slip in [0.02, 0.2] {
            let [torque, input, copper] = park_at_constant_speed(machine, u, f, slip);
            let omega = (1.0 - slip) * machine.synchronous_speed_rad_s(f);
            let rel = (input - copper - torque * omega).abs() / input.abs();
            // The T-circuit's input and copper loss at this slip: the same steady state by
            // the per-phase phasors (an independent formula).
            let c = machine.circuit(slip, u, f);
            let (input_rel, copper_rel) = (
                (input - c.input_power_w).abs() / c.input_power_w,
                (copper - c.copper_loss_w).abs() / c.copper_loss_w,
            );
            eprintln!(
                "s = {slip}: balance {rel:.1e}, input {input_rel:.1e}, copper {copper_rel:.1e}"
            );
            assert!(input > 0.0, "a motoring machine draws power: {input} W");
            // Reason: the steady state is exact in the supply frame, so what is left after 50
            // rotor time constants is the transient's remainder and rounding (observed at most
            // 6.7e-14 for the balance, 1.7e-12 against the circuit): 1e-10.
            assert!(rel < 1e-10, "s = {slip}: {rel:e}");
            assert!(
                input_rel < 1e-10 && copper_rel < 1e-10,
                "s = {slip}: {input_rel:e} {copper_rel:e}"
            );
        }
    }
}

/// A motor rotor on a stiff coupling to a second inertia, with `motor` as its machine.
fn two_inertia_with_motor() -> String {
    "[[station]]\nname = \"a\"\n[[station]]\nname = \"b\"\n\
     [[rigid_body]]\nname = \"rotor\"\nstation = \"a\"\ninertia_kg_m2 = 0.0131\n\
     [[rigid_body]]\nname = \"load\"\nstation = \"b\"\ninertia_kg_m2 = 0.01\n\
     [[coupling]]\nname = \"c\"\nfrom = \"a\"\nto = \"b\"\nstiffness_nm_per_rad = 2000.0\nretardation_time_s = 1e-4\n\
     [[sensor]]\nname = \"shaft\"\nkind = \"torque\"\nelement = \"c\"\n\
     [[motor]]\nname = \"m\"\nstation = \"a\"\nkind = \"asynchronous\"\n\
     [motor.machine]\nstator_resistance_ohm = 1.405\nrotor_resistance_ohm = 1.395\n\
     stator_leakage_inductance_h = 0.005839\nrotor_leakage_inductance_h = 0.005839\n\
     magnetizing_inductance_h = 0.1722\npole_pairs = 2\n\
     [motor.supply]\nkind = \"grid\"\nphase_voltage_v = 230.94\nfrequency_hz = 50.0\n"
        .to_string()
}

/// Start the no-load two-inertia model of `text` from rest and run it for `duration_s`.
fn start_from_rest(text: &str, duration_s: f64) -> TimeHistory {
    let model = parse_model(text, "two-inertia.toml").unwrap();
    let structure = FemStructure::new(&model, &model.mesh);
    let (drives, excitations) = model_drives(&model, &[]);
    let options = SimOptions {
        steady: None,
        dt_s: 1e-4,
        duration_s,
        record_every: 10,
        start: Start::Rest,
        friction_nm: vec![],
        viscous_nms_per_rad: vec![],
        coupling: Coupling::Monolithic,
    };
    simulate(&model, &structure, &excitations, &drives, &options).unwrap()
}

#[test]
fn direct_on_line_start_reaches_synchronous_speed_at_no_load() {
    let h = start_from_rest(&two_inertia_with_motor(), 1.5);
    let speed = h.drives[0].speed_rad_s.last().copied().unwrap();
    let sync = 2.0 * std::f64::consts::PI * 50.0 / 2.0;
    assert!(
        (speed - sync).abs() < 1e-6 * sync,
        "{speed} rad/s vs {sync}"
    );
    // The run-up passes the breakdown torque (about 92 N m for this machine).
    let peak = h.drives[0].torque_nm.iter().fold(0.0f64, |m, t| m.max(*t));
    assert!(peak > 85.0, "{peak}");
    // All of the motor's mechanical work went into kinetic energy and coupling damping.
    assert!(
        h.energy.relative_residual < 1e-9,
        "{:e}",
        h.energy.relative_residual
    );
    // The machine's end torque is solved with the train by Newton's method from the torque
    // extrapolated along the last step's rate (O(h^2) off): one evaluation and one iteration
    // per step through the run-up, at synchronous speed often none (1.591 evaluations per step
    // observed; from the start torque, without the extrapolation, 1.651).
    let per_step = h.coupling_evaluations as f64 / h.steps as f64;
    assert!((1.0..=1.62).contains(&per_step), "{per_step:.3} per step");
}

#[test]
fn a_vf_ramp_start_draws_less_current_and_reaches_the_same_speed() {
    let dol = two_inertia_with_motor();
    let ramp = dol.replace(
        "kind = \"grid\"",
        "kind = \"vf-ramp\"\nramp_time_s = 1.0\nboost_voltage_v = 15.0",
    );
    let (a, b) = (start_from_rest(&dol, 2.0), start_from_rest(&ramp, 2.0));
    let peak = |h: &TimeHistory| {
        h.drives[0]
            .stator_current_a
            .iter()
            .fold(0.0f64, |m, i| m.max(*i))
    };
    let sync = std::f64::consts::PI * 50.0;
    let end = |h: &TimeHistory| *h.drives[0].speed_rad_s.last().unwrap();
    assert!((end(&a) - sync).abs() < 1e-6 * sync && (end(&b) - sync).abs() < 1e-4 * sync);
    // The inverter keeps the slip small all the way up: a fraction of the starting current.
    assert!(peak(&b) < 0.5 * peak(&a), "{} vs {}", peak(&b), peak(&a));
}

fn brake_excitations(model: &tordyn_core::Model, amplitude: f64, f: f64) -> Vec<TimeFunction> {
    model
        .loads
        .iter()
        .map(|_| TimeFunction::Harmonic {
            mean_nm: -10.0,
            amplitude_nm: amplitude,
            frequency_hz: f,
            phase_rad: 0.0,
        })
        .collect()
}

#[test]
fn the_operating_point_is_an_equilibrium_of_the_lab_rig() {
    let rig = lab_rig();
    let structure = FemStructure::new(&rig, &rig.mesh);
    let (drives, excitations) = model_drives(&rig, &brake_excitations(&rig, 0.0, 50.0));
    let op = operating_point_on(&structure, &drives, &excitations).unwrap();
    // The drive carries the brake's 10 N m at the machine's nominal speed, about 1420 rpm.
    assert!((op.drives[0].1 - 10.0).abs() < 1e-9, "{:?}", op.drives);
    assert!((op.speed_rpm - 1420.0).abs() < 2.0, "{}", op.speed_rpm);
    let options = SimOptions {
        steady: None,
        dt_s: 1e-4,
        duration_s: 0.3,
        record_every: 20,
        start: Start::Operating {
            speed_rad_s: op.speed_rad_s,
            frequency_hz: None,
        },
        friction_nm: vec![0.0; 2],
        viscous_nms_per_rad: vec![0.2; 2],
        coupling: Coupling::Monolithic,
    };
    let h = simulate(&rig, &structure, &excitations, &drives, &options).unwrap();
    for (name, y) in &h.sensors {
        let (lo, hi) = y
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        let scale = y[0].abs().max(1.0);
        assert!((hi - lo) < 1e-8 * scale, "{name}: {lo} .. {hi}");
    }
    assert!(
        (h.sensors[0].1[0].abs() - 10.0).abs() < 1e-6,
        "{}",
        h.sensors[0].1[0]
    );
}

/// A friction-free run of `model` from its operating point `speed_rad_s` with the harmonic
/// state at `f` Hz: `per` steps per load period for `periods` periods, every ring viscous `d`.
#[allow(clippy::too_many_arguments)]
fn harmonic_run(
    model: &tordyn_core::Model,
    structure: &FemStructure,
    drives: &[Drive],
    excitations: &[Excitation],
    speed_rad_s: f64,
    (f, per, periods): (f64, usize, usize),
    d: f64,
    coupling: Coupling,
) -> TimeHistory {
    let nd = model.dampers.len();
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (f * per as f64),
        duration_s: periods as f64 / f,
        record_every: 1,
        start: Start::Operating {
            speed_rad_s,
            frequency_hz: Some(f),
        },
        friction_nm: vec![0.0; nd],
        viscous_nms_per_rad: vec![d; nd],
        coupling,
    };
    simulate(model, structure, excitations, drives, &options).unwrap()
}

/// Amplitude at the load frequency over the last `k` of the periods of `per` samples.
fn last_periods_amplitude(y: &[f64], per: usize, k: usize) -> f64 {
    amplitude_at(&y[y.len() - 1 - k * per..y.len() - 1], k)
}

fn rig_amplitudes(coupling: Coupling, dt_s: f64) -> Vec<f64> {
    let rig = lab_rig();
    let structure = FemStructure::new(&rig, &rig.mesh);
    let f = 54.4;
    let (drives, excitations): (Vec<Drive>, Vec<Excitation>) =
        model_drives(&rig, &brake_excitations(&rig, 2.5, f));
    let op = operating_point_on(&structure, &drives, &excitations).unwrap();
    let periods = 60;
    let per = (1.0 / (f * dt_s)).round() as usize;
    let h = harmonic_run(
        &rig,
        &structure,
        &drives,
        &excitations,
        op.speed_rad_s,
        (f, per, periods),
        1.3,
        coupling,
    );
    let mut out: Vec<f64> = h
        .sensors
        .iter()
        .map(|(_, y)| last_periods_amplitude(y, per, 8))
        .collect();
    out.push(last_periods_amplitude(&h.drives[0].torque_nm, per, 8));
    out
}

#[test]
fn extrapolated_coupling_converges_to_the_monolithic_one() {
    let mut differences = Vec::new();
    // Coarse to moderate steps: finer than ~200 steps per period the splitting error (2e-4)
    // meets the extrapolated scheme's own noise floor (high-frequency content at ~3e-5 of the
    // amplitudes), and the observed order stops meaning anything.
    for per in [32.0, 64.0, 128.0] {
        let dt = 1.0 / (54.4 * per);
        let mono = rig_amplitudes(Coupling::Monolithic, dt);
        let extra = rig_amplitudes(Coupling::Extrapolated, dt);
        // The motor's torque ripple at the load frequency is part of the response.
        assert!(mono[4] > 0.05, "motor ripple {}", mono[4]);
        let worst = mono
            .iter()
            .zip(&extra)
            .map(|(m, e)| (m - e).abs() / m.abs())
            .fold(0.0f64, f64::max);
        differences.push(worst);
    }
    // Linear extrapolation of the speed: the splitting error is second order in the step.
    assert!(differences[2] < 2e-3, "{differences:?}");
    for w in differences.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (1.8..2.2).contains(&order),
            "order {order}: {differences:?}"
        );
    }
}

#[test]
fn the_motor_in_the_loop_acts_as_its_linearized_impedance() {
    use num_complex::Complex64;
    // Two inertias with the 5 hp motor, a harmonic load of 0.2 N m about -20 N m at the other.
    let text = two_inertia_with_motor()
        + "[[load]]\nname = \"brake\"\nstation = \"b\"\nkind = \"harmonic\"\ntorque_nm = -20.0\namplitude_nm = 0.2\nfrequency_hz = 1.0\n";
    let model = parse_model(&text, "two-inertia.toml").unwrap();
    let structure = FemStructure::new(&model, &model.mesh);
    let (j1, j2, k, c) = (0.0131, 0.01, 2000.0, 1e-4 * 2000.0);
    // Quasi-static limit: the linearized response equals the slope of the T-circuit curve.
    let (drives, _) = model_drives(&model, &[TimeFunction::Constant { torque_nm: -20.0 }]);
    let loads = [TimeFunction::Constant { torque_nm: -20.0 }];
    let (_, exc) = model_drives(&model, &loads);
    let op = operating_point_on(&structure, &drives, &exc).unwrap();
    let w0 = op.speed_rad_s;
    let slope = (drives[0].source.steady_torque_nm(w0 + 1e-4)
        - drives[0].source.steady_torque_nm(w0 - 1e-4))
        / 2e-4;
    let z0 = drives[0].source.speed_response(w0, 1e-4).unwrap();
    assert!(
        (z0.re - slope).abs() < 1e-5 * slope.abs() && z0.im.abs() < 1e-3 * slope.abs(),
        "{z0} vs {slope}"
    );
    for f in [2.0, 15.0, 60.0, 94.0] {
        let w = 2.0 * std::f64::consts::PI * f;
        let z = drives[0].source.speed_response(w0, f).unwrap();
        // Linear FRF: [J1 s^2 + c s + k - Z s, -(c s + k); -(c s + k), J2 s^2 + c s + k] theta = [0; F].
        let s = Complex64::new(0.0, w);
        let a11 = j1 * s * s + c * s + k - z * s;
        let a12 = -(c * s + k);
        let a22 = j2 * s * s + c * s + k;
        let det = a11 * a22 - a12 * a12;
        let (t1, t2) = (-a12 * 0.2 / det, a11 * 0.2 / det);
        let frf = ((c * s + k) * (t2 - t1)).norm();
        // Time domain, friction-free, from the operating point.
        let loads = [TimeFunction::Harmonic {
            mean_nm: -20.0,
            amplitude_nm: 0.2,
            frequency_hz: f,
            phase_rad: 0.0,
        }];
        let (drives, excitations) = model_drives(&model, &loads);
        let per = 256;
        let periods = (1.5 * f).ceil() as usize + 8;
        let h = harmonic_run(
            &model,
            &structure,
            &drives,
            &excitations,
            w0,
            (f, per, periods),
            0.0,
            Coupling::Monolithic,
        );
        let amplitude = last_periods_amplitude(&h.sensors[0].1, per, 4);
        assert!(
            (amplitude - frf).abs() < 1e-3 * frf,
            "{f} Hz: time domain {amplitude}, linearized FRF {frf}"
        );
    }
}

#[test]
fn lab_rig_steady_state_with_the_motor_equals_the_frf_with_its_impedance() {
    use tordyn_core::frequency_response::motors::WithMachines;
    use tordyn_core::frequency_response::{FemResponse, Response};
    use tordyn_core::model::SensorKind;
    // The rig with its motor and an ideal brake (the FRF is per N m of applied brake torque).
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap();
    let start = text.find("[load.machine]").unwrap();
    let end = text.find("# ---- sensors").unwrap();
    let text = format!("{}{}", &text[..start], &text[end..]);
    let rig = parse_model(&text, "lab-rig-ideal-brake.toml").unwrap();
    let structure = FemStructure::new(&rig, &rig.mesh);
    let brake = rig.station("brake").unwrap();
    let frf = WithMachines::new(
        Box::new(FemResponse::new(&rig, &rig.mesh)),
        tordyn_core::motor::machine_impedances(&rig).unwrap(),
    );
    let plain = FemResponse::new(&rig, &rig.mesh);
    let d = 1.3;
    for f in [20.0, 54.4, 100.0] {
        let loads = [TimeFunction::Harmonic {
            mean_nm: -10.0,
            amplitude_nm: 0.5,
            frequency_hz: f,
            phase_rad: 0.0,
        }];
        let (drives, excitations) = model_drives(&rig, &loads);
        let op = operating_point_on(&structure, &drives, &excitations).unwrap();
        let per = 256;
        let periods = (1.0 * f).ceil() as usize + 8;
        let h = harmonic_run(
            &rig,
            &structure,
            &drives,
            &excitations,
            op.speed_rad_s,
            (f, per, periods),
            d,
            Coupling::Monolithic,
        );
        let w = 2.0 * std::f64::consts::PI * f;
        for (k, sensor) in rig.sensors.iter().enumerate() {
            if !matches!(sensor.kind, SensorKind::Torque { .. }) {
                continue;
            }
            let time_domain = last_periods_amplitude(&h.sensors[k].1, per, 4);
            let with_motor = 0.5
                * frf
                    .response(brake, &sensor.kind, &[d, d], w)
                    .unwrap()
                    .norm();
            let ideal = 0.5
                * plain
                    .response(brake, &sensor.kind, &[d, d], w)
                    .unwrap()
                    .norm();
            assert!(
                (time_domain - with_motor).abs() < 1e-3 * with_motor,
                "{f} Hz, {}: time domain {time_domain}, FRF with motor {with_motor}, ideal drive {ideal}",
                sensor.name
            );
        }
    }
}
