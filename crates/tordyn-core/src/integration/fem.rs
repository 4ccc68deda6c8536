//! The FEM model (eq. 3.5) as a [`LinearStructure`]: tridiagonal matrices, O(n) steps.

use num_complex::Complex64;

use super::structure::{Factored, LinearStructure};

/// An assembled symmetric tridiagonal step matrix (its pivoted solve is O(n) anyway).
struct Tridiagonal {
    diag: Vec<f64>,
    off: Vec<f64>,
}

impl Factored for Tridiagonal {
    fn solve(&self, rhs: &[f64]) -> Option<Vec<f64>> {
        solve_tridiagonal(&self.off, &self.diag, &self.off, rhs)
    }
}
use crate::assembly::chain::{solve_tridiagonal, SymTridiagonal};
use crate::assembly::series::{ChainMatrices, SeriesWork};
use crate::assembly::{FemModel, RingState};
use crate::frequency_response::{accept, ring_angle, ring_impedance, FRF_RESIDUAL_BOUND};
use crate::model::{MeshSettings, Model, SensorKind, StationId};

/// FEM structure for time integration (free rings: they are the integrator's coordinates).
pub struct FemStructure<'m> {
    model: &'m Model,
    fem: FemModel,
    free: Vec<usize>,
    dof: Vec<Option<usize>>,
    k: SymTridiagonal,
    m: SymTridiagonal,
    c: SymTridiagonal,
    /// K, M, C of the free nodes in element form, for the harmonic start.
    chain: ChainMatrices,
    damper_dof: Vec<Option<usize>>,
}

impl<'m> FemStructure<'m> {
    pub fn new(model: &'m Model, mesh: &MeshSettings) -> Self {
        let fem = FemModel::assemble(model, mesh, RingState::Free);
        let keep: Vec<bool> = fem.fixed.iter().map(|f| !f).collect();
        let free: Vec<usize> = (0..fem.len()).filter(|&i| keep[i]).collect();
        let mut dof = vec![None; fem.len()];
        for (k, &i) in free.iter().enumerate() {
            dof[i] = Some(k);
        }
        let damper_dof = model
            .dampers
            .iter()
            .map(|d| dof[fem.station_node[d.station]])
            .collect();
        FemStructure {
            model,
            k: fem.stiffness.restrict(&keep),
            m: fem.mass.restrict(&keep),
            c: fem.damping.restrict(&keep),
            chain: fem.free_chain(),
            fem,
            free,
            dof,
            damper_dof,
        }
    }

    fn node_value(&self, node: usize, x: &[f64]) -> f64 {
        self.dof[node].map_or(0.0, |k| x[k])
    }
}

