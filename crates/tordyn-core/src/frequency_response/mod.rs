//! Linear frequency response of the train with viscous MR dampers (paper sec. 5: the friction
//! term of eq. 2.1 neglected, as for eq. 5.1), by three independent paths behind one trait:
//! the FEM model ([`FemResponse`]), the hybrid model's exact dynamic stiffness
//! ([`exact::ExactResponse`]) and the modal model ([`crate::modal::reduced::ModalModel`]).
//!
//! With a ring of inertia J_r coupled through viscous d, the ring's equation
//! `-omega^2 J_r Theta_r = i omega d (Theta_s - Theta_r)` is condensed into the station's
//! diagonal as the impedance `z = i omega d (-omega^2 J_r) / (i omega d - omega^2 J_r)`, which
//! keeps the dynamic stiffness `D(omega) = K - omega^2 M + i omega C + Z` tridiagonal: one O(n)
//! complex solve per frequency. `d -> 0` gives the free-ring train, `d -> infinity` adds the
//! ring inertia (lock-up).

use std::cell::RefCell;

use num_complex::Complex64;

use crate::assembly::series::{ChainMatrices, SeriesWork, SolveCheck};
use crate::assembly::{FemModel, RingState};
use crate::model::{MeshSettings, Model, SensorKind, StationId};

/// Why a frequency response could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrfError {
    #[error("the excitation station `{0}` is fixed")]
    FixedInput(String),
    #[error("one damping value per damper is needed: {expected} dampers, {found} values")]
    DamperCount { expected: usize, found: usize },
    #[error("the dynamic stiffness is singular at {frequency_hz} Hz (an undamped resonance on the grid?)")]
    Singular { frequency_hz: f64 },
    /// The solved system fails its residual check: the result would be rounding noise.
    #[error("the response at {frequency_hz} Hz fails its residual check ({residual:.1e} > {bound:.0e}): the stiffness contrast of the model is beyond what double precision resolves")]
    Residual {
        frequency_hz: f64,
        residual: f64,
        bound: f64,
    },
}

/// Largest accepted relative residual of a solved FEM dynamic-stiffness system (see
/// [`crate::assembly::series::SolveCheck`]): the series-form solve reaches ~1e-15.
pub const FRF_RESIDUAL_BOUND: f64 = 1e-8;

/// Largest accepted amplification of a solved system (element torques over applied torque, a
/// lower bound of the condition number): beyond it the rounding alone can make a relative
/// error above ~1e-5, and the system is treated as singular (an undamped resonance).
pub const AMPLIFICATION_BOUND: f64 = 1e11;

/// The verdict on a solve's check at `frequency_hz`.
pub(crate) fn accept(check: Option<SolveCheck>, frequency_hz: f64) -> Result<(), FrfError> {
    let c = check.ok_or(FrfError::Singular { frequency_hz })?;
    if c.amplification > AMPLIFICATION_BOUND {
        return Err(FrfError::Singular { frequency_hz });
    }
    if c.residual > FRF_RESIDUAL_BOUND {
        return Err(FrfError::Residual {
            frequency_hz,
            residual: c.residual,
            bound: FRF_RESIDUAL_BOUND,
        });
    }
    Ok(())
}

/// One coefficient per damper, or the error every path reports.
pub(crate) fn check_damper_count(model: &Model, damper_d: &[f64]) -> Result<(), FrfError> {
    if damper_d.len() == model.dampers.len() {
        Ok(())
    } else {
        Err(FrfError::DamperCount {
            expected: model.dampers.len(),
            found: damper_d.len(),
        })
    }
}

/// Complex ring angle for a station angle `station`: `Theta_r = i w d Theta_s / (i w d - w^2 J_r)`
/// (0 for a ring without coupling, d = 0).
pub fn ring_angle(
    omega_rad_s: f64,
    ring_inertia_kg_m2: f64,
    d_nms_per_rad: f64,
    station: Complex64,
) -> Complex64 {
    if d_nms_per_rad == 0.0 {
        return Complex64::default();
    }
    let iwd = Complex64::new(0.0, omega_rad_s * d_nms_per_rad);
    iwd * station / (iwd - omega_rad_s * omega_rad_s * ring_inertia_kg_m2)
}

