//! The operating-point start of a steady-state run with the machines in the loop: the train,
//! the motor (Park's equations) and the field-oriented brake start in the linearized periodic
//! solution of the trapezoidal steps, so a linear run (viscous rings) shows no transient to
//! shed. Before the machines' small-signal states were part of the start, the brake's current
//! loops (1 kHz bandwidth) lagged its harmonic reference and the motor answered the vibration
//! only after a transient: lab-rig sweep points above 100 Hz needed 35 load periods on average
//! where 6 are the minimum.

use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::integration::{
    simulate, Coupling, Drive, Excitation, LinearStructure, SimError, SimOptions, Start,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::{parse_model, Model};

const PER_PERIOD: usize = 128;

fn lab_rig() -> Model {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap();
    parse_model(&text, "lab-rig.toml").unwrap()
}

/// Largest change of any torque sensor from the first load period to the third, relative to the
/// largest |value| of the third, for a viscous (friction-free) run at 2.5 N m brake load.
fn period_drift(model: &Model, s: &dyn LinearStructure, f_hz: f64, current_a: f64) -> f64 {
    let (_, d, _) = damper_parameters(model, current_a).unwrap();
    let harmonic = TimeFunction::Harmonic {
        mean_nm: -10.0,
        amplitude_nm: 2.5,
        frequency_hz: f_hz,
        phase_rad: 0.4,
    };
    let (drives, excitations) = tordyn_core::motor::model_drives(model, &[harmonic]);
    let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
    let op = tordyn_core::motor::operating_point_on(s, &drives, &excitations).unwrap();
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (f_hz * PER_PERIOD as f64),
        duration_s: 3.0 / f_hz,
        record_every: 1,
        start: Start::Operating {
            speed_rad_s: op.speed_rad_s,
            frequency_hz: Some(f_hz),
        },
        friction_nm: vec![0.0; d.len()],
        viscous_nms_per_rad: d,
        coupling: Coupling::Monolithic,
    };
    let h = simulate(model, s, &excitations, &drives, &options).unwrap();
    let mut worst = 0.0f64;
    for (k, (_, y)) in h.sensors.iter().enumerate() {
        if !matches!(
            model.sensors[k].kind,
            tordyn_core::model::SensorKind::Torque { .. }
        ) {
            continue;
        }
        let (first, third) = (&y[..PER_PERIOD], &y[2 * PER_PERIOD..3 * PER_PERIOD]);
        let scale = third.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let change = first
            .iter()
            .zip(third)
            .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
        worst = worst.max(change / scale);
    }
    worst
}

#[test]
fn with_the_machines_a_viscous_run_starts_periodic() {
    let model = lab_rig();
    let fem = FemStructure::new(&model, &model.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&model, 150.0, 1.5, 12).unwrap());
    for (name, s) in [
        ("fem", &fem as &dyn LinearStructure),
        ("modal", &modal as &dyn LinearStructure),
    ] {
        // Reason for the bounds: the start is the linearized periodic solution; what remains is
        // the machines' nonlinearity (torque bilinear in the fluxes, the brake's slip frequency
        // following its oscillating reference), second order in the oscillation. Observed (FEM
        // and modal alike): 1.1e-3 at 30 Hz and 1.9e-3 at the 54.5 Hz resonance, where the
        // torque-meter oscillation is as large as the 10 N m mean; 2.0e-5 and 1.8e-5 at 100 and
        // 140 Hz. Without the machines' states in the start, 4.6e-2 at 30 Hz. So 5e-3 and 2e-4.
        for (f_hz, current_a, bound) in [
            (30.0, 0.0, 5e-3),
            (54.5, 0.5, 5e-3),
            (100.0, 1.0, 2e-4),
            (140.0, 1.5, 2e-4),
        ] {
            let drift = period_drift(&model, s, f_hz, current_a);
            eprintln!("{name}: {f_hz} Hz, {current_a} A: first vs third period {drift:.2e}");
            assert!(drift < bound, "{name} {f_hz} Hz {current_a} A: {drift:e}");
        }
    }
}

/// An undamped inertia on a spring (its ring has d = 0, so it is decoupled), loaded at `f_hz`
/// with 128 steps per period from the harmonic start.
fn undamped_run(f_hz: f64) -> Result<f64, SimError> {
    let text = "[[station]]\nname = \"ground\"\nfixed = true\n[[station]]\nname = \"primary\"\n\
         [[coupling]]\nname = \"spring\"\nfrom = \"ground\"\nto = \"primary\"\nstiffness_nm_per_rad = 2e4\n\
         [[rigid_body]]\nname = \"J\"\nstation = \"primary\"\ninertia_kg_m2 = 0.05\n\
         [[characteristic]]\nname = \"viscous\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.0, 0.0]\nviscous_damping_nms_per_rad = [0.0, 10.0]\n\
         [[damper]]\nname = \"ring\"\nstation = \"primary\"\nring_inertia_kg_m2 = 0.0125\ncharacteristic = \"viscous\"\n\
         [[sensor]]\nname = \"angle\"\nkind = \"angle\"\nstation = \"primary\"\n";
    let m = parse_model(text, "undamped.toml").unwrap();
    let s = FemStructure::new(&m, &m.mesh);
    let load = [Excitation {
        station: m.station("primary").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: 1.0,
            frequency_hz: f_hz,
            phase_rad: 0.0,
        },
    }];
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (f_hz * PER_PERIOD as f64),
        duration_s: 2.0 / f_hz,
        record_every: 1,
        start: Start::Harmonic { frequency_hz: f_hz },
        friction_nm: vec![0.0],
        viscous_nms_per_rad: vec![0.0],
        coupling: Coupling::Monolithic,
    };
    let h = simulate(&m, &s, &load, &[], &options)?;
    Ok(h.sensors[0].1.iter().fold(0.0f64, |a, v| a.max(v.abs())))
}

#[test]
fn a_step_that_moves_an_undamped_resonance_is_refused() {
    let fn_hz = (2e4f64 / 0.05).sqrt() / (2.0 * std::f64::consts::PI);
    // The step's periodic solution is the response at (2/h) tan(w h / 2), (w h)^2 / 12 = 2e-4
    // above the load frequency: 1e-4 below the resonance, the continuous response and the
    // step's differ by order one, and a run would report the step's artefact.
    match undamped_run(fn_hz * (1.0 - 1e-4)) {
        Err(SimError::StepTooCoarse { shift, .. }) => {
            eprintln!("1e-4 below the resonance: shift {shift:.2e}");
            assert!(shift > 0.5, "{shift}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    // Exactly at it the continuous steady state does not exist.
    assert!(matches!(
        undamped_run(fn_hz),
        Err(SimError::Start | SimError::StepTooCoarse { .. })
    ));
    // Away from it the same undamped train is resolved (the static response is 1 / K = 5e-5 rad;
    // at 1.3 f_n, |1 / (K - w^2 J)| = 1 / (0.69 K)).
    let far = undamped_run(1.3 * fn_hz).unwrap();
    assert!((far - 1.0 / (0.69 * 2e4)).abs() < 1e-3 * far, "{far}");
}
