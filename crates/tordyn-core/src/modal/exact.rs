//! Exact natural frequencies and analytic eigenfunctions of the hybrid model (paper sec. 3).
//!
//! Roots of the transcendental problem `D(omega) Theta = 0` are isolated by bisection on the
//! Wittrick-Williams count (none missed, none counted twice, also when an element's own
//! clamped-clamped frequencies lie in the band: those segments are cut into exact pieces
//! without poles in the band) and polished by Brent's method on `sign(det D) |det D|^(1/n)`
//! once a bracket holds one root. Coincident roots are resolved by bisection alone. The
//! eigenfunction of element e is `V(x) = D_e cos(kappa x) + C_e sin(kappa x)` (x from the
//! element's left station in chain order).

use rayon::prelude::*;

use crate::assembly::chain::{signed_det_root, solve_tridiagonal};
use crate::assembly::HybridModel;
use crate::model::ElementId;
use crate::numeric::{brent_root, gauss_legendre};

/// One exact mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactMode {
    /// Natural frequency, rad/s.
    pub omega_rad_s: f64,
    /// Rigid-body mode (omega = 0, uniform angle).
    pub rigid: bool,
    /// Angle of every station (fixed ones 0), normalized to max |V| = 1 over the train.
    pub station_angle: Vec<f64>,
    /// Per chain link `(D, C)`: `V(x) = D cos(kappa x) + C sin(kappa x)`; unused for couplings.
    pub coefficients: Vec<(f64, f64)>,
    /// Per chain link, the wavenumber kappa = omega / c_e, 1/m (0 for couplings).
    pub kappa: Vec<f64>,
    /// Modal inertia `gamma^2` (continuous integral plus rigid bodies), kg m^2.
    pub modal_inertia_kg_m2: f64,
}

/// Exact modes and the work it took.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactModes {
    pub modes: Vec<ExactMode>,
    /// Number of evaluations of the Wittrick-Williams count, all modes together.
    pub count_evaluations: usize,
}

/// Why the exact eigenproblem failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExactError {
    #[error("the model has no free station")]
    NoFreedom,
    #[error(
        "the natural frequency search did not bracket {count} modes below {omega_rad_s} rad/s"
    )]
    NoUpperBound { count: usize, omega_rad_s: f64 },
    #[error("the mode shape at {omega_rad_s} rad/s could not be computed")]
    Shape { omega_rad_s: f64 },
    #[error("{0}")]
    TooLarge(crate::limits::LimitExceeded),
    #[error("the static flexibility of the train could not be computed (singular stiffness)")]
    StaticFlexibility,
}

impl ExactMode {
    /// Angle at `x_m` along chain link `k` (from its left station), rad per unit modal amplitude.
    pub fn value(&self, hybrid: &HybridModel, k: usize, x_m: f64) -> f64 {
        match hybrid.model.links[k].element {
            ElementId::Shaft(_) => {
                let (d, c) = self.coefficients[k];
                let kx = self.kappa[k] * x_m;
                d * kx.cos() + c * kx.sin()
            }
            ElementId::Coupling(i) => {
                // A massless spring twists uniformly over its drawn length.
                let l = hybrid.model.couplings[i].length_m;
                let t = if l > 0.0 { x_m / l } else { 0.0 };
                self.station_angle[k] * (1.0 - t) + self.station_angle[k + 1] * t
            }
        }
    }

    /// Twist rate dV/dx at `x_m` along shaft link `k` (chain direction), rad/m.
    pub fn slope(&self, k: usize, x_m: f64) -> f64 {
        let (d, c) = self.coefficients[k];
        let kap = self.kappa[k];
        let kx = kap * x_m;
        kap * (-d * kx.sin() + c * kx.cos())
    }
}

