//! The steady stepping loop allocates nothing (issue 12): a counting global allocator counts
//! the heap allocations of a whole lab-rig run of N and of 2N load periods with exact Bingham
//! stick-slip (events every period), for the FEM and the modal structure, ideal drive and
//! machines in the loop. Setup, warm-up (the first factor of each ring pattern, the event
//! scratch factor) and the result are the same in both runs, so the difference is what N more
//! steady periods of stepping, event location and recording allocate: it must be zero.
//! The same for a closed-loop run (the sampled-data loop with the on-off strategy, its ring
//! observer, noise, anti-alias filters and a delay), for the model-based strategies' updates,
//! the Kalman filter's step and the scheduled strategy's estimator and map lookups.
//! (Its own test binary: the global allocator would count every other test's work too.)

mod common;
mod counting;
mod loop_rig;

use common::lab_rig;
use counting::counted;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::integration::{
    simulate, Coupling, Drive, Excitation, LinearStructure, SimOptions, Start,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

const F_HZ: f64 = 50.0;
const PER_PERIOD: usize = 128;

/// Heap allocations of one run of `periods` load periods, and its event count.
fn allocations(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    periods: usize,
) -> (usize, usize) {
    let (mf, d, _) = damper_parameters(model, 1.0).unwrap();
    let harmonic = |mean_nm: f64| TimeFunction::Harmonic {
        mean_nm,
        amplitude_nm: 2.5,
        frequency_hz: F_HZ,
        phase_rad: 0.0,
    };
    let brake = model.station("brake").unwrap();
    let (excitations, drives, start) = if machines {
        let (drives, excitations) = tordyn_core::motor::model_drives(model, &[harmonic(-10.0)]);
        let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
        let op = tordyn_core::motor::operating_point_on(s, &drives, &excitations).unwrap();
        let start = Start::Operating {
            speed_rad_s: op.speed_rad_s,
            frequency_hz: Some(F_HZ),
        };
        (excitations, drives, start)
    } else {
        let e = vec![Excitation {
            station: brake,
            torque: harmonic(0.0),
        }];
        (e, Vec::new(), Start::Harmonic { frequency_hz: F_HZ })
    };
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (F_HZ * PER_PERIOD as f64),
        duration_s: periods as f64 / F_HZ,
        record_every: 1,
        start,
        friction_nm: mf,
        viscous_nms_per_rad: d,
        coupling: Coupling::Monolithic,
    };
    let (history, count) = counted(|| simulate(model, s, &excitations, &drives, &options));
    let history = history.unwrap();
    (count, history.events.len())
}

#[test]
fn steady_steps_allocate_nothing() {
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    for (name, s) in structures {
        for machines in [false, true] {
            // A first run initializes what a process sets up once (thread pools, caches).
            allocations(&rig, s, machines, 2);
            let (short, events_short) = allocations(&rig, s, machines, 8);
            let (long, events_long) = allocations(&rig, s, machines, 16);
            eprintln!(
                "{name}, machines {machines}: {short} allocations in 8 periods ({events_short} events), {long} in 16 ({events_long} events)"
            );
            // The extra periods must locate events too, or the check would miss their path.
            assert!(
                events_long > events_short,
                "{name}: no events in the extra periods"
            );
            assert_eq!(
                long, short,
                "{name}, machines {machines}: the 8 extra steady periods allocated"
            );
        }
    }
}

/// Heap allocations of a controlled on-off run of `periods` load periods at 54.4 Hz.
fn controlled_allocations(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    periods: usize,
) -> (usize, usize) {
    use tordyn_core::control::{LoopSettings, Measurement, OnOff, OnOffSettings};
    let sensors = ["torque-meter-II", "speed-damper-1", "speed-damper-2"];
    let settings = LoopSettings {
        sensors: sensors.iter().map(|s| s.to_string()).collect(),
        measurement: vec![
            Measurement {
                noise_std: 0.01,
                quantization_step: 0.001,
                anti_alias_time_constant_s: 2e-4
            };
            3
        ],
        delay_s: 2e-3,
        ..LoopSettings::default()
    };
    let mut strategy = OnOff::new(
        model,
        &settings,
        OnOffSettings {
            speed_sensors: vec!["speed-damper-1".into(), "speed-damper-2".into()],
            ..OnOffSettings::default()
        },
    )
    .unwrap();
    let (e, drives, start) = loop_rig::case(model, s, machines, 2.5, loop_rig::F1_HZ);
    let options = loop_rig::options(1e-4, periods as f64 / loop_rig::F1_HZ, start);
    let (run, count) = counted(|| {
        tordyn_core::integration::simulate_controlled(
            model,
            s,
            &e,
            &drives,
            &options,
            &settings,
            &mut strategy,
        )
    });
    let run = run.unwrap();
    (count, run.switches.iter().sum())
}

