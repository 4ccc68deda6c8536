//! The linearized train as a continuous-time state space `x' = A x + B u`, `y = C x + D u`
//! (physics-notes §1, §3, §6.1), for control design: the hybrid modal model of eq. (3.4)
//! with the damper rings as coordinates, each coupled to its shaft station through a
//! viscous d (the friction M_F of eq. 2.1 neglected, as in the frequency response).
//!
//! States, in this order (n = 2 N + R for N modes and R dampers):
//! `[xi_1..xi_N, xi_1'..xi_N', Omega_ring_1..Omega_ring_R]` — modal amplitudes (rad per unit
//! mode shape), modal velocities and ring speeds (rad/s). The ring angles are not states:
//! nothing holds a ring but the fluid, so no force depends on its angle.
//!
//! Inputs (N m): torques at chosen stations and one torque per damper, `+M` on the shaft at
//! the damper station and `-M` on the ring (the torque a controller commands, on top of the
//! model's viscous `d`). Outputs: every sensor of the model (torques in N m, speeds in rad/s,
//! angles in rad) and the slip `shaft speed - ring speed` of every damper (rad/s). D = 0 (no
//! output reads an input directly), kept for the export format.
//!
//! The system is the plain truncation of eq. (3.4), as [`ModalModel::matrices`]: its
//! frequency response equals [`ModalModel`]'s `response` after `without_static_correction()`.
//! [`StateSpace::from_modal_with_static_correction`] adds the truncated modes' static
//! (residual-flexibility) share to the torque and angle outputs as `D` and `C` terms
//! (state_space/static_correction.rs); it has no state of its own.
//!
//! Rigid-body motion: a free train turns as a whole without twisting. In these states it is a
//! double zero eigenvalue (the rigid mode's angle integrates its speed, and the total angular
//! momentum, which damper torques cannot change, is conserved). [`StateSpace::vibratory`]
//! removes both for control: see there.

use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;

use crate::modal::reduced::ModalModel;
use crate::model::StationId;

mod linearized;
mod names;
mod static_correction;
mod twist;
pub use linearized::{linearized_train, ExportError, ExportStructure, Linearization};
use names::{
    check_dampers, damper_inputs, sensor_outputs, slip_outputs, station_ids, station_inputs,
};

/// What an input of the state space is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// An external torque at a station, N m.
    StationTorque(StationId),
    /// Damper `j`'s torque, N m: `+M` on the shaft at its station, `-M` on its ring.
    DamperTorque(usize),
    /// Input `k` of a system given by its matrices ([`StateSpace::from_matrices`]).
    External(usize),
}

/// What an output of the state space is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// Sensor `i` of the model (its kind sets the unit).
    Sensor(usize),
    /// Slip `Omega_shaft - Omega_ring` of damper `j`, rad/s.
    Slip(usize),
    /// Output `k` of a system given by its matrices ([`StateSpace::from_matrices`]).
    External(usize),
}

/// A named input (`torque:<station>` or `damper:<damper>`), N m.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    pub name: String,
    pub kind: InputKind,
}

/// A named output (`<sensor>` or `slip:<damper>`) with its unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    pub name: String,
    /// `N m`, `rad/s` or `rad`.
    pub unit: &'static str,
    pub kind: OutputKind,
}

/// Why a state space could not be built or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateSpaceError {
    #[error("matrix sizes do not agree: {0}")]
    Dimensions(String),
    #[error("one damping value per damper is needed: {expected} dampers, {found} values")]
    DamperCount { expected: usize, found: usize },
    #[error("the viscous coefficient of damper `{damper}` is {value} N m s/rad; it must be finite and >= 0")]
    BadDamping { damper: String, value: f64 },
    #[error("no station `{name}` in the model (stations: {known})")]
    UnknownStation { name: String, known: String },
    #[error("the inertia of coordinate {index} of the modal model is {value} kg m^2; it must be positive")]
    BadInertia { index: usize, value: f64 },
    #[error("the train has {count} rigid-body modes (pieces that nothing connects); the vibratory reduction handles one connected train")]
    SeveralRigidModes { count: usize },
    #[error(
        "(j omega I - A) is singular at {frequency_hz} Hz (an undamped pole at that frequency)"
    )]
    Singular { frequency_hz: f64 },
}

