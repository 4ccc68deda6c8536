//! Exact frequency response of the hybrid model: the assembled complex dynamic stiffness
//! `D(omega) Theta = T` over the stations (paper eq. 3.1 with Voigt and external damping),
//! damper rings condensed as impedances; no modal truncation. The reference for the modal
//! model.

use num_complex::Complex64;

use super::block::{self, PortBlock};
use super::{accept, ring_impedance, FrfError, Response, FRF_RESIDUAL_BOUND};
use crate::assembly::series::{solve_series, SeriesWork, SolveCheck};
use crate::assembly::{HybridModel, RingState};
use crate::model::{ElementId, Model, SensorKind, StationId};

/// Exact frequency response up to a highest frequency (segments are cut into exact pieces
/// without clamped poles below it, which keeps the solve well conditioned).
pub struct ExactResponse<'m> {
    hybrid: HybridModel<'m>,
}

impl<'m> ExactResponse<'m> {
    /// Evaluator valid (well conditioned) up to `omega_max_rad_s`; exact at any frequency.
    pub fn new(model: &'m Model, omega_max_rad_s: f64) -> Self {
        ExactResponse {
            hybrid: HybridModel::resolving(model, RingState::Free, omega_max_rad_s),
        }
    }
}

impl ExactResponse<'_> {
    /// Solve `D(omega) x = e_source` for `D` in element form (`weight`, `row_sum`), checked.
    fn solve(
        &self,
        source_dof: usize,
        weight: &[Complex64],
        row_sum: &[Complex64],
        work: &mut SeriesWork<Complex64>,
    ) -> Option<SolveCheck> {
        solve_series(
            row_sum.len(),
            |i| weight[i],
            |i| row_sum[i],
            |i| {
                if i == source_dof {
                    Complex64::new(1.0, 0.0)
                } else {
                    Complex64::default()
                }
            },
            FRF_RESIDUAL_BOUND,
            work,
        )
    }

    /// Degree of freedom of a station, None when fixed.
    fn station_dof(&self, station: StationId) -> Option<usize> {
        self.hybrid.dof[self.hybrid.station_node[station]]
    }

    /// The reading of `sensor` from the solution in `work`.
    fn read(&self, sensor: &SensorKind, w: f64, work: &SeriesWork<Complex64>) -> Complex64 {
        let h = &self.hybrid;
        let model = h.model;
        let x = &work.x;
        let node = |i: usize| h.dof[i].map_or(Complex64::default(), |k| x[k]);
        // Twist from node i to i + 1 from the solve where both are free and adjacent.
        let twist = |i: usize| match (h.dof[i], h.dof[i + 1]) {
            (Some(a), Some(b)) if b == a + 1 => work.twist[a],
            _ => node(i + 1) - node(i),
        };
        match *sensor {
            SensorKind::Torque {
                element,
                position_m,
            } => {
                let link = model.link_of(element);
                let k = link.left;
                let sign = link.sign();
                match element {
                    ElementId::Coupling(i) => {
                        let c = &model.couplings[i];
                        let z = Complex64::new(c.stiffness_nm_per_rad, w * c.damping_nms_per_rad);
                        z * twist(h.station_node[k]) * sign
                    }
                    ElementId::Shaft(i) => {
                        // T = G* J_E V'(x) with V = Theta_0 cos(kappa x) + C sin(kappa x) fixed
                        // by the piece that holds x.
                        let s = &model.shafts[i];
                        let x_chain = link.from_left_m(s.length_m, position_m);
                        let hl = h.piece_length_m(k);
                        let piece = ((x_chain / hl).floor() as usize).min(h.pieces[k] - 1);
                        let n0 = h.station_node[k] + piece;
                        let (a, dv) = (node(n0), twist(n0));
                        let kappa = s.wavenumber(w, true);
                        let kh = kappa * hl;
                        // (b - a cos kh) / sin kh with b = a + dv: a (1 - cos kh) does not
                        // cancel against b when the piece twists little.
                        let half = (kh * 0.5).sin();
                        let c = (a * half * half * 2.0 + dv) / kh.sin();
                        let xi = kappa * (x_chain - piece as f64 * hl);
                        let slope = kappa * (c * xi.cos() - a * xi.sin());
                        let g_star = Complex64::new(1.0, w * s.retardation_time_s)
                            * s.torsional_rigidity_nm2();
                        g_star * slope * sign
                    }
                }
            }
            SensorKind::Angle { station } => node(h.station_node[station]),
            SensorKind::Speed { station } => node(h.station_node[station]) * Complex64::new(0.0, w),
        }
    }
}

impl Response for ExactResponse<'_> {
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let h = &self.hybrid;
        let model = h.model;
        crate::frequency_response::check_damper_count(model, damper_d)?;
        let Some(input_dof) = self.station_dof(input) else {
            return Err(FrfError::FixedInput(model.stations[input].name.clone()));
        };
        let w = omega_rad_s;
        let mut extra = vec![Complex64::default(); model.stations.len()];
        for (damper, &d) in model.dampers.iter().zip(damper_d) {
            extra[damper.station] += ring_impedance(w, damper.ring_inertia_kg_m2, d);
        }
        let (weight, row_sum) = h.series_dynamic_stiffness(w, true, &extra);
        let mut work = SeriesWork::default();
        let check = self.solve(input_dof, &weight, &row_sum, &mut work);
        accept(check, crate::units::rad_s_to_hz(w))?;
        Ok(self.read(sensor, w, &work))
    }

    /// `1 + ports` series-form solves of the ring-free `D(omega)`, assembled once.
    fn port_block(
        &self,
        input: StationId,
        sensor: &SensorKind,
        omega_rad_s: f64,
    ) -> Option<Result<PortBlock, FrfError>> {
        let model = self.hybrid.model;
        let (stations, damper) = block::ports(model, |s| self.station_dof(s).is_some())?;
        let w = omega_rad_s;
        let frequency_hz = crate::units::rad_s_to_hz(w);
        let (weight, row_sum) = self.hybrid.series_dynamic_stiffness(w, true, &[]);
        let mut work = SeriesWork::default();
        Some(block::build(
            w,
            input,
            &stations,
            damper,
            |source, readings| {
                let Some(dof) = self.station_dof(source) else {
                    return Err(FrfError::FixedInput(model.stations[source].name.clone()));
                };
                let check = self
                    .solve(dof, &weight, &row_sum, &mut work)
                    .ok_or(FrfError::Singular { frequency_hz })?;
                readings[0] = self.read(sensor, w, &work);
                for (r, &s) in readings[1..].iter_mut().zip(&stations) {
                    *r = self
                        .station_dof(s)
                        .map_or(Complex64::default(), |k| work.x[k]);
                }
                Ok(check)
            },
        ))
    }
}
