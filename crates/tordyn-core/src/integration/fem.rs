//! The FEM model (eq. 3.5) as a [`LinearStructure`]: tridiagonal matrices, O(n) steps.

use num_complex::Complex64;

use super::structure::{nan_unless_finite, Factored, LinearStructure};

/// The twisted factors of a symmetric tridiagonal step matrix `T = M + a C + b K + alphas`:
/// LDL^T eliminated from the top down to the middle row `p = n / 2` and UDU^T from the bottom
/// up to it, meeting at the twist (the "burn at both ends" factorization). T is symmetric
/// positive definite (M positive definite, C and K semi-definite, a, b, alpha >= 0), so
/// elimination without pivoting is stable from either end; O(n), refilled in place.
///
/// Why twisted: a tridiagonal solve is one chain of dependent multiply-adds (each unknown needs
/// the previous one), and on the 80-DOF lab rig its latency, not its arithmetic, was a third
/// of a step. Two chains of n/2, advanced in the same loop, run side by side in the core.
/// The pivots are kept as reciprocals: the substitutions multiply instead of dividing.
struct Tridiagonal<'s> {
    s: &'s FemStructure<'s>,
    /// Reciprocal pivots: 1 / d_i above the twist, 1 / gamma at it, 1 / e_i below it.
    d_inv: Vec<f64>,
    /// Multipliers per off-diagonal i (between rows i and i + 1): `b_i / d_i` (row i
    /// eliminated into row i + 1) for i < p, `b_i / e_(i+1)` (row i + 1 into row i) for i >= p.
    l: Vec<f64>,
}

