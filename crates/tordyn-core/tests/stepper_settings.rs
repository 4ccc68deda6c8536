//! The time integrator's contract at its edges: settings it cannot honour are refused (not run
//! with a zero or negative step, nor for no time), and a run of a handful of steps is the start
//! of a longer one.

mod common;

use common::lab_rig;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, Excitation, SimError, SimOptions, Start, SteadyState};
use tordyn_core::model::{Sensor, SensorKind};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

fn load(model: &Model) -> Vec<Excitation> {
    vec![Excitation {
        station: model.station("brake").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: 2.5,
            frequency_hz: 54.0,
            phase_rad: 0.0,
        },
    }]
}

fn options(dt_s: f64, duration_s: f64, record_every: usize) -> SimOptions {
    SimOptions {
        steady: None,
        dt_s,
        duration_s,
        record_every,
        start: Start::Rest,
        friction_nm: vec![0.3; 2],
        viscous_nms_per_rad: vec![1.3; 2],
        coupling: Default::default(),
    }
}

#[test]
fn a_step_duration_or_record_interval_that_is_not_positive_is_refused() {
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let cases = [
        ("zero step", options(0.0, 0.01, 1)),
        ("negative step", options(-1e-4, 0.01, 1)),
        ("NaN step", options(f64::NAN, 0.01, 1)),
        ("zero duration", options(1e-4, 0.0, 1)),
        ("negative duration", options(1e-4, -0.01, 1)),
        ("NaN duration", options(1e-4, f64::NAN, 1)),
        ("zero record interval", options(1e-4, 0.01, 0)),
    ];
    for (what, o) in cases {
        match simulate(&rig, &fem, &load(&rig), &[], &o) {
            Err(SimError::Settings(message)) => {
                assert!(message.contains("must be positive"), "{what}: {message}")
            }
            other => panic!("{what}: expected a settings error, got {other:?}"),
        }
    }
}

#[test]
fn a_run_of_a_few_steps_is_the_start_of_a_longer_run() {
    // Five steps: the short run records every step and agrees bit for bit with the first
    // steps of a long one (the same arithmetic on the same states; only the stopping time
    // differs).
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let dt = 1.0 / (54.0 * 200.0);
    let short = simulate(&rig, &fem, &load(&rig), &[], &options(dt, 5.0 * dt, 1)).unwrap();
    let long = simulate(&rig, &fem, &load(&rig), &[], &options(dt, 400.0 * dt, 1)).unwrap();
    assert_eq!(short.steps, 5);
    assert_eq!(short.time_s.len(), 6, "t = 0 and five steps");
    for (k, t) in short.time_s.iter().enumerate() {
        assert_eq!(*t, k as f64 * dt, "sample {k}");
    }
    for ((name, a), (_, b)) in short.sensors.iter().zip(&long.sensors) {
        assert_eq!(a[..], b[..6], "{name}");
    }
    assert!(
        long.sensors[0].1.iter().any(|v| v.abs() > 1e-3),
        "the load moves the train"
    );
    // Every recorded series is reserved whole before the first step (the stepping loop must
    // not allocate): its capacity is its length, every step or every third step recorded.
    let every_third = simulate(&rig, &fem, &load(&rig), &[], &options(dt, 400.0 * dt, 3)).unwrap();
    for h in [&short, &long, &every_third] {
        let n = h.steps / if h.time_s.len() == h.steps + 1 { 1 } else { 3 } + 1;
        assert_eq!(h.time_s.len(), n);
        assert_eq!(h.time_s.capacity(), n, "time");
        for (name, y) in &h.sensors {
            assert_eq!((y.len(), y.capacity()), (n, n), "{name}");
        }
        for y in h.damper_torque_nm.iter().chain(&h.slip_rad_s) {
            assert_eq!((y.len(), y.capacity()), (n, n), "damper series");
        }
    }
}

fn steady_options(per_period: usize, periods: usize) -> SimOptions {
    SimOptions {
        steady: Some(SteadyState {
            period_steps: per_period,
            tolerance: 1e-6,
            consecutive: 2,
            min_periods: 5,
            sensor_warping: false,
        }),
        friction_nm: vec![0.0; 2],
        ..options(1.0 / (54.0 * per_period as f64), periods as f64 / 54.0, 1)
    }
}

#[test]
fn a_steady_state_period_that_is_not_a_whole_number_of_records_is_refused() {
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    for (period_steps, record_every) in [(0, 1), (7, 2)] {
        let mut o = steady_options(100, 10);
        o.record_every = record_every;
        o.steady.as_mut().unwrap().period_steps = period_steps;
        match simulate(&rig, &fem, &load(&rig), &[], &o) {
            Err(SimError::Settings(m)) => assert!(m.contains("whole number"), "{m}"),
            other => panic!("period {period_steps}, record {record_every}: {other:?}"),
        }
    }
}

