//! The modal state estimator shared by the model-based strategies (`clipped-optimal`,
//! `lyapunov`; physics-notes §6.1): a steady-state Kalman filter ([`super::kalman`]) on the
//! vibratory linear modal model of the train ([`StateSpace::vibratory`]), run at the loop's
//! sampling period on the loop's torque (and speed) sensors.
//!
//! **Model.** The lowest `modes` modes of eq. (3.4) without static correction, the rings as
//! coordinates, every damper viscous at `d(design_current_a)` (default 0 A: the passive
//! characteristic, the floor of every damper torque; the filter is then exact for the
//! friction-free train at 0 A). The rigid motion is removed: the states are the elastic modal
//! amplitudes and velocities and the rings' speeds relative to the mean speed.
//!
//! **Known inputs.** Over each sampling period the damper's torque beyond the model's viscous
//! `d_0 = d(design)`, `u_j = M_D(i_j, s_j) + d_0 s_j = -(M_F(i_j) sigma(s_j) + (d(i_j) - d_0) s_j)`,
//! at the coil current the amplifier reports at the period's end (the current that acted over
//! it without a coil lag, as the on-off observer) and the estimated slip `s_j`, averaged
//! trapezoidally between the period's start (last estimate) and end (a first prediction):
//! one Heun step, since the viscous excess `(d(i_max) - d_0) / J` (540 1/s on the lab rig) is
//! not small against the sampling rate. `sigma(s) = clamp(s sqrt(2/pi) / sigma_s, -1, 1)`
//! with `sigma_s` the filter's steady slip error: near zero the slip's sign is unknown and the
//! expected friction torque falls off (the slope of `E[sgn]` for a Gaussian error); during stick
//! the damper transmits less than M_F. The friction's remaining uncertainty is process noise of
//! the size `M_F(i_max)` per damper ([`friction_intensity`]).
//!
//! **Unknown inputs.** The excitation (load torque fluctuations, a motor's air-gap torque) is
//! process noise at `disturbance_stations` of size `disturbance_torque_nm`.
//!
//! **Operating point.** Torque-meters carry the mean transmitted torque (~10 N m on the lab
//! rig under load) and speed sensors the mean speed; the model has neither. [`MeanRemoval`]
//! subtracts either a first-order low-pass of each measurement (default 1 Hz: at 54.4 Hz it
//! leads by 1.05 deg and passes 99.98 % of the vibration, and follows a mean that changes over
//! a few tenths of a second, time constant 0.16 s; it starts settled at the first sample, so
//! the vibration's value there decays from the mean with that time constant) or known values.
//!
//! **Limits.** Modes above the kept ones and the anti-alias filters are not modelled; a
//! dropped-out sensor leaves the filter predicting without correction until it is back.
//! `update` allocates nothing.

use faer::Mat;

use super::kalman::{design, friction_intensity, KalmanDesign, NoiseModel};
use super::sampled::{loop_sensor_index, FirstOrderLag, LoopSettings, Measurement};
use super::state_space::{OutputKind, StateSpace};
use super::strategy::{Sample, StrategyError};
use crate::damper::Characteristic;
use crate::modal::reduced::ModalModel;
use crate::model::{CurrentCharacteristic, Model, SensorKind};

/// How the operating point is removed from the measurements.
#[derive(Debug, Clone, PartialEq)]
pub enum MeanRemoval {
    /// Subtract a first-order low-pass of corner `corner_hz`, Hz, from each measurement.
    LowPass { corner_hz: f64 },
    /// Subtract these values (one per filtered sensor, its unit): a known operating point.
    Known { values: Vec<f64> },
}

/// Parameters of [`ModalEstimator`].
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorSettings {
    /// Modes of the model, the rigid one included (default 4: on the lab rig the rigid mode,
    /// 54.4, 112.7 Hz and the next one).
    pub modes: usize,
    /// Current whose viscous d(i) the linear model's dampers have, A (default 0).
    pub design_current_a: f64,
    /// Loop sensors the filter reads (torque or speed sensors; empty: every torque sensor of
    /// the loop).
    pub sensors: Vec<String>,
    /// Stations of the unknown excitation (empty: every motor and load station of the model).
    pub disturbance_stations: Vec<String>,
    /// Size of the unknown excitation torque, N m (default 2.5: the paper's 0.25 x 10 N m).
    pub disturbance_torque_nm: f64,
    /// Smallest measurement noise std the filter assumes for a torque sensor, N m (default
    /// 0.01, 0.1 % of the lab rig's 10 N m), when the loop's measurement model has less.
    pub torque_noise_floor_nm: f64,
    /// The same for a speed sensor, rad/s (default 0.01).
    pub speed_noise_floor_rad_s: f64,
    /// Default: a 1 Hz low-pass.
    pub mean: MeanRemoval,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        EstimatorSettings {
            modes: 4,
            design_current_a: 0.0,
            sensors: Vec::new(),
            disturbance_stations: Vec::new(),
            disturbance_torque_nm: 2.5,
            torque_noise_floor_nm: 0.01,
            speed_noise_floor_rad_s: 0.01,
            mean: MeanRemoval::LowPass { corner_hz: 1.0 },
        }
    }
}

