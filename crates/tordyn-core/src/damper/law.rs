//! Torque laws of the fluid coupling between shaft and ring, and the coil's current lag.

use serde::Serialize;

/// Parameters of the Bouc-Wen hysteresis (Spencer et al. 1997, "Phenomenological model for
/// magnetorheological dampers", in rotary form): `M = -(d dOmega + alpha z)`,
/// `z' = -gamma |dOmega| z |z|^(n-1) - beta dOmega |z|^n + A dOmega`. The hysteretic part
/// saturates at `alpha z_max` with `z_max = (A / (beta + gamma))^(1/n)`; tordyn sets
/// `alpha = M_F(i) / z_max` so that the plateau equals the table's friction torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoucWen {
    /// A, dimensionless.
    pub a: f64,
    /// beta, 1/rad^n.
    pub beta: f64,
    /// gamma, 1/rad^n.
    pub gamma: f64,
    /// n, dimensionless exponent >= 1.
    pub n: f64,
}

impl BoucWen {
    /// Saturation value of the evolutionary variable z, rad.
    pub fn z_max(&self) -> f64 {
        (self.a / (self.beta + self.gamma)).powf(1.0 / self.n)
    }

    /// `dz/dt` for slip speed `slip_rad_s`.
    pub fn z_rate(&self, z: f64, slip_rad_s: f64) -> f64 {
        let az = z.abs();
        -self.gamma * slip_rad_s.abs() * z * az.powf(self.n - 1.0)
            - self.beta * slip_rad_s * az.powf(self.n)
            + self.a * slip_rad_s
    }

    /// Partial derivatives `(d z'/dz, d z'/d slip)` of [`Self::z_rate`] (the sign of a zero
    /// slip taken as 0: the rate's kink there has both one-sided slopes bounded).
    pub fn z_rate_partials(&self, z: f64, slip_rad_s: f64) -> (f64, f64) {
        let az = z.abs();
        let pow = az.powf(self.n - 1.0);
        let dz =
            -self.n * pow * (self.gamma * slip_rad_s.abs() + self.beta * slip_rad_s * z.signum());
        let ds = -self.gamma * sign(slip_rad_s) * z * pow - self.beta * az.powf(self.n) + self.a;
        (dz, ds)
    }

    /// One trapezoidal step of z over `h_s`: `z1 = z0 + h/2 (z'(z0, slip0) + z'(z1, slip1))`
    /// (second order, the integrator's rule), solved by Newton's method; returns z1 and
    /// `dz1/dslip1`, or None if the iteration does not converge (a step far too long).
    pub fn trapezoid_step(
        &self,
        z0: f64,
        slip0_rad_s: f64,
        slip1_rad_s: f64,
        h_s: f64,
    ) -> Option<(f64, f64)> {
        let known = z0 + 0.5 * h_s * self.z_rate(z0, slip0_rad_s);
        let tol = 1e-15 * self.z_max().max(z0.abs());
        let mut z = known + 0.5 * h_s * self.z_rate(z0, slip1_rad_s);
        for _ in 0..60 {
            let (dz, _) = self.z_rate_partials(z, slip1_rad_s);
            let g = z - known - 0.5 * h_s * self.z_rate(z, slip1_rad_s);
            let slope = 1.0 - 0.5 * h_s * dz;
            let next = z - g / slope;
            if !next.is_finite() {
                return None;
            }
            let done = (next - z).abs() <= tol;
            z = next;
            if done {
                let (dz, ds1) = self.z_rate_partials(z, slip1_rad_s);
                return Some((z, 0.5 * h_s * ds1 / (1.0 - 0.5 * h_s * dz)));
            }
        }
        None
    }

    /// Damper torque on the shaft, N m, for friction level `friction_torque_nm` (M_F(i)),
    /// viscous `d`, slip speed and hysteretic state z.
    pub fn torque_nm(
        &self,
        friction_torque_nm: f64,
        d_nms_per_rad: f64,
        slip_rad_s: f64,
        z: f64,
    ) -> f64 {
        -(d_nms_per_rad * slip_rad_s + friction_torque_nm / self.z_max() * z)
    }
}