#[test]
fn periodicity_is_judged_on_torques_and_speeds_not_on_drifting_angles() {
    // From rest the load's first half-period gives the free train a mean speed: its angles
    // drift without bound while torques and speeds become periodic. With a torque sensor
    // beside an angle sensor the steady state is found; with the angle alone it is judged on
    // the angle and never found.
    let mut rig = lab_rig();
    let brake = rig.station("brake").unwrap();
    rig.sensors.push(Sensor {
        name: "brake-angle".into(),
        kind: SensorKind::Angle { station: brake },
    });
    let fem = FemStructure::new(&rig, &rig.mesh);
    let per = 200;
    let both = simulate(&rig, &fem, &load(&rig), &[], &steady_options(per, 300)).unwrap();
    let outcome = both.steady_state.unwrap();
    assert!(outcome.reached, "{outcome:?}");
    let angle = &both.sensors.last().unwrap().1;
    let n = angle.len();
    let drift = angle[n - 1] - angle[n - 1 - per];
    let swing = angle[n - per..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!("angle drift over the last period {drift:.3e} rad of {swing:.3e} rad");
    assert!(
        drift.abs() > 1e-3 * swing,
        "the angle drifts (not periodic to the 1e-6 tolerance)"
    );
    let mut angle_only = rig.clone();
    angle_only
        .sensors
        .retain(|s| matches!(s.kind, SensorKind::Angle { .. }));
    let fem = FemStructure::new(&angle_only, &angle_only.mesh);
    let alone = simulate(
        &angle_only,
        &fem,
        &load(&angle_only),
        &[],
        &steady_options(per, 60),
    )
    .unwrap();
    assert!(
        !alone.steady_state.unwrap().reached,
        "a drifting angle is not periodic"
    );
}

#[test]
fn a_step_split_into_substeps_for_a_stiff_tanh_band_equals_the_run_at_the_substep() {
    // The tanh law's stick band relaxes at lambda = (M_F / eps + d) / J_r; steps longer than
    // 1 / lambda are split into equal substeps. Splitting is then the same arithmetic as a run
    // whose step is the substep (only the sample times are rounded differently).
    use tordyn_core::damper::TorqueLaw;
    let mut rig = lab_rig();
    let eps = 0.003;
    for d in &mut rig.dampers {
        d.law = TorqueLaw::Tanh {
            regularization_speed_rad_s: eps,
        };
    }
    let (mf, d) = (0.3, 1.3);
    let lambda = rig
        .dampers
        .iter()
        .map(|dm| (mf / eps + d) / dm.ring_inertia_kg_m2)
        .fold(0.0f64, f64::max);
    // 3.5 / lambda: four substeps per step (ceil), one per step at a quarter of it.
    let dt = 3.5 / lambda;
    let fem = FemStructure::new(&rig, &rig.mesh);
    let mut coarse = options(dt, 400.0 * dt, 1);
    coarse.friction_nm = vec![mf; 2];
    let mut fine = options(dt / 4.0, 400.0 * dt, 4);
    fine.friction_nm = vec![mf; 2];
    let a = simulate(&rig, &fem, &load(&rig), &[], &coarse).unwrap();
    let b = simulate(&rig, &fem, &load(&rig), &[], &fine).unwrap();
    assert_eq!(a.time_s.len(), b.time_s.len());
    for ((name, x), (_, y)) in a.sensors.iter().zip(&b.sensors) {
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = x
            .iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        eprintln!("{name}: {worst:.2e} of {scale:.3e}");
        assert!(scale > 1e-3, "{name}: the load moves the train");
        // Only the load's sample times differ (by rounding): 1e-12 of the peak.
        assert!(worst <= 1e-12 * scale, "{name}: {worst:e} of {scale:e}");
    }
}

/// Whether the `samples` recorded over period `p` (1-based) of every non-angle sensor repeat
/// those of period `p - 1` to `tolerance` of the later period's peak.
fn period_repeats(
    h: &tordyn_core::integration::TimeHistory,
    samples: usize,
    p: usize,
    tolerance: f64,
) -> bool {
    h.sensors.iter().all(|(_, y)| {
        let later = &y[1 + (p - 1) * samples..1 + p * samples];
        let earlier = &y[1 + (p - 2) * samples..1 + (p - 1) * samples];
        let scale = later.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        later
            .iter()
            .zip(earlier)
            .all(|(a, b)| (a - b).abs() <= tolerance * scale)
    })
}

#[test]
fn a_steady_state_run_stops_at_the_first_period_that_repeats_often_enough() {
    // The rule as documented: after each whole period, compare it with the one before; stop
    // at the first period from `min_periods` on that ends `consecutive` repeating periods and
    // whose estimated change still to come is within half the tolerance. Recorded every
    // second step, so a period is 100 samples.
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let per = 200;
    let mut o = steady_options(per, 400);
    o.record_every = 2;
    let settings = o.steady.unwrap();
    let h = simulate(&rig, &fem, &load(&rig), &[], &o).unwrap();
    let outcome = h.steady_state.unwrap();
    assert!(outcome.reached, "{outcome:?}");
    assert_eq!(h.steps, outcome.periods * per, "it stops at a period's end");
    let samples = per / 2;
    let mut calm = 0;
    let mut expected = None;
    // Only the recorded periods can be judged: a rule that stops late finds an earlier
    // period here, one that stops early none.
    for p in 2..=outcome.periods {
        calm = if period_repeats(&h, samples, p, settings.tolerance) {
            calm + 1
        } else {
            0
        };
        if calm >= settings.consecutive && p >= settings.min_periods {
            expected = Some(p);
            break;
        }
    }
    eprintln!(
        "stopped after {} periods; repeating from period {expected:?}",
        outcome.periods
    );
    assert!(
        outcome.periods > 2 * settings.min_periods,
        "the transient lasts: {outcome:?}"
    );
    // Not before its periods repeat, and only with the change still to come within bounds.
    assert!(
        expected.is_some_and(|p| p <= outcome.periods),
        "{expected:?}"
    );
    assert!(
        outcome.remaining_change <= 0.5 * settings.tolerance,
        "{outcome:?}"
    );
}

#[test]
fn the_reported_energy_account_adds_up_and_its_residual_is_relative_to_the_exchange() {
    // The fields of the energy balance, as documented: residual = stored change - (work in -
    // dissipated), relative to the largest of |work in|, dissipated and |stored change|.
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let dt = 1.0 / (54.0 * 200.0);
    let h = simulate(&rig, &fem, &load(&rig), &[], &options(dt, 2000.0 * dt, 1)).unwrap();
    let e = &h.energy;
    let structural: f64 = e.structural_dissipation_j.iter().map(|(_, v)| v).sum();
    let dissipated = structural + e.damper_dissipation_j.iter().sum::<f64>();
    assert!(e.work_in_j > 0.0 && dissipated > 0.0 && e.stored_change_j > 0.0);
    assert_eq!(
        e.residual_j,
        e.stored_change_j - (e.work_in_j - dissipated),
        "the residual is the account's difference"
    );
    let scale = e
        .work_in_j
        .abs()
        .max(dissipated)
        .max(e.stored_change_j.abs());
    assert_eq!(e.relative_residual, e.residual_j.abs() / scale);
    // Reason: the trapezoidal rule's energy identity is exact for the discrete solution, so
    // the balance closes to rounding (observed ~1e-14 with stick-slip events): 1e-12.
    assert!(e.relative_residual < 1e-12, "{}", e.relative_residual);
    assert!(e.residual_j.abs() > 0.0 || e.relative_residual == 0.0);
}

#[test]
fn a_train_at_rest_is_periodic_from_the_second_period_for_periods_of_one_or_two_samples() {
    // Nothing moves (a load of zero amplitude): every period repeats the one before, so with
    // `consecutive` 2 and `min_periods` 1 the rule stops at the end of period 3 (period 2 is
    // the first one with a period before it to compare), however short the period.
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let still = vec![Excitation {
        station: rig.station("brake").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: 0.0,
            frequency_hz: 54.0,
            phase_rad: 0.0,
        },
    }];
    for (period_steps, record_every) in [(1, 1), (2, 1), (4, 2), (2, 2)] {
        let mut o = options(1e-4, 1.0, record_every);
        o.steady = Some(SteadyState {
            period_steps,
            tolerance: 1e-6,
            consecutive: 2,
            min_periods: 1,
            sensor_warping: false,
        });
        let h = simulate(&rig, &fem, &still, &[], &o).unwrap();
        let outcome = h.steady_state.unwrap();
        assert!(outcome.reached, "{outcome:?}");
        assert_eq!(
            (outcome.periods, h.steps),
            (3, 3 * period_steps),
            "period of {period_steps} steps, recorded every {record_every}"
        );
    }
}