impl EstimatorSettings {
    /// The defaults scaled to `model` (the [`Default`] values are the lab rig's): the unknown
    /// excitation of the size of the model's harmonic load (else a quarter of the first
    /// motor's nominal torque, the paper's excitation; else 2.5 N m), the torque noise floor
    /// 0.1 % of the nominal torque (else 0.4 % of the excitation), the mean removal's corner
    /// a fiftieth of the lowest elastic mode rounded down to 1, 2 or 5 times a power of ten
    /// (1 Hz on the lab rig's 54.4 Hz, 10 mHz on a drill string's 0.49 Hz).
    pub fn for_model(model: &Model) -> Self {
        let defaults = EstimatorSettings::default();
        let nominal = model.motors.iter().find_map(|m| m.nominal_torque_nm);
        let excitation = reference_torque_nm(model).unwrap_or(defaults.disturbance_torque_nm);
        let floor = nominal.map_or(4e-3 * excitation, |n| 1e-3 * n);
        let corner_hz = crate::modal::band::band_of_interest(model)
            .ok()
            .and_then(|b| b.modes.first().map(|m| m.free_hz))
            .map_or(1.0, |f1| crate::modal::band::round_down_125(f1 / 50.0));
        EstimatorSettings {
            disturbance_torque_nm: excitation,
            torque_noise_floor_nm: floor,
            mean: MeanRemoval::LowPass { corner_hz },
            ..defaults
        }
    }
}

/// The model's reference excitation torque, N m: the amplitude of its first harmonic load,
/// else a quarter of the first motor's nominal torque (the paper's 0.25 x nominal).
pub fn reference_torque_nm(model: &Model) -> Option<f64> {
    model
        .loads
        .iter()
        .find_map(|l| match l.kind {
            crate::model::LoadKind::Harmonic { amplitude_nm, .. } if amplitude_nm > 0.0 => {
                Some(amplitude_nm)
            }
            _ => None,
        })
        .or_else(|| {
            model
                .motors
                .iter()
                .find_map(|m| m.nominal_torque_nm)
                .map(|n| 0.25 * n)
        })
}

/// The shared Kalman estimator of the modal states and ring slips (module doc).
#[derive(Debug, Clone)]
pub struct ModalEstimator {
    system: StateSpace,
    design: KalmanDesign,
    design_d: Vec<f64>,
    tables: Vec<CurrentCharacteristic>,
    friction: bool,
    sensor_index: Vec<usize>,
    sensor_names: Vec<String>,
    mean: MeanRemoval,
    n: usize,
    nd: usize,
    phi: Vec<f64>,
    gamma: Vec<f64>,
    c: Vec<f64>,
    l: Vec<f64>,
    slip_rows: Vec<f64>,
    shaft_speed_rows: Vec<f64>,
    slip_std: Vec<f64>,
    // Running state and buffers.
    x: Vec<f64>,
    predicted: Vec<f64>,
    input_start: Vec<f64>,
    input: Vec<f64>,
    /// Per damper: its viscous coefficient above the design's at the present current, N m s/rad.
    extra_d: Vec<f64>,
    /// `S Gamma` (nd x nd, row-major): the slips a unit torque of each damper makes over a
    /// period; with the buffers of the implicit viscous step (module doc, [`Self::predict`]).
    slip_gamma: Vec<f64>,
    small: Vec<f64>,
    slips: Vec<f64>,
    y: Vec<f64>,
    means: Vec<FirstOrderLag>,
    started: bool,
}

