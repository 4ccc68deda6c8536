//! The FEM model (eq. 3.5) as a [`LinearStructure`]: tridiagonal matrices, O(n) steps.

use num_complex::Complex64;

use super::structure::{Factored, LinearStructure};

/// The LDL^T factors of a symmetric tridiagonal step matrix: `M + a C + b K + alphas` is
/// symmetric positive definite (M positive definite, C and K semi-definite, a, b, alpha >= 0),
/// so the factorization without pivoting is stable; O(n), refilled in place.
struct Tridiagonal<'s> {
    s: &'s FemStructure<'s>,
    /// Pivots d_i of D.
    d: Vec<f64>,
    /// Subdiagonal l_i of the unit lower bidiagonal L.
    l: Vec<f64>,
}

impl Factored for Tridiagonal<'_> {
    fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        let n = self.d.len();
        if n == 0 {
            return true;
        }
        out[0] = rhs[0];
        for i in 1..n {
            out[i] = rhs[i] - self.l[i - 1] * out[i - 1];
        }
        out[n - 1] /= self.d[n - 1];
        for i in (0..n - 1).rev() {
            out[i] = out[i] / self.d[i] - self.l[i] * out[i + 1];
        }
        out.iter().all(|v| v.is_finite())
    }
    fn refactor(&mut self, a: f64, b: f64, alphas: &[f64]) -> bool {
        let (s, n) = (self.s, self.d.len());
        for i in 0..n {
            self.d[i] = s.m.diag[i] + a * s.c.diag[i] + b * s.k.diag[i];
        }
        for (j, &alpha) in alphas.iter().enumerate() {
            if let Some(k) = s.damper_dof[j] {
                self.d[k] += alpha;
            }
        }
        let scale = self.d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            if i > 0 {
                let off = s.m.off[i - 1] + a * s.c.off[i - 1] + b * s.k.off[i - 1];
                let l = off / self.d[i - 1];
                self.l[i - 1] = l;
                self.d[i] -= l * off;
            }
            // A pivot not clearly positive: singular (or not definite) to working precision.
            let clear = self.d[i] > 1e-300 * scale && self.d[i].is_finite();
            if !clear {
                return false;
            }
        }
        true
    }
}
use crate::assembly::chain::SymTridiagonal;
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
    fn mul_mass_into(&self, v: &[f64], out: &mut [f64]) {
        tridiagonal_mul(&self.m, v, out);
    }
    fn mul_damping_into(&self, v: &[f64], out: &mut [f64]) {
        tridiagonal_mul(&self.c, v, out);
    }
    fn mul_stiffness_into(&self, q: &[f64], out: &mut [f64]) {
        tridiagonal_mul(&self.k, q, out);
    }
    fn factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<Box<dyn Factored + '_>> {
        let n = self.k.len();
        let mut f = Tridiagonal {
            s: self,
            d: vec![0.0; n],
            l: vec![0.0; n.saturating_sub(1)],
        };
        f.refactor(a, b, alphas)
            .then(|| Box::new(f) as Box<dyn Factored>)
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
        self.for_each_dissipation(v, |i, p| state[i] += weight * p);
    }
    fn dissipation_of(&self, state: &[f64]) -> Vec<f64> {
        state.to_vec()
    }
    /// The linear harmonic state by the series-form solve, refused (None) when its check
    /// fails: at an undamped resonance the system is singular and a "solution" would be
    /// rounding noise of 1e14 N m.
    fn harmonic_with_stations(
        &self,
        omega: f64,
        loads: &[(StationId, Complex64)],
        d: &[f64],
        stations: &[(StationId, Complex64)],
    ) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
        let w = omega;
        let mut extra: Vec<(usize, Complex64)> = self
            .model
            .dampers
            .iter()
            .enumerate()
            .filter_map(|(j, damper)| {
                self.damper_dof[j].map(|k| (k, ring_impedance(w, damper.ring_inertia_kg_m2, d[j])))
            })
            .collect();
        extra.extend(
            stations
                .iter()
                .filter_map(|&(s, z)| self.dof[self.fem.station_node[s]].map(|k| (k, z))),
        );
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
    /// `v^T C_e v` of every dissipation term, W, handed to `add(term, value)` in the order of
    /// [`LinearStructure::dissipation_names`] (no allocation: called every step).
    fn for_each_dissipation(&self, v: &[f64], mut add: impl FnMut(usize, f64)) {
        let at = |node: usize| self.node_value(node, v);
        for (i, l) in self.fem.links.iter().enumerate() {
            let (a, b) = l.matrices.damping;
            let p = (0..l.elements)
                .map(|j| {
                    let (x, y) = (at(l.first_node + j), at(l.first_node + j + 1));
                    a * (x * x + y * y) + 2.0 * b * x * y
                })
                .sum();
            add(i, p);
        }
        let damped = self
            .model
            .rigid_bodies
            .iter()
            .filter(|b| b.external_damping_nms_per_rad > 0.0);
        for (i, body) in damped.enumerate() {
            let w = at(self.fem.station_node[body.station]);
            add(
                self.fem.links.len() + i,
                body.external_damping_nms_per_rad * w * w,
            );
        }
    }
}

/// `out = A x` for a symmetric tridiagonal A.
fn tridiagonal_mul(a: &SymTridiagonal, x: &[f64], out: &mut [f64]) {
    let n = a.len();
    for i in 0..n {
        out[i] = a.diag[i] * x[i];
    }
    for i in 0..n.saturating_sub(1) {
        out[i] += a.off[i] * x[i + 1];
        out[i + 1] += a.off[i] * x[i];
    }
}
