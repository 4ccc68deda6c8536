//! The modal model of the hybrid train (paper eqs. 3.3-3.4): N analytic modes plus one
//! coordinate per damper ring,
//!
//! `M_0 r'' + (D_0 + D_C(d)) r' + K_0 r = F(t)`,
//!
//! with `M_0 = diag(gamma_m^2, J_j)`, `K_0 = diag(gamma_m^2 omega_m^2, 0)`, `D_0` the
//! projection of the Voigt, external, coupling and rigid-body damping on the modes (diagonal
//! when the damping is proportional, full otherwise) and `D_C` the dampers' coupling matrix:
//! damper j at station s adds `d_j u u^T` with `u = (V_1(x_s), ..., V_N(x_s), -e_j)`.
//! The frequency-response and time-domain analyses use it through this API.
//!
//! The frequency response adds by default the static (residual-flexibility) correction of
//! the truncated modes ([`super::residual`]): the structure's receptance between two points
//! is `Phi (K_0 - omega^2 M_0 + i omega D_0)^-1 Phi^T + R_N`, and the damper rings, condensed
//! into their impedances, act on it through the receptances between the input, the damper
//! stations and the sensor (a rank-R update, as the motors in
//! [`crate::frequency_response::motors`]). Without the correction this is eq. (3.4) exactly.

use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;

use crate::assembly::series::SolveCheck;
use crate::assembly::{HybridModel, RingState};
use crate::frequency_response::block::{self, PortBlock};
use crate::frequency_response::{ring_impedance, FrfError, Response};
use crate::model::{ElementId, Model, SensorKind, StationId};
use crate::numeric::solve_dense;

use super::exact::{exact_modes, modal_forms, ExactError, ExactMode};
use super::residual::{residual, StaticFlexibility};

/// Dense matrices of eq. (3.4), row-major, size N + R.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalMatrices {
    /// M_0: modal inertias and ring inertias, kg m^2.
    pub mass: Vec<Vec<f64>>,
    /// D_0 + D_C, N m s/rad.
    pub damping: Vec<Vec<f64>>,
    /// K_0, N m/rad.
    pub stiffness: Vec<Vec<f64>>,
}

/// Modal model of eq. (3.4).
#[derive(Debug, Clone)]
pub struct ModalModel<'m> {
    pub model: &'m Model,
    hybrid: HybridModel<'m>,
    /// The modes kept (rigid mode first when the train is free).
    pub modes: Vec<ExactMode>,
    /// `D_0`, N x N, N m s/rad (in modal coordinates).
    pub structural_damping: Vec<Vec<f64>>,
    /// Elastic static flexibility for the residual correction of the frequency response;
    /// `None`: plain truncation (eq. 3.4 as it stands).
    flexibility: Option<StaticFlexibility>,
}

impl<'m> ModalModel<'m> {
    /// The `count` lowest modes, with the static correction of the truncated ones.
    pub fn with_modes(model: &'m Model, count: usize) -> Result<Self, ExactError> {
        let hybrid = HybridModel::new(model, RingState::Free);
        let modes = exact_modes(&hybrid, count)?.modes;
        let structural_damping = modes
            .iter()
            .map(|a| {
                modes
                    .iter()
                    .map(|b| modal_forms(&hybrid, a, b).damping)
                    .collect()
            })
            .collect();
        let flexibility = Some(StaticFlexibility::new(model).ok_or(ExactError::StaticFlexibility)?);
        Ok(ModalModel {
            model,
            hybrid,
            modes,
            structural_damping,
            flexibility,
        })
    }

    /// The same modes without the static correction: the plain truncated eq. (3.4), as the
    /// time-domain integrator uses it.
    pub fn without_static_correction(mut self) -> Self {
        self.flexibility = None;
        self
    }

    /// Whether the frequency response includes the truncated modes' static contribution.
    pub fn has_static_correction(&self) -> bool {
        self.flexibility.is_some()
    }

    /// The model of the `count` lowest of these modes (at most all of them), same correction:
    /// trying mode counts needs one eigen-solution.
    pub fn truncated(&self, count: usize) -> Self {
        let n = count.clamp(1, self.modes.len());
        ModalModel {
            model: self.model,
            hybrid: self.hybrid.clone(),
            modes: self.modes[..n].to_vec(),
            structural_damping: self.structural_damping[..n]
                .iter()
                .map(|row| row[..n].to_vec())
                .collect(),
            flexibility: self.flexibility.clone(),
        }
    }

