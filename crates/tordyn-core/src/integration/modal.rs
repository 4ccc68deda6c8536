//! The hybrid modal model (eq. 3.4, without the ring coordinates, which the integrator owns)
//! as a [`LinearStructure`].

use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;

use super::dense::Ldlt;
use super::structure::{Factored, LinearStructure};

/// LDL^T factors of the small dense step matrix (N ~ a dozen modes, symmetric positive
/// definite), by the integrator's own sequential kernel: refilled in place for every event sub-step, no allocation, no threads.
/// A factor made once (the cached nominal steps) also keeps its inverse: each solve is then
/// one N x N product instead of two dependent triangular sweeps.
struct Dense<'s> {
    s: &'s ModalStructure<'s>,
    ldlt: Ldlt,
    /// Row-major inverse, empty when refactored in place.
    inverse: Vec<f64>,
}

impl Factored for Dense<'_> {
    fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        if self.inverse.is_empty() {
            return self.ldlt.solve_into(rhs, out);
        }
        for (o, row) in out.iter_mut().zip(self.inverse.chunks_exact(rhs.len())) {
            *o = row.iter().zip(rhs).map(|(a, b)| a * b).sum();
        }
        out.iter().all(|v| v.is_finite())
    }
    fn refactor(&mut self, a: f64, b: f64, alphas: &[f64]) -> bool {
        let s = self.s;
        self.inverse.clear();
        self.ldlt
            .factor_filled(|m| s.fill_step_matrix(a, b, alphas, m))
    }
}
use crate::assembly::{HybridModel, RingState};
use crate::frequency_response::{ring_angle, ring_impedance};
use crate::modal::exact::damping_by_element;
use crate::modal::hybrid::modal_torque;
use crate::modal::reduced::ModalModel;
use crate::model::{ElementId, Model, SensorKind, StationId};

/// Modal structure: coordinates are the modal amplitudes xi_m.
pub struct ModalStructure<'m> {
    model: &'m Model,
    hybrid: HybridModel<'m>,
    modal: ModalModel<'m>,
    /// Per element: (name, N x N damping form).
    damping_parts: Vec<(String, Vec<Vec<f64>>)>,
    /// Torque of each mode per sensor: (elastic, rate) coefficients.
    sensor_rows: Vec<(Vec<f64>, Vec<f64>)>,
    /// Per station: the modes' angles there, `V_m(x_s)` (contiguous for the per-step products).
    columns: Vec<Vec<f64>>,
    /// Per damper: its station.
    damper_station: Vec<StationId>,
    /// Modal inertias gamma_m^2 and stiffnesses gamma_m^2 omega_m^2.
    inertia: Vec<f64>,
    stiffness: Vec<f64>,
    /// The structural damping matrix, row-major N x N (contiguous for the per-step products
    /// and the event sub-steps' refactorizations).
    damping: Vec<f64>,
}

impl<'m> ModalStructure<'m> {
    pub fn new(modal: ModalModel<'m>) -> Self {
        let model = modal.model;
        let hybrid = HybridModel::new(model, RingState::Free);
        let n = modal.modes.len();
        let mut damping_parts: Vec<(String, Vec<Vec<f64>>)> = Vec::new();
        for a in 0..n {
            for b in 0..n {
                for (k, (name, v)) in damping_by_element(&hybrid, &modal.modes[a], &modal.modes[b])
                    .into_iter()
                    .enumerate()
                {
                    if damping_parts.len() <= k {
                        damping_parts.push((name, vec![vec![0.0; n]; n]));
                    }
                    damping_parts[k].1[a][b] = v;
                }
            }
        }
        let sensor_rows = model
            .sensors
            .iter()
            .map(|s| match s.kind {
                SensorKind::Torque {
                    element,
                    position_m,
                } => {
                    let elastic: Vec<f64> = modal
                        .modes
                        .iter()
                        .map(|m| modal_torque(&hybrid, m, element, position_m))
                        .collect();
                    let ratio = match element {
                        ElementId::Shaft(i) => model.shafts[i].retardation_time_s,
                        ElementId::Coupling(i) => {
                            model.couplings[i].damping_nms_per_rad
                                / model.couplings[i].stiffness_nm_per_rad
                        }
                    };
                    let rate = elastic.iter().map(|e| e * ratio).collect();
                    (elastic, rate)
                }
                _ => (Vec::new(), Vec::new()),
            })
            .collect();
        let columns = (0..model.stations.len())
            .map(|s| modal.modes.iter().map(|m| m.station_angle[s]).collect())
            .collect();
        let inertia = modal.modes.iter().map(|m| m.modal_inertia_kg_m2).collect();
        let stiffness = modal
            .modes
            .iter()
            .map(|m| m.modal_inertia_kg_m2 * m.omega_rad_s * m.omega_rad_s)
            .collect();
        ModalStructure {
            model,
            hybrid,
            damping_parts,
            sensor_rows,
            columns,
            damper_station: model.dampers.iter().map(|d| d.station).collect(),
            inertia,
            stiffness,
            damping: modal.structural_damping.concat(),
            modal,
        }
    }