/// Element coefficients `(D, C)` and wavenumbers from the node angles `theta` at `omega`:
/// the first piece of each segment fixes its single sinusoid.
fn element_functions(
    hybrid: &HybridModel,
    omega_rad_s: f64,
    theta: &[f64],
) -> (Vec<(f64, f64)>, Vec<f64>) {
    let model = hybrid.model;
    let mut coefficients = Vec::with_capacity(model.links.len());
    let mut kappas = Vec::with_capacity(model.links.len());
    for (k, link) in model.links.iter().enumerate() {
        match link.element {
            ElementId::Shaft(i) => {
                let kappa = omega_rad_s / model.shafts[i].wave_speed_m_s();
                let kh = kappa * hybrid.piece_length_m(k);
                let n0 = hybrid.station_node[k];
                let (a, b) = (theta[n0], theta[n0 + 1]);
                // kh <= 0.45 pi by construction of the pieces: sin(kh) is bounded away from 0.
                let c = if omega_rad_s == 0.0 {
                    0.0
                } else {
                    (b - a * kh.cos()) / kh.sin()
                };
                coefficients.push((a, c));
                kappas.push(kappa);
            }
            ElementId::Coupling(_) => {
                coefficients.push((0.0, 0.0));
                kappas.push(0.0);
            }
        }
    }
    (coefficients, kappas)
}

/// Composite Gauss-Legendre nodes on [0, l] fine enough for products of two modes of
/// wavenumber up to `kappa_max`: panels of at most 1 rad of phase, 8 points each, so the
/// integrals of sinusoid products are exact to rounding.
pub fn quadrature(length_m: f64, kappa_max: f64) -> Vec<(f64, f64)> {
    let panels = ((kappa_max * length_m).ceil() as usize).max(1);
    let rule = gauss_legendre(8);
    let h = length_m / panels as f64;
    let mut out = Vec::with_capacity(panels * rule.len());
    for p in 0..panels {
        let x0 = p as f64 * h;
        for &(t, w) in &rule {
            out.push((x0 + 0.5 * h * (t + 1.0), 0.5 * h * w));
        }
    }
    out
}

/// Bilinear forms of two modes over the whole train (orthogonality, paper eq. 3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalForms {
    /// `sum int rho (J_E + J_I) V_m V_n dx + sum J_k V_m V_n`, kg m^2.
    pub mass: f64,
    /// `sum int G J_E V_m' V_n' dx + sum k dV_m dV_n`, N m/rad.
    pub stiffness: f64,
    /// Voigt, external, coupling and rigid-body damping, N m s/rad.
    pub damping: f64,
}

/// Damping form of two modes split by source: one entry per chain link (its Voigt or coupling
/// damping plus external damping), then one per rigid body with absolute damping.
pub fn damping_by_element(
    hybrid: &HybridModel,
    a: &ExactMode,
    b: &ExactMode,
) -> Vec<(String, f64)> {
    let model = hybrid.model;
    let mut out: Vec<(String, f64)> = model
        .links
        .iter()
        .enumerate()
        .map(|(k, link)| {
            let value = match link.element {
                ElementId::Shaft(i) => {
                    let sh = &model.shafts[i];
                    let (mut vv, mut ss) = (0.0, 0.0);
                    for (x, w) in quadrature(sh.length_m, a.kappa[k].max(b.kappa[k])) {
                        vv += w * a.value(hybrid, k, x) * b.value(hybrid, k, x);
                        ss += w * a.slope(k, x) * b.slope(k, x);
                    }
                    sh.retardation_time_s * sh.torsional_rigidity_nm2() * ss
                        + sh.external_damping_nms_per_rad_m * vv
                }
                ElementId::Coupling(i) => {
                    model.couplings[i].damping_nms_per_rad
                        * (a.station_angle[k + 1] - a.station_angle[k])
                        * (b.station_angle[k + 1] - b.station_angle[k])
                }
            };
            (model.element_name(link.element).to_string(), value)
        })
        .collect();
    for body in &model.rigid_bodies {
        if body.external_damping_nms_per_rad > 0.0 {
            out.push((
                body.name.clone(),
                body.external_damping_nms_per_rad
                    * a.station_angle[body.station]
                    * b.station_angle[body.station],
            ));
        }
    }
    out
}