/// How the fluid transmits torque between shaft and ring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "law", rename_all = "kebab-case")]
pub enum TorqueLaw {
    /// Bingham plastic, paper eq. (2.1): `M_D = -M_F sgn(dOmega) - d dOmega`, with exact
    /// stick (the ring locked while the torque needed to hold it stays below M_F).
    Bingham,
    /// Regularized Bingham: `-M_F tanh(dOmega / speed) - d dOmega`; converges to the exact law
    /// as `regularization_speed_rad_s -> 0`.
    Tanh { regularization_speed_rad_s: f64 },
    /// Bouc-Wen hysteresis with the plateau at M_F(i).
    BoucWen(BoucWen),
}

impl TorqueLaw {
    /// Torque on the shaft, N m, while slipping at `slip_rad_s` (not defined by Bingham at 0 slip:
    /// there the integrator's stick logic decides; this returns the viscous part only).
    /// Bouc-Wen needs its state z (rad); the other laws ignore it.
    pub fn torque_nm(
        &self,
        friction_torque_nm: f64,
        d_nms_per_rad: f64,
        slip_rad_s: f64,
        z: f64,
    ) -> f64 {
        match *self {
            TorqueLaw::Bingham => {
                -friction_torque_nm * sign(slip_rad_s) - d_nms_per_rad * slip_rad_s
            }
            TorqueLaw::Tanh {
                regularization_speed_rad_s,
            } => {
                -friction_torque_nm * (slip_rad_s / regularization_speed_rad_s).tanh()
                    - d_nms_per_rad * slip_rad_s
            }
            TorqueLaw::BoucWen(bw) => {
                bw.torque_nm(friction_torque_nm, d_nms_per_rad, slip_rad_s, z)
            }
        }
    }
}

impl TorqueLaw {
    /// Whether the law is smooth in the slip (no stick phase: the ring equation is an ODE).
    pub fn is_smooth(&self) -> bool {
        !matches!(self, TorqueLaw::Bingham)
    }

    /// Slip speed scale of the law's steepest part, rad/s: over it the torque changes by about
    /// M_F (tanh: eps; the exact and the hysteretic laws: none).
    pub fn regularization_speed_rad_s(&self) -> Option<f64> {
        match *self {
            TorqueLaw::Tanh {
                regularization_speed_rad_s,
            } => Some(regularization_speed_rad_s),
            _ => None,
        }
    }
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// First-order lag between commanded and actual coil current: `T di/dt = i_cmd - i`
/// (L/R of 10-50 ms voltage-driven, 2-5 ms with a current driver; physics-notes §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoilLag {
    /// T, s (0: no lag).
    pub time_constant_s: f64,
}

impl CoilLag {
    /// Current after `dt_s` from `current_a` toward `command_a` (exact for a held command).
    pub fn step(&self, current_a: f64, command_a: f64, dt_s: f64) -> f64 {
        if self.time_constant_s <= 0.0 {
            return command_a;
        }
        command_a + (current_a - command_a) * (-dt_s / self.time_constant_s).exp()
    }

