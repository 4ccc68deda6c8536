//! The drive-train model: schema (what the file says), validation, and the resolved [`Model`]
//! every analysis takes.
//!
//! A model is a serial chain of *stations* (connection points along the train) joined by
//! *elements* (continuous shaft segments, discrete couplings). Rigid bodies, MR damper rings,
//! motors, loads and sensors attach to stations or elements. All quantities are SI.

pub mod error;
pub mod schema;
pub(crate) mod validate;

pub use error::{ModelError, ModelErrorKind};
pub use validate::{parse_model, parse_model_bytes};
pub(crate) use validate::{toml_error, utf8_source};

use crate::element::{Coupling, ShaftSegment};

/// Index of a station in [`Model::stations`] (chain order).
pub type StationId = usize;

/// A connection point along the train.
#[derive(Debug, Clone, PartialEq)]
pub struct Station {
    /// Name from the file.
    pub name: String,
    /// Angle held at zero (clamped to the foundation).
    pub fixed: bool,
    /// Axial position along the train, m (sum of element lengths from the first station).
    pub position_m: f64,
}

/// Reference to a structural element of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementId {
    /// Index into [`Model::shafts`].
    Shaft(usize),
    /// Index into [`Model::couplings`].
    Coupling(usize),
}

/// One link of the serial chain: an element joining stations `left` and `left + 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// The element.
    pub element: ElementId,
    /// Station at the left (lower chain index) end.
    pub left: StationId,
    /// True when the file's `from` is the right end: the element's own axis runs against the
    /// chain. Torque signs follow the file's `from -> to` direction.
    pub reversed: bool,
}

impl Link {
    /// +1 when the element's axis runs with the chain, -1 when it is reversed: the factor that
    /// turns a chain-direction torque into the file's `from -> to` sign.
    pub fn sign(&self) -> f64 {
        if self.reversed {
            -1.0
        } else {
            1.0
        }
    }

    /// Distance from the link's left station, m, of the point `position_m` from the element's
    /// `from` end (an element of `length_m`).
    pub fn from_left_m(&self, length_m: f64, position_m: f64) -> f64 {
        if self.reversed {
            length_m - position_m
        } else {
            position_m
        }
    }
}

/// A rigid body (motor rotor, disk, coupling half) at a station.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBody {
    pub name: String,
    pub station: StationId,
    /// Polar mass moment of inertia, kg m^2.
    pub inertia_kg_m2: f64,
    /// Absolute (external) viscous damping to the foundation, N m s/rad.
    pub external_damping_nms_per_rad: f64,
}

/// Current characteristic of an MR damper (paper Fig. 4): tables over the coil current of the
/// friction torque M_F(i) and the viscous coefficient d(i) of eq. (2.1).
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentCharacteristic {
    pub name: String,
    /// Coil current, A, strictly increasing.
    pub current_a: Vec<f64>,
    /// Static friction torque M_F, N m, non-decreasing in current.
    pub friction_torque_nm: Vec<f64>,
    /// Viscous coefficient d, N m s/rad, non-decreasing in current.
    pub viscous_damping_nms_per_rad: Vec<f64>,
    /// Whether values beyond the table may be extrapolated (and then flagged).
    pub extrapolate: bool,
    /// Largest admissible coil current, A (default: the table's last current, or twice it
    /// when extrapolating).
    pub max_current_a: f64,
}

/// A rotary MR damper: an inertial ring on the shaft at `station`, coupled through the fluid
/// (paper eq. 2.1, 3.2).
#[derive(Debug, Clone, PartialEq)]
pub struct Damper {
    pub name: String,
    pub station: StationId,
    /// Ring polar inertia J_j, kg m^2.
    pub ring_inertia_kg_m2: f64,
    /// Index into [`Model::characteristics`].
    pub characteristic: usize,
    /// Torque law of the fluid coupling (default: exact Bingham, eq. 2.1).
    pub law: crate::damper::TorqueLaw,
    /// Coil current lag (time-domain work).
    pub coil: crate::damper::CoilLag,
    /// Coil resistance R, Ohm, for the coil energy `integral of R i^2 dt` of closed-loop runs
    /// (None: not given, the energy is then reported as unavailable).
    pub coil_resistance_ohm: Option<f64>,
}