/// Mass, stiffness and damping forms of two modes.
pub fn modal_forms(hybrid: &HybridModel, a: &ExactMode, b: &ExactMode) -> ModalForms {
    let model = hybrid.model;
    let mut f = ModalForms {
        mass: 0.0,
        stiffness: 0.0,
        damping: 0.0,
    };
    for s in 0..model.stations.len() {
        let p = a.station_angle[s] * b.station_angle[s];
        f.mass += hybrid.station_inertia_kg_m2[s] * p;
        f.damping += hybrid.station_damping_nms_per_rad[s] * p;
    }
    for (k, link) in model.links.iter().enumerate() {
        match link.element {
            ElementId::Shaft(i) => {
                let sh = &model.shafts[i];
                let (mut m, mut kk, mut c) = (0.0, 0.0, 0.0);
                for (x, w) in quadrature(sh.length_m, a.kappa[k].max(b.kappa[k])) {
                    let vv = a.value(hybrid, k, x) * b.value(hybrid, k, x);
                    m += w * vv;
                    c += w * vv;
                    kk += w * a.slope(k, x) * b.slope(k, x);
                }
                let gj = sh.torsional_rigidity_nm2();
                f.mass += sh.inertia_per_length_kg_m() * m;
                f.stiffness += gj * kk;
                f.damping +=
                    sh.retardation_time_s * gj * kk + sh.external_damping_nms_per_rad_m * c;
            }
            ElementId::Coupling(i) => {
                let cp = &model.couplings[i];
                let dd = (a.station_angle[k + 1] - a.station_angle[k])
                    * (b.station_angle[k + 1] - b.station_angle[k]);
                f.stiffness += cp.stiffness_nm_per_rad * dd;
                f.damping += cp.damping_nms_per_rad * dd;
            }
        }
    }
    f
}

/// Build a mode from node angles at omega: element functions, normalization to
/// max |V| = 1 (stations and 16 points inside each shaft), modal inertia.
fn make_mode(hybrid: &HybridModel, omega_rad_s: f64, rigid: bool, theta: &[f64]) -> ExactMode {
    let (coefficients, kappa) = element_functions(hybrid, omega_rad_s, theta);
    let station_angle = hybrid.station_node.iter().map(|&i| theta[i]).collect();
    let mut mode = ExactMode {
        omega_rad_s,
        rigid,
        station_angle,
        coefficients,
        kappa,
        modal_inertia_kg_m2: 0.0,
    };
    let mut peak: f64 = 0.0;
    let mut consider = |v: f64| {
        if v.abs() > peak.abs() {
            peak = v;
        }
    };
    mode.station_angle.iter().for_each(|&v| consider(v));
    for (k, link) in hybrid.model.links.iter().enumerate() {
        if let ElementId::Shaft(i) = link.element {
            let l = hybrid.model.shafts[i].length_m;
            for j in 1..16 {
                consider(mode.value(hybrid, k, l * j as f64 / 16.0));
            }
        }
    }
    mode.station_angle.iter_mut().for_each(|v| *v /= peak);
    mode.coefficients.iter_mut().for_each(|(d, c)| {
        *d /= peak;
        *c /= peak;
    });
    mode.modal_inertia_kg_m2 = modal_forms(hybrid, &mode, &mode).mass;
    mode
}

