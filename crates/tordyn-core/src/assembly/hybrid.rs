//! The hybrid model's assembled dynamic stiffness (paper sec. 3, eqs. 3.1-3.2): continuous
//! macro-elements with rigid bodies and couplings at their end stations.
//! `D(omega) = sum_e D_e(omega) - omega^2 diag(J_k) + i omega diag(c_k)`: exact, no
//! discretization, tridiagonal.
//!
//! A segment may be cut into a few exact pieces (extra nodes, still no approximation) so that
//! no piece has a clamped-clamped pole below the highest frequency searched: near such a pole
//! the LDL^T pivots of D lose all digits to cancellation (z / sin(kappa l) -> infinity) and the
//! Wittrick-Williams count would be wrong in a window around it.

use num_complex::Complex64;

use super::chain::SymTridiagonal;
use super::series::series_negative_pivots;
use super::RingState;
use crate::model::{ElementId, Model};

/// Node-level description of the train for the hybrid model.
#[derive(Debug, Clone)]
pub struct HybridModel<'m> {
    pub model: &'m Model,
    pub rings: RingState,
    /// Lumped inertia per station (rigid bodies, locked rings), kg m^2.
    pub station_inertia_kg_m2: Vec<f64>,
    /// Absolute damping per station (rigid bodies), N m s/rad.
    pub station_damping_nms_per_rad: Vec<f64>,
    /// Exact pieces per chain link (1 for couplings).
    pub pieces: Vec<usize>,
    /// Node of each station: link k spans nodes `station_node[k] ..= station_node[k + 1]`.
    pub station_node: Vec<usize>,
    /// Free nodes in chain order: the degrees of freedom.
    pub free: Vec<usize>,
    /// Degree of freedom of each node, None when fixed.
    pub dof: Vec<Option<usize>>,
}

impl<'m> HybridModel<'m> {
    /// The model with every segment in one piece.
    pub fn new(model: &'m Model, rings: RingState) -> Self {
        Self::with_pieces(model, rings, vec![1; model.links.len()])
    }

    /// The model cut so that no piece has a clamped-clamped pole below `omega_max_rad_s`
    /// (each piece spans at most a quarter wave less a margin there).
    ///
    /// The cut is bounded by [`crate::limits::MAX_HYBRID_NODES`]: callers check
    /// [`HybridModel::resolving_nodes`] first and refuse a band beyond it (a cut beyond the limit
    /// is truncated there and would not resolve the band).
    pub fn resolving(model: &'m Model, rings: RingState, omega_max_rad_s: f64) -> Self {
        let cap = crate::limits::MAX_HYBRID_NODES as f64;
        let pieces = model
            .links
            .iter()
            .map(|l| Self::pieces_needed(model, l.element, omega_max_rad_s).min(cap) as usize)
            .collect();
        Self::with_pieces(model, rings, pieces)
    }

    /// Exact pieces element `id` needs to resolve `omega_max_rad_s`, in floating point (a 1e300
    /// rad/s band must not overflow the count).
    fn pieces_needed(model: &Model, id: ElementId, omega_max_rad_s: f64) -> f64 {
        match id {
            ElementId::Shaft(i) => {
                let s = &model.shafts[i];
                let phase = omega_max_rad_s * s.length_m / s.wave_speed_m_s();
                let pieces = (phase / (0.45 * std::f64::consts::PI)).ceil();
                if pieces.is_nan() {
                    f64::INFINITY
                } else {
                    pieces.max(1.0)
                }
            }
            ElementId::Coupling(_) => 1.0,
        }
    }

    /// Nodes of the model cut by [`HybridModel::resolving`] for `omega_max_rad_s`, before the
    /// cap: what a caller checks against [`crate::limits::MAX_HYBRID_NODES`].
    pub fn resolving_nodes(model: &Model, omega_max_rad_s: f64) -> f64 {
        1.0 + model
            .links
            .iter()
            .map(|l| Self::pieces_needed(model, l.element, omega_max_rad_s))
            .sum::<f64>()
    }

    /// [`HybridModel::resolving`] after checking its size: an error with the numbers when the
    /// cut would exceed [`crate::limits::MAX_HYBRID_NODES`].
    pub fn try_resolving(
        model: &'m Model,
        rings: RingState,
        omega_max_rad_s: f64,
    ) -> Result<Self, crate::limits::LimitExceeded> {
        crate::limits::check(
            &format!(
                "the hybrid model's exact pieces up to {} Hz",
                crate::limits::readable(crate::units::rad_s_to_hz(omega_max_rad_s))
            ),
            Self::resolving_nodes(model, omega_max_rad_s),
            crate::limits::MAX_HYBRID_NODES as f64,
            "lower the band's top frequency or use --model fem (very soft, dense or long \
             segments need one piece per quarter wave)",
        )?;
        Ok(Self::resolving(model, rings, omega_max_rad_s))
    }

