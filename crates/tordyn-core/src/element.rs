//! Structural elements of the chain, described once for both structural models.
//!
//! A [`ShaftSegment`] is the paper's continuous visco-elastic macro-element (eq. 3.1):
//! `G J_E (1 + tau d/dt) theta'' - c theta_t - rho (J_E + J_I) theta_tt = q`. The hybrid model
//! uses its exact dynamic stiffness; the FEM model (eq. 3.5) its linear-element matrices, which
//! are the low-frequency expansion of the same physics. A [`Coupling`] is a massless discrete
//! spring-damper between two stations.

use num_complex::Complex64;

use crate::model::MassFormulation;

/// Continuous shaft segment (paper eq. 3.1). SI units throughout.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftSegment {
    pub name: String,
    /// Length l, m.
    pub length_m: f64,
    /// Shear (Kirchhoff) modulus G at the segment's operating temperature, Pa.
    pub shear_modulus_pa: f64,
    /// Density rho, kg/m^3.
    pub density_kg_m3: f64,
    /// Elastic (geometric) polar moment J_E, m^4: carries stiffness and inertia.
    pub polar_moment_m4: f64,
    /// Inertia-only layer J_I, m^4 (shrink-fitted rotor coils, hubs): inertia, no stiffness.
    pub inertia_layer_m4: f64,
    /// Voigt retardation time tau, s.
    pub retardation_time_s: f64,
    /// External (absolute) damping c per unit length, N m s/rad per m.
    pub external_damping_nms_per_rad_m: f64,
    /// Operating temperature, deg C, when the material's G depends on it.
    pub temperature_c: Option<f64>,
    /// Tuning factor on the torsional rigidity G J_E (model tuning after Laschet 1988, paper
    /// sec. 5); 1 for an untuned segment. Leaves the inertia unchanged.
    pub stiffness_factor: f64,
}

impl ShaftSegment {
    /// Torsional rigidity G J_E (times the tuning factor), N m^2/rad.
    pub fn torsional_rigidity_nm2(&self) -> f64 {
        self.stiffness_factor * self.shear_modulus_pa * self.polar_moment_m4
    }

    /// Inertia per unit length rho (J_E + J_I), kg m^2/m.
    pub fn inertia_per_length_kg_m(&self) -> f64 {
        self.density_kg_m3 * (self.polar_moment_m4 + self.inertia_layer_m4)
    }

    /// Total polar inertia of the segment, kg m^2.
    pub fn total_inertia_kg_m2(&self) -> f64 {
        self.inertia_per_length_kg_m() * self.length_m
    }

    /// Static torsional stiffness G J_E / l, N m/rad.
    pub fn stiffness_nm_per_rad(&self) -> f64 {
        self.torsional_rigidity_nm2() / self.length_m
    }

    /// Torsional wave speed c_e = sqrt(G J_E / (rho (J_E + J_I))), m/s.
    pub fn wave_speed_m_s(&self) -> f64 {
        (self.torsional_rigidity_nm2() / self.inertia_per_length_kg_m()).sqrt()
    }

    /// Matrices of one linear two-node element of length `h_m` cut from this segment
    /// (paper eq. 3.5, physics-notes §2): stiffness, mass and damping, each as the
    /// symmetric 2x2 `[[a, b], [b, a]]` stored as `(a, b)`.
    ///
    /// Damping: Voigt retardation gives `tau K_e` (stiffness-proportional); external damping
    /// `c` is distributed like the inertia, so it takes the mass matrix's shape with
    /// `c` in place of `rho (J_E + J_I)`.
    pub fn element_matrices(&self, h_m: f64, mass: MassFormulation) -> ElementMatrices {
        let k = self.torsional_rigidity_nm2() / h_m;
        let shape = |per_length: f64| match mass {
            MassFormulation::Consistent => (per_length * h_m / 3.0, per_length * h_m / 6.0),
            MassFormulation::Lumped => (per_length * h_m / 2.0, 0.0),
        };
        let (m_diag, m_off) = shape(self.inertia_per_length_kg_m());
        let (c_diag, c_off) = shape(self.external_damping_nms_per_rad_m);
        let tau = self.retardation_time_s;
        ElementMatrices {
            stiffness: (k, -k),
            mass: (m_diag, m_off),
            damping: (tau * k + c_diag, -tau * k + c_off),
        }
    }

    /// Wavenumber kappa, 1/m, of harmonic motion at `omega_rad_s` (physics-notes §1):
    /// `kappa^2 = (rho (J_E + J_I) omega^2 - i omega c) / (G* J_E)`, `G* = G (1 + i omega tau)`.
    /// With `damped = false` tau and c are ignored and kappa = omega / c_e is real.
    pub fn wavenumber(&self, omega_rad_s: f64, damped: bool) -> Complex64 {
        let w = omega_rad_s;
        let (g_star, c) = self.complex_rigidity(w, damped);
        let num = Complex64::new(self.inertia_per_length_kg_m() * w * w, -w * c);
        (num / g_star).sqrt()
    }