/// The `count` lowest exact modes (rigid-body mode included). Parallel over modes.
pub fn exact_modes(hybrid: &HybridModel, count: usize) -> Result<ExactModes, ExactError> {
    if hybrid.is_empty() {
        return Err(ExactError::NoFreedom);
    }
    let rigid = usize::from(!hybrid.is_grounded());
    // Without continuous segments the train has exactly one mode per free station.
    let count = if hybrid.model.shafts.is_empty() {
        count.min(hybrid.len())
    } else {
        count
    };
    // Upper bound: double until the count, on a model cut to resolve that band, reaches `count`.
    let mut hi = 2.0 * std::f64::consts::PI;
    let mut evaluations = 0;
    let refined = loop {
        let refined = HybridModel::try_resolving(hybrid.model, hybrid.rings, hi)
            .map_err(ExactError::TooLarge)?;
        evaluations += 1;
        if refined.natural_frequencies_below(hi) >= count {
            break refined;
        }
        hi *= 2.0;
        if hi > 1e12 {
            return Err(ExactError::NoUpperBound {
                count,
                omega_rad_s: hi,
            });
        }
    };
    let roots: Vec<(f64, usize)> = (rigid..count)
        .into_par_iter()
        .map(|j| isolate(&refined, j, hi))
        .collect();
    evaluations += roots.iter().map(|r| r.1).sum::<usize>();
    let mut modes: Vec<ExactMode> = Vec::with_capacity(count);
    if rigid == 1 {
        modes.push(make_mode(&refined, 0.0, true, &vec![1.0; refined.nodes()]));
    }
    for (idx, &(omega, _)) in roots.iter().enumerate() {
        // Coincident roots share an eigenspace: deflate against the modes found at this omega.
        // Every elastic mode is also orthogonal to the rigid-body mode, exactly; deflating
        // against it keeps a mode of very low frequency (a disk on a very thin shaft, whose
        // gap to the rigid mode is near the rounding of D) free of it.
        let same: Vec<&ExactMode> = modes
            .iter()
            .filter(|m| m.rigid || (m.omega_rad_s - omega).abs() <= 1e-10 * omega)
            .collect();
        let theta = node_shape(&refined, omega, &same, idx)
            .ok_or(ExactError::Shape { omega_rad_s: omega })?;
        let mut mode = make_mode(&refined, omega, false, &theta);
        // The root of det D resolves omega^2 only to the rounding of D's largest entries; a mode
        // carried by a very soft element beside stiff ones (a disk on a very thin shaft) has
        // its omega^2 near that rounding. Its Rayleigh quotient, the ratio of the strain and
        // kinetic energies summed element by element, has no such cancellation and errs only
        // to second order in the shape: where the two differ by more than 1e-9 the quotient is
        // the better frequency, and the mode is rebuilt there (twice at most).
        for _ in 0..2 {
            let forms = modal_forms(&refined, &mode, &mode);
            let rayleigh = (forms.stiffness / forms.mass).sqrt();
            if !(rayleigh.is_finite()
                && rayleigh > 0.0
                && (rayleigh - mode.omega_rad_s).abs() > 1e-9 * mode.omega_rad_s)
            {
                break;
            }
            let theta = node_shape(&refined, rayleigh, &same, idx).ok_or(ExactError::Shape {
                omega_rad_s: rayleigh,
            })?;
            mode = make_mode(&refined, rayleigh, false, &theta);
        }
        modes.push(mode);
    }
    Ok(ExactModes {
        modes,
        count_evaluations: evaluations,
    })
}

/// The `j`-th natural frequency (0-based, rigid modes counted), bracketed in (0, hi), and the
/// number of count or determinant evaluations it took.
fn isolate(hybrid: &HybridModel, j: usize, hi: f64) -> (f64, usize) {
    let count = |w: f64| hybrid.natural_frequencies_below(w);
    let (mut lo, mut hi) = (0.0, hi);
    let (mut count_lo, mut count_hi) = (0, count(hi));
    let mut evaluations = 1;
    loop {
        let mid = 0.5 * (lo + hi);
        if hi - lo <= 4.0 * f64::EPSILON * hi || mid <= lo || mid >= hi {
            // Converged by bisection alone: a coincident (multiple) root.
            return (mid, evaluations);
        }
        let c = count(mid);
        evaluations += 1;
        if c > j {
            (hi, count_hi) = (mid, c);
        } else {
            (lo, count_lo) = (mid, c);
        }
        // One root in the bracket and no piece pole: polish with Brent.
        if lo > 0.0
            && count_lo == j
            && count_hi == j + 1
            && hybrid.clamped_count(lo) == hybrid.clamped_count(hi)
        {
            let f = |w: f64| signed_det_root(&hybrid.real_dynamic_stiffness(w));
            let (f_lo, f_hi) = (f(lo), f(hi));
            evaluations += 2;
            if f_lo * f_hi < 0.0 {
                let (root, n) = brent_root(f, lo, hi, 4.0 * f64::EPSILON * hi);
                return (root, evaluations + n);
            }
        }
    }
}