    fn with_pieces(model: &'m Model, rings: RingState, pieces: Vec<usize>) -> Self {
        let n = model.stations.len();
        let mut inertia = vec![0.0; n];
        let mut damping = vec![0.0; n];
        for b in &model.rigid_bodies {
            inertia[b.station] += b.inertia_kg_m2;
            damping[b.station] += b.external_damping_nms_per_rad;
        }
        if rings == RingState::Locked {
            for d in &model.dampers {
                inertia[d.station] += d.ring_inertia_kg_m2;
            }
        }
        let mut station_node = vec![0];
        for p in &pieces {
            station_node.push(station_node.last().unwrap() + p);
        }
        let nodes = station_node[n - 1] + 1;
        let mut fixed = vec![false; nodes];
        for (s, st) in model.stations.iter().enumerate() {
            fixed[station_node[s]] = st.fixed;
        }
        let free: Vec<usize> = (0..nodes).filter(|&i| !fixed[i]).collect();
        let mut dof = vec![None; nodes];
        for (k, &i) in free.iter().enumerate() {
            dof[i] = Some(k);
        }
        HybridModel {
            model,
            rings,
            station_inertia_kg_m2: inertia,
            station_damping_nms_per_rad: damping,
            pieces,
            station_node,
            free,
            dof,
        }
    }

    /// Number of nodes (stations plus interior piece ends).
    pub fn nodes(&self) -> usize {
        self.dof.len()
    }

    /// Number of degrees of freedom (free nodes).
    pub fn len(&self) -> usize {
        self.free.len()
    }

    /// True when every node is fixed.
    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// Whether some station is fixed (then there is no rigid-body mode).
    pub fn is_grounded(&self) -> bool {
        self.model.stations.iter().any(|s| s.fixed)
    }

    /// Length of one piece of chain link `k`, m.
    pub fn piece_length_m(&self, k: usize) -> f64 {
        self.model.element_length_m(self.model.links[k].element) / self.pieces[k] as f64
    }

    /// Piece dynamic stiffness `(a, b)` of chain link `k`.
    pub fn piece_stiffness(
        &self,
        k: usize,
        omega_rad_s: f64,
        damped: bool,
    ) -> (Complex64, Complex64) {
        match self.model.links[k].element {
            ElementId::Shaft(i) => {
                let s = &self.model.shafts[i];
                s.piece_dynamic_stiffness(omega_rad_s, damped, s.length_m / self.pieces[k] as f64)
            }
            ElementId::Coupling(i) => {
                self.model.couplings[i].dynamic_stiffness(omega_rad_s, damped)
            }
        }
    }

    /// Per node, the station terms of `D(omega)`: `-omega^2 J + i omega c` of the rigid bodies
    /// (and locked rings) plus `extra[s]` at station `s`; zero at interior piece nodes.
    fn station_terms(&self, w: f64, damped: bool, extra: &[Complex64]) -> Vec<Complex64> {
        let mut terms = vec![Complex64::default(); self.nodes()];
        for s in 0..self.model.stations.len() {
            let c = if damped {
                self.station_damping_nms_per_rad[s]
            } else {
                0.0
            };
            terms[self.station_node[s]] =
                Complex64::new(-w * w * self.station_inertia_kg_m2[s], w * c)
                    + extra.get(s).copied().unwrap_or_default();
        }
        terms
    }

