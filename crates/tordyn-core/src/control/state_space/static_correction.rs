//! The static (residual-flexibility) correction of the modal state space (issue 15 item 2,
//! "reduced to N modes with the static correction"), by the mode-acceleration method.
//!
//! The modes left out of an N-mode model answer the forces on the shaft quasi-statically:
//! their share of an angle or torque reading is `R_N F`, `R_N` the residual flexibility of
//! [`crate::modal::residual`] (the train's elastic static flexibility minus the retained
//! elastic modes' static share). For a free train that flexibility is the inertia-relief one:
//! the load is balanced by the d'Alembert torque of the rigid acceleration and the deflection
//! is mass-orthogonal to the rigid mode, so the correction acts on the flexible part only and
//! the retained rigid mode carries the rigid motion exactly.
//!
//! The forces on the shaft are the station-torque inputs `u_s`, the damper-torque inputs
//! `u_j` at their stations and each ring's drag `-d_j (theta'_s - Omega_j)`, whose slip the
//! truncated states give (the slip output row `c_slip,j`). A torque or angle output `y_i`
//! therefore gains
//!
//! `D_ik += R_N(i, station of input k)` and `C_i -= sum_j R_N(i, s_j) d_j c_slip,j`:
//!
//! no new states, A and B unchanged (the eigenvalues stay the truncated model's damped modes).
//! What it leaves out is the residual deflection's own feedback into the rings' slip, the
//! term `i omega R_N(s_j, .)` in the drag, of relative size `omega d_j R_N(s_j, s_j)` against
//! the modal slip; kept, it would put a massless flexibility in series with each dashpot (a
//! Maxwell element with a pole at `-1 / (d_j R_N)`, far outside the band and infinite at
//! `d = 0`). Only the residual's elastic part enters: the shaft's Voigt damping adds `i omega
//! tau R_N`, a derivative of the input no proper (A, B, C, D) carries (`omega tau` is 2e-2 at
//! 150 Hz on the lab rig, 2e-5 s).
//!
//! Speed and slip outputs get no correction: the residual part of a speed is `i omega R_N F`,
//! the derivative of the forces, an improper transfer function (it grows without bound with
//! frequency) that no (A, B, C, D) realizes; it vanishes at rest, where the correction
//! matters, and is `omega / omega_(N+1)`-small against the retained modes' speed below the
//! first truncated mode.

use super::{InputKind, StateSpace, StateSpaceError};
use crate::modal::reduced::ModalModel;
use crate::model::StationId;

impl StateSpace {
    /// [`StateSpace::from_modal`] with the static correction of the modes `modal` leaves out
    /// (module docs): the residual flexibility as feedthrough `D` and as the rings' drag in
    /// `C`, for torque and angle outputs. A `modal` without the correction
    /// ([`ModalModel::without_static_correction`]) gives the plain truncation.
    pub fn from_modal_with_static_correction(
        modal: &ModalModel,
        damper_d: &[f64],
        input_stations: &[&str],
    ) -> Result<StateSpace, StateSpaceError> {
        let mut ss = StateSpace::from_modal(modal, damper_d, input_stations)?;
        let model = modal.model;
        // The station each input's torque acts at (a damper torque: +M on the shaft there).
        let input_station: Vec<Option<StationId>> = ss
            .inputs
            .iter()
            .map(|input| match input.kind {
                InputKind::StationTorque(s) => Some(s),
                InputKind::DamperTorque(j) => Some(model.dampers[j].station),
                InputKind::External(_) => None,
            })
            .collect();
        let order = ss.order();
        let sensors = model.sensors.len();
        for (row, sensor) in model.sensors.iter().enumerate() {
            // A speed sensor's residual is 0 here (module docs: improper, not realizable).
            for (col, station) in input_station.iter().enumerate() {
                if let Some(s) = *station {
                    ss.d[(row, col)] += modal.static_residual(&sensor.kind, s);
                }
            }
            for (j, (dm, &d)) in model.dampers.iter().zip(damper_d).enumerate() {
                let drag = modal.static_residual(&sensor.kind, dm.station) * d;
                if drag == 0.0 {
                    continue;
                }
                for k in 0..order {
                    let slip = ss.c[(sensors + j, k)];
                    ss.c[(row, k)] -= drag * slip;
                }
            }
        }
        Ok(ss)
    }
}
