//! Torque sources on the train's stations as the time integrator sees them: electrical states
//! with affine dynamics `x' = A(t, Omega) x + b(t, Omega)`, a torque `T(t, x, Omega)`, and the
//! trapezoidal step of the states for a given end speed.

use serde::Serialize;

use super::induction::InductionMachine;
use super::supply::Supply;
use crate::integration::dense::Lu4;
use crate::model::StationId;
use crate::numeric::solve_dense;
use crate::signal::excitation::TimeFunction;

/// Field-oriented torque control around an induction machine (the programmable brake): a
/// current-controlled inverter impresses the stator currents, PI current loops in the rotor-flux
/// frame act as first-order lags of bandwidth `current_bandwidth_hz`, and indirect field
/// orientation commands `i_d* = psi*/M`, `i_q* = 2 L_r T*(t) / (3 p M psi*)`, slip frequency
/// `R_r M i_q* / (L_r psi*)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TorqueControl {
    /// The programmed torque T*(t), N m.
    pub reference: TimeFunction,
    /// Rotor flux reference psi*, Wb (amplitude-invariant).
    pub rotor_flux_wb: f64,
    pub current_bandwidth_hz: f64,
}

/// What produces a drive's torque.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TorqueSource {
    /// An ideal source of constant torque, N m.
    Constant { torque_nm: f64 },
    /// `torque_nm - slope_nms_per_rad * Omega` (a linearized motor characteristic).
    LinearInSpeed {
        torque_nm: f64,
        slope_nms_per_rad: f64,
    },
    /// An induction machine on a voltage supply, by Park's equations (eq. 4.1); states: the
    /// flux linkages `[psi_as, psi_bs, psi_dr, psi_qr]`, Wb, in the frame that rotates with the
    /// supply voltage vector. That is the general-frame form of the same four equations (torque,
    /// powers and current magnitudes are frame-invariant), chosen because the trapezoidal rule
    /// then sees slip-frequency dynamics only: in the stationary frame its phase error on the
    /// supply frequency, `(omega_s h)^2 / 12`, would act as a slip error, amplified by `1 / s`
    /// in the torque near synchronous speed.
    Induction {
        machine: InductionMachine,
        supply: Supply,
    },
    /// An induction machine under field-oriented torque control; states: rotor flux and stator
    /// current in the commanded rotor-flux frame `[psi_d, psi_q, i_d, i_q]` (Wb, A). With the
    /// controller's rotor model exact, the machine's speed cancels from these equations: the
    /// brake is a torque source filtered by its current loops and flux dynamics.
    FieldOriented {
        machine: InductionMachine,
        control: TorqueControl,
    },
}

/// A torque source acting on a station.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Drive {
    pub name: String,
    pub station: StationId,
    pub source: TorqueSource,
}

type Affine = ([[f64; 4]; 4], [f64; 4]);

/// Electrical states of a drive in fixed-size storage (entries beyond
/// [`TorqueSource::state_len`] are 0).
pub type States = [f64; 4];

/// The first (at most four) entries of `x` as [`States`].
pub fn states(x: &[f64]) -> States {
    let mut s = [0.0; 4];
    for (a, b) in s.iter_mut().zip(x) {
        *a = *b;
    }
    s
}

impl Drive {
    /// The drive in steady operation: a V/f ramp taken as finished (its final voltage and
    /// frequency from t = 0), for runs that start at the operating point.
    pub fn settled(mut self) -> Drive {
        if let TorqueSource::Induction { supply, .. } = &mut self.source {
            let (phase_voltage_v, frequency_hz) = supply.steady();
            *supply = Supply::Grid {
                phase_voltage_v,
                frequency_hz,
            };
        }
        self
    }
}

impl TorqueSource {
    /// Number of electrical states.
    pub fn state_len(&self) -> usize {
        match self {
            TorqueSource::Constant { .. } | TorqueSource::LinearInSpeed { .. } => 0,
            TorqueSource::Induction { .. } | TorqueSource::FieldOriented { .. } => 4,
        }
    }

    /// Whether the torque depends on the station speed (then the integrator couples it
    /// implicitly with the train).
    pub fn speed_dependent(&self) -> bool {
        matches!(
            self,
            TorqueSource::LinearInSpeed { .. } | TorqueSource::Induction { .. }
        )
    }