    /// `(G* J_E, c)`: complex torsional rigidity (N m^2) and the external damping used.
    fn complex_rigidity(&self, omega_rad_s: f64, damped: bool) -> (Complex64, f64) {
        let tau = if damped { self.retardation_time_s } else { 0.0 };
        let c = if damped {
            self.external_damping_nms_per_rad_m
        } else {
            0.0
        };
        (
            Complex64::new(1.0, omega_rad_s * tau) * self.torsional_rigidity_nm2(),
            c,
        )
    }

    /// Exact dynamic stiffness of the continuous segment (paper eq. 3.1 for harmonic motion,
    /// physics-notes §1): nodal torques = `[[a, b], [b, a]] [Theta_1, Theta_2]` with
    /// `a = z cos(kappa l) / sin(kappa l)`, `b = -z / sin(kappa l)`, `z = G* J_E kappa`.
    /// Returns `(a, b)` in N m/rad. Its expansion in omega starts with the consistent FE
    /// element `K_e - omega^2 M_e` of the whole segment.
    pub fn dynamic_stiffness(&self, omega_rad_s: f64, damped: bool) -> (Complex64, Complex64) {
        self.piece_dynamic_stiffness(omega_rad_s, damped, self.length_m)
    }

    /// [`Self::dynamic_stiffness`] of a piece of length `length_m` cut from this segment (the
    /// hybrid model subdivides long segments to keep their poles out of the band; exact all
    /// the same).
    pub fn piece_dynamic_stiffness(
        &self,
        omega_rad_s: f64,
        damped: bool,
        length_m: f64,
    ) -> (Complex64, Complex64) {
        let (g_star, _) = self.complex_rigidity(omega_rad_s, damped);
        let kappa = self.wavenumber(omega_rad_s, damped);
        let kl = kappa * length_m;
        if kl.norm() < 1e-4 {
            // Series of kl cot(kl) and kl / sin(kl) avoid 0/0 near omega = 0. Their next terms,
            // k2^2 / 45 and 7 k2^2 / 360, are below 2.2e-18 for |kl| < 1e-4: under rounding.
            let k2 = kl * kl;
            let static_k = g_star / length_m;
            let a = static_k * (1.0 - k2 / 3.0);
            let b = -static_k * (1.0 + k2 / 6.0);
            return (a, b);
        }
        let z = g_star * kappa;
        let s = kl.sin();
        (z * kl.cos() / s, -z / s)
    }
}

/// Local matrices of a two-node element, each symmetric `[[a, b], [b, a]]` stored as `(a, b)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementMatrices {
    /// N m/rad.
    pub stiffness: (f64, f64),
    /// kg m^2.
    pub mass: (f64, f64),
    /// N m s/rad.
    pub damping: (f64, f64),
}

/// Discrete torsional coupling between two stations: massless spring with viscous damping.
/// Its halves' inertias are rigid bodies at the stations.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupling {
    pub name: String,
    /// k, N m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Viscous damping, N m s/rad (the file's `damping_nms_per_rad` plus k tau).
    pub damping_nms_per_rad: f64,
    /// Axial length used to draw the train, m (no physical effect).
    pub length_m: f64,
}

impl Coupling {
    /// Element matrices: spring and damper, no mass.
    pub fn element_matrices(&self) -> ElementMatrices {
        let k = self.stiffness_nm_per_rad;
        let d = self.damping_nms_per_rad;
        ElementMatrices {
            stiffness: (k, -k),
            mass: (0.0, 0.0),
            damping: (d, -d),
        }
    }
}

impl Coupling {
    /// Dynamic stiffness `(k + i omega d) [[1, -1], [-1, 1]]` as `(a, b)`, N m/rad.
    pub fn dynamic_stiffness(&self, omega_rad_s: f64, damped: bool) -> (Complex64, Complex64) {
        let d = if damped {
            self.damping_nms_per_rad
        } else {
            0.0
        };
        let z = Complex64::new(self.stiffness_nm_per_rad, omega_rad_s * d);
        (z, -z)
    }
}

