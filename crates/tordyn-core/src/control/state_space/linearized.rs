//! The linearized train as (A, B, C, D) for control design in other tools (issue 15 item 2):
//! the finite-element model of eq. (3.5) or the modal model of eq. (3.4) reduced to N modes,
//! the dampers at given viscous coefficients, the rings free (each a coordinate coupled to its
//! station through d, friction neglected as in the frequency response) or locked (their
//! inertia added to the station, d -> infinity).
//!
//! FEM states, in this order (n free nodes, R dampers, order 2 n + R with free rings):
//! `[theta:<node>.., theta':<node>.., ring:<damper>..]` — node angles (rad), node speeds
//! (rad/s), ring speeds (rad/s; the ring angle feeds back nowhere, so it is no state). A free
//! train (no fixed node) comes in twist coordinates instead, `[theta:<node 1>,
//! theta':<node 1>, twist:<a>..<b>.., twist':<a>..<b>.., ring-rel:<damper>..]` (rad, rad/s;
//! ring speeds relative to node 1), so that its response keeps its digits below the first
//! mode, where the rigid rotation dominates (state_space/twist.rs). The
//! equations are `M theta'' + C theta' + K theta = F` with the FEM's consistent or lumped M,
//! the ring coupling `d (u u^T)`, `u = e_node - e_ring`, in C. Inputs and outputs are those
//! of [`StateSpace::from_modal`]: station torques, then one damper torque per damper (free
//! rings only), outputs every sensor, then every damper's slip (free rings only).
//!
//! The modal form is [`StateSpace::from_modal`] on the plain truncation, or with
//! `static_correction` [`StateSpace::from_modal_with_static_correction`]: the truncated
//! modes' residual flexibility (inertia relief on a free train) as `D` and `C` terms of the
//! torque and angle outputs (none for speeds: `i omega R_N` is improper; see
//! state_space/static_correction.rs).

use faer::linalg::solvers::Solve;
use faer::Mat;

use super::{Input, StateSpace, StateSpaceError, Structure};
use crate::assembly::fem::FemModel;
use crate::assembly::RingState;
use crate::modal::exact::ExactError;
use crate::modal::reduced::ModalModel;
use crate::model::{Model, SensorKind};

/// Which structural model the exported system is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportStructure {
    /// Finite elements on the model file's mesh (eq. 3.5), every free node.
    Fem,
    /// The hybrid modal model (eq. 3.4) with the `modes` lowest modes (rigid included),
    /// plain truncation or with the static correction of the truncated modes.
    Modal {
        modes: usize,
        static_correction: bool,
    },
}

/// What to export.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    pub structure: ExportStructure,
    pub rings: RingState,
    /// Viscous coefficient per damper, N m s/rad (unused with locked rings).
    pub damper_d: Vec<f64>,
    /// Stations with a torque input (names), before the damper-torque inputs.
    pub input_stations: Vec<String>,
}