    fn column(&self, station: StationId) -> Vec<f64> {
        self.columns[station].clone()
    }
}

impl LinearStructure for ModalStructure<'_> {
    fn dofs(&self) -> usize {
        self.modal.modes.len()
    }
    fn mul_mass_into(&self, v: &[f64], out: &mut [f64]) {
        for ((o, m), x) in out.iter_mut().zip(&self.inertia).zip(v) {
            *o = m * x;
        }
    }
    fn mul_damping_into(&self, v: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(self.damping.chunks_exact(v.len())) {
            *o = row.iter().zip(v).map(|(a, b)| a * b).sum();
        }
    }
    fn mul_stiffness_into(&self, q: &[f64], out: &mut [f64]) {
        for ((o, k), x) in out.iter_mut().zip(&self.stiffness).zip(q) {
            *o = k * x;
        }
    }
    fn mul_restoring_into(&self, v: &[f64], q: &[f64], s: f64, out: &mut [f64], _: &mut [f64]) {
        let rows = self.damping.chunks_exact(v.len());
        for ((((o, row), k), qi), vi) in out.iter_mut().zip(rows).zip(&self.stiffness).zip(q).zip(v)
        {
            let damping: f64 = row.iter().zip(v).map(|(a, b)| a * b).sum();
            *o = damping + k * (qi + s * vi);
        }
    }
    fn factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<Box<dyn Factored + '_>> {
        let n = self.dofs();
        let mut f = Dense {
            s: self,
            ldlt: Ldlt::new(n),
            inverse: Vec::new(),
        };
        if !f.refactor(a, b, alphas) {
            return None;
        }
        let mut inverse = vec![0.0; n * n];
        f.ldlt.inverse_into(&mut inverse).then(|| {
            f.inverse = inverse;
            Box::new(f) as Box<dyn Factored>
        })
    }
    fn at_damper(&self, j: usize, v: &[f64]) -> f64 {
        self.at_station(self.damper_station[j], v)
    }
    fn add_at_damper(&self, j: usize, scale: f64, rhs: &mut [f64]) {
        self.add_torque(self.damper_station[j], scale, rhs);
    }
    fn add_torque(&self, station: StationId, torque_nm: f64, rhs: &mut [f64]) {
        for (r, c) in rhs.iter_mut().zip(&self.columns[station]) {
            *r += c * torque_nm;
        }
    }
    fn uniform_rotation(&self) -> Option<Vec<f64>> {
        let k = self.modal.modes.iter().position(|m| m.rigid)?;
        let mut u = vec![0.0; self.dofs()];
        u[k] = 1.0 / self.modal.modes[k].station_angle[0];
        Some(u)
    }
    fn at_station(&self, station: StationId, x: &[f64]) -> f64 {
        self.columns[station]
            .iter()
            .zip(x)
            .map(|(c, v)| c * v)
            .sum()
    }
    fn sensor(&self, sensor: &SensorKind, q: &[f64], v: &[f64]) -> f64 {
        match *sensor {
            SensorKind::Torque { .. } => {
                match self.model.sensors.iter().position(|s| &s.kind == sensor) {
                    Some(i) => {
                        let (elastic, rate) = &self.sensor_rows[i];
                        elastic.iter().zip(q).map(|(e, x)| e * x).sum::<f64>()
                            + rate.iter().zip(v).map(|(r, x)| r * x).sum::<f64>()
                    }
                    None => f64::NAN,
                }
            }
            SensorKind::Angle { station } => self.at_station(station, q),
            SensorKind::Speed { station } => self.at_station(station, v),
        }
    }
    fn dissipation_names(&self) -> Vec<String> {
        self.damping_parts.iter().map(|(n, _)| n.clone()).collect()
    }
    fn dissipation_state_len(&self) -> usize {
        let n = self.dofs();
        n * n
    }
    fn accumulate_dissipation(&self, state: &mut [f64], v: &[f64], weight: f64) {
        // Running sum of weight * v v^T, its upper triangle (the sum is symmetric); the
        // per-element split is tr(D_e S) at the end.
        let n = v.len();
        for i in 0..n {
            let wi = weight * v[i];
            for (s, vj) in state[i * n + i..(i + 1) * n].iter_mut().zip(&v[i..]) {
                *s += wi * vj;
            }
        }
    }
    fn dissipation_of(&self, state: &[f64]) -> Vec<f64> {
        let n = self.dofs();
        // tr(D S) with S symmetric and only its upper triangle summed: each off-diagonal
        // entry stands for S_ij and S_ji.
        self.damping_parts
            .iter()
            .map(|(_, d)| {
                (0..n)
                    .map(|i| {
                        d[i][i] * state[i * n + i]
                            + (i + 1..n)
                                .map(|j| (d[i][j] + d[j][i]) * state[i * n + j])
                                .sum::<f64>()
                    })
                    .sum()
            })
            .collect()
    }
    fn harmonic_with_stations(
        &self,
        omega: f64,
        loads: &[(StationId, Complex64)],
        d: &[f64],
        stations: &[(StationId, Complex64)],
    ) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
        let n = self.dofs();
        let w = omega;
        let u: Vec<Vec<f64>> = self
            .model
            .dampers
            .iter()
            .map(|dm| self.column(dm.station))
            .collect();
        let z: Vec<Complex64> = self
            .model
            .dampers
            .iter()
            .zip(d)
            .map(|(dm, &dj)| ring_impedance(w, dm.ring_inertia_kg_m2, dj))
            .collect();
        let mat = Mat::<Complex64>::from_fn(n, n, |i, j| {
            let mode = &self.modal.modes[i];
            let k = if i == j {
                mode.modal_inertia_kg_m2 * (mode.omega_rad_s * mode.omega_rad_s - w * w)
            } else {
                0.0
            };
            Complex64::new(k, w * self.modal.structural_damping[i][j])
                + z.iter()
                    .zip(&u)
                    .map(|(zj, uj)| zj * (uj[i] * uj[j]))
                    .sum::<Complex64>()
                + stations
                    .iter()
                    .map(|&(s, zs)| {
                        let c = &self.columns[s];
                        zs * (c[i] * c[j])
                    })
                    .sum::<Complex64>()
        });
        let mut f = vec![Complex64::default(); n];
        for &(s, t) in loads {
            for (fi, m) in f.iter_mut().zip(&self.modal.modes) {
                *fi += t * m.station_angle[s];
            }
        }
        let r = Mat::<Complex64>::from_fn(n, 1, |i, _| f[i]);
        let x = mat.partial_piv_lu().solve(&r);
        let xs: Vec<Complex64> = (0..n).map(|i| x[(i, 0)]).collect();
        let rings = self
            .model
            .dampers
            .iter()
            .zip(d)
            .zip(&u)
            .map(|((dm, &dj), uj)| {
                let s: Complex64 = uj.iter().zip(&xs).map(|(a, b)| b * *a).sum();
                ring_angle(w, dm.ring_inertia_kg_m2, dj, s)
            })
            .collect();
        Some((xs, rings))
    }
}

