//! Static (residual-flexibility) correction of the truncated modal model (paper eq. 3.4).
//!
//! The modes left out of a modal model of N modes answer a load far below their natural
//! frequencies almost statically: their response is `sum_{m > N} V_m V_m^T / (gamma_m^2
//! omega_m^2)` per unit torque. That sum is the train's elastic static flexibility minus the
//! static contributions of the retained elastic modes,
//!
//! `R_N = G_el - sum_{m <= N, elastic} V_m V_m^T / (gamma_m^2 omega_m^2)`,
//!
//! so it needs no truncated mode. A free-free train has no static flexibility (K is
//! singular); `G_el` is then its elastic flexibility with the rigid-body mode projected out
//! (the "inertia-relief" flexibility): the load is balanced by the d'Alembert torque of the
//! rigid acceleration it causes, `alpha = sum T / J_total`, distributed like the inertia, and
//! the deformation is made mass-orthogonal to the rigid mode. This is the modal sum over the
//! elastic modes exactly, because every elastic mode is mass-orthogonal to the rigid one. It
//! was chosen over a static correction shifted to a reference frequency because it is real,
//! the same at every frequency, needs no reference to be picked clear of the retained
//! resonances, and is computed by equilibrium without the cancellation a shifted inverse
//! `(K - sigma^2 M)^-1` of a free train suffers against its rigid term `1 / (J sigma^2)`; the
//! retained rigid mode carries the rigid motion exactly at any frequency.
//!
//! The static field is exact for the continuous model: in a shaft under the uniform
//! d'Alembert load the torque is linear and the angle quadratic in x.

use crate::assembly::chain::solve_tridiagonal;
use crate::assembly::{HybridModel, RingState};
use crate::model::{ElementId, Model, StationId};

use super::exact::ExactMode;

/// Static deformation of the train under a unit torque at one station.
#[derive(Debug, Clone, PartialEq)]
struct StaticField {
    /// Angle of every station, rad per N m (mass-orthogonal to the rigid mode when free).
    angle: Vec<f64>,
    /// Torque at the left end of each chain link, chain direction (`G J_E V'` or `k dV`), N m.
    torque_left: Vec<f64>,
}

/// Elastic static flexibility `G_el` of a train (rigid mode projected out when free), one
/// static field per load station.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFlexibility {
    fields: Vec<StaticField>,
    /// Rigid acceleration per unit torque, `1 / J_total` (0 for a grounded train), 1/(kg m^2).
    alpha: f64,
}

impl StaticFlexibility {
    /// Static fields for a unit torque at every station of `model` (damper rings free: they
    /// are coupled only through the dampers, as in the modal model).
    pub fn new(model: &Model) -> Option<Self> {
        let hybrid = HybridModel::new(model, RingState::Free);
        let grounded = hybrid.is_grounded();
        // The mass the modes see: lumped station inertias plus the shafts' distributed inertia.
        let total: f64 = hybrid.station_inertia_kg_m2.iter().sum::<f64>()
            + model
                .shafts
                .iter()
                .map(|s| s.total_inertia_kg_m2())
                .sum::<f64>();
        let alpha = if grounded { 0.0 } else { 1.0 / total };
        let fields = (0..model.stations.len())
            .map(|s| {
                if grounded {
                    grounded_field(&hybrid, s)
                } else {
                    Some(free_field(&hybrid, s, alpha))
                }
            })
            .collect::<Option<Vec<_>>>()?;
        Some(StaticFlexibility { fields, alpha })
    }

    /// Static angle at `station` per unit torque at `load`, rad/(N m).
    pub fn angle(&self, station: StationId, load: StationId) -> f64 {
        self.fields[load].angle[station]
    }

    /// Static elastic torque in `element` at `position_m` from its `from` end, signed along
    /// `from -> to` (as [`super::hybrid::modal_torque`]), per unit torque at `load`, N m/(N m).
    pub fn torque(
        &self,
        model: &Model,
        element: ElementId,
        position_m: f64,
        load: StationId,
    ) -> f64 {
        let link = model.link_of(element);
        let k = link.left;
        let sign = link.sign();
        let left = self.fields[load].torque_left[k];
        sign * match element {
            ElementId::Shaft(i) => {
                let s = &model.shafts[i];
                let x = link.from_left_m(s.length_m, position_m);
                // The d'Alembert load -alpha rho J per unit length adds alpha rho J x.
                left + self.alpha * s.inertia_per_length_kg_m() * x
            }
            ElementId::Coupling(_) => left,
        }
    }
}