    /// Torque on the station, N m.
    pub fn torque_nm(&self, x: &[f64], omega_rad_s: f64) -> f64 {
        match self {
            TorqueSource::Constant { torque_nm } => *torque_nm,
            TorqueSource::LinearInSpeed {
                torque_nm,
                slope_nms_per_rad,
            } => torque_nm - slope_nms_per_rad * omega_rad_s,
            TorqueSource::Induction { machine, .. } => machine.torque_nm(&[x[0], x[1], x[2], x[3]]),
            TorqueSource::FieldOriented { machine, .. } => {
                1.5 * f64::from(machine.pole_pairs) * machine.magnetizing_h
                    / machine.rotor_inductance_h()
                    * (x[0] * x[3] - x[1] * x[2])
            }
        }
    }

    /// Electrical input and copper-loss power, W, of a supplied machine at `t_s` (None for
    /// other sources).
    pub fn electrical_power_w(&self, t_s: f64, x: &[f64]) -> Option<(f64, f64)> {
        match self {
            TorqueSource::Induction { machine, supply } => {
                let psi = [x[0], x[1], x[2], x[3]];
                let u = [2f64.sqrt() * supply.amplitude_and_angle(t_s).0, 0.0];
                Some((machine.input_power_w(&psi, u), machine.copper_loss_w(&psi)))
            }
            _ => None,
        }
    }

    /// Stator current space-vector magnitude (phase peak), A; 0 for ideal sources.
    pub fn stator_current_a(&self, x: &[f64]) -> f64 {
        match self {
            TorqueSource::Induction { machine, .. } => {
                let i = machine.currents(&[x[0], x[1], x[2], x[3]]);
                i[0].hypot(i[1])
            }
            TorqueSource::FieldOriented { .. } => x[2].hypot(x[3]),
            _ => 0.0,
        }
    }

    /// `A` and `b` of the electrical dynamics at `t`, speed `omega`.
    fn affine(&self, t_s: f64, omega_rad_s: f64) -> Affine {
        let mut a = [[0.0; 4]; 4];
        let mut b = [0.0; 4];
        match self {
            TorqueSource::Induction { machine, supply } => {
                // Columns of the linear map psi -> dpsi (zero supply) in the stationary frame,
                // then the frame's rotation -j w_f psi on stator and rotor, then the supply.
                for (k, unit) in (0..4).map(|k| (k, unit_vector(k))) {
                    let col = machine.flux_derivative(&unit, [0.0, 0.0], omega_rad_s);
                    for r in 0..4 {
                        a[r][k] = col[r];
                    }
                }
                let wf = 2.0 * std::f64::consts::PI * supply.frequency_hz(t_s);
                for axis in [0, 2] {
                    a[axis][axis + 1] += wf;
                    a[axis + 1][axis] -= wf;
                }
                b[0] = 2f64.sqrt() * supply.amplitude_and_angle(t_s).0;
            }
            TorqueSource::FieldOriented { machine, control } => {
                let (m, lr, rr) = (
                    machine.magnetizing_h,
                    machine.rotor_inductance_h(),
                    machine.rotor_resistance_ohm,
                );
                let (id, iq) = control.commanded_currents(machine, t_s);
                let slip_w = rr * m * iq / (lr * control.rotor_flux_wb);
                let wc = 2.0 * std::f64::consts::PI * control.current_bandwidth_hz;
                a[0] = [-rr / lr, slip_w, rr * m / lr, 0.0];
                a[1] = [-slip_w, -rr / lr, 0.0, rr * m / lr];
                a[2][2] = -wc;
                a[3][3] = -wc;
                b = [0.0, 0.0, wc * id, wc * iq];
            }
            TorqueSource::Constant { .. } | TorqueSource::LinearInSpeed { .. } => {}
        }
        (a, b)
    }

    /// The trapezoidal step of the electrical states from `(t0, x0, omega0)` to `t1` at end
    /// speed `omega1`: `(I - h/2 A1) x1 = x0 + h/2 (A0 x0 + b0 + b1)`. None if singular.
    pub fn step(&self, t0: f64, x0: &[f64], omega0: f64, t1: f64, omega1: f64) -> Option<Vec<f64>> {
        if self.state_len() == 0 {
            return Some(Vec::new());
        }
        let (x1, _) = self.step_states(t0, &states(x0), omega0, t1, omega1, false)?;
        Some(x1.to_vec())
    }

