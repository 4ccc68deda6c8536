//! The worst case of eq. (5.1)'s inner maximum and its own check ([`check_worst_case`]) on
//! closed-form modal receptances: the scan grid covers the band as documented, a smooth FRF
//! passes the check (also on a steep flank), and what the check exists for is refused: a peak
//! narrower than the scan step (found on one grid, missed on the shifted one) and rounding
//! noise at the maximum.

use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::control::open_loop::{
    check_worst_case, scan_grid, worst_case, OptimumProblem, WorstCaseDefect, OPTIMUM_TOLERANCE,
};
use tordyn_core::frequency_response::{FrfError, Response};
use tordyn_core::model::{SensorKind, StationId};

/// Modal receptance `sum_r 1 / (k_r (1 - (w/w_r)^2 + 2 i zeta_r w/w_r))`, optionally times
/// `1 + noise sin(1e9 f)`: a perturbation uncorrelated over 1e-7 of f (rounding noise).
struct Modes {
    /// (natural frequency Hz, damping ratio, modal stiffness N m/rad) per mode.
    modes: Vec<(f64, f64, f64)>,
    noise: f64,
}

impl Modes {
    fn closed_form(&self, f_hz: f64) -> Complex64 {
        let h: Complex64 = self
            .modes
            .iter()
            .map(|&(fr, zeta, k)| {
                let r = f_hz / fr;
                1.0 / (k * Complex64::new(1.0 - r * r, 2.0 * zeta * r))
            })
            .sum();
        h * (1.0 + self.noise * (1e9 * f_hz).sin())
    }
}

impl Response for Modes {
    fn response(
        &self,
        _input: StationId,
        _sensor: &SensorKind,
        _damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        Ok(self.closed_form(omega_rad_s / (2.0 * PI)))
    }
}

fn problem(band_hz: (f64, f64), scan_step_hz: f64) -> OptimumProblem {
    OptimumProblem {
        input: 0,
        sensors: vec![("angle".into(), SensorKind::Angle { station: 0 })],
        band_hz,
        scan_step_hz,
        dampers: 1,
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    }
}

#[test]
fn the_scan_grid_covers_the_band_in_equal_steps_of_at_most_the_scan_step() {
    for (band, step) in [
        ((0.1, 150.0), 0.25),
        ((10.0, 200.0), 0.1),
        ((5.0, 15.0), 1.0),
    ] {
        let p = problem(band, step);
        let grid = scan_grid(&p, false);
        // The fewest equal steps that are no longer than `step` (at least two).
        let steps = ((band.1 - band.0) / step).ceil().max(2.0) as usize;
        assert_eq!(grid.len(), steps + 1, "{band:?}");
        assert_eq!((grid[0], *grid.last().unwrap()), band);
        let width = (band.1 - band.0) / steps as f64;
        for w in grid.windows(2) {
            // Equal steps to the rounding of f0 + (f1 - f0) i / n (a few ulp of f1).
            assert!(
                ((w[1] - w[0]) - width).abs() < 1e-12 * band.1,
                "{band:?}: {w:?}"
            );
        }
        // The shifted grid: both ends and the midpoint of every step.
        let shifted = scan_grid(&p, true);
        assert_eq!(shifted.len(), steps + 2);
        assert_eq!((shifted[0], *shifted.last().unwrap()), band);
        for (i, m) in shifted[1..=steps].iter().enumerate() {
            let mid = 0.5 * (grid[i] + grid[i + 1]);
            assert!((m - mid).abs() < 1e-12 * band.1, "{band:?}: {m} vs {mid}");
        }
    }
}

#[test]
fn a_smooth_worst_case_passes_its_check_also_on_a_steep_flank_at_the_band_end() {
    // One mode at 20 Hz, zeta 0.01. A band ending at 0.99 of it, where |H| rises as f^~50: the
    // maximum is |H(f1)|, and its second difference over f (1 +- 1e-7) is ~1e-10 of |H|, while
    // a one-sided difference there would be ~1e-5 (a smoothness test that is not central would
    // refuse a sound result). A band across the resonance, on a very compliant mode (peak
    // 5e7 rad/(N m)): the check's tolerances are relative, so the scale changes nothing.
    let zeta: f64 = 0.01;
    for (band, k) in [((5.0, 19.8), 1.0), ((2.0, 40.0), 1e-6)] {
        let r = Modes {
            modes: vec![(20.0, zeta, k)],
            noise: 0.0,
        };
        let p = problem(band, 0.5);
        let found = worst_case(&r, &p, &[1.0]).unwrap();
        // Closed form: the band's end on the flank, or the resonant peak
        // 1 / (2 zeta sqrt(1 - zeta^2) k) at f_n sqrt(1 - 2 zeta^2).
        let exact = if band.1 < 20.0 {
            r.closed_form(band.1).norm()
        } else {
            1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt() * k)
        };
        eprintln!(
            "band {band:?}: max {:.12e} at {} Hz, closed form {exact:.12e}",
            found.max_frf, found.peak_frequency_hz
        );
        // Golden section to 1e-9 in f at a smooth maximum: the value errs to second order.
        assert!((found.max_frf - exact).abs() < 1e-10 * exact);
        let defect = check_worst_case(&r, &p, &[1.0], &found, OPTIMUM_TOLERANCE).unwrap();
        assert_eq!(defect, None, "band {band:?}");
    }
}

