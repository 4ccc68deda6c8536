//! Torque sources on the train's stations as the time integrator sees them: electrical states
//! with affine dynamics `x' = A(t, Omega) x + b(t, Omega)`, a torque `T(t, x, Omega)`, and the
//! trapezoidal step of the states for a given end speed.

use serde::Serialize;

use super::induction::InductionMachine;
use super::supply::Supply;
use crate::integration::dense::{solve_block_upper_4, Lu4};
use crate::model::StationId;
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

pub(super) type Affine = ([[f64; 4]; 4], [f64; 4]);

/// Electrical states of a drive in fixed-size storage (entries beyond
/// [`TorqueSource::state_len`] are 0).
pub type States = [f64; 4];

/// An electrical step with its end-speed-independent part solved ([`TorqueSource::prepare_step`]).
///
/// The step matrix at end speed Omega is `L + s (e2 e3^T - e3 e2^T)`, `L = I - h/2 A1(0)`,
/// `s = c Omega`, `c = h/2 p`: a rank-2 change of L. With `z = L^-1 rhs` and `g_k = L^-1 e_k`
/// the end states are `x1 = z - s (g2 x1[3] - g3 x1[2])`, whose rotor components solve a 2 x 2
/// system (Sherman-Morrison-Woodbury). L's eigenvalues are `1 - h/2 lambda(A1(0))` with the
/// standstill dynamics stable, so L is never near singular.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PreparedStep {
    z: States,
    g2: States,
    g3: States,
    /// `h/2 p`, 0 for a source whose dynamics do not depend on the speed.
    c: f64,
}

/// The step factors of a time-invariant source for one step length
/// ([`TorqueSource::prepare_step_cached`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StepCache {
    /// Step length, s.
    h: f64,
    /// A(Omega = 0) and b, constant in time.
    a: [[f64; 4]; 4],
    b: States,
    /// `(I - h/2 A(0))^-1`.
    inverse: [[f64; 4]; 4],
    pole_pairs: f64,
}

