//! The shipped lab rig against the paper's figures (sec. 5, Figs. 7 and 10).

mod common;

use common::lab_rig;
use tordyn_core::assembly::RingState;
use tordyn_core::frequency_response::{FemResponse, Response};
use tordyn_core::modal::{analyze_modes, ModeOptions};
use tordyn_core::numeric::golden_section_min;
use tordyn_core::units::hz_to_rad_s;
use tordyn_core::Model;

fn elastic_hz(rings: RingState) -> Vec<f64> {
    let modal = analyze_modes(
        &lab_rig(),
        &ModeOptions {
            count: 4,
            rings,
            ..ModeOptions::default()
        },
    )
    .unwrap();
    modal
        .modes
        .iter()
        .filter(|m| !m.rigid)
        .map(|m| m.frequency_hz)
        .collect()
}

#[test]
fn free_ring_frequencies_are_the_measured_54_4_and_112_7_hz() {
    let f = elastic_hz(RingState::Free);
    for (got, want) in f.iter().zip([54.4, 112.7]) {
        assert!(((got - want) / want).abs() < 0.005, "{got} Hz vs {want} Hz");
    }
}

#[test]
fn locked_ring_frequencies_drop_to_about_49_and_85_hz() {
    let f = elastic_hz(RingState::Locked);
    for (got, want) in f.iter().zip([49.0, 85.0]) {
        assert!(((got - want) / want).abs() < 0.03, "{got} Hz vs {want} Hz");
    }
}

/// max over 20-150 Hz of |torque at torque-meter I / brake torque| with both dampers at d.
fn worst_case_response(frf: &FemResponse, model: &Model, d: f64) -> f64 {
    let input = model.station("brake").unwrap();
    let sensor = model.sensor("torque-meter-I").unwrap().kind;
    let dampers = vec![d; model.dampers.len()];
    let at = |f_hz: f64| {
        frf.response(input, &sensor, &dampers, hz_to_rad_s(f_hz))
            .unwrap()
            .norm()
    };
    // Grid of 0.05 Hz, then golden-section refinement around the best grid point.
    let (mut best_f, mut best) = (20.0, 0.0);
    for i in 0..=2600 {
        let f = 20.0 + 0.05 * i as f64;
        let v = at(f);
        if v > best {
            (best_f, best) = (f, v);
        }
    }
    let neg = |f: f64| -at(f);
    -golden_section_min(neg, best_f - 0.05, best_f + 0.05, 1e-6).1
}