/// Ring impedance added to its station's dynamic stiffness, N m/rad:
/// `z = i w d (-w^2 J_r) / (i w d - w^2 J_r)`. With `a = w d`, `c = w^2 J_r` that is
/// `(-a^2 c + i a c^2) / (a^2 + c^2)`, evaluated through the ratio `t` of the smaller to the
/// larger of `a`, `c` (Smith's form): two real divisions, no overflow of the squares.
pub fn ring_impedance(omega_rad_s: f64, ring_inertia_kg_m2: f64, d_nms_per_rad: f64) -> Complex64 {
    let a = omega_rad_s * d_nms_per_rad;
    let c = omega_rad_s * omega_rad_s * ring_inertia_kg_m2;
    if d_nms_per_rad == 0.0 || c == 0.0 {
        return Complex64::new(0.0, 0.0);
    }
    if a.abs() >= c.abs() {
        let t = c / a;
        let q = c / (1.0 + t * t);
        Complex64::new(-q, q * t)
    } else {
        let t = a / c;
        let q = a / (1.0 + t * t);
        Complex64::new(-q * t, q)
    }
}

pub mod block;
pub mod exact;
pub mod motors;
pub mod peak;

pub mod surface;

/// Complex amplitude of a sensor per unit harmonic torque at a station.
pub trait Response: Send + Sync {
    /// Response of `sensor` to a unit torque (1 N m) at `input`, at `omega_rad_s`, with viscous
    /// coefficient `damper_d[j]` (N m s/rad) in damper `j`. Units: N m per N m for torque
    /// sensors, rad/(N m) for angle, rad/s/(N m) for speed.
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError>;

    /// The receptances at `omega_rad_s` with every ring uncoupled, from which
    /// [`block::PortBlock::response`] makes the response at any damper coefficients: one set
    /// of solves per frequency instead of one per (frequency, d) point. None for a path
    /// without one (or with more than [`block::MAX_PORTS`] damper stations); an error where
    /// the uncoupled system fails its own checks. Either way the caller then solves point by
    /// point.
    fn port_block(
        &self,
        _input: StationId,
        _sensor: &SensorKind,
        _omega_rad_s: f64,
    ) -> Option<Result<block::PortBlock, FrfError>> {
        None
    }
}

/// Which computation of the frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Path {
    /// FEM model (eq. 3.5) on the model file's mesh.
    #[default]
    Fem,
    /// Hybrid model, exact dynamic stiffness (no truncation).
    Exact,
    /// Hybrid modal model (eq. 3.4) with the static correction of the truncated modes, as
    /// many modes as a 1 % accuracy target against [`Path::Exact`] needs.
    Modal,
}

impl Path {
    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Path::Fem => "fem",
            Path::Exact => "hybrid-exact",
            Path::Modal => "hybrid-modal",
        }
    }
}

/// The evaluator of `path` for frequencies up to `f_max_hz`. The modal path is the smallest
/// statically corrected modal model within 1 % of the exact path at every sensor for a torque
/// at the first load's station, on 401 frequencies up to `f_max_hz` and d from 1e-3 to 1e3
/// N m s/rad ([`default_modal_check`]); callers that know their grid use
/// [`crate::modal::truncation::select_modes`] and report the error it returns.
pub fn evaluator<'m>(
    model: &'m Model,
    path: Path,
    f_max_hz: f64,
) -> Result<Box<dyn Response + 'm>, crate::modal::truncation::TruncationError> {
    Ok(match path {
        Path::Fem => Box::new(FemResponse::new(model, &model.mesh)),
        Path::Exact => Box::new(exact::ExactResponse::new(
            model,
            crate::units::hz_to_rad_s(f_max_hz.max(1.0)),
        )),
        Path::Modal => {
            let check = default_modal_check(model, f_max_hz.max(1.0));
            crate::modal::truncation::select_modes(model, &check, &|r| r)?.0
        }
    })
}