impl ModalStructure<'_> {
    /// The step matrix `M + a C + b K + sum_j alpha_j u_j u_j^T` into `m` (row-major N x N):
    /// row by row from the contiguous damping matrix, then one rank-one update per ring with
    /// a term (event location refactors it for every trial sub-step).
    fn fill_step_matrix(&self, a: f64, b: f64, alphas: &[f64], m: &mut [f64]) {
        let n = self.dofs();
        for (i, (row, damping)) in m
            .chunks_exact_mut(n)
            .zip(self.damping.chunks_exact(n))
            .enumerate()
        {
            for (e, c) in row.iter_mut().zip(damping) {
                *e = a * c;
            }
            row[i] += self.inertia[i] + b * self.stiffness[i];
        }
        for (&alpha, &station) in alphas.iter().zip(&self.damper_station) {
            if alpha == 0.0 {
                continue;
            }
            let u = &self.columns[station];
            for (row, ui) in m.chunks_exact_mut(n).zip(u) {
                let scaled = alpha * ui;
                for (e, uj) in row.iter_mut().zip(u) {
                    *e += scaled * uj;
                }
            }
        }
    }

    /// The hybrid model behind the modes.
    pub fn hybrid(&self) -> &HybridModel<'_> {
        &self.hybrid
    }
}
