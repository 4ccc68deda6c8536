//! The symmetrical three-phase induction machine by Park's equations (paper sec. 4, eq. 4.1):
//! stator in the stationary alpha-beta frame, rotor cage in d-q referred to the same frame,
//! amplitude-invariant transform. Its steady state is also given by the per-phase equivalent
//! T-circuit, written here independently so each checks the other.

use num_complex::Complex64;
use serde::Serialize;

use crate::numeric::{brent_root, golden_section_min};

/// Electrical parameters of an induction machine, SI (ohm, henry), per phase, stator-referred.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InductionMachine {
    pub stator_resistance_ohm: f64,
    pub rotor_resistance_ohm: f64,
    pub stator_leakage_h: f64,
    pub rotor_leakage_h: f64,
    /// Magnetizing inductance L_m = M of eq. 4.1, H.
    pub magnetizing_h: f64,
    pub pole_pairs: u32,
}

/// Flux linkages `[psi_as, psi_bs, psi_dr, psi_qr]`, Wb (amplitude-invariant space vectors).
pub type Fluxes = [f64; 4];

/// Steady state at one slip by the T-equivalent circuit (rms phase quantities).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CircuitPoint {
    pub slip: f64,
    /// Electro-magnetic torque, N m.
    pub torque_nm: f64,
    /// Stator phase current, A rms.
    pub stator_current_a: f64,
    /// Rotor phase current referred to the stator, A rms.
    pub rotor_current_a: f64,
    /// Three-phase electrical input power, W.
    pub input_power_w: f64,
    /// Stator and rotor copper losses, W.
    pub copper_loss_w: f64,
}

impl InductionMachine {
    /// Stator self-inductance L_s = L_s_sigma + L_m, H.
    pub fn stator_inductance_h(&self) -> f64 {
        self.stator_leakage_h + self.magnetizing_h
    }
    /// Rotor self-inductance L_r = L_r_sigma + L_m, H.
    pub fn rotor_inductance_h(&self) -> f64 {
        self.rotor_leakage_h + self.magnetizing_h
    }
    fn p(&self) -> f64 {
        f64::from(self.pole_pairs)
    }

    /// Currents `[i_as, i_bs, i_dr, i_qr]`, A, from the flux linkages (the inverse of
    /// `psi_s = L_s i_s + M i_r`, `psi_r = L_r i_r + M i_s`, per axis).
    pub fn currents(&self, psi: &Fluxes) -> [f64; 4] {
        let (ls, lr, m) = (
            self.stator_inductance_h(),
            self.rotor_inductance_h(),
            self.magnetizing_h,
        );
        let det = ls * lr - m * m;
        [
            (lr * psi[0] - m * psi[2]) / det,
            (lr * psi[1] - m * psi[3]) / det,
            (ls * psi[2] - m * psi[0]) / det,
            (ls * psi[3] - m * psi[1]) / det,
        ]
    }

    /// Park's four voltage equations solved for the flux derivatives, Wb/s, at stator voltage
    /// `u = [u_as, u_bs]`, V, and mechanical rotor speed `omega`, rad/s:
    /// `dpsi_s = u - R_s i_s`, `dpsi_dr = -R_r i_dr - p Omega psi_qr`,
    /// `dpsi_qr = -R_r i_qr + p Omega psi_dr`.
    pub fn flux_derivative(&self, psi: &Fluxes, u: [f64; 2], omega_rad_s: f64) -> Fluxes {
        let i = self.currents(psi);
        let (rs, rr, pw) = (
            self.stator_resistance_ohm,
            self.rotor_resistance_ohm,
            self.p() * omega_rad_s,
        );
        [
            u[0] - rs * i[0],
            u[1] - rs * i[1],
            -rr * i[2] - pw * psi[3],
            -rr * i[3] + pw * psi[2],
        ]
    }

    /// Electro-magnetic torque, N m, eq. 4.1: `T = 3/2 p M (i_bs i_dr - i_as i_qr)`.
    pub fn torque_nm(&self, psi: &Fluxes) -> f64 {
        let i = self.currents(psi);
        1.5 * self.p() * self.magnetizing_h * (i[1] * i[2] - i[0] * i[3])
    }

    /// Instantaneous electrical input power `3/2 (u_as i_as + u_bs i_bs)`, W.
    pub fn input_power_w(&self, psi: &Fluxes, u: [f64; 2]) -> f64 {
        let i = self.currents(psi);
        1.5 * (u[0] * i[0] + u[1] * i[1])
    }

    /// Instantaneous copper losses `3/2 (R_s |i_s|^2 + R_r |i_r|^2)`, W.
    pub fn copper_loss_w(&self, psi: &Fluxes) -> f64 {
        let i = self.currents(psi);
        1.5 * (self.stator_resistance_ohm * (i[0] * i[0] + i[1] * i[1])
            + self.rotor_resistance_ohm * (i[2] * i[2] + i[3] * i[3]))
    }

