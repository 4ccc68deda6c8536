//! The FEM model (eq. 3.5) as a [`LinearStructure`]: tridiagonal matrices, O(n) steps.

use num_complex::Complex64;

use super::structure::{nan_unless_finite, Factored, LinearStructure};

/// The LDL^T factors of a symmetric tridiagonal step matrix: `M + a C + b K + alphas` is
/// symmetric positive definite (M positive definite, C and K semi-definite, a, b, alpha >= 0),
/// so the factorization without pivoting is stable; O(n), refilled in place. The pivots are
/// kept as reciprocals: the back substitution multiplies instead of dividing (a division costs
/// 4-5 multiplications' throughput, and the solve runs once or more per step).
struct Tridiagonal<'s> {
    s: &'s FemStructure<'s>,
    /// Reciprocal pivots 1 / d_i of D.
    d_inv: Vec<f64>,
    /// Subdiagonal l_i of the unit lower bidiagonal L.
    l: Vec<f64>,
}

impl Factored for Tridiagonal<'_> {
    fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        let n = self.d_inv.len();
        if n == 0 {
            return true;
        }
        let (rhs, out) = (&rhs[..n], &mut out[..n]);
        // L y = rhs, then L^T x = D^-1 y; `probe` is NaN iff an entry is not finite
        // ([`nan_unless_finite`]), which folds the finiteness check into the last sweep.
        let mut y = rhs[0];
        out[0] = y;
        for ((o, r), l) in out[1..].iter_mut().zip(&rhs[1..]).zip(&self.l) {
            y = r - l * y;
            *o = y;
        }
        let mut x = out[n - 1] * self.d_inv[n - 1];
        out[n - 1] = x;
        let mut probe = nan_unless_finite(x);
        for ((o, d), l) in out[..n - 1]
            .iter_mut()
            .rev()
            .zip(self.d_inv[..n - 1].iter().rev())
            .zip(self.l.iter().rev())
        {
            x = *o * d - l * x;
            *o = x;
            probe += nan_unless_finite(x);
        }
        probe == 0.0
    }
    fn refactor(&mut self, a: f64, b: f64, alphas: &[f64]) -> bool {
        let (s, n) = (self.s, self.d_inv.len());
        let (m, c, k) = (&s.m, &s.c, &s.k);
        // The diagonal first (d_inv holds it until its pivot is found), for the scale.
        for (((d, md), cd), kd) in self.d_inv.iter_mut().zip(&m.diag).zip(&c.diag).zip(&k.diag) {
            *d = md + a * cd + b * kd;
        }
        for (j, &alpha) in alphas.iter().enumerate() {
            if let Some(k) = s.damper_dof[j] {
                self.d_inv[k] += alpha;
            }
        }
        let scale = self.d_inv.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut previous = 0.0;
        for i in 0..n {
            let mut pivot = self.d_inv[i];
            if i > 0 {
                let off = m.off[i - 1] + a * c.off[i - 1] + b * k.off[i - 1];
                let l = off * previous;
                self.l[i - 1] = l;
                pivot -= l * off;
            }
            // A pivot not clearly positive: singular (or not definite) to working precision.
            if !(pivot > 1e-300 * scale && pivot.is_finite()) {
                return false;
            }
            previous = 1.0 / pivot;
            self.d_inv[i] = previous;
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
    fn mul_restoring_into(&self, v: &[f64], q: &[f64], s: f64, out: &mut [f64], _: &mut [f64]) {
        restoring_mul(&self.c, &self.k, v, q, s, out);
    }
    fn factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<Box<dyn Factored + '_>> {
        let n = self.k.len();
        let mut f = Tridiagonal {
            s: self,
            d_inv: vec![0.0; n],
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
        (2 * self.dofs()).saturating_sub(1)
    }
    /// Sums `weight v_i^2` and `weight v_i v_(i+1)` (2n - 1 numbers, two vectorized passes): every
    /// term's `v^T C_e v` is a combination of them, split at the end ([`Self::dissipation_of`]).
    fn accumulate_dissipation(&self, state: &mut [f64], v: &[f64], weight: f64) {
        let n = v.len();
        if n == 0 {
            return;
        }
        let (squares, products) = state.split_at_mut(n);
        for (s, x) in squares.iter_mut().zip(v) {
            *s += weight * x * x;
        }
        for ((s, x), y) in products.iter_mut().zip(v).zip(&v[1..]) {
            *s += weight * x * y;
        }
    }
    fn dissipation_of(&self, state: &[f64]) -> Vec<f64> {
        let n = self.dofs();
        let (squares, products) = state.split_at(n.min(state.len()));
        // Sum of weight v_x^2 at a node (0 at a fixed one), of weight v_x v_(x+1) on an element.
        let square = |node: usize| self.dof[node].map_or(0.0, |k| squares[k]);
        let product = |node: usize| match (self.dof[node], self.dof[node + 1]) {
            (Some(k), Some(_)) => products[k],
            _ => 0.0,
        };
        let mut out: Vec<f64> = self
            .fem
            .links
            .iter()
            .map(|l| {
                let (a, b) = l.matrices.damping;
                (0..l.elements)
                    .map(|j| {
                        let x = l.first_node + j;
                        a * (square(x) + square(x + 1)) + 2.0 * b * product(x)
                    })
                    .sum()
            })
            .collect();
        out.extend(
            self.model
                .rigid_bodies
                .iter()
                .filter(|b| b.external_damping_nms_per_rad > 0.0)
                .map(|b| b.external_damping_nms_per_rad * square(self.fem.station_node[b.station])),
        );
        out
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

/// `out = A x` for a symmetric tridiagonal A, one pass over the rows (no bounds checks inside:
/// every slice of the interior rows has their length).
fn tridiagonal_mul(a: &SymTridiagonal, x: &[f64], out: &mut [f64]) {
    let n = a.len();
    let (d, o) = (&a.diag, &a.off);
    match n {
        0 => return,
        1 => {
            out[0] = d[0] * x[0];
            return;
        }
        _ => {}
    }
    out[0] = d[0] * x[0] + o[0] * x[1];
    out[n - 1] = d[n - 1] * x[n - 1] + o[n - 2] * x[n - 2];
    let m = n - 2;
    let (rows, dc) = (&mut out[1..n - 1], &d[1..n - 1]);
    let (ol, or) = (&o[..m], &o[1..=m]);
    let (xl, xc, xr) = (&x[..m], &x[1..=m], &x[2..m + 2]);
    for i in 0..m {
        rows[i] = dc[i] * xc[i] + ol[i] * xl[i] + or[i] * xr[i];
    }
}

/// `out = C v + K (q + s v)` for symmetric tridiagonal C and K, fused into one pass over the
/// rows ([`LinearStructure::mul_restoring_into`]: the step's and the holding torques' product).
fn restoring_mul(
    c: &SymTridiagonal,
    k: &SymTridiagonal,
    v: &[f64],
    q: &[f64],
    s: f64,
    out: &mut [f64],
) {
    let n = c.len();
    let u = |i: usize| q[i] + s * v[i];
    match n {
        0 => return,
        1 => {
            out[0] = c.diag[0] * v[0] + k.diag[0] * u(0);
            return;
        }
        _ => {}
    }
    out[0] = c.diag[0] * v[0] + k.diag[0] * u(0) + c.off[0] * v[1] + k.off[0] * u(1);
    out[n - 1] = c.diag[n - 1] * v[n - 1]
        + k.diag[n - 1] * u(n - 1)
        + c.off[n - 2] * v[n - 2]
        + k.off[n - 2] * u(n - 2);
    let m = n - 2;
    let rows = &mut out[1..n - 1];
    let (cd, kd) = (&c.diag[1..n - 1], &k.diag[1..n - 1]);
    let (cl, cr, kl, kr) = (&c.off[..m], &c.off[1..=m], &k.off[..m], &k.off[1..=m]);
    let (vl, vc, vr) = (&v[..m], &v[1..=m], &v[2..m + 2]);
    let (ql, qc, qr) = (&q[..m], &q[1..=m], &q[2..m + 2]);
    for i in 0..m {
        // u = q + s v at the three nodes, recomputed per row: no scratch, and the loop has no
        // carried dependence (it vectorizes).
        let (ul, uc, ur) = (ql[i] + s * vl[i], qc[i] + s * vc[i], qr[i] + s * vr[i]);
        rows[i] =
            cd[i] * vc[i] + cl[i] * vl[i] + cr[i] * vr[i] + (kd[i] * uc + kl[i] * ul + kr[i] * ur);
    }
}