/// Quick linear FRF scan for the open-loop optimum of eq. (5.1) before the damper optimizer
/// exists: the paper's d0 is 1.0-1.5 N m s/rad per damper, realized at about 1 A.
#[test]
fn open_loop_optimum_lies_at_1_0_to_1_5_nms_per_rad() {
    let model = lab_rig();
    let frf = FemResponse::new(&model, &model.mesh);
    // Coarse logarithmic scan, then golden section on log d.
    let grid: Vec<f64> = (0..=24)
        .map(|i| 0.2 * 50f64.powf(i as f64 / 24.0))
        .collect();
    let values: Vec<f64> = grid
        .iter()
        .map(|&d| worst_case_response(&frf, &model, d))
        .collect();
    let i = (0..grid.len())
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap();
    assert!(
        i > 0 && i < grid.len() - 1,
        "minimum at the edge of the scan"
    );
    let (log_d0, min_max) = golden_section_min(
        |ld| worst_case_response(&frf, &model, ld.exp()),
        grid[i - 1].ln(),
        grid[i + 1].ln(),
        1e-4,
    );
    let d0 = log_d0.exp();
    let passive = worst_case_response(&frf, &model, 0.2); // i = 0 A: d = 0.2 N m s/rad
    eprintln!("lab rig: d0 = {d0:.4} N m s/rad per damper, min max FRF = {min_max:.4}, passive (0 A) = {passive:.4}, reduction {:.2}", passive / min_max);
    // The paper's claims (sec. 5): d0 in 1.0-1.5 N m s/rad, a large cut of the worst case.
    assert!((1.0..=1.5).contains(&d0), "d0 = {d0}");
    assert!(
        passive / min_max > 2.0,
        "the optimum must cut the worst-case response more than 2x"
    );
    // The library's optimizer (its own frequency scan and search) on the same FRF and band
    // against this test's independent scan and golden sections.
    use tordyn_core::control::open_loop::{optimize, worst_case, OptimumProblem};
    let problem = OptimumProblem {
        input: model.station("brake").unwrap(),
        sensors: vec![(
            "torque-meter-I".into(),
            model.sensor("torque-meter-I").unwrap().kind,
        )],
        band_hz: (20.0, 150.0),
        scan_step_hz: 0.05,
        dampers: 2,
        per_damper: false,
        d_range: (0.2, 10.0),
        resonances_hz: Vec::new(),
    };
    let opt = optimize(&frf, &problem).unwrap();
    let lib_passive = worst_case(&frf, &problem, &[0.2, 0.2]).unwrap().max_frf;
    let lib_d0 = opt.optimal_damping_nms_per_rad[0];
    let (ed, em, ep) = (
        (lib_d0 - d0) / d0,
        (opt.worst_case.max_frf - min_max) / min_max,
        (lib_passive - passive) / passive,
    );
    eprintln!("optimizer: d0 = {lib_d0:.6} ({ed:.2e}), min max FRF {:.6} ({em:.2e}), passive {lib_passive:.6} ({ep:.2e})", opt.worst_case.max_frf);
    // Reason: the test's golden section on ln d stops at 1e-4 (so d0 to ~1e-4); observed
    // 1.5e-5, so 2e-4.
    assert!(ed.abs() < 2e-4, "optimizer d0 {lib_d0} vs {d0}");
    // Reason: both refine the peak in frequency (golden sections to 1e-6 Hz) and the minimum
    // over d is flat to first order where the two peaks meet: observed 1.0e-10, so 1e-9.
    assert!(
        em.abs() < 1e-9,
        "optimizer min max {} vs {min_max}",
        opt.worst_case.max_frf
    );
    // Reason: peak refinement to 1e-6 Hz on a smooth peak is second order: observed 6.3e-13,
    // so 1e-11.
    assert!(ep.abs() < 1e-11, "passive {lib_passive} vs {passive}");
    // d0 through the RD-2087-01 table (linear between 0.5 A: 0.25 and 1 A: 1.3 N m s/rad).
    let current = 0.5 + 0.5 * (d0 - 0.25) / (1.3 - 0.25);
    assert!((0.85..=1.1).contains(&current), "i0 = {current} A");
}

/// The ring impedance must reproduce the structural limits: d -> 0 puts the FRF peaks at the
/// free-ring frequencies, d -> infinity at the locked-ring ones.
#[test]
fn frf_peaks_move_from_free_to_locked_frequencies() {
    let model = lab_rig();
    let frf = FemResponse::new(&model, &model.mesh);
    let input = model.station("brake").unwrap();
    let sensor = model.sensor("torque-meter-I").unwrap().kind;
    let peaks = |d: f64| -> Vec<f64> {
        let f: Vec<f64> = (0..=26000).map(|i| 20.0 + 0.005 * i as f64).collect();
        let a: Vec<f64> = f
            .iter()
            .map(|&fh| {
                frf.response(input, &sensor, &[d, d], hz_to_rad_s(fh))
                    .unwrap()
                    .norm()
            })
            .collect();
        (1..a.len() - 1)
            .filter(|&i| a[i] > a[i - 1] && a[i] > a[i + 1] && a[i] > 0.05)
            .map(|i| f[i])
            .collect()
    };
    let free = elastic_hz(RingState::Free);
    let locked = elastic_hz(RingState::Locked);
    for (d, expect) in [(1e-6, &free), (1e6, &locked)] {
        let p = peaks(d);
        for want in expect.iter().take(2) {
            let near = p
                .iter()
                .map(|f| (f - want).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(near < 0.02, "d = {d}: no peak near {want} Hz in {p:?}");
        }
    }
}