    /// Current after `dt_s` from `current_a` toward a held `command_a` when the amplifier also
    /// limits the rate of change to `slew_a_per_s` (A/s; infinite: [`Self::step`], bit for
    /// bit): `di/dt = clamp((i_cmd - i) / T, -S, S)`, solved exactly. While the lag would ask
    /// for more than S (`|i_cmd - i| > S T`) the current ramps at S; from `|i_cmd - i| = S T`
    /// on it is the exponential of the lag. With T = 0 it ramps at S up to the command.
    pub fn step_limited(
        &self,
        current_a: f64,
        command_a: f64,
        slew_a_per_s: f64,
        dt_s: f64,
    ) -> f64 {
        if slew_a_per_s == f64::INFINITY {
            return self.step(current_a, command_a, dt_s);
        }
        let gap = command_a - current_a;
        let band = slew_a_per_s * self.time_constant_s;
        if gap.abs() <= band {
            return self.step(current_a, command_a, dt_s);
        }
        // Ramp until the gap has shrunk to S T (the whole gap when T = 0).
        let ramp_s = (gap.abs() - band) / slew_a_per_s;
        if dt_s <= ramp_s {
            return current_a + gap.signum() * slew_a_per_s * dt_s;
        }
        let joined = command_a - gap.signum() * band;
        self.step(joined, command_a, dt_s - ramp_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_law_converges_to_bingham_away_from_zero_slip() {
        let exact = TorqueLaw::Bingham;
        for eps in [1e-1, 1e-2, 1e-3] {
            let reg = TorqueLaw::Tanh {
                regularization_speed_rad_s: eps,
            };
            for slip in [-2.0, -0.5, 0.3, 1.0] {
                let err = (reg.torque_nm(0.4, 1.3, slip, 0.0)
                    - exact.torque_nm(0.4, 1.3, slip, 0.0))
                .abs();
                // |tanh(x) - sgn(x)| <= 2 exp(-2 |x|).
                assert!(
                    err <= 0.4 * 2.0 * (-2.0 * f64::abs(slip) / eps).exp() + 1e-15,
                    "eps {eps} slip {slip}: {err}"
                );
            }
        }
    }

    #[test]
    fn bouc_wen_plateau_equals_the_friction_torque() {
        let bw = BoucWen {
            a: 1.0,
            beta: 300.0,
            gamma: 300.0,
            n: 2.0,
        };
        // Slip at a constant 1 rad/s until z saturates (RK4).
        let (mut z, dt) = (0.0, 1e-5);
        for _ in 0..20_000 {
            let f = |z: f64| bw.z_rate(z, 1.0);
            let (k1, k2) = (f(z), f(z + 0.5 * dt * f(z)));
            let k3 = f(z + 0.5 * dt * k2);
            let k4 = f(z + dt * k3);
            z += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        // For n = 2 and constant slip, z(t) = z_max tanh(sqrt(A (beta + gamma)) t).
        let exact = bw.z_max()
            * (bw.a * (bw.beta + bw.gamma))
                .sqrt()
                .mul_add(0.2, 0.0)
                .tanh();
        assert!((z - exact).abs() < 1e-10 * bw.z_max(), "{z} vs {exact}");
        // The plateau of the hysteretic torque is M_F.
        let plateau = bw.torque_nm(0.4, 0.0, 1.0, bw.z_max());
        assert!((plateau + 0.4).abs() < 1e-12, "{plateau}");
    }

    #[test]
    fn bouc_wen_trapezoid_step_solves_its_equation_and_its_slope_is_the_difference_quotient() {
        for (n, beta, gamma) in [
            (2.0, 300.0, 300.0),
            (1.0, 50.0, 150.0),
            (3.0, 500.0, -100.0),
        ] {
            let bw = BoucWen {
                a: 1.0,
                beta,
                gamma,
                n,
            };
            for (z0, s0, s1) in [(0.0, 0.5, 0.8), (0.03, 1.0, -0.4), (-0.02, -0.3, -1.2)] {
                let h = 2e-4;
                let (z1, slope) = bw.trapezoid_step(z0, s0, s1, h).unwrap();
                let g = z1 - z0 - 0.5 * h * (bw.z_rate(z0, s0) + bw.z_rate(z1, s1));
                // Newton to 1e-15 of z_max: the equation holds to the rounding of z ~ 0.04 rad
                // (2.5e-18 observed).
                assert!(g.abs() < 2e-16, "{g}");
                // Central difference: truncation O(ds^2) and rounding 1e-16 z / ds ~ 1e-11 of z;
                // observed up to 8.5e-9 of the slope.
                let ds = 1e-6;
                let up = bw.trapezoid_step(z0, s0, s1 + ds, h).unwrap().0;
                let down = bw.trapezoid_step(z0, s0, s1 - ds, h).unwrap().0;
                let fd = (up - down) / (2.0 * ds);
                assert!(
                    (slope - fd).abs() < 1e-7 * slope.abs().max(h),
                    "{slope} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn bouc_wen_slope_at_a_zero_end_slip_is_the_mean_of_the_one_sided_slopes() {
        // At zero slip z' has a kink (the |slip| term): the step's slope there is the mean of
        // the one-sided slopes, which a central difference of the step itself measures.
        for (n, beta, gamma) in [(2.0, 300.0, 300.0), (1.0, 50.0, 150.0)] {
            let bw = BoucWen {
                a: 1.0,
                beta,
                gamma,
                n,
            };
            for (z0, s0) in [(0.03, 0.7), (-0.02, -0.4), (0.0, 0.5)] {
                let h = 2e-4;
                let (_, slope) = bw.trapezoid_step(z0, s0, 0.0, h).unwrap();
                let ds = 1e-6;
                let up = bw.trapezoid_step(z0, s0, ds, h).unwrap().0;
                let down = bw.trapezoid_step(z0, s0, -ds, h).unwrap().0;
                let fd = (up - down) / (2.0 * ds);
                eprintln!("n {n} z0 {z0}: slope {slope:e} vs {fd:e}");
                // As for the smooth slopes, plus the O(ds) difference of the one-sided
                // curvatures: within 1.3e-8 of max(|slope|, h) observed.
                assert!(
                    slope.is_finite() && (slope - fd).abs() < 1e-7 * slope.abs().max(h),
                    "{slope} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn bouc_wen_trapezoid_step_solves_its_equation_for_steps_far_longer_than_z_relaxes() {
        // With gamma >= |beta| the rate falls with z (d z'/dz <= 0), so the trapezoidal equation
        // g(z1) = z1 - z0 - h/2 (z'(z0) + z'(z1)) is strictly increasing in z1 and has exactly
        // one root for every h: Newton must find it even where h |d z'/dz| >> 2 (a stiff z).
        for (n, beta, gamma) in [
            (2.0, 300.0, 300.0),
            (1.0, -100.0, 150.0),
            (3.0, 200.0, 400.0),
        ] {
            let bw = BoucWen {
                a: 1.0,
                beta,
                gamma,
                n,
            };
            for h in [1e-3, 1e-2, 1e-1, 1.0] {
                for (z0, s0, s1) in [(0.9, 1.0, 1.5), (-0.9, 0.4, -2.0), (0.0, 0.0, 3.0)] {
                    let z0 = z0 * bw.z_max();
                    let (z1, _) = bw
                        .trapezoid_step(z0, s0, s1, h)
                        .unwrap_or_else(|| panic!("n {n} h {h} z0 {z0}: no convergence"));
                    let g = z1 - z0 - 0.5 * h * (bw.z_rate(z0, s0) + bw.z_rate(z1, s1));
                    let scale = bw.z_max() + 0.5 * h * (bw.a * s0.abs().max(s1.abs()));
                    eprintln!(
                        "n {n} h {h} z0 {z0:.3e}: z1 {z1:.6e}, residual {:.1e}",
                        g / scale
                    );
                    // Rounding of terms up to `scale`: 5.5e-16 of it at worst observed.
                    assert!(g.abs() < 1e-14 * scale, "n {n} h {h}: {g}");
                }
            }
        }
    }

    #[test]
    fn bingham_torque_opposes_the_slip_and_leaves_zero_slip_to_the_stick_logic() {
        // Paper eq. (2.1): M_D = -M_F sgn(dOmega) - d dOmega, with sgn(0) = 0: at zero slip the
        // law itself transmits nothing (the integrator's stick logic decides the torque).
        let (mf, d) = (0.4, 1.3);
        for slip in [-2.0f64, -1e-300, 1e-300, 0.7] {
            let expected = -mf * slip.signum() - d * slip;
            assert_eq!(TorqueLaw::Bingham.torque_nm(mf, d, slip, 0.0), expected);
        }
        assert_eq!(TorqueLaw::Bingham.torque_nm(mf, d, 0.0, 0.0), 0.0);
        assert_eq!(TorqueLaw::Bingham.torque_nm(mf, d, -0.0, 0.0), 0.0);
    }

    #[test]
    fn coil_lag_reaches_63_percent_after_one_time_constant() {
        let lag = CoilLag {
            time_constant_s: 0.02,
        };
        let mut i = 0.0;
        for _ in 0..20 {
            i = lag.step(i, 1.0, 0.001);
        }
        assert!((i - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    }
}