/// Residual flexibility `R_N` of the modes not in `modes`: a functional `a` of the static
/// field minus the retained elastic modes' static share, `a(G_el e_b) - sum a(V_m) V_m(b) /
/// (gamma_m^2 omega_m^2)`. `reading(m)` is `a(V_m)`; `field` is `a(G_el e_b)`.
pub fn residual(
    modes: &[ExactMode],
    load: StationId,
    field: f64,
    reading: impl Fn(&ExactMode) -> f64,
) -> f64 {
    field
        - modes
            .iter()
            .filter(|m| !m.rigid && m.omega_rad_s > 0.0)
            .map(|m| {
                reading(m) * m.station_angle[load]
                    / (m.modal_inertia_kg_m2 * m.omega_rad_s * m.omega_rad_s)
            })
            .sum::<f64>()
}

/// Free train: every link's torque follows from equilibrium of the part to its left under the
/// unit torque at `load` and the d'Alembert torque `-alpha J` of the rigid acceleration, so it
/// is exact without a stiffness solve; the angles are the integrated twist, shifted to be
/// mass-orthogonal to the rigid mode.
fn free_field(hybrid: &HybridModel, load: StationId, alpha: f64) -> StaticField {
    let model = hybrid.model;
    let n = model.stations.len();
    let mut angle = vec![0.0; n];
    let mut torque_left = vec![0.0; model.links.len()];
    // Sum of the external and d'Alembert torques on everything left of the cut, N m.
    let mut left_load = 0.0;
    // Integral of J V over the train (mass-weighted angle), kg m^2 rad.
    let mut moment = 0.0;
    for s in 0..n {
        let j = hybrid.station_inertia_kg_m2[s];
        left_load += f64::from(u8::from(s == load)) - alpha * j;
        moment += j * angle[s];
        let Some(link) = model.links.get(s) else {
            break;
        };
        // A cut just right of station s: the right part acts on the left with +T.
        let t = -left_load;
        torque_left[s] = t;
        angle[s + 1] = angle[s]
            + match link.element {
                ElementId::Shaft(i) => {
                    let sh = &model.shafts[i];
                    let (l, gj, rho) = (
                        sh.length_m,
                        sh.torsional_rigidity_nm2(),
                        sh.inertia_per_length_kg_m(),
                    );
                    // T(x) = t + alpha rho x: V(x) = V_s + (t x + alpha rho x^2 / 2) / GJ.
                    moment += rho
                        * (angle[s] * l + (t * l * l / 2.0 + alpha * rho * l.powi(3) / 6.0) / gj);
                    left_load -= alpha * rho * l;
                    (t * l + alpha * rho * l * l / 2.0) / gj
                }
                ElementId::Coupling(i) => t / model.couplings[i].stiffness_nm_per_rad,
            };
    }
    let mean = moment * alpha;
    angle.iter_mut().for_each(|a| *a -= mean);
    StaticField { angle, torque_left }
}

/// Grounded train: `K V = e_load` over the free stations (no rigid mode, no d'Alembert load),
/// `K` the tridiagonal static stiffness of the links.
fn grounded_field(hybrid: &HybridModel, load: StationId) -> Option<StaticField> {
    let model = hybrid.model;
    let n = model.stations.len();
    let stiffness: Vec<f64> = model
        .links
        .iter()
        .map(|l| match l.element {
            ElementId::Shaft(i) => model.shafts[i].stiffness_nm_per_rad(),
            ElementId::Coupling(i) => model.couplings[i].stiffness_nm_per_rad,
        })
        .collect();
    // One piece per link: nodes are the stations.
    let free: Vec<usize> = (0..n).filter(|&s| hybrid.dof[s].is_some()).collect();
    let diag: Vec<f64> = free
        .iter()
        .map(|&s| {
            (if s > 0 { stiffness[s - 1] } else { 0.0 }) + stiffness.get(s).copied().unwrap_or(0.0)
        })
        .collect();
    let off: Vec<f64> = free
        .windows(2)
        .map(|p| {
            if p[1] == p[0] + 1 {
                -stiffness[p[0]]
            } else {
                0.0
            }
        })
        .collect();
    let rhs: Vec<f64> = free
        .iter()
        .map(|&s| f64::from(u8::from(s == load)))
        .collect();
    let x = solve_tridiagonal(&off, &diag, &off, &rhs)?;
    let mut angle = vec![0.0; n];
    for (&s, v) in free.iter().zip(x) {
        angle[s] = v;
    }
    let torque_left = stiffness
        .iter()
        .enumerate()
        .map(|(k, kk)| kk * (angle[k + 1] - angle[k]))
        .collect();
    Some(StaticField { angle, torque_left })
}