    /// Complex `D(omega)` over the free nodes as (diagonal, off-diagonal); `extra[s]` is added
    /// to station s's diagonal (damper-ring impedances).
    pub fn dynamic_stiffness(
        &self,
        omega_rad_s: f64,
        damped: bool,
        extra: &[Complex64],
    ) -> (Vec<Complex64>, Vec<Complex64>) {
        let n = self.nodes();
        let w = omega_rad_s;
        let mut diag = self.station_terms(w, damped, extra);
        let mut off = vec![Complex64::default(); n.saturating_sub(1)];
        for k in 0..self.model.links.len() {
            let (a, b) = self.piece_stiffness(k, w, damped);
            for j in self.station_node[k]..self.station_node[k + 1] {
                diag[j] += a;
                diag[j + 1] += a;
                off[j] = b;
            }
        }
        let d = self.free.iter().map(|&i| diag[i]).collect();
        let o = self
            .free
            .windows(2)
            .map(|p| {
                if p[1] == p[0] + 1 {
                    off[p[0]]
                } else {
                    Complex64::default()
                }
            })
            .collect();
        (d, o)
    }
    /// The complex dynamic stiffness of the free nodes in element form (see
    /// [`super::series`]): edge weights `-b` of the pieces and couplings, and row sums with
    /// the station terms, `extra[s]` added at station `s`. A piece's row sum `a + b =
    /// -z tan(kappa l / 2)` is evaluated as such, not as a sum that cancels.
    pub fn series_dynamic_stiffness(
        &self,
        omega_rad_s: f64,
        damped: bool,
        extra: &[Complex64],
    ) -> (Vec<Complex64>, Vec<Complex64>) {
        let n = self.nodes();
        let w = omega_rad_s;
        let mut row = self.station_terms(w, damped, extra);
        let mut weight = vec![Complex64::default(); n.saturating_sub(1)];
        for k in 0..self.model.links.len() {
            let (_, b) = self.piece_stiffness(k, w, damped);
            let sum = self.piece_row_sum(k, w, damped);
            for j in self.station_node[k]..self.station_node[k + 1] {
                row[j] += sum;
                row[j + 1] += sum;
                weight[j] = -b;
            }
        }
        // Removing a fixed node turns its edges into grounding of the neighbours.
        let mut r: Vec<Complex64> = Vec::with_capacity(self.free.len());
        let mut wt: Vec<Complex64> = Vec::with_capacity(self.free.len());
        for (idx, &i) in self.free.iter().enumerate() {
            let mut nu = row[i];
            if i > 0 && self.dof[i - 1].is_none() {
                nu += weight[i - 1];
            }
            if i + 1 < n && self.dof[i + 1].is_none() {
                nu += weight[i];
            }
            if idx > 0 {
                let prev = self.free[idx - 1];
                wt.push(if prev + 1 == i {
                    weight[prev]
                } else {
                    Complex64::default()
                });
            }
            r.push(nu);
        }
        (wt, r)
    }

    /// Row sum `a + b` of one piece's dynamic stiffness of link `k`: `-z tan(kappa l / 2)`
    /// with `z = G* J_E kappa` for a shaft (series near 0), 0 for a coupling.
    fn piece_row_sum(&self, k: usize, omega_rad_s: f64, damped: bool) -> Complex64 {
        match self.model.links[k].element {
            ElementId::Shaft(i) => {
                let s = &self.model.shafts[i];
                let l = self.piece_length_m(k);
                let tau = if damped { s.retardation_time_s } else { 0.0 };
                let g_star = Complex64::new(1.0, omega_rad_s * tau) * s.torsional_rigidity_nm2();
                let x = s.wavenumber(omega_rad_s, damped) * l;
                // x tan(x / 2) = x^2 / 2 + x^4 / 24 + x^6 / 240 + ...
                let x_tan = if x.norm() < 1e-3 {
                    let x2 = x * x;
                    x2 * 0.5 * (1.0 + x2 / 12.0 + x2 * x2 / 120.0)
                } else {
                    x * (x * 0.5).tan()
                };
                -g_star / l * x_tan
            }
            ElementId::Coupling(_) => Complex64::default(),
        }
    }

    /// Real undamped `D(omega)` over the free nodes.
    pub fn real_dynamic_stiffness(&self, omega_rad_s: f64) -> SymTridiagonal {
        let (d, o) = self.dynamic_stiffness(omega_rad_s, false, &[]);
        SymTridiagonal {
            diag: d.iter().map(|z| z.re).collect(),
            off: o.iter().map(|z| z.re).collect(),
        }
    }

    /// Clamped-clamped natural frequencies of all pieces below omega: the `J0` term of the
    /// Wittrick-Williams count.
    pub fn clamped_count(&self, omega_rad_s: f64) -> usize {
        self.model
            .links
            .iter()
            .enumerate()
            .map(|(k, l)| match l.element {
                ElementId::Shaft(i) => {
                    let c = self.model.shafts[i].wave_speed_m_s();
                    self.pieces[k]
                        * (omega_rad_s * self.piece_length_m(k) / (std::f64::consts::PI * c))
                            .floor() as usize
                }
                ElementId::Coupling(_) => 0,
            })
            .sum()
    }

    /// Wittrick-Williams count `J(omega) = J0(omega) + s{D(omega)}`: the number of natural
    /// frequencies of the continuous model strictly below `omega_rad_s` (physics-notes §1).
    pub fn natural_frequencies_below(&self, omega_rad_s: f64) -> usize {
        // Element form: a near-rigid coupling does not bury the inertia terms in rounding.
        let (w, nu) = self.series_dynamic_stiffness(omega_rad_s, false, &[]);
        self.clamped_count(omega_rad_s)
            + series_negative_pivots(nu.len(), |i| w[i].re, |i| nu[i].re).unwrap_or(usize::MAX / 2)
    }
}
