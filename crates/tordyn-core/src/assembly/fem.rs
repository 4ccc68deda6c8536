//! Finite-element model of the train (paper eq. 3.5): `M s'' + C s' + K s = F`.
//!
//! Nodes run along the chain; each shaft segment is cut into linear two-node elements, each
//! coupling joins its two station nodes directly, rigid bodies add to their station's diagonal.
//! The matrices stay tridiagonal: nothing here is dense.

use crate::element::ElementMatrices;
use crate::model::{ElementId, MeshSettings, Model, StationId};

use super::chain::SymTridiagonal;
use super::series::{ChainMatrices, Laplacian};

/// How the MR damper rings enter the undamped structural problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RingState {
    /// Rings coupled only through the fluid: with no damping they do not take part (default).
    #[default]
    Free,
    /// Rings stuck to their station (lock-up, d -> infinity): ring inertia added to the station.
    Locked,
}

impl RingState {
    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            RingState::Free => "free",
            RingState::Locked => "locked",
        }
    }
}

/// One finite-element node.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Axial position, m.
    pub position_m: f64,
    /// The station at this node, if any.
    pub station: Option<StationId>,
}

/// Finite elements of one chain link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkMesh {
    pub element: ElementId,
    /// Node indices of the link's sub-elements: sub-element `j` joins `first_node + j` and
    /// `first_node + j + 1`.
    pub first_node: usize,
    /// Number of sub-elements (1 for a coupling).
    pub elements: usize,
    /// The matrices of one sub-element (all sub-elements of a link are equal).
    pub matrices: ElementMatrices,
    /// True when the file's `from -> to` runs against the chain.
    pub reversed: bool,
    /// Sub-element length, m (0 for a coupling of no drawn length).
    pub element_length_m: f64,
    /// Dashpot in parallel with each sub-element's spring, N m s/rad (Voigt `tau k_e` for a
    /// shaft, the coupling damping): it carries torque, unlike external damping.
    pub internal_damping_nms_per_rad: f64,
}

/// A torque sensor on the mesh: the sub-element holding the sensor starts at `node`; with
/// stiffness and internal damping signed along the file's `from -> to` axis, the transmitted
/// torque is `stiffness (theta[node + 1] - theta[node]) + damping (rate[node + 1] - rate[node])`
/// (eq. 3.5's element torque, Voigt part included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueGauge {
    pub node: usize,
    pub stiffness_nm_per_rad: f64,
    pub damping_nms_per_rad: f64,
}

/// The assembled FEM model. Degrees of freedom are node angles, rad.
#[derive(Debug, Clone, PartialEq)]
pub struct FemModel {
    pub nodes: Vec<Node>,
    /// Node index of each station.
    pub station_node: Vec<usize>,
    /// Per-link meshes, in chain order.
    pub links: Vec<LinkMesh>,
    /// Stiffness matrix, N m/rad.
    pub stiffness: SymTridiagonal,
    /// Mass (inertia) matrix, kg m^2: distributed shaft inertia plus rigid bodies (plus locked
    /// rings).
    pub mass: SymTridiagonal,
    /// Damping matrix, N m s/rad: Voigt (tau K per element), external c, coupling and
    /// rigid-body damping. MR dampers are not included (they depend on the current).
    pub damping: SymTridiagonal,
    /// K, M and C in element form (edge weights and exact row sums): what the eigen solver,
    /// the FRF and the damped modes work on, accurate for fine meshes and stiff couplings.
    pub chain: ChainMatrices,
    /// Node angle held at zero.
    pub fixed: Vec<bool>,
    /// Lumped inertia per node from rigid bodies (and locked rings), kg m^2.
    pub lumped_inertia_kg_m2: Vec<f64>,
}

