//! The open-loop optimum (eq. 5.1) with its scan points from the ring-free port blocks
//! (control/open_loop.rs) against the same search solving every point on its own: the same
//! optimum, on the exact path with one sensor and with two, and on the FEM path.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use num_complex::Complex64;

use common::lab_rig;
use tordyn_core::control::open_loop::{optimize, Optimum, OptimumProblem};
use tordyn_core::frequency_response::block::PortBlock;
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::{FemResponse, FrfError, Response};
use tordyn_core::model::{Model, SensorKind, StationId};
use tordyn_core::units::hz_to_rad_s;

/// A path without port blocks: every point is its own solve (the trait's default).
struct PointByPoint<'a>(&'a dyn Response);

impl Response for PointByPoint<'_> {
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        self.0.response(input, sensor, damper_d, omega_rad_s)
    }
}

/// Forwards both the point solves and the port blocks of a path, counting the point solves:
/// the block scan must leave only the refinements and checks to them.
struct CountingPoints<'a> {
    inner: &'a dyn Response,
    points: AtomicUsize,
}

impl Response for CountingPoints<'_> {
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        self.points.fetch_add(1, Ordering::Relaxed);
        self.inner.response(input, sensor, damper_d, omega_rad_s)
    }

    fn port_block(
        &self,
        input: StationId,
        sensor: &SensorKind,
        omega_rad_s: f64,
    ) -> Option<Result<PortBlock, FrfError>> {
        self.inner.port_block(input, sensor, omega_rad_s)
    }
}

fn problem(rig: &Model, sensors: &[&str]) -> OptimumProblem {
    OptimumProblem {
        input: rig.station("brake").unwrap(),
        sensors: sensors
            .iter()
            .map(|s| (s.to_string(), rig.sensor(s).unwrap().kind))
            .collect(),
        band_hz: (1e-3, 150.0),
        scan_step_hz: 150.0 / 1500.0,
        dampers: rig.dampers.len(),
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    }
}

fn timed(response: &dyn Response, problem: &OptimumProblem) -> (Optimum, f64) {
    let started = Instant::now();
    let opt = optimize(response, problem).unwrap();
    (opt, started.elapsed().as_secs_f64())
}

#[test]
fn block_scan_finds_the_optimum_of_the_point_by_point_scan() {
    let rig = lab_rig();
    let exact = ExactResponse::new(&rig, hz_to_rad_s(150.0));
    let fem = FemResponse::new(&rig, &rig.mesh);
    // (The per-point FEM search with two sensors adds 1.4 s and nothing new.)
    let cases: [(&str, &dyn Response, &[&str]); 3] = [
        ("exact", &exact, &["torque-meter-I"]),
        ("exact", &exact, &["torque-meter-I", "torque-meter-II"]),
        ("fem", &fem, &["torque-meter-I"]),
    ];
    for (path, response, sensors) in cases {
        {
            let p = problem(&rig, sensors);
            let counting = CountingPoints {
                inner: response,
                points: AtomicUsize::new(0),
            };
            let (blocks, t_blocks) = timed(&counting, &p);
            let counted = CountingPoints {
                inner: &PointByPoint(response),
                points: AtomicUsize::new(0),
            };
            let (points, t_points) = timed(&counted, &p);
            let (solves_blocks, solves_points) = (
                counting.points.load(Ordering::Relaxed),
                counted.points.load(Ordering::Relaxed),
            );
            println!("{path} {sensors:?}: {solves_blocks} point solves with the blocks, {solves_points} without");
            // The scan itself comes from the blocks: only the peaks' refinements are solved
            // point by point (each worst case scans 1501 frequencies and refines a few peaks
            // with tens of solves), so a search back on the per-point scan would need > 10x.
            assert!(
                solves_blocks * 10 < solves_points,
                "{path}: {solves_blocks} point solves with the blocks against {solves_points}"
            );
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            let d_err = rel(
                blocks.optimal_damping_nms_per_rad[0],
                points.optimal_damping_nms_per_rad[0],
            );
            let frf_err = rel(blocks.worst_case.max_frf, points.worst_case.max_frf);
            println!(
                "{path} {sensors:?}: d0 {:.12} vs {:.12} ({d_err:.1e}), worst case {:.12} vs \
                 {:.12} ({frf_err:.1e}), {} vs {} evaluations, {t_blocks:.3} s vs \
                 {t_points:.3} s",
                blocks.optimal_damping_nms_per_rad[0],
                points.optimal_damping_nms_per_rad[0],
                blocks.worst_case.max_frf,
                points.worst_case.max_frf,
                blocks.evaluations,
                points.evaluations
            );
            // Reason: the scan values differ from the per-point solves by rounding only and
            // the refined peaks are per-point solves, so the search takes the same steps; a
            // tie broken the other way by rounding could move d0 within the search's 1e-7
            // in ln d, the worst case within its V-shaped 1e-7.
            assert!(d_err <= 1e-7, "{path}: d0 {d_err:.1e}");
            assert!(frf_err <= 1e-9, "{path}: worst case {frf_err:.1e}");
            assert_eq!(blocks.worst_case.sensor, points.worst_case.sensor);
            assert!(
                (blocks.worst_case.peak_frequency_hz - points.worst_case.peak_frequency_hz).abs()
                    <= 1e-6 * points.worst_case.peak_frequency_hz
            );
        }
    }
}