    /// Every mode below `factor` times `f_max_hz` (the paper's choice: 1.5), at least `minimum`.
    pub fn for_band(
        model: &'m Model,
        f_max_hz: f64,
        factor: f64,
        minimum: usize,
    ) -> Result<Self, ExactError> {
        let hybrid = HybridModel::try_resolving(
            model,
            RingState::Free,
            crate::units::hz_to_rad_s(factor * f_max_hz),
        )
        .map_err(ExactError::TooLarge)?;
        let below = hybrid.natural_frequencies_below(crate::units::hz_to_rad_s(factor * f_max_hz));
        Self::with_modes(model, below.max(minimum))
    }

    /// Number of modal coordinates N.
    pub fn mode_count(&self) -> usize {
        self.modes.len()
    }

    /// Size N + R of eq. (3.4) (R damper rings).
    pub fn size(&self) -> usize {
        self.modes.len() + self.model.dampers.len()
    }

    /// Matrices of eq. (3.4) for viscous damper coefficients `damper_d` (N m s/rad, one per
    /// damper). These are the plain truncation (the root locus and the time-domain model use
    /// them); the static correction enters only [`Response::response`], where its
    /// frequency-independent flexibility has no coordinate of its own. The error that
    /// implies is [`super::truncation::estimate`] of `self.clone().without_static_correction()`.
    pub fn matrices(&self, damper_d: &[f64]) -> ModalMatrices {
        let n = self.modes.len();
        let size = self.size();
        let mut m = vec![vec![0.0; size]; size];
        let mut d = vec![vec![0.0; size]; size];
        let mut k = vec![vec![0.0; size]; size];
        for (i, mode) in self.modes.iter().enumerate() {
            m[i][i] = mode.modal_inertia_kg_m2;
            k[i][i] = mode.modal_inertia_kg_m2 * mode.omega_rad_s * mode.omega_rad_s;
            d[i][..n].copy_from_slice(&self.structural_damping[i]);
        }
        for (j, (damper, &dj)) in self.model.dampers.iter().zip(damper_d).enumerate() {
            m[n + j][n + j] = damper.ring_inertia_kg_m2;
            let mut u: Vec<f64> = self
                .modes
                .iter()
                .map(|md| md.station_angle[damper.station])
                .collect();
            u.resize(size, 0.0);
            u[n + j] = -1.0;
            for a in 0..size {
                for b in 0..size {
                    d[a][b] += dj * u[a] * u[b];
                }
            }
        }
        ModalMatrices {
            mass: m,
            damping: d,
            stiffness: k,
        }
    }

    /// Generalized force of a unit torque at `station`: `Q_m = V_m(x_s)` (rings: 0).
    pub fn excitation(&self, station: StationId) -> Vec<f64> {
        let mut f: Vec<f64> = self
            .modes
            .iter()
            .map(|m| m.station_angle[station])
            .collect();
        f.resize(self.size(), 0.0);
        f
    }

    /// Output row: the sensor reading is `row . r` for complex amplitudes r at `omega_rad_s`.
    /// Torque: `sum_m G J_E V_m'(x) (1 + i omega tau) xi_m` (shaft) or `(k + i omega d) dV_m`.
    pub fn sensor_row(&self, sensor: &SensorKind, omega_rad_s: f64) -> Vec<Complex64> {
        let w = omega_rad_s;
        let mut row: Vec<Complex64> = self
            .modes
            .iter()
            .map(|m| match *sensor {
                SensorKind::Torque {
                    element,
                    position_m,
                } => {
                    let elastic = super::hybrid::modal_torque(&self.hybrid, m, element, position_m);
                    self.torque_factor(element, w) * elastic
                }
                SensorKind::Angle { station } => Complex64::new(m.station_angle[station], 0.0),
                SensorKind::Speed { station } => Complex64::new(0.0, w * m.station_angle[station]),
            })
            .collect();
        row.resize(self.size(), Complex64::default());
        row
    }

    /// Complex over elastic torque of an element, `1 + i omega tau` (Voigt shaft) or
    /// `1 + i omega c / k` (coupling).
    fn torque_factor(&self, element: ElementId, omega_rad_s: f64) -> Complex64 {
        let w = omega_rad_s;
        match element {
            ElementId::Shaft(i) => Complex64::new(1.0, w * self.model.shafts[i].retardation_time_s),
            ElementId::Coupling(i) => {
                let c = &self.model.couplings[i];
                Complex64::new(1.0, w * c.damping_nms_per_rad / c.stiffness_nm_per_rad)
            }
        }
    }