    /// [`Self::step`] on fixed-size states (unused entries 0), and with `slope` also
    /// `dx1 / domega1`: A is affine in the speed, so differentiating the step equation gives
    /// `(I - h/2 A1) dx1 = h/2 (dA/dOmega) x1` with the same factors (the time integrator's
    /// Newton iteration on the drive torque; no allocation).
    pub fn step_states(
        &self,
        t0: f64,
        x0: &States,
        omega0: f64,
        t1: f64,
        omega1: f64,
        slope: bool,
    ) -> Option<(States, States)> {
        if self.state_len() == 0 {
            return Some(([0.0; 4], [0.0; 4]));
        }
        let h = t1 - t0;
        let (a0, b0) = self.affine(t0, omega0);
        let (a1, b1) = self.affine(t1, omega1);
        let mut lhs = [[0.0; 4]; 4];
        let mut rhs = [0.0; 4];
        for r in 0..4 {
            for c in 0..4 {
                lhs[r][c] = f64::from(u8::from(r == c)) - 0.5 * h * a1[r][c];
            }
            let a0x: f64 = (0..4).map(|c| a0[r][c] * x0[c]).sum();
            rhs[r] = x0[r] + 0.5 * h * (a0x + b0[r] + b1[r]);
        }
        let lu = Lu4::new(&lhs)?;
        let x1 = lu.solve(rhs)?;
        let dx = match self {
            TorqueSource::Induction { machine, .. } if slope => {
                // dA/dOmega: -p at (2, 3), +p at (3, 2) (the rotor's p Omega psi terms).
                let p = 0.5 * h * f64::from(machine.pole_pairs);
                lu.solve([0.0, 0.0, -p * x1[3], p * x1[2]])?
            }
            _ => [0.0; 4],
        };
        Some((x1, dx))
    }

    /// `dT/dOmega` along a step: the torque's change with the end speed through the end states
    /// (`dx`, from [`Self::step_states`]) and directly (a speed-linear source).
    pub fn torque_slope(&self, x: &States, dx: &States) -> f64 {
        match self {
            TorqueSource::Induction { machine, .. } => {
                // T = 3/2 p M (i_bs i_dr - i_as i_qr), the currents linear in the fluxes.
                let (i, di) = (machine.currents(x), machine.currents(dx));
                1.5 * f64::from(machine.pole_pairs)
                    * machine.magnetizing_h
                    * (di[1] * i[2] + i[1] * di[2] - di[0] * i[3] - i[0] * di[3])
            }
            TorqueSource::LinearInSpeed {
                slope_nms_per_rad, ..
            } => -slope_nms_per_rad,
            TorqueSource::Constant { .. } | TorqueSource::FieldOriented { .. } => 0.0,
        }
    }

    /// Electrical states of the steady operation at constant speed `omega` at time `t_s`
    /// (for the field-oriented brake: established flux, currents at the reference torque).
    pub fn steady_states(&self, omega_rad_s: f64, t_s: f64) -> Vec<f64> {
        match self {
            TorqueSource::Constant { .. } | TorqueSource::LinearInSpeed { .. } => Vec::new(),
            TorqueSource::Induction { machine, supply } => {
                // Constant in the supply frame: the phasor solution for a real voltage vector.
                let (u, f) = supply.steady();
                let _ = t_s;
                machine.steady_fluxes(omega_rad_s, u, f, 0.0).to_vec()
            }
            TorqueSource::FieldOriented { machine, control } => {
                let (id, iq) = control.commanded_currents(machine, t_s);
                vec![control.rotor_flux_wb, 0.0, id, iq]
            }
        }
    }

    /// Steady (mean) torque at constant speed `omega`, N m: the T-circuit for a supplied
    /// machine, the mean reference for a torque-controlled one.
    pub fn steady_torque_nm(&self, omega_rad_s: f64) -> f64 {
        match self {
            TorqueSource::Induction { machine, supply } => {
                let (u, f) = supply.steady();
                let s = machine.slip(omega_rad_s, f);
                if s == 0.0 {
                    0.0
                } else {
                    machine.circuit(s, u, f).torque_nm
                }
            }
            TorqueSource::FieldOriented { control, .. } => control.reference.mean_nm(),
            other => other.torque_nm(&[], omega_rad_s),
        }
    }
}

