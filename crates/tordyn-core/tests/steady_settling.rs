//! The steady state near a lightly damped resonance: a run stops only when the change still to
//! come (the beat of the free modes against the forced response, the slow mode of the machines)
//! is within its tolerance, so its amplitudes agree with a run converged a hundred times tighter.

mod common;

use common::lab_rig;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::steady::{steady_point, SteadyDrive, SteadySettings};

/// Stick-slip steady states of the lab rig at and beside its resonances, with the machines in
/// the loop and with the ideal drive, against the same point at a tolerance of 2e-5: every
/// sensor's load-frequency amplitude within the default tolerance (2e-3, its warping half
/// included). The period-to-period test alone stopped 3.7e-3 to 8.1e-3 short in the first three
/// cases (after 11-12 periods of the 43-126 they need).
#[test]
fn steady_states_near_resonance_agree_with_a_converged_run() {
    let rig = lab_rig();
    let s = FemStructure::new(&rig, &rig.mesh);
    let machines = SteadyDrive::Machines(Default::default());
    let cases = [
        (machines, 40.0, 55.5, 0.0),
        (machines, 40.0, 112.0, 0.0),
        (machines, 40.0, 112.0, 1.0),
        (machines, 2.5, 54.0, 0.5),
        (SteadyDrive::Ideal, 2.5, 54.5, 0.0),
    ];
    for (drive, amplitude, f, i) in cases {
        let settings = SteadySettings {
            load: (rig.station("brake").unwrap(), amplitude),
            drive,
            ..SteadySettings::default()
        };
        let p = steady_point(&rig, &s, f, i, &settings).unwrap();
        let converged = SteadySettings {
            tolerance: 2e-5,
            max_duration_s: 30.0,
            ..settings
        };
        let q = steady_point(&rig, &s, f, i, &converged).unwrap();
        assert!(p.periodic && q.periodic, "{f} Hz {i} A");
        let estimate = p.remaining_change.unwrap();
        assert!(estimate <= 0.5 * settings.tolerance, "{estimate}");
        for (a, b) in p.amplitudes.iter().zip(&q.amplitudes) {
            let error = ((a.fft - b.fft) / b.fft).abs();
            eprintln!(
                "{drive:?} {amplitude} N m {f} Hz {i} A {}: {error:.2e} after {} periods at {} steps \
                 (estimate {estimate:.1e}; converged after {})",
                a.sensor, p.periods, p.steps_per_period, q.periods
            );
            assert!(error < settings.tolerance, "{}: {error:e}", a.sensor);
        }
    }
}

/// A point that is not periodic still carries its own check (issue 27): the IEEE benchmark has
/// no structural damping, so the free modes the start excites never decay, and its 0 A points
/// below the first mode beat for ever. Their `amplitude_spread` (the phasor's excursion about
/// its mean over the run's second half) bounds the amplitude: a run eight times longer, ending
/// at another phase of the beat, agrees with the default point within the two spreads, and
/// its spread has not grown (a bounded fluctuation, not a growing one).
#[test]
fn a_persisting_beat_is_bounded_by_its_spread() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/ieee-first-benchmark.toml"
    ))
    .unwrap();
    let ieee = tordyn_core::model::parse_model(&text, "ieee-first-benchmark.toml").unwrap();
    let s = FemStructure::new(&ieee, &ieee.mesh);
    let station = ieee.loads[0].station;
    let amplitude = match ieee.loads[0].kind {
        tordyn_core::model::LoadKind::Harmonic { amplitude_nm, .. } => amplitude_nm,
        _ => panic!("the benchmark's load is harmonic"),
    };
    let settings = SteadySettings {
        load: (station, amplitude),
        ..SteadySettings::resolving(40.0)
    };
    for f in [1.9, 6.0] {
        let p = steady_point(&ieee, &s, f, 0.0, &settings).unwrap();
        let longer = SteadySettings {
            max_duration_s: 8.0 * p.periods as f64 / f,
            tolerance: 1e-6,
            ..settings
        };
        let q = steady_point(&ieee, &s, f, 0.0, &longer).unwrap();
        assert!(
            !p.periodic && !q.periodic,
            "{f} Hz: an undamped beat never repeats"
        );
        let (sp, sq) = (p.amplitude_spread.unwrap(), q.amplitude_spread.unwrap());
        for (a, b) in p.amplitudes.iter().zip(&q.amplitudes) {
            let apart = ((a.fft - b.fft) / b.half_peak_to_peak.max(b.fft)).abs();
            eprintln!(
                "{f} Hz {}: {apart:.2e} apart after {} and {} periods; spreads {sp:.2e}, {sq:.2e}",
                a.sensor, p.periods, q.periods
            );
            assert!(
                apart <= sp + sq,
                "{f} Hz {}: {apart:e} > {sp:e} + {sq:e}",
                a.sensor
            );
        }
        assert!(sp <= settings.tolerance, "{f} Hz: spread {sp:e}");
        // Bounded: the longer run's excursion has not grown (it may shrink where the damper's
        // small viscous part slowly damps the beat).
        assert!(sq <= 2.0 * sp, "{f} Hz: {sp:e} then {sq:e}");
    }
}
