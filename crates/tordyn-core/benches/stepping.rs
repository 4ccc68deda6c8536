//! Nonlinear time stepping on the lab rig (issue 12): cost per trapezoidal step of a
//! steady-state run with exact Bingham stick-slip, for the ideal drive and the machines in the
//! loop (Park's equations for the motor, the field-oriented brake), on the FEM and the modal
//! (hybrid) structure. Each run is 24 load periods of 128 steps at 1 A near the first
//! resonance (50 Hz: the rings stick and slip, about 8 events per period), so the figure
//! includes the event location the sweep pays for; criterion reports it per step
//! (`Throughput::Elements`).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::integration::{
    simulate, Coupling, Drive, Excitation, LinearStructure, SimOptions, Start,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::{parse_model, Model};

const PER_PERIOD: usize = 128;
const PERIODS: usize = 24;
const FREQUENCY_HZ: f64 = 50.0;
const CURRENT_A: f64 = 1.0;

fn lab_rig() -> Model {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap();
    parse_model(&text, "lab-rig.toml").unwrap()
}

/// Excitations, drives and start of a steady-state run as `tordyn sweep` sets them up.
fn setup(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
) -> (Vec<Excitation>, Vec<Drive>, Start) {
    let harmonic = |mean_nm: f64| TimeFunction::Harmonic {
        mean_nm,
        amplitude_nm: 2.5,
        frequency_hz: FREQUENCY_HZ,
        phase_rad: 0.0,
    };
    let brake = model.loads[0].station;
    if !machines {
        let e = vec![Excitation {
            station: brake,
            torque: harmonic(0.0),
        }];
        let start = Start::Harmonic {
            frequency_hz: FREQUENCY_HZ,
        };
        return (e, Vec::new(), start);
    }
    let (drives, excitations) = tordyn_core::motor::model_drives(model, &[harmonic(-10.0)]);
    let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
    let op = tordyn_core::motor::operating_point_on(s, &drives, &excitations).unwrap();
    let start = Start::Operating {
        speed_rad_s: op.speed_rad_s,
        frequency_hz: Some(FREQUENCY_HZ),
    };
    (excitations, drives, start)
}

fn run(model: &Model, s: &dyn LinearStructure, machines: bool) -> usize {
    let (mf, d, _) = damper_parameters(model, CURRENT_A).unwrap();
    let (excitations, drives, start) = setup(model, s, machines);
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (FREQUENCY_HZ * PER_PERIOD as f64),
        duration_s: PERIODS as f64 / FREQUENCY_HZ,
        record_every: 1,
        start,
        friction_nm: mf,
        viscous_nms_per_rad: d,
        coupling: Coupling::Monolithic,
    };
    let h = simulate(model, s, &excitations, &drives, &options).unwrap();
    h.steps + h.events.len()
}

fn stepping(c: &mut Criterion) {
    let model = lab_rig();
    let fem = FemStructure::new(&model, &model.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&model, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    let mut g = c.benchmark_group("stepping");
    g.sample_size(10);
    g.throughput(Throughput::Elements((PER_PERIOD * PERIODS) as u64));
    for (name, s) in structures {
        for (drive, machines) in [("ideal", false), ("machines", true)] {
            g.bench_function(format!("lab_rig_{name}_{drive}_per_step"), |b| {
                b.iter(|| run(&model, s, machines))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, stepping);
criterion_main!(benches);