/// The check of [`evaluator`]'s modal path: every sensor, a unit torque at the first load's
/// station (else the last station), the midpoints of 400 equal steps up to `f_max_hz` and
/// `f_max_hz` itself, every damper at 13 values from 1e-3 to 1e3 N m s/rad (the optimizer's
/// range). d = 0 and grid points on round fractions of the band are left out: an undamped
/// train's resonance landing exactly on a grid point makes both paths rounding noise there.
pub fn default_modal_check(
    model: &Model,
    f_max_hz: f64,
) -> crate::modal::truncation::TruncationCheck {
    let input = model
        .loads
        .first()
        .map_or(model.stations.len() - 1, |l| l.station);
    let frequencies = (1..=400)
        .map(|i| f_max_hz * (i as f64 - 0.5) / 400.0)
        .chain(std::iter::once(f_max_hz))
        .collect();
    let d: Vec<f64> = (0..13).map(|k| 10f64.powf(-3.0 + 0.5 * k as f64)).collect();
    crate::modal::truncation::TruncationCheck::every_sensor(model, input, frequencies, &d)
}

/// FEM frequency response for one mesh.
pub struct FemResponse<'m> {
    model: &'m Model,
    fem: FemModel,
    free_index: Vec<Option<usize>>,
    /// K, M and C of the free nodes in element form.
    chain: ChainMatrices,
}

thread_local! {
    /// Buffers of the FRF solve, reused over the grid (one set per worker thread).
    static FRF_WORK: RefCell<SeriesWork<Complex64>> = RefCell::new(SeriesWork::default());
}

impl<'m> FemResponse<'m> {
    /// Assemble the model (free rings; the rings enter through their impedance).
    pub fn new(model: &'m Model, mesh: &MeshSettings) -> Self {
        let fem = FemModel::assemble(model, mesh, RingState::Free);
        let free: Vec<usize> = (0..fem.len()).filter(|&i| !fem.fixed[i]).collect();
        let mut free_index = vec![None; fem.len()];
        for (k, &i) in free.iter().enumerate() {
            free_index[i] = Some(k);
        }
        let chain = fem.free_chain();
        FemResponse {
            model,
            fem,
            free_index,
            chain,
        }
    }
}

impl FemResponse<'_> {
    /// The reading of `sensor` from the solution in `work`; torques from the solve's twists,
    /// so a near-rigid coupling's torque is not a difference of nearly equal angles.
    fn read(&self, sensor: &SensorKind, w: f64, work: &SeriesWork<Complex64>) -> Complex64 {
        let zero = Complex64::new(0.0, 0.0);
        let theta = |node: usize| self.free_index[node].map_or(zero, |k| work.x[k]);
        match *sensor {
            SensorKind::Torque {
                element,
                position_m,
            } => {
                let g = self.fem.torque_gauge(element, position_m);
                let z = Complex64::new(g.stiffness_nm_per_rad, w * g.damping_nms_per_rad);
                let twist = match (self.free_index[g.node], self.free_index[g.node + 1]) {
                    (Some(a), Some(b)) if b == a + 1 => work.twist[a],
                    _ => theta(g.node + 1) - theta(g.node),
                };
                z * twist
            }
            SensorKind::Angle { station } => theta(self.fem.station_node[station]),
            SensorKind::Speed { station } => {
                theta(self.fem.station_node[station]) * Complex64::new(0.0, w)
            }
        }
    }

    /// Degree of freedom of a station, None when fixed.
    fn station_dof(&self, station: StationId) -> Option<usize> {
        self.free_index[self.fem.station_node[station]]
    }
}

