//! Modal analysis of the FEM model: undamped natural frequencies and mode shapes, modal
//! inertias, per-element energy fractions, and damped complex modes.

pub mod band;
pub mod damped;
pub mod eigen;
pub mod exact;
pub mod hybrid;
pub mod reduced;
pub mod residual;
pub mod truncation;

use serde::Serialize;

use crate::assembly::{FemModel, RingState};
use crate::model::{ElementId, MeshSettings, Model, SensorKind};
use crate::units::rad_s_to_hz;

pub use eigen::EigenError;

/// Which structural model of the train (paper sec. 3) an analysis uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StructuralModel {
    /// Finite elements (eq. 3.5), mesh from the model file.
    #[default]
    Fem,
    /// Continuous macro-elements with exact eigenfunctions (eqs. 3.1-3.3).
    Hybrid,
}

impl StructuralModel {
    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            StructuralModel::Fem => "fem",
            StructuralModel::Hybrid => "hybrid",
        }
    }
}

/// What to compute.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeOptions {
    /// FEM (default) or hybrid.
    pub structure: StructuralModel,
    /// Number of modes, rigid-body modes included.
    pub count: usize,
    /// Damper rings free (default) or locked to their stations.
    pub rings: RingState,
    /// Mesh; `None` takes the model file's `[mesh]`.
    pub mesh: Option<MeshSettings>,
    /// Also compute damped complex modes (damping ratios).
    pub damped: bool,
}

impl Default for ModeOptions {
    fn default() -> Self {
        ModeOptions {
            structure: StructuralModel::Fem,
            count: 10,
            rings: RingState::Free,
            mesh: None,
            damped: true,
        }
    }
}

/// Share of a mode's energy held by one element (or rigid body, or locked ring).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyShare {
    /// Element, rigid-body or damper name.
    pub name: String,
    /// Fraction of the mode's total, 0..1.
    pub fraction: f64,
}

/// Value of a sensor in a mode shape (shape normalized to max |angle| = 1 rad).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorValue {
    pub name: String,
    /// N m/rad for torque sensors, rad/rad for angle, (rad/s)/rad for speed sensors
    /// (`omega` times the angle).
    pub value: f64,
}

/// One undamped mode with its damped counterpart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// 1-based index in ascending frequency, rigid modes first.
    pub index: usize,
    /// Undamped natural frequency, Hz.
    pub frequency_hz: f64,
    /// Rigid-body mode (zero frequency: the train, or a piece of it that nothing holds,
    /// turns without twisting). Identified structurally (a connected piece without fixed
    /// node or grounding), not by a frequency threshold.
    pub rigid: bool,
    /// 1-based number among the elastic modes (None for a rigid mode): the numbering to
    /// show a user, the same in every command.
    pub elastic_index: Option<usize>,
    /// Modal inertia `phi^T M phi` with the shape normalized to max |phi| = 1, kg m^2.
    pub modal_inertia_kg_m2: f64,
    /// Damping ratio of the damped mode; None (JSON null) by one rule in both structural
    /// models: for a rigid-body mode, for an elastic mode that is not oscillatory (overdamped,
    /// zeta >= 1), and when damping was not computed.
    pub damping_ratio: Option<f64>,
    /// Damped natural frequency `|Im lambda| / 2 pi`, Hz; None when not computed.
    pub damped_frequency_hz: Option<f64>,
    /// Node angles (max |phi| = 1, largest component positive).
    pub shape: Vec<f64>,
    /// Fractions of modal strain energy per shaft and coupling (None for rigid modes).
    pub strain_energy: Option<Vec<EnergyShare>>,
    /// Fractions of modal kinetic energy per shaft, rigid body and locked ring.
    pub kinetic_energy: Vec<EnergyShare>,
    /// Sensor readings in this mode shape.
    pub sensors: Vec<SensorValue>,
}