    /// Synchronous mechanical speed at supply frequency `frequency_hz`, rad/s.
    pub fn synchronous_speed_rad_s(&self, frequency_hz: f64) -> f64 {
        2.0 * std::f64::consts::PI * frequency_hz / self.p()
    }

    /// Slip at mechanical speed `omega` for supply frequency `frequency_hz`.
    pub fn slip(&self, omega_rad_s: f64, frequency_hz: f64) -> f64 {
        1.0 - omega_rad_s / self.synchronous_speed_rad_s(frequency_hz)
    }

    /// The per-phase T-equivalent circuit at `slip` (non-zero), phase voltage `phase_voltage_v`
    /// rms at `frequency_hz`: `Z = R_s + j X_s_sigma + (j X_m || (R_r / s + j X_r_sigma))`,
    /// `T = 3 p |I_r'|^2 R_r / (s omega_s)`.
    pub fn circuit(&self, slip: f64, phase_voltage_v: f64, frequency_hz: f64) -> CircuitPoint {
        let ws = 2.0 * std::f64::consts::PI * frequency_hz;
        let j = Complex64::i();
        let zm = j * ws * self.magnetizing_h;
        let zr = self.rotor_resistance_ohm / slip + j * ws * self.rotor_leakage_h;
        let z = self.stator_resistance_ohm + j * ws * self.stator_leakage_h + zm * zr / (zm + zr);
        let is = Complex64::from(phase_voltage_v) / z;
        let ir = is * zm / (zm + zr);
        let copper = 3.0
            * (self.stator_resistance_ohm * is.norm_sqr()
                + self.rotor_resistance_ohm * ir.norm_sqr());
        CircuitPoint {
            slip,
            torque_nm: 3.0 * self.p() * ir.norm_sqr() * self.rotor_resistance_ohm / (slip * ws),
            stator_current_a: is.norm(),
            rotor_current_a: ir.norm(),
            input_power_w: 3.0 * (Complex64::from(phase_voltage_v) * is.conj()).re,
            copper_loss_w: copper,
        }
    }

    /// Breakdown (pull-out) slip and torque of the motoring branch: the maximum of the
    /// T-circuit torque over slip in (0, 1].
    pub fn breakdown(&self, phase_voltage_v: f64, frequency_hz: f64) -> (f64, f64) {
        let (s, t) = golden_section_min(
            |s| -self.circuit(s, phase_voltage_v, frequency_hz).torque_nm,
            1e-6,
            1.0,
            1e-10,
        );
        (s, -t)
    }

    /// Slip on the stable motoring branch (0 < s <= breakdown) at which the steady torque is
    /// `torque_nm` (> 0; the breakdown slip at the breakdown torque), or None if it exceeds
    /// the breakdown torque.
    pub fn slip_for_torque(
        &self,
        torque_nm: f64,
        phase_voltage_v: f64,
        frequency_hz: f64,
    ) -> Option<f64> {
        let (sb, tb) = self.breakdown(phase_voltage_v, frequency_hz);
        if !(torque_nm > 0.0 && torque_nm <= tb) {
            return None;
        }
        let f = |s: f64| self.circuit(s, phase_voltage_v, frequency_hz).torque_nm - torque_nm;
        Some(brent_root(f, 1e-12, sb, 1e-15).0)
    }