impl Response for FemResponse<'_> {
    /// One O(n) series-form solve of `D(omega) x = e_input` ([`ChainMatrices::solve`]),
    /// checked by its residual and amplification ([`accept`]).
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let model = self.model;
        check_damper_count(model, damper_d)?;
        let Some(input_dof) = self.station_dof(input) else {
            return Err(FrfError::FixedInput(model.stations[input].name.clone()));
        };
        let w = omega_rad_s;
        let extra: Vec<(usize, Complex64)> = model
            .dampers
            .iter()
            .zip(damper_d)
            .filter_map(|(damper, &d)| {
                self.station_dof(damper.station)
                    .map(|dof| (dof, ring_impedance(w, damper.ring_inertia_kg_m2, d)))
            })
            .collect();
        let frequency_hz = crate::units::rad_s_to_hz(w);
        let one = Complex64::new(1.0, 0.0);
        let zero = Complex64::new(0.0, 0.0);
        FRF_WORK.with(|work| {
            let work = &mut *work.borrow_mut();
            let check = self.chain.solve(
                Complex64::new(0.0, w),
                &extra,
                |i| if i == input_dof { one } else { zero },
                FRF_RESIDUAL_BOUND,
                work,
            );
            accept(check, frequency_hz)?;
            Ok(self.read(sensor, w, work))
        })
    }

    /// `1 + ports` series-form solves of the ring-free `D(omega)`, each checked.
    fn port_block(
        &self,
        input: StationId,
        sensor: &SensorKind,
        omega_rad_s: f64,
    ) -> Option<Result<block::PortBlock, FrfError>> {
        let (stations, damper) = block::ports(self.model, |s| self.station_dof(s).is_some())?;
        let w = omega_rad_s;
        let frequency_hz = crate::units::rad_s_to_hz(w);
        let one = Complex64::new(1.0, 0.0);
        let zero = Complex64::new(0.0, 0.0);
        Some(FRF_WORK.with(|work| {
            let work = &mut *work.borrow_mut();
            block::build(w, input, &stations, damper, |source, readings| {
                let Some(dof) = self.station_dof(source) else {
                    return Err(FrfError::FixedInput(
                        self.model.stations[source].name.clone(),
                    ));
                };
                let check = self.chain.solve(
                    Complex64::new(0.0, w),
                    &[],
                    |i| if i == dof { one } else { zero },
                    FRF_RESIDUAL_BOUND,
                    work,
                );
                let check = check.ok_or(FrfError::Singular { frequency_hz })?;
                readings[0] = self.read(sensor, w, work);
                for (r, &s) in readings[1..].iter_mut().zip(&stations) {
                    *r = self.station_dof(s).map_or(zero, |k| work.x[k]);
                }
                Ok(check)
            })
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(residual: f64, amplification: f64) -> Option<SolveCheck> {
        Some(SolveCheck {
            residual,
            amplification,
        })
    }

    #[test]
    fn the_verdict_refuses_what_its_bounds_exclude_and_says_which_bound() {
        // A solve's check is accepted up to both bounds; beyond the amplification bound (or
        // without a check: a zero pivot) the system counts as singular, beyond the residual
        // bound the result as rounding noise, with the numbers in the error.
        assert_eq!(accept(check(1e-15, 1e3), 7.0), Ok(()));
        assert_eq!(
            accept(check(FRF_RESIDUAL_BOUND, AMPLIFICATION_BOUND), 7.0),
            Ok(())
        );
        for amplification in [1e12, f64::INFINITY] {
            assert_eq!(
                accept(check(1e-15, amplification), 7.0),
                Err(FrfError::Singular { frequency_hz: 7.0 })
            );
        }
        assert_eq!(
            accept(None, 7.0),
            Err(FrfError::Singular { frequency_hz: 7.0 })
        );
        for residual in [3e-8, f64::INFINITY] {
            assert_eq!(
                accept(check(residual, 1e3), 7.0),
                Err(FrfError::Residual {
                    frequency_hz: 7.0,
                    residual,
                    bound: FRF_RESIDUAL_BOUND
                })
            );
        }
    }

    #[test]
    fn each_path_has_its_own_label() {
        // The label names the path in plot titles and JSON results: distinct, so two results
        // of different paths are never labelled alike.
        let names = [Path::Fem, Path::Exact, Path::Modal].map(Path::as_str);
        assert!(names.iter().all(|n| !n.is_empty()), "{names:?}");
        assert!(
            names[0] != names[1] && names[1] != names[2] && names[0] != names[2],
            "{names:?}"
        );
    }
}