impl FemModel {
    /// Assemble K, M and C of a validated model with the given mesh and ring state.
    pub fn assemble(model: &Model, mesh: &MeshSettings, rings: RingState) -> FemModel {
        let mut nodes = vec![Node {
            position_m: model.stations[0].position_m,
            station: Some(0),
        }];
        let mut station_node = vec![0];
        let mut links = Vec::with_capacity(model.links.len());
        // Row sum of each link's damping block: only external damping (the Voigt and coupling
        // dashpots are (c, -c) blocks with row sum 0, which a computed a + b would not give).
        let mut damping_row_sums = Vec::with_capacity(model.links.len());
        for (k, link) in model.links.iter().enumerate() {
            let first_node = nodes.len() - 1;
            let x0 = model.stations[k].position_m;
            let (elements, matrices, length, internal) = match link.element {
                ElementId::Shaft(i) => {
                    let s = &model.shafts[i];
                    let n = mesh.elements_for(s.length_m);
                    let h = s.length_m / n as f64;
                    let e = s.element_matrices(h, mesh.mass);
                    damping_row_sums.push(0.5 * s.external_damping_nms_per_rad_m * h);
                    (n, e, s.length_m, s.retardation_time_s * e.stiffness.0)
                }
                ElementId::Coupling(i) => {
                    let c = &model.couplings[i];
                    damping_row_sums.push(0.0);
                    (1, c.element_matrices(), c.length_m, c.damping_nms_per_rad)
                }
            };
            for j in 1..=elements {
                nodes.push(Node {
                    position_m: x0 + length * j as f64 / elements as f64,
                    station: (j == elements).then_some(k + 1),
                });
            }
            station_node.push(nodes.len() - 1);
            links.push(LinkMesh {
                element: link.element,
                first_node,
                elements,
                matrices,
                reversed: link.reversed,
                element_length_m: length / elements as f64,
                internal_damping_nms_per_rad: internal,
            });
        }
        let n = nodes.len();
        let mut stiffness = SymTridiagonal::zeros(n);
        let mut mass = SymTridiagonal::zeros(n);
        let mut damping = SymTridiagonal::zeros(n);
        let mut chain = ChainMatrices {
            stiffness: Laplacian::zeros(n),
            mass: Laplacian::zeros(n),
            damping: Laplacian::zeros(n),
        };
        for (l, &c_row) in links.iter().zip(&damping_row_sums) {
            let e = &l.matrices;
            for j in 0..l.elements {
                let i = l.first_node + j;
                stiffness.add_element(i, e.stiffness);
                mass.add_element(i, e.mass);
                damping.add_element(i, e.damping);
                // A spring block (k, -k) has row sum 0 exactly; a mass block's is the sum of
                // two positive numbers.
                chain.stiffness.add_element(i, e.stiffness.1, 0.0);
                chain.mass.add_element(i, e.mass.1, e.mass.0 + e.mass.1);
                chain.damping.add_element(i, e.damping.1, c_row);
            }
        }
        let mut lumped = vec![0.0; n];
        for b in &model.rigid_bodies {
            let node = station_node[b.station];
            lumped[node] += b.inertia_kg_m2;
            damping.diag[node] += b.external_damping_nms_per_rad;
            chain.damping.row_sum[node] += b.external_damping_nms_per_rad;
        }
        if rings == RingState::Locked {
            for d in &model.dampers {
                lumped[station_node[d.station]] += d.ring_inertia_kg_m2;
            }
        }
        for (i, j) in lumped.iter().enumerate() {
            mass.diag[i] += j;
            chain.mass.row_sum[i] += j;
        }
        let fixed = nodes
            .iter()
            .map(|nd| nd.station.is_some_and(|s| model.stations[s].fixed))
            .collect();
        FemModel {
            nodes,
            station_node,
            links,
            stiffness,
            mass,
            damping,
            chain,
            fixed,
            lumped_inertia_kg_m2: lumped,
        }
    }

    /// Number of nodes (degrees of freedom before constraints).
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True for a model without nodes (never for a validated model).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Mesh of a given element.
    pub fn link(&self, element: ElementId) -> &LinkMesh {
        self.links
            .iter()
            .find(|l| l.element == element)
            .expect("element belongs to the assembled model")
    }

    /// Transmitted torque in `element` at `position_m` from its `from` end for nodal angles
    /// `theta` (rad): `k_e (theta_{j+1} - theta_j)` of the sub-element holding the position,
    /// signed along the file's `from -> to` axis. Static (elastic) part only.
    pub fn element_torque(&self, element: ElementId, position_m: f64, theta: &[f64]) -> f64 {
        let g = self.torque_gauge(element, position_m);
        g.stiffness_nm_per_rad * (theta[g.node + 1] - theta[g.node])
    }

    /// How a torque sensor at `position_m` in `element` reads the nodal solution: see
    /// [`TorqueGauge`].
    pub fn torque_gauge(&self, element: ElementId, position_m: f64) -> TorqueGauge {
        let (node, sign) = self.torque_sub_element(element, position_m);
        let l = self.link(element);
        TorqueGauge {
            node,
            stiffness_nm_per_rad: sign * l.matrices.stiffness.0,
            damping_nms_per_rad: sign * l.internal_damping_nms_per_rad,
        }
    }

    /// First node of the sub-element of `element` that holds `position_m` (from the file's
    /// `from` end), and the sign that turns chain order into the file's `from -> to` axis.
    fn torque_sub_element(&self, element: ElementId, position_m: f64) -> (usize, f64) {
        let l = self.link(element);
        let total = l.element_length_m * l.elements as f64;
        let along_chain = if l.reversed {
            total - position_m
        } else {
            position_m
        };
        let j = if l.element_length_m > 0.0 {
            ((along_chain / l.element_length_m).floor() as usize).min(l.elements - 1)
        } else {
            0
        };
        (l.first_node + j, if l.reversed { -1.0 } else { 1.0 })
    }

    /// The element-form matrices of the free nodes (fixed nodes removed).
    pub fn free_chain(&self) -> ChainMatrices {
        let keep: Vec<bool> = self.fixed.iter().map(|f| !f).collect();
        self.chain.restrict(&keep)
    }

    /// Whether any node is held fixed (a grounded train has no rigid-body mode).
    pub fn is_grounded(&self) -> bool {
        self.fixed.iter().any(|&f| f)
    }
}