impl Factored for Tridiagonal<'_> {
    fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        let n = self.d_inv.len();
        if n == 0 {
            return true;
        }
        let (rhs, out, l, d_inv) = (&rhs[..n], &mut out[..n], &self.l[..n - 1], &self.d_inv);
        let p = n / 2;
        // Eliminate towards the twist from both ends in one loop (out holds y above the twist,
        // z below it): rows 1..p from the top, rows n-2 down to p+1 from the bottom.
        // The carried unknowns stay in registers (`above`, `below`): read back from `out`,
        // each link of a chain would add a store-to-load forwarding to its latency.
        let (mut above, mut below) = (rhs[0], rhs[n - 1]);
        out[0] = above;
        out[n - 1] = below;
        let (top_rows, bottom_rows) = (p.saturating_sub(1), (n - 1).saturating_sub(p + 1));
        let both = top_rows.min(bottom_rows);
        for t in 0..both {
            let (i, j) = (1 + t, n - 2 - t);
            above = rhs[i] - l[i - 1] * above;
            below = rhs[j] - l[j] * below;
            out[i] = above;
            out[j] = below;
        }
        for i in 1 + both..p {
            above = rhs[i] - l[i - 1] * above;
            out[i] = above;
        }
        for j in (p + 1..n - 1 - both).rev() {
            below = rhs[j] - l[j] * below;
            out[j] = below;
        }
        // The twist row, then back out to both ends; `probe` is NaN iff an entry is not finite
        // ([`nan_unless_finite`]), which folds the finiteness check into the last sweep.
        let mut middle = rhs[p];
        if p > 0 {
            middle -= l[p - 1] * out[p - 1];
        }
        if p + 1 < n {
            middle -= l[p] * out[p + 1];
        }
        let x = middle * d_inv[p];
        out[p] = x;
        let mut probe = nan_unless_finite(x);
        let (mut up, mut down) = (x, x);
        let (up_rows, down_rows) = (p, n - 1 - p);
        let both = up_rows.min(down_rows);
        for t in 0..both {
            let (i, j) = (p - 1 - t, p + 1 + t);
            up = out[i] * d_inv[i] - l[i] * up;
            down = out[j] * d_inv[j] - l[j - 1] * down;
            out[i] = up;
            out[j] = down;
            probe += nan_unless_finite(up) + nan_unless_finite(down);
        }
        for i in (0..up_rows - both).rev() {
            up = out[i] * d_inv[i] - l[i] * up;
            out[i] = up;
            probe += nan_unless_finite(up);
        }
        for j in p + 1 + both..n {
            down = out[j] * d_inv[j] - l[j - 1] * down;
            out[j] = down;
            probe += nan_unless_finite(down);
        }
        probe == 0.0
    }
    fn refactor(&mut self, a: f64, b: f64, alphas: &[f64]) -> bool {
        let (s, n) = (self.s, self.d_inv.len());
        if n == 0 {
            return true;
        }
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
        let off = |i: usize| m.off[i] + a * c.off[i] + b * k.off[i];
        let (d_inv, l) = (&mut self.d_inv, &mut self.l);
        let p = n / 2;
        let mut ok = true;
        // Rows 0..p from the top and n-1 down to p+1 from the bottom, side by side. The last
        // reciprocal pivot of each chain is carried in a register (`above`, `below`): read
        // back from `d_inv`, each link would add a store-to-load forwarding to the chain.
        let (top_rows, bottom_rows) = (p, n - 1 - p);
        let both = top_rows.min(bottom_rows);
        let (mut above, mut below) = (0.0, 0.0);
        for t in 0..both {
            let j = n - 1 - t;
            let top = pivot_from_above(d_inv, l, t, &off, above);
            let bottom = pivot_from_below(d_inv, l, j, &off, below);
            (above, below) = (1.0 / top, 1.0 / bottom);
            (d_inv[t], d_inv[j]) = (above, below);
            ok &= definite(top, scale) & definite(bottom, scale);
        }
        for i in both..top_rows {
            let top = pivot_from_above(d_inv, l, i, &off, above);
            above = 1.0 / top;
            d_inv[i] = above;
            ok &= definite(top, scale);
        }
        for j in (p + 1..n - both).rev() {
            let bottom = pivot_from_below(d_inv, l, j, &off, below);
            below = 1.0 / bottom;
            d_inv[j] = below;
            ok &= definite(bottom, scale);
        }
        // The twist: row p with both neighbours eliminated into it.
        let mut gamma = d_inv[p];
        if p > 0 {
            gamma = eliminate(&mut l[p - 1], gamma, off(p - 1), above);
        }
        if p + 1 < n {
            gamma = eliminate(&mut l[p], gamma, off(p), below);
        }
        d_inv[p] = 1.0 / gamma;
        ok & definite(gamma, scale)
    }
}

/// Row i's pivot with row i - 1 (reciprocal pivot `above`) eliminated into it (the top chain;
/// row 0 keeps its diagonal).
#[inline(always)]
fn pivot_from_above(
    d_inv: &[f64],
    l: &mut [f64],
    i: usize,
    off: &impl Fn(usize) -> f64,
    above: f64,
) -> f64 {
    if i == 0 {
        return d_inv[0];
    }
    eliminate(&mut l[i - 1], d_inv[i], off(i - 1), above)
}

/// Row j's pivot with row j + 1 (reciprocal pivot `below`) eliminated into it (the bottom
/// chain; the last row keeps its diagonal).
#[inline(always)]
fn pivot_from_below(
    d_inv: &[f64],
    l: &mut [f64],
    j: usize,
    off: &impl Fn(usize) -> f64,
    below: f64,
) -> f64 {
    if j + 1 == d_inv.len() {
        return d_inv[j];
    }
    eliminate(&mut l[j], d_inv[j], off(j), below)
}

/// Eliminate a factored row (reciprocal pivot `inverse`) into a row whose pivot so far is
/// `pivot`, across an off-diagonal entry `off`: stores the multiplier `off / pivot(row)` and
/// returns the row's new pivot.
#[inline(always)]
fn eliminate(multiplier: &mut f64, pivot: f64, off: f64, inverse: f64) -> f64 {
    let m = off * inverse;
    *multiplier = m;
    pivot - m * off
}