/// A continuous-time linear system with named inputs, outputs and states.
#[derive(Debug, Clone)]
pub struct StateSpace {
    /// n x n, 1/s (and 1/s^2 in the velocity rows' displacement columns).
    pub a: Mat<f64>,
    /// n x m.
    pub b: Mat<f64>,
    /// p x n.
    pub c: Mat<f64>,
    /// p x m (zero for the plain truncation and the FEM model; the residual flexibility with
    /// the static correction).
    pub d: Mat<f64>,
    /// State names: `xi:<mode>`, `xi':<mode>`, `ring:<damper>` (mode labels as
    /// [`crate::modal::Mode::label`]); in the vibratory system `ring-rel:<damper>`.
    pub states: Vec<String>,
    pub inputs: Vec<Input>,
    pub outputs: Vec<Output>,
    /// Vibration energy `E = x' W x / 2`, J: modal strain energy `xi' K_0 xi`, modal kinetic
    /// energy `xi'' M_0 xi'` of the shaft (physics-notes §6.1), without the rings' kinetic
    /// energy (see [`StateSpace::ring_energy`]).
    pub energy: Mat<f64>,
    /// The rings' kinetic energy `sum J_j Omega_j^2 / 2 = x' W_r x / 2`, J.
    pub ring_energy: Mat<f64>,
    structure: Structure,
}

/// Where the modal coordinates sit among the states (what the vibratory reduction needs;
/// a vibratory system keeps its parent's values with no rigid mode, so it reduces to itself).
#[derive(Debug, Clone)]
struct Structure {
    modes: usize,
    /// Indices of the rigid-body modes among the modes.
    rigid: Vec<usize>,
    /// The rigid mode's (uniform) angle at every station, rad per unit amplitude.
    rigid_angle: f64,
    /// Coordinate inertias `M_0` (modes then rings), kg m^2.
    inertia: Vec<f64>,
    /// `D_0 + D_C`, dense, size N + R.
    damping: Vec<Vec<f64>>,
}

