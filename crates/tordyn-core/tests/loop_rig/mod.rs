//! The lab rig of the closed-loop tests: examples/lab-rig.toml with a speed sensor at each
//! damper station (the on-off strategy's input), its load cases and run settings.
#![allow(dead_code)]

use tordyn_core::integration::{Drive, Excitation, LinearStructure, SimOptions, Start};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::{parse_model, Model};

/// The first natural frequency of the rig with free rings, Hz (docs/lab-rig.md).
pub const F1_HZ: f64 = 54.4;

pub fn rig_with_speeds() -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml");
    let mut text = std::fs::read_to_string(path).unwrap();
    for k in [1, 2] {
        text += &format!(
            "\n[[sensor]]\nname = \"speed-damper-{k}\"\nkind = \"speed\"\nstation = \"damper-{k}\"\n"
        );
    }
    parse_model(&text, "lab-rig.toml").unwrap()
}

/// Excitations, drives and start of a resonant case: the brake's harmonic torque of
/// `amplitude_nm` at `f_hz`, on its own from the harmonic state (ideal drive), or with the
/// machines in the loop from their operating point.
pub fn case(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    amplitude_nm: f64,
    f_hz: f64,
) -> (Vec<Excitation>, Vec<Drive>, Start) {
    let harmonic = |mean_nm: f64| TimeFunction::Harmonic {
        mean_nm,
        amplitude_nm,
        frequency_hz: f_hz,
        phase_rad: 0.0,
    };
    if machines {
        let (drives, excitations) = tordyn_core::motor::model_drives(model, &[harmonic(-10.0)]);
        let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
        let op = tordyn_core::motor::operating_point_on(s, &drives, &excitations).unwrap();
        let start = Start::Operating {
            speed_rad_s: op.speed_rad_s,
            frequency_hz: Some(f_hz),
        };
        (excitations, drives, start)
    } else {
        let e = vec![Excitation {
            station: model.station("brake").unwrap(),
            torque: harmonic(0.0),
        }];
        (e, Vec::new(), Start::Harmonic { frequency_hz: f_hz })
    }
}

/// Settings of a controlled run (M_F and d from the currents: the vectors empty).
pub fn options(dt_s: f64, duration_s: f64, start: Start) -> SimOptions {
    SimOptions {
        steady: None,
        dt_s,
        duration_s,
        record_every: 1,
        start,
        friction_nm: Vec::new(),
        viscous_nms_per_rad: Vec::new(),
        coupling: Default::default(),
    }
}

/// The same with M_F and d held at the values of `current_a` (a plain `simulate` run).
pub fn held_options(
    model: &Model,
    dt_s: f64,
    duration_s: f64,
    start: Start,
    current_a: f64,
) -> SimOptions {
    let (mf, d, _) = tordyn_core::integration::steady::damper_parameters(model, current_a).unwrap();
    SimOptions {
        friction_nm: mf,
        viscous_nms_per_rad: d,
        ..options(dt_s, duration_s, start)
    }
}
