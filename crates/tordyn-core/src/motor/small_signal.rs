//! The machines' small-signal response about steady operation: Park's equations (eq. 4.1)
//! linearized in the station speed, for the frequency response with the motors in the loop and
//! for the harmonic start of a steady-state run.

use num_complex::Complex64;

use super::drive::TorqueSource;
use super::supply::Supply;
use crate::numeric::solve_dense;

/// Linear response of a machine to a unit speed oscillation `e^{j w t}` about steady operation.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedResponse {
    /// `dT / dOmega`, N m s/rad.
    pub torque_nms_per_rad: Complex64,
    /// Phasors of the electrical states per unit speed amplitude (in the states' own units per
    /// rad/s; empty for a source without states).
    pub states: Vec<Complex64>,
}

impl TorqueSource {
    /// Small-signal torque response to a speed oscillation `dOmega e^{j w t}` about steady
    /// operation at `omega0`: `dT / dOmega`, N m s/rad, complex, at `frequency_hz`. Its real
    /// part is minus the electro-magnetic damping the machine adds at its station, its imaginary
    /// part over `w` minus an electro-magnetic stiffness.
    pub fn speed_response(&self, omega0: f64, frequency_hz: f64) -> Option<Complex64> {
        self.speed_response_at(omega0, 2.0 * std::f64::consts::PI * frequency_hz)
            .map(|r| r.torque_nms_per_rad)
    }

    /// [`Self::speed_response`] at `w_rad_s`, with the electrical states' phasors. From Park's
    /// equations linearized about their steady state: `(j w - A0) dx = (dA/dOmega) x0 dOmega`,
    /// `dT = grad T(x0) . dx`. A source whose torque does not depend on the speed answers 0.
    pub fn speed_response_at(&self, omega0: f64, w_rad_s: f64) -> Option<SpeedResponse> {
        let none = |torque: f64| {
            Some(SpeedResponse {
                torque_nms_per_rad: Complex64::new(torque, 0.0),
                states: Vec::new(),
            })
        };
        match self {
            TorqueSource::Constant { .. } | TorqueSource::FieldOriented { .. } => return none(0.0),
            TorqueSource::LinearInSpeed {
                slope_nms_per_rad, ..
            } => return none(-slope_nms_per_rad),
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
        // (j w - A0) is regular for a stable machine (A0's eigenvalues lie in the left
        // half-plane).
        let (torque, states) =
            linear_response(&a0, &g, w_rad_s, &x0, |x| self.torque_nm(x, omega0))?;
        Some(SpeedResponse {
            torque_nms_per_rad: torque,
            states,
        })
    }
}

/// Linear response of a torque-controlled machine to a unit oscillation `e^{j w t}` of its
/// torque reference about its mean.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceResponse {
    /// `dT / dT*`: the current loops' lag seen in the torque (1 at low frequency).
    pub torque_per_reference: Complex64,
    /// Phasors of the electrical states per N m of reference.
    pub states: Vec<Complex64>,
    /// The electrical states in steady operation at the mean reference.
    pub mean_states: Vec<f64>,
}

impl TorqueSource {
    /// For the field-oriented brake: its torque's response to an oscillation of the reference at
    /// `w_rad_s` about the reference's mean, from its electrical dynamics `x' = A(T*) x + b(T*)`
    /// linearized in `T*` (A and b are affine in T* through the commanded currents, so a unit
    /// difference gives the derivative exactly). None for other sources (their torque has no
    /// reference) or a singular system.
    pub fn reference_response_at(&self, w_rad_s: f64) -> Option<ReferenceResponse> {
        let TorqueSource::FieldOriented { machine, control } = self else {
            return None;
        };
        let at = |torque_nm: f64| {
            let mut c = control.clone();
            c.reference = crate::signal::excitation::TimeFunction::Constant { torque_nm };
            TorqueSource::FieldOriented {
                machine: *machine,
                control: c,
            }
        };
        let mean = control.reference.mean_nm();
        let (s0, s1) = (at(mean), at(mean + 1.0));
        let x0 = s0.steady_states(0.0, 0.0);
        let (a0, b0) = s0.affine(0.0, 0.0);
        let (a1, b1) = s1.affine(0.0, 0.0);
        let g: Vec<f64> = (0..4)
            .map(|r| (0..4).map(|c| (a1[r][c] - a0[r][c]) * x0[c]).sum::<f64>() + b1[r] - b0[r])
            .collect();
        let (torque, states) = linear_response(&a0, &g, w_rad_s, &x0, |x| s0.torque_nm(x, 0.0))?;
        Some(ReferenceResponse {
            torque_per_reference: torque,
            states,
            mean_states: x0,
        })
    }
}

/// The phasors `dx` of `(j w - A0) dx = g` (a unit input oscillation) and the torque's
/// `grad T(x0) . dx`, with `torque` the machine's torque as a function of its states (at most
/// quadratic in them, so central differences give its gradient exactly). None if singular.
fn linear_response(
    a0: &[[f64; 4]; 4],
    g: &[f64],
    w_rad_s: f64,
    x0: &[f64],
    torque: impl Fn(&[f64]) -> f64,
) -> Option<(Complex64, Vec<Complex64>)> {
    // (j w - A0)(xr + j xi) = g as a real 8 x 8 system.
    let w = w_rad_s;
    let mut m = vec![vec![0.0; 8]; 8];
    for r in 0..4 {
        for c in 0..4 {
            m[r][c] = -a0[r][c];
            m[r + 4][c + 4] = -a0[r][c];
        }
        m[r][r + 4] = -w;
        m[r + 4][r] = w;
    }
    let mut rhs = g.to_vec();
    rhs.extend([0.0; 4]);
    let dx = solve_dense(m, rhs, 0.0)?;
    let grad: Vec<f64> = (0..4)
        .map(|k| {
            let (mut up, mut down) = (x0.to_vec(), x0.to_vec());
            let e = 1e-3 * (1.0 + x0[k].abs());
            up[k] += e;
            down[k] -= e;
            (torque(&up) - torque(&down)) / (2.0 * e)
        })
        .collect();
    let re: f64 = (0..4).map(|k| grad[k] * dx[k]).sum();
    let im: f64 = (0..4).map(|k| grad[k] * dx[k + 4]).sum();
    let states = (0..4).map(|k| Complex64::new(dx[k], dx[k + 4])).collect();
    Some((Complex64::new(re, im), states))
}