/// Node angles of the mode at `omega`: inverse iteration on the nearly singular D(omega),
/// deflated against modes of the same frequency.
fn node_shape(
    hybrid: &HybridModel,
    omega: f64,
    same: &[&ExactMode],
    seed: usize,
) -> Option<Vec<f64>> {
    // The root makes D(omega) singular to rounding; a relative shift keeps the solve defined
    // (a few shifts are tried in case one lands on an exactly singular matrix).
    [1e-13, 1e-11, 1e-9, 1e-7, 1e-5]
        .iter()
        .find_map(|&shift| inverse_iteration(hybrid, omega, omega * (1.0 + shift), same, seed))
}

fn inverse_iteration(
    hybrid: &HybridModel,
    omega: f64,
    shifted: f64,
    same: &[&ExactMode],
    seed: usize,
) -> Option<Vec<f64>> {
    let n = hybrid.len();
    let d = hybrid.real_dynamic_stiffness(shifted);
    if !d.diag.iter().chain(&d.off).all(|v| v.is_finite()) {
        return None;
    }
    // Where the stiffness contrast is extreme (a very thin shaft beside stiff ones), the pivot
    // of the mode's own freedom is rounding noise of the large entries whatever the shift, and
    // can come out exactly zero. As in LAPACK's inverse iteration (dstein), a diagonal
    // perturbation at that rounding level (8 eps of the largest entry) keeps the solve
    // defined: it moves the shift by less than the rounding of D itself, and the iteration
    // still converges to the mode nearest it.
    let scale = d.diag.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let perturbed: Vec<f64> = d
        .diag
        .iter()
        .map(|v| v + 8.0 * f64::EPSILON * scale)
        .collect();
    let phase = 1.618 + 0.913 * seed as f64;
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.37 * (i as f64 * phase).sin())
        .collect();
    let expand = |x: &[f64]| -> Vec<f64> {
        (0..hybrid.nodes())
            .map(|i| hybrid.dof[i].map_or(0.0, |k| x[k]))
            .collect()
    };
    for _ in 0..4 {
        x = solve_tridiagonal(&d.off, &d.diag, &d.off, &x)
            .or_else(|| solve_tridiagonal(&d.off, &perturbed, &d.off, &x))?;
        let norm = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        x.iter_mut().for_each(|v| *v /= norm);
        if !same.is_empty() {
            // Deflate in the continuous modal-mass inner product: subtract from the normalized
            // trial mode its projections on the earlier modes of this frequency.
            let trial = make_mode(hybrid, omega, false, &expand(&x));
            let projections: Vec<f64> = same
                .iter()
                .map(|m| modal_forms(hybrid, &trial, m).mass / m.modal_inertia_kg_m2)
                .collect();
            let theta: Vec<f64> = (0..hybrid.nodes())
                .map(|node| {
                    node_value(hybrid, &trial, node)
                        - same
                            .iter()
                            .zip(&projections)
                            .map(|(m, p)| p * node_value(hybrid, m, node))
                            .sum::<f64>()
                })
                .collect();
            x = hybrid.free.iter().map(|&i| theta[i]).collect();
        }
    }
    Some(expand(&x))
}

/// Angle of a mode at a node of the (possibly cut) model.
fn node_value(hybrid: &HybridModel, mode: &ExactMode, node: usize) -> f64 {
    let k = match hybrid.station_node.binary_search(&node) {
        Ok(s) => return mode.station_angle[s],
        Err(pos) => pos - 1,
    };
    let x = (node - hybrid.station_node[k]) as f64 * hybrid.piece_length_m(k);
    mode.value(hybrid, k, x)
}