impl Mode {
    /// The mode's name for a user, the same in every command and file: its elastic number
    /// (`1` is the lowest elastic mode, the paper's first mode) or `rigid-N` for the N-th
    /// rigid-body mode.
    pub fn label(&self) -> String {
        match self.elastic_index {
            Some(k) => k.to_string(),
            None => format!("rigid-{}", self.index),
        }
    }
}

/// Result of a modal analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModalAnalysis {
    /// `fem` or `hybrid`.
    pub structural_model: &'static str,
    /// Ring state used.
    pub rings: &'static str,
    /// Mass formulation used.
    pub mass: &'static str,
    /// Number of finite-element nodes.
    pub nodes: usize,
    /// Node axial positions, m.
    pub node_positions_m: Vec<f64>,
    /// Station at each node, if any.
    pub node_station: Vec<Option<String>>,
    /// Stations as (name, axial position in m).
    pub stations: Vec<(String, f64)>,
    pub modes: Vec<Mode>,
}

/// Why a modal analysis failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error(transparent)]
    Exact(#[from] exact::ExactError),
    #[error("mode count must be at least 1")]
    NoModes,
}

/// Undamped (and damped) modes of the FEM model of `model`.
pub fn analyze_modes(model: &Model, options: &ModeOptions) -> Result<ModalAnalysis, ModalError> {
    if options.count == 0 {
        return Err(ModalError::NoModes);
    }
    if options.structure == StructuralModel::Hybrid {
        return Ok(hybrid::hybrid_analysis(
            model,
            options.count,
            options.rings,
            options.damped,
        )?);
    }
    let mesh = options.mesh.unwrap_or(model.mesh);
    let fem = FemModel::assemble(model, &mesh, options.rings);
    let keep: Vec<bool> = fem.fixed.iter().map(|f| !f).collect();
    let chain = fem.free_chain();
    let pairs = eigen::lowest_eigenpairs_chain(&chain.stiffness, &chain.mass, options.count)?;
    let mut modes = Vec::with_capacity(pairs.values.len());
    let mut elastic = 0;
    for (j, (&lambda, vec)) in pairs.values.iter().zip(&pairs.vectors).enumerate() {
        let rigid = pairs.rigid[j];
        elastic += usize::from(!rigid);
        let omega = lambda.max(0.0).sqrt();
        let damped = (options.damped && !rigid)
            .then(|| damped::damped_mode(&chain, omega, vec))
            .flatten()
            .filter(|d| d.lambda.im.abs() > 1e-9 * d.lambda.norm());
        // Expand to all nodes, normalize to max |phi| = 1 with the largest component positive.
        let mut shape = vec![0.0; fem.len()];
        let mut it = vec.iter();
        for (s, &free) in shape.iter_mut().zip(&keep) {
            if free {
                *s = *it.next().expect("one value per free node");
            }
        }
        let peak = shape
            .iter()
            .copied()
            .fold(0.0, |a: f64, b| if b.abs() > a.abs() { b } else { a });
        shape.iter_mut().for_each(|s| *s /= peak);
        modes.push(Mode {
            index: j + 1,
            frequency_hz: rad_s_to_hz(omega),
            rigid,
            elastic_index: (!rigid).then_some(elastic),
            modal_inertia_kg_m2: fem.chain.mass.quadratic_form(&shape),
            damping_ratio: damped.map(|d| d.damping_ratio()),
            damped_frequency_hz: damped.map(|d| rad_s_to_hz(d.damped_rad_s())),
            strain_energy: (!rigid).then(|| strain_shares(model, &fem, &shape)),
            kinetic_energy: kinetic_shares(model, &fem, &shape, options.rings),
            sensors: sensor_values(model, &fem, &shape, omega),
            shape,
        });
    }
    Ok(ModalAnalysis {
        structural_model: "fem",
        rings: options.rings.as_str(),
        mass: mesh.mass.as_str(),
        nodes: fem.len(),
        node_positions_m: fem.nodes.iter().map(|n| n.position_m).collect(),
        node_station: fem
            .nodes
            .iter()
            .map(|n| n.station.map(|s| model.stations[s].name.clone()))
            .collect(),
        stations: model
            .stations
            .iter()
            .map(|s| (s.name.clone(), s.position_m))
            .collect(),
        modes,
    })
}