/// Whether a finished pivot is clearly positive: else the matrix is singular, or not
/// definite, to working precision at its `scale`.
#[inline(always)]
fn definite(pivot: f64, scale: f64) -> bool {
    pivot > 1e-300 * scale && pivot.is_finite()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_model;

    fn lab_rig() -> Model {
        let text = include_str!("../../../../examples/lab-rig.toml");
        parse_model(text, "lab-rig.toml").unwrap()
    }

    /// `T x` for the step matrix `M + a C + b K + alphas` by the structure's own products.
    fn step_matrix_times(s: &FemStructure, a: f64, b: f64, alphas: &[f64], x: &[f64]) -> Vec<f64> {
        let n = x.len();
        let (mut mx, mut cx, mut kx) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        s.mul_mass_into(x, &mut mx);
        s.mul_damping_into(x, &mut cx);
        s.mul_stiffness_into(x, &mut kx);
        let mut out: Vec<f64> = (0..n).map(|i| mx[i] + a * cx[i] + b * kx[i]).collect();
        for (j, &alpha) in alphas.iter().enumerate() {
            let xj = s.at_damper(j, x);
            s.add_at_damper(j, alpha * xj, &mut out);
        }
        out
    }

    /// The rig's FEM structure cut to its first `n` DOFs (a chain of any length: the twist
    /// and both ends change places with n and its parity).
    fn truncated(model: &Model, n: usize) -> FemStructure<'_> {
        let s = FemStructure::new(model, &model.mesh);
        let keep: Vec<bool> = (0..s.dofs()).map(|i| i < n).collect();
        FemStructure {
            k: s.k.restrict(&keep),
            m: s.m.restrict(&keep),
            c: s.c.restrict(&keep),
            damper_dof: s.damper_dof.iter().map(|d| d.filter(|&k| k < n)).collect(),
            ..s
        }
    }

    /// The twisted factorization solves the step matrix for every chain length, odd and even,
    /// with a residual at rounding level (the matrix is well conditioned at a step length:
    /// about 1 + h^2 w_max^2 / 4).
    #[test]
    fn twisted_factor_solves_every_chain_length_to_rounding() {
        let model = lab_rig();
        let full = FemStructure::new(&model, &model.mesh).dofs();
        let mut worst = 0.0f64;
        for n in 1..=full {
            let s = truncated(&model, n);
            let (h, alphas) = (1.0 / 6400.0, [1.5e-3, 0.0]);
            let (a, b) = (0.5 * h, 0.25 * h * h);
            let f = s.factor(a, b, &alphas).expect("positive definite");
            // A smooth and a rough right-hand side: both end chains and the twist carry weight.
            for rhs in [
                (0..n)
                    .map(|i| (0.3 * i as f64).sin() + 1.0)
                    .collect::<Vec<_>>(),
                (0..n)
                    .map(|i| if i % 2 == 0 { 1.0 } else { -2.5 })
                    .collect(),
            ] {
                let x = f.solve(&rhs).expect("finite");
                let back = step_matrix_times(&s, a, b, &alphas, &x);
                let scale = rhs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let residual = back
                    .iter()
                    .zip(&rhs)
                    .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
                worst = worst.max(residual / scale);
            }
        }
        // Rounding of O(n) operations on a matrix of condition ~1e2: observed 1.5e-14.
        assert!(worst <= 1e-12, "worst relative residual {worst:e}");
    }

    /// A matrix that is not positive definite is refused, not factored into noise: at
    /// a = b = 0 the step matrix is M alone (definite); `M - K` is indefinite for the rig's
    /// shafts (their stiffness is 1e3-1e5 times their inertia per element).
    #[test]
    fn an_indefinite_step_matrix_is_refused() {
        let model = lab_rig();
        let s = FemStructure::new(&model, &model.mesh);
        assert!(s.factor(0.0, 0.0, &[0.0, 0.0]).is_some());
        assert!(s.factor(0.0, -1.0, &[0.0, 0.0]).is_none());
    }
}