impl TorqueSource {
    /// Small-signal torque response to a speed oscillation `dOmega e^{j w t}` about steady
    /// operation at `omega0`: `dT / dOmega`, N m s/rad, complex, at `frequency_hz`. Its real
    /// part is minus the electro-magnetic damping the machine adds at its station, its imaginary
    /// part over `w` minus an electro-magnetic stiffness. From Park's equations linearized about
    /// their steady state: `(j w - A0) dx = (dA/dOmega) x0 dOmega`, `dT = grad T(x0) . dx`.
    pub fn speed_response(&self, omega0: f64, frequency_hz: f64) -> Option<num_complex::Complex64> {
        use num_complex::Complex64;
        match self {
            TorqueSource::Constant { .. } | TorqueSource::FieldOriented { .. } => {
                return Some(Complex64::new(0.0, 0.0))
            }
            TorqueSource::LinearInSpeed {
                slope_nms_per_rad, ..
            } => return Some(Complex64::new(-slope_nms_per_rad, 0.0)),
            TorqueSource::Induction { .. } => {}
        }
        // Steady operation: after any ramp, where the supply frame sees constant states.
        let t = match self {
            TorqueSource::Induction {
                supply: Supply::VfRamp { ramp_s, .. },
                ..
            } => 2.0 * ramp_s,
            _ => 0.0,
        };
        let x0 = self.steady_states(omega0, t);
        let (a0, _) = self.affine(t, omega0);
        // A is affine in Omega: a unit difference gives dA/dOmega exactly.
        let (a1, _) = self.affine(t, omega0 + 1.0);
        let g: Vec<f64> = (0..4)
            .map(|r| (0..4).map(|c| (a1[r][c] - a0[r][c]) * x0[c]).sum())
            .collect();
        // (j w - A0)(xr + j xi) = g as a real 8 x 8 system.
        let w = 2.0 * std::f64::consts::PI * frequency_hz;
        let mut m = vec![vec![0.0; 8]; 8];
        for r in 0..4 {
            for c in 0..4 {
                m[r][c] = -a0[r][c];
                m[r + 4][c + 4] = -a0[r][c];
            }
            m[r][r + 4] = -w;
            m[r + 4][r] = w;
        }
        let mut rhs = g.clone();
        rhs.extend([0.0; 4]);
        let dx = solve_dense(m, rhs, 0.0)?;
        // The torque is quadratic in the states: central differences give its gradient exactly.
        let grad: Vec<f64> = (0..4)
            .map(|k| {
                let (mut up, mut down) = (x0.clone(), x0.clone());
                let e = 1e-3 * (1.0 + x0[k].abs());
                up[k] += e;
                down[k] -= e;
                (self.torque_nm(&up, omega0) - self.torque_nm(&down, omega0)) / (2.0 * e)
            })
            .collect();
        let re: f64 = (0..4).map(|k| grad[k] * dx[k]).sum();
        let im: f64 = (0..4).map(|k| grad[k] * dx[k + 4]).sum();
        Some(Complex64::new(re, im))
    }
}

impl TorqueControl {
    /// Commanded `(i_d*, i_q*)`, A, at `t_s`.
    fn commanded_currents(&self, machine: &InductionMachine, t_s: f64) -> (f64, f64) {
        let m = machine.magnetizing_h;
        let id = self.rotor_flux_wb / m;
        let iq = 2.0 * machine.rotor_inductance_h() * self.reference.at(t_s)
            / (3.0 * f64::from(machine.pole_pairs) * m * self.rotor_flux_wb);
        (id, iq)
    }
}