impl StateSpace {
    /// The modal model's state space, every damper at `damper_d[j]` N m s/rad, with station
    /// torque inputs at `input_stations` (names) followed by one damper-torque input per
    /// damper, and every sensor then every damper slip as outputs.
    pub fn from_modal(
        modal: &ModalModel,
        damper_d: &[f64],
        input_stations: &[&str],
    ) -> Result<StateSpace, StateSpaceError> {
        let model = modal.model;
        check_dampers(model, damper_d)?;
        let stations = station_ids(model, input_stations)?;
        let n_modes = modal.mode_count();
        let r = model.dampers.len();
        let size = n_modes + r;
        let n = n_modes + size;
        let mats = modal.matrices(damper_d);
        let inertia: Vec<f64> = (0..size).map(|i| mats.mass[i][i]).collect();
        if let Some((index, &value)) = inertia
            .iter()
            .enumerate()
            .find(|(_, m)| !(m.is_finite() && **m > 0.0))
        {
            return Err(StateSpaceError::BadInertia { index, value });
        }
        // Velocity rows: w' = M_0^-1 (-K_0 xi - (D_0 + D_C) w + F); M_0 is diagonal.
        let a = Mat::<f64>::from_fn(n, n, |i, j| {
            if i < n_modes {
                return f64::from(j == n_modes + i);
            }
            let row = i - n_modes;
            let v = if j < n_modes {
                -mats.stiffness[row][j]
            } else {
                -mats.damping[row][j - n_modes]
            };
            v / inertia[row]
        });
        let mut inputs = station_inputs(model, &stations);
        inputs.extend(damper_inputs(model));
        // Generalized force of each input on the N + R coordinates: a station torque
        // `Q_m = V_m(x_s)`, a damper torque also `-1` on its ring.
        let forces: Vec<Vec<f64>> = stations
            .iter()
            .map(|&s| modal.excitation(s))
            .chain(model.dampers.iter().enumerate().map(|(j, dm)| {
                let mut f = modal.excitation(dm.station);
                f[n_modes + j] = -1.0;
                f
            }))
            .collect();
        let mut b = Mat::<f64>::zeros(n, inputs.len());
        for (col, force) in forces.iter().enumerate() {
            for (i, fi) in force.iter().enumerate() {
                b[(n_modes + i, col)] = fi / inertia[i];
            }
        }
        let mut outputs = sensor_outputs(model);
        outputs.extend(slip_outputs(model));
        let mut c = Mat::<f64>::zeros(outputs.len(), n);
        for (row, sensor) in model.sensors.iter().enumerate() {
            // The modal row at omega is `p + i omega r` (p on the amplitudes, r on the
            // velocities): omega = 0 gives p, the imaginary part at 1 rad/s gives r.
            let p = modal.sensor_row(&sensor.kind, 0.0);
            let rate = modal.sensor_row(&sensor.kind, 1.0);
            for m in 0..n_modes {
                c[(row, m)] = p[m].re;
                c[(row, n_modes + m)] = rate[m].im;
            }
        }
        for (j, dm) in model.dampers.iter().enumerate() {
            let row = model.sensors.len() + j;
            for (m, mode) in modal.modes.iter().enumerate() {
                c[(row, n_modes + m)] = mode.station_angle[dm.station];
            }
            c[(row, 2 * n_modes + j)] = -1.0;
        }
        let labels = mode_labels(modal);
        let mut states: Vec<String> = labels.iter().map(|l| format!("xi:{l}")).collect();
        states.extend(labels.iter().map(|l| format!("xi':{l}")));
        states.extend(model.dampers.iter().map(|d| format!("ring:{}", d.name)));
        let energy = Mat::<f64>::from_fn(n, n, |i, j| match (i == j, i) {
            (true, i) if i < n_modes => mats.stiffness[i][i],
            (true, i) if i < 2 * n_modes => inertia[i - n_modes],
            _ => 0.0,
        });
        let ring_energy = Mat::<f64>::from_fn(n, n, |i, j| {
            if i == j && i >= 2 * n_modes {
                inertia[i - n_modes]
            } else {
                0.0
            }
        });
        let rigid: Vec<usize> = (0..n_modes).filter(|&m| modal.modes[m].rigid).collect();
        let rigid_angle = rigid
            .first()
            .map_or(1.0, |&m| modal.modes[m].station_angle[0]);
        Ok(StateSpace {
            d: Mat::zeros(outputs.len(), inputs.len()),
            a,
            b,
            c,
            states,
            inputs,
            outputs,
            energy,
            ring_energy,
            structure: Structure {
                modes: n_modes,
                rigid,
                rigid_angle,
                inertia,
                damping: mats.damping,
            },
        })
    }

    /// A system from its matrices, states `x1..`, inputs `u1..` (N m), outputs `y1..`
    /// (unit unknown: empty), no energy weights and no rigid-body structure (its
    /// [`StateSpace::vibratory`] is itself).
    pub fn from_matrices(
        a: Mat<f64>,
        b: Mat<f64>,
        c: Mat<f64>,
        d: Mat<f64>,
    ) -> Result<StateSpace, StateSpaceError> {
        let n = a.nrows();
        let consistent = a.ncols() == n
            && b.nrows() == n
            && c.ncols() == n
            && d.nrows() == c.nrows()
            && d.ncols() == b.ncols();
        if !consistent {
            return Err(StateSpaceError::Dimensions(format!(
                "A {}x{}, B {}x{}, C {}x{}, D {}x{}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        Ok(StateSpace {
            states: (1..=n).map(|i| format!("x{i}")).collect(),
            inputs: (1..=b.ncols())
                .map(|i| Input {
                    name: format!("u{i}"),
                    kind: InputKind::External(i - 1),
                })
                .collect(),
            outputs: (1..=c.nrows())
                .map(|i| Output {
                    name: format!("y{i}"),
                    unit: "",
                    kind: OutputKind::External(i - 1),
                })
                .collect(),
            energy: Mat::zeros(n, n),
            ring_energy: Mat::zeros(n, n),
            structure: Structure {
                modes: 0,
                rigid: Vec::new(),
                rigid_angle: 1.0,
                inertia: Vec::new(),
                damping: Vec::new(),
            },
            a,
            b,
            c,
            d,
        })
    }

    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Eigenvalues of A (balanced first: [`super::linalg::balanced_eigenvalues`]); None when
    /// the eigensolver fails.
    pub fn eigenvalues(&self) -> Option<Vec<Complex64>> {
        super::linalg::balanced_eigenvalues(&self.a)
    }

    /// Index of the input named `name`.
    pub fn input(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|i| i.name == name)
    }

    /// Index of the output named `name`.
    pub fn output(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o.name == name)
    }