    /// The truncated modes' static reading `R_N` of `sensor` per unit torque at `load`: rad
    /// per N m for an angle, N m per N m for a torque (its elastic part: the Voigt factor
    /// `1 + i omega tau` is 1 at rest), 0 for a speed (`i omega R_N` vanishes at rest) and
    /// without the correction. The state-space export's static correction
    /// ([`crate::control::state_space::StateSpace::from_modal_with_static_correction`]).
    pub fn static_residual(&self, sensor: &SensorKind, load: StationId) -> f64 {
        self.residual_reading(sensor, load, 0.0).re
    }

    /// The truncated modes' static reading of `sensor` per unit torque at `load` (0 without
    /// the correction): [`residual`] of the sensor's functional, with the same complex
    /// factor and `i omega` as the modal rows.
    fn residual_reading(
        &self,
        sensor: &SensorKind,
        load: StationId,
        omega_rad_s: f64,
    ) -> Complex64 {
        let Some(flex) = &self.flexibility else {
            return Complex64::default();
        };
        let angle = |station: StationId| {
            residual(&self.modes, load, flex.angle(station, load), |m| {
                m.station_angle[station]
            })
        };
        match *sensor {
            SensorKind::Torque {
                element,
                position_m,
            } => {
                let field = flex.torque(self.model, element, position_m, load);
                let r = residual(&self.modes, load, field, |m| {
                    super::hybrid::modal_torque(&self.hybrid, m, element, position_m)
                });
                self.torque_factor(element, omega_rad_s) * r
            }
            SensorKind::Angle { station } => Complex64::new(angle(station), 0.0),
            SensorKind::Speed { station } => Complex64::new(0.0, omega_rad_s * angle(station)),
        }
    }
}

impl ModalModel<'_> {
    /// |FRF| at torque-meter I (or the first sensor) for a unit torque at the first load's
    /// station, all dampers at `d`: a convenience for tests and reports.
    pub fn frf_at(&self, model: &Model, f_hz: f64, d: f64) -> f64 {
        let input = model
            .loads
            .first()
            .map_or(model.stations.len() - 1, |l| l.station);
        let sensor = model
            .sensor("torque-meter-I")
            .or(model.sensors.first())
            .map(|s| s.kind);
        match sensor {
            Some(s) => self
                .response(
                    input,
                    &s,
                    &vec![d; model.dampers.len()],
                    crate::units::hz_to_rad_s(f_hz),
                )
                .map_or(f64::NAN, |z| z.norm()),
            None => f64::NAN,
        }
    }
}

impl ModalModel<'_> {
    /// Entry `(i, j)` of the ring-free modal dynamic stiffness
    /// `K_0 - omega^2 M_0 + i omega D_0` at `omega_rad_s`, N m/rad.
    fn dynamic_stiffness(&self, omega_rad_s: f64, i: usize, j: usize) -> Complex64 {
        let w = omega_rad_s;
        let mut z = Complex64::new(0.0, w * self.structural_damping[i][j]);
        if i == j {
            let m = &self.modes[i];
            z += m.modal_inertia_kg_m2 * (m.omega_rad_s * m.omega_rad_s - w * w);
        }
        z
    }
}