fn row_major(a: &Mat<f64>) -> Vec<f64> {
    (0..a.nrows())
        .flat_map(|i| (0..a.ncols()).map(move |j| a[(i, j)]))
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve the `n x n` row-major system `a x = b` in place (`b` becomes `x`) by Gaussian
/// elimination with partial pivoting: a system of one row per damper, solved every sample
/// without allocating (faer's solvers allocate their workspace). False if singular.
fn solve_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&p, &q| a[p * n + col].abs().total_cmp(&a[q * n + col].abs()))
            .unwrap_or(col);
        let size = a[pivot * n + col].abs();
        if size.is_nan() || size == 0.0 {
            return false;
        }
        if pivot != col {
            for k in 0..n {
                a.swap(pivot * n + k, col * n + k);
            }
            b.swap(pivot, col);
        }
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            for k in col..n {
                a[row * n + k] -= f * a[col * n + k];
            }
            b[row] -= f * b[col];
        }
    }
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row * n + k] * b[k]).sum();
        b[row] = (b[row] - s) / a[row * n + row];
    }
    b.iter().all(|v| v.is_finite())
}

impl ModalEstimator {
    /// The estimator for the dampers of `model` in the loop `loop_settings`, designed at its
    /// sampling period. `who` prefixes the errors (the strategy's name).
    pub fn new(
        model: &Model,
        loop_settings: &LoopSettings,
        settings: &EstimatorSettings,
        who: &str,
    ) -> Result<Self, StrategyError> {
        let err = |m: String| StrategyError::new(format!("{who}: {m}"));
        let nd = model.dampers.len();
        if nd == 0 {
            return Err(err("the model has no damper to control".into()));
        }
        let period_s = 1.0 / loop_settings.sampling_hz;
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(err(format!(
                "the loop's sampling rate must be > 0 Hz, found {}",
                loop_settings.sampling_hz
            )));
        }
        let tables: Vec<CurrentCharacteristic> = model
            .dampers
            .iter()
            .map(|d| model.characteristics[d.characteristic].clone())
            .collect();
        let mut design_d = Vec::with_capacity(nd);
        let mut mf_max = Vec::with_capacity(nd);
        for (t, d) in tables.iter().zip(&model.dampers) {
            let c = Characteristic::new(t);
            let at = |i: f64| -> Result<(f64, f64), StrategyError> {
                let mf = c
                    .friction_torque_nm(i)
                    .map_err(|e| err(format!("damper `{}`: design current: {e}", d.name)))?;
                let dv = c
                    .viscous_damping_nms_per_rad(i)
                    .map_err(|e| err(format!("damper `{}`: design current: {e}", d.name)))?;
                Ok((mf.value, dv.value))
            };
            design_d.push(at(settings.design_current_a)?.1);
            mf_max.push(at(c.max_admissible_current_a())?.0);
        }
        // Filtered sensors: loop index, model kind, noise std.
        let names: Vec<String> = if settings.sensors.is_empty() {
            loop_settings
                .sensors
                .iter()
                .filter(|n| {
                    model
                        .sensors
                        .iter()
                        .any(|s| &s.name == *n && matches!(s.kind, SensorKind::Torque { .. }))
                })
                .cloned()
                .collect()
        } else {
            settings.sensors.clone()
        };
        if names.is_empty() {
            return Err(err(
                "the loop reads no torque sensor for the state estimator (name its sensors)".into(),
            ));
        }
        let mut sensor_index = Vec::with_capacity(names.len());
        let mut noise_std = Vec::with_capacity(names.len());
        for name in &names {
            let idx = loop_sensor_index(loop_settings, name).map_err(err)?;
            let kind = model
                .sensors
                .iter()
                .find(|s| &s.name == name)
                .map(|s| s.kind);
            let floor = match kind {
                Some(SensorKind::Torque { .. }) => settings.torque_noise_floor_nm,
                Some(SensorKind::Speed { .. }) => settings.speed_noise_floor_rad_s,
                _ => {
                    return Err(err(format!(
                        "sensor `{name}`: the estimator reads torque and speed sensors only (an angle carries the train's growing rotation)"
                    )))
                }
            };
            if !(floor.is_finite() && floor > 0.0) {
                return Err(err(format!("the noise floors must be > 0, found {floor}")));
            }
            let m = loop_settings
                .measurement
                .get(idx)
                .copied()
                .unwrap_or(Measurement::default());
            // Quantization adds a uniform error of variance q^2 / 12.
            let std = (m.noise_std.powi(2) + m.quantization_step.powi(2) / 12.0).sqrt();
            sensor_index.push(idx);
            noise_std.push(std.max(floor));
        }
        match &settings.mean {
            MeanRemoval::LowPass { corner_hz } if !(corner_hz.is_finite() && *corner_hz > 0.0) => {
                return Err(err(format!(
                    "the mean's low-pass corner must be > 0 Hz, found {corner_hz}"
                )))
            }
            MeanRemoval::Known { values } if values.len() != names.len() => {
                return Err(err(format!(
                    "{} filtered sensors need {} known mean values, found {}",
                    names.len(),
                    names.len(),
                    values.len()
                )))
            }
            _ => {}
        }
        let w = settings.disturbance_torque_nm;
        if !(w.is_finite() && w >= 0.0) {
            return Err(err(format!(
                "disturbance_torque_nm must be >= 0, found {w}"
            )));
        }
        let stations: Vec<&str> = if settings.disturbance_stations.is_empty() {
            let mut s: Vec<&str> = model
                .motors
                .iter()
                .map(|m| model.stations[m.station].name.as_str())
                .chain(
                    model
                        .loads
                        .iter()
                        .map(|l| model.stations[l.station].name.as_str()),
                )
                .collect();
            s.dedup();
            s
        } else {
            settings
                .disturbance_stations
                .iter()
                .map(|s| s.as_str())
                .collect()
        };
        if settings.modes < 2 {
            return Err(err(format!(
                "the model needs at least 2 modes, found {}",
                settings.modes
            )));
        }
        let modal = ModalModel::with_modes(model, settings.modes)
            .map_err(|e| err(format!("modal model: {e}")))?
            .without_static_correction();
        let full = StateSpace::from_modal(&modal, &design_d, &stations)
            .map_err(|e| err(format!("state space: {e}")))?;
        let system = full
            .vibratory()
            .map_err(|e| err(format!("state space: {e}")))?
            .system;
        let inputs = system.damper_inputs();
        let outputs: Vec<usize> = names
            .iter()
            .map(|n| system.output(n).expect("a model sensor is an output"))
            .collect();
        let mut process: Vec<(usize, f64)> = inputs
            .iter()
            .zip(&mf_max)
            .map(|(&k, &mf)| (k, friction_intensity(mf, period_s)))
            .collect();
        process.extend((0..stations.len()).map(|k| (k, friction_intensity(w, period_s))));
        let noise = NoiseModel {
            process,
            measurement_std: noise_std,
        };
        // The filter's numerics failing is a design failure, reported for this strategy only.
        let kd = design(&system, &inputs, &outputs, &noise, period_s)
            .map_err(|e| StrategyError::design(format!("{who}: Kalman filter: {e}")))?;
        let n = system.order();
        let slip_out: Vec<usize> = (0..nd)
            .map(|j| {
                system
                    .outputs
                    .iter()
                    .position(|o| o.kind == OutputKind::Slip(j))
                    .expect("every damper has a slip output")
            })
            .collect();
        let slip_rows: Vec<f64> = slip_out
            .iter()
            .flat_map(|&o| {
                let c = &system.c;
                (0..n).map(move |i| c[(o, i)])
            })
            .collect();
        let slip_std: Vec<f64> = (0..nd)
            .map(|j| {
                let r = &slip_rows[j * n..(j + 1) * n];
                let pr: f64 = (0..n)
                    .map(|a| r[a] * (0..n).map(|b| kd.posterior[(a, b)] * r[b]).sum::<f64>())
                    .sum();
                pr.max(0.0).sqrt().max(f64::MIN_POSITIVE)
            })
            .collect();
        // d/dt of the vibration energy x' W x / 2 per unit damper torque: (W b_j)' x, the
        // vibratory shaft speed at damper j (physics-notes §6.1).
        let shaft_speed_rows: Vec<f64> = inputs
            .iter()
            .flat_map(|&k| {
                let sys = &system;
                (0..n).map(move |i| (0..n).map(|a| sys.energy[(i, a)] * sys.b[(a, k)]).sum())
            })
            .collect();
        let p = names.len();
        let means = vec![FirstOrderLag::settled(0.0, 0.0); p];
        let gamma = row_major(&kd.discrete.gamma);
        let slip_gamma: Vec<f64> = (0..nd)
            .flat_map(|j| {
                let (row, g) = (&slip_rows[j * n..(j + 1) * n], &gamma);
                (0..nd).map(move |k| (0..n).map(|i| row[i] * g[i * nd + k]).sum())
            })
            .collect();
        Ok(ModalEstimator {
            phi: row_major(&kd.discrete.phi),
            gamma,
            slip_gamma,
            small: vec![0.0; nd * nd],
            slips: vec![0.0; nd],
            extra_d: vec![0.0; nd],
            c: row_major(&kd.discrete.c),
            l: row_major(&kd.gain),
            design: kd,
            system,
            design_d,
            tables,
            friction: loop_settings.friction,
            sensor_index,
            sensor_names: names,
            mean: settings.mean.clone(),
            n,
            nd,
            slip_rows,
            shaft_speed_rows,
            slip_std,
            x: vec![0.0; n],
            predicted: vec![0.0; n],
            input_start: vec![0.0; nd],
            input: vec![0.0; nd],
            y: vec![0.0; p],
            means,
            started: false,
        })
    }

    /// The vibratory state space the filter runs on (states, outputs, energy).
    pub fn system(&self) -> &StateSpace {
        &self.system
    }

    /// The filter's design (gain, steady covariances, discrete model).
    pub fn design(&self) -> &KalmanDesign {
        &self.design
    }

    /// The model's viscous coefficient per damper, N m s/rad.
    pub fn design_damping_nms_per_rad(&self) -> &[f64] {
        &self.design_d
    }

    /// The loop sensors the filter reads, in the order of its measurement vector.
    pub fn sensor_names(&self) -> &[String] {
        &self.sensor_names
    }

    /// Forget the estimate: the next update starts from zero vibration.
    pub fn reset(&mut self) {
        self.started = false;
        self.x.fill(0.0);
    }

    /// Whether the estimate and the mean removal's states are finite ([`super::strategy::Strategy::healthy`]).
    pub fn is_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite()) && self.means.iter().all(|m| m.value.is_finite())
    }

    /// The present state estimate (vibratory states, [`Self::system`]'s order).
    pub fn estimate(&self) -> &[f64] {
        &self.x
    }

    /// An error naming the first non-finite state of the estimate, if any (a reading that
    /// overflowed, a diverging filter): what the strategies' `check_state` reports.
    pub fn check_finite(&self) -> Result<(), String> {
        match self.x.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(k) => Err(format!(
                "the Kalman estimate is not finite (state {k} = {}; its last measurement \
                 vector {:?} of {})",
                self.x[k],
                self.y,
                self.sensor_names.join(", ")
            )),
        }
    }

    /// Estimated slip of damper `j`, rad/s.
    pub fn slip_rad_s(&self, j: usize) -> f64 {
        dot(&self.slip_rows[j * self.n..(j + 1) * self.n], &self.x)
    }

    /// Estimated vibratory shaft speed at damper `j` (relative to the train's mean speed),
    /// rad/s: the rate of the vibration energy per unit torque of that damper.
    pub fn shaft_speed_rad_s(&self, j: usize) -> f64 {
        dot(
            &self.shaft_speed_rows[j * self.n..(j + 1) * self.n],
            &self.x,
        )
    }

    /// The expected sign of the friction at the estimated slip `s` of damper `j` (module doc).
    fn friction_sign(&self, j: usize, s: f64) -> f64 {
        (s * (2.0 / std::f64::consts::PI).sqrt() / self.slip_std[j]).clamp(-1.0, 1.0)
    }

    /// (M_F, d) of damper `j` at `current_a` (clamped to the characteristic's range).
    pub fn friction_and_damping(&self, j: usize, current_a: f64) -> (f64, f64) {
        let c = Characteristic::new(&self.tables[j]);
        let i = current_a.clamp(0.0, c.max_admissible_current_a());
        let mf = if self.friction {
            c.friction_torque_nm(i).map_or(0.0, |v| v.value)
        } else {
            0.0
        };
        (
            mf,
            c.viscous_damping_nms_per_rad(i).map_or(0.0, |v| v.value),
        )
    }

    /// Estimated torque of damper `j` on the shaft at `current_a` and the estimated slip, N m.
    pub fn damper_torque_nm(&self, j: usize, current_a: f64) -> f64 {
        let s = self.slip_rad_s(j);
        let (mf, d) = self.friction_and_damping(j, current_a);
        -(mf * self.friction_sign(j, s) + d * s)
    }

    /// The friction torques at the state `x` into `out`, and each damper's viscous coefficient
    /// above the design's into [`Self::extra_d`] (module doc).
    fn excess_torques(&mut self, x: &[f64], currents_a: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            let s = dot(&self.slip_rows[j * self.n..(j + 1) * self.n], x);
            let (mf, d) = self.friction_and_damping(j, currents_a[j]);
            *o = -mf * self.friction_sign(j, s);
            self.extra_d[j] = d - self.design_d[j];
        }
    }

    /// `predicted = Phi x + Gamma u` with `u = input - extra_d * (slip(x) + slip(predicted)) / 2`:
    /// the viscous torque beyond the design's by the trapezoidal rule, implicit in the
    /// predicted slips (solved by the Woodbury identity, nd x nd). Explicit, it was unstable
    /// once the period times the extra damping over the ring's inertia exceeded 2 (a micro
    /// rig's 0.2 A: 2.15, NaN within a second); implicit, it is A-stable at every current.
    fn predict(&mut self) {
        let (n, m) = (self.n, self.nd);
        for j in 0..m {
            self.slips[j] = dot(&self.slip_rows[j * n..(j + 1) * n], &self.x);
        }
        for i in 0..n {
            let g = &self.gamma[i * m..(i + 1) * m];
            let u: f64 = (0..m)
                .map(|k| g[k] * (self.input[k] - 0.5 * self.extra_d[k] * self.slips[k]))
                .sum();
            self.predicted[i] = dot(&self.phi[i * n..(i + 1) * n], &self.x) + u;
        }
        if self.extra_d.iter().all(|d| *d == 0.0) {
            return;
        }
        // (I + Gamma D S / 2) p = y  <=>  p = y - Gamma D w / 2, (I + S Gamma D / 2) w = S y.
        for j in 0..m {
            self.slips[j] = dot(&self.slip_rows[j * n..(j + 1) * n], &self.predicted);
            for k in 0..m {
                self.small[j * m + k] = f64::from(u8::from(j == k))
                    + 0.5 * self.slip_gamma[j * m + k] * self.extra_d[k];
            }
        }
        if !solve_in_place(&mut self.small, &mut self.slips, m) {
            // A singular step (no physical current makes one): the explicit prediction
            // stands, and a non-finite result is caught by the strategy's health check.
            return;
        }
        for i in 0..n {
            let g = &self.gamma[i * m..(i + 1) * m];
            let c: f64 = (0..m).map(|k| g[k] * self.extra_d[k] * self.slips[k]).sum();
            self.predicted[i] -= 0.5 * c;
        }
    }

    /// One sample: remove the operating point, predict over the period with the known damper
    /// torques, correct with the measurement (skipped while a filtered sensor is invalid).
    pub fn update(&mut self, sample: &Sample<'_>) {
        let h = sample.period_s;
        let mut valid = true;
        for (k, &idx) in self.sensor_index.iter().enumerate() {
            let v = sample.measured[idx];
            valid &= sample.valid[idx];
            let mean = match &self.mean {
                MeanRemoval::Known { values } => values[k],
                MeanRemoval::LowPass { corner_hz } => {
                    let lag = &mut self.means[k];
                    if !self.started {
                        *lag = FirstOrderLag::settled(
                            1.0 / (2.0 * std::f64::consts::PI * corner_hz),
                            v,
                        );
                        v
                    } else if sample.valid[idx] {
                        lag.step(v, h)
                    } else {
                        lag.value
                    }
                }
            };
            self.y[k] = v - mean;
        }
        if self.started {
            // Heun on the friction torques (the known input at both ends of the period), the
            // trapezoidal rule implicit on the viscous excess (`predict`).
            let mut start = std::mem::take(&mut self.input_start);
            let x = std::mem::take(&mut self.x);
            self.excess_torques(&x, sample.coil_current_a, &mut start);
            self.x = x;
            self.input.copy_from_slice(&start);
            self.predict();
            let mut end = std::mem::take(&mut self.input);
            let predicted = std::mem::take(&mut self.predicted);
            self.excess_torques(&predicted, sample.coil_current_a, &mut end);
            self.predicted = predicted;
            for (e, s) in end.iter_mut().zip(&start) {
                *e = 0.5 * (*e + s);
            }
            self.input = end;
            self.input_start = start;
            self.predict();
        } else {
            self.predicted.fill(0.0);
            self.started = true;
        }
        let (n, p) = (self.n, self.y.len());
        if valid {
            for k in 0..p {
                self.y[k] -= dot(&self.c[k * n..(k + 1) * n], &self.predicted);
            }
            for i in 0..n {
                self.x[i] = self.predicted[i] + dot(&self.l[i * p..(i + 1) * p], &self.y);
            }
        } else {
            self.x.copy_from_slice(&self.predicted);
        }
    }
}