/// Why the linearized system could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    StateSpace(#[from] StateSpaceError),
    #[error("modal model: {0}")]
    Modal(#[from] ExactError),
    #[error("the modal export keeps the rings as coordinates (rings free); for locked rings export the FEM model")]
    LockedModal,
    #[error("the modal model needs at least 1 mode, found {0}")]
    NoModes(usize),
    #[error("the FEM mass matrix is singular (a node without inertia): no state space")]
    SingularMass,
    /// The dense matrices would exceed [`crate::limits::MAX_STATE_SPACE_STATES`].
    #[error(transparent)]
    TooLarge(#[from] crate::limits::LimitExceeded),
}

/// Refuse a state space of `states` states before its dense matrices are built: A alone is
/// states^2 numbers, and the FEM export's assembly holds several such matrices.
fn check_states(states: usize, remedy: &str) -> Result<(), ExportError> {
    use crate::limits::{self, MAX_STATE_SPACE_STATES};
    let bytes = (states as f64).powi(2) * 8.0;
    limits::check(
        &format!(
            "the states of the dense state space (A alone {} MB)",
            limits::readable((bytes / 1e6).ceil())
        ),
        states as f64,
        MAX_STATE_SPACE_STATES as f64,
        remedy,
    )?;
    Ok(())
}

/// The linearized train of `model` as `options` asks.
pub fn linearized_train(model: &Model, options: &Linearization) -> Result<StateSpace, ExportError> {
    let inputs: Vec<&str> = options.input_stations.iter().map(String::as_str).collect();
    match options.structure {
        ExportStructure::Modal { .. } if options.rings == RingState::Locked => {
            Err(ExportError::LockedModal)
        }
        ExportStructure::Modal { modes: 0, .. } => Err(ExportError::NoModes(0)),
        ExportStructure::Modal {
            modes,
            static_correction,
        } => {
            check_states(
                2 * modes + model.dampers.len(),
                "export fewer modes (--modes)",
            )?;
            let modal = ModalModel::with_modes(model, modes)?;
            if static_correction {
                Ok(StateSpace::from_modal_with_static_correction(
                    &modal,
                    &options.damper_d,
                    &inputs,
                )?)
            } else {
                let plain = modal.without_static_correction();
                Ok(StateSpace::from_modal(&plain, &options.damper_d, &inputs)?)
            }
        }
        ExportStructure::Fem => {
            StateSpace::from_fem(model, options.rings, &options.damper_d, &inputs)
        }
    }
}

impl StateSpace {
    /// The FEM model's state space (module docs), dampers at `damper_d` N m s/rad.
    pub fn from_fem(
        model: &Model,
        rings: RingState,
        damper_d: &[f64],
        input_stations: &[&str],
    ) -> Result<StateSpace, ExportError> {
        super::names::check_dampers(model, damper_d)?;
        let stations = super::names::station_ids(model, input_stations)?;
        let fem = FemModel::assemble(model, &model.mesh, rings);
        let keep: Vec<bool> = fem.fixed.iter().map(|f| !f).collect();
        let mut dof = vec![None; fem.len()];
        let mut n = 0;
        for (i, _) in keep.iter().enumerate().filter(|(_, k)| **k) {
            dof[i] = Some(n);
            n += 1;
        }
        let r_free = if rings == RingState::Free {
            model.dampers.len()
        } else {
            0
        };
        check_states(
            2 * n + r_free,
            "coarsen the mesh ([mesh] max_element_length_m) or export the modal model \
             (--model modal --modes N)",
        )?;
        let (k, m, c) = (
            fem.stiffness.restrict(&keep).to_dense(),
            fem.mass.restrict(&keep).to_dense(),
            fem.damping.restrict(&keep).to_dense(),
        );
        let free_rings = rings == RingState::Free;
        let r = if free_rings { model.dampers.len() } else { 0 };
        let station_dof = |s: usize| dof[fem.station_node[s]];
        // The ring coupling in the node damping: d_j at the station's diagonal (its ring
        // column is in `c_ring`).
        let mut c = c;
        if free_rings {
            for (dm, &d) in model.dampers.iter().zip(damper_d) {
                if let Some(i) = station_dof(dm.station) {
                    c[i][i] += d;
                }
            }
        }
        let dense = |rows: &Vec<Vec<f64>>| Mat::<f64>::from_fn(n, n, |i, j| rows[i][j]);
        let lu = dense(&m).partial_piv_lu();
        let minv_k = lu.solve(dense(&k));
        let minv_c = lu.solve(dense(&c));
        // M^-1 on each input's and each ring's force column.
        let mut forces = Mat::<f64>::zeros(n, stations.len() + 2 * r);
        for (col, &s) in stations.iter().enumerate() {
            if let Some(i) = station_dof(s) {
                forces[(i, col)] = 1.0;
            }
        }
        for (j, dm) in model.dampers.iter().enumerate().take(r) {
            if let Some(i) = station_dof(dm.station) {
                // Damper torque input: +1 on the shaft; the ring's drag on the shaft: +d.
                forces[(i, stations.len() + j)] = 1.0;
                forces[(i, stations.len() + r + j)] = damper_d[j];
            }
        }
        let minv_f = lu.solve(&forces);
        let finite = |a: &Mat<f64>| super::super::linalg::all_finite(a);
        if !(finite(&minv_k) && finite(&minv_c) && finite(&minv_f)) {
            return Err(ExportError::SingularMass);
        }
        let order = 2 * n + r;
        let mut a = Mat::<f64>::zeros(order, order);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            for j in 0..n {
                a[(n + i, j)] = -minv_k[(i, j)];
                a[(n + i, n + j)] = -minv_c[(i, j)];
            }
            for j in 0..r {
                a[(n + i, 2 * n + j)] = minv_f[(i, stations.len() + r + j)];
            }
        }
        for (j, dm) in model.dampers.iter().enumerate().take(r) {
            // J_j Omega_j' = d_j (theta'_s - Omega_j) - M_j.
            let (ring, d) = (dm.ring_inertia_kg_m2, damper_d[j]);
            if let Some(i) = station_dof(dm.station) {
                a[(2 * n + j, n + i)] = d / ring;
            }
            a[(2 * n + j, 2 * n + j)] = -d / ring;
        }
        let mut inputs: Vec<Input> = super::names::station_inputs(model, &stations);
        if free_rings {
            inputs.extend(super::names::damper_inputs(model));
        }
        let mut b = Mat::<f64>::zeros(order, inputs.len());
        for col in 0..stations.len() + r {
            for i in 0..n {
                b[(n + i, col)] = minv_f[(i, col)];
            }
        }
        for (j, dm) in model.dampers.iter().enumerate().take(r) {
            b[(2 * n + j, stations.len() + j)] = -1.0 / dm.ring_inertia_kg_m2;
        }
        let mut outputs = super::names::sensor_outputs(model);
        if free_rings {
            outputs.extend(super::names::slip_outputs(model));
        }
        let mut cm = Mat::<f64>::zeros(outputs.len(), order);
        for (row, sensor) in model.sensors.iter().enumerate() {
            match sensor.kind {
                SensorKind::Torque {
                    element,
                    position_m,
                } => {
                    let g = fem.torque_gauge(element, position_m);
                    for (node, sign) in [(g.node + 1, 1.0), (g.node, -1.0)] {
                        if let Some(i) = dof[node] {
                            cm[(row, i)] += sign * g.stiffness_nm_per_rad;
                            cm[(row, n + i)] += sign * g.damping_nms_per_rad;
                        }
                    }
                }
                SensorKind::Angle { station } => {
                    if let Some(i) = station_dof(station) {
                        cm[(row, i)] = 1.0;
                    }
                }
                SensorKind::Speed { station } => {
                    if let Some(i) = station_dof(station) {
                        cm[(row, n + i)] = 1.0;
                    }
                }
            }
        }
        for (j, dm) in model.dampers.iter().enumerate().take(r) {
            let row = model.sensors.len() + j;
            if let Some(i) = station_dof(dm.station) {
                cm[(row, n + i)] = 1.0;
            }
            cm[(row, 2 * n + j)] = -1.0;
        }
        let node_name = |i: usize| match fem.nodes[i].station {
            Some(s) => model.stations[s].name.clone(),
            // Six significant digits: a node at 0.30000000000000004 m is `x=0.3`.
            None => format!("x={}", crate::limits::readable(fem.nodes[i].position_m)),
        };
        let free: Vec<usize> = (0..fem.len()).filter(|&i| keep[i]).collect();
        let mut states: Vec<String> = free
            .iter()
            .map(|&i| format!("theta:{}", node_name(i)))
            .collect();
        states.extend(free.iter().map(|&i| format!("theta':{}", node_name(i))));
        states.extend(
            model
                .dampers
                .iter()
                .take(r)
                .map(|d| format!("ring:{}", d.name)),
        );
        // E = (theta' K theta + theta'' M theta') / 2 of the shaft; the rings' own.
        let energy = Mat::<f64>::from_fn(order, order, |i, j| match (i < n, j < n) {
            (true, true) => k[i][j],
            _ if i >= n && j >= n && i < 2 * n && j < 2 * n => m[i - n][j - n],
            _ => 0.0,
        });
        let ring_energy = Mat::<f64>::from_fn(order, order, |i, j| {
            if i == j && i >= 2 * n {
                model.dampers[i - 2 * n].ring_inertia_kg_m2
            } else {
                0.0
            }
        });
        let absolute = StateSpace {
            d: Mat::zeros(outputs.len(), inputs.len()),
            a,
            b,
            c: cm,
            states,
            inputs,
            outputs,
            energy,
            ring_energy,
            // No modal coordinates: the vibratory reduction leaves the system as it is.
            structure: Structure {
                modes: 0,
                rigid: Vec::new(),
                rigid_angle: 1.0,
                inertia: Vec::new(),
                damping: Vec::new(),
            },
        };
        // A free train in twist coordinates: its response keeps its digits below f1.
        Ok(if n == fem.len() {
            super::twist::in_twist_coordinates(absolute, n, r)
        } else {
            absolute
        })
    }
}