impl Response for ModalModel<'_> {
    /// Receptances of the modal structure (with the residual correction) between the input,
    /// the damper stations and the sensor; the rings enter as their impedances `z_j` at their
    /// stations: `(I + H_SS Z) Theta_S = H_S,in`, output `H_a,in - H_a,S Z Theta_S`.
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let model = self.model;
        crate::frequency_response::check_damper_count(model, damper_d)?;
        let w = omega_rad_s;
        let singular = FrfError::Singular {
            frequency_hz: crate::units::rad_s_to_hz(w),
        };
        let n = self.modes.len();
        let a = Mat::<Complex64>::from_fn(n, n, |i, j| self.dynamic_stiffness(w, i, j));
        let points: Vec<StationId> = std::iter::once(input)
            .chain(model.dampers.iter().map(|d| d.station))
            .collect();
        let b = Mat::<Complex64>::from_fn(n, points.len(), |i, p| {
            Complex64::new(self.modes[i].station_angle[points[p]], 0.0)
        });
        let y = a.partial_piv_lu().solve(&b);
        // Receptance of the functional `kind` (modal row `row`) for a unit torque at points[p].
        let receptance = |kind: &SensorKind, row: &[Complex64], p: usize| -> Complex64 {
            (0..n).map(|i| row[i] * y[(i, p)]).sum::<Complex64>()
                + self.residual_reading(kind, points[p], w)
        };
        let out_row = self.sensor_row(sensor, w);
        let direct = receptance(sensor, &out_row, 0);
        let r = model.dampers.len();
        let z: Vec<Complex64> = model
            .dampers
            .iter()
            .zip(damper_d)
            .map(|(dm, &d)| ring_impedance(w, dm.ring_inertia_kg_m2, d))
            .collect();
        let out = if r == 0 || z.iter().all(|z| *z == Complex64::default()) {
            direct
        } else {
            let mut lhs = vec![vec![Complex64::default(); r]; r];
            let mut rhs = vec![Complex64::default(); r];
            for (j, dj) in model.dampers.iter().enumerate() {
                let kind = SensorKind::Angle {
                    station: dj.station,
                };
                let row = self.sensor_row(&kind, w);
                for k in 0..r {
                    lhs[j][k] = receptance(&kind, &row, k + 1) * z[k];
                }
                lhs[j][j] += 1.0;
                rhs[j] = receptance(&kind, &row, 0);
            }
            let theta = solve_dense(lhs, rhs, 0.0).ok_or(singular.clone())?;
            direct
                - (0..r)
                    .map(|k| receptance(sensor, &out_row, k + 1) * z[k] * theta[k])
                    .sum::<Complex64>()
        };
        if out.re.is_finite() && out.im.is_finite() {
            Ok(out)
        } else {
            Err(singular)
        }
    }

    /// One LU factorization of the ring-free modal system per frequency and `1 + ports`
    /// solves with it, each checked by its modal residual and amplification (the same
    /// measures as [`crate::assembly::series::SolveCheck`], in modal coordinates); the
    /// readings are those of [`Response::response`], static correction included.
    fn port_block(
        &self,
        input: StationId,
        sensor: &SensorKind,
        omega_rad_s: f64,
    ) -> Option<Result<PortBlock, FrfError>> {
        // Every damper station is a port (a fixed one has zero receptances), as in `response`.
        let (stations, damper) = block::ports(self.model, |_| true)?;
        let w = omega_rad_s;
        let frequency_hz = crate::units::rad_s_to_hz(w);
        let n = self.modes.len();
        let a = Mat::<Complex64>::from_fn(n, n, |i, j| self.dynamic_stiffness(w, i, j));
        let lu = a.partial_piv_lu();
        let out_row = self.sensor_row(sensor, w);
        Some(block::build(
            w,
            input,
            &stations,
            damper,
            |source, readings| {
                let b = Mat::<Complex64>::from_fn(n, 1, |i, _| {
                    Complex64::new(self.modes[i].station_angle[source], 0.0)
                });
                let y = lu.solve(&b);
                let check = modal_check(&a, &b, &y).ok_or(FrfError::Singular { frequency_hz })?;
                let dot = |row: &mut dyn FnMut(usize) -> Complex64| {
                    (0..n).map(|i| row(i) * y[(i, 0)]).sum::<Complex64>()
                };
                readings[0] = dot(&mut |i| out_row[i]) + self.residual_reading(sensor, source, w);
                for (r, &s) in readings[1..].iter_mut().zip(&stations) {
                    let angle = SensorKind::Angle { station: s };
                    *r = dot(&mut |i| Complex64::new(self.modes[i].station_angle[s], 0.0))
                        + self.residual_reading(&angle, source, w);
                }
                Ok(check)
            },
        ))
    }
}

/// Residual `||b - A y|| / || |A| |y| + |b| ||` and amplification `|| |A| |y| || / ||b||` of
/// the solve `A y = b` (one column; `|re| + |im|` sizes, as the series solve's check); None
/// when `y` is not finite (a singular modal system).
fn modal_check(a: &Mat<Complex64>, b: &Mat<Complex64>, y: &Mat<Complex64>) -> Option<SolveCheck> {
    let n = a.nrows();
    if (0..n).any(|i| !y[(i, 0)].is_finite()) {
        return None;
    }
    let (mut r2, mut terms2, mut scale2, mut b2) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (mut ay, mut terms) = (Complex64::default(), 0.0);
        for j in 0..n {
            let t = a[(i, j)] * y[(j, 0)];
            ay += t;
            terms += t.l1_norm();
        }
        let bi = b[(i, 0)];
        r2 += (bi - ay).l1_norm().powi(2);
        terms2 += terms * terms;
        scale2 += (terms + bi.l1_norm()).powi(2);
        b2 += bi.l1_norm().powi(2);
    }
    let finite_or_inf = |v: f64| if v.is_finite() { v } else { f64::INFINITY };
    Some(SolveCheck {
        residual: finite_or_inf(if scale2 > 0.0 {
            (r2 / scale2).sqrt()
        } else {
            0.0
        }),
        amplification: finite_or_inf(if b2 > 0.0 {
            (terms2 / b2).sqrt()
        } else {
            f64::INFINITY
        }),
    })
}