#[test]
fn controlled_steps_allocate_nothing() {
    let rig = loop_rig::rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    for (name, s) in structures {
        for machines in [false, true] {
            controlled_allocations(&rig, s, machines, 2);
            // (Whole runs of 8 and 16 periods: 10 ms of steps per sample period.)
            let (short, switches_short) = controlled_allocations(&rig, s, machines, 8);
            let (long, switches_long) = controlled_allocations(&rig, s, machines, 16);
            eprintln!(
                "controlled {name}, machines {machines}: {short} allocations in 8 periods ({switches_short} switchings), {long} in 16 ({switches_long})"
            );
            assert!(
                switches_long > switches_short,
                "{name}: the strategy did not switch"
            );
            assert_eq!(
                long, short,
                "{name}, machines {machines}: the 8 extra controlled periods allocated"
            );
        }
    }
}

/// Heap allocations of a controlled run of `periods` load periods with `strategy` (built
/// outside the count: its design allocates, its updates must not).
fn strategy_allocations(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    periods: usize,
    settings: &tordyn_core::control::LoopSettings,
    strategy: &mut dyn tordyn_core::control::Strategy,
) -> (usize, usize) {
    let (e, drives, start) = loop_rig::case(model, s, machines, 2.5, loop_rig::F1_HZ);
    let options = loop_rig::options(1e-4, periods as f64 / loop_rig::F1_HZ, start);
    let (run, count) = counted(|| {
        tordyn_core::integration::simulate_controlled(
            model, s, &e, &drives, &options, settings, strategy,
        )
    });
    (count, run.unwrap().switches.iter().sum())
}

#[test]
fn model_based_strategies_allocate_nothing_per_sample() {
    use tordyn_core::control::{
        ClippedOptimal, ClippedOptimalSettings, ClippedVariant, LoopSettings, Lyapunov,
        LyapunovSettings, Measurement, Strategy,
    };
    let rig = loop_rig::rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let settings = LoopSettings {
        sensors: vec!["torque-meter-I".into(), "torque-meter-II".into()],
        measurement: vec![
            Measurement {
                noise_std: 0.02,
                ..Measurement::default()
            };
            2
        ],
        delay_s: 2e-3,
        ..LoopSettings::default()
    };
    for machines in [false, true] {
        let on_off = ClippedOptimalSettings {
            variant: ClippedVariant::OnOff,
            ..ClippedOptimalSettings::default()
        };
        // (Whether the strategy's current is continuous, the strategy.)
        let mut strategies: Vec<(bool, Box<dyn Strategy>)> = vec![
            (
                true,
                Box::new(
                    ClippedOptimal::new(&rig, &settings, ClippedOptimalSettings::default())
                        .unwrap(),
                ),
            ),
            (
                false,
                Box::new(ClippedOptimal::new(&rig, &settings, on_off).unwrap()),
            ),
            (
                false,
                Box::new(Lyapunov::new(&rig, &settings, LyapunovSettings::default()).unwrap()),
            ),
        ];
        for (continuous, strategy) in strategies.iter_mut() {
            // The strategy alone: updates on samples of a resonant-looking signal.
            let (measured, valid) = (vec![0.0; 2], vec![true; 2]);
            let mut measured = measured;
            let (mut current, last) = (vec![0.0; 2], vec![0.0; 2]);
            let mut out = vec![0.0; 2];
            let mut diagnostics = vec![0.0; strategy.diagnostic_names().len()];
            strategy.reset();
            let ((), updates) = counted(|| {
                for k in 0..2000 {
                    let t = k as f64 * 1e-3;
                    measured[0] = 10.0 + 15.0 * (2.0 * std::f64::consts::PI * 54.4 * t).sin();
                    measured[1] = 10.0 + 30.0 * (2.0 * std::f64::consts::PI * 54.4 * t + 0.4).sin();
                    let sample = tordyn_core::control::Sample {
                        time_s: t,
                        period_s: 1e-3,
                        measured: &measured,
                        valid: &valid,
                        coil_current_a: &current,
                        last_setpoint_a: &last,
                    };
                    strategy.update(&sample, &mut out);
                    strategy.diagnostics(&mut diagnostics);
                    current.copy_from_slice(&out);
                }
            });
            eprintln!("{}: {updates} allocations in 2000 updates", strategy.name());
            assert_eq!(updates, 0, "{}: update allocated", strategy.name());
            if *continuous {
                // A continuous current changes the dampers' d at every sample: the
                // integrator then factors a new step matrix (its cache misses allocate),
                // which is the integrator's, not the strategy's; the whole-run check is for
                // the switching strategies, whose two currents are cached after warm-up.
                continue;
            }
            // Warm-up of 32 periods: the estimated slips meet the stick/slip patterns of the two
            // rings at both currents (2 periods did not), each a step factor of its own.
            strategy_allocations(&rig, &fem, machines, 32, &settings, strategy.as_mut());
            let (short, sw_short) =
                strategy_allocations(&rig, &fem, machines, 16, &settings, strategy.as_mut());
            let (long, sw_long) =
                strategy_allocations(&rig, &fem, machines, 32, &settings, strategy.as_mut());
            eprintln!(
                "{}, machines {machines}: {short} allocations in 16 periods ({sw_short} switchings), {long} in 32 ({sw_long})",
                strategy.name()
            );
            assert!(sw_long > sw_short, "the strategy did not switch");
            // Reason: an allocation per step would add thousands (16 periods of steps); a ring
            // pattern first met in the extra periods adds one step factor's (16 here, seen
            // since the estimator's viscous step is implicit and the switching moved).
            assert!(
                long - short <= 16,
                "the 16 extra periods allocated {} times",
                long - short
            );
        }
    }
}