impl LinearStructure for FemStructure<'_> {
    fn dofs(&self) -> usize {
        self.free.len()
    }
    fn mul_mass(&self, v: &[f64]) -> Vec<f64> {
        self.m.mul_vec(v)
    }
    fn mul_damping(&self, v: &[f64]) -> Vec<f64> {
        self.c.mul_vec(v)
    }
    fn mul_stiffness(&self, q: &[f64]) -> Vec<f64> {
        self.k.mul_vec(q)
    }
    fn factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<Box<dyn Factored + '_>> {
        let mut diag: Vec<f64> = (0..self.k.len())
            .map(|i| self.m.diag[i] + a * self.c.diag[i] + b * self.k.diag[i])
            .collect();
        let off: Vec<f64> = (0..self.k.off.len())
            .map(|i| self.m.off[i] + a * self.c.off[i] + b * self.k.off[i])
            .collect();
        for (j, &alpha) in alphas.iter().enumerate() {
            if let Some(k) = self.damper_dof[j] {
                diag[k] += alpha;
            }
        }
        Some(Box::new(Tridiagonal { diag, off }))
    }
    fn at_damper(&self, j: usize, v: &[f64]) -> f64 {
        self.damper_dof[j].map_or(0.0, |k| v[k])
    }
    fn add_at_damper(&self, j: usize, scale: f64, rhs: &mut [f64]) {
        if let Some(k) = self.damper_dof[j] {
            rhs[k] += scale;
        }
    }
    fn add_torque(&self, station: StationId, torque_nm: f64, rhs: &mut [f64]) {
        if let Some(k) = self.dof[self.fem.station_node[station]] {
            rhs[k] += torque_nm;
        }
    }
    fn uniform_rotation(&self) -> Option<Vec<f64>> {
        (!self.fem.is_grounded()).then(|| vec![1.0; self.free.len()])
    }
    fn at_station(&self, station: StationId, x: &[f64]) -> f64 {
        self.node_value(self.fem.station_node[station], x)
    }
    fn sensor(&self, sensor: &SensorKind, q: &[f64], v: &[f64]) -> f64 {
        match *sensor {
            SensorKind::Torque {
                element,
                position_m,
            } => {
                let g = self.fem.torque_gauge(element, position_m);
                let dq = self.node_value(g.node + 1, q) - self.node_value(g.node, q);
                let dv = self.node_value(g.node + 1, v) - self.node_value(g.node, v);
                g.stiffness_nm_per_rad * dq + g.damping_nms_per_rad * dv
            }
            SensorKind::Angle { station } => self.at_station(station, q),
            SensorKind::Speed { station } => self.at_station(station, v),
        }
    }
    fn dissipation_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .fem
            .links
            .iter()
            .map(|l| self.model.element_name(l.element).to_string())
            .collect();
        names.extend(
            self.model
                .rigid_bodies
                .iter()
                .filter(|b| b.external_damping_nms_per_rad > 0.0)
                .map(|b| b.name.clone()),
        );
        names
    }
    fn dissipation_state_len(&self) -> usize {
        self.dissipation_names().len()
    }
    fn accumulate_dissipation(&self, state: &mut [f64], v: &[f64], weight: f64) {
        for (acc, p) in state.iter_mut().zip(self.dissipation(v)) {
            *acc += weight * p;
        }
    }
    fn dissipation_of(&self, state: &[f64]) -> Vec<f64> {
        state.to_vec()
    }
    /// The linear harmonic state by the series-form solve, refused (None) when its check
    /// fails: at an undamped resonance the system is singular and a "solution" would be
    /// rounding noise of 1e14 N m.
    fn harmonic(
        &self,
        omega: f64,
        loads: &[(StationId, Complex64)],
        d: &[f64],
    ) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
        let w = omega;
        let extra: Vec<(usize, Complex64)> = self
            .model
            .dampers
            .iter()
            .enumerate()
            .filter_map(|(j, damper)| {
                self.damper_dof[j].map(|k| (k, ring_impedance(w, damper.ring_inertia_kg_m2, d[j])))
            })
            .collect();
        let mut rhs = vec![Complex64::default(); self.k.len()];
        for &(s, t) in loads {
            if let Some(k) = self.dof[self.fem.station_node[s]] {
                rhs[k] += t;
            }
        }
        let mut work = SeriesWork::default();
        let check = self.chain.solve(
            Complex64::new(0.0, w),
            &extra,
            |i| rhs[i],
            FRF_RESIDUAL_BOUND,
            &mut work,
        );
        accept(check, crate::units::rad_s_to_hz(w)).ok()?;
        let x = work.x;
        let rings = self
            .model
            .dampers
            .iter()
            .enumerate()
            .map(|(j, damper)| {
                let s = self.damper_dof[j].map_or(Complex64::default(), |k| x[k]);
                ring_angle(w, damper.ring_inertia_kg_m2, d[j], s)
            })
            .collect();
        Some((x, rings))
    }
}

impl FemStructure<'_> {
    /// `v^T C_e v` per dissipation term, W.
    fn dissipation(&self, v: &[f64]) -> Vec<f64> {
        let at = |node: usize| self.node_value(node, v);
        let mut out: Vec<f64> = self
            .fem
            .links
            .iter()
            .map(|l| {
                let (a, b) = l.matrices.damping;
                (0..l.elements)
                    .map(|j| {
                        let (x, y) = (at(l.first_node + j), at(l.first_node + j + 1));
                        a * (x * x + y * y) + 2.0 * b * x * y
                    })
                    .sum()
            })
            .collect();
        for body in self
            .model
            .rigid_bodies
            .iter()
            .filter(|b| b.external_damping_nms_per_rad > 0.0)
        {
            let w = at(self.fem.station_node[body.station]);
            out.push(body.external_damping_nms_per_rad * w * w);
        }
        out
    }
}