/// Polar moment of a tube, m^4: `pi (d_o^4 - d_i^4) / 32`.
pub fn tube_polar_moment_m4(outer_diameter_m: f64, inner_diameter_m: f64) -> f64 {
    std::f64::consts::PI * (outer_diameter_m.powi(4) - inner_diameter_m.powi(4)) / 32.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel_bar() -> ShaftSegment {
        ShaftSegment {
            name: "s".into(),
            length_m: 1.0,
            shear_modulus_pa: 80e9,
            density_kg_m3: 7850.0,
            polar_moment_m4: tube_polar_moment_m4(0.03, 0.0),
            inertia_layer_m4: 0.0,
            retardation_time_s: 1e-4,
            external_damping_nms_per_rad_m: 0.5,
            temperature_c: None,
            stiffness_factor: 1.0,
        }
    }

    #[test]
    fn wave_speed_of_solid_steel_is_sqrt_g_over_rho() {
        let s = steel_bar();
        assert!((s.wave_speed_m_s() - (80e9f64 / 7850.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn element_mass_sums_to_segment_inertia() {
        let s = steel_bar();
        for mass in [MassFormulation::Consistent, MassFormulation::Lumped] {
            let e = s.element_matrices(0.25, mass);
            let total = 2.0 * (e.mass.0 + e.mass.1);
            assert!((total - s.total_inertia_kg_m2() / 4.0).abs() < 1e-15);
        }
    }

    /// D_e(omega) = K_e - omega^2 M_e(consistent) + O(omega^4): the FE element is the
    /// low-frequency expansion of the exact one (physics-notes §1).
    #[test]
    fn consistent_element_is_the_low_frequency_expansion_of_the_exact_one() {
        let s = steel_bar();
        let e = s.element_matrices(s.length_m, MassFormulation::Consistent);
        for w in [1.0, 10.0, 100.0] {
            let (a, b) = s.dynamic_stiffness(w, false);
            let fe_a = e.stiffness.0 - w * w * e.mass.0;
            let fe_b = e.stiffness.1 - w * w * e.mass.1;
            // The remainder is O(omega^4): it falls by 10^4 per decade of omega.
            let kl = w * s.length_m / s.wave_speed_m_s();
            let scale = e.stiffness.0 * kl.powi(4);
            assert!(
                (a.re - fe_a).abs() < scale && (b.re - fe_b).abs() < scale,
                "w {w}"
            );
            assert!(a.im == 0.0 && b.im == 0.0);
        }
        // Exact: a = z cot(kl), b = -z / sin(kl) away from the series branch.
        let w = 2000.0;
        let kl = w * s.length_m / s.wave_speed_m_s();
        let z = s.torsional_rigidity_nm2() * w / s.wave_speed_m_s();
        let (a, b) = s.dynamic_stiffness(w, false);
        assert!((a.re - z * kl.cos() / kl.sin()).abs() < 1e-9 * z);
        assert!((b.re + z / kl.sin()).abs() < 1e-9 * z);
    }

    #[test]
    fn series_branch_joins_the_closed_form_smoothly() {
        // External damping would put |kl| far above the threshold at these frequencies, so it
        // is left out: undamped and with Voigt damping, points inside the series branch, from
        // kl = 1e-6 to just below 1e-4, against cot and csc evaluated directly (accurate to a
        // few ulps there: a and b separately suffer no cancellation).
        let mut s = steel_bar();
        s.external_damping_nms_per_rad_m = 0.0;
        s.length_m = 0.7; // not 1 m, where G J / l and G J l coincide
        for damped in [false, true] {
            for fraction in [0.01, 0.1, 0.5, 0.99] {
                let w = fraction * 1e-4 * s.wave_speed_m_s() / s.length_m;
                let kl = s.wavenumber(w, damped) * s.length_m;
                assert!(kl.norm() < 1e-4, "not the series branch: kl = {kl}");
                let (a, b) = s.dynamic_stiffness(w, damped);
                let (g, _) = s.complex_rigidity(w, damped);
                let z = g * kl / s.length_m;
                // Reason: the series' first omitted term is below 2.2e-18 of a and b.
                let close = |x: Complex64, y: Complex64| (x - y).norm() < 1e-14 * y.norm();
                assert!(close(a, z * kl.cos() / kl.sin()), "a at kl = {kl}");
                assert!(close(b, -z / kl.sin()), "b at kl = {kl}");
            }
        }
        // At rest the closed form is 0/0; the series gives the static stiffness G J / l.
        let (a, b) = s.dynamic_stiffness(0.0, true);
        let k = s.stiffness_nm_per_rad();
        assert_eq!((a, b), (Complex64::new(k, 0.0), Complex64::new(-k, 0.0)));
    }

    #[test]
    fn voigt_damping_is_tau_times_stiffness_plus_external() {
        let s = steel_bar();
        let e = s.element_matrices(0.5, MassFormulation::Consistent);
        let c = s.external_damping_nms_per_rad_m;
        assert!((e.damping.0 - (1e-4 * e.stiffness.0 + c * 0.5 / 3.0)).abs() < 1e-9);
        assert!((e.damping.1 - (1e-4 * e.stiffness.1 + c * 0.5 / 6.0)).abs() < 1e-9);
    }
}