/// What drives a motor station.
#[derive(Debug, Clone, PartialEq)]
pub enum MotorKind {
    /// Constant driving torque, N m (an ideal drive).
    ConstantTorque { torque_nm: f64 },
    /// An induction machine by Park's equations (eq. 4.1) on a grid or V/f supply.
    Asynchronous {
        machine: crate::motor::InductionMachine,
        supply: crate::motor::Supply,
    },
}

/// A load realized by an induction machine under field-oriented torque control (the
/// programmable brake): its torque follows the load's programmed torque through the current
/// loops.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadMachine {
    pub machine: crate::motor::InductionMachine,
    /// Rotor flux reference, Wb.
    pub rotor_flux_wb: f64,
    /// Bandwidth of the current loops, Hz.
    pub current_bandwidth_hz: f64,
}

/// A driving motor at a station (its rotor inertia is a [`RigidBody`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    pub name: String,
    pub station: StationId,
    pub kind: MotorKind,
    /// Nominal torque, N m (reference for load amplitudes), if given.
    pub nominal_torque_nm: Option<f64>,
    /// Nominal speed, rpm, if given.
    pub nominal_speed_rpm: Option<f64>,
}

/// External torque on a station.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadKind {
    /// Constant torque, N m.
    Constant { torque_nm: f64 },
    /// `torque_nm + amplitude_nm sin(2 pi frequency_hz t)`.
    Harmonic {
        torque_nm: f64,
        amplitude_nm: f64,
        frequency_hz: f64,
    },
    /// `torque_nm` until `time_s`, then `after_nm`.
    Step {
        torque_nm: f64,
        time_s: f64,
        after_nm: f64,
    },
    /// Linear chirp about `torque_nm` from `f0_hz` to `f1_hz` over `duration_s`.
    Chirp {
        torque_nm: f64,
        amplitude_nm: f64,
        f0_hz: f64,
        f1_hz: f64,
        duration_s: f64,
    },
    /// Tabulated torque: two-column CSV (time_s, torque_nm), path relative to the model file.
    /// The library does not read files: callers load it.
    Table { file: String },
}

impl LoadKind {
    /// The load as a time function with its mean; None for a table (the caller reads the file).
    pub fn time_function(&self) -> Option<crate::signal::excitation::TimeFunction> {
        use crate::signal::excitation::TimeFunction as F;
        Some(match *self {
            LoadKind::Constant { torque_nm } => F::Constant { torque_nm },
            LoadKind::Harmonic {
                torque_nm,
                amplitude_nm,
                frequency_hz,
            } => F::Harmonic {
                mean_nm: torque_nm,
                amplitude_nm,
                frequency_hz,
                phase_rad: 0.0,
            },
            LoadKind::Step {
                torque_nm,
                time_s,
                after_nm,
            } => F::Step {
                time_s,
                before_nm: torque_nm,
                after_nm,
            },
            LoadKind::Chirp {
                torque_nm,
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
            } => F::Chirp {
                mean_nm: torque_nm,
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
            },
            LoadKind::Table { .. } => return None,
        })
    }
}

/// A load (brake, driven machine) at a station.
#[derive(Debug, Clone, PartialEq)]
pub struct Load {
    pub name: String,
    pub station: StationId,
    pub kind: LoadKind,
    /// The machine producing the torque; None: an ideal torque source.
    pub machine: Option<LoadMachine>,
}

/// What a sensor measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorKind {
    /// Transmitted torque `T = G J_E (1 + tau d/dt) dtheta/dx` in an element, at `position_m`
    /// from the element's `from` end (N m; positive when the `to` side is twisted ahead).
    Torque { element: ElementId, position_m: f64 },
    /// Angle of a station, rad.
    Angle { station: StationId },
    /// Angular speed of a station, rad/s.
    Speed { station: StationId },
}

