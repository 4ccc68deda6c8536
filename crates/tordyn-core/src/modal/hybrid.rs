//! Modal analysis through the hybrid model: the exact modes of [`super::exact`] reported in
//! the same form as the FEM analysis (shapes sampled along the train, energies, sensors).

use crate::assembly::{HybridModel, RingState};
use crate::model::{ElementId, Model, SensorKind};
use crate::units::rad_s_to_hz;

use super::exact::{exact_modes, modal_forms, quadrature, ExactError, ExactMode};
use super::{normalized, EnergyShare, ModalAnalysis, Mode, SensorValue};

/// Exact modes of `model` as a [`ModalAnalysis`]. Damping ratios are the modal projection of
/// the structural damping, `zeta_m = D_mm / (2 gamma_m^2 omega_m)` (paper eq. 3.3: exact for
/// stiffness- or mass-proportional damping, first order otherwise).
pub fn hybrid_analysis(
    model: &Model,
    count: usize,
    rings: RingState,
    damped: bool,
) -> Result<ModalAnalysis, ExactError> {
    let hybrid = HybridModel::new(model, rings);
    let exact = exact_modes(&hybrid, count)?;
    // Sample points: every station plus interior points of each shaft at the mesh density.
    let mut positions = Vec::new();
    let mut node_station = Vec::new();
    let mut samples = Vec::new(); // (link, x along link) or station
    for (k, link) in model.links.iter().enumerate() {
        let x0 = model.stations[k].position_m;
        if k == 0 {
            positions.push(x0);
            node_station.push(Some(model.stations[0].name.clone()));
            samples.push(Sample::Station(0));
        }
        if let ElementId::Shaft(i) = link.element {
            let l = model.shafts[i].length_m;
            let n = model.mesh.elements_for(l).max(16);
            for j in 1..n {
                let x = l * j as f64 / n as f64;
                positions.push(x0 + x);
                node_station.push(None);
                samples.push(Sample::Inside(k, x));
            }
        }
        positions.push(model.stations[k + 1].position_m);
        node_station.push(Some(model.stations[k + 1].name.clone()));
        samples.push(Sample::Station(k + 1));
    }
    if model.links.is_empty() {
        positions.push(model.stations[0].position_m);
        node_station.push(Some(model.stations[0].name.clone()));
        samples.push(Sample::Station(0));
    }
    let rigid_count = exact.modes.iter().filter(|m| m.rigid).count();
    let modes = exact
        .modes
        .iter()
        .enumerate()
        .map(|(j, m)| {
            let forms = modal_forms(&hybrid, m, m);
            let omega = m.omega_rad_s;
            let zeta =
                (damped && !m.rigid).then(|| forms.damping / (2.0 * m.modal_inertia_kg_m2 * omega));
            // One rule with the FEM's complex modes: a ratio only for an oscillatory elastic
            // mode (zeta < 1), null for rigid-body and overdamped modes.
            let zeta = zeta.filter(|z| *z < 1.0);
            Mode {
                index: j + 1,
                frequency_hz: rad_s_to_hz(omega),
                rigid: m.rigid,
                // Rigid modes come first (omega = 0).
                elastic_index: (!m.rigid).then(|| j + 1 - rigid_count),
                modal_inertia_kg_m2: m.modal_inertia_kg_m2,
                damping_ratio: zeta,
                damped_frequency_hz: zeta
                    .map(|z| rad_s_to_hz(omega * (1.0 - z * z).max(0.0).sqrt())),
                shape: samples
                    .iter()
                    .map(|s| match *s {
                        Sample::Station(st) => m.station_angle[st],
                        Sample::Inside(k, x) => m.value(&hybrid, k, x),
                    })
                    .collect(),
                strain_energy: (!m.rigid).then(|| strain_shares(&hybrid, m)),
                kinetic_energy: kinetic_shares(&hybrid, m),
                sensors: sensor_values(&hybrid, m),
            }
        })
        .collect();
    Ok(ModalAnalysis {
        structural_model: "hybrid",
        rings: rings.as_str(),
        mass: "continuous",
        nodes: positions.len(),
        node_positions_m: positions,
        node_station,
        stations: model
            .stations
            .iter()
            .map(|s| (s.name.clone(), s.position_m))
            .collect(),
        modes,
    })
}