    /// Columns of B for the damper-torque inputs (the controller's inputs), in damper order.
    pub fn damper_inputs(&self) -> Vec<usize> {
        (0..self.inputs.len())
            .filter(|&k| matches!(self.inputs[k].kind, InputKind::DamperTorque(_)))
            .collect()
    }

    /// Frequency response `G(j omega) = C (j omega I - A)^-1 B + D`, p x m, at `omega_rad_s`.
    pub fn frequency_response(&self, omega_rad_s: f64) -> Result<Mat<Complex64>, StateSpaceError> {
        let n = self.order();
        let jw = Complex64::new(0.0, omega_rad_s);
        let cx = |v: f64| Complex64::new(v, 0.0);
        let lhs = Mat::<Complex64>::from_fn(n, n, |i, j| {
            if i == j {
                jw - self.a[(i, j)]
            } else {
                cx(-self.a[(i, j)])
            }
        });
        let rhs = Mat::<Complex64>::from_fn(n, self.b.ncols(), |i, j| cx(self.b[(i, j)]));
        let x = lhs.partial_piv_lu().solve(&rhs);
        let singular = StateSpaceError::Singular {
            frequency_hz: crate::units::rad_s_to_hz(omega_rad_s),
        };
        let g = Mat::<Complex64>::from_fn(self.c.nrows(), self.b.ncols(), |i, j| {
            (0..n)
                .map(|k| x[(k, j)] * self.c[(i, k)])
                .sum::<Complex64>()
                + self.d[(i, j)]
        });
        let finite = (0..g.nrows()).all(|i| (0..g.ncols()).all(|j| g[(i, j)].is_finite()));
        finite.then_some(g).ok_or(singular)
    }