    /// The Park model's sinusoidal steady state at mechanical speed `omega`, sampled at time
    /// `t_s`: the flux linkages of the complex solution of
    /// `U = (R_s + j w L_s) I_s + j w M I_r`, `0 = j s w M I_s + (R_r + j s w L_r) I_r`
    /// for `u_s = sqrt(2) U_ph e^{j w t}`.
    pub fn steady_fluxes(
        &self,
        omega_rad_s: f64,
        phase_voltage_v: f64,
        frequency_hz: f64,
        t_s: f64,
    ) -> Fluxes {
        let ws = 2.0 * std::f64::consts::PI * frequency_hz;
        let sw = ws - self.p() * omega_rad_s;
        let j = Complex64::i();
        let (ls, lr, m) = (
            self.stator_inductance_h(),
            self.rotor_inductance_h(),
            self.magnetizing_h,
        );
        let u = Complex64::from_polar(2f64.sqrt() * phase_voltage_v, ws * t_s);
        // [a b; c d] [I_s; I_r] = [u; 0]
        let (a, b) = (self.stator_resistance_ohm + j * ws * ls, j * ws * m);
        let (c, d) = (j * sw * m, self.rotor_resistance_ohm + j * sw * lr);
        let det = a * d - b * c;
        let is = u * d / det;
        let ir = -u * c / det;
        let ps = ls * is + m * ir;
        let pr = lr * ir + m * is;
        [ps.re, ps.im, pr.re, pr.im]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn five_hp() -> InductionMachine {
        InductionMachine {
            stator_resistance_ohm: 1.405,
            rotor_resistance_ohm: 1.395,
            stator_leakage_h: 0.178039 - 0.1722,
            rotor_leakage_h: 0.178039 - 0.1722,
            magnetizing_h: 0.1722,
            pole_pairs: 2,
        }
    }

    #[test]
    fn published_figures_of_the_five_horsepower_set() {
        let m = five_hp();
        let u = 400.0 / 3f64.sqrt();
        let (sb, tb) = m.breakdown(u, 50.0);
        // physics-notes: breakdown ~92 N m at s ~ 0.36; about 28.8 N m at 1430 rpm.
        assert!(
            (tb - 92.0).abs() < 1.0 && (sb - 0.36).abs() < 0.01,
            "{sb} {tb}"
        );
        let t1430 = m.circuit(1.0 - 1430.0 / 1500.0, u, 50.0).torque_nm;
        assert!((t1430 - 28.8).abs() < 0.5, "{t1430}");
    }

    #[test]
    fn circuit_power_balance_and_torque_identity() {
        let m = five_hp();
        for s in [0.01, 0.05, 0.3, 1.0] {
            let c = m.circuit(s, 230.0, 50.0);
            let omega = (1.0 - s) * m.synchronous_speed_rad_s(50.0);
            let balance = c.input_power_w - c.copper_loss_w - c.torque_nm * omega;
            assert!(balance.abs() < 1e-9 * c.input_power_w, "{s}: {balance}");
            let slip = m.slip_for_torque(c.torque_nm, 230.0, 50.0);
            if s < m.breakdown(230.0, 50.0).0 {
                assert!((slip.unwrap() - s).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn instantaneous_powers_of_the_steady_state_are_the_circuit_powers_at_every_instant() {
        // In the sinusoidal steady state the space vectors rotate at constant length, so
        // 3/2 (u_a i_a + u_b i_b) and 3/2 R |i|^2 are constant: the T-circuit's three-phase
        // input and copper loss, at instants where both voltage components are non-zero.
        let m = five_hp();
        let (u, f) = (230.0, 50.0);
        let ws = 2.0 * std::f64::consts::PI * f;
        for s in [0.002, 0.04, 0.5] {
            let omega = (1.0 - s) * m.synchronous_speed_rad_s(f);
            let c = m.circuit(s, u, f);
            for t in [0.0011, 0.0123, 0.0171] {
                let psi = m.steady_fluxes(omega, u, f, t);
                let v = [
                    2f64.sqrt() * u * (ws * t).cos(),
                    2f64.sqrt() * u * (ws * t).sin(),
                ];
                assert!(
                    v[0].abs() > 10.0 && v[1].abs() > 10.0,
                    "both components act"
                );
                let p_in = m.input_power_w(&psi, v);
                let p_cu = m.copper_loss_w(&psi);
                // Rounding of a 2 x 2 complex solve and the products: 1e-12.
                assert!(
                    (p_in - c.input_power_w).abs() < 1e-12 * c.input_power_w,
                    "s = {s}, t = {t}: {p_in} W against {} W",
                    c.input_power_w
                );
                assert!(
                    (p_cu - c.copper_loss_w).abs() < 1e-12 * c.copper_loss_w,
                    "s = {s}, t = {t}: {p_cu} W against {} W",
                    c.copper_loss_w
                );
            }
        }
    }

    #[test]
    fn slip_for_torque_inverts_the_torque_curve_up_to_breakdown_and_refuses_beyond() {
        let m = five_hp();
        let (u, f) = (230.0, 50.0);
        let (sb, tb) = m.breakdown(u, f);
        for fraction in [1e-3, 0.3, 0.9, 1.0] {
            let torque = fraction * tb;
            let s = m.slip_for_torque(torque, u, f).unwrap();
            let t = m.circuit(s, u, f).torque_nm;
            assert!(s > 0.0 && s <= sb, "{fraction}: slip {s}, breakdown {sb}");
            // Brent's root to 1e-15 in slip on a slope of ~1e3 N m per unit slip: 1e-9.
            assert!(
                (t - torque).abs() < 1e-9 * tb,
                "{fraction}: {t} N m for {torque}"
            );
        }
        // At the breakdown torque, the breakdown slip itself.
        let at_breakdown = m.slip_for_torque(tb, u, f).unwrap();
        assert!((at_breakdown - sb).abs() < 1e-9, "{at_breakdown} {sb}");
        for torque in [0.0, -1.0, tb * (1.0 + 1e-9), 2.0 * tb, f64::NAN] {
            assert_eq!(m.slip_for_torque(torque, u, f), None, "{torque} N m");
        }
    }

    #[test]
    fn phasor_fluxes_give_the_circuit_torque() {
        let m = five_hp();
        for s in [0.002, 0.04, 0.5] {
            let omega = (1.0 - s) * m.synchronous_speed_rad_s(50.0);
            let psi = m.steady_fluxes(omega, 230.0, 50.0, 0.0123);
            let t = m.torque_nm(&psi);
            let c = m.circuit(s, 230.0, 50.0).torque_nm;
            assert!((t - c).abs() < 1e-9 * c.abs(), "{t} {c}");
        }
    }
}