fn unit_vector(k: usize) -> [f64; 4] {
    let mut e = [0.0; 4];
    e[k] = 1.0;
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab_machine() -> InductionMachine {
        InductionMachine {
            stator_resistance_ohm: 4.85,
            rotor_resistance_ohm: 3.805,
            stator_leakage_h: 0.016,
            rotor_leakage_h: 0.016,
            magnetizing_h: 0.258,
            pole_pairs: 2,
        }
    }

    /// Integrate a source's states at constant speed for `duration` and return the torque
    /// samples of the last `tail` seconds.
    fn run(source: &TorqueSource, omega: f64, h: f64, duration: f64, tail: f64) -> Vec<f64> {
        let mut x = vec![0.0; source.state_len()];
        let n = (duration / h).round() as usize;
        let keep = (tail / h).round() as usize;
        let mut out = Vec::new();
        for k in 0..n {
            let t = k as f64 * h;
            x = source.step(t, &x, omega, t + h, omega).unwrap();
            if k + keep >= n {
                out.push(source.torque_nm(&x, omega));
            }
        }
        out
    }

    #[test]
    fn field_oriented_torque_follows_the_reference_through_the_current_loop() {
        use num_complex::Complex64;
        let machine = lab_machine();
        let fc = 1000.0;
        // i_q* per N m of reference (the controller's inverse torque law).
        let iq_per_nm = 2.0 * machine.rotor_inductance_h()
            / (3.0 * f64::from(machine.pole_pairs) * machine.magnetizing_h * 0.9);
        for f in [5.0, 54.4, 150.0] {
            let source = TorqueSource::FieldOriented {
                machine,
                control: TorqueControl {
                    reference: TimeFunction::Harmonic {
                        mean_nm: -10.0,
                        amplitude_nm: 0.5,
                        frequency_hz: f,
                        phase_rad: 0.0,
                    },
                    rotor_flux_wb: 0.9,
                    current_bandwidth_hz: fc,
                },
            };
            // A step dividing the period (~1e-5 s), 1 s: the flux transient of the current
            // lag (time constant L_r / R_r = 72 ms) dies to e^-14; analyse the last period.
            let per = (1.0 / (f * 1e-5)).round() as usize;
            let h = 1.0 / (f * per as f64);
            let n = (1.0 * f).ceil() as usize * per;
            let mut x = source.steady_states(0.0, 0.0);
            let (mut torque, mut current) = (Complex64::default(), Complex64::default());
            for k in 0..n {
                let t = k as f64 * h;
                x = source.step(t, &x, 100.0, t + h, 100.0).unwrap();
                if k + per >= n {
                    // Complex amplitude c of Re(c e^{i w t}): (2 / N) sum v e^{-i w t}.
                    let w = 2.0 * std::f64::consts::PI * f;
                    let e = Complex64::from_polar(2.0 / per as f64, -w * (t + h));
                    torque += e * (source.torque_nm(&x, 0.0) + 10.0);
                    current += e * (x[3] + 10.0 * iq_per_nm);
                }
            }
            // Reference 0.5 sin(w t) = Re(-0.5 i e^{i w t}) through 1 / (1 + i f / fc).
            let expected = Complex64::new(0.0, -0.5) / Complex64::new(1.0, f / fc);
            let expected_current = expected * iq_per_nm;
            let (et, ei) = (
                (torque - expected).norm() / expected.norm(),
                (current - expected_current).norm() / expected_current.norm(),
            );
            eprintln!("{f} Hz: torque {torque:.6} vs {expected:.6} ({et:.2e}), i_q {current:.6} vs {expected_current:.6} ({ei:.2e})");
            // Reason: i_q obeys the first-order lag exactly; the trapezoidal rule's error on it
            // is O((w h)^2) (observed <= 1.1e-6 at 150 Hz), so 1e-5.
            assert!(ei < 1e-5, "{f} Hz: i_q off the first-order lag by {ei:e}");
            // Reason: the torque also sees the rotor flux q-axis the current error drives,
            // relative (R_r / L_r) / omega_c = 2.2e-3 at every f (observed 2.1-2.2e-3), so
            // 5e-3; a doubled bandwidth moves the 150 Hz value by 7 %.
            assert!(
                et < 5e-3,
                "{f} Hz: torque off the first-order lag by {et:e}"
            );
        }
    }

    #[test]
    fn constant_speed_park_torque_settles_to_the_circuit() {
        let machine = lab_machine();
        let source = TorqueSource::Induction {
            machine,
            supply: Supply::Grid {
                phase_voltage_v: 220.0,
                frequency_hz: 50.0,
            },
        };
        let omega = 0.95 * machine.synchronous_speed_rad_s(50.0);
        let samples = run(&source, omega, 2e-5, 1.5, 0.02);
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let circuit = machine.circuit(0.05, 220.0, 50.0).torque_nm;
        assert!((mean - circuit).abs() < 1e-3 * circuit, "{mean} {circuit}");
    }
}