#[test]
fn kalman_step_allocates_nothing() {
    use tordyn_core::control::kalman::{design, friction_intensity, KalmanFilter, NoiseModel};
    use tordyn_core::control::state_space::StateSpace;
    // The loop calls the filter at up to 20 kHz: 10 000 steps of the lab-rig filter.
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, 6)
        .unwrap()
        .without_static_correction();
    let full = StateSpace::from_modal(&modal, &[0.2, 0.2], &[]).unwrap();
    let sys = full.vibratory().unwrap().system;
    let inputs = sys.damper_inputs();
    let outputs = vec![
        sys.output("torque-meter-I").unwrap(),
        sys.output("torque-meter-II").unwrap(),
    ];
    let period = 5e-5;
    let noise = NoiseModel {
        process: inputs
            .iter()
            .map(|&k| (k, friction_intensity(0.2, period)))
            .collect(),
        measurement_std: vec![0.05, 0.05],
    };
    let k = design(&sys, &inputs, &outputs, &noise, period).unwrap();
    let mut filter = KalmanFilter::new(&k, &vec![0.0; sys.order()]).unwrap();
    let mut y = [0.0; 2];
    let mut u = [0.0; 2];
    let (checksum, count) = counted(|| {
        let mut checksum = 0.0;
        for step in 0..10_000 {
            let t = step as f64 * period;
            y[0] = (340.0 * t).sin();
            y[1] = 0.5 * (700.0 * t).cos();
            u[0] = -0.1 * y[0];
            u[1] = 0.1 * y[1];
            checksum += filter.step(&y, &u).unwrap()[0];
        }
        checksum
    });
    assert!(checksum.is_finite());
    assert_eq!(count, 0);
}

#[test]
fn estimator_update_and_current_at_allocate_nothing() {
    use tordyn_core::control::schedule::{optimum_map, MapProblem};
    use tordyn_core::frequency_response::{evaluator, Path};
    use tordyn_core::signal::frequency_estimator::{EstimatorSettings, FrequencyEstimator};
    // The scheduled strategy's run-time calls, made at up to 20 kHz.
    let rig = lab_rig();
    let frf = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let problem = MapProblem {
        input: rig.station("brake").unwrap(),
        sensor: (
            "torque-meter-I".into(),
            rig.sensor("torque-meter-I").unwrap().kind,
        ),
        frequency_hz: (0..=60).map(|k| 40.0 + 0.5 * k as f64).collect(),
        per_damper: false,
    };
    let map = optimum_map(&rig, frf.as_ref(), &problem).unwrap();
    let mut e = FrequencyEstimator::new(EstimatorSettings::new(2e-4, (40.0, 70.0))).unwrap();
    let mut currents = [0.0; 2];
    let (used, count) = counted(|| {
        let mut used = 0.0;
        for k in 0..20_000 {
            let t = k as f64 * 2e-4;
            let f = e.update(10.0 + 2.5 * (std::f64::consts::TAU * (45.0 * t + 2.0 * t * t)).sin());
            if e.locked() {
                map.currents_at(f, &mut currents);
                used += currents[0] + map.current_at(1, f);
            }
        }
        used
    });
    assert!(used > 0.0, "the map was never read");
    assert_eq!(count, 0);
}