    /// The vibratory part for control: the system without its rigid-body motion.
    ///
    /// The rigid mode's amplitude `xi_r` feeds back nowhere (no stiffness holds it; its
    /// column of A is zero), so it is dropped: angle sensors then read the elastic angle
    /// only. When nothing grounds the train (no external damping, `(D_0 + D_C) r = 0` for the
    /// uniform rotation `r`), the total angular momentum `h = r' M_0 w` of the velocities `w`
    /// is conserved by every internal torque — the dampers' and the sensors' torques do not
    /// see it — and the remaining states split exactly into that conserved mean speed and a
    /// zero-momentum (vibratory) part. The vibratory coordinates are the elastic amplitudes
    /// and velocities and each ring's speed relative to the mean speed `h / (r' M_0 r)`;
    /// the rigid mode's velocity follows from zero momentum. Speed sensors then read the
    /// station speed relative to the mean speed; torques and slips are unchanged. With
    /// grounded damping the rigid mode's velocity is a stable state and stays.
    ///
    /// `project` (m x n) maps full states to vibratory ones and `expand` (n x m) back
    /// (`project * expand = I`; `expand * project` removes the rigid motion). A train without
    /// a rigid mode comes back unchanged.
    pub fn vibratory(&self) -> Result<Vibratory, StateSpaceError> {
        let s = &self.structure;
        let n = self.order();
        let nm = s.modes;
        match s.rigid.len() {
            0 => {
                return Ok(Vibratory {
                    system: self.clone(),
                    expand: Mat::identity(n, n),
                    project: Mat::identity(n, n),
                })
            }
            1 => {}
            count => return Err(StateSpaceError::SeveralRigidModes { count }),
        }
        let k = s.rigid[0];
        // Uniform rotation at 1 rad/s in the velocity coordinates w = (xi', Omega_ring).
        let size = s.inertia.len();
        let mut r = vec![0.0; size];
        r[k] = 1.0 / s.rigid_angle;
        r[nm..].iter_mut().for_each(|x| *x = 1.0);
        let dr: Vec<f64> = s
            .damping
            .iter()
            .map(|row| row.iter().zip(&r).map(|(a, b)| a * b).sum())
            .collect();
        let scale = s
            .damping
            .iter()
            .flatten()
            .fold(0.0f64, |a, b| a.max(b.abs()))
            .max(f64::MIN_POSITIVE);
        // The projected damping forms are quadratures: a rigid column that is zero in exact
        // arithmetic comes out at rounding level, far below 1e-10 of the largest entry.
        let conserved = dr.iter().all(|v| v.abs() <= 1e-10 * scale);
        // Full state index of each kept coordinate, and the combination that replaces the
        // rigid velocity (momentum weights l = M_0 r) when the momentum is projected out.
        let keep: Vec<usize> = (0..n)
            .filter(|&i| i != k && !(conserved && i == nm + k))
            .collect();
        let m = keep.len();
        let mut expand = Mat::<f64>::zeros(n, m);
        let mut project = Mat::<f64>::zeros(m, n);
        for (col, &i) in keep.iter().enumerate() {
            expand[(i, col)] = 1.0;
            project[(col, i)] = 1.0;
        }
        if conserved {
            let l: Vec<f64> = (0..size).map(|i| s.inertia[i] * r[i]).collect();
            let lr: f64 = l.iter().zip(&r).map(|(a, b)| a * b).sum();
            for (col, &i) in keep.iter().enumerate() {
                if i >= nm {
                    // Zero momentum: l_k w_k = -sum_i l_i w_i.
                    expand[(nm + k, col)] = -l[i - nm] / l[k];
                    // z_i = w_i - r_i h / (l' r): remove the mean-speed part.
                    for jw in 0..size {
                        project[(col, nm + jw)] -= r[i - nm] * l[jw] / lr;
                    }
                }
            }
        }
        let a = &project * &self.a * &expand;
        let b = &project * &self.b;
        let c = &self.c * &expand;
        let energy = expand.transpose() * &self.energy * &expand;
        let ring_energy = expand.transpose() * &self.ring_energy * &expand;
        let states = keep
            .iter()
            .map(|&i| {
                let name = &self.states[i];
                match name.strip_prefix("ring:") {
                    Some(d) if conserved => format!("ring-rel:{d}"),
                    _ => name.clone(),
                }
            })
            .collect();
        let system = StateSpace {
            a,
            b,
            c,
            d: self.d.clone(),
            states,
            inputs: self.inputs.clone(),
            outputs: self.outputs.clone(),
            energy,
            ring_energy,
            structure: Structure {
                rigid: Vec::new(),
                ..s.clone()
            },
        };
        Ok(Vibratory {
            system,
            expand,
            project,
        })
    }
}

/// A state space without its rigid-body motion ([`StateSpace::vibratory`]).
#[derive(Debug, Clone)]
pub struct Vibratory {
    pub system: StateSpace,
    /// n x m: full states of a vibratory state.
    pub expand: Mat<f64>,
    /// m x n: vibratory states of a full state (its rigid motion removed).
    pub project: Mat<f64>,
}

/// The user-facing label of each mode (`rigid-1`, `1`, `2`, ...), as in the modal analysis.
fn mode_labels(modal: &ModalModel) -> Vec<String> {
    let mut elastic = 0;
    modal
        .modes
        .iter()
        .enumerate()
        .map(|(j, m)| {
            if m.rigid {
                format!("rigid-{}", j + 1)
            } else {
                elastic += 1;
                elastic.to_string()
            }
        })
        .collect()
}