/// Energy `1/2 x^T A_e x` of the sub-elements of one link.
///
/// Written as `1/4 ((a + b) (p + q)^2 + (a - b) (p - q)^2)`: both terms are >= 0 for a
/// semi-definite block (`a >= |b|`), and a spring's `a + b = 0` drops out exactly. The
/// expanded `a (p^2 + q^2) + 2 b p q` cancels when the element twists little against the
/// angles it turns through (a soft shaft in a mode of the rest of the train) and gave
/// negative strain energies of -3e-5 of the mode's total.
fn link_energy(
    fem: &FemModel,
    element: ElementId,
    block: impl Fn(&crate::element::ElementMatrices) -> (f64, f64),
    x: &[f64],
) -> f64 {
    let l = fem.link(element);
    let (a, b) = block(&l.matrices);
    (0..l.elements)
        .map(|j| {
            let (p, q) = (x[l.first_node + j], x[l.first_node + j + 1]);
            0.25 * ((a + b) * (p + q).powi(2) + (a - b) * (p - q).powi(2))
        })
        .sum()
}

pub(crate) fn normalized(mut shares: Vec<EnergyShare>) -> Vec<EnergyShare> {
    let total: f64 = shares.iter().map(|s| s.fraction).sum();
    if total > 0.0 {
        shares.iter_mut().for_each(|s| s.fraction /= total);
    }
    shares
}

fn strain_shares(model: &Model, fem: &FemModel, shape: &[f64]) -> Vec<EnergyShare> {
    normalized(
        model
            .links
            .iter()
            .map(|l| EnergyShare {
                name: model.element_name(l.element).to_string(),
                fraction: link_energy(fem, l.element, |e| e.stiffness, shape),
            })
            .collect(),
    )
}

fn kinetic_shares(
    model: &Model,
    fem: &FemModel,
    shape: &[f64],
    rings: RingState,
) -> Vec<EnergyShare> {
    let mut shares: Vec<EnergyShare> = model
        .links
        .iter()
        .filter(|l| matches!(l.element, ElementId::Shaft(_)))
        .map(|l| EnergyShare {
            name: model.element_name(l.element).to_string(),
            fraction: link_energy(fem, l.element, |e| e.mass, shape),
        })
        .collect();
    let at = |station: usize| shape[fem.station_node[station]];
    for b in &model.rigid_bodies {
        shares.push(EnergyShare {
            name: b.name.clone(),
            fraction: 0.5 * b.inertia_kg_m2 * at(b.station).powi(2),
        });
    }
    if rings == RingState::Locked {
        for d in &model.dampers {
            shares.push(EnergyShare {
                name: format!("{} ring", d.name),
                fraction: 0.5 * d.ring_inertia_kg_m2 * at(d.station).powi(2),
            });
        }
    }
    normalized(shares)
}

fn sensor_values(
    model: &Model,
    fem: &FemModel,
    shape: &[f64],
    omega_rad_s: f64,
) -> Vec<SensorValue> {
    model
        .sensors
        .iter()
        .map(|s| SensorValue {
            name: s.name.clone(),
            value: match s.kind {
                SensorKind::Torque {
                    element,
                    position_m,
                } => fem.element_torque(element, position_m, shape),
                SensorKind::Angle { station } => shape[fem.station_node[station]],
                SensorKind::Speed { station } => omega_rad_s * shape[fem.station_node[station]],
            },
        })
        .collect()
}

/// Sum of the kinetic-energy fractions or strain-energy fractions (1 when defined).
pub fn share_sum(shares: &[EnergyShare]) -> f64 {
    shares.iter().map(|s| s.fraction).sum()
}