impl PreparedStep {
    /// End states at end speed `omega1` and, with `slope`, `dx1 / domega1` (zeros without).
    pub fn solve(&self, omega1: f64, slope: bool) -> Option<(States, States)> {
        if self.c == 0.0 {
            return Some((self.z, [0.0; 4]));
        }
        let s = self.c * omega1;
        let (g2, g3) = (&self.g2, &self.g3);
        // (1 - s g3[2]) y2 + s g2[2] y3 = w2, -s g3[3] y2 + (1 + s g2[3]) y3 = w3.
        let (m00, m01, m10, m11) = (1.0 - s * g3[2], s * g2[2], -s * g3[3], 1.0 + s * g2[3]);
        let det = m00 * m11 - m01 * m10;
        // x = w - s (g2 y3 - g3 y2) where (y2, y3) are x's rotor components.
        let apply = |w: &States| -> States {
            let y2 = (m11 * w[2] - m01 * w[3]) / det;
            let y3 = (m00 * w[3] - m10 * w[2]) / det;
            let mut x = [0.0; 4];
            for r in 0..4 {
                x[r] = w[r] - s * (g2[r] * y3 - g3[r] * y2);
            }
            x
        };
        let x1 = apply(&self.z);
        let dx = if slope {
            // (L + s U) dx = -c (e2 x1[3] - e3 x1[2]): the same system, rhs through L^-1.
            let w: States = std::array::from_fn(|r| self.c * (x1[2] * g3[r] - x1[3] * g2[r]));
            apply(&w)
        } else {
            [0.0; 4]
        };
        (x1.iter().chain(&dx).all(|v| v.is_finite())).then_some((x1, dx))
    }
}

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
    pub(super) fn affine(&self, t_s: f64, omega_rad_s: f64) -> Affine {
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
        self.prepare_step(t0, x0, omega0, t1)?.solve(omega1, slope)
    }

    /// The part of the electrical step from `(t0, x0, omega0)` to `t1` that does not depend on
    /// the end speed, factored once: the integrator's Newton iteration on the drive torque then
    /// solves each trial end speed in O(1) ([`PreparedStep::solve`]). None if singular.
    pub fn prepare_step(&self, t0: f64, x0: &States, omega0: f64, t1: f64) -> Option<PreparedStep> {
        let mut p = PreparedStep::default();
        if self.state_len() == 0 {
            return Some(p);
        }
        let h = t1 - t0;
        let (a0, b0) = self.affine(t0, omega0);
        // A(Omega) = A(0) + Omega dA/dOmega, dA/dOmega nonzero only at the rotor's (2, 3) and
        // (3, 2) (the p Omega psi terms of a supplied machine).
        let (a1, b1) = self.affine(t1, 0.0);
        let mut rhs = [0.0; 4];
        for r in 0..4 {
            let a0x: f64 = (0..4).map(|c| a0[r][c] * x0[c]).sum();
            rhs[r] = x0[r] + 0.5 * h * (a0x + b0[r] + b1[r]);
        }
        if let TorqueSource::FieldOriented { .. } = self {
            // The current loops drive the rotor flux, never the reverse: block triangular.
            p.z = solve_block_upper_4(&trapezoid_lhs(h, &a1), rhs)?;
            return Some(p);
        }
        let lu = Lu4::new(&trapezoid_lhs(h, &a1))?;
        p.z = lu.solve(rhs)?;
        if let TorqueSource::Induction { machine, .. } = self {
            p.c = 0.5 * h * f64::from(machine.pole_pairs);
            p.g2 = lu.solve([0.0, 0.0, 1.0, 0.0])?;
            p.g3 = lu.solve([0.0, 0.0, 0.0, 1.0])?;
        }
        Some(p)
    }

    /// Whether the electrical dynamics do not depend on time (a supplied machine on a grid):
    /// then its step factors depend on the step length only ([`Self::prepare_step_cached`]).
    fn time_invariant(&self) -> bool {
        matches!(
            self,
            TorqueSource::Induction {
                supply: Supply::Grid { .. },
                ..
            }
        )
    }

    /// [`Self::prepare_step`] for a step of length `h` from `t0`, reusing `cache` for a
    /// time-invariant source (the factors and `L^-1` of its step of length h: a nominal step
    /// then costs a 4 x 4 product instead of a factorization and three solves). The cache is
    /// refilled when h changes; other sources ignore it.
    pub fn prepare_step_cached(
        &self,
        t0: f64,
        x0: &States,
        omega0: f64,
        h: f64,
        cache: &mut Option<StepCache>,
    ) -> Option<PreparedStep> {
        let TorqueSource::Induction { machine, .. } = self else {
            return self.prepare_step(t0, x0, omega0, t0 + h);
        };
        if !self.time_invariant() {
            return self.prepare_step(t0, x0, omega0, t0 + h);
        }
        if cache.as_ref().is_none_or(|c| c.h.to_bits() != h.to_bits()) {
            let (a, b) = self.affine(t0, 0.0);
            let lu = Lu4::new(&trapezoid_lhs(h, &a))?;
            let mut inverse = [[0.0; 4]; 4];
            for c in 0..4 {
                let col = lu.solve(unit_vector(c))?;
                for (row, v) in inverse.iter_mut().zip(col) {
                    row[c] = v;
                }
            }
            *cache = Some(StepCache {
                h,
                a,
                b,
                inverse,
                pole_pairs: f64::from(machine.pole_pairs),
            });
        }
        let k = cache.as_ref()?;
        // A(Omega0) x0 = A(0) x0 + Omega0 (dA/dOmega) x0, dA/dOmega = p (e3 e2^T - e2 e3^T).
        let pw = k.pole_pairs * omega0;
        let mut rhs = [0.0; 4];
        for r in 0..4 {
            let mut a0x: f64 = (0..4).map(|c| k.a[r][c] * x0[c]).sum();
            a0x += match r {
                2 => -pw * x0[3],
                3 => pw * x0[2],
                _ => 0.0,
            };
            rhs[r] = x0[r] + 0.5 * h * (a0x + 2.0 * k.b[r]);
        }
        let product = |v: &States| -> States {
            std::array::from_fn(|r| (0..4).map(|c| k.inverse[r][c] * v[c]).sum())
        };
        let p = PreparedStep {
            z: product(&rhs),
            g2: std::array::from_fn(|r| k.inverse[r][2]),
            g3: std::array::from_fn(|r| k.inverse[r][3]),
            c: 0.5 * h * k.pole_pairs,
        };
        p.z.iter().all(|v| v.is_finite()).then_some(p)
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

/// The trapezoidal step matrix `I - h/2 A` of the electrical states (4 x 4).
fn trapezoid_lhs(h: f64, a: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut lhs = [[0.0; 4]; 4];
    for (r, row) in lhs.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = f64::from(u8::from(r == c)) - 0.5 * h * a[r][c];
        }
    }
    lhs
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

    /// The full trapezoidal step of the states, factored at the end speed (the reference for
    /// the rank-2 update of [`PreparedStep`]).
    fn direct_step(
        source: &TorqueSource,
        t0: f64,
        x0: &States,
        w0: f64,
        h: f64,
        w1: f64,
    ) -> States {
        let (a0, b0) = source.affine(t0, w0);
        let (a1, b1) = source.affine(t0 + h, w1);
        let mut rhs = [0.0; 4];
        for r in 0..4 {
            let a0x: f64 = (0..4).map(|c| a0[r][c] * x0[c]).sum();
            rhs[r] = x0[r] + 0.5 * h * (a0x + b0[r] + b1[r]);
        }
        Lu4::new(&trapezoid_lhs(h, &a1))
            .unwrap()
            .solve(rhs)
            .unwrap()
    }

    #[test]
    fn prepared_step_matches_the_directly_factored_step_and_its_slope() {
        let machine = lab_machine();
        let source = TorqueSource::Induction {
            machine,
            supply: Supply::Grid {
                phase_voltage_v: 220.0,
                frequency_hz: 50.0,
            },
        };
        let x0 = source.steady_states(150.0, 0.0);
        let x0 = states(&x0);
        let mut cache = None;
        for (h, w1) in [(1.5e-4, 148.0), (1.5e-4, 152.0), (3e-3, 0.0), (3e-3, 400.0)] {
            let direct = direct_step(&source, 0.2, &x0, 150.0, h, w1);
            let prepared = source.prepare_step(0.2, &x0, 150.0, 0.2 + h).unwrap();
            let cached = source
                .prepare_step_cached(0.2, &x0, 150.0, h, &mut cache)
                .unwrap();
            let (x1, dx) = prepared.solve(w1, true).unwrap();
            let (c1, cdx) = cached.solve(w1, true).unwrap();
            // The slope by a central difference of the direct step (exact for the rational
            // x1(w1) up to O(e^2) ~ 1e-12 relative and the differences' rounding).
            let e = 1e-3;
            let (up, down) = (
                direct_step(&source, 0.2, &x0, 150.0, h, w1 + e),
                direct_step(&source, 0.2, &x0, 150.0, h, w1 - e),
            );
            let scale = x0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for r in 0..4 {
                // Reason: the same equations solved two ways, rounding only (~1e-15 relative).
                assert!((x1[r] - direct[r]).abs() < 1e-12 * scale, "{h} {w1} {r}");
                assert!((c1[r] - direct[r]).abs() < 1e-12 * scale, "{h} {w1} {r}");
                let fd = (up[r] - down[r]) / (2.0 * e);
                // Reason: central-difference truncation and cancellation, ~1e-9 of the scale.
                assert!(
                    (dx[r] - fd).abs() < 1e-8 * scale,
                    "{h} {w1} {r}: {} {fd}",
                    dx[r]
                );
                assert!((cdx[r] - dx[r]).abs() < 1e-12 * scale, "{h} {w1} {r}");
            }
        }
    }

    #[test]
    fn field_oriented_block_step_matches_the_pivoted_lu_step() {
        let source = TorqueSource::FieldOriented {
            machine: lab_machine(),
            control: TorqueControl {
                reference: TimeFunction::Harmonic {
                    mean_nm: -10.0,
                    amplitude_nm: 2.5,
                    frequency_hz: 54.4,
                    phase_rad: 0.3,
                },
                rotor_flux_wb: 0.9,
                current_bandwidth_hz: 1000.0,
            },
        };
        let x0 = states(&source.steady_states(150.0, 0.0));
        for (t0, h) in [(0.0, 1.5e-4), (0.013, 1.5e-4), (0.2, 3e-3)] {
            let direct = direct_step(&source, t0, &x0, 150.0, h, 150.0);
            let (x1, _) = source
                .prepare_step(t0, &x0, 150.0, t0 + h)
                .unwrap()
                .solve(150.0, false)
                .unwrap();
            let scale = x0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for r in 0..4 {
                // Reason: the same equations solved two ways, rounding only (~1e-15 relative).
                assert!((x1[r] - direct[r]).abs() < 1e-12 * scale, "{t0} {h} {r}");
            }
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