/// A named measurement point.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub name: String,
    pub kind: SensorKind,
}

/// Mass-matrix formulation of the finite elements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MassFormulation {
    /// `rho (J_E + J_I) l / 6 [[2, 1], [1, 2]]` (converges from above).
    Consistent,
    /// `rho (J_E + J_I) l / 2 I` (converges from below).
    Lumped,
}

impl MassFormulation {
    /// Name as written in the model file.
    pub fn as_str(self) -> &'static str {
        match self {
            MassFormulation::Consistent => "consistent",
            MassFormulation::Lumped => "lumped",
        }
    }
}

/// How shaft segments are divided into finite elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshSettings {
    /// Longest element, m.
    pub max_element_length_m: f64,
    /// Minimum number of elements per shaft segment.
    pub elements_per_segment: usize,
    /// Mass formulation.
    pub mass: MassFormulation,
}

impl Default for MeshSettings {
    fn default() -> Self {
        MeshSettings {
            max_element_length_m: 0.05,
            elements_per_segment: 4,
            mass: MassFormulation::Consistent,
        }
    }
}

impl MeshSettings {
    /// Number of finite elements for a segment of `length_m`.
    pub fn elements_for(&self, length_m: f64) -> usize {
        let by_length = (length_m / self.max_element_length_m - 1e-9)
            .ceil()
            .max(1.0) as usize;
        by_length.max(self.elements_per_segment).max(1)
    }
}

/// A validated drive train: SI units, stations in chain order, every reference resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub name: String,
    pub description: String,
    /// Stations in chain order.
    pub stations: Vec<Station>,
    /// Chain links: `links[k]` joins stations `k` and `k + 1`.
    pub links: Vec<Link>,
    pub shafts: Vec<ShaftSegment>,
    pub couplings: Vec<Coupling>,
    pub rigid_bodies: Vec<RigidBody>,
    pub characteristics: Vec<CurrentCharacteristic>,
    pub dampers: Vec<Damper>,
    pub motors: Vec<Motor>,
    pub loads: Vec<Load>,
    pub sensors: Vec<Sensor>,
    pub mesh: MeshSettings,
}

impl Model {
    /// Station by name.
    pub fn station(&self, name: &str) -> Option<StationId> {
        self.stations.iter().position(|s| s.name == name)
    }

    /// Sensor by name.
    pub fn sensor(&self, name: &str) -> Option<&Sensor> {
        self.sensors.iter().find(|s| s.name == name)
    }

    /// Name of an element.
    pub fn element_name(&self, id: ElementId) -> &str {
        match id {
            ElementId::Shaft(i) => &self.shafts[i].name,
            ElementId::Coupling(i) => &self.couplings[i].name,
        }
    }

    /// Axial length of an element, m (couplings: their drawing length, often 0).
    pub fn element_length_m(&self, id: ElementId) -> f64 {
        match id {
            ElementId::Shaft(i) => self.shafts[i].length_m,
            ElementId::Coupling(i) => self.couplings[i].length_m,
        }
    }

    /// The chain link that holds an element.
    pub fn link_of(&self, id: ElementId) -> &Link {
        self.links
            .iter()
            .find(|l| l.element == id)
            .expect("every element of a validated model is a chain link")
    }

    /// Sum of rigid-body, distributed shaft and (optionally) ring inertias, kg m^2.
    pub fn total_inertia_kg_m2(&self, include_rings: bool) -> f64 {
        let bodies: f64 = self.rigid_bodies.iter().map(|b| b.inertia_kg_m2).sum();
        let shafts: f64 = self.shafts.iter().map(|s| s.total_inertia_kg_m2()).sum();
        let rings: f64 = if include_rings {
            self.dampers.iter().map(|d| d.ring_inertia_kg_m2).sum()
        } else {
            0.0
        };
        bodies + shafts + rings
    }
}