#[test]
fn a_peak_narrower_than_the_scan_step_is_refused_as_grid_dependent() {
    // A spike at 10 Hz (zeta 2e-4: half-power width 4e-3 Hz, peak 2500) on the rising flank of
    // a broad mode at 14 Hz (zeta 0.05, peak ~1000), scanned in 1 Hz steps: 10 Hz is a point of
    // the grid, so the spike is found; on the shifted grid 9.5 and 10.5 Hz see a flank that
    // still rises (the broad mode gains ~40 there, the spike's flanks differ by ~20), and the
    // refinements bracket only the broad peak. (The spike is still smooth on the check's scale:
    // zeta above 1e-4.)
    // The check's tolerance is relative: the verdict is the same for a compliant train and for
    // a stiff one (receptances of ~1e-6 rad/(N m), modal stiffnesses 1e9 times larger).
    for scale in [1.0, 1e9] {
        let r = Modes {
            modes: vec![(10.0, 2e-4, scale), (14.0, 0.05, 0.01 * scale)],
            noise: 0.0,
        };
        let p = problem((5.0, 15.0), 1.0);
        let found = worst_case(&r, &p, &[1.0]).unwrap();
        let spike = r.closed_form(10.0).norm();
        assert!(
            found.max_frf >= spike && found.max_frf > 2000.0 / scale,
            "{found:?}"
        );
        match check_worst_case(&r, &p, &[1.0], &found, OPTIMUM_TOLERANCE).unwrap() {
            Some(WorstCaseDefect::GridDependent { first, again, .. }) => {
                eprintln!("scale {scale}: found {first:.6e}, from the shifted grid {again:.6e}");
                assert!(first == found.max_frf && again < 0.5 * first);
            }
            other => panic!("scale {scale}: a peak narrower than the step passed as {other:?}"),
        }
    }
}

#[test]
fn rounding_noise_at_the_worst_case_is_refused_as_not_smooth() {
    // One resonance (20 Hz, zeta 0.05) times 1 + 1e-4 sin(1e9 f): noise 100x the check's
    // tolerance, uncorrelated between f and f (1 +- 1e-7).
    let r = Modes {
        modes: vec![(20.0, 0.05, 1.0)],
        noise: 1e-4,
    };
    let p = problem((5.0, 40.0), 0.5);
    let found = worst_case(&r, &p, &[1.0]).unwrap();
    match check_worst_case(&r, &p, &[1.0], &found, OPTIMUM_TOLERANCE).unwrap() {
        Some(WorstCaseDefect::NotSmooth {
            frequency_hz, at, ..
        }) => {
            assert_eq!((frequency_hz, at), (found.peak_frequency_hz, found.max_frf));
        }
        other => panic!("noise at the maximum passed as {other:?}"),
    }
    // The same resonance without the noise passes.
    let clean = Modes {
        modes: vec![(20.0, 0.05, 1.0)],
        noise: 0.0,
    };
    let found = worst_case(&clean, &p, &[1.0]).unwrap();
    assert_eq!(
        check_worst_case(&clean, &p, &[1.0], &found, OPTIMUM_TOLERANCE).unwrap(),
        None
    );
}

/// [`Modes`] counting its evaluations.
struct Counted(Modes, std::sync::atomic::AtomicUsize);

impl Response for Counted {
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.0.response(input, sensor, damper_d, omega_rad_s)
    }
}

#[test]
fn the_reported_evaluations_are_the_worst_cases_the_optimizer_computed() {
    let r = Counted(
        Modes {
            modes: vec![(20.0, 0.05, 1.0)],
            noise: 0.0,
        },
        Default::default(),
    );
    let p = problem((5.0, 40.0), 0.5);
    let opt = tordyn_core::control::open_loop::optimize(&r, &p).unwrap();
    let calls = r.1.load(std::sync::atomic::Ordering::Relaxed);
    // Each evaluation is a scan of the whole grid plus refinements; the final worst case is one
    // scan more.
    let per_scan = scan_grid(&p, false).len();
    eprintln!(
        "{} evaluations, {calls} FRF calls, {per_scan} per scan",
        opt.evaluations
    );
    assert!(opt.evaluations >= 1);
    assert!(calls >= (opt.evaluations + 1) * per_scan);
    // Refinements of the one peak: a golden section to 1e-9 of f over two steps is < 60 calls.
    assert!(calls <= (opt.evaluations + 1) * (per_scan + 60));
}