enum Sample {
    Station(usize),
    Inside(usize, f64),
}

/// `(int G J_E V'^2, int rho (J_E + J_I) V^2)` over shaft link k.
fn shaft_integrals(hybrid: &HybridModel, m: &ExactMode, k: usize, shaft: usize) -> (f64, f64) {
    let s = &hybrid.model.shafts[shaft];
    let (mut strain, mut kinetic) = (0.0, 0.0);
    for (x, w) in quadrature(s.length_m, m.kappa[k]) {
        strain += w * m.slope(k, x).powi(2);
        kinetic += w * m.value(hybrid, k, x).powi(2);
    }
    (
        s.torsional_rigidity_nm2() * strain,
        s.inertia_per_length_kg_m() * kinetic,
    )
}

fn strain_shares(hybrid: &HybridModel, m: &ExactMode) -> Vec<EnergyShare> {
    let model = hybrid.model;
    normalized(
        model
            .links
            .iter()
            .enumerate()
            .map(|(k, l)| EnergyShare {
                name: model.element_name(l.element).to_string(),
                fraction: match l.element {
                    ElementId::Shaft(i) => shaft_integrals(hybrid, m, k, i).0,
                    ElementId::Coupling(i) => {
                        model.couplings[i].stiffness_nm_per_rad
                            * (m.station_angle[k + 1] - m.station_angle[k]).powi(2)
                    }
                },
            })
            .collect(),
    )
}

fn kinetic_shares(hybrid: &HybridModel, m: &ExactMode) -> Vec<EnergyShare> {
    let model = hybrid.model;
    let mut shares: Vec<EnergyShare> = model
        .links
        .iter()
        .enumerate()
        .filter_map(|(k, l)| match l.element {
            ElementId::Shaft(i) => Some(EnergyShare {
                name: model.shafts[i].name.clone(),
                fraction: shaft_integrals(hybrid, m, k, i).1,
            }),
            ElementId::Coupling(_) => None,
        })
        .collect();
    for b in &model.rigid_bodies {
        shares.push(EnergyShare {
            name: b.name.clone(),
            fraction: b.inertia_kg_m2 * m.station_angle[b.station].powi(2),
        });
    }
    if hybrid.rings == RingState::Locked {
        for d in &model.dampers {
            shares.push(EnergyShare {
                name: format!("{} ring", d.name),
                fraction: d.ring_inertia_kg_m2 * m.station_angle[d.station].powi(2),
            });
        }
    }
    normalized(shares)
}

/// Sensor readings per unit modal amplitude; torque from the eigenfunction derivative.
pub fn sensor_values(hybrid: &HybridModel, m: &ExactMode) -> Vec<SensorValue> {
    let model = hybrid.model;
    model
        .sensors
        .iter()
        .map(|s| SensorValue {
            name: s.name.clone(),
            value: match s.kind {
                SensorKind::Torque {
                    element,
                    position_m,
                } => modal_torque(hybrid, m, element, position_m),
                SensorKind::Angle { station } => m.station_angle[station],
                SensorKind::Speed { station } => m.omega_rad_s * m.station_angle[station],
            },
        })
        .collect()
}

/// Elastic torque of a mode in `element` at `position_m` from its `from` end, N m per unit
/// modal amplitude: `G J_E V'(x)` for a shaft, `k dV` for a coupling, signed along `from -> to`.
pub fn modal_torque(
    hybrid: &HybridModel,
    m: &ExactMode,
    element: ElementId,
    position_m: f64,
) -> f64 {
    let model = hybrid.model;
    let link = model.link_of(element);
    let k = link.left;
    let sign = link.sign();
    sign * match element {
        ElementId::Shaft(i) => {
            let s = &model.shafts[i];
            let x = link.from_left_m(s.length_m, position_m);
            s.torsional_rigidity_nm2() * m.slope(k, x)
        }
        ElementId::Coupling(i) => {
            model.couplings[i].stiffness_nm_per_rad * (m.station_angle[k + 1] - m.station_angle[k])
        }
    }
}
